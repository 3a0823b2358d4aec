//! The car-like mobile robot as a sampled plant: the model of the paper's sec. 2 with the gaps
//! of docs/DESIGN.md §2 filled, a zero-order hold on the torque, RK4 integration, disturbances,
//! steering and torque limits, and detection of the steering singularity.
//!
//! Pure computation: the plant process and the offline simulation both drive [`Plant`].

pub mod disturbance;
pub mod faults;
pub mod lanes;
pub mod model;

pub use disturbance::Disturbance;
pub use faults::{FailSafe, FailSafeChange, PhysicsFaults};
pub use model::{
    distance_to_singularity, integrate_zoh, sin_cos, solve_2x2, state_derivative,
    zoh_stage_disturbances, Angle, Dynamics, ModelConstants, RobotParameters, RobotState,
    SinCosCache, Steering, RK4_SUBSTEPS,
};

use contract::{PlantOptions, Scenario};

/// Missing torque cycles after which the plant brakes (the plant process's default).
pub const DEFAULT_FAILSAFE_AFTER: u32 = 3;

/// Time constant of the fail-safe brake (s).
pub const SAFE_BRAKE_TIME_S: f64 = 0.5;

/// The torque the plant applies on its own when the controller falls silent: it brings both
/// velocities to rest with time constant [`SAFE_BRAKE_TIME_S`] (τ = B⁻¹(−V/τ_b + AV)).
#[inline]
pub fn safe_torque(params: &RobotParameters, state: &RobotState) -> [f64; 2] {
    let dynamics = Dynamics::at(params, Steering::new(state.q[3]), state.v[1]);
    let accel = [
        -state.v[0] / SAFE_BRAKE_TIME_S,
        -state.v[1] / SAFE_BRAKE_TIME_S,
    ];
    dynamics.torque_for(accel, state.v)
}

/// Why the plant refused to go on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantStop {
    #[error("singular: steering angle ψ = {psi:.4} rad is within {margin} rad of π/2 + nπ at t = {t_s:.3} s; the model loses controllability there (docs/DESIGN.md §2)")]
    Singular { t_s: f64, psi: f64, margin: f64 },
    #[error("diverged at t = {t_s:.3} s: {reason}")]
    Diverged { t_s: f64, reason: String },
}

impl PlantStop {
    /// The run's outcome when the plant refuses to go on: the one mapping that `tuner sim` and
    /// the supervisor both report.
    pub fn outcome(&self) -> contract::Outcome {
        let (status, t_s) = match self {
            PlantStop::Singular { t_s, .. } => (contract::Status::Singular, *t_s),
            PlantStop::Diverged { t_s, .. } => (contract::Status::Diverged, *t_s),
        };
        contract::Outcome {
            status,
            message: self.to_string(),
            t_s,
        }
    }
}

/// What the plant publishes each period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantSample {
    pub step: u64,
    pub t_s: f64,
    pub state: RobotState,
    /// The velocities [v, ψ̇] the sensors report (the true ones unless a sensor fault acts).
    pub sensed_v: [f64; 2],
    /// The disturbance acting at t.
    pub d: [f64; 2],
}

impl PlantSample {
    /// The state as the controller sees it: true pose, sensed velocities.
    pub fn sensed(&self) -> RobotState {
        RobotState {
            q: self.state.q,
            v: self.sensed_v,
        }
    }
}

/// The sampled plant.
#[derive(Debug, Clone)]
pub struct Plant {
    params: RobotParameters,
    options: PlantOptions,
    disturbance: Disturbance,
    faults: PhysicsFaults,
    dt: f64,
    step: u64,
    state: RobotState,
}

impl Plant {
    pub fn new(scenario: &Scenario) -> Self {
        let mut disturbance = Disturbance::new(&scenario.disturbance);
        disturbance.begin_period(0);
        Self {
            params: RobotParameters::from(&scenario.plant),
            options: scenario.plant,
            disturbance,
            faults: PhysicsFaults::new(&scenario.fault, scenario.dt_s),
            dt: scenario.dt_s,
            step: 0,
            state: RobotState {
                q: scenario.initial.q,
                v: scenario.initial.v,
            },
        }
    }

    pub fn parameters(&self) -> &RobotParameters {
        &self.params
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    pub fn step_index(&self) -> u64 {
        self.step
    }

    /// t = k·h, computed from the index so it never drifts.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.dt
    }

    pub fn state(&self) -> RobotState {
        self.state
    }

    pub fn sample(&self) -> PlantSample {
        let mut sample = self.sample_without_disturbance();
        sample.d = self.disturbance_at(sample.t_s);
        sample
    }

    /// [`Plant::sample`] with `d` left at zero, for a caller that does not read it (the offline
    /// loop without a trace): d(t) of eq. 43 costs a libm call a period.
    #[inline]
    pub fn sample_without_disturbance(&self) -> PlantSample {
        PlantSample {
            step: self.step,
            t_s: self.time(),
            state: self.state,
            sensed_v: self.faults.sense(self.step, self.state.v),
            d: [0.0; 2],
        }
    }

    /// d(t): the scenario's disturbances and the faults' (eq. 14).
    #[inline]
    fn disturbance_at(&self, t: f64) -> [f64; 2] {
        let (a, b) = (self.disturbance.at(t), self.faults.disturbance(t));
        [a[0] + b[0], a[1] + b[1]]
    }

    /// Whether the torque answering the current state is lost on its way (`drop-torque`).
    pub fn torque_lost(&self) -> bool {
        self.faults.torque_lost(self.time())
    }

    /// The torque the actuators can produce (the optional torque limit).
    #[inline]
    pub fn saturate(&self, tau: [f64; 2]) -> [f64; 2] {
        saturate(&self.options, tau)
    }

    /// Advances one period with τ held. On error the state is left at the last good value.
    ///
    /// [`Plant::actuate`], the period's integration, then [`Plant::complete_step`]: an
    /// integrator that advances several plants at once calls the two halves around its own.
    pub fn step(&mut self, tau: [f64; 2]) -> Result<(), PlantStop> {
        let tau = self.actuate(tau)?;
        let next = self.integrate(tau);
        self.complete_step(next)
    }

    /// The state at the end of the coming period with the actuators holding `tau`
    /// ([`integrate_zoh`]), the plant left as it is.
    #[inline]
    pub fn integrate(&self, tau: [f64; 2]) -> RobotState {
        integrate_zoh(&self.params, &self.state, tau, self.time(), self.dt, |t| {
            self.disturbance_at(t)
        })
    }

    /// The first half of [`Plant::step`]: the torque the actuators hold over the coming period
    /// when `tau` is commanded (faults, then the torque limit), or the refusal of a non-finite
    /// one.
    #[inline]
    pub fn actuate(&mut self, tau: [f64; 2]) -> Result<[f64; 2], PlantStop> {
        let t0 = self.time();
        if !(tau[0].is_finite() && tau[1].is_finite()) {
            return Err(PlantStop::Diverged {
                t_s: t0,
                reason: format!("non-finite torque {tau:?} refused"),
            });
        }
        let tau = self.faults.actuate(t0, tau);
        Ok(self.saturate(tau))
    }

    /// Whether d can be other than zero: without disturbance terms and disturbing faults,
    /// [`Plant::stage_disturbances`] is +0 throughout, and an integrator may take it as that.
    pub fn is_disturbed(&self) -> bool {
        !self.disturbance.is_empty() || self.faults.disturbs()
    }

    /// d at the RK4 stage times of the coming period ([`zoh_stage_disturbances`]).
    #[inline]
    pub fn stage_disturbances(&self) -> [[[f64; 2]; 3]; RK4_SUBSTEPS as usize] {
        zoh_stage_disturbances(self.time(), self.dt, |t| self.disturbance_at(t))
    }

    /// The second half of [`Plant::step`]: takes `next`, the integrated state at the period's
    /// end, through the steering limit and the divergence and singularity checks.
    #[inline]
    pub fn complete_step(&mut self, mut next: RobotState) -> Result<(), PlantStop> {
        let t1 = (self.step + 1) as f64 * self.dt;
        check_step(&self.options, t1, &mut next)?;
        self.state = next;
        self.step += 1;
        self.disturbance.begin_period(self.step);
        Ok(())
    }
}

/// τ through the actuators' optional torque limit.
#[inline]
pub fn saturate(options: &PlantOptions, tau: [f64; 2]) -> [f64; 2] {
    let mut out = tau;
    for (i, limit) in options.torque_limit.iter().enumerate() {
        if *limit > 0.0 {
            out[i] = out[i].clamp(-limit, *limit);
        }
    }
    out
}

/// The plant's checks of `next`, the integrated state at the end of a period that ends at t1:
/// the steering limit (a hard stop, applied to `next`), then divergence and the steering
/// singularity. [`Plant::complete_step`] and the batched offline loop both take a state
/// through it.
#[inline]
pub fn check_step(options: &PlantOptions, t1: f64, next: &mut RobotState) -> Result<(), PlantStop> {
    apply_steering_limit(options, next);
    if !next.is_finite() {
        return Err(PlantStop::Diverged {
            t_s: t1,
            reason: "the state became non-finite".into(),
        });
    }
    let speed_limit = options.divergence_speed;
    if next.v[0].abs() > speed_limit || next.v[1].abs() > speed_limit {
        return Err(PlantStop::Diverged {
            t_s: t1,
            reason: format!(
                "velocity {:?} exceeds divergence_speed = {speed_limit}",
                next.v
            ),
        });
    }
    if distance_to_singularity(next.q[3]) < options.singularity_margin {
        return Err(PlantStop::Singular {
            t_s: t1,
            psi: next.q[3],
            margin: options.singularity_margin,
        });
    }
    Ok(())
}

#[inline]
fn apply_steering_limit(options: &PlantOptions, s: &mut RobotState) {
    let limit = options.steering_limit;
    if limit > 0.0 && s.q[3].abs() > limit {
        let sign = s.q[3].signum();
        s.q[3] = sign * limit;
        if s.v[1] * sign > 0.0 {
            s.v[1] = 0.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slalom() -> Scenario {
        Scenario::resolve("slalom").unwrap()
    }

    #[test]
    fn torque_limit_saturates_each_channel() {
        let mut s = slalom();
        s.plant.torque_limit = [10.0, 0.0];
        let plant = Plant::new(&s);
        assert_eq!(plant.saturate([25.0, -300.0]), [10.0, -300.0]);
        assert_eq!(plant.saturate([-25.0, 1.0]), [-10.0, 1.0]);
    }

    #[test]
    fn steering_limit_is_a_hard_stop() {
        let mut s = slalom();
        s.plant.steering_limit = 0.3;
        let mut plant = Plant::new(&s);
        // Push the steering wheel outwards for a second: ψ stops at the limit, ψ̇ at zero.
        for _ in 0..1000 {
            plant.step([0.0, 1.0]).unwrap();
        }
        assert!(
            (plant.state().q[3] - 0.3).abs() < 1e-12,
            "{}",
            plant.state().q[3]
        );
        assert_eq!(plant.state().v[1], 0.0);
    }

    #[test]
    fn non_finite_torque_never_reaches_the_state() {
        let mut plant = Plant::new(&slalom());
        let before = plant.state();
        assert!(matches!(
            plant.step([f64::NAN, 0.0]),
            Err(PlantStop::Diverged { .. })
        ));
        assert_eq!(plant.state(), before);
        assert_eq!(plant.step_index(), 0);
    }

    #[test]
    fn safe_torque_brings_the_robot_to_rest() {
        let mut plant = Plant::new(&slalom());
        for _ in 0..500 {
            plant.step([300.0, 0.5]).unwrap();
        }
        let v0 = plant.state().v;
        assert!(v0[0] > 1.0);
        // Five seconds are ten brake time constants.
        for _ in 0..5000 {
            let tau = safe_torque(plant.parameters(), &plant.state());
            plant.step(tau).unwrap();
        }
        let v = plant.state().v;
        assert!(
            v[0].abs() < 1e-4 * v0[0].abs() && v[1].abs() < 1e-4 * v0[1].abs().max(1e-3),
            "{v:?} from {v0:?}"
        );
    }
}
