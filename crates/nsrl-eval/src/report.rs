//! Report plots (reward curves with bands, detection markers) and tables.
