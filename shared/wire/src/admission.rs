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

pub use contract::rejection::{Rejection, RejectionCounts};

use crate::TorqueSample;
use strum::EnumCount;

/// Where a sample came from: its publisher (the iceoryx2 id in its header) and whether that
/// publisher is the run's peer for this input (the IPC layer's `PublisherRule`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Origin {
    pub publisher: u128,
    pub trusted: bool,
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
    /// clamp it ([`contract::scenario::PlantOptions::torque_limit`], applied in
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
    last_ns: [u64; Rejection::COUNT],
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
        let mut one_of_each = RejectionCounts::default();
        for reason in Rejection::ALL {
            one_of_each.set(reason, 1);
        }
        assert_eq!(gate.counts(), one_of_each);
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
}
