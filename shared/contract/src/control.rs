//! What the controller answers for one state: the torque and what produced it. Its wire form is
//! [`crate::wire::TorqueSample`]; the offline loop and the supervisor both turn it into a
//! [`crate::TraceRow`] with [`crate::TraceRow::of_cycle`].

use crate::gains::GainSet;

/// What one control period produces.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlOutput {
    pub tau: [f64; 2],
    pub sigma: [f64; 2],
    /// e = V_d − V (eq. 24).
    pub e: [f64; 2],
    pub v_d: [f64; 2],
    pub lyapunov: f64,
    pub gains: GainSet,
}

impl ControlOutput {
    pub fn is_finite(&self) -> bool {
        self.tau
            .iter()
            .chain(self.sigma.iter())
            .all(|x| x.is_finite())
    }
}
