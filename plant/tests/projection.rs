//! The closed forms of M, V_m and N (docs/DESIGN.md §2) against the numerical projection of the
//! paper's 5×5 matrices (eq. 11-13): M = SᵀM̄S, V_m = Sᵀ(M̄Ṡ + V̄_mS), N = SᵀN̄.

use nalgebra::{SMatrix, SVector};
use plant::{Dynamics, RobotParameters, Steering};
use rand::{Rng, SeedableRng};

type M5 = SMatrix<f64, 5, 5>;
type M52 = SMatrix<f64, 5, 2>;

/// S(q) of eq. 1 with the corrected columns (docs/DESIGN.md §8).
fn s_matrix(p: &RobotParameters, q: &[f64; 5]) -> M52 {
    let (th, psi) = (q[2], q[3]);
    M52::from_columns(&[
        SVector::<f64, 5>::from([
            th.cos(),
            th.sin(),
            psi.tan() / p.wheelbase,
            0.0,
            1.0 / p.wheel_radius,
        ]),
        SVector::<f64, 5>::from([0.0, 0.0, 0.0, 1.0, 0.0]),
    ])
}

fn q_dot(p: &RobotParameters, q: &[f64; 5], v: &[f64; 2]) -> SVector<f64, 5> {
    s_matrix(p, q) * SVector::<f64, 2>::from(*v)
}

/// Ṡ by the chain rule along q̇ = S(q)V.
fn s_dot(p: &RobotParameters, q: &[f64; 5], v: &[f64; 2]) -> M52 {
    let qd = q_dot(p, q, v);
    let (th, psi) = (q[2], q[3]);
    let sec2 = 1.0 / psi.cos().powi(2);
    M52::from_columns(&[
        SVector::<f64, 5>::from([
            -th.sin() * qd[2],
            th.cos() * qd[2],
            sec2 * qd[3] / p.wheelbase,
            0.0,
            0.0,
        ]),
        SVector::<f64, 5>::zeros(),
    ])
}

/// The paper's M̄, V̄_m and N̄ (eq. 11).
fn paper_matrices(p: &RobotParameters, q: &[f64; 5], qd: &SVector<f64, 5>) -> (M5, M5, M52) {
    let (m, it, iw, d) = (p.mass, p.inertia_body, p.inertia_wheel, p.wheelbase);
    let (th, psi) = (q[2], q[3]);
    let (s, c) = th.sin_cos();
    #[rustfmt::skip]
    let mbar = M5::from_row_slice(&[
        m, 0.0, -m * s, 0.0, 0.0,
        0.0, m, m * c, 0.0, 0.0,
        -m * s, m * c, it, 2.0 * iw, 0.0,
        0.0, 0.0, 2.0 * iw, 2.0 * iw, 0.0,
        0.0, 0.0, 0.0, 0.0, 8.0 * iw,
    ]);
    let thd = qd[2];
    let mut vbar = M5::zeros();
    vbar[(0, 2)] = -m * thd * c;
    vbar[(1, 2)] = -m * thd * s;
    let nbar = M52::from_columns(&[
        SVector::<f64, 5>::from([c, s, d * psi.sin() * psi.cos(), 0.0, 1.0]),
        SVector::<f64, 5>::from([0.0, 0.0, 0.0, 1.0, 0.0]),
    ]);
    (mbar, vbar, nbar)
}

fn relative_error(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-12)
}

#[test]
fn closed_forms_match_the_projection_at_random_states() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(2021);
    let mut p = RobotParameters::default();
    for case in 0..2000 {
        if case % 100 == 0 {
            // Vary the parameters too, so no term can hide behind a particular value.
            p.wheel_radius = rng.gen_range(0.05..0.3);
            p.wheelbase = rng.gen_range(0.1..0.5);
            p.mass = rng.gen_range(5.0..50.0);
        }
        let q = [
            rng.gen_range(-5.0..5.0),
            rng.gen_range(-5.0..5.0),
            rng.gen_range(-6.3..6.3),
            rng.gen_range(-1.45..1.45),
            rng.gen_range(-10.0..10.0),
        ];
        let v = [rng.gen_range(-3.0..3.0), rng.gen_range(-3.0..3.0)];
        let qd = q_dot(&p, &q, &v);
        let (mbar, vbar, nbar) = paper_matrices(&p, &q, &qd);
        let s = s_matrix(&p, &q);
        let sd = s_dot(&p, &q, &v);
        let m = s.transpose() * mbar * s;
        let vm = s.transpose() * (mbar * sd + vbar * s);
        let n = s.transpose() * nbar;

        let closed = Dynamics::at(&p, Steering::new(q[3]), v[1]);
        for i in 0..2 {
            for j in 0..2 {
                // Entries that vanish analytically come out as rounding noise numerically.
                let scale = m.norm().max(1.0);
                let check = |num: f64, cf: f64, what: &str| {
                    let err = if cf == 0.0 {
                        num.abs() / scale
                    } else {
                        relative_error(num, cf)
                    };
                    assert!(
                        err < 1e-9,
                        "{what}[{i}][{j}] at q={q:?} v={v:?}: numeric {num} closed {cf}"
                    );
                };
                check(m[(i, j)], closed.inertia[(i, j)], "M");
                check(vm[(i, j)], closed.coriolis[(i, j)], "V_m");
                let n_closed = if i == j { closed.input[i] } else { 0.0 };
                check(n[(i, j)], n_closed, "N");
            }
        }
    }
}

#[test]
fn s_dot_agrees_with_a_finite_difference() {
    let p = RobotParameters::default();
    let q = [0.3, -0.2, 0.9, 0.6, 1.0];
    let v = [1.2, -0.7];
    let qd = q_dot(&p, &q, &v);
    let eps = 1e-6;
    let shift = |sign: f64| {
        let mut q2 = q;
        for i in 0..5 {
            q2[i] += sign * eps * qd[i];
        }
        s_matrix(&p, &q2)
    };
    let fd = (shift(1.0) - shift(-1.0)) / (2.0 * eps);
    let sd = s_dot(&p, &q, &v);
    assert!(
        (fd - sd).norm() < 1e-7 * sd.norm().max(1.0),
        "{}",
        (fd - sd).norm()
    );
}
