//! The pure contracts: what the processes, the tuner and the files agree on. Plain data and
//! its validation, with no iceoryx2 port and no OS call, so the offline simulation, the
//! processes and foreign readers of the files share them.
//!
//! - inputs: [`scenario`], [`gains`], [`faults`], [`law`], [`inputs`] (a run's resolved inputs),
//!   and [`config`] (TOML loading and the file/field errors they all return);
//! - results: [`metrics`] (eq. 31-34), [`report`] (report.json), [`trace`] (trace.csv) and
//!   [`control`] (one period's controller output);
//! - [`wire`]: the payloads that cross shared memory, `#[repr(C)]` and fixed in layout.

pub mod admission;
pub mod config;
pub mod control;
pub mod controller_env;
pub mod faults;
pub mod gains;
pub mod inputs;
pub mod law;
pub mod metrics;
pub mod report;
pub mod scenario;
pub mod trace;
pub mod wire;
