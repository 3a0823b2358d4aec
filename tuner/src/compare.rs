//! `tuner compare`: the paper's Tab. 3 as a product feature. The three manual gain sets of
//! Tab. 3, GWO tuned afresh (seeded) under each of the four criteria, and the IT2 fuzzy
//! scheduler, each run on the nominal scenario and on its disturbed variant.
//!
//! GWO tunes on the nominal variant only, as the paper tunes offline on the model; the
//! disturbed variant then shows how each gain set copes with what it was not tuned for.

use crate::contenders::{contenders, Contender, ContenderKind};
use crate::gwo::GwoConfig;
use crate::number_format::fmt_num;
use crate::progress::iteration_bar;
use crate::robust::RobustTuning;
use crate::simulation::{simulate, SimulationRun, SimulationSetup};
use crate::sweep::stats::Measure;
use crate::sweep::{SourceSummary, SweepFile};
use crate::tuning::{tune, TuningProblem};
use crate::tuning_files::{gwo_source, write_gain_file};
use anyhow::Context;
use contract::metrics::ChannelMetrics;
use contract::{Criterion, DisturbanceSpec, GainSet, Scenario, Status};
use controller::fuzzy::It2FuzzyScheduler;
use controller::schedule::GainSchedule;
use controller::LawKind;
use output::{optional_seconds, run_directory};
use std::fmt::Write as _;
use std::path::PathBuf;

/// `tuner compare`, resolved.
#[derive(Debug, Clone)]
pub struct CompareRequest {
    /// The nominal scenario; the disturbed variant is derived from it.
    pub nominal: Scenario,
    /// `sc` or `sc-discrete`.
    pub law: LawKind,
    pub config: GwoConfig,
    /// What every GWO column tunes, validated: each column sets its own criterion.
    pub problem: TuningProblem,
    /// The fuzzy column's scheduler, checked against the law and the scenario's period.
    pub scheduler: It2FuzzyScheduler,
    /// Also a robust GWO set per criterion, and every column ranked on held-out draws.
    pub robust: Option<RobustTuning>,
    /// Draws of the held-out sweep.
    pub held_out: u64,
    /// Output folder (default: runs/compare-<scenario>-<time>-<pid>).
    pub out: Option<PathBuf>,
    /// Whether the overlay plots (and the held-out box plots) are written.
    pub plots: bool,
    pub as_given: AsGiven,
}

/// What compare.md's header quotes as it was given, so that its command reruns the comparison.
#[derive(Debug, Clone, Default)]
pub struct AsGiven {
    /// A scenario name or file.
    pub scenario: String,
    /// `lo,hi` of k1 and k2.
    pub k_bounds: String,
    /// `lo,hi` of T1 and T2.
    pub t_bounds: String,
    pub fuzzy_config: Option<PathBuf>,
}

/// The scenario with the paper's disturbance (eq. 43) added, named `<name>-disturbed`. For
/// `slalom` and `paper` this is exactly the shipped `-disturbed` scenario.
pub fn disturbed_variant(nominal: &Scenario) -> Scenario {
    let mut s = nominal.clone();
    s.disturbance.push(DisturbanceSpec::PAPER);
    s.name = format!("{}-disturbed", nominal.name);
    s.description = format!(
        "{} with the paper's disturbance d = [sin pi t, cos pi t] (eq. 43) added",
        nominal.name
    );
    s
}

/// All columns run on one variant of the scenario.
#[derive(Debug, Clone)]
pub struct VariantRuns {
    pub scenario: Scenario,
    pub disturbed: bool,
    /// In the order of [`Comparison::contenders`].
    pub runs: Vec<SimulationRun>,
}

#[derive(Debug, Clone)]
pub struct Comparison {
    pub law: LawKind,
    pub contenders: Vec<Contender>,
    pub variants: Vec<VariantRuns>,
}

/// Runs every contender on `nominal` and on its disturbed variant, with traces.
pub fn run_variants(
    nominal: &Scenario,
    law: LawKind,
    contenders: &[Contender],
) -> anyhow::Result<Vec<VariantRuns>> {
    [(nominal.clone(), false), (disturbed_variant(nominal), true)]
        .into_iter()
        .map(|(scenario, disturbed)| {
            let runs = contenders
                .iter()
                .map(|c| {
                    let gains = c
                        .gains
                        .or_else(|| c.schedule.initial_gains(&scenario))
                        .expect("a contender without gains is scheduled");
                    let setup = SimulationSetup {
                        scenario: scenario.clone(),
                        law,
                        gains,
                        schedule: c.schedule.clone(),
                        record_trace: true,
                    };
                    simulate(&setup).with_context(|| format!("{} on {}", c.label, scenario.name))
                })
                .collect::<anyhow::Result<Vec<_>>>()?;
            Ok(VariantRuns {
                scenario,
                disturbed,
                runs,
            })
        })
        .collect()
}

/// One metric row: label and the value of each run.
type Row = (String, Box<dyn Fn(&SimulationRun) -> String>);

fn channel_rows(
    name: &'static str,
    unit: &'static str,
    channel: fn(&SimulationRun) -> &ChannelMetrics,
) -> Vec<Row> {
    let row = |label: String, f: Box<dyn Fn(&SimulationRun) -> String>| (label, f);
    vec![
        row(
            format!("mean \\|e_{name}\\| ({unit})"),
            Box::new(move |r| fmt_num(channel(r).mean_abs_error)),
        ),
        row(
            format!("max \\|e_{name}\\| ({unit})"),
            Box::new(move |r| fmt_num(channel(r).max_abs_error)),
        ),
        row(
            format!("ISE {name}"),
            Box::new(move |r| fmt_num(channel(r).ise)),
        ),
        row(
            format!("ITSE {name}"),
            Box::new(move |r| fmt_num(channel(r).itse)),
        ),
        row(
            format!("IAE {name}"),
            Box::new(move |r| fmt_num(channel(r).iae)),
        ),
        row(
            format!("ITAE {name}"),
            Box::new(move |r| fmt_num(channel(r).itae)),
        ),
        row(
            format!("rise {name} (s)"),
            Box::new(move |r| optional_seconds(channel(r).rise_time_s)),
        ),
        row(
            format!("settle {name} (s)"),
            Box::new(move |r| optional_seconds(channel(r).settling_time_s)),
        ),
    ]
}

/// The gain column of a run: the fixed value, or the scheduled range.
fn gain_cell(run: &SimulationRun, contender: &Contender, index: usize) -> String {
    match contender.gains {
        Some(g) => fmt_num(g.to_array()[index]),
        None => {
            let values = run.trace.iter().map(|r| r.gains[index]);
            let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
            format!("{}–{}", fmt_num(lo), fmt_num(hi))
        }
    }
}

/// Contenders ordered by a total criterion on one variant (completed runs first).
pub fn ranking(variant: &VariantRuns, criterion: Criterion) -> Vec<usize> {
    let mut order: Vec<usize> = (0..variant.runs.len()).collect();
    let key = |i: usize| {
        let r = &variant.runs[i];
        (
            r.outcome.status != Status::Completed,
            r.metrics.total.get(criterion),
        )
    };
    order.sort_by(|&a, &b| {
        let (ka, kb) = (key(a), key(b));
        ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
    });
    order
}

impl Comparison {
    /// The markdown report: one table per variant (rows are metrics, columns contenders, as in
    /// Tab. 3) and the ranking of every column under each summed criterion.
    pub fn markdown(&self, header: &str) -> String {
        let mut md = String::new();
        let _ = writeln!(md, "{header}");
        let mut rows: Vec<Row> = Vec::new();
        rows.push((
            "outcome".into(),
            Box::new(|r| r.outcome.status.name().to_string()),
        ));
        rows.extend(channel_rows("v", "m/s", |r| &r.metrics.v));
        rows.extend(channel_rows("ψ̇", "rad/s", |r| &r.metrics.psi_dot));
        for (label, i) in [("τ1 peak (N·m)", 0), ("τ2 peak (N·m)", 1)] {
            rows.push((
                label.into(),
                Box::new(move |r| fmt_num(r.metrics.torque.peak[i])),
            ));
        }
        for (label, i) in [("τ1 TV (N·m/s)", 0), ("τ2 TV (N·m/s)", 1)] {
            rows.push((
                label.into(),
                Box::new(move |r| fmt_num(r.metrics.torque.total_variation_per_s[i])),
            ));
        }
        for criterion in Criterion::ALL {
            rows.push((
                format!("Σ {}", criterion.name().to_uppercase()),
                Box::new(move |r| fmt_num(r.metrics.total.get(criterion))),
            ));
        }

        for variant in &self.variants {
            let s = &variant.scenario;
            let _ = writeln!(
                md,
                "\n## {} ({} s, h = {} s, law {}){}\n",
                s.name,
                s.duration_s,
                s.dt_s,
                self.law,
                if variant.disturbed {
                    ": the nominal scenario with d = [sin πt, cos πt] (eq. 43) added"
                } else {
                    ""
                }
            );
            let _ = write!(md, "| metric |");
            for c in &self.contenders {
                let _ = write!(md, " {} |", c.label);
            }
            let _ = write!(md, "\n|---|");
            for _ in &self.contenders {
                let _ = write!(md, "---:|");
            }
            md.push('\n');
            for (index, name) in ["k1", "k2", "T1 (s)", "T2 (s)"].into_iter().enumerate() {
                let _ = write!(md, "| {name} |");
                for (c, r) in self.contenders.iter().zip(&variant.runs) {
                    let _ = write!(md, " {} |", gain_cell(r, c, index));
                }
                md.push('\n');
            }
            for (label, value) in &rows {
                let _ = write!(md, "| {label} |");
                for r in &variant.runs {
                    let _ = write!(md, " {} |", value(r));
                }
                md.push('\n');
            }
            let _ = writeln!(
                md,
                "\nRanking on {} (Σ over both channels, best first):\n",
                s.name
            );
            for criterion in Criterion::ALL {
                let order = ranking(variant, criterion);
                let names: Vec<String> = order
                    .iter()
                    .map(|&i| {
                        format!(
                            "{} {}",
                            self.contenders[i].label,
                            fmt_num(variant.runs[i].metrics.total.get(criterion))
                        )
                    })
                    .collect();
                let fuzzy = self
                    .contenders
                    .iter()
                    .position(|c| c.kind == ContenderKind::Fuzzy);
                let among_gwo = fuzzy.map(|f| {
                    order
                        .iter()
                        .filter(|&&i| {
                            matches!(
                                self.contenders[i].kind,
                                ContenderKind::Gwo { robust: None, .. } | ContenderKind::Fuzzy
                            )
                        })
                        .position(|&i| i == f)
                        .map_or(0, |p| p + 1)
                });
                let _ = write!(
                    md,
                    "- Σ {}: {}",
                    criterion.name().to_uppercase(),
                    names.join(" < ")
                );
                if let (Some(f), Some(rank)) = (fuzzy, among_gwo) {
                    let overall = order.iter().position(|&i| i == f).map_or(0, |p| p + 1);
                    let _ = write!(
                        md,
                        " — fuzzy ranks {overall}/{} overall, {rank}/5 against the four GWO sets",
                        order.len()
                    );
                }
                md.push('\n');
            }
        }
        md
    }

    pub fn to_json(&self) -> serde_json::Value {
        let contenders: Vec<serde_json::Value> = self
            .contenders
            .iter()
            .map(|c| {
                let mut value = serde_json::json!({
                    "label": c.label,
                    "kind": match c.kind {
                        ContenderKind::Manual => "manual",
                        ContenderKind::Gwo { robust: None, .. } => "gwo",
                        ContenderKind::Gwo { robust: Some(_), .. } => "robust-gwo",
                        ContenderKind::Fuzzy => "fuzzy",
                    },
                    "gains": c.gains,
                    "scheduler": c.schedule.name(),
                });
                if let ContenderKind::Gwo {
                    criterion,
                    fitness,
                    evaluations,
                    convergence,
                    robust,
                } = &c.kind
                {
                    value["gwo"] = serde_json::json!({
                        "criterion": criterion,
                        "fitness": fitness,
                        "evaluations": evaluations,
                        "convergence": convergence,
                        "robust": robust.map(|(draws, risk)| serde_json::json!({
                            "draws": draws,
                            "risk": risk.name(),
                        })),
                    });
                }
                value
            })
            .collect();
        let variants: Vec<serde_json::Value> = self
            .variants
            .iter()
            .map(|v| {
                let runs: Vec<serde_json::Value> = self
                    .contenders
                    .iter()
                    .zip(&v.runs)
                    .map(|(c, r)| {
                        serde_json::json!({
                            "label": c.label,
                            "initial_gains": r.trace.first().map(|row| GainSet::from_array(row.gains)),
                            "outcome": r.outcome,
                            "metrics": r.metrics,
                            "gain_updates": {
                                "applied": r.gain_updates.applied,
                                "refused": r.gain_updates.refused,
                            },
                        })
                    })
                    .collect();
                let ranking: serde_json::Map<String, serde_json::Value> = Criterion::ALL
                    .into_iter()
                    .map(|criterion| {
                        let labels: Vec<&str> = ranking(v, criterion)
                            .into_iter()
                            .map(|i| self.contenders[i].label.as_str())
                            .collect();
                        (criterion.name().to_string(), serde_json::json!(labels))
                    })
                    .collect();
                serde_json::json!({
                    "scenario": v.scenario.name,
                    "disturbed": v.disturbed,
                    "runs": runs,
                    "ranking": ranking,
                })
            })
            .collect();
        serde_json::json!({
            "law": self.law.name(),
            "contenders": contenders,
            "variants": variants,
        })
    }
}

/// Runs `tuner compare`: tunes, runs every column on both variants, writes compare.md,
/// compare.json, the gain files and the plots, and prints the markdown.
pub fn run(request: &CompareRequest) -> anyhow::Result<i32> {
    let nominal = &request.nominal;
    let law = request.law;
    let config = request.config;
    let robust = match &request.robust {
        Some(r) => Some((r, r.criterion(nominal)?, r.record(nominal)?)),
        None => None,
    };
    let problem_for = |criterion: Criterion| TuningProblem {
        criterion,
        ..request.problem.clone()
    };
    let dir = run_directory(request.out.as_deref(), &format!("compare-{}", nominal.name))?;

    let started = std::time::Instant::now();
    let contenders = contenders(request.scheduler.clone(), |criterion| {
        let problem = problem_for(criterion);
        let bar = iteration_bar(config.iterations, gwo_source(criterion));
        let result = tune(&problem, config, |_, best| {
            bar.set_message(format!("{best:.6e}"));
            bar.inc(1);
        })?;
        bar.finish_and_clear();
        let path = dir.join(format!("{}.toml", gwo_source(criterion)));
        write_gain_file(&path, result.gains, gwo_source(criterion), None)?;
        Ok((result.gains, ContenderKind::gwo(criterion, result, None)))
    })?;
    let mut contenders = contenders;
    if let Some((_, criterion, record)) = &robust {
        let fuzzy_at = contenders.len() - 1;
        for (i, c) in Criterion::ALL.into_iter().enumerate() {
            let mut problem = problem_for(c);
            problem.robust = Some(criterion.clone());
            let label = format!("robust GWO {}", problem.criterion.name().to_uppercase());
            let bar = iteration_bar(config.iterations, label.clone());
            let result = tune(&problem, config, |_, best| {
                bar.set_message(format!("{best:.6e}"));
                bar.inc(1);
            })?;
            bar.finish_and_clear();
            let g = result.gains;
            let source = format!("{}-robust", gwo_source(problem.criterion));
            let path = dir.join(format!("{source}.toml"));
            write_gain_file(&path, g, source, Some(record.clone()))?;
            contenders.insert(
                fuzzy_at + i,
                Contender {
                    label,
                    kind: ContenderKind::gwo(
                        problem.criterion,
                        result,
                        Some((criterion.draws.len(), criterion.risk)),
                    ),
                    gains: Some(g),
                    schedule: GainSchedule::Fixed,
                },
            );
        }
    }
    let tuning_s = started.elapsed().as_secs_f64();
    let variants = run_variants(nominal, law, &contenders)?;
    let comparison = Comparison {
        law,
        contenders,
        variants,
    };

    let given = &request.as_given;
    let effort_weight = request.problem.effort_weight;
    let header = format!(
        "# Comparison on {}: Tab. 3's manual sets, GWO ({} wolves × {} iterations, seed {}, \
         k ∈ [{}], T ∈ [{}] s, effort weight {}) tuned on {} per criterion, and the IT2 fuzzy \
         scheduler\n\nCommand: `tuner compare --scenario {} --law {} --seed {} --wolves {} \
         --iterations {} --k-bounds {} --t-bounds {} --effort-weight {}{}`",
        nominal.name,
        config.wolves,
        config.iterations,
        config.seed,
        given.k_bounds,
        given.t_bounds,
        effort_weight,
        nominal.name,
        given.scenario,
        law,
        config.seed,
        config.wolves,
        config.iterations,
        given.k_bounds,
        given.t_bounds,
        effort_weight,
        given
            .fuzzy_config
            .as_ref()
            .map(|p| format!(" --fuzzy-config {}", p.display()))
            .unwrap_or_default(),
    );
    let mut markdown = comparison.markdown(&header);
    let mut json = comparison.to_json();
    if let Some((robust, _, _)) = robust {
        let held_out = held_out_sweep(request, robust, &comparison.contenders)?;
        let folder = dir.join("held-out");
        crate::sweep::write_outputs(&held_out, &folder, request.plots)?;
        markdown.push_str(&held_out_markdown(&held_out));
        json["held_out"] = serde_json::json!({
            "folder": folder.display().to_string(),
            "first_draw": held_out.draws.first().map(|d| d.draw),
            "draws": held_out.draws.len(),
            "seed": held_out.identity.seed,
            "ranking": held_out_ranking(&held_out)
                .into_iter()
                .map(|(c, order)| (c.name().to_string(), serde_json::json!(order)))
                .collect::<serde_json::Map<_, _>>(),
        });
    }
    let md_path = dir.join("compare.md");
    std::fs::write(&md_path, &markdown)
        .with_context(|| format!("cannot write {}", md_path.display()))?;
    let json_path = dir.join("compare.json");
    let json = serde_json::to_string_pretty(&json)?;
    std::fs::write(&json_path, json + "\n")
        .with_context(|| format!("cannot write {}", json_path.display()))?;
    if request.plots {
        for variant in &comparison.variants {
            let runs: Vec<(String, &[contract::TraceRow])> = comparison
                .contenders
                .iter()
                .zip(&variant.runs)
                .map(|(c, r)| (c.label.clone(), r.trace.as_slice()))
                .collect();
            output::plots::write_overlay_plots(&dir, &runs, &format!("{}_", variant.scenario.name))
                .with_context(|| format!("cannot write plots into {}", dir.display()))?;
        }
    }
    println!("{markdown}");
    println!(
        "GWO tuning took {tuning_s:.1} s, everything {:.1} s; files in {}",
        started.elapsed().as_secs_f64(),
        dir.display()
    );
    Ok(0)
}

/// Every column on the draws after those the robust sets were tuned on.
fn held_out_sweep(
    request: &CompareRequest,
    robust: &RobustTuning,
    contenders: &[Contender],
) -> anyhow::Result<SweepFile> {
    let nominal = &request.nominal;
    let draws = robust.held_out(nominal, request.held_out)?;
    let bar = indicatif::ProgressBar::new((draws.len() * contenders.len()) as u64);
    let results = crate::sweep::run_draws(
        &draws,
        contenders,
        request.law,
        request.config.threads,
        &bar,
    )?;
    bar.finish_and_clear();
    crate::sweep::sweep_file(
        nominal,
        request.law,
        robust.seed,
        robust.draws + request.held_out,
        robust.uncertainty.clone(),
        Measure::Iae,
        contenders,
        draws,
        results,
        None,
    )
}

/// Per criterion, the columns by their held-out p90 (a failed p90 last), then by mean.
fn held_out_ranking(sweep: &SweepFile) -> Vec<(Criterion, Vec<String>)> {
    Criterion::ALL
        .into_iter()
        .map(|criterion| {
            let m = Measure::from(criterion);
            let mut order: Vec<&SourceSummary> = sweep.summary.iter().collect();
            let key = |s: &SourceSummary| {
                let st = &s.measures[m.name()];
                (
                    st.p90.unwrap_or(f64::INFINITY),
                    st.mean.unwrap_or(f64::INFINITY),
                )
            };
            order.sort_by(|a, b| {
                let (ka, kb) = (key(a), key(b));
                ka.0.total_cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
            });
            (
                criterion,
                order.into_iter().map(|s| s.source.clone()).collect(),
            )
        })
        .collect()
}

fn held_out_markdown(sweep: &SweepFile) -> String {
    let first = sweep.draws.first().map_or(0, |d| d.draw);
    let mut md = format!(
        "\n## Held-out sweep: draws {first}–{} of seed {} (the robust sets were tuned on draws 0–{})\n\n",
        first + sweep.draws.len() as u64 - 1,
        sweep.identity.seed,
        first.saturating_sub(1),
    );
    md.push_str(&crate::sweep::markdown(sweep));
    md.push_str("\nRanking by held-out p90 (a column whose p90 run failed ranks last):\n\n");
    for (criterion, order) in held_out_ranking(sweep) {
        let _ = writeln!(
            md,
            "- {}: {}",
            criterion.name().to_uppercase(),
            order.join(" < ")
        );
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_disturbed_variant_of_slalom_is_the_shipped_slalom_disturbed() {
        let derived = disturbed_variant(&Scenario::resolve("slalom").unwrap());
        let shipped = Scenario::resolve("slalom-disturbed").unwrap();
        assert_eq!(derived.name, shipped.name);
        assert_eq!(derived.reference, shipped.reference);
        assert_eq!(derived.disturbance, shipped.disturbance);
        assert_eq!(derived.plant, shipped.plant);
        assert_eq!(derived.initial, shipped.initial);
        assert_eq!(
            (derived.duration_s, derived.dt_s),
            (shipped.duration_s, shipped.dt_s)
        );
    }
}
