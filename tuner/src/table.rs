//! `tuner table`: the paper's Tab. 3 rerun on our model, our numbers beside the paper's.

use crate::paper_table::{PaperColumn, PAPER_TABLE_3};
use crate::simulation::{simulate, SimulationSetup};
use contract::{Scenario, Status};
use controller::LawKind;
use output::optional_seconds;
use serde::Serialize;

/// Our numbers for one column.
#[derive(Debug, Clone, Serialize)]
pub struct OurColumn {
    pub status: Status,
    pub mean_error_v: f64,
    pub mean_error_psi_dot: f64,
    /// The later of the two channels' 2 % settling times.
    pub convergence_time_s: Option<f64>,
    pub rise_time_v_s: Option<f64>,
    pub rise_time_psi_dot_s: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct TableRow {
    pub paper: PaperColumn,
    pub ours: OurColumn,
}

/// Why our numbers cannot match the paper's (docs/DESIGN.md §8).
pub const WHY_THEY_DIFFER: &str = "\
Why they differ: Tab. 3 cannot be reproduced from the paper alone. It gives neither the initial \
state (we start at rest, so e(0) = V_d), nor the horizon, nor the wheel radius (we use a = 0.1 m), \
nor the fuzzy sets, and its constant reference psi_dot_d = 1 rad/s drives the steering angle into \
the model's singularity at psi = pi/2 (t = 1.57 s), so no run can last the 3-30 s of its \
convergence times: `paper` stops at 1.4 s. On the exact model the synergetic law makes each error \
obey e(t) = a e^(-t/k) + b e^(-t/T) (docs/DESIGN.md §4), which for k >> T is a first-order decay with \
time constant T: the mean error over the horizon is about e(0)·T/horizon, rise times are T ln 9 \
and settling times 4T, far below the paper's. Tab. 3 also swaps the TISE/ITSE and TIAE/ITAE names \
and lists T2 = 0.00 in Tab. 2 (unusable, T > 0).";

/// Runs the seven columns on `scenario` with the paper's law.
pub fn compute(scenario: &Scenario) -> anyhow::Result<Vec<TableRow>> {
    PAPER_TABLE_3
        .iter()
        .map(|paper| {
            let run = simulate(&SimulationSetup::fixed(
                scenario.clone(),
                LawKind::Sc,
                paper.gains,
                false,
            ))?;
            let m = &run.metrics;
            let convergence_time_s = match (m.v.settling_time_s, m.psi_dot.settling_time_s) {
                (Some(a), Some(b)) => Some(a.max(b)),
                _ => None,
            };
            Ok(TableRow {
                paper: *paper,
                ours: OurColumn {
                    status: run.outcome.status,
                    mean_error_v: m.v.mean_abs_error,
                    mean_error_psi_dot: m.psi_dot.mean_abs_error,
                    convergence_time_s,
                    rise_time_v_s: m.v.rise_time_s,
                    rise_time_psi_dot_s: m.psi_dot.rise_time_s,
                },
            })
        })
        .collect()
}

/// `tuner table`, resolved.
#[derive(Debug, Clone)]
pub struct TableRequest {
    pub scenario: Scenario,
    /// JSON instead of a table.
    pub json: bool,
}

/// `tuner table`: the rows on the scenario, as a table or as JSON.
pub fn run(request: &TableRequest) -> anyhow::Result<i32> {
    let scenario = &request.scenario;
    let rows = compute(scenario)?;
    if request.json {
        let doc = serde_json::json!({
            "scenario": scenario.name,
            "law": "sc",
            "rows": rows,
            "note": WHY_THEY_DIFFER,
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(0);
    }
    println!(
        "Tab. 3 of the paper rerun on `{}` ({} s, h = {} s), law sc; paper / ours",
        scenario.name, scenario.duration_s, scenario.dt_s
    );
    println!(
        "{:<9} {:<24} {:>17} {:>17} {:>14} {:>14} {:>14}",
        "column",
        "k1,k2,T1,T2",
        "mean|e_v| m/s",
        "mean|e_psi| rad/s",
        "converge s",
        "rise v s",
        "rise psi s"
    );
    for row in &rows {
        let (p, o) = (&row.paper, &row.ours);
        let g = p.gains;
        let pair = |a: f64, b: String| format!("{a} / {b}");
        println!(
            "{:<9} {:<24} {:>17} {:>17} {:>14} {:>14} {:>14}{}",
            p.label,
            format!("{},{},{},{}", g.k1, g.k2, g.t1, g.t2),
            pair(p.mean_error_v, format!("{:.4}", o.mean_error_v)),
            pair(p.mean_error_psi_dot, format!("{:.4}", o.mean_error_psi_dot)),
            pair(p.convergence_time_s, optional_seconds(o.convergence_time_s)),
            pair(p.rise_time_v_s, optional_seconds(o.rise_time_v_s)),
            pair(
                p.rise_time_psi_dot_s,
                optional_seconds(o.rise_time_psi_dot_s)
            ),
            if o.status == Status::Completed {
                String::new()
            } else {
                format!("  ({:?})", o.status)
            },
        );
    }
    println!();
    println!("{WHY_THEY_DIFFER}");
    Ok(0)
}
