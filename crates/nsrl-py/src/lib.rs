//! # nsrl-py
//!
//! The native half of the `nsrl` Python package (`nsrl._nsrl`), built by
//! maturin from `python/pyproject.toml`. It exposes, through PyO3:
//!
//! * [`detect`]: any detector of `nsrl detect --list` behind one class,
//!   built from a dict of options by the same registry and option parsing
//!   as the command line (so the same messages, raised as `ValueError`);
//! * [`stat`]: `mmd`, `wasserstein` and `welch` on NumPy arrays;
//! * [`envs`]: the native environments (one, or `n` copies stepped in
//!   Rust);
//! * [`experiment`]: `nsrl run`'s experiments, from a config or a preset.
//!
//! The Python package (`python/nsrl/`) wraps these in river-style detector
//! classes, Gymnasium environments and an SB3 callback, with type stubs.
//! Everything here is tested from Python (`python/tests/`).
#![warn(missing_docs)]

use pyo3::prelude::*;

mod array;
mod convert;
pub mod detect;
pub mod envs;
pub mod experiment;
pub mod stat;

/// The extension module `nsrl._nsrl`.
#[pymodule]
fn _nsrl(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    detect::register(m)?;
    stat::register(m)?;
    envs::register(m)?;
    experiment::register(m)?;
    Ok(())
}
