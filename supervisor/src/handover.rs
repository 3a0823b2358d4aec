//! `supervisor gains`: hands a gain set to a running stack, bumpless by default (DESIGN.md §6).
//!
//! The set goes straight onto the run's `gains` service; the controller applies it at the start
//! of its next cycle and answers with a GainSetApplied or GainSetRefused event, which this
//! command waits for and prints.

use crate::run::read_run_info;
use anyhow::Context;
use clap::Args;
use contract::gains::RefusedGainSet;
use contract::{ConfigError, GainFile, GainSet};
use ipc::{self, Inlet, Outlet, Role, RunId, Topic};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use wire::{EventSample, GainSample, GainSource};

#[derive(Debug, Clone, Args)]
pub struct GainsArgs {
    /// The run folder printed by `supervisor run`, or its run id.
    #[arg(long)]
    pub run: String,
    /// k1,k2,t1,t2
    #[arg(long, conflicts_with = "gains_file")]
    pub gains: Option<String>,
    /// A gain file (e.g. from `tuner gwo`).
    #[arg(long)]
    pub gains_file: Option<PathBuf>,
    /// Apply as is, without re-initialising the integral (σ may jump).
    #[arg(long)]
    pub no_bumpless: bool,
    /// Send without checking here first (to exercise the controller's own refusal).
    #[arg(long, hide = true)]
    pub unchecked: bool,
    /// How long to wait for the controller's answer (ms).
    #[arg(long, default_value_t = 3000)]
    pub timeout_ms: u64,
}

fn raw_list(text: &str) -> Result<[f64; 4], ConfigError> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 4 {
        return Err(ConfigError::new(
            "command line",
            "--gains",
            "expected k1,k2,t1,t2",
        ));
    }
    let mut out = [0.0; 4];
    for (i, p) in parts.iter().enumerate() {
        out[i] = p.parse().map_err(|_| {
            ConfigError::new(
                "command line",
                format!("--gains {}", ["k1", "k2", "t1", "t2"][i]),
                format!("`{p}` is not a number"),
            )
        })?;
    }
    Ok(out)
}

fn gains_from(args: &GainsArgs) -> Result<[f64; 4], ConfigError> {
    match (&args.gains, &args.gains_file) {
        (Some(list), _) if args.unchecked => raw_list(list),
        (Some(list), _) => GainSet::parse_list(list)
            .map(|g| g.to_array())
            .map_err(|e| {
                ConfigError::new("command line", format!("--gains {}", e.field), e.reason)
            }),
        (None, Some(path)) => GainFile::load(path).map(|f| f.gains().to_array()),
        (None, None) => Err(ConfigError::new(
            "command line",
            "--gains",
            "give --gains k1,k2,t1,t2 or --gains-file FILE",
        )),
    }
}

fn run_id_of(run: &str) -> anyhow::Result<RunId> {
    let path = Path::new(run);
    if path.is_dir() {
        let info = read_run_info(path)?;
        return Ok(RunId::new(&info.run_id)?);
    }
    RunId::new(run).map_err(|e| {
        ConfigError::new(
            "command line",
            "--run",
            format!("`{run}` is neither a run folder nor a run id: {e}"),
        )
        .into()
    })
}

/// The message and exit code of the controller's answer to gain set `id`, if `e` is it. A
/// refusal is worded here, in full: the event's text is cut to its 96-byte buffer.
fn answer_to(e: &EventSample, id: u64) -> Option<(String, i32)> {
    match e.event().ok()?.answer_to(id)? {
        Ok(_) => Some((e.text().to_string(), 0)),
        Err(refusal) => Some((RefusedGainSet { id, refusal }.to_string(), 2)),
    }
}

/// How long the publisher outlives the controller's answer (see [`run`]): above the VM's longest
/// host stall (175 ms).
const RECORD_GRACE: Duration = Duration::from_millis(250);

pub fn run(args: &GainsArgs) -> anyhow::Result<i32> {
    let gains = gains_from(args)?;
    let run_id = run_id_of(&args.run)?;
    let node = ipc::create_node(&run_id, Role::Supervisor)?;
    let events: Inlet<EventSample> = Inlet::open(&node, &run_id, Topic::Events, Role::Supervisor)?;
    let outlet: Outlet<GainSample> = Outlet::open(&node, &run_id, Topic::Gains, Role::Supervisor)?;
    let sent = outlet
        .send(GainSample {
            gains,
            bumpless: (!args.no_bumpless) as u32,
            source: GainSource::FileOrCli as u32,
            state_seq: GainSample::NOT_FROM_STATE,
            ..Default::default()
        })
        .context("sending the gain set")?;
    let deadline = Instant::now() + Duration::from_millis(args.timeout_ms);
    while Instant::now() < deadline {
        let mut answer = None;
        events.drain(|e| {
            if let Some(a) = answer_to(&e, sent.id) {
                answer = Some(a);
            }
        })?;
        if let Some((message, exit_code)) = answer {
            println!("{message}");
            // The supervisor records only gain sets whose publisher it can still look up
            // (ipc::provenance): keep ours a moment, for a supervisor a host stall
            // held up, before it goes with this process.
            std::thread::sleep(RECORD_GRACE);
            drop(outlet);
            return Ok(exit_code);
        }
        let _ = events
            .listener()
            .timed_wait(|_| {}, Duration::from_millis(20));
    }
    anyhow::bail!(
        "no answer from the controller of run {run_id} within {} ms (is the run still going?)",
        args.timeout_ms
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::{validate_gains, LawKind};
    use wire::Event;

    /// The event the controller sends for a refused gain set (controller/src/process.rs `apply`).
    fn refused_by_the_controller(id: u64, gains: GainSet, h_s: f64) -> EventSample {
        let refusal = validate_gains(LawKind::Sc, &gains, h_s).unwrap_err();
        EventSample::with_args(
            Event::GainSetRefused { id, refusal },
            0.25,
            format_args!("{}", RefusedGainSet { id, refusal }),
        )
    }

    #[test]
    fn a_refusal_of_t_below_half_h_for_sc_is_printed_whole() {
        let event = refused_by_the_controller(4, GainSet::new(455.0, 497.0, 0.0002, 0.003), 0.001);
        let expected = "gain set 4 refused: t1: is 0.0002, below h/2 = 0.0005 s: law `sc` sampled \
                        at h = 0.001 s is unstable there (it acts like explicit Euler with step \
                        h/T1); use --law sc-discrete, which is stable for every value > 0";
        assert!(expected.starts_with(event.text()) && event.text().len() < expected.len());
        assert_eq!(answer_to(&event, 4), Some((expected.to_string(), 2)));
        assert_eq!(answer_to(&event, 5), None, "another handover's answer");
    }

    #[test]
    fn an_applied_set_prints_the_controllers_text() {
        let gains = GainSet::new(455.0, 497.0, 0.004, 0.003);
        let event = EventSample::new(
            Event::GainSetApplied { id: 2, gains },
            0.25,
            "gain set 2 applied",
        );
        assert_eq!(
            answer_to(&event, 2),
            Some(("gain set 2 applied".to_string(), 0))
        );
        let other = EventSample::new(Event::FailSafeEntered, 0.25, "");
        assert_eq!(answer_to(&other, 2), None);
    }
}
