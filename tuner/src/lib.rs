//! Offline work on the model: closed-loop simulation, gain scheduling, the grey wolf optimiser
//! and tuning, comparisons with the paper's tables, sweeps and replay. The `tuner` binary (tuner/cli) is its command line.

pub mod batch;
pub mod benchmark_functions;
pub mod commands;
pub mod compare;
pub mod gwo;
pub mod replay;
pub mod simulation;
pub mod sweep;
pub mod table;
pub mod tuning;

pub use batch::{simulate_batch, simulate_batch_while, BatchMetrics};
pub use controller::schedule::{load_fuzzy_config, scheduled_gains, GainSchedule};
/// The figures every run writes; they live with the run outputs the supervisor shares.
pub use output::plots;
pub use simulation::{simulate, simulate_while, Continue, SimulationRun, SimulationSetup};
