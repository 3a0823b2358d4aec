//! What the two commands that run the loop, `tuner sim` and `supervisor run`, write around it:
//! a run's folder, the report/trace/plot files in it and the summary printed after it, and the
//! readers of a run folder (report, trace, run.mcap) that `supervisor soak`, `tuner replay` and
//! the end-to-end tests share. The `plant` and `controller` crates, whose code the real-time
//! processes run, do not depend on it, so they link neither `plotters` nor the font code.

pub mod plots;
pub mod run_folder;
pub mod summary;

pub use run_folder::write::{run_directory, write_run, OutputOptions, RunFiles};
pub use summary::{micros, optional_seconds, print_faults, print_summary};
