//! Which samples a process takes from its inputs, and why it refuses the others.
//!
//! Anyone on the machine can open a run's services by name, and the run's own peer can go
//! wrong, so the plant judges every torque sample before it may be actuated, and the
//! controller every gain set, by the same rules here (pure, no I/O): the plant's loop, the
//! supervisor's record and the tests share them.
//!
//! A torque sample is taken when it comes from the run's controller (its [`Origin`] is
//! trusted), carries a `seq` that publisher has not sent before, is finite, and answers the
//! state the plant is waiting for; a torque beyond the scenario's limit is counted, and the
//! actuators clamp it. Of the samples taken in a cycle the newest wins, so a bad sample never displaces
//! a good one: it is never taken at all.

use serde::{Deserialize, Serialize};

use super::wire::{TorqueSample, UnknownDiscriminant};

/// Where a sample came from: its publisher (the iceoryx2 id in its header) and whether that
/// publisher is the run's peer for this input ([`crate::ipc::PublisherRule`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Origin {
    pub publisher: u128,
    pub trusted: bool,
}

/// Why a sample was refused or changed; the discriminant is its code on the wire.
#[repr(u32)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Rejection {
    /// Not from the run's peer (another process published on the service).
    Foreign = 0,
    /// A NaN or infinite value.
    NonFinite = 1,
    /// Beyond the scenario's torque limit: clamped to it (the only rejection that still acts).
    BeyondLimits = 2,
    /// Answers a state older than the one waited for.
    StaleState = 3,
    /// Answers a state not yet published.
    FutureState = 4,
    /// A `seq` its publisher has already used (a replay or a duplicate).
    RepeatedSeq = 5,
}

impl Rejection {
    pub const ALL: [Rejection; 6] = [
        Rejection::Foreign,
        Rejection::NonFinite,
        Rejection::BeyondLimits,
        Rejection::StaleState,
        Rejection::FutureState,
        Rejection::RepeatedSeq,
    ];

    /// The name in report.json.
    pub const fn as_str(self) -> &'static str {
        match self {
            Rejection::Foreign => "foreign",
            Rejection::NonFinite => "non_finite",
            Rejection::BeyondLimits => "beyond_limits",
            Rejection::StaleState => "stale_state",
            Rejection::FutureState => "future_state",
            Rejection::RepeatedSeq => "repeated_seq",
        }
    }

    /// What the sample was, for a reader of /events.
    pub const fn describe(self) -> &'static str {
        match self {
            Rejection::Foreign => "from a stranger (not the run's own publisher)",
            Rejection::NonFinite => "non-finite",
            Rejection::BeyondLimits => "beyond the torque limit",
            Rejection::StaleState => "answering an old state",
            Rejection::FutureState => "answering a state not yet sent",
            Rejection::RepeatedSeq => "repeating a seq",
        }
    }

    /// What became of it.
    pub const fn verdict(self) -> &'static str {
        match self {
            Rejection::BeyondLimits => "clamped by the actuators",
            _ => "refused",
        }
    }
}

impl TryFrom<u32> for Rejection {
    type Error = UnknownDiscriminant;

    fn try_from(value: u32) -> Result<Self, Self::Error> {
        Rejection::ALL
            .into_iter()
            .find(|r| *r as u32 == value)
            .ok_or(UnknownDiscriminant {
                type_name: "Rejection",
                value,
            })
    }
}

/// Samples refused (or clamped) by reason: report.json's `rejected.<role>`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RejectionCounts {
    pub foreign: u64,
    pub non_finite: u64,
    pub beyond_limits: u64,
    pub stale_state: u64,
    pub future_state: u64,
    pub repeated_seq: u64,
}

impl RejectionCounts {
    fn slot(&mut self, reason: Rejection) -> &mut u64 {
        match reason {
            Rejection::Foreign => &mut self.foreign,
            Rejection::NonFinite => &mut self.non_finite,
            Rejection::BeyondLimits => &mut self.beyond_limits,
            Rejection::StaleState => &mut self.stale_state,
            Rejection::FutureState => &mut self.future_state,
            Rejection::RepeatedSeq => &mut self.repeated_seq,
        }
    }

    /// The count of `reason`.
    pub fn get(&self, reason: Rejection) -> u64 {
        match reason {
            Rejection::Foreign => self.foreign,
            Rejection::NonFinite => self.non_finite,
            Rejection::BeyondLimits => self.beyond_limits,
            Rejection::StaleState => self.stale_state,
            Rejection::FutureState => self.future_state,
            Rejection::RepeatedSeq => self.repeated_seq,
        }
    }

    /// Sets the count of `reason` (a reader filing a reported tally).
    pub fn set(&mut self, reason: Rejection, count: u64) {
        *self.slot(reason) = count;
    }

    /// Counts one more of `reason`; returns the new count.
    pub fn count(&mut self, reason: Rejection) -> u64 {
        let slot = self.slot(reason);
        *slot += 1;
        *slot
    }

    /// Every sample counted.
    pub fn total(&self) -> u64 {
        Rejection::ALL.iter().map(|r| self.get(*r)).sum()
    }
}

/// `seq` of the newest sample of the current trusted publisher.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct LastSeq {
    publisher: u128,
    seq: u64,
}

/// The plant's judge of torque samples (module docs).
#[derive(Debug, Clone)]
pub struct TorqueAdmission {
    /// |τ_i| ≤ limit_i; 0 leaves a channel unlimited (the scenario's `plant.torque_limit`).
    limits: [f64; 2],
    last: Option<LastSeq>,
    counts: RejectionCounts,
}

impl TorqueAdmission {
    pub fn new(limits: [f64; 2]) -> Self {
        Self {
            limits,
            last: None,
            counts: RejectionCounts::default(),
        }
    }

    /// What was refused or clamped so far.
    pub fn counts(&self) -> RejectionCounts {
        self.counts
    }

    /// Judges `sample` from `origin` while the plant waits for the answer to state `awaited`:
    /// the sample to actuate, or why it is refused. `on_count` hears every count, with the
    /// reason's new total. A torque beyond the limits is counted and taken: the actuators
    /// clamp it ([`crate::contract::scenario::PlantOptions::torque_limit`], applied in
    /// `Plant::actuate`, the one place that saturates).
    pub fn admit(
        &mut self,
        sample: TorqueSample,
        origin: Origin,
        awaited: u64,
        mut on_count: impl FnMut(Rejection, u64),
    ) -> Option<TorqueSample> {
        match self.judge(sample, origin, awaited) {
            Ok(taken) => {
                let beyond = |(tau, limit): (&f64, &f64)| *limit > 0.0 && tau.abs() > *limit;
                if taken.tau.iter().zip(&self.limits).any(beyond) {
                    on_count(
                        Rejection::BeyondLimits,
                        self.counts.count(Rejection::BeyondLimits),
                    );
                }
                Some(taken)
            }
            Err(reason) => {
                on_count(reason, self.counts.count(reason));
                None
            }
        }
    }

    fn judge(
        &mut self,
        sample: TorqueSample,
        origin: Origin,
        awaited: u64,
    ) -> Result<TorqueSample, Rejection> {
        if !origin.trusted {
            return Err(Rejection::Foreign);
        }
        // A new publisher (the controller restarted) starts its own seq count.
        match self.last {
            Some(last) if last.publisher == origin.publisher && sample.seq <= last.seq => {
                return Err(Rejection::RepeatedSeq)
            }
            _ => {
                self.last = Some(LastSeq {
                    publisher: origin.publisher,
                    seq: sample.seq,
                })
            }
        }
        if !sample.tau.iter().all(|t| t.is_finite()) {
            return Err(Rejection::NonFinite);
        }
        if sample.state_seq > awaited {
            return Err(Rejection::FutureState);
        }
        if sample.state_seq < awaited {
            return Err(Rejection::StaleState);
        }
        Ok(sample)
    }
}

/// When to announce a rejection on /events: its first occurrence, then at most once per
/// [`Announcements::EVERY_NS`] per reason, so a flood of bad samples is a trickle of events.
/// The final tally goes out when the loop stops.
#[derive(Debug, Clone, Default)]
pub struct Announcements {
    /// CLOCK_MONOTONIC ns of each reason's last announcement (0: never).
    last_ns: [u64; Rejection::ALL.len()],
}

impl Announcements {
    pub const EVERY_NS: u64 = 1_000_000_000;

    /// Whether `reason` is to be announced at `now_ns`; if so, it counts as announced.
    pub fn due(&mut self, reason: Rejection, now_ns: u64) -> bool {
        let last = &mut self.last_ns[reason as usize];
        if *last != 0 && now_ns.saturating_sub(*last) < Self::EVERY_NS {
            return false;
        }
        *last = now_ns.max(1);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CONTROLLER: Origin = Origin {
        publisher: 7,
        trusted: true,
    };

    fn torque(seq: u64, state_seq: u64, tau: [f64; 2]) -> TorqueSample {
        TorqueSample {
            seq,
            state_seq,
            tau,
            ..Default::default()
        }
    }

    fn admit(
        gate: &mut TorqueAdmission,
        t: TorqueSample,
        origin: Origin,
        awaited: u64,
    ) -> Option<[f64; 2]> {
        gate.admit(t, origin, awaited, |_, _| {}).map(|t| t.tau)
    }

    #[test]
    fn each_bad_kind_is_refused_with_its_reason_and_a_good_one_is_taken() {
        let mut gate = TorqueAdmission::new([100.0, 50.0]);
        let stranger = Origin {
            publisher: 9,
            trusted: false,
        };
        assert_eq!(
            admit(&mut gate, torque(0, 5, [1.0, 0.0]), stranger, 5),
            None
        );
        assert_eq!(
            admit(&mut gate, torque(0, 5, [f64::NAN, 0.0]), CONTROLLER, 5),
            None
        );
        assert_eq!(
            admit(&mut gate, torque(1, 4, [1.0, 0.0]), CONTROLLER, 5),
            None
        );
        assert_eq!(
            admit(&mut gate, torque(2, 6, [1.0, 0.0]), CONTROLLER, 5),
            None
        );
        assert_eq!(
            admit(&mut gate, torque(2, 5, [1.0, 0.0]), CONTROLLER, 5),
            None
        );
        assert_eq!(
            admit(&mut gate, torque(3, 5, [1e7, -1e7]), CONTROLLER, 5),
            Some([1e7, -1e7]),
            "counted, and taken for the actuators to clamp"
        );
        assert_eq!(
            admit(&mut gate, torque(4, 5, [3.0, -2.0]), CONTROLLER, 5),
            Some([3.0, -2.0])
        );
        assert_eq!(
            gate.counts(),
            RejectionCounts {
                foreign: 1,
                non_finite: 1,
                beyond_limits: 1,
                stale_state: 1,
                future_state: 1,
                repeated_seq: 1,
            }
        );
    }

    #[test]
    fn a_restarted_controller_starts_its_own_seq_count() {
        let mut gate = TorqueAdmission::new([0.0; 2]);
        assert!(admit(&mut gate, torque(900, 10, [1.0, 0.0]), CONTROLLER, 10).is_some());
        let restarted = Origin {
            publisher: 8,
            trusted: true,
        };
        assert_eq!(
            admit(&mut gate, torque(0, 11, [1e9, 0.0]), restarted, 11),
            Some([1e9, 0.0]),
            "no limit configured: nothing is clamped"
        );
        assert_eq!(gate.counts().total(), 0);
    }

    #[test]
    fn announcements_come_first_and_then_once_a_second() {
        let mut a = Announcements::default();
        let t0 = 5_000_000_000;
        assert!(a.due(Rejection::Foreign, t0));
        assert!(!a.due(Rejection::Foreign, t0 + 1));
        assert!(a.due(Rejection::NonFinite, t0 + 1), "per reason");
        assert!(!a.due(Rejection::Foreign, t0 + Announcements::EVERY_NS - 1));
        assert!(a.due(Rejection::Foreign, t0 + Announcements::EVERY_NS));
    }

    #[test]
    fn rejection_codes_round_trip() {
        for r in Rejection::ALL {
            assert_eq!(Rejection::try_from(r as u32), Ok(r));
        }
        assert!(Rejection::try_from(6).is_err());
    }
}
