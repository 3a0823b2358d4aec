//! `tuner replay`: a recorded run's states fed to the controller code offline, cycle by cycle,
//! and the torques it computes compared with the recorded ones.
//!
//! It replays what was recorded rather than re-simulating: each recorded torque names the state
//! it answered (`state_seq`), the gain set it was computed with (`gain_set_id`, its gains) and,
//! through its per-publisher `seq`, which controller process sent it. So late wakes, states the
//! controller skipped, sensor faults (the controller saw `sensed_v`) and controller restarts
//! replay exactly as they happened, and an unchanged controller gives the recorded torques bit
//! for bit.

use anyhow::Context;
use contract::config::FieldError;
use contract::inputs::COMMAND_LINE;
use contract::{
    ConfigError, GainSet, LawKind, ResolvedRun, Scenario, SchedulerChoice, SchedulerKind,
};
use controller::{Controller, GainSchedule};
use output::run_folder::{Mcap, RunFolderError, MCAP_FILE};
use plant::RobotState;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A recording that cannot be replayed: bad input (exit code 2), naming the file and the reason.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("{}: no such file or run folder", path.display())]
    NotFound { path: PathBuf },
    #[error(transparent)]
    RunFolder(#[from] RunFolderError),
    #[error("{}: {reason}", path.display())]
    Unusable { path: PathBuf, reason: String },
}

impl ReplayError {
    fn unusable(path: &Path, reason: impl Into<String>) -> Self {
        ReplayError::Unusable {
            path: path.to_owned(),
            reason: reason.into(),
        }
    }
}

/// One recorded `/state` message, as far as the controller reads it.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct RecordedState {
    pub seq: u64,
    pub step: u64,
    pub t_s: Option<f64>,
    pub x: Option<f64>,
    pub y: Option<f64>,
    pub theta: Option<f64>,
    pub psi: Option<f64>,
    pub phi: Option<f64>,
    /// What the controller saw (a sensor fault plan makes these differ from v, ψ̇).
    pub sensed_v: Option<f64>,
    pub sensed_psi_dot: Option<f64>,
}

impl RecordedState {
    /// The state the controller computed from; `None` if a value was not finite (recorded as
    /// null), which the controller never answers.
    pub fn robot_state(&self) -> Option<RobotState> {
        let q = [self.x?, self.y?, self.theta?, self.psi?, self.phi?];
        Some(RobotState {
            q,
            v: [self.sensed_v?, self.sensed_psi_dot?],
        })
    }
}

/// One recorded `/torque` message.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub struct RecordedTorque {
    /// Per controller process: 0 is a (re)started controller's first answer.
    pub seq: u64,
    pub state_seq: u64,
    pub tau1: Option<f64>,
    pub tau2: Option<f64>,
    pub k1: Option<f64>,
    pub k2: Option<f64>,
    pub t1: Option<f64>,
    pub t2: Option<f64>,
    pub gain_set_id: u64,
}

impl RecordedTorque {
    fn gains(&self) -> Option<GainSet> {
        Some(GainSet::new(self.k1?, self.k2?, self.t1?, self.t2?))
    }

    fn tau(&self) -> Option<[f64; 2]> {
        Some([self.tau1?, self.tau2?])
    }
}

/// One recorded `/gains` message, as far as the torques do not already say it: whether the
/// controller re-initialised its integral, and the state the set was computed from.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
struct RecordedGainSet {
    id: u64,
    bumpless: u32,
    /// The state the fuzzy scheduler computed this set from; -1 for a set that no state gave
    /// (the initial set, a handover).
    state_seq: i128,
}

impl RecordedGainSet {
    /// The state the fuzzy scheduler computed this set from; `None` for any other set.
    fn scheduled_from(&self) -> Option<u64> {
        u64::try_from(self.state_seq).ok()
    }
}

/// A recording, read for replay.
#[derive(Debug, Clone)]
pub struct Recording {
    pub file: PathBuf,
    pub scenario: Scenario,
    pub law: LawKind,
    /// The gain set every controller process started from (the supervisor's `gains`).
    pub initial_gains: GainSet,
    pub states: BTreeMap<u64, RecordedState>,
    pub torques: Vec<RecordedTorque>,
    /// Gain-set id → its `/gains` message.
    gain_sets: BTreeMap<u64, RecordedGainSet>,
    /// The file ended early (e.g. its supervisor was killed): only its readable part is here.
    pub truncated: bool,
}

impl Recording {
    /// A run folder's run.mcap, or an MCAP file.
    pub fn read(path: &Path) -> Result<Self, ReplayError> {
        let file = if path.is_dir() {
            path.join(MCAP_FILE)
        } else {
            path.to_owned()
        };
        if !file.is_file() {
            return Err(ReplayError::NotFound { path: file });
        }
        let mcap = Mcap::open(&file)?;
        // Straight from each payload into the types replay needs: no JSON tree in between.
        let (mut states, mut torques, mut gain_sets) =
            (BTreeMap::new(), Vec::new(), BTreeMap::new());
        let mut has_state_channel = false;
        let mut stopped = false;
        for message in mcap.raw_messages()? {
            let Ok(message) = message else {
                // A writer killed mid-chunk: what follows cannot be read, the rest can.
                stopped = true;
                break;
            };
            let topic = message.channel.topic.as_str();
            match topic {
                "/state" => {
                    has_state_channel = true;
                    let s: RecordedState = parse(&file, topic, &message.data)?;
                    states.insert(s.seq, s);
                }
                "/torque" => torques.push(parse::<RecordedTorque>(&file, topic, &message.data)?),
                "/gains" => {
                    let g: RecordedGainSet = parse(&file, topic, &message.data)?;
                    gain_sets.insert(g.id, g);
                }
                _ => {}
            }
        }
        let truncated = stopped || !mcap.has_summary();
        let config = mcap.metadata("config")?.ok_or_else(|| {
            ReplayError::unusable(
                &file,
                "has no `config` metadata record: not a recording of `supervisor run`",
            )
        })?;
        let field = |name: &str| {
            config.get(name).ok_or_else(|| {
                ReplayError::unusable(&file, format!("its `config` metadata has no `{name}`"))
            })
        };
        let scenario = Scenario::parse(
            &format!("{} (metadata `scenario`)", file.display()),
            field("scenario")?,
        )
        .map_err(|e| ReplayError::unusable(&file, e.to_string()))?;
        let law: LawKind = field("law")?
            .parse()
            .map_err(|e: String| ReplayError::unusable(&file, format!("metadata `law`: {e}")))?;
        let initial_gains = parse_gains_metadata(field("gains")?)
            .map_err(|e| ReplayError::unusable(&file, format!("metadata `gains`: {e}")))?;
        if !has_state_channel {
            return Err(ReplayError::unusable(
                &file,
                "has no `/state` messages: no `/state` channel, or nothing recorded on it",
            ));
        }
        Ok(Self {
            file,
            scenario,
            law,
            initial_gains,
            states,
            torques,
            gain_sets,
            truncated,
        })
    }
}

/// The supervisor's `gains` metadata: `k1=… k2=… T1=… T2=…` ([`GainSet`]'s `Display`, whose
/// numbers round-trip exactly).
fn parse_gains_metadata(text: &str) -> Result<GainSet, FieldError> {
    let mut values = [f64::NAN; 4];
    for (i, name) in ["k1", "k2", "T1", "T2"].into_iter().enumerate() {
        let value = text
            .split_whitespace()
            .find_map(|part| part.strip_prefix(name)?.strip_prefix('='))
            .ok_or_else(|| FieldError::new(name, format!("missing in `{text}`")))?;
        values[i] = value
            .parse()
            .map_err(|_| FieldError::new(name, format!("`{value}` is not a number")))?;
    }
    let gains = GainSet::from_array(values);
    gains.validate()?;
    Ok(gains)
}

fn parse<T: serde::de::DeserializeOwned>(
    file: &Path,
    topic: &str,
    data: &[u8],
) -> Result<T, ReplayError> {
    serde_json::from_slice(data)
        .map_err(|e| ReplayError::unusable(file, format!("a {topic} message is not one: {e}")))
}

/// Which controller computes the replayed torques.
#[derive(Debug, Clone)]
pub enum ReplayedController {
    /// The recorded one: its law, and for every torque the gain set it was computed with.
    Recorded,
    /// A law of one's choice with the recorded gains, cycle by cycle.
    Law(LawKind),
    /// A law and one fixed gain set for the whole run.
    Fixed { law: LawKind, gains: GainSet },
    /// A law under the IT2 fuzzy scheduler, from `initial` gains. Of a fuzzy run, each set is
    /// computed from the state the recorded scheduler computed its set from, and applied at the
    /// cycle the recorded one was; of any other run, from each cycle's errors, one cycle late
    /// as in lockstep.
    Scheduled {
        law: LawKind,
        initial: GainSet,
        schedule: GainSchedule,
    },
}

/// What a replay found, cycle by cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    /// One per compared cycle: t, recorded τ, replayed τ.
    pub cycles: Vec<ReplayedCycle>,
    /// Recorded torques that could not be replayed: their state is missing or not finite.
    pub skipped: u64,
    /// Controller processes seen (1 + restarts).
    pub controllers: u64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayedCycle {
    pub t_s: f64,
    pub recorded: [f64; 2],
    pub replayed: [f64; 2],
}

impl ReplayedCycle {
    pub fn abs_dtau(&self) -> [f64; 2] {
        [
            (self.replayed[0] - self.recorded[0]).abs(),
            (self.replayed[1] - self.recorded[1]).abs(),
        ]
    }

    /// Within `tolerance` on both torques; a NaN on either side is not.
    pub fn within(&self, tolerance: f64) -> bool {
        self.abs_dtau().iter().all(|d| *d <= tolerance)
    }
}

/// Feeds the recording's states to `which` controller in the order the recorded torques answered
/// them. A torque with `seq` 0 after the first starts a new controller process (a restart), as
/// the real one started: from the initial gains, with a fresh integral.
pub fn replay(recording: &Recording, which: &ReplayedController) -> Result<Replay, ReplayError> {
    let scenario = &recording.scenario;
    let law = match which {
        ReplayedController::Recorded => recording.law,
        ReplayedController::Law(law)
        | ReplayedController::Fixed { law, .. }
        | ReplayedController::Scheduled { law, .. } => *law,
    };
    let initial = match which {
        ReplayedController::Recorded | ReplayedController::Law(_) => recording.initial_gains,
        ReplayedController::Fixed { gains, .. } => *gains,
        ReplayedController::Scheduled { initial, .. } => *initial,
    };
    let refused = |e: FieldError| {
        ReplayError::unusable(
            &recording.file,
            format!("law `{law}` refuses the gains: {e}"),
        )
    };
    let fresh = || Controller::new(law, initial, scenario).map_err(refused);
    let mut controller = fresh()?;
    let mut gain_set_id = 0;
    let mut out = Replay {
        cycles: Vec::with_capacity(recording.torques.len()),
        skipped: 0,
        controllers: 1,
    };
    // A fuzzy run's recording says which state each scheduled set was computed from and which
    // cycle first used it (late in `realtime` when the supervisor was). The replayed scheduler
    // then computes each set from that same state and hands it over at that same cycle.
    let timed_by_recording = matches!(which, ReplayedController::Scheduled { .. })
        && recording
            .gain_sets
            .values()
            .any(|g| g.scheduled_from().is_some());
    for (i, torque) in recording.torques.iter().enumerate() {
        if i > 0 && torque.seq == 0 {
            controller = fresh()?;
            gain_set_id = 0;
            out.controllers += 1;
        }
        if torque.gain_set_id != gain_set_id {
            // The set this torque was computed with arrived at the start of its cycle.
            let set = recording.gain_sets.get(&torque.gain_set_id);
            let handover = match which {
                ReplayedController::Recorded | ReplayedController::Law(_) => torque.gains(),
                ReplayedController::Scheduled { schedule, .. } if timed_by_recording => {
                    match set.and_then(RecordedGainSet::scheduled_from) {
                        Some(seq) => recording.states.get(&seq).and_then(|s| {
                            let sensed = [s.sensed_v?, s.sensed_psi_dot?];
                            schedule.next_gains_after_state(scenario, s.step, sensed)
                        }),
                        // A handover (`supervisor gains`) replaced the schedule's set.
                        None => torque.gains(),
                    }
                }
                _ => None,
            };
            if let Some(gains) = handover {
                let bumpless = set.is_some_and(|g| g.bumpless != 0);
                controller
                    .set_gains(gains, bumpless)
                    .map_err(|e| refused(e.into()))?;
            }
            gain_set_id = torque.gain_set_id;
        }
        let state = recording.states.get(&torque.state_seq);
        let (Some(state), Some(recorded)) = (state, torque.tau()) else {
            out.skipped += 1;
            continue;
        };
        let Some(robot) = state.robot_state() else {
            out.skipped += 1;
            continue;
        };
        let computed = controller.compute(state.step, &robot);
        if let (ReplayedController::Scheduled { schedule, .. }, false) = (which, timed_by_recording)
        {
            if let Some(next) = schedule.next_gains(computed.e) {
                // The scheduler's configuration was checked against the law: never refused.
                let _ = controller.set_gains(next, false);
            }
        }
        out.cycles.push(ReplayedCycle {
            t_s: state.t_s.unwrap_or(state.step as f64 * scenario.dt_s),
            recorded,
            replayed: computed.tau,
        });
    }
    Ok(out)
}

/// replay.json: the comparison and what was compared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplayReport {
    /// Cycles compared.
    pub cycles: u64,
    /// Every compared cycle within the tolerance.
    pub identical: bool,
    /// The largest |τ_replayed − τ_recorded| over the cycles, [τ1, τ2] (N·m).
    pub max_abs_dtau: [f64; 2],
    /// The first cycle (index into the compared cycles) outside the tolerance.
    pub first_divergence: Option<u64>,
    /// The file ended early and only its readable part was compared.
    pub truncated: bool,
    pub tolerance: f64,
    /// Recorded torques not compared: their state was missing (a truncated file) or not finite.
    pub skipped: u64,
    /// Controller processes in the recording (1 + restarts).
    pub controllers: u64,
    pub source: ReplaySource,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplaySource {
    /// The run folder, or the MCAP file given.
    pub run: String,
    /// The law that computed the replayed torques.
    pub law: String,
    /// `recorded` (each torque's own gain set), a fixed `k1,k2,t1,t2`, or the fuzzy scheduler.
    pub gains: String,
    /// The recorded controller was replaced (`--law`, `--gains`, `--gains-file`, `--fuzzy`).
    pub replaced: bool,
}

impl ReplayReport {
    pub fn new(
        recording: &Recording,
        replay: &Replay,
        tolerance: f64,
        source: ReplaySource,
    ) -> Self {
        let mut max = [0.0f64; 2];
        let mut first_divergence = None;
        for (i, cycle) in replay.cycles.iter().enumerate() {
            let d = cycle.abs_dtau();
            // NaN never enters a file: a non-finite difference counts as infinitely far.
            for c in 0..2 {
                max[c] = max[c].max(if d[c].is_nan() { f64::INFINITY } else { d[c] });
            }
            if first_divergence.is_none() && !cycle.within(tolerance) {
                first_divergence = Some(i as u64);
            }
        }
        Self {
            cycles: replay.cycles.len() as u64,
            identical: first_divergence.is_none(),
            max_abs_dtau: max.map(|m| if m.is_finite() { m } else { f64::MAX }),
            first_divergence,
            truncated: recording.truncated,
            tolerance,
            skipped: replay.skipped,
            controllers: replay.controllers,
            source,
        }
    }
}

/// `tuner replay`, resolved: the recording to read and what replaces its controller.
#[derive(Debug, Clone)]
pub struct ReplayRequest {
    /// A run folder of `supervisor run` (its run.mcap), or an MCAP file.
    pub run: PathBuf,
    /// Replaces the recorded law; the recorded gains stay unless `gains` or a fuzzy scheduler
    /// replace them too.
    pub law: Option<LawKind>,
    /// Replaces the recorded gains for every cycle (and is a fuzzy run's initial set).
    pub gains: Option<ReplacementGains>,
    pub scheduler: SchedulerChoice,
    /// The largest |Δτ| (N·m) that still counts as the same torque, finite and ≥ 0; 0 asks for
    /// bit for bit.
    pub tolerance: f64,
    /// Where replay.json and replay.png go.
    pub out: Option<PathBuf>,
    /// Print replay.json's object instead of the summary.
    pub json: bool,
}

/// A gain set given in place of the recorded ones, checked for the limits every law shares; the
/// law's own are checked once the recording says which law and period apply.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplacementGains {
    pub gains: GainSet,
    /// What a refusal names: the gain file, or the command line.
    pub file: String,
}

impl ReplayRequest {
    /// The controller the request asks for, checked against the recording's period.
    fn controller(
        &self,
        recording: &Recording,
    ) -> Result<(ReplayedController, ReplaySource), ConfigError> {
        let law = self.law.unwrap_or(recording.law);
        let dt = recording.scenario.dt_s;
        if let Some(given) = &self.gains {
            contract::validate_gains(law, &given.gains, dt)
                .map_err(|e| FieldError::from(e).in_file(given.file.clone()))?;
        }
        let run = self.run.display().to_string();
        let source = |gains: String| ReplaySource {
            run: run.clone(),
            law: law.name().to_string(),
            gains,
            replaced: true,
        };
        if self.scheduler.kind == SchedulerKind::Fuzzy {
            let mut resolved = ResolvedRun {
                scenario: recording.scenario.clone(),
                law,
                gains: self
                    .gains
                    .as_ref()
                    .map_or(recording.initial_gains, |g| g.gains),
                gain_source: COMMAND_LINE.to_string(),
                gains_given: self.gains.is_some(),
            };
            let schedule = GainSchedule::resolve(&self.scheduler, &mut resolved)?;
            let initial = resolved.gains;
            return Ok((
                ReplayedController::Scheduled {
                    law,
                    initial,
                    schedule,
                },
                source(format!("fuzzy scheduler from {}", initial.to_list())),
            ));
        }
        Ok(match (&self.gains, self.law) {
            (Some(given), _) => (
                ReplayedController::Fixed {
                    law,
                    gains: given.gains,
                },
                source(given.gains.to_list()),
            ),
            (None, Some(law)) => (ReplayedController::Law(law), source("recorded".into())),
            (None, None) => (
                ReplayedController::Recorded,
                ReplaySource {
                    replaced: false,
                    ..source("recorded".into())
                },
            ),
        })
    }
}

/// Runs `tuner replay`: 0 within the tolerance, 1 outside it, 2 for bad input.
pub fn run(request: &ReplayRequest) -> anyhow::Result<i32> {
    let recording = match Recording::read(&request.run) {
        Ok(recording) => recording,
        Err(e) => {
            eprintln!("tuner replay: error: {e}");
            return Ok(2);
        }
    };
    let (which, source) = request.controller(&recording)?;
    let replay = match replay(&recording, &which) {
        Ok(replay) => replay,
        Err(e) => {
            eprintln!("tuner replay: error: {e}");
            return Ok(2);
        }
    };
    let report = ReplayReport::new(&recording, &replay, request.tolerance, source);
    let json = serde_json::to_string_pretty(&report)?;
    if let Some(dir) = &request.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join("replay.json");
        std::fs::write(&path, format!("{json}\n"))
            .with_context(|| format!("writing {}", path.display()))?;
        let cycles: Vec<_> = replay
            .cycles
            .iter()
            .map(|c| (c.t_s, c.recorded, c.replayed))
            .collect();
        let title = format!("replay of {}", recording.file.display());
        output::plots::write_replay_plot(
            &dir.join("replay.png"),
            &title,
            &cycles,
            report.tolerance,
        )
        .context("writing replay.png")?;
    }
    if request.json {
        println!("{json}");
    } else {
        print_replay(&report, &replay);
        if let Some(dir) = &request.out {
            println!("written: {}", dir.display());
        }
    }
    Ok(if report.identical { 0 } else { 1 })
}

fn print_replay(report: &ReplayReport, replay: &Replay) {
    let s = &report.source;
    println!(
        "replayed {} cycles of {} with law {}, gains {}{}",
        report.cycles,
        s.run,
        s.law,
        s.gains,
        if report.truncated {
            " (the file ends early: its readable part)"
        } else {
            ""
        }
    );
    if report.controllers > 1 {
        println!(
            "controller processes: {} (restarts replayed)",
            report.controllers
        );
    }
    if report.skipped > 0 {
        println!(
            "not compared: {} torques without a finite recorded state",
            report.skipped
        );
    }
    let [d1, d2] = report.max_abs_dtau;
    match report.first_divergence {
        None if report.tolerance == 0.0 => println!("identical: every torque bit for bit"),
        None => println!(
            "identical within {} N·m: max |Δτ| = [{d1:e}, {d2:e}] N·m",
            report.tolerance
        ),
        Some(i) => {
            let t = replay.cycles[i as usize].t_s;
            println!(
                "different: first divergence at cycle {i} (t = {t:.3} s), max |Δτ| = [{d1:e}, {d2:e}] N·m (tolerance {} N·m)",
                report.tolerance
            );
        }
    }
}
