//! [`integrate_zoh`](crate::integrate_zoh) for [`LANES`] independent plants at once, one plant
//! per lane of structure-of-arrays state, for the batched offline loop.
//!
//! Every lane performs the scalar integrator's IEEE operations in the scalar integrator's order
//! (eq. 1 and 14 through M, V_m and N of eq. 13 in the one-division form of
//! [`cleared_acceleration`], RK4 in [`RK4_SUBSTEPS`] substeps, ZOH torque),
//! so a lane's result equals [`integrate_zoh`](crate::integrate_zoh)'s to the bit: vector
//! add, mul and div round as their scalar forms do, and Rust never fuses a mul and an add. The
//! lanes differ in everything a run can change: parameters, period, torque, disturbance.
//!
//! The arithmetic is plain loops over `[f64; LANES]`, which the compiler vectorises; on
//! x86-64 the same code is also compiled for AVX2 and AVX-512 and chosen at run time.

// A loop over the lane index reads several lane arrays at the same index: that is the form the
// compiler vectorises, and clearer here than zipped iterators.
#![allow(clippy::needless_range_loop)]

use crate::model::{
    anchor, cleared_acceleration, near_series, Angle, Dynamics, ModelConstants, Steering,
    NEAR_LIMIT, RK4_SUBSTEPS,
};
use crate::RobotState;
use contract::PlantOptions;
use multiversion::multiversion;
use std::f64::consts::FRAC_PI_2;

/// Plants integrated together: one AVX-512 register of f64, two of AVX2.
pub const LANES: usize = 8;

/// One number per lane.
pub type Lanes = [f64; LANES];

const SUBSTEPS: usize = RK4_SUBSTEPS as usize;

/// [`ModelConstants`] of each lane.
#[derive(Debug, Clone, Copy, Default)]
pub struct LaneConstants {
    m11: Lanes,
    body_over_d2: Lanes,
    wheel2_over_d: Lanes,
    wheel2: Lanes,
    n1: Lanes,
    inv_d: Lanes,
    inv_a: Lanes,
    cross: Lanes,
    wheel2_over_d_m11: Lanes,
    wheel2_over_d_sq: Lanes,
}

impl LaneConstants {
    /// Gives lane `lane` the plant of `c`.
    pub fn set(&mut self, lane: usize, c: &ModelConstants) {
        self.m11[lane] = c.m11;
        self.body_over_d2[lane] = c.body_over_d2;
        self.wheel2_over_d[lane] = c.wheel2_over_d;
        self.wheel2[lane] = c.wheel2;
        self.n1[lane] = c.n1;
        self.inv_d[lane] = c.inv_d;
        self.inv_a[lane] = c.inv_a;
        self.cross[lane] = c.cross;
        self.wheel2_over_d_m11[lane] = c.wheel2_over_d_m11;
        self.wheel2_over_d_sq[lane] = c.wheel2_over_d_sq;
    }

    /// Lane `lane`'s constants, as [`ModelConstants`].
    #[inline(always)]
    fn lane(&self, i: usize) -> ModelConstants {
        ModelConstants {
            m11: self.m11[i],
            body_over_d2: self.body_over_d2[i],
            wheel2_over_d: self.wheel2_over_d[i],
            wheel2: self.wheel2[i],
            n1: self.n1[i],
            inv_d: self.inv_d[i],
            inv_a: self.inv_a[i],
            cross: self.cross[i],
            wheel2_over_d_m11: self.wheel2_over_d_m11[i],
            wheel2_over_d_sq: self.wheel2_over_d_sq[i],
        }
    }
}

/// The states of the lanes, or their rates (q̇, V̇).
#[derive(Debug, Clone, Copy, Default)]
pub struct LaneStates {
    pub q: [Lanes; 5],
    pub v: [Lanes; 2],
}

impl LaneStates {
    pub fn set(&mut self, lane: usize, s: &RobotState) {
        for (q, x) in self.q.iter_mut().zip(s.q) {
            q[lane] = x;
        }
        for (v, x) in self.v.iter_mut().zip(s.v) {
            v[lane] = x;
        }
    }

    pub fn get(&self, lane: usize) -> RobotState {
        RobotState {
            q: std::array::from_fn(|j| self.q[j][lane]),
            v: std::array::from_fn(|j| self.v[j][lane]),
        }
    }
}

/// What each lane's period needs besides its state: the held torque, the period h and the
/// disturbance at the stage times ([`zoh_stage_disturbances`](crate::zoh_stage_disturbances)).
#[derive(Debug, Clone, Copy, Default)]
pub struct LanePeriod {
    pub tau: [Lanes; 2],
    pub h: Lanes,
    /// `d[j][s][i]`: substep j, stage time s (t_j, t_j + h_s/2, t_j + h_s), channel i.
    pub d: [[[Lanes; 2]; 3]; SUBSTEPS],
    /// ψ with its sine and cosine where the caller has them already (the law's, taken from
    /// the same state): a lane whose ψ has these very bits takes them instead of computing
    /// them again.
    steering: GivenAngles,
}

/// Each lane's given angle with its sine and cosine, if `known`: [`Option<Angle>`] lane by
/// lane, as arrays, so that a period sets and compares them in vector form.
#[derive(Debug, Clone, Copy, Default)]
struct GivenAngles {
    value: Lanes,
    sin: Lanes,
    cos: Lanes,
    known: [bool; LANES],
}

impl LanePeriod {
    /// Lane `lane`'s torque and period.
    pub fn set(&mut self, lane: usize, tau: [f64; 2], h: f64) {
        self.tau[0][lane] = tau[0];
        self.tau[1][lane] = tau[1];
        self.h[lane] = h;
    }

    /// Lane `lane`'s ψ with its sine and cosine, if known ([`LanePeriod::steering`]).
    pub fn set_steering(&mut self, lane: usize, steering: Option<Angle>) {
        let g = &mut self.steering;
        g.known[lane] = steering.is_some();
        if let Some(a) = steering {
            (g.value[lane], g.sin[lane], g.cos[lane]) = (a.value, a.sin, a.cos);
        }
    }

    /// Every lane's ψ, all known: `value` with sine `sin` and cosine `cos`.
    pub fn set_steering_lanes(&mut self, value: &Lanes, sin: &Lanes, cos: &Lanes) {
        self.steering = GivenAngles {
            value: *value,
            sin: *sin,
            cos: *cos,
            known: [true; LANES],
        };
    }

    /// Lane `lane`'s disturbances at the stage times.
    pub fn set_disturbances(&mut self, lane: usize, d: &[[[f64; 2]; 3]; SUBSTEPS]) {
        for (lanes, values) in self.d.iter_mut().zip(d) {
            for (l, v) in lanes.iter_mut().zip(values) {
                l[0][lane] = v[0];
                l[1][lane] = v[1];
            }
        }
    }
}

/// What a period integrates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrated {
    /// The whole state, as [`integrate_zoh`](crate::integrate_zoh).
    Everything,
    /// ψ and V only: the pose (x, y, θ) and the wheel angle φ feed nothing back (eq. 1's q̇ =
    /// S(q)V: no rate depends on them), so a run that records no trace need not integrate
    /// them. ψ and V come out bit for bit as with [`Integrated::Everything`]; x, y, θ and φ
    /// keep their values from the period's start.
    SteeringAndVelocities,
}

/// One control period of every lane: `states` goes from t0 to t0 + h, as
/// [`integrate_zoh`](crate::integrate_zoh) takes each lane's state.
pub fn integrate_zoh_lanes(
    c: &LaneConstants,
    states: &mut LaneStates,
    period: &LanePeriod,
    what: Integrated,
) {
    match what {
        Integrated::Everything => integrate_for_cpu::<true, 7>(c, states, period),
        Integrated::SteeringAndVelocities => integrate_for_cpu::<false, 3>(c, states, period),
    }
}

/// [`integrate`] compiled for the widest vector unit the CPU has.
#[multiversion(targets("x86_64+avx512f", "x86_64+avx2"))]
fn integrate_for_cpu<const POSE: bool, const R: usize>(
    c: &LaneConstants,
    states: &mut LaneStates,
    period: &LanePeriod,
) {
    integrate::<POSE, R>(c, states, period)
}

/// The torque that gives each lane the acceleration `accel` without disturbance (eq. 14
/// inverted: τ = N⁻¹(M·accel + V_mV)) at steering angle ψ with sine `sin` and cosine `cos`:
/// [`Dynamics::torque_for`] of each lane, bit for bit. Inlined into a caller compiled for a
/// vector unit (`#[target_feature]`), the loop vectorises.
#[inline(always)]
pub fn torque_for_lanes(
    c: &LaneConstants,
    sin: &Lanes,
    cos: &Lanes,
    v: &[Lanes; 2],
    accel: &[Lanes; 2],
) -> [Lanes; 2] {
    let mut tau = [[0.0; LANES]; 2];
    for i in 0..LANES {
        // The scalar expression, lane by lane: the loop vectorises it.
        let dynamics =
            Dynamics::with_constants(&c.lane(i), Steering::from_sin_cos(sin[i], cos[i]), v[1][i]);
        let t = dynamics.torque_for([accel[0][i], accel[1][i]], [v[0][i], v[1][i]]);
        tau[0][i] = t[0];
        tau[1][i] = t[1];
    }
    tau
}

/// [`sin_cos`](crate::sin_cos) of each lane, with each lane's last anchor kept (as
/// [`SinCosCache`](crate::SinCosCache) keeps one): the series in vector form for every lane,
/// libm only for a lane whose angle moved to another anchor. The same bits as the scalar
/// function.
#[derive(Debug, Clone, Copy, Default)]
pub struct SinCosLanes {
    /// Each lane's anchor with its libm sine and cosine, once `known`.
    anchor: Lanes,
    sin: Lanes,
    cos: Lanes,
    known: [bool; LANES],
}

impl SinCosLanes {
    #[inline(always)]
    pub fn sin_cos(&mut self, x: &Lanes) -> (Lanes, Lanes) {
        let mut a = [0.0; LANES];
        let mut moved = [false; LANES];
        for i in 0..LANES {
            a[i] = anchor(x[i]);
            moved[i] = (a[i].to_bits() != self.anchor[i].to_bits()) | !self.known[i];
        }
        if moved.contains(&true) {
            for i in 0..LANES {
                if moved[i] {
                    self.anchor[i] = a[i];
                    (self.sin[i], self.cos[i]) = a[i].sin_cos();
                    self.known[i] = true;
                }
            }
        }
        let (mut sin, mut cos) = ([0.0; LANES], [0.0; LANES]);
        let mut far = [false; LANES];
        for i in 0..LANES {
            let d = x[i] - a[i];
            (sin[i], cos[i]) = near_series(self.sin[i], self.cos[i], d);
            // An angle beyond 2⁴⁴, where the anchor is not the nearest: libm, as the scalar
            // function falls back to.
            far[i] = d.abs() > NEAR_LIMIT;
        }
        if far.contains(&true) {
            for i in 0..LANES {
                if far[i] {
                    (sin[i], cos[i]) = x[i].sin_cos();
                }
            }
        }
        (sin, cos)
    }
}

/// θ or ψ of each lane at the period's start, with its sine and cosine ([`Angle`]).
#[derive(Clone, Copy)]
struct LaneAngles {
    value: Lanes,
    sin: Lanes,
    cos: Lanes,
}

impl LaneAngles {
    /// The model's [`sin_cos`](crate::sin_cos) of each lane, as the scalar integrator takes
    /// them once a period.
    #[inline(always)]
    fn new(value: &Lanes) -> Self {
        let mut a = LaneAngles {
            value: *value,
            sin: [0.0; LANES],
            cos: [0.0; LANES],
        };
        for i in 0..LANES {
            (a.sin[i], a.cos[i]) = crate::sin_cos(value[i]);
        }
        a
    }

    /// As [`new`](Self::new), but a lane whose angle has the bits of its `given` one takes the
    /// given sine and cosine: the same bits as [`sin_cos`](crate::sin_cos)'s, without the call.
    #[inline(always)]
    fn given_or_new(value: &Lanes, given: &GivenAngles) -> Self {
        let mut a = LaneAngles {
            value: *value,
            sin: given.sin,
            cos: given.cos,
        };
        let mut taken = [false; LANES];
        for i in 0..LANES {
            taken[i] = given.known[i] & (given.value[i].to_bits() == value[i].to_bits());
        }
        if taken.contains(&false) {
            for i in 0..LANES {
                if !taken[i] {
                    (a.sin[i], a.cos[i]) = crate::sin_cos(value[i]);
                }
            }
        }
        a
    }

    /// Stands for θ when the pose is not integrated.
    #[inline(always)]
    fn unused() -> Self {
        LaneAngles {
            value: [0.0; LANES],
            sin: [0.0; LANES],
            cos: [1.0; LANES],
        }
    }

    /// [`Angle::sin_cos_near`] of each lane: the series in vector form while every lane is
    /// near its angle, the scalar function lane by lane (with its libm fallback) otherwise.
    #[inline(always)]
    fn sin_cos_near(&self, x: &Lanes) -> (Lanes, Lanes) {
        let (mut sin, mut cos) = ([0.0; LANES], [0.0; LANES]);
        let mut far = [false; LANES];
        for i in 0..LANES {
            // A NaN offset takes the series, as the scalar test does.
            far[i] = (x[i] - self.value[i]).abs() > NEAR_LIMIT;
        }
        if far.contains(&true) {
            for i in 0..LANES {
                let angle = Angle {
                    value: self.value[i],
                    sin: self.sin[i],
                    cos: self.cos[i],
                };
                (sin[i], cos[i]) = angle.sin_cos_near(x[i]);
            }
        } else {
            for i in 0..LANES {
                (sin[i], cos[i]) = near_series(self.sin[i], self.cos[i], x[i] - self.value[i]);
            }
        }
        (sin, cos)
    }
}

/// The rows a period integrates: with `POSE` the whole state (x, y, θ, ψ, φ, v, ψ̇), without
/// it ψ, v and ψ̇ ([`Integrated::SteeringAndVelocities`]). Kept apart from [`LaneStates`] so
/// that a stage copies and computes only these.
type Rows<const R: usize> = [Lanes; R];

/// ψ's row among [`Rows`]; v and ψ̇ are the last two.
const fn psi_row(pose: bool) -> usize {
    if pose {
        3
    } else {
        0
    }
}

/// The rows of `states` that a period integrates.
#[inline(always)]
fn gather<const POSE: bool, const R: usize>(states: &LaneStates) -> Rows<R> {
    std::array::from_fn(|j| match (POSE, j) {
        (true, 0..=4) => states.q[j],
        (false, 0) => states.q[3],
        _ => states.v[j + 2 - R],
    })
}

/// Writes the integrated rows back into `states`.
#[inline(always)]
fn scatter<const POSE: bool, const R: usize>(states: &mut LaneStates, rows: &Rows<R>) {
    for (j, row) in rows.iter().enumerate() {
        match (POSE, j) {
            (true, 0..=4) => states.q[j] = *row,
            (false, 0) => states.q[3] = *row,
            _ => states.v[j + 2 - R] = *row,
        }
    }
}

/// The RK4 substeps of [`integrate_zoh`](crate::integrate_zoh), lane-wise, on the rows of
/// [`Rows`]: all of the state with `POSE` (R = 7), ψ and V alone without it (R = 3).
#[inline(always)]
fn integrate<const POSE: bool, const R: usize>(
    c: &LaneConstants,
    states: &mut LaneStates,
    period: &LanePeriod,
) {
    const { assert!(R == if POSE { 7 } else { 3 }, "R is the row count of POSE") };
    let theta = if POSE {
        LaneAngles::new(&states.q[2])
    } else {
        LaneAngles::unused()
    };
    let psi = LaneAngles::given_or_new(&states.q[3], &period.steering);
    let mut hs = [0.0; LANES];
    let mut half = [0.0; LANES];
    let mut sixth = [0.0; LANES];
    for i in 0..LANES {
        hs[i] = period.h[i] / RK4_SUBSTEPS as f64;
        half[i] = 0.5 * hs[i];
        sixth[i] = hs[i] / 6.0;
    }
    let mut s = gather::<POSE, R>(states);
    for [d_t, d_mid, d_end] in &period.d {
        let f = |step: Option<(&Lanes, &Rows<R>)>, d: &[Lanes; 2]| {
            derivative::<POSE, R>(c, &theta, &psi, &s, step, &period.tau, d)
        };
        // (k1 + 2 k2 + 2 k3 + k4) h/6, summed left to right as the scalar integrator sums it,
        // but as each k comes, so that only the sum and the last k stay live.
        let k = f(None, d_t);
        let mut sum = k;
        let k = f(Some((&half, &k)), d_mid);
        add_scaled(&mut sum, &k, 2.0);
        let k = f(Some((&half, &k)), d_mid);
        add_scaled(&mut sum, &k, 2.0);
        let k = f(Some((&hs, &k)), d_end);
        for j in 0..R {
            for i in 0..LANES {
                s[j][i] += (sum[j][i] + k[j][i]) * sixth[i];
            }
        }
    }
    scatter::<POSE, R>(states, &s);
}

/// sum + k·w, row by row.
#[inline(always)]
fn add_scaled<const R: usize>(sum: &mut Rows<R>, k: &Rows<R>, w: f64) {
    for j in 0..R {
        for i in 0..LANES {
            sum[j][i] += k[j][i] * w;
        }
    }
}

/// q̇ = S(q)V and V̇ = M⁻¹(Nτ − V_mV) + d (eq. 1, 13, 14) by [`cleared_acceleration`], as
/// `derivative_near` in model.rs, of the rows of [`Rows`].
#[inline(always)]
fn derivative<const POSE: bool, const R: usize>(
    c: &LaneConstants,
    theta: &LaneAngles,
    psi: &LaneAngles,
    s: &Rows<R>,
    step: Option<(&Lanes, &Rows<R>)>,
    tau: &[Lanes; 2],
    d: &[Lanes; 2],
) -> Rows<R> {
    // The stage's state s + h·k, formed where it is read instead of stored first (a stored
    // one went through memory); `step` is known at each inlined call, so this is no branch.
    let at = |j: usize, i: usize| match step {
        Some((h, k)) => s[j][i] + k[j][i] * h[i],
        None => s[j][i],
    };
    let row = |j: usize| -> Lanes {
        let mut x = [0.0; LANES];
        for i in 0..LANES {
            x[i] = at(j, i);
        }
        x
    };
    let (sin_psi, cos_psi) = psi.sin_cos_near(&row(psi_row(POSE)));
    let (sin_theta, cos_theta) = if POSE {
        theta.sin_cos_near(&row(2))
    } else {
        ([0.0; LANES], [0.0; LANES])
    };
    let mut k = [[0.0; LANES]; R];
    for i in 0..LANES {
        // The scalar integrator's expression, lane by lane: the loop vectorises it.
        let (v, psi_dot) = (at(R - 2, i), at(R - 1, i));
        let (accel, tan) = cleared_acceleration(
            &c.lane(i),
            sin_psi[i],
            cos_psi[i],
            [v, psi_dot],
            [tau[0][i], tau[1][i]],
            [d[0][i], d[1][i]],
        );
        k[R - 2][i] = accel[0];
        k[R - 1][i] = accel[1];
        k[psi_row(POSE)][i] = psi_dot;
        if POSE {
            k[0][i] = v * cos_theta[i];
            k[1][i] = v * sin_theta[i];
            k[2][i] = v * tan * c.inv_d[i];
            k[4][i] = v * c.inv_a[i];
        }
    }
    k
}

/// Each lane's limits of [`PlantOptions`]: what [`saturate`](crate::saturate) and
/// [`check_step`](crate::check_step) read.
#[derive(Debug, Clone, Copy, Default)]
pub struct LaneLimits {
    torque: [Lanes; 2],
    steering: Lanes,
    divergence_speed: Lanes,
    singularity_margin: Lanes,
}

impl LaneLimits {
    /// Gives lane `lane` the limits of `options`.
    pub fn set(&mut self, lane: usize, options: &PlantOptions) {
        for c in 0..2 {
            self.torque[c][lane] = options.torque_limit[c];
        }
        self.steering[lane] = options.steering_limit;
        self.divergence_speed[lane] = options.divergence_speed;
        self.singularity_margin[lane] = options.singularity_margin;
    }

    /// [`saturate`](crate::saturate) of each lane's torque, bit for bit. Inlined into a caller
    /// compiled for a vector unit, the loop vectorises.
    #[inline(always)]
    pub fn saturate(&self, tau: &[Lanes; 2]) -> [Lanes; 2] {
        let mut out = *tau;
        for c in 0..2 {
            for i in 0..LANES {
                let (x, limit) = (tau[c][i], self.torque[c][i]);
                // f64::clamp(-limit, limit), which keeps a NaN.
                let clamped = if x < -limit {
                    -limit
                } else if x > limit {
                    limit
                } else {
                    x
                };
                out[c][i] = if limit > 0.0 { clamped } else { x };
            }
        }
        out
    }

    /// [`check_step`](crate::check_step) of every lane, as far as it decides without a doubt:
    /// applies each lane's steering limit to `states` as `check_step` does, and returns the
    /// lanes whose state passes the divergence and singularity checks. A lane that does not
    /// pass (or steers beyond ±π/2, where the distance to the singularity takes a remainder)
    /// goes through `check_step` itself, which finds its limit already applied (a limited ψ is
    /// at the limit, which the limit leaves alone) and decides.
    #[inline(always)]
    pub fn check(&self, states: &mut LaneStates) -> [bool; LANES] {
        let mut pass = [false; LANES];
        for i in 0..LANES {
            let (limit, psi, psi_dot) = (self.steering[i], states.q[3][i], states.v[1][i]);
            let hit = (limit > 0.0) & (psi.abs() > limit);
            let sign = psi.signum();
            let psi = if hit { sign * limit } else { psi };
            let psi_dot = if hit & (psi_dot * sign > 0.0) {
                0.0
            } else {
                psi_dot
            };
            states.q[3][i] = psi;
            states.v[1][i] = psi_dot;
            let mut finite = true;
            for j in 0..5 {
                finite &= states.q[j][i].is_finite();
            }
            for j in 0..2 {
                finite &= states.v[j][i].is_finite();
            }
            let speed = self.divergence_speed[i];
            // A NaN fails `finite`, so the comparisons need not keep the scalar code's negations.
            let calm = (states.v[0][i].abs() <= speed) & (psi_dot.abs() <= speed);
            let near = psi.abs() < FRAC_PI_2;
            let clear = FRAC_PI_2 - psi.abs() >= self.singularity_margin[i];
            pass[i] = finite & calm & near & clear;
        }
        pass
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{integrate_zoh, zoh_stage_disturbances, RobotParameters};

    /// Each lane answers as [`crate::sin_cos`] does, bit for bit: lanes that stay by their
    /// anchor, cross to the next, jump, or hold what is not finite.
    #[test]
    fn the_lanes_sine_and_cosine_are_the_model_s_bits() {
        let mut lanes = SinCosLanes::default();
        for k in 0..5000 {
            let t = k as f64 * 1e-3;
            let x: Lanes = std::array::from_fn(|lane| match (lane, k % 700) {
                (5, 0) => f64::NAN,
                (6, 1) => -4e15,
                (7, _) => 3.0 * (t + lane as f64).sin(),
                _ => 0.5 * (2.0 * t + lane as f64).cos() - 0.1 * lane as f64,
            });
            let (sin, cos) = lanes.sin_cos(&x);
            for lane in 0..LANES {
                let (s, c) = crate::sin_cos(x[lane]);
                assert_eq!(
                    (sin[lane].to_bits(), cos[lane].to_bits()),
                    (s.to_bits(), c.to_bits()),
                    "lane {lane}, x = {}",
                    x[lane]
                );
            }
        }
    }

    use contract::Scenario;

    /// Debug form: prints every f64 so that it reads back bit for bit, signed zeros included.
    fn bits(s: &RobotState) -> String {
        format!("{s:?}")
    }

    /// Every kind of state `check_step` meets: inside the limits, beyond the steering limit
    /// turning out and in, too fast, non-finite, near the singularity, beyond ±π/2.
    #[test]
    fn the_lanes_checks_and_saturation_are_check_step_and_saturate_per_lane() {
        let mut options = Scenario::resolve("slalom").unwrap().plant;
        options.steering_limit = 0.6;
        options.torque_limit = [50.0, 0.0];
        let psi_and_rates = [
            (0.2, [1.0, 0.3]),
            (0.7, [1.0, 0.4]),
            (-0.7, [1.0, 0.4]),
            (0.3, [options.divergence_speed * 2.0, 0.0]),
            (f64::NAN, [1.0, 0.0]),
            (0.3, [1.0, f64::INFINITY]),
            (1.5, [1.0, 0.0]),
            (2.0, [1.0, 0.0]),
        ];
        let mut near_singular = options;
        near_singular.steering_limit = 0.0;
        for options in [options, near_singular] {
            let mut limits = LaneLimits::default();
            let mut states = LaneStates::default();
            let mut want = Vec::new();
            for (lane, (psi, v)) in psi_and_rates.into_iter().enumerate() {
                limits.set(lane, &options);
                let state = RobotState {
                    q: [1.0, 2.0, 0.1, psi, 0.0],
                    v,
                };
                states.set(lane, &state);
                let mut checked = state;
                let passed = crate::check_step(&options, 1.0, &mut checked).is_ok();
                want.push((passed, checked));
            }
            let pass = limits.check(&mut states);
            for (lane, (passed, checked)) in want.into_iter().enumerate() {
                // A lane the lanes' check passes, check_step passes; one it leaves in doubt,
                // check_step decides on the limited state, and changes it no more.
                assert!(!pass[lane] || passed, "lane {lane}");
                let mut again = states.get(lane);
                assert_eq!(crate::check_step(&options, 1.0, &mut again).is_ok(), passed);
                assert_eq!(format!("{again:?}"), format!("{checked:?}"), "lane {lane}");
                assert_eq!(format!("{:?}", states.get(lane)), format!("{checked:?}"));
            }
            assert!(
                pass[0] && pass[1] && pass[2],
                "inside or at the steering limit"
            );
            let tau = [
                [-80.0, -50.0, -1.0, 0.0, 1.0, 50.0, 80.0, f64::NAN],
                [-1e9, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 1e9],
            ];
            let saturated = limits.saturate(&tau);
            for lane in 0..LANES {
                let scalar = crate::saturate(&options, [tau[0][lane], tau[1][lane]]);
                let got = [saturated[0][lane], saturated[1][lane]];
                assert_eq!(format!("{got:?}"), format!("{scalar:?}"), "lane {lane}");
            }
        }
    }

    #[test]
    fn the_lanes_inverse_dynamics_is_torque_for_to_the_bit() {
        let mut c = LaneConstants::default();
        let (mut sin, mut cos) = ([0.0; LANES], [0.0; LANES]);
        let (mut v, mut accel) = ([[0.0; LANES]; 2], [[0.0; LANES]; 2]);
        let mut expected = Vec::new();
        for lane in 0..LANES {
            let x = lane as f64;
            let p = RobotParameters {
                mass: 25.0 * (1.0 + 0.04 * x),
                wheelbase: 0.2 * (1.0 - 0.03 * x),
                ..RobotParameters::default()
            };
            let psi = 0.4 * (x - 3.5) / 3.5;
            (sin[lane], cos[lane]) = psi.sin_cos();
            v[0][lane] = 1.0 - 0.3 * x;
            v[1][lane] = if lane == 2 { -0.0 } else { 0.2 * (x - 4.0) };
            accel[0][lane] = 50.0 * (x - 2.0);
            accel[1][lane] = -3.0 + x;
            let constants = ModelConstants::new(&p);
            c.set(lane, &constants);
            expected.push(
                Dynamics::with_constants(
                    &constants,
                    Steering::from_sin_cos(sin[lane], cos[lane]),
                    v[1][lane],
                )
                .torque_for([accel[0][lane], accel[1][lane]], [v[0][lane], v[1][lane]]),
            );
        }
        let tau = torque_for_lanes(&c, &sin, &cos, &v, &accel);
        for (lane, e) in expected.iter().enumerate() {
            assert_eq!(
                [tau[0][lane].to_bits(), tau[1][lane].to_bits()],
                [e[0].to_bits(), e[1].to_bits()],
                "lane {lane}"
            );
        }
    }

    #[test]
    fn every_lane_equals_the_scalar_integrator_to_the_bit() {
        let mut c = LaneConstants::default();
        let mut states = LaneStates::default();
        let mut period = LanePeriod::default();
        let mut expected = Vec::new();
        for lane in 0..LANES {
            let x = lane as f64;
            let p = RobotParameters {
                mass: 10.0 * (1.0 + 0.05 * x),
                inertia_body: 2.0 * (1.0 - 0.03 * x),
                inertia_wheel: 0.1 + 0.01 * x,
                wheelbase: 0.5 + 0.02 * x,
                wheel_radius: 0.1 + 0.005 * x,
            };
            // Lane 3 steers fast enough that the stages leave the series' range; lane 5
            // starts at rest with signed zeros.
            let start = RobotState {
                q: [0.1 * x, -0.2, 0.3 * x, 0.2 - 0.1 * x, x],
                v: if lane == 5 {
                    [-0.0, 0.0]
                } else {
                    [1.0 + x, if lane == 3 { 150.0 } else { -0.5 + 0.1 * x }]
                },
            };
            let tau = [20.0 * x - 50.0, 3.0 - x];
            let h = if lane == 2 { 2e-3 } else { 1e-3 };
            let t0 = 0.37 + x;
            let dist = move |t: f64| [(3.0 * t).sin() * x, (2.0 * t).cos()];
            expected.push(integrate_zoh(&p, &start, tau, t0, h, dist));
            c.set(lane, &ModelConstants::new(&p));
            states.set(lane, &start);
            period.set(lane, tau, h);
            period.set_disturbances(lane, &zoh_stage_disturbances(t0, h, dist));
        }
        // Lanes 0-3 are given their ψ's sine and cosine, lane 6 those of another angle (which
        // it must not take).
        for lane in 0..4 {
            period.set_steering(lane, Some(Angle::new(states.q[3][lane])));
        }
        period.set_steering(6, Some(Angle::new(states.q[3][6] + 1e-9)));
        let everything = |c: &LaneConstants, s: &mut LaneStates, p: &LanePeriod| {
            integrate_zoh_lanes(c, s, p, Integrated::Everything)
        };
        for integrator in [everything, integrate::<true, 7>] {
            let mut s = states;
            integrator(&c, &mut s, &period);
            for (lane, e) in expected.iter().enumerate() {
                assert_eq!(bits(&s.get(lane)), bits(e), "lane {lane}");
            }
        }
        // Without the pose, ψ and V are the same bits and the pose stays where it was.
        let mut s = states;
        integrate_zoh_lanes(&c, &mut s, &period, Integrated::SteeringAndVelocities);
        for (lane, e) in expected.iter().enumerate() {
            let (got, start) = (s.get(lane), states.get(lane));
            assert_eq!(
                format!("{:?}", (got.q[3], got.v)),
                format!("{:?}", (e.q[3], e.v))
            );
            for j in [0, 1, 2, 4] {
                assert_eq!(
                    got.q[j].to_bits(),
                    start.q[j].to_bits(),
                    "lane {lane}, q[{j}]"
                );
            }
        }
    }
}
