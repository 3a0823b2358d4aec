//! Offline work on the model: closed-loop simulation, gain scheduling, the grey wolf optimiser
//! and tuning, comparisons with the paper's tables, and the plots and files every run writes.

pub mod benchmark_functions;
pub mod cli;
pub mod commands;
pub mod compare;
pub mod gwo;
pub mod output;
pub mod plots;
pub mod schedule;
pub mod simulation;
pub mod table;
pub mod tuning;

pub use schedule::{load_fuzzy_config, scheduled_gains, GainSchedule};
pub use simulation::{simulate, SimulationRun, SimulationSetup};
