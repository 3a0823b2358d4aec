//! The synergetic law for [`LANES`] controllers at once, one per lane of structure-of-arrays
//! state, for the batched offline loop: [`Controller::compute_with_reference`] of the `sc` law
//! with fixed gains, every lane to the bit.
//!
//! Each lane performs the scalar law's IEEE operations in the scalar law's order (eq. 19, 24,
//! 27, 28, the model of eq. 13 inverted by [`torque_for_lanes`]); vector add, mul and div
//! round as their scalar forms do. The sine and cosine of ψ are the model's
//! ([`plant::sin_cos`]), as the scalar law takes them, with each lane's anchor kept.
//!
//! [`Controller::compute_with_reference`]: crate::Controller::compute_with_reference

// A loop over the lane index reads several lane arrays at the same index: that is the form the
// compiler vectorises.
#![allow(clippy::needless_range_loop)]

use crate::law::{lyapunov, synergetic_acceleration, velocity_error, MacroVariable};
use contract::{FieldError, GainSet, LawKind, Scenario};
use multiversion::multiversion;
use plant::lanes::{torque_for_lanes, LaneConstants, Lanes, SinCosLanes, LANES};
use plant::{ModelConstants, RobotParameters};

/// What the law gives each lane for one period.
#[derive(Debug, Clone, Copy, Default)]
pub struct LawLanes {
    pub tau: [Lanes; 2],
    /// e = V_d − V (eq. 24).
    pub e: [Lanes; 2],
    /// σ (eq. 19).
    pub sigma: [Lanes; 2],
    /// L = ½σᵀσ (eq. 28).
    pub lyapunov: Lanes,
    /// sin ψ and cos ψ of the measured ψ ([`plant::sin_cos`]): an integrator starting from the
    /// same ψ may take them.
    pub sin_psi: Lanes,
    pub cos_psi: Lanes,
}

/// The `sc` law's state in each lane: gains, macro variables (eq. 19) and the model it
/// inverts.
#[derive(Debug, Clone, Copy, Default)]
pub struct SynergeticLanes {
    model: LaneConstants,
    k: [Lanes; 2],
    t: [Lanes; 2],
    integral: [Lanes; 2],
    previous_e: [Lanes; 2],
    /// The integral's step h for the coming period: 0 before the first (nothing to
    /// integrate yet), h after it. The loop asks for consecutive steps only.
    h: Lanes,
    dt: Lanes,
    steering: SinCosLanes,
}

impl SynergeticLanes {
    /// Gives lane `lane` a fresh `sc` controller with fixed `gains` on `scenario`, refusing the
    /// gains [`Controller::new`](crate::Controller::new) refuses.
    pub fn start(
        &mut self,
        lane: usize,
        gains: GainSet,
        scenario: &Scenario,
    ) -> Result<(), FieldError> {
        contract::validate_gains(LawKind::Sc, &gains, scenario.dt_s)?;
        let params = RobotParameters::from(&scenario.modelled_plant());
        self.model.set(lane, &ModelConstants::new(&params));
        let (k, t) = (gains.k(), gains.t());
        for i in 0..2 {
            self.k[i][lane] = k[i];
            self.t[i][lane] = t[i];
            self.integral[i][lane] = 0.0;
            self.previous_e[i][lane] = 0.0;
        }
        self.h[lane] = 0.0;
        self.dt[lane] = scenario.dt_s;
        Ok(())
    }

    /// One period of every lane from the measured V and ψ and the reference V_d, V̇_d of the
    /// lane's step, into `out` (every field written); each lane's next call is its next step.
    /// A lane without a controller computes on whatever it holds, harmlessly.
    pub fn compute(
        &mut self,
        v: &[Lanes; 2],
        psi: &Lanes,
        v_d: &[Lanes; 2],
        v_d_dot: &[Lanes; 2],
        out: &mut LawLanes,
    ) {
        law_for_cpu(self, v, psi, v_d, v_d_dot, out)
    }

    /// eq. 24, 19, 27 and 28 in every lane.
    #[inline(always)]
    fn law(
        &mut self,
        v: &[Lanes; 2],
        psi: &Lanes,
        v_d: &[Lanes; 2],
        v_d_dot: &[Lanes; 2],
        out: &mut LawLanes,
    ) {
        (out.sin_psi, out.cos_psi) = self.steering.sin_cos(psi);
        let mut accel = [[0.0; LANES]; 2];
        // The scalar law's functions, lane by lane: the loop vectorises them.
        let pair = |x: &[Lanes; 2], i: usize| [x[0][i], x[1][i]];
        for i in 0..LANES {
            // I_{k+1} = I_k + h·e_k, then e and σ (eq. 24, 19).
            let mut macro_variable = MacroVariable {
                integral: pair(&self.integral, i),
            };
            macro_variable.advance(self.h[i], pair(&self.previous_e, i));
            let e = velocity_error(pair(v_d, i), pair(v, i));
            let k = pair(&self.k, i);
            let sigma = macro_variable.sigma(k, e);
            let a = synergetic_acceleration(e, sigma, pair(v_d_dot, i), k, pair(&self.t, i));
            for c in 0..2 {
                self.integral[c][i] = macro_variable.integral[c];
                self.previous_e[c][i] = e[c];
                accel[c][i] = a[c];
                out.e[c][i] = e[c];
                out.sigma[c][i] = sigma[c];
            }
            out.lyapunov[i] = lyapunov(sigma);
            self.h[i] = self.dt[i];
        }
        out.tau = torque_for_lanes(&self.model, &out.sin_psi, &out.cos_psi, v, &accel);
    }
}

/// [`SynergeticLanes::law`] compiled for the widest vector unit the CPU has.
#[multiversion(targets("x86_64+avx512f", "x86_64+avx2"))]
fn law_for_cpu(
    lanes: &mut SynergeticLanes,
    v: &[Lanes; 2],
    psi: &Lanes,
    v_d: &[Lanes; 2],
    v_d_dot: &[Lanes; 2],
    out: &mut LawLanes,
) {
    lanes.law(v, psi, v_d, v_d_dot, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Controller;
    use plant::RobotState;

    #[test]
    fn every_lane_equals_the_scalar_law_to_the_bit() {
        let mut scenarios = Vec::new();
        for lane in 0..LANES {
            let mut s = Scenario::resolve("slalom").unwrap();
            let x = lane as f64;
            s.plant.mass *= 1.0 + 0.03 * x;
            s.plant.wheelbase *= 1.0 - 0.02 * x;
            if lane % 2 == 1 {
                // The law's model is off: it must invert the nominal one.
                s.model = Some(contract::ModelParameters::of(
                    &Scenario::resolve("slalom").unwrap().plant,
                ));
            }
            s.dt_s = if lane == 3 { 2e-3 } else { 1e-3 };
            scenarios.push(s);
        }
        let gains: Vec<GainSet> = (0..LANES)
            .map(|l| {
                GainSet::new(
                    10.0 + 50.0 * l as f64,
                    500.0 - l as f64,
                    0.005 + 0.01 * l as f64,
                    0.1,
                )
            })
            .collect();
        let mut lanes = SynergeticLanes::default();
        let mut scalar: Vec<Controller> = Vec::new();
        for lane in 0..LANES {
            lanes.start(lane, gains[lane], &scenarios[lane]).unwrap();
            scalar.push(Controller::new(LawKind::Sc, gains[lane], &scenarios[lane]).unwrap());
        }
        for step in 0..50u64 {
            let (mut v, mut psi, mut v_d, mut v_d_dot) = (
                [[0.0; LANES]; 2],
                [0.0; LANES],
                [[0.0; LANES]; 2],
                [[0.0; LANES]; 2],
            );
            let mut states = Vec::new();
            for lane in 0..LANES {
                let x = (step as f64 * 0.37 + lane as f64).sin();
                let state = RobotState {
                    q: [0.0, 0.0, 0.0, 0.3 * x, 0.0],
                    v: [1.0 + 0.1 * x, -0.2 * x + if lane == 5 { -0.0 } else { 0.0 }],
                };
                v[0][lane] = state.v[0];
                v[1][lane] = state.v[1];
                psi[lane] = state.q[3];
                let reference = scalar[lane].reference_at(step);
                for c in 0..2 {
                    v_d[c][lane] = reference.0[c];
                    v_d_dot[c][lane] = reference.1[c];
                }
                states.push((state, reference));
            }
            let mut out = LawLanes::default();
            lanes.compute(&v, &psi, &v_d, &v_d_dot, &mut out);
            for (lane, (state, reference)) in states.iter().enumerate() {
                let want = scalar[lane].compute_with_reference(step, state, *reference);
                let got = (
                    [out.tau[0][lane], out.tau[1][lane]],
                    [out.e[0][lane], out.e[1][lane]],
                    [out.sigma[0][lane], out.sigma[1][lane]],
                    out.lyapunov[lane],
                );
                assert_eq!(
                    format!("{got:?}"),
                    format!("{:?}", (want.tau, want.e, want.sigma, want.lyapunov)),
                    "lane {lane}, step {step}"
                );
                let angle = scalar[lane].steering_angle().unwrap();
                assert_eq!(
                    (out.sin_psi[lane].to_bits(), out.cos_psi[lane].to_bits()),
                    (angle.sin.to_bits(), angle.cos.to_bits())
                );
            }
        }
    }
}
