//! Physics faults acting inside the plant (see [`contract::faults`]), and the plant's fail-safe.
//!
//! Pure: the plant process and `tuner sim` run the same code, which is what makes a fault plan
//! run in lockstep give the same trace as `tuner sim --faults`.

use crate::{safe_torque, Plant};
use contract::faults::{DisturbanceShape, Fault, MAX_TORQUE_DELAY_S};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;

/// The physics faults of a run: what they add to d, to the sensed velocities and to the
/// actuators' torque.
#[derive(Debug, Clone, Default)]
pub struct PhysicsFaults {
    faults: Vec<Fault>,
    dt: f64,
    /// The torques commanded in the last periods, a ring (newest at `head`), for `delay-torque`;
    /// sized at start-up so the loop never allocates.
    commanded: Vec<[f64; 2]>,
    head: usize,
    filled: usize,
}

impl PhysicsFaults {
    /// Takes the physics faults of `faults` (process faults are the supervisor's).
    pub fn new(faults: &[Fault], dt: f64) -> Self {
        let faults: Vec<Fault> = faults.iter().filter(|f| f.is_physics()).copied().collect();
        let longest_delay = faults
            .iter()
            .filter_map(|f| match *f {
                Fault::DelayTorque { delay_s, .. } => Some(delay_s.min(MAX_TORQUE_DELAY_S)),
                _ => None,
            })
            .fold(0.0, f64::max);
        let history = if longest_delay > 0.0 {
            delay_cycles(longest_delay, dt) + 1
        } else {
            0
        };
        Self {
            faults,
            dt,
            commanded: vec![[0.0; 2]; history],
            head: 0,
            filled: 0,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }

    /// Whether any fault adds to d ([`PhysicsFaults::disturbance`] is zero otherwise).
    pub fn disturbs(&self) -> bool {
        self.faults
            .iter()
            .any(|f| matches!(f, Fault::Disturbance { .. }))
    }

    /// The faults' extra disturbance d at t (eq. 14), added to the scenario's own.
    #[inline]
    pub fn disturbance(&self, t: f64) -> [f64; 2] {
        let mut d = [0.0; 2];
        for fault in &self.faults {
            if let Fault::Disturbance {
                at_s, shape, value, ..
            } = *fault
            {
                if !fault.active_at(t) {
                    continue;
                }
                let add = match shape {
                    DisturbanceShape::Paper => {
                        let (s, c) = (PI * t).sin_cos();
                        [value[0] * s, value[1] * c]
                    }
                    DisturbanceShape::Step | DisturbanceShape::Impulse => value,
                    DisturbanceShape::Ramp => [value[0] * (t - at_s), value[1] * (t - at_s)],
                };
                d[0] += add[0];
                d[1] += add[1];
            }
        }
        d
    }

    /// The velocities [v, ψ̇] the sensors report at period `step` (t = step·h): the true ones
    /// with the active noise and bias. Noise depends only on (seed, step).
    #[inline]
    pub fn sense(&self, step: u64, v: [f64; 2]) -> [f64; 2] {
        let t = step as f64 * self.dt;
        let mut sensed = v;
        for fault in &self.faults {
            if !fault.active_at(t) {
                continue;
            }
            match *fault {
                Fault::SensorBias { value, .. } => {
                    sensed[0] += value[0];
                    sensed[1] += value[1];
                }
                Fault::SensorNoise { std, seed, .. } => {
                    let mut rng = ChaCha8Rng::seed_from_u64(seed);
                    rng.set_stream(step);
                    for (s, sd) in sensed.iter_mut().zip(std) {
                        let z: f64 = StandardNormal.sample(&mut rng);
                        *s += sd * z;
                    }
                }
                _ => {}
            }
        }
        sensed
    }

    /// Whether the torque sample answering the state at t is lost (`drop-torque`).
    #[inline]
    pub fn torque_lost(&self, t: f64) -> bool {
        self.faults
            .iter()
            .any(|f| matches!(f, Fault::DropTorque { .. }) && f.active_at(t))
    }

    /// The torque the actuators apply over the period starting at t when `tau` is commanded:
    /// delayed, then through the dead band, then saturated.
    #[inline]
    pub fn actuate(&mut self, t: f64, tau: [f64; 2]) -> [f64; 2] {
        if !self.commanded.is_empty() {
            // A compare, not `%`: an integer division every period was 4 % of a delayed run.
            self.head = if self.head + 1 == self.commanded.len() {
                0
            } else {
                self.head + 1
            };
            self.commanded[self.head] = tau;
            self.filled = (self.filled + 1).min(self.commanded.len());
        }
        let mut out = tau;
        for fault in &self.faults {
            if !fault.active_at(t) {
                continue;
            }
            if let Fault::DelayTorque { delay_s, .. } = *fault {
                out = self.commanded_ago(delay_cycles(delay_s, self.dt));
            }
        }
        for fault in &self.faults {
            if !fault.active_at(t) {
                continue;
            }
            match *fault {
                Fault::TorqueDeadband { width, .. } => {
                    for (o, w) in out.iter_mut().zip(width) {
                        if o.abs() < w {
                            *o = 0.0;
                        }
                    }
                }
                Fault::TorqueSaturation { limit, .. } => {
                    for (o, l) in out.iter_mut().zip(limit) {
                        *o = o.clamp(-l, l);
                    }
                }
                _ => {}
            }
        }
        out
    }

    /// The torque commanded `n` periods ago (the oldest kept, early in the run).
    fn commanded_ago(&self, n: usize) -> [f64; 2] {
        let n = n.min(self.filled.saturating_sub(1));
        let len = self.commanded.len();
        // head + len − n lies in [head + 1, head + len]: at most one wrap.
        let i = self.head + len - n;
        self.commanded[if i >= len { i - len } else { i }]
    }
}

fn delay_cycles(delay_s: f64, dt: f64) -> usize {
    (delay_s / dt).round().max(1.0) as usize
}

/// A change of the fail-safe's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailSafeChange {
    None,
    /// Torque was missing for this many cycles: the plant brakes.
    Entered(u32),
    /// Fresh torque: normal control resumes.
    Exited,
}

/// The plant's own protection: it holds the last torque (zero-order hold) while torque samples
/// are missing, and after `after` missing cycles in a row brakes with [`safe_torque`] until a
/// fresh one arrives.
#[derive(Debug, Clone)]
pub struct FailSafe {
    after: u32,
    missing: u32,
    active: bool,
    held: [f64; 2],
}

impl FailSafe {
    pub fn new(after: u32) -> Self {
        Self {
            after: after.max(1),
            missing: 0,
            active: false,
            held: [0.0; 2],
        }
    }

    pub fn is_active(&self) -> bool {
        self.active
    }

    /// A torque arrived. A non-finite one is never actuated: it counts as missing.
    pub fn fresh(&mut self, tau: [f64; 2]) -> FailSafeChange {
        if !(tau[0].is_finite() && tau[1].is_finite()) {
            return self.missing();
        }
        self.missing = 0;
        self.held = tau;
        if self.active {
            self.active = false;
            FailSafeChange::Exited
        } else {
            FailSafeChange::None
        }
    }

    /// A cycle passed without torque.
    pub fn missing(&mut self) -> FailSafeChange {
        self.missing = self.missing.saturating_add(1);
        if !self.active && self.missing >= self.after {
            self.active = true;
            FailSafeChange::Entered(self.missing)
        } else {
            FailSafeChange::None
        }
    }

    /// The torque to command for the coming period.
    #[inline]
    pub fn torque(&self, plant: &Plant) -> [f64; 2] {
        if self.active {
            safe_torque(plant.parameters(), &plant.state())
        } else {
            self.held
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn faults(text: &str) -> PhysicsFaults {
        let plan: contract::faults::FaultPlan = toml::from_str(text).unwrap();
        PhysicsFaults::new(&plan.fault, 1e-3)
    }

    #[test]
    fn disturbance_shapes_switch_on_and_off() {
        let f = faults(
            "[[fault]]\nat_s = 1.0\nkind = \"disturbance\"\nshape = \"step\"\nvalue = [2.0, 0.0]\nduration_s = 1.0\n\
             [[fault]]\nat_s = 3.0\nkind = \"disturbance\"\nshape = \"ramp\"\nvalue = [0.0, -1.0]\n",
        );
        assert_eq!(f.disturbance(0.5), [0.0, 0.0]);
        assert_eq!(f.disturbance(1.5), [2.0, 0.0]);
        assert_eq!(f.disturbance(2.0), [0.0, 0.0]);
        assert_eq!(f.disturbance(5.0), [0.0, -2.0]);
    }

    #[test]
    fn sensors_see_bias_and_reproducible_noise() {
        let f = faults(
            "[[fault]]\nat_s = 0.0\nkind = \"sensor-bias\"\nvalue = [0.1, 0.0]\n\
             [[fault]]\nat_s = 0.0\nkind = \"sensor-noise\"\nstd = [0.0, 0.5]\nseed = 3\n",
        );
        let a = f.sense(7, [1.0, 1.0]);
        assert_eq!(a[0], 1.1);
        assert_ne!(a[1], 1.0);
        assert_eq!(f.sense(7, [1.0, 1.0]), a);
        assert_ne!(f.sense(8, [1.0, 1.0]), a);
    }

    #[test]
    fn actuators_delay_then_deadband_then_saturate() {
        let mut f = faults(
            "[[fault]]\nat_s = 0.005\nkind = \"delay-torque\"\ndelay_s = 0.002\nduration_s = 0.01\n\
             [[fault]]\nat_s = 0.0\nkind = \"torque-deadband\"\nwidth = [0.5, 0.0]\n\
             [[fault]]\nat_s = 0.0\nkind = \"torque-saturation\"\nlimit = [10.0, 10.0]\n",
        );
        let mut out = Vec::new();
        for k in 0..8 {
            out.push(f.actuate(k as f64 * 1e-3, [k as f64, 100.0])[0]);
        }
        // k = 0: inside the dead band; 5, 6, 7: the torque of two periods before.
        assert_eq!(out, [0.0, 1.0, 2.0, 3.0, 4.0, 3.0, 4.0, 5.0]);
        assert_eq!(f.actuate(0.0, [0.0, 100.0])[1], 10.0);
    }

    #[test]
    fn drop_torque_loses_samples_for_its_duration() {
        let f = faults("[[fault]]\nat_s = 1.0\nkind = \"drop-torque\"\nduration_s = 0.05\n");
        assert!(!f.torque_lost(0.999));
        assert!(f.torque_lost(1.0) && f.torque_lost(1.049));
        assert!(!f.torque_lost(1.05));
    }

    #[test]
    fn fail_safe_brakes_after_missing_cycles_and_resumes_on_fresh_torque() {
        let mut fs = FailSafe::new(3);
        assert_eq!(fs.fresh([1.0, 2.0]), FailSafeChange::None);
        assert_eq!(fs.missing(), FailSafeChange::None);
        assert_eq!(fs.missing(), FailSafeChange::None);
        assert_eq!(fs.missing(), FailSafeChange::Entered(3));
        assert!(fs.is_active());
        assert_eq!(fs.fresh([f64::NAN, 0.0]), FailSafeChange::None);
        assert!(fs.is_active());
        assert_eq!(fs.fresh([1.0, 2.0]), FailSafeChange::Exited);
        assert!(!fs.is_active());
    }
}
