//! Control of the car-like robot's linear and steering velocities: the synergetic laws of the
//! paper's sec. 3, baselines, and (module `fuzzy`) the interval type-2 fuzzy gain scheduler of
//! sec. 5. Pure computation, shared by the controller process and the offline simulation.

pub mod fuzzy;
pub mod lanes;
pub mod law;
pub mod schedule;

pub use law::{
    lyapunov, reference_at, synergetic_law, validate_gains, velocity_error, ControlOutput,
    Controller, LawKind, MacroVariable, ReferenceAt, ReferenceMemo,
};
pub use schedule::{load_fuzzy_config, scheduled_gains, GainSchedule};
