//! What the two binaries that run the loop, `tuner sim` and `supervisor run`, share around it:
//! the flags that choose a run, its folder, the report/trace/plot files in it and the summary
//! printed after it, and the readers of a run folder (report, trace, run.mcap) that `supervisor
//! soak`, `tuner replay` and the end-to-end tests share.
//!
//! Behind the cargo feature `output`, which only those binaries' crates enable, so that the
//! `plant` and `controller` crates, whose code the real-time processes run, link neither
//! `plotters` nor the font libraries.

pub mod args;
pub mod folder;
pub mod plots;
pub mod run_folder;
pub mod summary;

pub use args::{gains_from_flags, ControllerCommandArgs, RunArgs, SchedulerArgs};
pub use folder::{run_directory, write_run, OutputOptions, RunFiles};
pub use summary::{optional_seconds, print_faults, print_summary};
