//! `tuner sweep`: Monte Carlo over model uncertainty. Every gain source runs on the same N
//! draws of the model (common random numbers), and the sweep reports each source's criteria
//! over them: mean, p50, p90, p99, worst, the failure fractions, and the worst draw as a
//! scenario file that `tuner sim --scenario` replays.
//!
//! `--shard K/N` runs the draws i with i mod N = K − 1; `tuner sweep merge` joins the shards'
//! sweep.json files into the one an unsharded run writes, bit for bit, because both go through
//! [`SweepFile::assemble`] and [`write_outputs`] from the same per-run records.

pub mod stats;
pub mod uncertainty;

use crate::batch::simulate_batch;
use crate::commands::OptimiserArgs;
use crate::compare::{contenders, Contender, ContenderKind};
use crate::simulation::SimulationSetup;
use crate::tuning::{tune, TuningProblem};
use anyhow::Context;
use clap::{Args, Subcommand};
use contract::gains::GainFile;
use contract::inputs::{resolve_scenario, COMMAND_LINE};
use contract::{ConfigError, GainSet, Scenario, Status};
use controller::schedule::{fuzzy_scheduler_for_law, GainSchedule};
use controller::{validate_gains, LawKind};
use output::run_directory;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use stats::{Measure, RunRecord, Stats};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;
use uncertainty::{Quantity, UncertaintySpec};

/// The file a sweep writes and a merge reads.
pub const SWEEP_FILE: &str = "sweep.json";

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepCommand {
    #[command(subcommand)]
    pub action: Option<SweepAction>,
    #[command(flatten)]
    pub args: SweepArgs,
}

#[derive(Debug, Subcommand)]
pub enum SweepAction {
    /// Join the sweep.json of `--shard K/N` runs into the sweep.json of one unsharded run.
    Merge(MergeArgs),
}

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// The shards' output folders (or their sweep.json files), all N of them.
    #[arg(required = true, num_args = 1..)]
    pub shards: Vec<PathBuf>,
    /// Output folder (default: runs/sweep-<scenario>-<time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not write the box plots.
    #[arg(long)]
    pub no_plots: bool,
}

#[derive(Debug, Clone, Args)]
pub struct SweepArgs {
    /// Draws of the model; every gain source runs on each.
    #[arg(long, default_value_t = 100)]
    pub runs: u64,
    /// Seed of the draws.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// What varies: a TOML spec (docs/SWEEPS.md), or a number PCT for every plant parameter
    /// uniform within ±PCT %. Without it every draw is the scenario itself.
    #[arg(long, value_name = "SPEC")]
    pub uncertainty: Option<String>,
    /// A fixed torque delay (ms) added to every draw (overrides the spec's actuator.delay_ms).
    #[arg(long, value_name = "MS")]
    pub delay_ms: Option<f64>,
    /// The nominal scenario (name or TOML file).
    #[arg(long, default_value = "slalom")]
    pub scenario: String,
    /// Override the scenario's horizon (s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Control law: sc, sc-discrete, pi or smc.
    #[arg(long, default_value = "sc")]
    pub law: LawKind,
    /// A gain source k1,k2,t1,t2 (repeatable).
    #[arg(long, value_name = "K1,K2,T1,T2")]
    pub gains: Vec<String>,
    /// A gain file as a source, e.g. from `tuner gwo` (repeatable).
    #[arg(long, value_name = "FILE")]
    pub gains_file: Vec<PathBuf>,
    /// The IT2 fuzzy scheduler as a source.
    #[arg(long)]
    pub fuzzy: bool,
    /// Fuzzy configuration (TOML); implies --fuzzy.
    #[arg(long, value_name = "FILE")]
    pub fuzzy_config: Option<PathBuf>,
    /// The columns of `tuner compare` on the same draws: Tab. 3's three manual sets, the four GWO
    /// sets (tuned here on the nominal scenario) and the fuzzy scheduler.
    #[arg(long)]
    pub compare: bool,
    /// Seed of the GWO runs of --compare.
    #[arg(long, default_value_t = 1)]
    pub gwo_seed: u64,
    /// The measure that picks each source's worst draw and heads the table: ise, itse, iae,
    /// itae, peak_torque or torque_variation.
    #[arg(long, default_value = "iae", value_parser = Measure::parse)]
    pub criterion: Measure,
    /// Threads (0: all cores); the result does not depend on it.
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Run one slice K of N (1 ≤ K ≤ N) of the draws; `tuner sweep merge` joins the slices.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Output folder (default: runs/sweep-<scenario>-<time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not write the box plots.
    #[arg(long)]
    pub no_plots: bool,
}

/// One slice of the draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub k: u64,
    pub n: u64,
}

impl Shard {
    pub fn parse(text: &str) -> Result<Shard, ConfigError> {
        let bad = |reason: String| ConfigError::new(COMMAND_LINE, "--shard", reason);
        let (k, n) = text
            .split_once('/')
            .ok_or_else(|| bad(format!("is `{text}`; expected K/N, e.g. 1/4")))?;
        let parse = |s: &str| {
            s.trim()
                .parse::<u64>()
                .map_err(|_| bad(format!("is `{text}`; K and N must be whole numbers")))
        };
        let (k, n) = (parse(k)?, parse(n)?);
        if n == 0 || k == 0 || k > n {
            return Err(bad(format!("is `{text}`; it needs 1 ≤ K ≤ N")));
        }
        Ok(Shard { k, n })
    }

    pub fn contains(&self, draw: u64) -> bool {
        draw % self.n == self.k - 1
    }
}

/// A gain source as sweep.json names it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceInfo {
    pub label: String,
    /// The fixed gains; `None` for the fuzzy scheduler.
    pub gains: Option<GainSet>,
    pub scheduler: String,
}

/// A draw as sweep.json records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DrawRecord {
    pub draw: u64,
    pub values: BTreeMap<String, f64>,
}

/// A source's worst draw under the sweep's criterion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorstDraw {
    pub draw: u64,
    pub status: Status,
    /// The criterion's value there (`None`: the run did not complete).
    pub value: Option<f64>,
    pub values: BTreeMap<String, f64>,
    /// The draw as a scenario file, beside sweep.json.
    pub scenario_file: String,
}

/// One source's statistics over the draws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SourceSummary {
    pub source: String,
    pub runs: u64,
    pub completed: u64,
    /// Fractions of the runs.
    pub singular: f64,
    pub diverged: f64,
    pub measures: BTreeMap<String, Stats>,
    pub worst_draw: Option<WorstDraw>,
}

/// What identifies a sweep: every shard of it must agree on all of this.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepIdentity {
    pub scenario: String,
    /// The nominal scenario in full, so that a merge rebuilds the worst draws.
    pub scenario_toml: String,
    /// The control law's name (`sc`, ...).
    pub law: String,
    pub seed: u64,
    /// Draws of the whole sweep (all shards).
    pub runs: u64,
    pub uncertainty: UncertaintySpec,
    pub criterion: Measure,
    pub sources: Vec<SourceInfo>,
}

/// sweep.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepFile {
    #[serde(flatten)]
    pub identity: SweepIdentity,
    /// The slice this file covers; `None` for a whole sweep.
    pub shard: Option<Shard>,
    pub summary: Vec<SourceSummary>,
    pub draws: Vec<DrawRecord>,
    pub results: Vec<RunRecord>,
}

/// A file-name-safe form of a source's label.
fn slug(label: &str) -> String {
    let s: String = label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect();
    s.split('-')
        .filter(|p| !p.is_empty())
        .collect::<Vec<_>>()
        .join("-")
}

impl SweepFile {
    /// Orders draws and results and computes the summary: the one path for a sweep and a merge.
    pub fn assemble(
        identity: SweepIdentity,
        shard: Option<Shard>,
        mut draws: Vec<DrawRecord>,
        mut results: Vec<RunRecord>,
    ) -> Self {
        draws.sort_by_key(|d| d.draw);
        results.sort_by_key(|r| (r.draw, r.source));
        let values: BTreeMap<u64, &BTreeMap<String, f64>> =
            draws.iter().map(|d| (d.draw, &d.values)).collect();
        let summary = identity
            .sources
            .iter()
            .enumerate()
            .map(|(i, source)| {
                let mine: Vec<&RunRecord> = results.iter().filter(|r| r.source == i).collect();
                let runs = mine.len() as u64;
                let count = |s: Status| mine.iter().filter(|r| r.status == s).count() as f64;
                let fraction = |s: Status| {
                    if runs == 0 {
                        0.0
                    } else {
                        count(s) / runs as f64
                    }
                };
                let measures = Measure::ALL
                    .iter()
                    .map(|m| (m.name().to_string(), Stats::of(&mine, *m)))
                    .collect();
                let worst = worst_record(&mine, identity.criterion).map(|r| WorstDraw {
                    draw: r.draw,
                    status: r.status,
                    value: Some(r.get(identity.criterion)).filter(|_| r.completed()),
                    values: values
                        .get(&r.draw)
                        .map(|v| (*v).clone())
                        .unwrap_or_default(),
                    scenario_file: format!("worst-{}.toml", slug(&source.label)),
                });
                SourceSummary {
                    source: source.label.clone(),
                    runs,
                    completed: count(Status::Completed) as u64,
                    singular: fraction(Status::Singular),
                    diverged: fraction(Status::Diverged),
                    measures,
                    worst_draw: worst,
                }
            })
            .collect();
        Self {
            identity,
            shard,
            summary,
            draws,
            results,
        }
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a sweep always serialises") + "\n"
    }

    pub fn read(path: &Path) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new(&file, "", format!("cannot read file: {e}")))?;
        let de = &mut serde_json::Deserializer::from_str(&text);
        serde_path_to_error::deserialize(de)
            .map_err(|e| ConfigError::new(&file, e.path().to_string(), e.inner().to_string()))
    }
}

/// The run that ranks worst: a failure before any completed run (the earliest failure first),
/// then the largest value; ties go to the lower draw.
fn worst_record<'r>(records: &[&'r RunRecord], m: Measure) -> Option<&'r RunRecord> {
    records.iter().copied().max_by(|a, b| {
        let key = |r: &RunRecord| (r.rank_value(m), if r.completed() { 0.0 } else { -r.t_s });
        let (ka, kb) = (key(a), key(b));
        ka.0.total_cmp(&kb.0)
            .then(ka.1.total_cmp(&kb.1))
            .then(b.draw.cmp(&a.draw))
    })
}

/// `--uncertainty SPEC|PCT` and `--delay-ms MS` as one spec, validated against the scenario;
/// errors name the file (or the flag) and the field.
pub fn resolve_uncertainty(
    uncertainty: Option<&str>,
    delay_ms: Option<f64>,
    nominal: &Scenario,
) -> Result<UncertaintySpec, ConfigError> {
    let (mut spec, file) = match uncertainty {
        None => (UncertaintySpec::default(), COMMAND_LINE.to_string()),
        Some(text) => match text.trim().parse::<f64>() {
            Ok(pct) => {
                if !(pct.is_finite() && (0.0..100.0).contains(&pct)) {
                    return Err(ConfigError::new(
                        COMMAND_LINE,
                        "--uncertainty",
                        format!("is {pct} %; a plant parameter's spread must be in [0, 100) %"),
                    ));
                }
                (
                    UncertaintySpec::plant_percent(pct),
                    COMMAND_LINE.to_string(),
                )
            }
            Err(_) => (
                UncertaintySpec::load(Path::new(text))?,
                Path::new(text).display().to_string(),
            ),
        },
    };
    if let Some(ms) = delay_ms {
        if !(ms.is_finite() && ms >= 0.0) {
            return Err(ConfigError::new(
                COMMAND_LINE,
                "--delay-ms",
                format!("is {ms}; it must be a finite number of ms >= 0"),
            ));
        }
        spec.actuator.delay_ms = Some(Quantity::Fixed(ms));
    }
    spec.validate(nominal).map_err(|e| {
        // A shorthand's mistakes belong to its flag, a file's to the file.
        if file == COMMAND_LINE && e.field.starts_with("actuator.delay_ms") {
            ConfigError::new(COMMAND_LINE, "--delay-ms", e.reason)
        } else if file == COMMAND_LINE {
            ConfigError::new(
                COMMAND_LINE,
                "--uncertainty",
                format!("{}: {}", e.field, e.reason),
            )
        } else {
            e.in_file(&file)
        }
    })?;
    Ok(spec)
}

/// The gain sources the flags name, in the order given (default: the paper's set).
fn sources(args: &SweepArgs, nominal: &Scenario) -> anyhow::Result<Vec<Contender>> {
    let fixed = |label: String, gains: GainSet| Contender {
        label,
        kind: ContenderKind::Manual,
        gains: Some(gains),
        schedule: GainSchedule::Fixed,
    };
    let fuzzy_wanted = args.fuzzy || args.fuzzy_config.is_some();
    let scheduler =
        || fuzzy_scheduler_for_law(args.fuzzy_config.as_deref(), args.law, nominal.dt_s);
    let mut out = Vec::new();
    if args.compare {
        let all = contenders(scheduler()?, |criterion| {
            let problem = TuningProblem::new(nominal.clone(), args.law, criterion);
            problem.validate().map_err(|e| e.in_file(COMMAND_LINE))?;
            let config = OptimiserArgs::default_with(args.gwo_seed, args.threads).config()?;
            let result = tune(&problem, config, |_, _| {})?;
            Ok((result.gains, ContenderKind::gwo(criterion, result, None)))
        })?;
        out.extend(all);
    }
    for text in &args.gains {
        let gains = GainSet::parse_list(text).map_err(|e| {
            ConfigError::new(COMMAND_LINE, format!("--gains {}", e.field), e.reason)
        })?;
        out.push(fixed(format!("gains {text}"), gains));
    }
    for path in &args.gains_file {
        let file = GainFile::load(path)?;
        let label = file
            .source
            .clone()
            .unwrap_or_else(|| path.display().to_string());
        out.push(fixed(label, file.gains()));
    }
    if fuzzy_wanted && !args.compare {
        out.push(Contender {
            label: "fuzzy".into(),
            kind: ContenderKind::Fuzzy,
            gains: None,
            schedule: GainSchedule::Fuzzy(Box::new(scheduler()?)),
        });
    }
    if out.is_empty() {
        out.push(fixed("manual".into(), GainSet::PAPER_DEFAULT));
    }
    for c in &out {
        if let Some(g) = c.gains {
            validate_gains(args.law, &g, nominal.dt_s).map_err(|e| {
                ConfigError::new(
                    COMMAND_LINE,
                    format!("{} {}", c.label, e.field),
                    e.to_string(),
                )
            })?;
        }
    }
    // Labels name the worst-draw files: two sources may not share one.
    let mut seen = std::collections::BTreeSet::new();
    for c in &mut out {
        let mut label = c.label.clone();
        let mut n = 2;
        while !seen.insert(slug(&label)) {
            label = format!("{} ({n})", c.label);
            n += 1;
        }
        c.label = label;
    }
    Ok(out)
}

/// Runs simulated together by one thread ([`simulate_batch`]): a few times the batch's lanes, so
/// that lanes freed by runs that end early are refilled, and small enough to spread a sweep
/// over the threads.
const RUNS_PER_JOB: usize = 32;

/// Every (draw, source) run of a sweep, in parallel over `threads` (0: all cores). Each run's
/// record is its own (a batch computes every run as `simulate` does, bit for bit) and the
/// records are sorted by [`SweepFile::assemble`], so the result does not depend on the thread
/// count or the batching.
pub fn run_draws(
    draws: &[uncertainty::Draw],
    sources: &[Contender],
    law: LawKind,
    threads: usize,
    bar: &indicatif::ProgressBar,
) -> anyhow::Result<Vec<RunRecord>> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the sweep's threads")?;
    // Source-major, so that a batch's lanes share a law and schedule.
    let jobs: Vec<(usize, usize)> = (0..sources.len())
        .flat_map(|s| (0..draws.len()).map(move |d| (s, d)))
        .collect();
    let chunks: Vec<anyhow::Result<Vec<RunRecord>>> = pool.install(|| {
        jobs.par_chunks(RUNS_PER_JOB)
            .map(|chunk| {
                let setups: Vec<SimulationSetup> = chunk
                    .iter()
                    .map(|&(source, draw)| {
                        let c = &sources[source];
                        let scenario = &draws[draw].scenario;
                        let gains = c
                            .gains
                            .or_else(|| c.schedule.initial_gains(scenario))
                            .expect("a source without gains is scheduled");
                        SimulationSetup {
                            scenario: scenario.clone(),
                            law,
                            gains,
                            schedule: c.schedule.clone(),
                            record_trace: false,
                        }
                    })
                    .collect();
                let runs = simulate_batch(&setups);
                bar.inc(chunk.len() as u64);
                chunk
                    .iter()
                    .zip(runs)
                    .map(|(&(source, draw), run)| {
                        let draw = &draws[draw];
                        let run = run.map_err(|e| {
                            e.in_file(format!("draw {} of {}", draw.index, sources[source].label))
                        })?;
                        Ok(RunRecord::of_run(draw.index, source, &run))
                    })
                    .collect()
            })
            .collect()
    });
    let mut records = Vec::with_capacity(jobs.len());
    for chunk in chunks {
        records.extend(chunk?);
    }
    Ok(records)
}

/// A progress bar over a sweep's runs; hidden when stderr is not a terminal.
fn runs_bar(runs: u64) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(runs);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} runs ({per_sec}, eta {eta})",
        )
        .expect("a valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix("sweep");
    bar
}

pub fn run(command: &SweepCommand) -> anyhow::Result<i32> {
    match &command.action {
        Some(SweepAction::Merge(args)) => merge(args),
        None => sweep(&command.args),
    }
}

fn sweep(args: &SweepArgs) -> anyhow::Result<i32> {
    let nominal = resolve_scenario(&args.scenario, args.duration)?;
    if args.runs == 0 {
        return Err(ConfigError::new(COMMAND_LINE, "--runs", "must be >= 1").into());
    }
    let spec = resolve_uncertainty(args.uncertainty.as_deref(), args.delay_ms, &nominal)?;
    let shard = args.shard.as_deref().map(Shard::parse).transpose()?;
    let sources = sources(args, &nominal)?;
    let out = run_directory(args.out.as_deref(), &format!("sweep-{}", nominal.name))?;

    let indices = (0..args.runs).filter(|i| shard.is_none_or(|s| s.contains(*i)));
    let draws = spec
        .draws(&nominal, args.seed, indices)
        .map_err(|e| e.in_file(COMMAND_LINE))?;

    let started = Instant::now();
    let bar = runs_bar((draws.len() * sources.len()) as u64);
    let results = run_draws(&draws, &sources, args.law, args.threads, &bar)?;
    bar.finish_and_clear();
    let elapsed = started.elapsed().as_secs_f64();

    let file = sweep_file(
        &nominal,
        args.law,
        args.seed,
        args.runs,
        spec,
        args.criterion,
        &sources,
        draws,
        results,
        shard,
    )?;
    write_outputs(&file, &out, !args.no_plots)?;
    print!("{}", markdown(&file));
    let runs = file.results.len();
    println!(
        "{runs} runs in {elapsed:.2} s ({:.0} runs/s, {:.2} ms of wall time per run)",
        runs as f64 / elapsed.max(1e-9),
        1e3 * elapsed / runs.max(1) as f64
    );
    println!("sweep folder: {}", out.display());
    Ok(0)
}

/// The sweep.json of `draws` × `sources`: its identity, then [`SweepFile::assemble`].
#[allow(clippy::too_many_arguments)]
pub fn sweep_file(
    nominal: &Scenario,
    law: LawKind,
    seed: u64,
    runs: u64,
    uncertainty: UncertaintySpec,
    criterion: Measure,
    sources: &[Contender],
    draws: Vec<uncertainty::Draw>,
    results: Vec<RunRecord>,
    shard: Option<Shard>,
) -> anyhow::Result<SweepFile> {
    let identity = SweepIdentity {
        scenario: nominal.name.clone(),
        scenario_toml: toml::to_string(nominal).context("serialising the scenario")?,
        law: law.name().to_string(),
        seed,
        runs,
        uncertainty,
        criterion,
        sources: sources
            .iter()
            .map(|c| SourceInfo {
                label: c.label.clone(),
                gains: c.gains,
                scheduler: c.schedule.name().to_string(),
            })
            .collect(),
    };
    let draws = draws
        .into_iter()
        .map(|d| DrawRecord {
            draw: d.index,
            values: d.values,
        })
        .collect();
    Ok(SweepFile::assemble(identity, shard, draws, results))
}

/// sweep.json, the worst draws as scenario files, and the box plots.
pub fn write_outputs(file: &SweepFile, out: &Path, plots: bool) -> anyhow::Result<()> {
    std::fs::create_dir_all(out)
        .with_context(|| format!("cannot create output folder {}", out.display()))?;
    let path = out.join(SWEEP_FILE);
    std::fs::write(&path, file.to_json())
        .with_context(|| format!("cannot write {}", path.display()))?;
    let id = &file.identity;
    let nominal = Scenario::parse("sweep.json scenario_toml", &id.scenario_toml)?;
    for s in &file.summary {
        let Some(worst) = &s.worst_draw else { continue };
        let mut scenario = id.uncertainty.draw(&nominal, id.seed, worst.draw).scenario;
        scenario.description = format!(
            "the worst draw of {} for {} (draw {} of seed {})",
            id.criterion.name(),
            s.source,
            worst.draw,
            id.seed
        );
        let text = format!(
            "# tuner sweep: {}\n{}",
            scenario.description,
            toml::to_string(&scenario).context("serialising the worst draw")?
        );
        let path = out.join(&worst.scenario_file);
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    if plots {
        crate::plots::write_sweep_plots(out, &plot_data(file))
            .with_context(|| format!("cannot write the box plots in {}", out.display()))?;
    }
    Ok(())
}

/// Per measure, per source, the values over the draws (failed runs left out; their count
/// goes in the label).
fn plot_data(file: &SweepFile) -> Vec<crate::plots::SweepMeasure> {
    let id = &file.identity;
    Measure::ALL
        .iter()
        .map(|m| crate::plots::SweepMeasure {
            file_stem: m.name().to_string(),
            title: format!(
                "{} over {} draws of {} (seed {})",
                m.title(),
                file.draws.len(),
                id.scenario,
                id.seed
            ),
            y_label: m.title().to_string(),
            sources: id
                .sources
                .iter()
                .enumerate()
                .map(|(i, s)| {
                    let mine: Vec<&RunRecord> =
                        file.results.iter().filter(|r| r.source == i).collect();
                    let failed = mine.iter().filter(|r| !r.completed()).count();
                    let label = if failed > 0 {
                        format!("{} ({failed} failed)", s.label)
                    } else {
                        s.label.clone()
                    };
                    let values = mine
                        .iter()
                        .filter(|r| r.completed())
                        .map(|r| r.get(*m))
                        .collect();
                    (label, values)
                })
                .collect(),
        })
        .collect()
}

fn fmt_stat(v: Option<f64>) -> String {
    match v {
        Some(v) => crate::compare::fmt_num(v),
        None => "∞ (failed)".into(),
    }
}

/// The markdown tables on stdout.
pub fn markdown(file: &SweepFile) -> String {
    let id = &file.identity;
    let c = id.criterion;
    let mut out = String::new();
    let shard = file
        .shard
        .map(|s| format!(", shard {}/{}", s.k, s.n))
        .unwrap_or_default();
    let _ = writeln!(
        out,
        "## Sweep of `{}`: {} draws (seed {}{shard}), law {}\n",
        id.scenario,
        file.draws.len(),
        id.seed,
        id.law
    );
    let _ = writeln!(out, "Uncertainty: {}\n", describe(id));
    let _ = writeln!(
        out,
        "| source | completed | singular | diverged | {t} mean | {t} p50 | {t} p90 | {t} p99 | {t} worst | worst draw |",
        t = c.title()
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|---|");
    for s in &file.summary {
        let st = &s.measures[c.name()];
        let _ = writeln!(
            out,
            "| {} | {}/{} | {:.1} % | {:.1} % | {} | {} | {} | {} | {} | {} |",
            s.source,
            s.completed,
            s.runs,
            100.0 * s.singular,
            100.0 * s.diverged,
            fmt_stat(st.mean),
            fmt_stat(st.p50),
            fmt_stat(st.p90),
            fmt_stat(st.p99),
            fmt_stat(st.worst),
            s.worst_draw
                .as_ref()
                .map(|w| format!("{} ({})", w.draw, w.scenario_file))
                .unwrap_or_default()
        );
    }
    let _ = writeln!(out, "\np90 of every measure:\n");
    let mut header = String::from("| source |");
    let mut rule = String::from("|---|");
    for m in Measure::ALL {
        let _ = write!(header, " {} |", m.title());
        rule.push_str("---|");
    }
    let _ = writeln!(out, "{header}\n{rule}");
    for s in &file.summary {
        let _ = write!(out, "| {} |", s.source);
        for m in Measure::ALL {
            let _ = write!(out, " {} |", fmt_stat(s.measures[m.name()].p90));
        }
        let _ = writeln!(out);
    }
    out
}

/// The spec in one line, for the table's heading.
fn describe(identity: &SweepIdentity) -> String {
    // The nominal scenario only bounds the quantities; which ones are set does not depend on it.
    let nominal = Scenario::parse("sweep.json scenario_toml", &identity.scenario_toml);
    let parts: Vec<String> = nominal
        .map(|n| identity.uncertainty.entries(&n))
        .unwrap_or_default()
        .into_iter()
        .map(|(name, q)| format!("{name} {q}"))
        .collect();
    if parts.is_empty() {
        "none (every draw is the scenario)".into()
    } else {
        parts.join(", ")
    }
}

fn merge(args: &MergeArgs) -> anyhow::Result<i32> {
    let mut files = Vec::new();
    for p in &args.shards {
        let path = if p.is_dir() {
            p.join(SWEEP_FILE)
        } else {
            p.clone()
        };
        files.push((path.display().to_string(), SweepFile::read(&path)?));
    }
    let (first_name, first) = &files[0];
    let n = first.shard.map(|s| s.n).ok_or_else(|| {
        ConfigError::new(first_name, "shard", "is null: this sweep is not a shard")
    })?;
    let mut seen = BTreeMap::new();
    for (name, f) in &files {
        if f.identity != first.identity {
            let field = identity_difference(&f.identity, &first.identity);
            return Err(ConfigError::new(
                name,
                field,
                format!("differs from {first_name}: the shards are not of one sweep"),
            )
            .into());
        }
        let shard = f
            .shard
            .ok_or_else(|| ConfigError::new(name, "shard", "is null: not a shard"))?;
        if shard.n != n {
            return Err(ConfigError::new(
                name,
                "shard.n",
                format!("is {}, but {first_name} is a shard of {n}", shard.n),
            )
            .into());
        }
        if let Some(other) = seen.insert(shard.k, name.clone()) {
            return Err(ConfigError::new(
                name,
                "shard.k",
                format!("is {}, as in {other}: a shard given twice", shard.k),
            )
            .into());
        }
    }
    let missing: Vec<String> = (1..=n)
        .filter(|k| !seen.contains_key(k))
        .map(|k| format!("{k}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(ConfigError::new(
            COMMAND_LINE,
            "shards",
            format!("missing shard {}", missing.join(", ")),
        )
        .into());
    }
    let identity = first.identity.clone();
    let mut draws = Vec::new();
    let mut results = Vec::new();
    for (_, f) in files {
        draws.extend(f.draws);
        results.extend(f.results);
    }
    let merged = SweepFile::assemble(identity, None, draws, results);
    let out = run_directory(
        args.out.as_deref(),
        &format!("sweep-{}", merged.identity.scenario),
    )?;
    write_outputs(&merged, &out, !args.no_plots)?;
    print!("{}", markdown(&merged));
    println!("sweep folder: {}", out.display());
    Ok(0)
}

/// The first field in which two sweeps' identities differ, for the merge's error.
fn identity_difference(a: &SweepIdentity, b: &SweepIdentity) -> String {
    let (a, b) = (
        serde_json::to_value(a).unwrap_or_default(),
        serde_json::to_value(b).unwrap_or_default(),
    );
    if let (serde_json::Value::Object(a), serde_json::Value::Object(b)) = (a, b) {
        for (k, v) in &a {
            if b.get(k) != Some(v) {
                return k.clone();
            }
        }
    }
    String::new()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_draws() {
        let shards: Vec<Shard> = (1..=4).map(|k| Shard { k, n: 4 }).collect();
        for i in 0..100 {
            assert_eq!(shards.iter().filter(|s| s.contains(i)).count(), 1);
        }
        assert!(Shard::parse("0/4").is_err());
        assert!(Shard::parse("5/4").is_err());
        assert!(Shard::parse("2").is_err());
        assert_eq!(Shard::parse("2/4").unwrap(), Shard { k: 2, n: 4 });
    }

    #[test]
    fn slugs_name_files() {
        assert_eq!(slug("GWO ITAE"), "gwo-itae");
        assert_eq!(
            slug("gains 455,497,0.004,0.003"),
            "gains-455-497-0-004-0-003"
        );
    }
}
