//! The reduced dynamic model of the car-like robot (paper eq. 13-15, docs/DESIGN.md §2).
//!
//! Closed forms of M = SᵀM̄S, V_m = Sᵀ(M̄Ṡ + V̄_mS) and N = SᵀN̄, checked against the numerical
//! projection of the paper's 5×5 matrices in `tests/projection.rs`.

use contract::PlantOptions;
use nalgebra::{Matrix2, Vector2, Vector5};

/// Tab. 1 plus the wheel radius the paper leaves out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotParameters {
    /// I_θ (kg m²).
    pub inertia_body: f64,
    /// I_w (kg m²).
    pub inertia_wheel: f64,
    /// m (kg).
    pub mass: f64,
    /// d (m).
    pub wheelbase: f64,
    /// a (m).
    pub wheel_radius: f64,
}

impl Default for RobotParameters {
    fn default() -> Self {
        Self::from(&PlantOptions::default())
    }
}

impl From<&PlantOptions> for RobotParameters {
    fn from(o: &PlantOptions) -> Self {
        Self {
            inertia_body: o.inertia_body,
            inertia_wheel: o.inertia_wheel,
            mass: o.mass,
            wheelbase: o.wheelbase,
            wheel_radius: o.wheel_radius,
        }
    }
}

/// Solves m · x = b by Cramer's rule.
///
/// The closed form rather than nalgebra's `lu().solve` or `try_inverse`, which pivot or divide
/// each entry by det m and so round differently: the model's numbers stay those of the
/// hand-written 2×2 code before it, and a singular m gives the non-finite result the plant's
/// divergence check catches instead of `None`.
#[inline]
pub fn solve_2x2(m: &Matrix2<f64>, b: &Vector2<f64>) -> Vector2<f64> {
    let det = m.determinant();
    Vector2::new(
        (m.m22 * b.x - m.m12 * b.y) / det,
        (m.m11 * b.y - m.m21 * b.x) / det,
    )
}

/// m⁻¹ by the closed form, for the reasons of [`solve_2x2`].
#[inline]
fn inverse_2x2(m: &Matrix2<f64>) -> Matrix2<f64> {
    let inv = 1.0 / m.determinant();
    Matrix2::new(m.m22 * inv, -m.m12 * inv, -m.m21 * inv, m.m11 * inv)
}

/// The trigonometry of the steering angle that every matrix of the model needs.
#[derive(Debug, Clone, Copy)]
pub struct Steering {
    pub sin: f64,
    pub tan: f64,
    pub sec2: f64,
}

impl Steering {
    /// The trigonometry of ψ, with the model's [`sin_cos`].
    #[inline]
    pub fn new(psi: f64) -> Self {
        let (sin, cos) = sin_cos(psi);
        Self::from_sin_cos(sin, cos)
    }

    #[inline]
    pub fn from_sin_cos(sin: f64, cos: f64) -> Self {
        let sec = 1.0 / cos;
        Self {
            sin,
            tan: sin * sec,
            sec2: sec * sec,
        }
    }
}

/// How far from [`Angle::value`] [`Angle::sin_cos_near`] uses its series (rad): ten times the
/// offset a stage of one 1 ms period reaches at 1 rad/s.
pub(crate) const NEAR_LIMIT: f64 = 0.01;

/// The Taylor coefficients of sin δ / δ − 1 and 1 − cos δ, by powers of δ², signs alternating
/// in the forms of [`near_series`]. For |δ| ≤ [`NEAR_LIMIT`] the first omitted
/// terms, δ⁸/9! of sin δ / δ and δ⁸/8! of cos δ, are below 3e-21: a 1e-5 of the last place.
pub(crate) const SIN_TAYLOR: [f64; 3] = [1.0 / 6.0, 1.0 / 120.0, 1.0 / 5040.0];
pub(crate) const COS_TAYLOR: [f64; 3] = [0.5, 1.0 / 24.0, 1.0 / 720.0];

/// An angle with its sine and cosine, so that angles close to it need no libm call.
///
/// Within one 1 ms control period θ and ψ move by a few thousandths of a radian (their rates
/// are a few rad/s), and the 16 RK4 stages would otherwise spend most of the step in
/// `sin`/`cos`.
#[derive(Debug, Clone, Copy)]
pub struct Angle {
    pub value: f64,
    pub sin: f64,
    pub cos: f64,
}

impl Angle {
    /// The angle with the model's [`sin_cos`].
    #[inline]
    pub fn new(value: f64) -> Self {
        let (sin, cos) = sin_cos(value);
        Self { value, sin, cos }
    }

    /// The angle with libm's sine and cosine: an anchor of [`sin_cos`].
    #[inline]
    fn of_libm(value: f64) -> Self {
        let (sin, cos) = value.sin_cos();
        Self { value, sin, cos }
    }

    /// (sin x, cos x) by the angle-addition formula from this angle, with the Taylor series of
    /// the offset δ = x − value: for |δ| ≤ [`NEAR_LIMIT`] the first omitted terms are below
    /// 3e-21, so the result is exact to rounding; farther away it falls back to libm.
    #[inline]
    pub fn sin_cos_near(&self, x: f64) -> (f64, f64) {
        let d = x - self.value;
        if d.abs() > NEAR_LIMIT {
            return x.sin_cos();
        }
        near_series(self.sin, self.cos, d)
    }
}

/// The anchors of [`sin_cos`] are the multiples of this power of two (rad), so that x's
/// nearest one and the offset from it are exact.
pub(crate) const ANCHOR_STEP: f64 = 1.0 / 128.0;

/// x's nearest multiple of [`ANCHOR_STEP`], ties to even, by adding and taking away 1.5 · 2⁵²
/// (exact for |x| < 2⁴⁴; beyond, [`sin_cos`] falls back to libm). Plain adds, so that the
/// lanes' form vectorises.
#[inline(always)]
pub(crate) fn anchor(x: f64) -> f64 {
    const ROUND: f64 = 6_755_399_441_055_744.0;
    ((x / ANCHOR_STEP + ROUND) - ROUND) * ANCHOR_STEP
}

/// The model's sine and cosine of an angle: libm's at its nearest anchor a ([`anchor`]),
/// carried to x by the near series over δ = x − a, |δ| ≤ 1/256 (within an ulp or so of
/// libm's own). A pure function of x, as libm is; what it buys is that a caller that keeps the
/// anchor's sine and cosine ([`SinCosCache`], the lanes' `SinCosLanes`) needs no libm call
/// while the angle stays within 1/256 of it, which ψ does for several periods at a time, and
/// the lanes get the same bits in vector form.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    Angle::of_libm(anchor(x)).sin_cos_near(x)
}

/// [`sin_cos`] with the last anchor's libm sine and cosine kept: the same bits, one libm call
/// per anchor instead of per angle.
#[derive(Debug, Clone, Copy, Default)]
pub struct SinCosCache {
    anchor: Option<Angle>,
}

impl SinCosCache {
    #[inline]
    pub fn sin_cos(&mut self, x: f64) -> (f64, f64) {
        let a = anchor(x);
        let anchor = match self.anchor {
            Some(known) if known.value.to_bits() == a.to_bits() => known,
            _ => *self.anchor.insert(Angle::of_libm(a)),
        };
        anchor.sin_cos_near(x)
    }

    /// `x` as an [`Angle`] with [`SinCosCache::sin_cos`].
    #[inline]
    pub fn angle(&mut self, x: f64) -> Angle {
        let (sin, cos) = self.sin_cos(x);
        Angle { value: x, sin, cos }
    }
}

/// (sin x, cos x) from (sin x₀, cos x₀) and δ = x − x₀ by the series of
/// [`Angle::sin_cos_near`], without its range check: the one expression the scalar and the
/// batched integrators share, so that both round alike. The polynomials in δ² go by Estrin's
/// scheme (δ⁴ beside δ²), not Horner's: one multiplication more (δ⁴, for both), but a shorter
/// chain of them, which each of the 16 RK4 stages of a period waits on.
#[inline(always)]
pub(crate) fn near_series(sin0: f64, cos0: f64, d: f64) -> (f64, f64) {
    const S: [f64; 3] = SIN_TAYLOR;
    const C: [f64; 3] = COS_TAYLOR;
    let d2 = d * d;
    let d4 = d2 * d2;
    let sin_d = d - (d * d2) * ((S[0] - d2 * S[1]) + d4 * S[2]);
    let cos_d = 1.0 - d2 * ((C[0] - d2 * C[1]) + d4 * C[2]);
    (sin0 * cos_d + cos0 * sin_d, cos0 * cos_d - sin0 * sin_d)
}

/// The parameter combinations of M, V_m and N, computed once per period instead of per stage.
#[derive(Debug, Clone, Copy)]
pub struct ModelConstants {
    /// m + 8 I_w / a².
    pub(crate) m11: f64,
    /// I_θ / d².
    pub(crate) body_over_d2: f64,
    /// 2 I_w / d.
    pub(crate) wheel2_over_d: f64,
    /// 2 I_w.
    pub(crate) wheel2: f64,
    /// 1 + 1/a.
    pub(crate) n1: f64,
    pub(crate) inv_d: f64,
    pub(crate) inv_a: f64,
    /// (2 I_w / d)² − 2 I_w · I_θ / d², of [`cleared_acceleration`].
    pub(crate) cross: f64,
    /// (2 I_w / d) · m11, of [`cleared_acceleration`].
    pub(crate) wheel2_over_d_m11: f64,
    /// (2 I_w / d)², of [`cleared_acceleration`].
    pub(crate) wheel2_over_d_sq: f64,
}

impl ModelConstants {
    #[inline]
    pub fn new(p: &RobotParameters) -> Self {
        let (d, a) = (p.wheelbase, p.wheel_radius);
        let m11 = p.mass + 8.0 * p.inertia_wheel / (a * a);
        let body_over_d2 = p.inertia_body / (d * d);
        let wheel2_over_d = 2.0 * p.inertia_wheel / d;
        let wheel2 = 2.0 * p.inertia_wheel;
        Self {
            m11,
            body_over_d2,
            wheel2_over_d,
            wheel2,
            n1: 1.0 + 1.0 / a,
            inv_d: 1.0 / d,
            inv_a: 1.0 / a,
            cross: wheel2_over_d * wheel2_over_d - wheel2 * body_over_d2,
            wheel2_over_d_m11: wheel2_over_d * m11,
            wheel2_over_d_sq: wheel2_over_d * wheel2_over_d,
        }
    }
}

/// V̇ = M⁻¹(Nτ − V_mV) + d (eq. 13, 14) and tan ψ, from s = sin ψ and c = cos ψ, with c
/// cleared from the entries of M and V_m before Cramer's rule. The matrix form
/// ([`Dynamics::acceleration`]) divides three times (1/c, then twice by det M), one after
/// the other in every RK4 stage; this form divides once. With A = m11·c² + (I_θ/d²)·s²
/// (= M₁₁c²) and D = A·2I_w − (2I_w/d)²·s² (= c² det M):
///
/// v̇ = [c²(2I_w·n1·τ1·c − (2I_w/d)·s·τ2) + ((2I_w/d)² − 2I_w·I_θ/d²)·s·ψ̇·v] / (cD) + d1,
/// ψ̈ = [A·τ2 − (2I_w/d)·s·c·n1·τ1 − (2I_w/d)·m11·ψ̇·v]·c / (cD) + d2,
///
/// with n1 = 1 + 1/a + s² (N of eq. 13), and tan ψ = s·D/(cD). It equals the matrix form to
/// rounding (`the_cleared_form_is_eq_13`); the scalar and the batched integrators both call it,
/// so that they round alike.
#[inline(always)]
pub(crate) fn cleared_acceleration(
    c: &ModelConstants,
    sin: f64,
    cos: f64,
    v: [f64; 2],
    tau: [f64; 2],
    d: [f64; 2],
) -> ([f64; 2], f64) {
    let (s, co) = (sin, cos);
    let (s2, c2) = (s * s, co * co);
    let n1 = c.n1 + s2;
    let a = c.m11 * c2 + c.body_over_d2 * s2;
    let det = a * c.wheel2 - c.wheel2_over_d_sq * s2;
    let r = 1.0 / (co * det);
    let spv = s * v[1] * v[0];
    let num_v = c2 * (c.wheel2 * n1 * tau[0] * co - c.wheel2_over_d * s * tau[1]) + c.cross * spv;
    let num_psi =
        a * tau[1] - c.wheel2_over_d * s * co * n1 * tau[0] - c.wheel2_over_d_m11 * v[1] * v[0];
    ([num_v * r + d[0], num_psi * co * r + d[1]], s * det * r)
}

/// The model matrices at one state.
#[derive(Debug, Clone, Copy)]
pub struct Dynamics {
    /// M(q), eq. 13.
    pub inertia: Matrix2<f64>,
    /// V_m(q, q̇), eq. 13.
    pub coriolis: Matrix2<f64>,
    /// The diagonal (n1, n2) of N(q) = diag(n1, n2), eq. 13.
    pub input: Vector2<f64>,
}

impl Dynamics {
    /// M, V_m and N at steering angle ψ and steering velocity ψ̇.
    #[inline]
    pub fn at(p: &RobotParameters, steering: Steering, psi_dot: f64) -> Self {
        Self::with_constants(&ModelConstants::new(p), steering, psi_dot)
    }

    /// As [`Dynamics::at`], with the parameter combinations precomputed.
    #[inline]
    pub fn with_constants(c: &ModelConstants, steering: Steering, psi_dot: f64) -> Self {
        let Steering { sin, tan, sec2 } = steering;
        let m12 = c.wheel2_over_d * tan;
        let inertia = Matrix2::new(c.m11 + c.body_over_d2 * tan * tan, m12, m12, c.wheel2);
        let coriolis = Matrix2::new(
            c.body_over_d2 * tan * sec2 * psi_dot,
            0.0,
            c.wheel2_over_d * sec2 * psi_dot,
            0.0,
        );
        // The 1/a term is the paper's (dimensionally odd), kept as written (docs/DESIGN.md §2).
        let input = Vector2::new(c.n1 + sin * sin, 1.0);
        Self {
            inertia,
            coriolis,
            input,
        }
    }

    /// A = M⁻¹V_m (eq. 14).
    #[inline]
    pub fn drift(&self) -> Matrix2<f64> {
        inverse_2x2(&self.inertia) * self.coriolis
    }

    /// B = M⁻¹N (eq. 14): N diagonal scales the columns of M⁻¹.
    #[inline]
    pub fn input_gain(&self) -> Matrix2<f64> {
        let inv = inverse_2x2(&self.inertia);
        Matrix2::from_columns(&[inv.column(0) * self.input.x, inv.column(1) * self.input.y])
    }

    /// V̇ = −AV + Bτ + d (eq. 14), computed as M⁻¹(Nτ − V_mV) + d.
    #[inline]
    pub fn acceleration(&self, v: [f64; 2], tau: [f64; 2], d: [f64; 2]) -> [f64; 2] {
        self.acceleration_of(&v.into(), &tau.into(), &d.into())
            .into()
    }

    /// [`Dynamics::acceleration`] on nalgebra's vectors.
    #[inline]
    pub fn acceleration_of(
        &self,
        v: &Vector2<f64>,
        tau: &Vector2<f64>,
        d: &Vector2<f64>,
    ) -> Vector2<f64> {
        let rhs = self.input.component_mul(tau) - self.coriolis * v;
        solve_2x2(&self.inertia, &rhs) + d
    }

    /// The torque that produces acceleration `accel` with no disturbance:
    /// τ = B⁻¹(accel + AV) = N⁻¹(M·accel + V_mV).
    #[inline]
    pub fn torque_for(&self, accel: [f64; 2], v: [f64; 2]) -> [f64; 2] {
        let accel = Vector2::from(accel);
        let v = Vector2::from(v);
        (self.inertia * accel + self.coriolis * v)
            .component_div(&self.input)
            .into()
    }
}

/// The full state: pose q = [x, y, θ, ψ, φ] and velocities V = [v, ψ̇].
///
/// Plain arrays, as the wire samples, the trace and every consumer hold them; the integrator
/// works on nalgebra's vectors of the same numbers.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotState {
    pub q: [f64; 5],
    pub v: [f64; 2],
}

impl RobotState {
    #[inline]
    pub fn is_finite(&self) -> bool {
        // `&`, not a short-circuiting `all`: seven tests without a branch each (checked every
        // period).
        self.q
            .iter()
            .chain(&self.v)
            .fold(true, |ok, x| ok & x.is_finite())
    }
}

/// [`RobotState`] as nalgebra's vectors, for the RK4 stage arithmetic; also a state's rate
/// (q̇, V̇).
#[derive(Debug, Clone, Copy)]
struct StateVectors {
    q: Vector5<f64>,
    v: Vector2<f64>,
}

impl StateVectors {
    /// self + h·k.
    #[inline]
    fn axpy(&self, h: f64, k: &StateVectors) -> StateVectors {
        StateVectors {
            q: self.q + k.q * h,
            v: self.v + k.v * h,
        }
    }
}

impl From<&RobotState> for StateVectors {
    #[inline]
    fn from(s: &RobotState) -> Self {
        Self {
            q: s.q.into(),
            v: s.v.into(),
        }
    }
}

impl From<StateVectors> for RobotState {
    #[inline]
    fn from(s: StateVectors) -> Self {
        Self {
            q: s.q.into(),
            v: s.v.into(),
        }
    }
}

/// q̇ = S(q)V (eq. 1, with the columns of docs/DESIGN.md §8) and V̇ from eq. 14.
#[inline]
pub fn state_derivative(
    p: &RobotParameters,
    s: &RobotState,
    tau: [f64; 2],
    d: [f64; 2],
) -> RobotState {
    derivative_near(
        &ModelConstants::new(p),
        &Angle::new(s.q[2]),
        &Angle::new(s.q[3]),
        &s.into(),
        &tau.into(),
        &d.into(),
    )
    .into()
}

/// [`state_derivative`] with the trigonometry taken from nearby angles.
#[inline]
fn derivative_near(
    c: &ModelConstants,
    theta: &Angle,
    psi: &Angle,
    s: &StateVectors,
    tau: &Vector2<f64>,
    d: &Vector2<f64>,
) -> StateVectors {
    let (sin_psi, cos_psi) = psi.sin_cos_near(s.q[3]);
    let (sin_theta, cos_theta) = theta.sin_cos_near(s.q[2]);
    let v = s.v.x;
    let (accel, tan) =
        cleared_acceleration(c, sin_psi, cos_psi, s.v.into(), (*tau).into(), (*d).into());
    StateVectors {
        q: Vector5::new(
            v * cos_theta,
            v * sin_theta,
            v * tan * c.inv_d,
            s.v.y,
            v * c.inv_a,
        ),
        v: accel.into(),
    }
}

/// Substeps of the classical RK4 per control period (docs/DESIGN.md §2).
pub const RK4_SUBSTEPS: u32 = 4;

/// One control period h with τ held (zero-order hold), RK4 in [`RK4_SUBSTEPS`] substeps; the
/// disturbance is evaluated at the stage times.
#[inline]
pub fn integrate_zoh(
    p: &RobotParameters,
    start: &RobotState,
    tau: [f64; 2],
    t0: f64,
    h: f64,
    disturbance: impl Fn(f64) -> [f64; 2],
) -> RobotState {
    let c = ModelConstants::new(p);
    let hs = h / RK4_SUBSTEPS as f64;
    let tau = Vector2::from(tau);
    let d = |t: f64| Vector2::from(disturbance(t));
    let mut s = StateVectors::from(start);
    // The model's sine and cosine once per angle and period; the stages take theirs from the
    // nearby angles.
    let theta = Angle::new(s.q[2]);
    let psi = Angle::new(s.q[3]);
    for j in 0..RK4_SUBSTEPS {
        let t = t0 + j as f64 * hs;
        let f = |state: &StateVectors, d: Vector2<f64>| {
            derivative_near(&c, &theta, &psi, state, &tau, &d)
        };
        let d_mid = d(t + 0.5 * hs);
        let k1 = f(&s, d(t));
        let k2 = f(&s.axpy(0.5 * hs, &k1), d_mid);
        let k3 = f(&s.axpy(0.5 * hs, &k2), d_mid);
        let k4 = f(&s.axpy(hs, &k3), d(t + hs));
        s.q += (k1.q + k2.q * 2.0 + k3.q * 2.0 + k4.q) * (hs / 6.0);
        s.v += (k1.v + k2.v * 2.0 + k3.v * 2.0 + k4.v) * (hs / 6.0);
    }
    s.into()
}

/// The disturbance at the stage times of [`integrate_zoh`] over the period [t0, t0 + h): for
/// each substep j, d at t_j, t_j + h_s/2 and t_j + h_s, with t_j = t0 + j·h_s computed as the
/// integrator computes it. For integrators that take d as numbers, not as a function.
#[inline]
pub fn zoh_stage_disturbances(
    t0: f64,
    h: f64,
    disturbance: impl Fn(f64) -> [f64; 2],
) -> [[[f64; 2]; 3]; RK4_SUBSTEPS as usize] {
    let hs = h / RK4_SUBSTEPS as f64;
    std::array::from_fn(|j| {
        let t = t0 + j as f64 * hs;
        [
            disturbance(t),
            disturbance(t + 0.5 * hs),
            disturbance(t + hs),
        ]
    })
}

/// Distance of ψ from the nearest singular steering angle π/2 + nπ (docs/DESIGN.md §2).
#[inline]
pub fn distance_to_singularity(psi: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, PI};
    // Where the robot steers (|ψ| < π/2, the nearest singularity ±π/2), without the fmod that
    // the general case needs: it cost 1.5 % of a batched period.
    if psi.abs() < FRAC_PI_2 {
        return FRAC_PI_2 - psi.abs();
    }
    let r = (psi - FRAC_PI_2).rem_euclid(PI);
    r.min(PI - r)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The one-division form against M, V_m and N of eq. 13 as matrices, over steering angles
    /// up to the singularity margin, velocities, torques and plants.
    #[test]
    fn the_cleared_form_is_eq_13() {
        let mut worst = 0.0f64;
        for k in 0..4000 {
            let x = k as f64;
            let p = RobotParameters {
                mass: 10.0 * (1.0 + 0.2 * (0.37 * x).sin()),
                inertia_body: 2.0 * (1.0 + 0.2 * (0.51 * x).cos()),
                inertia_wheel: 0.1 * (1.0 + 0.2 * (0.13 * x).sin()),
                wheelbase: 0.5 * (1.0 + 0.2 * (0.71 * x).cos()),
                wheel_radius: 0.1 * (1.0 + 0.2 * (0.29 * x).sin()),
            };
            let psi = (std::f64::consts::FRAC_PI_2 - 0.05) * (0.173 * x).sin();
            let v = [3.0 * (0.41 * x).cos(), 20.0 * (0.23 * x).sin()];
            let tau = [500.0 * (0.19 * x).sin(), 5.0 * (0.31 * x).cos()];
            let d = [0.1 * (0.07 * x).sin(), -0.2];
            let c = ModelConstants::new(&p);
            let (sin, cos) = psi.sin_cos();
            let (got, tan) = cleared_acceleration(&c, sin, cos, v, tau, d);
            let want = Dynamics::at(&p, Steering::new(psi), v[1]).acceleration(v, tau, d);
            for i in 0..2 {
                let scale = want[i].abs().max(1.0);
                worst = worst.max((got[i] - want[i]).abs() / scale);
            }
            worst = worst.max((tan - psi.tan()).abs() / psi.tan().abs().max(1.0));
        }
        assert!(worst < 1e-13, "worst relative difference {worst:e}");
    }

    #[test]
    fn torque_for_inverts_acceleration() {
        let p = RobotParameters::default();
        let dyn_ = Dynamics::at(&p, Steering::new(0.7), -0.4);
        let v = [0.8, -0.4];
        let accel = [0.3, -1.2];
        let tau = dyn_.torque_for(accel, v);
        let back = dyn_.acceleration(v, tau, [0.0; 2]);
        assert!((back[0] - accel[0]).abs() < 1e-12 && (back[1] - accel[1]).abs() < 1e-12);
        // And the explicit A, B form of eq. 14 agrees.
        let a = dyn_.drift() * Vector2::from(v);
        let b = dyn_.input_gain() * Vector2::from(tau);
        assert!((b[0] - a[0] - accel[0]).abs() < 1e-12 && (b[1] - a[1] - accel[1]).abs() < 1e-12);
    }

    #[test]
    fn closed_form_solve_and_inverse_agree_with_lu() {
        let p = RobotParameters::default();
        for psi in [-1.4, -0.7, 0.0, 0.3, 1.2] {
            let m = Dynamics::at(&p, Steering::new(psi), 0.5).inertia;
            let b = Vector2::new(0.8, -2.5);
            let lu = m.lu();
            let (x, x_lu) = (solve_2x2(&m, &b), lu.solve(&b).unwrap());
            assert!(
                (x - x_lu).norm() <= 1e-14 * x_lu.norm(),
                "{psi}: {x} {x_lu}"
            );
            let (inv, inv_lu) = (inverse_2x2(&m), lu.try_inverse().unwrap());
            assert!((inv - inv_lu).norm() <= 1e-14 * inv_lu.norm(), "{psi}");
        }
        assert!(
            !solve_2x2(&Matrix2::new(1.0, 2.0, 2.0, 4.0), &Vector2::new(1.0, 0.0))
                .iter()
                .all(|x| x.is_finite())
        );
    }

    #[test]
    fn nearby_angles_agree_with_libm() {
        for base in [-3.0, -0.7, 0.0, 0.4, 1.5, 2.9] {
            let angle = Angle::new(base);
            for k in -100..=100 {
                // Offsets up to NEAR_LIMIT, where the series ends.
                let x = base + k as f64 * 1e-4;
                let (s, c) = angle.sin_cos_near(x);
                assert!(
                    (s - x.sin()).abs() < 4e-16 && (c - x.cos()).abs() < 4e-16,
                    "{base} {x}"
                );
            }
            let far = base + 0.5;
            assert_eq!(angle.sin_cos_near(far), far.sin_cos());
        }
    }

    /// The model's sine and cosine: within 2 ulp of libm's on both sides of every anchor and
    /// at the ties between two; libm's own far out (there an angle is its own anchor, or too
    /// far from it for the series); NaN for what is not finite.
    #[test]
    fn the_model_sine_and_cosine_are_libm_s_to_rounding() {
        let ulp = |y: f64| f64::EPSILON * y.abs().max(f64::MIN_POSITIVE);
        for k in -1000..=1000 {
            let a = k as f64 * ANCHOR_STEP;
            for x in [
                a,
                a + ANCHOR_STEP / 2.0,
                a - ANCHOR_STEP / 2.0,
                a + 1e-3,
                a - 3e-3,
                1e5 + a,
            ] {
                let (s, c) = sin_cos(x);
                assert!((s - x.sin()).abs() <= 2.0 * ulp(x.sin()), "sin {x}: {s}");
                assert!((c - x.cos()).abs() <= 2.0 * ulp(x.cos()), "cos {x}: {c}");
            }
        }
        assert_eq!(anchor(0.5 * ANCHOR_STEP), 0.0, "ties to even");
        assert_eq!(anchor(1.5 * ANCHOR_STEP), 2.0 * ANCHOR_STEP);
        for huge in [3e13, -1e17, 1e300] {
            assert_eq!(sin_cos(huge), huge.sin_cos());
        }
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (s, c) = sin_cos(bad);
            assert!(s.is_nan() && c.is_nan(), "{bad}");
        }
    }

    /// The cache answers as the function does, bit for bit, as the angle wanders over anchors
    /// and jumps.
    #[test]
    fn the_cache_gives_sin_cos_bits() {
        let mut cache = SinCosCache::default();
        for k in 0..20_000 {
            let t = k as f64 * 1e-3;
            let x = match k {
                5000 => 1e20,
                5001 => f64::NAN,
                _ => 0.6 * (2.0 * t).sin() + 0.01 * t,
            };
            let (want, got) = (sin_cos(x), cache.sin_cos(x));
            assert_eq!(
                (want.0.to_bits(), want.1.to_bits()),
                (got.0.to_bits(), got.1.to_bits()),
                "{x}"
            );
        }
    }

    #[test]
    fn distance_to_singularity_wraps() {
        use std::f64::consts::FRAC_PI_2;
        assert!((distance_to_singularity(0.0) - FRAC_PI_2).abs() < 1e-15);
        assert!(distance_to_singularity(FRAC_PI_2) < 1e-15);
        assert!(distance_to_singularity(-FRAC_PI_2 - 0.01) < 0.0100001);
        assert!((distance_to_singularity(3.0 * FRAC_PI_2 - 0.2) - 0.2).abs() < 1e-12);
        // The fast path and the general one agree on either side of ±π/2.
        for k in 0..=2000 {
            let psi = -4.0 + k as f64 * 0.004;
            let general = {
                let r = (psi - FRAC_PI_2).rem_euclid(std::f64::consts::PI);
                r.min(std::f64::consts::PI - r)
            };
            assert!(
                (distance_to_singularity(psi) - general).abs() < 1e-15,
                "ψ = {psi}"
            );
        }
    }

    #[test]
    fn rk4_is_fourth_order_on_free_rolling() {
        // With τ = 0, ψ̇ = 0 and ψ fixed the robot rolls on a circle at constant v: the position
        // after one period is known in closed form.
        let p = RobotParameters::default();
        let psi = 0.3;
        let start = RobotState {
            q: [0.0, 0.0, 0.0, psi, 0.0],
            v: [1.0, 0.0],
        };
        let h = 0.01;
        let end = integrate_zoh(&p, &start, [0.0; 2], 0.0, h, |_| [0.0; 2]);
        let omega = psi.tan() / p.wheelbase;
        let exact_x = (omega * h).sin() / omega;
        let exact_y = (1.0 - (omega * h).cos()) / omega;
        assert!((end.q[0] - exact_x).abs() < 1e-14, "{}", end.q[0] - exact_x);
        assert!((end.q[1] - exact_y).abs() < 1e-14);
        assert_eq!(end.v, [1.0, 0.0]);
    }
}
