//! Offline work on the model: closed-loop simulation, the grey wolf optimiser, comparisons with
//! the paper's tables, and the plots and files every run writes.

pub mod simulation;

pub use simulation::{simulate, SimulationRun, SimulationSetup};
