//! One module per subcommand.

pub mod bench;
pub mod conv;
pub mod detect;
pub mod env;
pub mod eval;
pub mod run;
pub mod stat;
pub mod train;
