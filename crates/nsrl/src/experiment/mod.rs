//! Experiments: TOML files or built-in presets run as methods x seeds, with run folders, resume and reports.
