//! Tab. 3 of the paper as printed: its seven gain sets and the numbers it reports for them.
//! `tuner table` reruns them; the manual sets are columns of `tuner compare` and of
//! `tuner sweep --compare`.

use contract::GainSet;
use serde::Serialize;

/// One column of Tab. 3 as printed in the paper (errata of docs/DESIGN.md §8 applied to the labels).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PaperColumn {
    pub label: &'static str,
    pub gains: GainSet,
    pub mean_error_v: f64,
    pub mean_error_psi_dot: f64,
    pub convergence_time_s: f64,
    pub rise_time_v_s: f64,
    pub rise_time_psi_dot_s: f64,
}

/// The seven gain sets of Tab. 3 with the values the paper reports for them.
pub const PAPER_TABLE_3: [PaperColumn; 7] = [
    col(
        "manual 1",
        [10.0, 10.0, 0.1, 0.1],
        [0.0646, 0.0654, 3.0, 0.5, 0.5],
    ),
    col(
        "manual 2",
        [500.0, 500.0, 0.1, 0.1],
        [0.0561, 0.0561, 3.0, 0.5, 0.5],
    ),
    col(
        "manual 3",
        [500.0, 500.0, 0.01, 0.01],
        [0.0123, 0.0120, 3.0, 0.08, 0.08],
    ),
    col(
        "gwo iae",
        [480.0, 480.0, 0.011, 0.001],
        [0.0048, 0.0014, 9.0, 0.01, 0.08],
    ),
    col(
        "gwo itae",
        [401.0, 500.0, 0.01, 0.01],
        [0.0014, 0.0049, 9.0, 0.05, 0.06],
    ),
    col(
        "gwo ise",
        [451.0, 350.0, 0.02, 0.01],
        [0.0194, 0.0131, 3.0, 0.2, 0.1],
    ),
    col(
        "gwo itse",
        [455.0, 497.0, 0.004, 0.003],
        [0.0042, 0.0036, 7.0, 0.03, 0.02],
    ),
];

const fn col(label: &'static str, g: [f64; 4], v: [f64; 5]) -> PaperColumn {
    PaperColumn {
        label,
        gains: GainSet::new(g[0], g[1], g[2], g[3]),
        mean_error_v: v[0],
        mean_error_psi_dot: v[1],
        convergence_time_s: v[2],
        rise_time_v_s: v[3],
        rise_time_psi_dot_s: v[4],
    }
}
