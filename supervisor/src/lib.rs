//! The supervisor: launches and watches the process graph, measures timing, records MCAP, hands
//! over gain sets and writes the run folder.

pub mod handover;
pub mod launch;
pub mod live;
pub mod recorder;
pub mod run;
pub mod soak;
pub mod timing;
