//! Offline work on the model: closed-loop simulation, gain scheduling, the grey wolf optimiser
//! and tuning, comparisons with the paper's tables, sweeps and replay. The `tuner` binary
//! (tuner/cli) resolves its flags into each command's plain request and calls the command's
//! `run` here.

pub mod batch;
pub mod benchmark_functions;
pub mod compare;
pub mod contenders;
pub mod fuzzy_eval;
pub mod gwo;
pub mod gwo_benchmark;
pub mod gwo_command;
pub mod number_format;
pub mod paper_table;
pub mod progress;
pub mod replay;
pub mod risk;
pub mod robust;
pub mod sim_command;
pub mod simulation;
pub mod sweep;
pub mod table;
pub mod tuning;
pub mod tuning_files;
pub mod uncertainty;

pub use batch::{simulate_batch, simulate_batch_while, BatchMetrics};
pub use controller::schedule::{load_fuzzy_config, scheduled_gains, GainSchedule};
/// The figures every run writes; they live with the run outputs the supervisor shares.
pub use output::plots;
pub use simulation::{simulate, simulate_while, Continue, SimulationRun, SimulationSetup};
