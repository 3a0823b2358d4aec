//! `tuner compare`: the paper's Tab. 3 as a product feature. The three manual gain sets of
//! Tab. 3, GWO tuned afresh (seeded) under each of the four criteria, and the IT2 fuzzy
//! scheduler, each run on the nominal scenario and on its disturbed variant.
//!
//! GWO tunes on the nominal variant only, as the paper tunes offline on the model; the
//! disturbed variant then shows how each gain set copes with what it was not tuned for.

use crate::commands::{gwo_source, iteration_bar, OptimiserArgs, RobustArgs};
use crate::simulation::{simulate, SimulationRun, SimulationSetup};
use crate::sweep::stats::{Measure, Risk};
use crate::sweep::SweepFile;
use crate::table::PAPER_TABLE_3;
use crate::tuning::{tune, TuningProblem};
use anyhow::Context;
use clap::Args;
use contract::inputs::{resolve_scenario, COMMAND_LINE};
use contract::metrics::ChannelMetrics;
use contract::{ConfigError, Criterion, DisturbanceSpec, GainSet, Scenario, Status};
use controller::fuzzy::It2FuzzyScheduler;
use controller::schedule::{fuzzy_scheduler_for_law, GainSchedule};
use controller::LawKind;
use output::{optional_seconds, run_directory};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The nominal scenario (name or TOML file); the disturbed variant adds the paper's
    /// d = [sin πt, cos πt] (eq. 43) to it.
    #[arg(long, default_value = "slalom")]
    pub scenario: String,
    /// sc or sc-discrete.
    #[arg(long, default_value = "sc")]
    pub law: LawKind,
    #[command(flatten)]
    pub optimiser: OptimiserArgs,
    /// Fuzzy configuration (TOML) of the fuzzy column; the defaults of DESIGN.md §4 without it.
    #[arg(long, value_name = "FILE")]
    pub fuzzy_config: Option<PathBuf>,
    /// Output folder (default: runs/compare-<scenario>-<time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not write the overlay plots.
    #[arg(long)]
    pub no_plots: bool,
    /// With --robust N: also tune a robust GWO set per criterion on N draws, and rank every
    /// column on a held-out sweep of other draws.
    #[command(flatten)]
    pub robust: RobustArgs,
    /// Draws of the held-out sweep (draws N to N + this − 1 of the same seed, so none of
    /// them was seen in tuning).
    #[arg(long, default_value_t = 200, requires = "robust")]
    pub held_out: u64,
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

/// How a column's gains are chosen.
#[derive(Debug, Clone, PartialEq)]
pub enum ContenderKind {
    /// A column of the paper's Tab. 3.
    Manual,
    /// Tuned here by GWO on the nominal scenario, or with `robust` on the risk over that many
    /// sampled models.
    Gwo {
        criterion: Criterion,
        fitness: f64,
        evaluations: usize,
        convergence: Vec<f64>,
        robust: Option<(usize, Risk)>,
    },
    /// The IT2 fuzzy scheduler.
    Fuzzy,
}

impl ContenderKind {
    /// The kind of a column tuned by GWO: exact-model, or with `robust` over sampled models.
    pub fn gwo(
        criterion: Criterion,
        result: crate::tuning::TuningResult,
        robust: Option<(usize, Risk)>,
    ) -> Self {
        ContenderKind::Gwo {
            criterion,
            fitness: result.evaluation.fitness,
            evaluations: result.evaluations,
            convergence: result.convergence,
            robust,
        }
    }
}

/// One column of the comparison.
#[derive(Debug, Clone)]
pub struct Contender {
    pub label: String,
    pub kind: ContenderKind,
    /// Fixed gains, or for the fuzzy column `None` (its initial set depends on the scenario).
    pub gains: Option<GainSet>,
    pub schedule: GainSchedule,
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

/// The manual columns of Tab. 3 and one GWO column per criterion (tuned by `tune_one`), then
/// the fuzzy column.
pub fn contenders(
    scheduler: It2FuzzyScheduler,
    mut tune_one: impl FnMut(Criterion) -> anyhow::Result<(GainSet, ContenderKind)>,
) -> anyhow::Result<Vec<Contender>> {
    let mut out: Vec<Contender> = PAPER_TABLE_3
        .iter()
        .filter(|c| c.label.starts_with("manual"))
        .map(|c| Contender {
            label: c.label.to_string(),
            kind: ContenderKind::Manual,
            gains: Some(c.gains),
            schedule: GainSchedule::Fixed,
        })
        .collect();
    for criterion in Criterion::ALL {
        let (gains, kind) = tune_one(criterion)?;
        out.push(Contender {
            label: format!("GWO {}", criterion.name().to_uppercase()),
            kind,
            gains: Some(gains),
            schedule: GainSchedule::Fixed,
        });
    }
    out.push(Contender {
        label: "fuzzy".to_string(),
        kind: ContenderKind::Fuzzy,
        gains: None,
        schedule: GainSchedule::Fuzzy(Box::new(scheduler)),
    });
    Ok(out)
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

/// A number in 4 significant digits, fixed-point where that stays short.
pub fn fmt_num(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return x.to_string();
    }
    let magnitude = x.abs().log10().floor() as i32;
    if (-3..5).contains(&magnitude) {
        format!("{:.*}", (3 - magnitude).max(0) as usize, x)
    } else {
        format!("{x:.3e}")
    }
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

pub fn run(args: &CompareArgs) -> anyhow::Result<i32> {
    let nominal = resolve_scenario(&args.scenario, None)?;
    if !matches!(args.law, LawKind::Sc | LawKind::ScDiscrete) {
        return Err(ConfigError::new(
            COMMAND_LINE,
            "--law",
            format!(
                "is `{}`; compare runs the synergetic laws sc and sc-discrete",
                args.law
            ),
        )
        .into());
    }
    let config = args.optimiser.config()?;
    // Validate every criterion's problem before the first simulation.
    let problems: Vec<TuningProblem> = Criterion::ALL
        .into_iter()
        .map(|c| args.optimiser.problem(nominal.clone(), args.law, c))
        .collect::<Result<_, _>>()?;
    let scheduler = fuzzy_scheduler_for_law(args.fuzzy_config.as_deref(), args.law, nominal.dt_s)?;
    let dir = run_directory(args.out.as_deref(), &format!("compare-{}", nominal.name))?;

    let started = std::time::Instant::now();
    let contenders = contenders(scheduler, |criterion| {
        let problem = &problems[Criterion::ALL
            .iter()
            .position(|c| *c == criterion)
            .expect("every criterion has a problem")];
        let bar = iteration_bar(config.iterations, gwo_source(criterion));
        let result = tune(problem, config, |_, best| {
            bar.set_message(format!("{best:.6e}"));
            bar.inc(1);
        })?;
        bar.finish_and_clear();
        let g = result.gains;
        let file = contract::GainFile {
            k1: g.k1,
            k2: g.k2,
            t1: g.t1,
            t2: g.t2,
            source: Some(gwo_source(criterion)),
            robust: None,
        };
        let path = dir.join(format!("{}.toml", gwo_source(criterion)));
        std::fs::write(&path, file.to_toml())
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok((result.gains, ContenderKind::gwo(criterion, result, None)))
    })?;
    let mut contenders = contenders;
    let robust = args.robust.criterion(&nominal, config.seed)?;
    if let Some((criterion, record)) = &robust {
        let fuzzy_at = contenders.len() - 1;
        for (i, problem) in problems.iter().enumerate() {
            let mut problem = problem.clone();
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
            let file = contract::GainFile {
                k1: g.k1,
                k2: g.k2,
                t1: g.t1,
                t2: g.t2,
                source: Some(source.clone()),
                robust: Some(record.clone()),
            };
            let path = dir.join(format!("{source}.toml"));
            std::fs::write(&path, file.to_toml())
                .with_context(|| format!("cannot write {}", path.display()))?;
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
    let variants = run_variants(&nominal, args.law, &contenders)?;
    let comparison = Comparison {
        law: args.law,
        contenders,
        variants,
    };

    let header = format!(
        "# Comparison on {}: Tab. 3's manual sets, GWO ({} wolves × {} iterations, seed {}, \
         k ∈ [{}], T ∈ [{}] s, effort weight {}) tuned on {} per criterion, and the IT2 fuzzy \
         scheduler\n\nCommand: `tuner compare --scenario {} --law {} --seed {} --wolves {} \
         --iterations {} --k-bounds {} --t-bounds {} --effort-weight {}{}`",
        nominal.name,
        config.wolves,
        config.iterations,
        config.seed,
        args.optimiser.k_bounds,
        args.optimiser.t_bounds,
        args.optimiser.effort_weight,
        nominal.name,
        args.scenario,
        args.law,
        config.seed,
        config.wolves,
        config.iterations,
        args.optimiser.k_bounds,
        args.optimiser.t_bounds,
        args.optimiser.effort_weight,
        args.fuzzy_config
            .as_ref()
            .map(|p| format!(" --fuzzy-config {}", p.display()))
            .unwrap_or_default(),
    );
    let mut markdown = comparison.markdown(&header);
    let mut json = comparison.to_json();
    if robust.is_some() {
        let held_out = held_out_sweep(args, &nominal, config.seed, &comparison.contenders)?;
        let folder = dir.join("held-out");
        crate::sweep::write_outputs(&held_out, &folder, !args.no_plots)?;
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
    if !args.no_plots {
        for variant in &comparison.variants {
            let runs: Vec<(String, &[contract::TraceRow])> = comparison
                .contenders
                .iter()
                .zip(&variant.runs)
                .map(|(c, r)| (c.label.clone(), r.trace.as_slice()))
                .collect();
            crate::plots::write_overlay_plots(&dir, &runs, &format!("{}_", variant.scenario.name))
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
    args: &CompareArgs,
    nominal: &Scenario,
    optimiser_seed: u64,
    contenders: &[Contender],
) -> anyhow::Result<SweepFile> {
    let r = &args.robust;
    let tuned_on = r.robust.unwrap_or(0);
    let spec = crate::sweep::resolve_uncertainty(r.uncertainty.as_deref(), r.delay_ms, nominal)?;
    let seed = r.draw_seed.unwrap_or(optimiser_seed);
    let draws = spec
        .draws(nominal, seed, tuned_on..tuned_on + args.held_out)
        .map_err(|e| e.in_file(COMMAND_LINE))?;
    let bar = indicatif::ProgressBar::new((draws.len() * contenders.len()) as u64);
    let results =
        crate::sweep::run_draws(&draws, contenders, args.law, args.optimiser.threads, &bar)?;
    bar.finish_and_clear();
    crate::sweep::sweep_file(
        nominal,
        args.law,
        seed,
        tuned_on + args.held_out,
        spec,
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
            let mut order: Vec<&crate::sweep::SourceSummary> = sweep.summary.iter().collect();
            let key = |s: &crate::sweep::SourceSummary| {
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

    #[test]
    fn numbers_keep_four_significant_digits() {
        assert_eq!(fmt_num(0.0), "0");
        assert_eq!(fmt_num(0.012345), "0.01235");
        assert_eq!(fmt_num(1.5), "1.500");
        assert_eq!(fmt_num(455.0), "455.0");
        assert_eq!(fmt_num(12345.0), "12345");
        assert_eq!(fmt_num(2.5e-5), "2.500e-5");
        assert_eq!(fmt_num(3.2e7), "3.200e7");
    }
}
