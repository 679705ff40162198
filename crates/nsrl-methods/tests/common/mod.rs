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

/// Runs `make(true)` (one change at episode `at`) and `make(false)` (the
/// same without it), one seed each, and asserts one detection in
/// [at, at + 25] (Chapter 3's tolerance) and none without the change.
#[allow(dead_code)] // Not every test binary that shares this file uses it.
pub fn detects_once_and_stays_quiet(
    name: &str,
    at: u64,
    make: fn(bool) -> nsrl_methods::ExperimentConfig,
) {
    use nsrl_methods::{experiment, registry::Registry, run::progress::NoProgress};
    let reg = Registry::builtin();
    for change in [true, false] {
        let out = std::env::temp_dir().join(format!("nsrl-{name}-{change}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let s = experiment::run_experiment(&reg, &make(change), &out, 1, &NoProgress).unwrap();
        let det = &s.methods[0].detections[0];
        if change {
            assert_eq!(det.len(), 1, "{det:?}");
            assert!((at..=at + 25).contains(&det[0]), "{det:?}");
        } else {
            assert!(det.is_empty(), "{det:?}");
        }
        let _ = std::fs::remove_dir_all(&out);
    }
}
