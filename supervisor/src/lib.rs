//! The supervisor: launches and watches the process graph, measures timing, records MCAP, hands
//! over gain sets and writes the run folder.

pub mod child_process;
pub mod handover;
pub mod live;
pub mod recorder;
pub mod run;
pub mod soak;
pub mod timing;
