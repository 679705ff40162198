//! The `nsrl` library behind the command line: the experiment runner, the
//! methods (learner + detector + adapter presets) and built-in experiments.
#![warn(missing_docs)]

pub mod experiment;
