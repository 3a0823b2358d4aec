//! The control laws: the paper's synergetic law (eq. 27) sampled at h, its exact discrete
//! counterpart, and the PI and sliding-mode baselines. Pure functions of plain data.

pub use contract::gains::validate_gains;
pub use contract::{ControlOutput, LawKind};
use contract::{FieldError, GainSet, Reference, Scenario};
use plant::{
    integrate_zoh, Angle, Dynamics, ModelConstants, RobotParameters, RobotState, SinCosCache,
    Steering,
};

/// V_d and V̇_d at one step (eq. 24's reference and its derivative).
pub type ReferenceAt = ([f64; 2], [f64; 2]);

/// The references controllers asked for, by the reference's bits, the period and the step:
/// runs of one scenario stepped together (the batched loop's lanes) share one libm call a
/// period instead of one each. A run that starts while others are under way is at another
/// step; the entries are kept by step (modulo [`ReferenceMemo::ENTRIES`]) so that it does not
/// evict theirs. The same bits as asking each run's reference.
#[derive(Debug, Clone, Copy, Default)]
pub struct ReferenceMemo {
    entries: [Option<(Reference, u64, u64, ReferenceAt)>; ReferenceMemo::ENTRIES],
}

impl ReferenceMemo {
    pub const ENTRIES: usize = 8;

    /// [`Controller::reference_at`] of `controller` at `step`.
    #[inline]
    pub fn at(&mut self, controller: &Controller, step: u64) -> ReferenceAt {
        let (reference, dt) = (&controller.reference, controller.dt);
        let entry = &mut self.entries[step as usize % Self::ENTRIES];
        if let Some((r, h, k, value)) = entry {
            if *k == step && *h == dt.to_bits() && r.same_bits(reference) {
                return *value;
            }
        }
        let value = reference_at(reference, dt, step);
        *entry = Some((*reference, dt.to_bits(), step, value));
        value
    }
}

/// V_d and V̇_d of `reference` at step k of period h (t = k·h): what
/// [`Controller::reference_at`] gives a controller with this reference and period.
#[inline]
pub fn reference_at(reference: &Reference, h: f64, step: u64) -> ReferenceAt {
    reference.value_and_derivative(step as f64 * h)
}

/// The macro variables σ = k∘e + I with I = ∫e (eq. 19), sampled as I_{k+1} = I_k + h·e_k.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MacroVariable {
    pub integral: [f64; 2],
}

impl MacroVariable {
    /// σ (eq. 19).
    #[inline]
    pub fn sigma(&self, k: [f64; 2], e: [f64; 2]) -> [f64; 2] {
        [
            k[0] * e[0] + self.integral[0],
            k[1] * e[1] + self.integral[1],
        ]
    }

    #[inline]
    pub fn advance(&mut self, h: f64, e: [f64; 2]) {
        self.integral[0] += h * e[0];
        self.integral[1] += h * e[1];
    }
}

/// e = V_d − V (eq. 24). With the sensed V it is what the law and the fuzzy scheduler see;
/// with the true V, what the fault monitor watches.
#[inline]
pub fn velocity_error(v_d: [f64; 2], v: [f64; 2]) -> [f64; 2] {
    [v_d[0] - v[0], v_d[1] - v[1]]
}

/// The Lyapunov function L = ½σᵀσ (eq. 28).
#[inline]
pub fn lyapunov(sigma: [f64; 2]) -> f64 {
    0.5 * (sigma[0] * sigma[0] + sigma[1] * sigma[1])
}

/// The synergetic law (eq. 27): τ = B⁻¹[e/k + σ/(k∘T) + V̇_d + AV].
#[inline]
pub fn synergetic_law(
    dynamics: &Dynamics,
    v: [f64; 2],
    e: [f64; 2],
    sigma: [f64; 2],
    v_d_dot: [f64; 2],
    gains: &GainSet,
) -> [f64; 2] {
    let accel = synergetic_acceleration(e, sigma, v_d_dot, gains.k(), gains.t());
    dynamics.torque_for(accel, v)
}

/// The acceleration eq. 27 asks of the robot: e/k + σ/(k∘T) + V̇_d, which τ = B⁻¹[… + AV]
/// produces.
#[inline(always)]
pub fn synergetic_acceleration(
    e: [f64; 2],
    sigma: [f64; 2],
    v_d_dot: [f64; 2],
    k: [f64; 2],
    t: [f64; 2],
) -> [f64; 2] {
    [
        e[0] / k[0] + sigma[0] / (k[0] * t[0]) + v_d_dot[0],
        e[1] / k[1] + sigma[1] / (k[1] * t[1]) + v_d_dot[1],
    ]
}

/// A controller: a law, its gains, its macro variables and the model it inverts.
#[derive(Debug, Clone)]
pub struct Controller {
    law: LawKind,
    gains: GainSet,
    params: RobotParameters,
    /// The parameter combinations of M, V_m and N, computed once (six divisions a period
    /// otherwise).
    constants: ModelConstants,
    reference: Reference,
    dt: f64,
    macro_variable: MacroVariable,
    /// The old k of a bumpless handover, applied once the period's error is known.
    pending_bumpless: Option<[f64; 2]>,
    /// Sliding-mode reaching rate η = k∘r/T (see [`Controller::compute`]).
    reference_scale: [f64; 2],
    /// Step and error of the previous period: the integral advances by the periods that really
    /// passed, so a controller that skips stale states in realtime mode still integrates right.
    previous: Option<(u64, [f64; 2])>,
    /// The measured ψ with the sine and cosine the last period's law took of it.
    psi: Option<Angle>,
    /// The anchor of ψ's [`plant::sin_cos`], kept from period to period.
    steering_trig: SinCosCache,
}

impl Controller {
    pub fn new(law: LawKind, gains: GainSet, scenario: &Scenario) -> Result<Self, FieldError> {
        validate_gains(law, &gains, scenario.dt_s)?;
        let scale = scenario.reference.scale();
        // The model the law inverts: the plant's own parameters unless the scenario says the
        // law's model is off (a sweep's draw).
        let params = RobotParameters::from(&scenario.modelled_plant());
        Ok(Self {
            law,
            gains,
            params,
            constants: ModelConstants::new(&params),
            reference: scenario.reference,
            dt: scenario.dt_s,
            macro_variable: MacroVariable::default(),
            pending_bumpless: None,
            previous: None,
            psi: None,
            steering_trig: SinCosCache::default(),
            reference_scale: [
                if scale[0] > 0.0 { scale[0] } else { 1.0 },
                if scale[1] > 0.0 { scale[1] } else { 1.0 },
            ],
        })
    }

    pub fn law(&self) -> LawKind {
        self.law
    }

    pub fn gains(&self) -> GainSet {
        self.gains
    }

    /// Takes a new gain set at the next period boundary. With `bumpless`, the integral is
    /// re-initialised so that σ does not jump; an invalid set is refused and the old one kept.
    pub fn set_gains(
        &mut self,
        gains: GainSet,
        bumpless: bool,
    ) -> Result<(), contract::gains::GainRefusal> {
        validate_gains(self.law, &gains, self.dt)?;
        if bumpless {
            let old = self.pending_bumpless.unwrap_or(self.gains.k());
            self.pending_bumpless = Some(old);
        }
        self.gains = gains;
        Ok(())
    }

    /// The measured ψ of the last [`compute`](Self::compute), with the sine and cosine its law
    /// took of it (`sc` and `smc`; `None` for the others). A caller integrating the plant from
    /// the same ψ may take them instead of computing them again: they are its bits.
    pub fn steering_angle(&self) -> Option<Angle> {
        self.psi
    }

    /// [`Steering`] at the measured ψ, kept for [`steering_angle`](Self::steering_angle).
    #[inline]
    fn steering(&mut self, psi: f64) -> Steering {
        let angle = self.steering_trig.angle(psi);
        self.psi = Some(angle);
        Steering::from_sin_cos(angle.sin, angle.cos)
    }

    /// V_d and V̇_d at step k (t = k·h).
    #[inline]
    pub fn reference_at(&self, step: u64) -> ReferenceAt {
        reference_at(&self.reference, self.dt, step)
    }

    /// One period at step k (t = k·h) from the measured state.
    pub fn compute(&mut self, step: u64, state: &RobotState) -> ControlOutput {
        let reference = self.reference_at(step);
        self.compute_with_reference(step, state, reference)
    }

    /// [`compute`](Self::compute) with `reference`, which is [`reference_at`](Self::reference_at)
    /// `step` (from a [`ReferenceMemo`]).
    pub fn compute_with_reference(
        &mut self,
        step: u64,
        state: &RobotState,
        (v_d, v_d_dot): ReferenceAt,
    ) -> ControlOutput {
        self.psi = None;
        let v = state.v;
        let e = velocity_error(v_d, v);
        let k = self.gains.k();
        if let Some((step0, e0)) = self.previous {
            let periods = step.saturating_sub(step0) as f64;
            self.macro_variable.advance(periods * self.dt, e0);
        }
        if let Some(k_old) = self.pending_bumpless.take() {
            // σ = k_new e + I_new = k_old e + I_old.
            self.macro_variable.integral[0] += (k_old[0] - k[0]) * e[0];
            self.macro_variable.integral[1] += (k_old[1] - k[1]) * e[1];
        }
        let sigma = self.macro_variable.sigma(k, e);
        let tau = match self.law {
            LawKind::Sc => {
                let steering = self.steering(state.q[3]);
                let dynamics = Dynamics::with_constants(&self.constants, steering, v[1]);
                synergetic_law(&dynamics, v, e, sigma, v_d_dot, &self.gains)
            }
            LawKind::ScDiscrete => self.discrete_synergetic(step, state, e, sigma),
            LawKind::Pi => {
                // The nominal closed loop of eq. 27 without feedforward or model:
                // τ = B(0)⁻¹[(1/k + 1/T)∘e + I/(k∘T)].
                let t_ = self.gains.t();
                let i = self.macro_variable.integral;
                let accel = [
                    (1.0 / k[0] + 1.0 / t_[0]) * e[0] + i[0] / (k[0] * t_[0]),
                    (1.0 / k[1] + 1.0 / t_[1]) * e[1] + i[1] / (k[1] * t_[1]),
                ];
                Dynamics::with_constants(&self.constants, Steering::new(0.0), 0.0)
                    .torque_for(accel, [0.0; 2])
            }
            LawKind::Smc => {
                // ṡ = kė + e = −η sign(s), with η = k∘r/T so that from an error of the size of
                // the reference it reaches as fast as the synergetic law starts.
                let t_ = self.gains.t();
                let eta = [
                    k[0] * self.reference_scale[0] / t_[0],
                    k[1] * self.reference_scale[1] / t_[1],
                ];
                let accel = [
                    v_d_dot[0] + (e[0] + eta[0] * sign(sigma[0])) / k[0],
                    v_d_dot[1] + (e[1] + eta[1] * sign(sigma[1])) / k[1],
                ];
                let steering = self.steering(state.q[3]);
                Dynamics::with_constants(&self.constants, steering, v[1]).torque_for(accel, v)
            }
        };
        self.previous = Some((step, e));
        ControlOutput {
            tau,
            sigma,
            e,
            v_d,
            lyapunov: lyapunov(sigma),
            gains: self.gains,
        }
    }

    /// σ_{k+1} = e^{−h/T}σ_k on the sampled nominal model: the period's ZOH-RK4 map, inverted
    /// for τ by Newton's method with the Jacobian h·B, which converges in a few iterations
    /// because the map is affine in τ up to O(h²).
    fn discrete_synergetic(
        &self,
        step: u64,
        state: &RobotState,
        e: [f64; 2],
        sigma: [f64; 2],
    ) -> [f64; 2] {
        let h = self.dt;
        let (k, t_) = (self.gains.k(), self.gains.t());
        let t = step as f64 * h;
        let rho = [(-h / t_[0]).exp(), (-h / t_[1]).exp()];
        let mut next = self.macro_variable;
        next.advance(h, e);
        let integral_next = next.integral;
        let e_next = [
            (rho[0] * sigma[0] - integral_next[0]) / k[0],
            (rho[1] * sigma[1] - integral_next[1]) / k[1],
        ];
        let v_d_next = self.reference.value(t + h);
        let target = [v_d_next[0] - e_next[0], v_d_next[1] - e_next[1]];
        let dynamics =
            Dynamics::with_constants(&self.constants, Steering::new(state.q[3]), state.v[1]);
        let hb = dynamics.input_gain() * h;
        let mut tau = dynamics.torque_for(
            [(target[0] - state.v[0]) / h, (target[1] - state.v[1]) / h],
            state.v,
        );
        for _ in 0..6 {
            let reached = integrate_zoh(&self.params, state, tau, t, h, |_| [0.0; 2]).v;
            let residual = [target[0] - reached[0], target[1] - reached[1]];
            let delta = plant::solve_2x2(&hb, &residual.into());
            tau[0] += delta[0];
            tau[1] += delta[1];
            let size = 1.0 + target[0].abs().max(target[1].abs());
            if residual[0].abs().max(residual[1].abs()) < 1e-15 * size {
                break;
            }
        }
        tau
    }
}

#[inline]
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slalom() -> Scenario {
        Scenario::resolve("slalom").unwrap()
    }

    #[test]
    fn sc_refuses_t_below_half_h_with_a_hint() {
        let err =
            validate_gains(LawKind::Sc, &GainSet::new(10.0, 10.0, 0.0002, 0.1), 1e-3).unwrap_err();
        assert_eq!(err.field, contract::gains::GainField::T1);
        assert!(err.to_string().contains("sc-discrete"), "{err}");
        assert!(validate_gains(
            LawKind::ScDiscrete,
            &GainSet::new(10.0, 10.0, 0.0002, 0.1),
            1e-3
        )
        .is_ok());
        for bad in [f64::NAN, f64::INFINITY, 0.0, -1.0] {
            for law in LawKind::ALL {
                assert!(validate_gains(law, &GainSet::new(10.0, bad, 0.1, 0.1), 1e-3).is_err());
            }
        }
    }

    #[test]
    fn refused_gains_leave_the_old_set_in_place() {
        let mut c =
            Controller::new(LawKind::Sc, GainSet::new(10.0, 10.0, 0.1, 0.1), &slalom()).unwrap();
        assert!(c
            .set_gains(GainSet::new(10.0, f64::NAN, 0.1, 0.1), true)
            .is_err());
        assert_eq!(c.gains(), GainSet::new(10.0, 10.0, 0.1, 0.1));
    }

    #[test]
    fn bumpless_handover_keeps_sigma_continuous() {
        let scenario = slalom();
        let mut c =
            Controller::new(LawKind::Sc, GainSet::new(10.0, 10.0, 0.1, 0.1), &scenario).unwrap();
        let state = RobotState {
            q: [0.0, 0.0, 0.0, 0.1, 0.0],
            v: [0.4, 0.2],
        };
        c.compute(0, &state);
        // What σ would be at step 1 with the old gains.
        let mut probe = c.clone();
        let sigma_old = probe.compute(1, &state).sigma;
        c.set_gains(GainSet::new(50.0, 3.0, 0.05, 0.2), true)
            .unwrap();
        let sigma_new = c.compute(1, &state).sigma;
        for i in 0..2 {
            assert!(
                (sigma_old[i] - sigma_new[i]).abs() < 1e-12,
                "{sigma_old:?} vs {sigma_new:?}"
            );
        }
    }
}
