//! The flags of `supervisor run`, `soak` and `gains`, each command's resolved once into the
//! plain plan supervisor-core takes ([`RunPlan`](supervisor_core::run::RunPlan),
//! [`SoakPlan`](supervisor_core::soak::SoakPlan),
//! [`GainsRequest`](supervisor_core::handover::GainsRequest)). What cannot be resolved is a
//! [`ConfigError`](contract::ConfigError) naming the flag (exit 2).

pub mod gains;
pub mod live;
pub mod run;
pub mod soak;
