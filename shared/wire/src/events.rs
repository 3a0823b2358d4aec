//! Events on `events`: hand-shake, lifecycle, fail-safe, gain-set, end-of-run and fault reports.
//!
//! [`EventSample`] is the wire layout, one for every kind, whose `code` and `values` mean
//! something different per kind. [`Event`] is what a sample means. Senders build samples only
//! from an `Event` and readers only decode them back ([`EventSample::event`]), so what each slot
//! holds is written down once, in [`Event::to_raw`] and [`Event::from_raw`]. Serialisers of the
//! raw layout (the MCAP recorder) read it through [`EventSample::raw`].
//!
//! What each kind carries (the MCAP `/events` topic records these numbers as they are):
//!
//! | kind | `code` | `values` |
//! |------|--------|----------|
//! | `PlantReady`, `ControllerReady`, `SupervisorReady` | the role | 0 |
//! | `Started` | the role | 0 |
//! | `Stopped` | the role | plant: allocations, samples sent, missed cycles, fail-safe cycles; controller: allocations, samples sent, states answered, states unanswered |
//! | `LoopMemory` | the role | system-allocator calls, pool hits, minor page faults, major page faults (all in the loop) |
//! | `FailSafeEntered`, `FailSafeExited` | plant | 0 |
//! | `GainSetApplied` | gain-set id (low 32 bits) | k1, k2, t1, t2 |
//! | `GainSetRefused` | gain-set id (low 32 bits) | field, reason, value, h (see [`Event::GainSetRefused`]) |
//! | `Singular` | plant | ψ, 0, 0, 0 |
//! | `Diverged` | the role | plant: ψ, 0, 0, 0; controller: 0 |
//! | `TorqueTimeout` | plant | state seq, timeout (ms), 0, 0 |
//! | `Fault` | supervisor | at_s, 0, 0, 0 |
//! | `FaultDetected` | supervisor | at_s, detected_after_ms, 0, 0 |
//! | `FaultRecovered` | supervisor | at_s, detected_after_ms, recovered_after_ms, 0 |
//! | `SamplesRejected` | the role that refused | reason ([`Rejection`] code), count so far, 0, 0 |

use crate::role::Role;
use contract::codes::{variant_array, UnknownDiscriminant};
use contract::gains::{GainField, GainRefusal, GainSet, RefusalReason};
use contract::rejection::Rejection;
use iceoryx2::prelude::ZeroCopySend;
use strum::{EnumCount, VariantArray};

/// What an [`EventSample`] reports; the discriminant is its `kind` on the wire.
#[repr(u32)]
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    num_enum::TryFromPrimitive,
    num_enum::IntoPrimitive,
    strum::VariantArray,
    strum::EnumCount,
)]
pub enum EventKind {
    /// The plant created all its ports (handshake).
    PlantReady = 1,
    /// The controller created all its ports (handshake).
    ControllerReady = 2,
    /// The supervisor created all its ports (handshake).
    SupervisorReady = 3,
    /// The plant or the controller runs with `--rt`; `text` is what the OS granted.
    Started = 10,
    /// A process's loop ended: the last event it sends, with what its loop did.
    Stopped = 11,
    /// A process's loop ended: what it asked of the memory system (sent just before `Stopped`).
    LoopMemory = 12,
    /// The plant applies its safe torque (torque samples stopped).
    FailSafeEntered = 20,
    /// Torque samples are back; the plant leaves fail-safe.
    FailSafeExited = 21,
    /// The controller applied a gain set handed over to it.
    GainSetApplied = 30,
    /// The controller refused a gain set and kept its gains.
    GainSetRefused = 31,
    /// The run ended at the model's singularity.
    Singular = 40,
    /// The state diverged (the plant: the run ends) or the law produced a non-finite torque.
    Diverged = 41,
    /// Lockstep: the torque for a state did not come in time; the plant gives up.
    TorqueTimeout = 42,
    // 50 was `DeadlineMiss`, which no process ever sent (missed cycles travel in every
    // `StateSample::missed_cycles`). Reserved, so an old recording's 50 stays "unknown 50".
    /// A fault was injected, or any other fault (`text` names it).
    Fault = 60,
    /// An injected fault's effect was seen.
    FaultDetected = 61,
    /// The stack recovered from a fault.
    FaultRecovered = 62,
    /// A process refused (or clamped) input samples: the first of a reason, then at most one a
    /// second, and the tally when its loop stops.
    SamplesRejected = 70,
}

impl EventKind {
    /// Every kind, in discriminant order.
    pub const ALL: [EventKind; EventKind::COUNT] = variant_array(EventKind::VARIANTS);

    /// The ready event `role` publishes once all its ports exist.
    pub const fn ready_of(role: Role) -> EventKind {
        match role {
            Role::Plant => EventKind::PlantReady,
            Role::Controller => EventKind::ControllerReady,
            Role::Supervisor => EventKind::SupervisorReady,
        }
    }
}

/// What a process's real-time loop did, sent with its [`Event::Stopped`]: `allocations` counts
/// the calls into the system allocator (0 once the block pool serves what iceoryx2 0.10
/// allocates per sample sent; [`Event::LoopMemory`] has the pool's hits).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopReport {
    Plant {
        allocations: u64,
        samples_sent: u64,
        missed_cycles: u64,
        failsafe_cycles: u64,
    },
    Controller {
        allocations: u64,
        samples_sent: u64,
        states_answered: u64,
        /// States it never answered: the sequence gaps between the states it answered, and up
        /// to the final one. A loop that woke late answers the newest queued state only.
        states_unanswered: u64,
    },
}

impl LoopReport {
    /// The process whose loop this is.
    pub const fn role(&self) -> Role {
        match self {
            LoopReport::Plant { .. } => Role::Plant,
            LoopReport::Controller { .. } => Role::Controller,
        }
    }

    /// System-allocator calls inside the loop.
    pub const fn allocations(&self) -> u64 {
        match *self {
            LoopReport::Plant { allocations, .. } | LoopReport::Controller { allocations, .. } => {
                allocations
            }
        }
    }

    /// Samples the loop sent (iceoryx2 0.10 allocates for each).
    pub const fn samples_sent(&self) -> u64 {
        match *self {
            LoopReport::Plant { samples_sent, .. }
            | LoopReport::Controller { samples_sent, .. } => samples_sent,
        }
    }
}

/// What a real-time loop asked of the memory system between its start and its end: the proof
/// that it ran in bounded time (0 system-allocator calls; 0 page faults once mlockall'd).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LoopMemory {
    /// Calls into the system allocator (alloc, alloc_zeroed, realloc), process-wide.
    pub system_allocations: u64,
    /// Small blocks served by the pre-allocated pool instead (what iceoryx2 0.10 allocates per
    /// sample).
    pub pool_hits: u64,
    /// Page faults of the loop's thread (getrusage RUSAGE_THREAD deltas).
    pub minor_faults: u64,
    pub major_faults: u64,
}

impl std::fmt::Display for LoopMemory {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} system-allocator calls, {} pool hits, page faults {} minor {} major",
            self.system_allocations, self.pool_hits, self.minor_faults, self.major_faults
        )
    }
}

/// What an [`EventSample`] means. Its time (`t_s`) and message (`text`) are the sample's own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// `role` created all its ports (start-up handshake).
    Ready { role: Role },
    /// `role` runs with `--rt`; the text says what the OS granted.
    Started { role: Role },
    /// A loop ended; the report names the process (the supervisor files it by that role).
    Stopped { report: LoopReport },
    /// `role`'s loop ended; what it asked of the memory system (sent just before its `Stopped`).
    LoopMemory { role: Role, memory: LoopMemory },
    /// The plant applies its safe torque; the text says after how many cycles.
    FailSafeEntered,
    /// The plant has fresh torque again; the text says for which state.
    FailSafeExited,
    /// The controller applied handed-over gain set `id` (ids travel as their low 32 bits).
    GainSetApplied { id: u64, gains: GainSet },
    /// The controller refused gain set `id`. On the wire `values` = [field (its
    /// [`GainField`] discriminant), reason (0 not finite, 1 not positive, 2 below h/2), value,
    /// h (s) for below h/2, else 0]. A non-finite value travels as 0 for NaN and ±1 for ±inf,
    /// because recordings are JSON, which has neither.
    GainSetRefused { id: u64, refusal: GainRefusal },
    /// The run ended at the model's singularity, at steering angle `psi`.
    Singular { psi: f64 },
    /// The plant: the state diverged and the run ends, at `psi`. The controller: its law
    /// produced a non-finite torque, which it does not send (`psi` = 0: it judges the torque).
    Diverged { role: Role, psi: f64 },
    /// Lockstep: no torque for state `state_seq` within `timeout_ms`; the plant gives up.
    TorqueTimeout { state_seq: u64, timeout_ms: u64 },
    /// The supervisor injected a fault planned at `at_s`, or saw another fault (`at_s` = 0;
    /// the text says which).
    Fault { at_s: f64 },
    /// The effect of the fault at `at_s` was seen `detected_after_ms` after it.
    FaultDetected { at_s: f64, detected_after_ms: f64 },
    /// The stack recovered from the fault at `at_s`.
    FaultRecovered {
        at_s: f64,
        detected_after_ms: f64,
        recovered_after_ms: f64,
    },
    /// `role` has refused (or clamped) `count` input samples for `reason` so far.
    SamplesRejected {
        role: Role,
        reason: Rejection,
        count: u64,
    },
}

/// An event's kind-specific numbers as the wire carries them, for serialisers of the raw
/// layout (the MCAP recorder) and for tests of readers that must survive unknown kinds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RawEvent {
    /// An [`EventKind`] discriminant, or an unknown number from a newer peer.
    pub kind: u32,
    pub code: i32,
    pub values: [f64; 4],
}

/// The wire codes of [`RefusalReason`], whose variants carry data and so no discriminant of
/// their own; the enum has its name so an unknown code reads as "not a valid RefusalReason".
mod refusal_code {
    #[repr(u32)]
    #[derive(
        Debug, Clone, Copy, PartialEq, Eq, num_enum::TryFromPrimitive, num_enum::IntoPrimitive,
    )]
    pub enum RefusalReason {
        NotFinite = 0,
        NotPositive = 1,
        BelowHalfPeriod = 2,
    }
}
use refusal_code::RefusalReason as RefusalCode;

impl Event {
    pub const fn kind(&self) -> EventKind {
        match self {
            Event::Ready { role } => EventKind::ready_of(*role),
            Event::Started { .. } => EventKind::Started,
            Event::Stopped { .. } => EventKind::Stopped,
            Event::LoopMemory { .. } => EventKind::LoopMemory,
            Event::FailSafeEntered => EventKind::FailSafeEntered,
            Event::FailSafeExited => EventKind::FailSafeExited,
            Event::GainSetApplied { .. } => EventKind::GainSetApplied,
            Event::GainSetRefused { .. } => EventKind::GainSetRefused,
            Event::Singular { .. } => EventKind::Singular,
            Event::Diverged { .. } => EventKind::Diverged,
            Event::TorqueTimeout { .. } => EventKind::TorqueTimeout,
            Event::Fault { .. } => EventKind::Fault,
            Event::FaultDetected { .. } => EventKind::FaultDetected,
            Event::FaultRecovered { .. } => EventKind::FaultRecovered,
            Event::SamplesRejected { .. } => EventKind::SamplesRejected,
        }
    }

    /// The controller's answer to the handover of gain set `id`, if this event is it: the set
    /// it applied, or why it refused it. (Ids travel as their low 32 bits.)
    pub fn answer_to(&self, id: u64) -> Option<Result<GainSet, GainRefusal>> {
        let id = id as u32 as u64;
        match *self {
            Event::GainSetApplied {
                id: answered,
                gains,
            } if answered == id => Some(Ok(gains)),
            Event::GainSetRefused {
                id: answered,
                refusal,
            } if answered == id => Some(Err(refusal)),
            _ => None,
        }
    }

    /// The wire's `code` and `values` of this event (the table in the module docs).
    pub fn to_raw(&self) -> RawEvent {
        let role = |r: Role| r as i32;
        // The id's low 32 bits, as the wire has always carried it.
        let id_code = |id: u64| id as u32 as i32;
        let (code, values) = match *self {
            Event::Ready { role: r } | Event::Started { role: r } => (role(r), [0.0; 4]),
            Event::Stopped {
                report:
                    LoopReport::Plant {
                        allocations,
                        samples_sent,
                        missed_cycles,
                        failsafe_cycles,
                    },
            } => (
                role(Role::Plant),
                [
                    allocations as f64,
                    samples_sent as f64,
                    missed_cycles as f64,
                    failsafe_cycles as f64,
                ],
            ),
            Event::Stopped {
                report:
                    LoopReport::Controller {
                        allocations,
                        samples_sent,
                        states_answered,
                        states_unanswered,
                    },
            } => (
                role(Role::Controller),
                [
                    allocations as f64,
                    samples_sent as f64,
                    states_answered as f64,
                    states_unanswered as f64,
                ],
            ),
            Event::LoopMemory { role: r, memory } => (
                role(r),
                [
                    memory.system_allocations as f64,
                    memory.pool_hits as f64,
                    memory.minor_faults as f64,
                    memory.major_faults as f64,
                ],
            ),
            Event::FailSafeEntered | Event::FailSafeExited => (role(Role::Plant), [0.0; 4]),
            Event::GainSetApplied { id, gains } => (id_code(id), gains.to_array()),
            Event::GainSetRefused { id, refusal } => (id_code(id), refusal_values(&refusal)),
            Event::Singular { psi } => (role(Role::Plant), [psi, 0.0, 0.0, 0.0]),
            Event::Diverged { role: r, psi } => (role(r), [psi, 0.0, 0.0, 0.0]),
            Event::TorqueTimeout {
                state_seq,
                timeout_ms,
            } => (
                role(Role::Plant),
                [state_seq as f64, timeout_ms as f64, 0.0, 0.0],
            ),
            Event::Fault { at_s } => (role(Role::Supervisor), [at_s, 0.0, 0.0, 0.0]),
            Event::FaultDetected {
                at_s,
                detected_after_ms,
            } => (role(Role::Supervisor), [at_s, detected_after_ms, 0.0, 0.0]),
            Event::FaultRecovered {
                at_s,
                detected_after_ms,
                recovered_after_ms,
            } => (
                role(Role::Supervisor),
                [at_s, detected_after_ms, recovered_after_ms, 0.0],
            ),
            Event::SamplesRejected {
                role: r,
                reason,
                count,
            } => (role(r), [u32::from(reason) as f64, count as f64, 0.0, 0.0]),
        };
        RawEvent {
            kind: self.kind().into(),
            code,
            values,
        }
    }

    /// Decodes the wire's numbers; an unknown kind, role or refusal code is an error.
    pub fn from_raw(raw: &RawEvent) -> Result<Event, UnknownDiscriminant> {
        let v = raw.values;
        let role = || -> Result<Role, UnknownDiscriminant> {
            let code = u32::try_from(raw.code).map_err(|_| UnknownDiscriminant {
                type_name: "Role",
                value: raw.code as u32,
            })?;
            Ok(Role::try_from(code)?)
        };
        let id = raw.code as u32 as u64;
        Ok(match EventKind::try_from(raw.kind)? {
            EventKind::PlantReady => Event::Ready { role: Role::Plant },
            EventKind::ControllerReady => Event::Ready {
                role: Role::Controller,
            },
            EventKind::SupervisorReady => Event::Ready {
                role: Role::Supervisor,
            },
            EventKind::Started => Event::Started { role: role()? },
            EventKind::Stopped => Event::Stopped {
                report: match role()? {
                    Role::Plant => LoopReport::Plant {
                        allocations: v[0] as u64,
                        samples_sent: v[1] as u64,
                        missed_cycles: v[2] as u64,
                        failsafe_cycles: v[3] as u64,
                    },
                    Role::Controller => LoopReport::Controller {
                        allocations: v[0] as u64,
                        samples_sent: v[1] as u64,
                        states_answered: v[2] as u64,
                        states_unanswered: v[3] as u64,
                    },
                    Role::Supervisor => {
                        return Err(UnknownDiscriminant {
                            type_name: "Role of a loop",
                            value: Role::Supervisor as u32,
                        })
                    }
                },
            },
            EventKind::LoopMemory => Event::LoopMemory {
                role: role()?,
                memory: LoopMemory {
                    system_allocations: v[0] as u64,
                    pool_hits: v[1] as u64,
                    minor_faults: v[2] as u64,
                    major_faults: v[3] as u64,
                },
            },
            EventKind::FailSafeEntered => Event::FailSafeEntered,
            EventKind::FailSafeExited => Event::FailSafeExited,
            EventKind::GainSetApplied => Event::GainSetApplied {
                id,
                gains: GainSet::from_array(v),
            },
            EventKind::GainSetRefused => Event::GainSetRefused {
                id,
                refusal: refusal_from(v)?,
            },
            EventKind::Singular => Event::Singular { psi: v[0] },
            EventKind::Diverged => Event::Diverged {
                role: role()?,
                psi: v[0],
            },
            EventKind::TorqueTimeout => Event::TorqueTimeout {
                state_seq: v[0] as u64,
                timeout_ms: v[1] as u64,
            },
            EventKind::Fault => Event::Fault { at_s: v[0] },
            EventKind::FaultDetected => Event::FaultDetected {
                at_s: v[0],
                detected_after_ms: v[1],
            },
            EventKind::FaultRecovered => Event::FaultRecovered {
                at_s: v[0],
                detected_after_ms: v[1],
                recovered_after_ms: v[2],
            },
            EventKind::SamplesRejected => Event::SamplesRejected {
                role: role()?,
                reason: Rejection::try_from(v[0] as u32)?,
                count: v[1] as u64,
            },
        })
    }
}

/// [`Event::GainSetRefused`]'s `values`, all finite.
fn refusal_values(refusal: &GainRefusal) -> [f64; 4] {
    let field = u32::from(refusal.field) as f64;
    let value = refusal.value;
    let finite = if value.is_finite() {
        value
    } else if value.is_nan() {
        0.0
    } else {
        value.signum()
    };
    let (reason, h_s) = match refusal.reason {
        RefusalReason::NotFinite => (RefusalCode::NotFinite, 0.0),
        RefusalReason::NotPositive => (RefusalCode::NotPositive, 0.0),
        RefusalReason::BelowHalfPeriod { h_s } => (RefusalCode::BelowHalfPeriod, h_s),
    };
    [field, u32::from(reason) as f64, finite, h_s]
}

/// The code a `values` slot carries: a whole number that fits a u32, else the slot's value
/// cut to one, which names no variant.
fn code<E>(slot: f64) -> Result<E, UnknownDiscriminant>
where
    E: num_enum::TryFromPrimitive<Primitive = u32, Error = num_enum::TryFromPrimitiveError<E>>,
{
    let code = slot as u32;
    if code as f64 != slot {
        return Err(UnknownDiscriminant {
            type_name: E::NAME,
            value: code,
        });
    }
    Ok(E::try_from_primitive(code)?)
}

fn refusal_from(v: [f64; 4]) -> Result<GainRefusal, UnknownDiscriminant> {
    let field: GainField = code(v[0])?;
    let (reason, value) = match code(v[1])? {
        RefusalCode::NotFinite if v[2] == 0.0 => (RefusalReason::NotFinite, f64::NAN),
        RefusalCode::NotFinite => (RefusalReason::NotFinite, v[2].signum() * f64::INFINITY),
        RefusalCode::NotPositive => (RefusalReason::NotPositive, v[2]),
        RefusalCode::BelowHalfPeriod => (RefusalReason::BelowHalfPeriod { h_s: v[3] }, v[2]),
    };
    Ok(GainRefusal {
        field,
        value,
        reason,
    })
}

/// Capacity of an event's text in bytes.
pub const EVENT_TEXT_LEN: usize = 96;

/// A lifecycle, fault or refusal event, published on `events` by any process.
///
/// The layout is a contract with every reader, in any language ([`crate::layout`], which
/// docs/WIRE.md quotes). Build one from an [`Event`] ([`EventSample::new`],
/// [`EventSample::with_args`]) and read it with [`EventSample::event`].
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("clmr::wire::EventSample::v1")]
pub struct EventSample {
    /// Per-publisher sequence number.
    pub seq: u64,
    /// An [`EventKind`] discriminant (raw, so an unknown kind from a newer peer still arrives).
    pub(crate) kind: u32,
    /// Kind-specific code (see [`Event::to_raw`]).
    pub(crate) code: i32,
    /// Simulated time of the event (s), 0 before the run starts.
    pub t_s: f64,
    /// CLOCK_MONOTONIC ns just before sending.
    pub publish_ns: u64,
    /// Kind-specific numbers (see [`Event::to_raw`]).
    pub(crate) values: [f64; 4],
    /// UTF-8 message, NUL-padded; see [`EventSample::text`] / [`EventSample::set_text`].
    pub(crate) text: [u8; EVENT_TEXT_LEN],
}

impl Default for EventSample {
    fn default() -> Self {
        Self {
            seq: 0,
            kind: 0,
            code: 0,
            t_s: 0.0,
            publish_ns: 0,
            values: [0.0; 4],
            text: [0; EVENT_TEXT_LEN],
        }
    }
}

impl EventSample {
    /// `event` at simulated time `t_s` with `text` (truncated to fit); stamps and `seq` are set
    /// by the sender.
    pub fn new(event: Event, t_s: f64, text: &str) -> Self {
        Self::from_raw(event.to_raw(), t_s, text)
    }

    /// `event` with its text formatted straight into the fixed buffer: no allocation, so a
    /// real-time loop may report what happened (truncated to [`EVENT_TEXT_LEN`] bytes).
    pub fn with_args(event: Event, t_s: f64, args: std::fmt::Arguments<'_>) -> Self {
        struct Fixed<'a> {
            buf: &'a mut [u8; EVENT_TEXT_LEN],
            len: usize,
        }
        impl std::fmt::Write for Fixed<'_> {
            fn write_str(&mut self, s: &str) -> std::fmt::Result {
                let room = EVENT_TEXT_LEN - self.len;
                let mut end = s.len().min(room);
                while !s.is_char_boundary(end) {
                    end -= 1;
                }
                self.buf[self.len..self.len + end].copy_from_slice(&s.as_bytes()[..end]);
                self.len += end;
                Ok(())
            }
        }
        let mut e = Self::from_raw(event.to_raw(), t_s, "");
        let mut w = Fixed {
            buf: &mut e.text,
            len: 0,
        };
        let _ = std::fmt::Write::write_fmt(&mut w, args);
        e
    }

    /// A sample with these raw numbers, of any kind, known or not: for replaying a recording
    /// or testing a reader. Senders use [`EventSample::new`].
    pub fn from_raw(raw: RawEvent, t_s: f64, text: &str) -> Self {
        let mut e = Self {
            kind: raw.kind,
            code: raw.code,
            t_s,
            values: raw.values,
            ..Self::default()
        };
        e.set_text(text);
        e
    }

    /// The ready event of `role`.
    pub fn ready(role: Role) -> Self {
        Self::new(
            Event::Ready { role },
            0.0,
            &format!("{role} ready (pid {})", std::process::id()),
        )
    }

    /// What this sample means; an unknown kind (a newer peer, or `DeadlineMiss` = 50 of an old
    /// recording) or an invalid code is an error a reader must survive.
    pub fn event(&self) -> Result<Event, UnknownDiscriminant> {
        Event::from_raw(&self.raw())
    }

    /// The kind as an enum, or the raw value if unknown.
    pub fn kind(&self) -> Result<EventKind, UnknownDiscriminant> {
        Ok(EventKind::try_from(self.kind)?)
    }

    /// The raw `kind`, `code` and `values`, for serialisers of the wire layout (the recorder).
    pub fn raw(&self) -> RawEvent {
        RawEvent {
            kind: self.kind,
            code: self.code,
            values: self.values,
        }
    }

    /// Stores `s` as UTF-8, truncated to [`EVENT_TEXT_LEN`] bytes on a char boundary (so the
    /// stored bytes are always valid UTF-8), and zero-fills the rest. Returns true if truncated.
    pub fn set_text(&mut self, s: &str) -> bool {
        let mut end = s.len().min(EVENT_TEXT_LEN);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        self.text = [0; EVENT_TEXT_LEN];
        self.text[..end].copy_from_slice(&s.as_bytes()[..end]);
        end < s.len()
    }

    /// The message up to the first NUL. Bytes from a foreign writer that are not valid UTF-8
    /// are cut at the first invalid byte rather than failing, so a reader always gets text.
    pub fn text(&self) -> &str {
        let len = self
            .text
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(EVENT_TEXT_LEN);
        let bytes = &self.text[..len];
        match std::str::from_utf8(bytes) {
            Ok(s) => s,
            // The prefix up to `valid_up_to` is valid UTF-8 by definition.
            Err(e) => std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use contract::gains::RefusedGainSet;
    use std::mem::offset_of;

    /// One event of every kind, with numbers unlike any other's.
    fn one_of_each() -> Vec<Event> {
        let report = LoopReport::Plant {
            allocations: 2017,
            samples_sent: 2003,
            missed_cycles: 4,
            failsafe_cycles: 17,
        };
        let refusal = GainRefusal {
            field: GainField::T1,
            value: 0.0002,
            reason: RefusalReason::BelowHalfPeriod { h_s: 0.001 },
        };
        let mut events = vec![
            Event::Ready { role: Role::Plant },
            Event::Ready {
                role: Role::Controller,
            },
            Event::Ready {
                role: Role::Supervisor,
            },
            Event::Started { role: Role::Plant },
            Event::Started {
                role: Role::Controller,
            },
            Event::Stopped { report },
            Event::Stopped {
                report: LoopReport::Controller {
                    allocations: 3001,
                    samples_sent: 2999,
                    states_answered: 2998,
                    states_unanswered: 2,
                },
            },
            Event::LoopMemory {
                role: Role::Controller,
                memory: LoopMemory {
                    system_allocations: 1,
                    pool_hits: 2999,
                    minor_faults: 5,
                    major_faults: 2,
                },
            },
            Event::FailSafeEntered,
            Event::FailSafeExited,
            Event::GainSetApplied {
                id: 7,
                gains: GainSet::new(455.0, 497.0, 0.004, 0.003),
            },
            Event::Singular { psi: 1.4 },
            Event::Diverged {
                role: Role::Plant,
                psi: -0.3,
            },
            Event::Diverged {
                role: Role::Controller,
                psi: 0.0,
            },
            Event::TorqueTimeout {
                state_seq: 1234,
                timeout_ms: 5000,
            },
            Event::Fault { at_s: 1.5 },
            Event::FaultDetected {
                at_s: 1.5,
                detected_after_ms: 12.5,
            },
            Event::FaultRecovered {
                at_s: 1.5,
                detected_after_ms: 12.5,
                recovered_after_ms: 40.25,
            },
            Event::SamplesRejected {
                role: Role::Plant,
                reason: Rejection::RepeatedSeq,
                count: 1987,
            },
        ];
        for (field, value, reason) in [
            (GainField::K1, -1.0, RefusalReason::NotPositive),
            (GainField::K2, 0.0, RefusalReason::NotPositive),
            (GainField::T2, f64::INFINITY, RefusalReason::NotFinite),
            (GainField::T2, f64::NEG_INFINITY, RefusalReason::NotFinite),
            (GainField::T1, 0.0002, refusal.reason),
            (GainField::K2, 0.0001, refusal.reason),
        ] {
            events.push(Event::GainSetRefused {
                id: 3,
                refusal: GainRefusal {
                    field,
                    value,
                    reason,
                },
            });
        }
        events
    }

    #[test]
    fn every_event_round_trips_through_the_wire() {
        let events = one_of_each();
        let kinds: std::collections::HashSet<EventKind> = events.iter().map(Event::kind).collect();
        assert_eq!(kinds.len(), EventKind::ALL.len(), "one of every kind");
        for (i, event) in events.into_iter().enumerate() {
            let t_s = 0.25 * i as f64;
            let sample = EventSample::new(event, t_s, "text");
            assert_eq!(sample.event(), Ok(event));
            assert_eq!(sample.kind(), Ok(event.kind()));
            assert_eq!((sample.t_s, sample.text()), (t_s, "text"));
            let formatted = EventSample::with_args(event, t_s, format_args!("text"));
            assert_eq!(formatted, sample);
            // Recordings are JSON: an infinite gain refused puts no infinity on the wire.
            assert!(sample.values.iter().all(|v| v.is_finite()), "{event:?}");
        }
    }

    #[test]
    fn a_nan_refusal_round_trips_as_nan() {
        let refusal = GainRefusal {
            field: GainField::K2,
            value: f64::NAN,
            reason: RefusalReason::NotFinite,
        };
        let sample = EventSample::new(Event::GainSetRefused { id: 1, refusal }, 0.0, "");
        assert!(sample.values.iter().all(|v| v.is_finite()));
        let Ok(Event::GainSetRefused {
            id: 1,
            refusal: back,
        }) = sample.event()
        else {
            panic!("{:?}", sample.event());
        };
        assert!(back.value.is_nan());
        assert_eq!((back.field, back.reason), (refusal.field, refusal.reason));
    }

    /// The 96-byte text cuts the reason short; the numbers carry it whole.
    #[test]
    fn a_refusal_reaches_the_reader_whole() {
        let refusal = GainRefusal {
            field: GainField::T1,
            value: 0.0002,
            reason: RefusalReason::BelowHalfPeriod { h_s: 0.001 },
        };
        let message = RefusedGainSet { id: 1, refusal };
        let sample = EventSample::with_args(
            Event::GainSetRefused { id: 1, refusal },
            0.5,
            format_args!("{message}"),
        );
        assert_eq!(sample.text().len(), EVENT_TEXT_LEN, "the text is cut");
        let Ok(Event::GainSetRefused { id, refusal }) = sample.event() else {
            panic!("{:?}", sample.event());
        };
        assert_eq!(
            RefusedGainSet { id, refusal }.to_string(),
            "gain set 1 refused: t1: is 0.0002, below h/2 = 0.0005 s: law `sc` sampled at h = \
             0.001 s is unstable there (it acts like explicit Euler with step h/T1); use --law \
             sc-discrete, which is stable for every value > 0"
        );
    }

    /// Today's numbers in today's slots: a recording made before the typed events decodes the
    /// same, and one made after reads the same.
    #[test]
    fn slots_are_those_the_senders_always_filled() {
        let raw = |event: Event| {
            let r = event.to_raw();
            (r.kind, r.code, r.values)
        };
        assert_eq!(
            raw(Event::Ready {
                role: Role::Controller
            }),
            (2, 1, [0.0; 4])
        );
        assert_eq!(raw(Event::Started { role: Role::Plant }), (10, 0, [0.0; 4]));
        assert_eq!(
            raw(Event::Stopped {
                report: LoopReport::Controller {
                    allocations: 5,
                    samples_sent: 4,
                    states_answered: 3,
                    states_unanswered: 7,
                }
            }),
            (11, 1, [5.0, 4.0, 3.0, 7.0])
        );
        assert_eq!(
            raw(Event::LoopMemory {
                role: Role::Plant,
                memory: LoopMemory {
                    system_allocations: 0,
                    pool_hits: 2003,
                    minor_faults: 7,
                    major_faults: 1
                }
            }),
            (12, 0, [0.0, 2003.0, 7.0, 1.0])
        );
        assert_eq!(raw(Event::FailSafeEntered), (20, 0, [0.0; 4]));
        assert_eq!(
            raw(Event::GainSetApplied {
                id: 9,
                gains: GainSet::new(1.0, 2.0, 3.0, 4.0)
            }),
            (30, 9, [1.0, 2.0, 3.0, 4.0])
        );
        assert_eq!(
            raw(Event::Diverged {
                role: Role::Controller,
                psi: 0.0
            }),
            (41, 1, [0.0; 4])
        );
        assert_eq!(
            raw(Event::FaultRecovered {
                at_s: 1.0,
                detected_after_ms: 2.0,
                recovered_after_ms: 3.0
            }),
            (62, 2, [1.0, 2.0, 3.0, 0.0])
        );
        assert_eq!(
            raw(Event::SamplesRejected {
                role: Role::Controller,
                reason: Rejection::Foreign,
                count: 12
            }),
            (70, 1, [0.0, 12.0, 0.0, 0.0])
        );
        // The id keeps the low 32 bits it always had on the wire.
        let far = Event::GainSetApplied {
            id: (1 << 32) + 5,
            gains: GainSet::default(),
        };
        assert_eq!(far.to_raw().code, 5);
    }

    #[test]
    fn unknown_kinds_and_codes_are_errors_not_panics() {
        let raw = |kind: u32, code: i32| {
            EventSample::from_raw(
                RawEvent {
                    kind,
                    code,
                    values: [0.0; 4],
                },
                0.0,
                "",
            )
            .event()
        };
        for kind in [0, 50, 999] {
            assert_eq!(
                raw(kind, 0),
                Err(UnknownDiscriminant {
                    type_name: "EventKind",
                    value: kind
                })
            );
        }
        assert!(raw(EventKind::Started as u32, 7).is_err());
        assert!(raw(EventKind::Diverged as u32, -1).is_err());
        assert!(raw(EventKind::Stopped as u32, Role::Supervisor as i32).is_err());
        let refused = |values| {
            EventSample::from_raw(
                RawEvent {
                    kind: EventKind::GainSetRefused as u32,
                    code: 1,
                    values,
                },
                0.0,
                "",
            )
            .event()
        };
        let unknown = |type_name, value| Err(UnknownDiscriminant { type_name, value });
        assert_eq!(
            refused([4.0, 0.0, 0.0, 0.0]),
            unknown("GainField", 4),
            "no fifth gain"
        );
        assert_eq!(
            refused([1.5, 0.0, 0.0, 0.0]),
            unknown("GainField", 1),
            "a whole code"
        );
        assert_eq!(refused([0.0, 3.0, 0.0, 0.0]), unknown("RefusalReason", 3));
        assert_eq!(raw(EventKind::Diverged as u32, 7), unknown("Role", 7));
        assert_eq!(
            raw(EventKind::Started as u32, -1),
            unknown("Role", u32::MAX)
        );
    }

    #[test]
    fn event_kind_round_trips() {
        for k in EventKind::ALL {
            assert_eq!(EventKind::try_from(k as u32), Ok(k));
        }
        assert!(EventKind::try_from(0).is_err());
        assert!(EventKind::try_from(999).is_err());
        for r in Role::ALL {
            assert_eq!(EventSample::ready(r).event(), Ok(Event::Ready { role: r }));
            assert_eq!(EventSample::ready(r).kind(), Ok(EventKind::ready_of(r)));
            assert_eq!(Role::try_from(r as u32), Ok(r));
            assert_eq!(r.as_str().parse::<Role>(), Ok(r));
        }
    }

    /// Every field where a reader in another language expects it.
    #[test]
    fn every_field_keeps_its_offset() {
        assert_eq!(
            [
                offset_of!(EventSample, seq),
                offset_of!(EventSample, kind),
                offset_of!(EventSample, code),
                offset_of!(EventSample, t_s),
                offset_of!(EventSample, publish_ns),
                offset_of!(EventSample, values),
                offset_of!(EventSample, text),
            ],
            [0, 8, 12, 16, 24, 32, 64]
        );
        assert_eq!(std::mem::size_of::<EventSample>(), 160);
    }

    #[test]
    fn formatted_text_fits_without_allocating() {
        let e = EventSample::with_args(
            Event::FailSafeEntered,
            1.5,
            format_args!("no torque for {} cycles", 3),
        );
        assert_eq!(e.text(), "no torque for 3 cycles");
        let long = EventSample::with_args(
            Event::Fault { at_s: 0.0 },
            0.0,
            format_args!("{}", "é".repeat(100)),
        );
        assert_eq!(long.text().len(), EVENT_TEXT_LEN);
    }

    #[test]
    fn text_truncates_on_char_boundary() {
        let mut e = EventSample::default();
        assert!(!e.set_text("hello"));
        assert_eq!(e.text(), "hello");

        // 95 ASCII bytes + a 2-byte char: the char does not fit and must be dropped whole.
        let s = format!("{}é", "a".repeat(95));
        assert!(e.set_text(&s));
        assert_eq!(e.text(), "a".repeat(95));

        // Exactly full: no NUL terminator needed.
        let s = "b".repeat(EVENT_TEXT_LEN);
        assert!(!e.set_text(&s));
        assert_eq!(e.text(), s);

        // A shorter text after a longer one leaves no residue.
        e.set_text("x");
        assert_eq!(e.text(), "x");

        // Invalid bytes from a foreign writer are cut, not an error.
        e.text = [0; EVENT_TEXT_LEN];
        e.text[..4].copy_from_slice(&[b'o', b'k', 0xff, b'z']);
        assert_eq!(e.text(), "ok");
    }
}
