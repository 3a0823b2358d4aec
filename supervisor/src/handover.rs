//! `supervisor gains`: hands a gain set to a running stack, bumpless by default (docs/DESIGN.md §6).
//!
//! The set goes straight onto the run's `gains` service; the controller applies it at the start
//! of its next cycle and answers with a GainSetApplied or GainSetRefused event, which this
//! command waits for and prints.

use anyhow::Context;
use contract::gains::RefusedGainSet;
use contract::{ConfigError, COMMAND_LINE};
use ipc::{self, Inlet, Outlet, Role, RunId, Topic};
use std::time::{Duration, Instant};
use wire::{EventSample, GainSample, GainSource};

/// A gain set to hand over, and to which stack.
#[derive(Debug, Clone)]
pub struct GainsRequest {
    /// The run whose controller gets the set.
    pub run_id: RunId,
    /// k1, k2, t1, t2: checked for the limits every law shares, unless the request is to
    /// exercise the controller's own refusal.
    pub gains: [f64; 4],
    /// Re-initialise the integral so that σ does not jump.
    pub bumpless: bool,
    /// How long to wait for the controller's answer.
    pub timeout: Duration,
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

/// Sends the set and prints the controller's answer; the exit code is 0 if it applied the set,
/// 2 if it refused it. Without an answer, what this command made of the run goes with it if no
/// process of the run is left (a run that has ended leaves nothing behind, this visit included),
/// and the error says which it was: no process of the run (bad input), or no answer from one.
pub fn run(request: &GainsRequest) -> anyhow::Result<i32> {
    let answered = hand_over(request);
    if let Ok(Some(exit_code)) = answered {
        return Ok(exit_code);
    }
    let (ended, _) = ipc::remove_leftovers_if_ended(&request.run_id);
    answered?;
    let run_id = &request.run_id;
    let waited = request.timeout.as_millis();
    if ended {
        return Err(ConfigError::new(
            COMMAND_LINE,
            "--run",
            format!(
                "no process of run {run_id} is running (it has ended, or never started); \
                 nothing answered within {waited} ms"
            ),
        )
        .into());
    }
    anyhow::bail!(
        "no answer from the controller of run {run_id} within {waited} ms (is the run still going?)"
    )
}

/// Sends the set and waits for the answer, which it prints; `None` if none came in time. Its
/// node and ports are gone when it returns.
fn hand_over(request: &GainsRequest) -> anyhow::Result<Option<i32>> {
    let run_id = &request.run_id;
    let node = ipc::create_node(run_id, Role::Supervisor)?;
    let events: Inlet<EventSample> = Inlet::open(&node, run_id, Topic::Events, Role::Supervisor)?;
    let outlet: Outlet<GainSample> = Outlet::open(&node, run_id, Topic::Gains, Role::Supervisor)?;
    let sent = outlet
        .send(GainSample {
            gains: request.gains,
            bumpless: request.bumpless as u32,
            source: GainSource::FileOrCli as u32,
            state_seq: GainSample::NOT_FROM_STATE,
            ..Default::default()
        })
        .context("sending the gain set")?;
    let deadline = Instant::now() + request.timeout;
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
            return Ok(Some(exit_code));
        }
        let _ = events
            .listener()
            .timed_wait(|_| {}, Duration::from_millis(20));
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use contract::GainSet;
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
