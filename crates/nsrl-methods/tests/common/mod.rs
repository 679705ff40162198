//! Helpers shared by nsrl-methods' integration tests.

use std::process::Command;

/// Whether `$NSRL_PYTHON` (or `python3`) imports `module`; prints a line
/// saying the test is skipped, and how to install it, when not.
pub fn python_has(module: &str) -> bool {
    let python = std::env::var("NSRL_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&python)
        .args(["-c", &format!("import {module}")])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !ok {
        eprintln!(
            "SKIPPED: Python module '{module}' is not importable by {python}; \
             install it with: python3 -m pip install -r python/requirements.txt"
        );
    }
    ok
}
