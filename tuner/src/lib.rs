//! Offline work on the model: closed-loop simulation, the grey wolf optimiser, comparisons with
//! the paper's tables, and the plots and files every run writes.

pub mod benchmark_functions;
pub mod cli;
pub mod gwo;
pub mod output;
pub mod plots;
pub mod simulation;
pub mod table;

pub use simulation::{simulate, SimulationRun, SimulationSetup};
