//! Wire payloads exchanged between the plant, controller and supervisor processes.
//!
//! Every type here travels through iceoryx2 shared memory without serialisation, so each one is
//! `#[repr(C)]`, `Copy`, made only of numbers and fixed-size arrays (no `Option`, `Duration`,
//! pointers or heap data), and carries a fixed `type_name`: iceoryx2 compares that name when a
//! process opens a service, so a process built from another revision of this file with a changed
//! layout is refused instead of reading garbage. Bump the `::vN` suffix whenever a layout changes.
//!
//! Every sample has a sequence number (`seq`, per publisher, starting at 0 and incremented by one
//! per sample) so any reader, live or from a recording, can prove the stream is gap-free, and a
//! `publish_ns` stamp taken from `CLOCK_MONOTONIC` (`ipc::os::clock`) just before the sample is sent, so latencies
//! can be computed across processes on one machine.

use iceoryx2::prelude::ZeroCopySend;

pub use contract::UnknownDiscriminant;

pub mod admission;
mod events;
pub mod layout;
mod role;

pub use events::{Event, EventKind, EventSample, LoopMemory, LoopReport, RawEvent, EVENT_TEXT_LEN};
pub use role::Role;

/// One plant state, published once per cycle on `state`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("clmr::wire::StateSample::v2")]
pub struct StateSample {
    /// Per-publisher sequence number, +1 per sample; a reader counts gaps with it.
    pub seq: u64,
    /// Cycle index k of this state; simulated time is `k * dt` (in realtime mode `step` jumps
    /// when cycles are missed while `seq` does not).
    pub step: u64,
    /// Simulated time in seconds (`step * dt`), carried so readers need not know dt.
    pub t_s: f64,
    /// Generalised coordinates `[x, y, theta, psi, phi]`.
    pub q: [f64; 5],
    /// Input velocities `[v, psi_dot]`.
    pub v: [f64; 2],
    /// The velocities the sensors report, which the controller uses (`v` plus any sensor fault).
    pub sensed_v: [f64; 2],
    /// Disturbance applied at `t_s`.
    pub d: [f64; 2],
    /// CLOCK_MONOTONIC ns just before sending.
    pub publish_ns: u64,
    /// How late the plant woke for this cycle (ns, negative if early); the jitter metric.
    pub wake_lateness_ns: i64,
    /// Cycles missed so far (cumulative), so a reader that lost samples still knows the count.
    pub missed_cycles: u32,
    /// 1 while the plant applies its safe torque because torque samples stopped.
    pub failsafe: u32,
    /// Bit set of `StateSample::FLAG_*`.
    pub flags: u32,
}

impl StateSample {
    /// The plant is stopping: this is its last sample. Readers may exit after it.
    pub const FLAG_FINAL: u32 = 1 << 0;
    /// The run ended because the model approached its singularity (psi near pi/2).
    pub const FLAG_SINGULAR: u32 = 1 << 1;
    /// The run ended because the state diverged (non-finite or beyond bounds).
    pub const FLAG_DIVERGED: u32 = 1 << 2;

    /// True if this is the plant's final sample.
    pub const fn is_final(&self) -> bool {
        self.flags & Self::FLAG_FINAL != 0
    }

    /// True if the plant flagged the singularity.
    pub const fn is_singular(&self) -> bool {
        self.flags & Self::FLAG_SINGULAR != 0
    }

    /// True if the plant flagged divergence.
    pub const fn is_diverged(&self) -> bool {
        self.flags & Self::FLAG_DIVERGED != 0
    }
}

/// The controller's answer to one state sample, published on `torque`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("clmr::wire::TorqueSample::v1")]
pub struct TorqueSample {
    /// Per-publisher sequence number.
    pub seq: u64,
    /// `seq` of the state sample this torque answers; lockstep matches on it.
    pub state_seq: u64,
    /// Torque `[tau1, tau2]`.
    pub tau: [f64; 2],
    /// Macro variables `[sigma1, sigma2]`.
    pub sigma: [f64; 2],
    /// Errors `[e_v, e_psi_dot]`.
    pub e: [f64; 2],
    /// Gains used for this torque: `[k1, k2, t1, t2]`.
    pub gains: [f64; 4],
    /// Id of the gain set that produced this torque (see [`GainSample::id`]).
    pub gain_set_id: u64,
    /// Copy of the answered state's `publish_ns`, so latency needs only this sample.
    pub state_publish_ns: u64,
    /// CLOCK_MONOTONIC ns when the controller took the state sample.
    pub receive_ns: u64,
    /// CLOCK_MONOTONIC ns just before sending.
    pub publish_ns: u64,
    /// Time spent in the control law (ns).
    pub compute_ns: u64,
}

/// Where a gain set came from ([`GainSample::source`]).
#[repr(u32)]
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, num_enum::TryFromPrimitive, num_enum::IntoPrimitive,
)]
pub enum GainSource {
    /// A gain-set file or the command line.
    FileOrCli = 0,
    /// The online IT2 fuzzy scheduler.
    Fuzzy = 1,
    /// A grey-wolf tuner result.
    Gwo = 2,
}

/// A gain-set handover from the supervisor to the controller, published on `gains`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("clmr::wire::GainSample::v1")]
pub struct GainSample {
    /// Gain-set id; also the per-publisher sequence number (ids increase by one).
    pub id: u64,
    /// `[k1, k2, t1, t2]`; validated by the controller before use.
    pub gains: [f64; 4],
    /// 1: re-initialise the integral so sigma does not jump (file/tuner sets); 0: apply as is.
    pub bumpless: u32,
    /// A [`GainSource`] discriminant.
    pub source: u32,
    /// CLOCK_MONOTONIC ns just before sending.
    pub publish_ns: u64,
    /// The `seq` of the state sample it was computed from (the fuzzy scheduler), or
    /// [`GainSample::NOT_FROM_STATE`] for a handover from a file or the command line. In lockstep
    /// the controller waits for the set computed from the previous state before answering.
    pub state_seq: u64,
}

impl GainSample {
    /// `state_seq` of a gain set not computed from a state.
    pub const NOT_FROM_STATE: u64 = u64::MAX;

    /// The source as an enum, or the raw value if unknown.
    pub fn source(&self) -> Result<GainSource, UnknownDiscriminant> {
        Ok(GainSource::try_from(self.source)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    #[test]
    fn layouts_are_frozen() {
        assert_eq!(size_of::<StateSample>(), 144);
        assert_eq!(offset_of!(StateSample, sensed_v), 80);
        assert_eq!(offset_of!(StateSample, publish_ns), 112);
        assert_eq!(offset_of!(StateSample, flags), 136);
        assert_eq!(size_of::<TorqueSample>(), 136);
        assert_eq!(offset_of!(TorqueSample, compute_ns), 128);
        assert_eq!(size_of::<GainSample>(), 64);
        assert_eq!(size_of::<EventSample>(), 160);
        assert_eq!(offset_of!(EventSample, text), 64);
        for a in [
            align_of::<StateSample>(),
            align_of::<TorqueSample>(),
            align_of::<GainSample>(),
            align_of::<EventSample>(),
        ] {
            assert_eq!(a, 8);
        }
    }

    #[test]
    fn type_names_are_fixed() {
        use iceoryx2::prelude::ZeroCopySend as Z;
        // SAFETY: type_name is only read.
        unsafe {
            assert_eq!(
                <StateSample as Z>::type_name(),
                "clmr::wire::StateSample::v2"
            );
            assert_eq!(
                <TorqueSample as Z>::type_name(),
                "clmr::wire::TorqueSample::v1"
            );
            assert_eq!(<GainSample as Z>::type_name(), "clmr::wire::GainSample::v1");
            assert_eq!(
                <EventSample as Z>::type_name(),
                "clmr::wire::EventSample::v1"
            );
        }
    }

    #[test]
    fn gain_sources_decode_from_their_codes() {
        let gains = |source| GainSample {
            source,
            ..Default::default()
        };
        assert_eq!(gains(0).source(), Ok(GainSource::FileOrCli));
        assert_eq!(gains(2).source(), Ok(GainSource::Gwo));
        assert_eq!(
            gains(3).source(),
            Err(UnknownDiscriminant {
                type_name: "GainSource",
                value: 3
            })
        );
        assert_eq!(u32::from(GainSource::Fuzzy), 1);
        assert_eq!(Role::Controller.to_string(), "controller");
    }

    #[test]
    fn flags() {
        let s = StateSample {
            flags: StateSample::FLAG_FINAL | StateSample::FLAG_DIVERGED,
            ..Default::default()
        };
        assert!(s.is_final() && s.is_diverged() && !s.is_singular());
    }
}
