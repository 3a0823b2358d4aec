//! The binaries' edge, and the only library that sees a command-line parser: the run flags
//! that `tuner sim` and `supervisor run` share (each flattens them into its own command) and
//! their resolution, once, into the plain [`contract`] types the libraries take; logging set-up
//! and the exit code. Only the binary packages (`tuner`, `supervisor`) depend on it.

pub mod logging;
pub mod numbers;
pub mod run;

pub use numbers::whole;
pub use run::{gains_from_flags, ControllerCommandArgs, RunArgs, SchedulerArgs};
