//! `tuner sweep`: Monte Carlo over model uncertainty. Every gain source runs on the same N
//! draws of the model (common random numbers), and the sweep reports each source's criteria
//! over them: mean, p50, p90, p99, worst, the failure fractions, and the worst draw as a
//! scenario file that `tuner sim --scenario` replays.
//!
//! `--shard K/N` runs the draws i with i mod N = K − 1; `tuner sweep merge` joins the shards'
//! sweep.json files into the one an unsharded run writes, bit for bit, because both go through
//! [`SweepFile::assemble`] and [`write_outputs`] from the same per-run records.

pub mod stats;

use crate::batch::simulate_batch;
use crate::contenders::{contenders, Contender, ContenderKind};
use crate::gwo::GwoConfig;
use crate::number_format::fmt_num;
use crate::progress::runs_bar;
use crate::simulation::SimulationSetup;
use crate::tuning::{tune, TuningProblem};
use crate::uncertainty::{Draw, UncertaintySpec};
use anyhow::Context;
use contract::inputs::{COMMAND_LINE, DEFAULT_GAIN_SOURCE};
use contract::{ConfigError, GainSet, Scenario, Status};
use controller::fuzzy::It2FuzzyScheduler;
use controller::schedule::GainSchedule;
use controller::{validate_gains, LawKind};
use output::run_directory;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use stats::{Measure, RunRecord, Stats};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The file a sweep writes and a merge reads.
pub const SWEEP_FILE: &str = "sweep.json";

/// `tuner sweep`, resolved.
#[derive(Debug, Clone)]
pub struct SweepRequest {
    /// The nominal scenario, with its horizon as asked for.
    pub nominal: Scenario,
    /// Draws of the whole sweep (all shards), ≥ 1.
    pub runs: u64,
    /// Seed of the draws.
    pub seed: u64,
    /// Validated against `nominal`.
    pub uncertainty: UncertaintySpec,
    pub law: LawKind,
    pub sources: SweepSources,
    /// The measure that picks each source's worst draw and heads the table.
    pub criterion: Measure,
    /// Threads (0: all cores).
    pub threads: usize,
    /// The slice of the draws to run; `None` for all of them.
    pub shard: Option<Shard>,
    /// Output folder (default: runs/sweep-<scenario>-<time>-<pid>).
    pub out: Option<PathBuf>,
    /// Whether the box plots are written.
    pub plots: bool,
}

/// The gain sources a sweep runs, in the order they are listed; none at all is the default set
/// (Tab. 3's GWO/ITSE row, labelled [`DEFAULT_GAIN_SOURCE`]).
#[derive(Debug, Clone, Default)]
pub struct SweepSources {
    /// The columns of `tuner compare` first: Tab. 3's manual sets, the four GWO sets tuned here
    /// on the nominal scenario with this configuration, and this fuzzy scheduler.
    pub compare: Option<(GwoConfig, It2FuzzyScheduler)>,
    /// Fixed gain sets with their labels (`--gains`, then `--gains-file`).
    pub fixed: Vec<(String, GainSet)>,
    /// The fuzzy scheduler as a source of its own, after the fixed ones.
    pub fuzzy: Option<It2FuzzyScheduler>,
}

/// `tuner sweep merge`, resolved.
#[derive(Debug, Clone)]
pub struct MergeRequest {
    /// The shards' output folders or their sweep.json files, all N of them (at least one).
    pub shards: Vec<PathBuf>,
    /// Output folder (default: runs/sweep-<scenario>-<time>-<pid>).
    pub out: Option<PathBuf>,
    /// Whether the box plots are written.
    pub plots: bool,
}

/// One slice of the draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub k: u64,
    pub n: u64,
}

impl Shard {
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

/// The gain sources of the request, checked against the law, with labels made unique.
fn sources(request: &SweepRequest) -> anyhow::Result<Vec<Contender>> {
    let nominal = &request.nominal;
    let law = request.law;
    let fixed = |label: String, gains: GainSet| Contender {
        label,
        kind: ContenderKind::Manual,
        gains: Some(gains),
        schedule: GainSchedule::Fixed,
    };
    let mut out = Vec::new();
    if let Some((config, scheduler)) = &request.sources.compare {
        let all = contenders(scheduler.clone(), |criterion| {
            let problem = TuningProblem::new(nominal.clone(), law, criterion);
            problem.validate().map_err(|e| e.in_file(COMMAND_LINE))?;
            let result = tune(&problem, *config, |_, _| {})?;
            Ok((result.gains, ContenderKind::gwo(criterion, result, None)))
        })?;
        out.extend(all);
    }
    for (label, gains) in &request.sources.fixed {
        out.push(fixed(label.clone(), *gains));
    }
    if let Some(scheduler) = &request.sources.fuzzy {
        out.push(Contender {
            label: "fuzzy".into(),
            kind: ContenderKind::Fuzzy,
            gains: None,
            schedule: GainSchedule::Fuzzy(Box::new(scheduler.clone())),
        });
    }
    if out.is_empty() {
        // Named as every report names it: it is Tab. 3's GWO/ITSE set, not a manual one.
        out.push(fixed(DEFAULT_GAIN_SOURCE.into(), GainSet::PAPER_DEFAULT));
    }
    for c in &out {
        if let Some(g) = c.gains {
            validate_gains(law, &g, nominal.dt_s).map_err(|e| {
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
    draws: &[Draw],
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

/// Runs `tuner sweep`: every source on every draw (of the shard), sweep.json and its outputs,
/// and the tables on stdout.
pub fn run(request: &SweepRequest) -> anyhow::Result<i32> {
    let nominal = &request.nominal;
    let shard = request.shard;
    let sources = sources(request)?;
    let out = run_directory(request.out.as_deref(), &format!("sweep-{}", nominal.name))?;

    let indices = (0..request.runs).filter(|i| shard.is_none_or(|s| s.contains(*i)));
    let draws = request
        .uncertainty
        .draws(nominal, request.seed, indices)
        .map_err(|e| e.in_file(COMMAND_LINE))?;

    let started = Instant::now();
    let bar = runs_bar((draws.len() * sources.len()) as u64);
    let results = run_draws(&draws, &sources, request.law, request.threads, &bar)?;
    bar.finish_and_clear();
    let elapsed = started.elapsed().as_secs_f64();

    let file = sweep_file(
        nominal,
        request.law,
        request.seed,
        request.runs,
        request.uncertainty.clone(),
        request.criterion,
        &sources,
        draws,
        results,
        shard,
    )?;
    write_outputs(&file, &out, request.plots)?;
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
    draws: Vec<Draw>,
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
        output::plots::write_sweep_plots(out, &plot_data(file))
            .with_context(|| format!("cannot write the box plots in {}", out.display()))?;
    }
    Ok(())
}

/// Per measure, per source, the values over the draws (failed runs left out; their count
/// goes in the label).
fn plot_data(file: &SweepFile) -> Vec<output::plots::SweepMeasure> {
    let id = &file.identity;
    let subtitle = format!("uncertainty: {}", brief(id));
    Measure::ALL
        .iter()
        .map(|m| output::plots::SweepMeasure {
            file_stem: m.name().to_string(),
            title: format!(
                "{} over {} draws of {} (seed {})",
                m.title(),
                file.draws.len(),
                id.scenario,
                id.seed
            ),
            subtitle: subtitle.clone(),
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
        Some(v) => fmt_num(v),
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

/// The spec in a few words, for the box plots' titles.
fn brief(identity: &SweepIdentity) -> String {
    // As in `describe`: which quantities are set does not depend on the nominal scenario.
    match Scenario::parse("sweep.json scenario_toml", &identity.scenario_toml) {
        Ok(nominal) => identity.uncertainty.brief(&nominal),
        Err(_) => describe(identity),
    }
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

/// Runs `tuner sweep merge`: the shards' sweep.json joined into the one an unsharded run
/// writes, with its outputs and tables.
pub fn merge(request: &MergeRequest) -> anyhow::Result<i32> {
    let mut files = Vec::new();
    for p in &request.shards {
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
        request.out.as_deref(),
        &format!("sweep-{}", merged.identity.scenario),
    )?;
    write_outputs(&merged, &out, request.plots)?;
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
    }

    /// The box plots say what the draws varied, from the sweep's own spec.
    #[test]
    fn the_box_plots_subtitle_is_the_sweeps_uncertainty() {
        let nominal = Scenario::resolve("slalom").unwrap();
        let subtitle = |spec: UncertaintySpec| {
            let file = sweep_file(
                &nominal,
                LawKind::Sc,
                7,
                0,
                spec,
                Measure::Iae,
                &[],
                vec![],
                vec![],
                None,
            )
            .unwrap();
            let plots = plot_data(&file);
            assert_eq!(plots.len(), Measure::ALL.len());
            assert!(plots.windows(2).all(|w| w[0].subtitle == w[1].subtitle));
            plots[0].subtitle.clone()
        };
        let mut spec = UncertaintySpec::plant_percent(20.0);
        spec.actuator.delay_ms = Some(crate::uncertainty::Quantity::Fixed(3.0));
        assert_eq!(
            subtitle(spec),
            "uncertainty: plant ±20 % uniform, actuator.delay 3 ms"
        );
        assert_eq!(
            subtitle(UncertaintySpec::plant_percent(5.0)),
            "uncertainty: plant ±5 % uniform"
        );
        assert_eq!(
            subtitle(UncertaintySpec::default()),
            "uncertainty: none (every draw is the scenario)"
        );
    }

    #[test]
    fn without_a_source_the_sweep_runs_the_default_set_by_its_name() {
        let request = SweepRequest {
            nominal: Scenario::resolve("slalom").unwrap(),
            runs: 1,
            seed: 1,
            uncertainty: UncertaintySpec::default(),
            law: LawKind::Sc,
            sources: SweepSources::default(),
            criterion: Measure::Iae,
            threads: 1,
            shard: None,
            out: None,
            plots: false,
        };
        let sources = sources(&request).unwrap();
        let labels: Vec<&str> = sources.iter().map(|c| c.label.as_str()).collect();
        assert_eq!(labels, ["default (paper Tab. 3, GWO/TISE)"]);
        assert_eq!(sources[0].gains, Some(GainSet::PAPER_DEFAULT));
        assert_eq!(
            slug(&sources[0].label),
            "default-paper-tab-3-gwo-tise",
            "its worst draw's file"
        );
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
