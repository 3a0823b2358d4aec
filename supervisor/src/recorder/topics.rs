//! The recorded topics: what can be recorded ([`Record`]), one message type per topic built from
//! its wire sample, and the topic table whose JSON Schemas are derived from those same types, so
//! the schema in `run.mcap` is by construction what its messages hold. Each message field is
//! declared once, with the expression that fills it from the sample (`topic_message!`), and a
//! test sets every element of every wire field in turn to prove each reaches the recording.
//!
//! Arrays of the wire structs are flattened (`/state.v`, `/torque.tau1`) so that plot paths
//! address every value directly; nanosecond durations become microseconds (`*_us`); enum
//! discriminants appear both raw and as their variant's name.

use std::borrow::Cow;

use contract::faults::FaultTransition;
use contract::report::FaultRecord;
use schemars::generate::SchemaSettings;
use schemars::{JsonSchema, Schema};
use serde::Serialize;
use wire::{EventKind, EventSample, GainSample, GainSource, StateSample, TorqueSample};

use super::fields::{FiniteOrNull, NullCount, VariantName};

/// One thing to record. All payloads are `Copy` and heap-free, so a record moves through the
/// queue without allocating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Record {
    /// A plant state (`/state`).
    State(StateSample),
    /// A controller torque (`/torque`).
    Torque(TorqueSample),
    /// A gain-set handover (`/gains`).
    Gains(GainSample),
    /// A lifecycle, fault or refusal event (`/events`).
    Event(EventSample),
    /// A periodic summary of the supervisor's timing measurements (`/timing`).
    Timing(TimingRecord),
    /// A fault's transition: injected, detected or recovered (`/faults`).
    Fault(FaultNote),
}

impl Record {
    /// Index of this record's topic in [`TOPICS`].
    pub const fn topic_index(&self) -> usize {
        match self {
            Record::State(_) => 0,
            Record::Torque(_) => 1,
            Record::Gains(_) => 2,
            Record::Event(_) => 3,
            Record::Timing(_) => 4,
            Record::Fault(_) => FAULTS_TOPIC,
        }
    }

    /// The sequence number of its message (a gain set's id is its sequence number).
    pub const fn seq(&self) -> u64 {
        match self {
            Record::State(s) => s.seq,
            Record::Torque(t) => t.seq,
            Record::Gains(g) => g.id,
            Record::Event(e) => e.seq,
            Record::Timing(t) => t.seq,
            Record::Fault(f) => f.seq,
        }
    }

    /// Its `CLOCK_MONOTONIC` publish stamp; 0 for timing and fault records, which have none.
    pub const fn publish_ns(&self) -> u64 {
        match self {
            Record::State(s) => s.publish_ns,
            Record::Torque(t) => t.publish_ns,
            Record::Gains(g) => g.publish_ns,
            Record::Event(e) => e.publish_ns,
            Record::Timing(_) | Record::Fault(_) => 0,
        }
    }
}

/// The supervisor's running timing measurements, recorded on `/timing` so a recording shows
/// how the loop behaved over time, not only the end-of-run report.
#[derive(Serialize, Clone, Copy, Debug, Default, PartialEq)]
pub struct TimingRecord {
    /// Sequence number of this timing record (+1 per record).
    pub seq: u64,
    /// Simulated time (s) of the latest state when the record was made.
    pub t_s: f64,
    /// Median plant wake lateness (µs).
    pub tick_lateness_p50_us: f64,
    /// 99th percentile plant wake lateness (µs).
    pub tick_lateness_p99_us: f64,
    /// Median state→torque latency (µs).
    pub latency_p50_us: f64,
    /// 99th percentile state→torque latency (µs).
    pub latency_p99_us: f64,
    /// Median controller compute time (µs).
    pub compute_p50_us: f64,
    /// Deadline misses so far.
    pub deadline_misses: u64,
    /// Cycles spent in fail-safe so far.
    pub failsafe_cycles: u64,
    /// Samples lost so far (sequence gaps seen by the supervisor).
    pub samples_lost: u64,
}

/// A fault's transition as the supervisor's fault tracking announces it, recorded on `/faults`
/// (the same transition also goes out on `/events`, as an event of the stack).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultNote {
    /// Announcement number, +1 per transition.
    pub seq: u64,
    pub transition: FaultTransition,
    /// The fault's kind (`kill-controller`, `sensor-noise`, ...), NUL-padded: a record crosses
    /// the recorder's queue without a heap.
    kind: [u8; FAULT_KIND_LEN],
    /// Simulated time (s) the fault was planned at (for a fault nobody injected: seen at).
    pub at_s: f64,
    /// Simulated time (s) of this transition.
    pub t_s: f64,
    /// Fault to detection (ms), once detected.
    pub detected_after_ms: Option<f64>,
    /// Fault to recovery (ms), once recovered.
    pub recovered_after_ms: Option<f64>,
}

/// Room for the longest fault kind name (`torque-saturation`, 17 bytes) and then some.
const FAULT_KIND_LEN: usize = 32;

impl FaultNote {
    /// The note of `record`'s `transition` at simulated time `t_s`; a kind longer than the
    /// buffer is cut at a character boundary.
    pub fn new(seq: u64, transition: FaultTransition, record: &FaultRecord, t_s: f64) -> Self {
        let mut kind = [0u8; FAULT_KIND_LEN];
        let mut len = record.kind.len().min(FAULT_KIND_LEN);
        while !record.kind.is_char_boundary(len) {
            len -= 1;
        }
        kind[..len].copy_from_slice(&record.kind.as_bytes()[..len]);
        Self {
            seq,
            transition,
            kind,
            at_s: record.at_s,
            t_s,
            detected_after_ms: record.detected_after_ms,
            recovered_after_ms: record.recovered_after_ms,
        }
    }

    /// The fault's kind.
    pub fn kind(&self) -> &str {
        let len = self
            .kind
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(FAULT_KIND_LEN);
        // Built from a &str cut at a character boundary.
        std::str::from_utf8(&self.kind[..len]).unwrap_or("")
    }
}

/// A message type recorded on a topic of its own; its JSON Schema is that topic's schema.
pub trait TopicMessage: Serialize + JsonSchema {
    /// The MCAP topic.
    const TOPIC: &'static str;
}

/// Declares a topic's message, named `$schema` in the recording, each field once: its doc (the
/// schema's description), its type and the expression that fills it from the recorded value
/// `$from`, counting non-finite floats in `$nulls`; so the struct, its schema and its
/// constructor cannot disagree. Every field is required and no other allowed.
macro_rules! topic_message {
    (
        $(#[doc = $doc:literal])*
        $name:ident$(<$lt:lifetime>)? as $schema:tt on $topic:literal,
        new($from:ident: &$src:ty, $nulls:ident) {
            $($(#[$field_attr:meta])* $field:ident: $ty:ty = $value:expr,)*
        }
    ) => {
        $(#[doc = $doc])*
        #[derive(Serialize, JsonSchema, Clone, Copy, Debug, PartialEq)]
        #[schemars(rename = $schema, deny_unknown_fields)]
        pub struct $name$(<$lt>)? {
            $($(#[$field_attr])* pub $field: $ty,)*
        }

        impl$(<$lt>)? $name$(<$lt>)? {
            /// The message of the recorded value, its non-finite floats counted in `nulls`.
            pub fn new($from: &$($lt)? $src, $nulls: &mut NullCount) -> Self {
                Self {
                    $($field: $value,)*
                }
            }
        }

        impl$(<$lt>)? TopicMessage for $name$(<$lt>)? {
            const TOPIC: &'static str = $topic;
        }
    };
}

topic_message! {
    /// Plant state, one per cycle
    StateMessage as "clmr.State" on "/state",
    new(s: &StateSample, nulls) {
        /// Per-publisher sequence number, +1 per sample: a gap means lost samples
        seq: u64 = s.seq,
        /// Cycle index k; jumps over missed cycles
        step: u64 = s.step,
        /// Simulated time (s)
        t_s: FiniteOrNull = nulls.finite_or_null(s.t_s),
        /// Position x (m)
        x: FiniteOrNull = nulls.finite_or_null(s.q[0]),
        /// Position y (m)
        y: FiniteOrNull = nulls.finite_or_null(s.q[1]),
        /// Heading theta (rad)
        theta: FiniteOrNull = nulls.finite_or_null(s.q[2]),
        /// Steering angle psi (rad)
        psi: FiniteOrNull = nulls.finite_or_null(s.q[3]),
        /// Wheel rotation angle phi (rad)
        phi: FiniteOrNull = nulls.finite_or_null(s.q[4]),
        /// Forward velocity v (m/s)
        v: FiniteOrNull = nulls.finite_or_null(s.v[0]),
        /// Steering velocity psi_dot (rad/s)
        psi_dot: FiniteOrNull = nulls.finite_or_null(s.v[1]),
        /// Forward velocity as sensed (m/s)
        sensed_v: FiniteOrNull = nulls.finite_or_null(s.sensed_v[0]),
        /// Steering velocity as sensed (rad/s)
        sensed_psi_dot: FiniteOrNull = nulls.finite_or_null(s.sensed_v[1]),
        /// Disturbance on the v channel
        d1: FiniteOrNull = nulls.finite_or_null(s.d[0]),
        /// Disturbance on the psi_dot channel
        d2: FiniteOrNull = nulls.finite_or_null(s.d[1]),
        /// CLOCK_MONOTONIC ns just before the sample was sent
        publish_ns: u64 = s.publish_ns,
        /// Wake lateness of the plant for this cycle (µs, < 0 early)
        wake_lateness_us: FiniteOrNull = nulls.finite_or_null(s.wake_lateness_ns as f64 / 1e3),
        /// Cycles missed so far
        missed_cycles: u32 = s.missed_cycles,
        /// 1 while in fail-safe
        failsafe: u32 = s.failsafe,
        /// Flags: 1 final, 2 singular, 4 diverged
        flags: u32 = s.flags,
    }
}

topic_message! {
    /// Controller answer to one state
    TorqueMessage as "clmr.Torque" on "/torque",
    new(t: &TorqueSample, nulls) {
        /// Per-publisher sequence number, +1 per sample: a gap means lost samples
        seq: u64 = t.seq,
        /// seq of the answered state
        state_seq: u64 = t.state_seq,
        /// Drive torque tau1 (N m)
        tau1: FiniteOrNull = nulls.finite_or_null(t.tau[0]),
        /// Steering torque tau2 (N m)
        tau2: FiniteOrNull = nulls.finite_or_null(t.tau[1]),
        /// Macro variable sigma1 (v channel)
        sigma1: FiniteOrNull = nulls.finite_or_null(t.sigma[0]),
        /// Macro variable sigma2 (psi_dot channel)
        sigma2: FiniteOrNull = nulls.finite_or_null(t.sigma[1]),
        /// Velocity error (m/s)
        e_v: FiniteOrNull = nulls.finite_or_null(t.e[0]),
        /// Steering velocity error (rad/s)
        e_psi_dot: FiniteOrNull = nulls.finite_or_null(t.e[1]),
        /// Gain k of the v channel
        k1: FiniteOrNull = nulls.finite_or_null(t.gains[0]),
        /// Gain k of the psi_dot channel
        k2: FiniteOrNull = nulls.finite_or_null(t.gains[1]),
        /// Time constant T of the v channel (s)
        t1: FiniteOrNull = nulls.finite_or_null(t.gains[2]),
        /// Time constant T of the psi_dot channel (s)
        t2: FiniteOrNull = nulls.finite_or_null(t.gains[3]),
        /// Gain set that produced it
        gain_set_id: u64 = t.gain_set_id,
        /// State publish to torque publish (µs)
        // Signed: a state stamped after its torque (clock trouble) shows as negative latency.
        latency_us: FiniteOrNull = nulls.finite_or_null(
            t.publish_ns.wrapping_sub(t.state_publish_ns) as i64 as f64 / 1e3
        ),
        /// Time in the control law (µs)
        compute_us: FiniteOrNull = nulls.finite_or_null(t.compute_ns as f64 / 1e3),
        /// CLOCK_MONOTONIC ns just before the sample was sent
        publish_ns: u64 = t.publish_ns,
        /// publish_ns of the answered state
        state_publish_ns: u64 = t.state_publish_ns,
        /// CLOCK_MONOTONIC ns when the controller took the state
        receive_ns: u64 = t.receive_ns,
    }
}

topic_message! {
    /// Gain-set handover from the supervisor to the controller
    GainsMessage as "clmr.Gains" on "/gains",
    new(g: &GainSample, nulls) {
        /// Gain-set id (ids increase by one)
        seq: u64 = g.id,
        /// Gain-set id
        id: u64 = g.id,
        /// Gain k of the v channel
        k1: FiniteOrNull = nulls.finite_or_null(g.gains[0]),
        /// Gain k of the psi_dot channel
        k2: FiniteOrNull = nulls.finite_or_null(g.gains[1]),
        /// Time constant T of the v channel (s)
        t1: FiniteOrNull = nulls.finite_or_null(g.gains[2]),
        /// Time constant T of the psi_dot channel (s)
        t2: FiniteOrNull = nulls.finite_or_null(g.gains[3]),
        /// 1: integral re-initialised so sigma does not jump
        bumpless: u32 = g.bumpless,
        /// GainSource discriminant
        source: u32 = g.source,
        /// GainSource name, or its number if unknown
        source_name: VariantName<GainSource> = VariantName::new(g.source(), g.source),
        /// seq of the state it was computed from, -1 if none
        // i128 holds both the -1 and every u64 exactly; -1 rather than u64::MAX, which
        // JavaScript readers cannot represent.
        state_seq: i128 = match g.state_seq {
            GainSample::NOT_FROM_STATE => -1,
            seq => seq.into(),
        },
        /// CLOCK_MONOTONIC ns just before the sample was sent
        publish_ns: u64 = g.publish_ns,
    }
}

topic_message! {
    /// Lifecycle, fault or refusal event from any process
    EventMessage<'a> as "clmr.Event" on "/events",
    // The one reader of the event's raw payload (kind, code, values, text).
    new(e: &EventSample, nulls) {
        /// Per-publisher sequence number, +1 per sample: a gap means lost samples
        seq: u64 = e.seq,
        /// EventKind name, or its number if unknown
        kind: VariantName<EventKind> = VariantName::new(e.kind(), e.raw().kind),
        /// EventKind discriminant
        kind_id: u32 = e.raw().kind,
        /// Kind-specific code
        code: i32 = e.raw().code,
        /// Simulated time (s)
        t_s: FiniteOrNull = nulls.finite_or_null(e.t_s),
        /// Message
        text: &'a str = e.text(),
        /// Four kind-specific numbers
        values: [FiniteOrNull; 4] = nulls.all_finite_or_null(e.raw().values),
        /// CLOCK_MONOTONIC ns just before the sample was sent
        publish_ns: u64 = e.publish_ns,
    }
}

topic_message! {
    /// Supervisor's running timing measurements
    TimingMessage as "clmr.Timing" on "/timing",
    new(t: &TimingRecord, nulls) {
        /// Record number, +1 each
        seq: u64 = t.seq,
        /// Simulated time (s) of the latest state
        t_s: FiniteOrNull = nulls.finite_or_null(t.t_s),
        /// Median plant wake lateness (µs)
        tick_lateness_p50_us: FiniteOrNull = nulls.finite_or_null(t.tick_lateness_p50_us),
        /// 99th percentile plant wake lateness (µs)
        tick_lateness_p99_us: FiniteOrNull = nulls.finite_or_null(t.tick_lateness_p99_us),
        /// Median state to torque latency (µs)
        latency_p50_us: FiniteOrNull = nulls.finite_or_null(t.latency_p50_us),
        /// 99th percentile state to torque latency (µs)
        latency_p99_us: FiniteOrNull = nulls.finite_or_null(t.latency_p99_us),
        /// Median controller compute time (µs)
        compute_p50_us: FiniteOrNull = nulls.finite_or_null(t.compute_p50_us),
        /// Deadline misses so far
        deadline_misses: u64 = t.deadline_misses,
        /// Fail-safe cycles so far
        failsafe_cycles: u64 = t.failsafe_cycles,
        /// Samples lost so far
        samples_lost: u64 = t.samples_lost,
    }
}

/// Snapshot of the supervisor's plant wake-lateness and state to torque latency histograms
#[derive(Serialize, JsonSchema, Clone, Copy, Debug, PartialEq)]
#[schemars(rename = "clmr.TimingHistogram", deny_unknown_fields)]
pub struct HistogramMessage<'a> {
    /// Snapshot number, +1 each
    pub seq: u64,
    /// Simulated time (s) of the latest state
    pub t_s: FiniteOrNull,
    /// Upper edge of each bucket (µs), log-spaced by 2^(1/8), shared by both histograms, up to the highest bucket either has filled
    pub upper_us: &'a [f64],
    /// Plant wake lateness: samples per bucket so far (≤ 1 µs and early wakes in the first)
    pub lateness_count: &'a [u64],
    /// Plant wake lateness: samples so far
    pub lateness_total: u64,
    /// State to torque latency: samples per bucket so far
    pub latency_count: &'a [u64],
    /// State to torque latency: samples so far
    pub latency_total: u64,
}

impl TopicMessage for HistogramMessage<'_> {
    const TOPIC: &'static str = "/timing/histogram";
}

topic_message! {
    /// A fault as it is injected, detected and recovered
    FaultMessage<'a> as "clmr.Fault" on "/faults",
    new(f: &FaultNote, nulls) {
        /// Announcement number, +1 per transition
        seq: u64 = f.seq,
        /// injected, detected or recovered
        transition: &'static str = f.transition.name(),
        /// Fault kind (kill-controller, hang-controller, sensor-noise, ...)
        kind: &'a str = f.kind(),
        /// Simulated time (s) the fault was planned at (for a fault nobody injected: seen at)
        at_s: FiniteOrNull = nulls.finite_or_null(f.at_s),
        /// Simulated time (s) of this transition
        t_s: FiniteOrNull = nulls.finite_or_null(f.t_s),
        /// Fault to detection (ms); -1 while not detected
        detected_after_ms: FiniteOrNull =
            nulls.finite_or_null(f.detected_after_ms.unwrap_or(-1.0)),
        /// Fault to recovery (ms); -1 while not recovered
        recovered_after_ms: FiniteOrNull =
            nulls.finite_or_null(f.recovered_after_ms.unwrap_or(-1.0)),
    }
}

/// A recorded topic: its name and the JSON Schema of its messages.
#[derive(Clone, Copy)]
pub struct Topic {
    /// The MCAP topic name.
    pub name: &'static str,
    schema_name: fn() -> Cow<'static, str>,
    schema: fn() -> Schema,
}

impl Topic {
    const fn of<M: TopicMessage>() -> Self {
        Self {
            name: M::TOPIC,
            schema_name: M::schema_name,
            schema: schema_of::<M>,
        }
    }

    /// Name of the MCAP schema record, also the JSON Schema's `title` (`clmr.State`, ...).
    pub fn schema_name(&self) -> Cow<'static, str> {
        (self.schema_name)()
    }

    /// The draft 2020-12 JSON Schema of the topic's messages, every field required and no other
    /// allowed, every field schema written out in place (Foxglove resolves no `$ref`).
    pub fn json_schema(&self) -> Schema {
        (self.schema)()
    }
}

/// The schema of what `M` serialises to.
fn schema_of<M: JsonSchema>() -> Schema {
    SchemaSettings::draft2020_12()
        .for_serialize()
        .into_generator()
        .into_root_schema_for::<M>()
}

/// Where `value` breaks `schema` (a topic's, or one read back from a recording), one line per
/// violation, `<JSON pointer>: <what>`, sorted; a schema that is not valid JSON Schema panics,
/// so no message passes a check that was never made.
#[cfg(test)]
pub(crate) fn violations(schema: &serde_json::Value, value: &serde_json::Value) -> Vec<String> {
    let validator = jsonschema::draft202012::new(schema)
        .unwrap_or_else(|e| panic!("not a valid JSON Schema: {e}: {schema}"));
    let mut found: Vec<String> = validator
        .iter_errors(value)
        .map(|e| match e.instance_path().as_str() {
            "" => format!("/: {e}"),
            at => format!("{at}: {e}"),
        })
        .collect();
    found.sort();
    found
}

/// Index of `/timing/histogram` in [`TOPIC_TABLE`]: its messages are made by the writer
/// thread, not queued as [`Record`]s.
pub const HISTOGRAM_TOPIC: usize = 5;

/// Index of `/faults` in [`TOPIC_TABLE`].
pub const FAULTS_TOPIC: usize = 6;

/// The topics, indexed by [`Record::topic_index`] (and [`HISTOGRAM_TOPIC`]).
pub const TOPIC_TABLE: [Topic; 7] = [
    Topic::of::<StateMessage>(),
    Topic::of::<TorqueMessage>(),
    Topic::of::<GainsMessage>(),
    Topic::of::<EventMessage<'static>>(),
    Topic::of::<TimingMessage>(),
    Topic::of::<HistogramMessage<'static>>(),
    Topic::of::<FaultMessage<'static>>(),
];

/// MCAP topics, in the order of `RecorderStats::recorded`.
pub const TOPICS: [&str; 7] = [
    TOPIC_TABLE[0].name,
    TOPIC_TABLE[1].name,
    TOPIC_TABLE[2].name,
    TOPIC_TABLE[3].name,
    TOPIC_TABLE[4].name,
    TOPIC_TABLE[5].name,
    TOPIC_TABLE[6].name,
];

/// Writes `record` into `buf` (cleared first) as its topic's JSON message, counting its
/// non-finite floats in `nulls`.
pub(crate) fn encode(record: &Record, nulls: &mut NullCount, buf: &mut Vec<u8>) {
    buf.clear();
    let written = match record {
        Record::State(s) => serde_json::to_writer(&mut *buf, &StateMessage::new(s, nulls)),
        Record::Torque(t) => serde_json::to_writer(&mut *buf, &TorqueMessage::new(t, nulls)),
        Record::Gains(g) => serde_json::to_writer(&mut *buf, &GainsMessage::new(g, nulls)),
        Record::Event(e) => serde_json::to_writer(&mut *buf, &EventMessage::new(e, nulls)),
        Record::Timing(t) => serde_json::to_writer(&mut *buf, &TimingMessage::new(t, nulls)),
        Record::Fault(f) => serde_json::to_writer(&mut *buf, &FaultMessage::new(f, nulls)),
    };
    // serde_json fails only on an I/O error (a Vec has none) or on a map with non-string keys
    // or a failing Serialize impl, which these messages do not have.
    written.expect("topic messages always serialise");
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;
    use wire::RawEvent;

    fn samples() -> Vec<Record> {
        let state = StateSample {
            seq: 3,
            step: 4,
            t_s: 0.004,
            q: [1.5, -0.25, 0.1, 0.2, 3.0],
            v: [1.0, 0.5],
            sensed_v: [1.01, 0.49],
            d: [0.02, -0.03],
            publish_ns: 123_456_789,
            wake_lateness_ns: -12_345,
            missed_cycles: 2,
            failsafe: 1,
            flags: 5,
        };
        let torque = TorqueSample {
            seq: 7,
            state_seq: 6,
            tau: [38.5, -1.25],
            sigma: [0.1, -0.2],
            e: [0.003, -0.004],
            gains: [5.0, 4.0, 0.1, 0.2],
            gain_set_id: 9,
            state_publish_ns: 1_000_000,
            receive_ns: 1_010_000,
            publish_ns: 1_040_000,
            compute_ns: 2_500,
        };
        let gains = |id, source, state_seq| GainSample {
            id,
            gains: [5.0, 4.0, 0.1, 0.2],
            bumpless: 1,
            source,
            publish_ns: 2_000_000 + id,
            state_seq,
        };
        let raw = RawEvent {
            kind: EventKind::Started as u32,
            code: -3,
            values: [1.0, 2.5, f64::NAN, 4.0],
        };
        let mut event = EventSample::from_raw(raw, 1.5, "go \"now\" ü\n\\");
        event.seq = 1;
        event.publish_ns = 3_000_000;
        let unknown = RawEvent {
            kind: 999,
            code: 0,
            values: [0.0; 4],
        };
        let mut unknown_event = EventSample::from_raw(unknown, 0.0, "");
        unknown_event.seq = 2;
        let timing = TimingRecord {
            seq: 1,
            t_s: 1.0,
            tick_lateness_p50_us: 12.5,
            tick_lateness_p99_us: 80.25,
            latency_p50_us: 42.5,
            latency_p99_us: 99.0,
            compute_p50_us: 2.5,
            deadline_misses: 3,
            failsafe_cycles: 4,
            samples_lost: 5,
        };
        let mut diverged = state;
        diverged.seq = 4;
        diverged.q[0] = f64::NAN;
        diverged.v[0] = f64::INFINITY;
        vec![
            Record::State(state),
            Record::State(diverged),
            Record::Torque(torque),
            // A torque whose state is stamped after it: negative latency.
            Record::Torque(TorqueSample {
                seq: 8,
                state_publish_ns: 1_050_000,
                ..torque
            }),
            Record::Gains(gains(0, 1, GainSample::NOT_FROM_STATE)),
            Record::Gains(gains(1, 2, 10)),
            Record::Gains(gains(2, 3, 20)),
            Record::Event(event),
            Record::Event(unknown_event),
            Record::Timing(timing),
            Record::Fault(FaultNote::new(
                0,
                FaultTransition::Detected,
                &FaultRecord {
                    kind: "hang-controller".into(),
                    at_s: 1.5,
                    detected_after_ms: Some(12.5),
                    recovered_after_ms: None,
                },
                1.625,
            )),
        ]
    }

    fn encoded(record: &Record, nulls: &mut NullCount) -> String {
        let mut buf = Vec::new();
        encode(record, nulls, &mut buf);
        String::from_utf8(buf).unwrap()
    }

    /// Byte for byte what the recorder wrote before its messages were types (these strings are
    /// that writer's output): names, order, number formats, derived fields, nulls, escapes,
    /// enum names and the -1 of a gain set from no state.
    #[test]
    fn messages_are_written_as_before() {
        let expected = [
            r#"{"seq":3,"step":4,"t_s":0.004,"x":1.5,"y":-0.25,"theta":0.1,"psi":0.2,"phi":3.0,"v":1.0,"psi_dot":0.5,"sensed_v":1.01,"sensed_psi_dot":0.49,"d1":0.02,"d2":-0.03,"publish_ns":123456789,"wake_lateness_us":-12.345,"missed_cycles":2,"failsafe":1,"flags":5}"#,
            r#"{"seq":4,"step":4,"t_s":0.004,"x":null,"y":-0.25,"theta":0.1,"psi":0.2,"phi":3.0,"v":null,"psi_dot":0.5,"sensed_v":1.01,"sensed_psi_dot":0.49,"d1":0.02,"d2":-0.03,"publish_ns":123456789,"wake_lateness_us":-12.345,"missed_cycles":2,"failsafe":1,"flags":5}"#,
            r#"{"seq":7,"state_seq":6,"tau1":38.5,"tau2":-1.25,"sigma1":0.1,"sigma2":-0.2,"e_v":0.003,"e_psi_dot":-0.004,"k1":5.0,"k2":4.0,"t1":0.1,"t2":0.2,"gain_set_id":9,"latency_us":40.0,"compute_us":2.5,"publish_ns":1040000,"state_publish_ns":1000000,"receive_ns":1010000}"#,
            r#"{"seq":8,"state_seq":6,"tau1":38.5,"tau2":-1.25,"sigma1":0.1,"sigma2":-0.2,"e_v":0.003,"e_psi_dot":-0.004,"k1":5.0,"k2":4.0,"t1":0.1,"t2":0.2,"gain_set_id":9,"latency_us":-10.0,"compute_us":2.5,"publish_ns":1040000,"state_publish_ns":1050000,"receive_ns":1010000}"#,
            r#"{"seq":0,"id":0,"k1":5.0,"k2":4.0,"t1":0.1,"t2":0.2,"bumpless":1,"source":1,"source_name":"Fuzzy","state_seq":-1,"publish_ns":2000000}"#,
            r#"{"seq":1,"id":1,"k1":5.0,"k2":4.0,"t1":0.1,"t2":0.2,"bumpless":1,"source":2,"source_name":"Gwo","state_seq":10,"publish_ns":2000001}"#,
            r#"{"seq":2,"id":2,"k1":5.0,"k2":4.0,"t1":0.1,"t2":0.2,"bumpless":1,"source":3,"source_name":"3","state_seq":20,"publish_ns":2000002}"#,
            r#"{"seq":1,"kind":"Started","kind_id":10,"code":-3,"t_s":1.5,"text":"go \"now\" ü\n\\","values":[1.0,2.5,null,4.0],"publish_ns":3000000}"#,
            r#"{"seq":2,"kind":"999","kind_id":999,"code":0,"t_s":0.0,"text":"","values":[0.0,0.0,0.0,0.0],"publish_ns":0}"#,
            r#"{"seq":1,"t_s":1.0,"tick_lateness_p50_us":12.5,"tick_lateness_p99_us":80.25,"latency_p50_us":42.5,"latency_p99_us":99.0,"compute_p50_us":2.5,"deadline_misses":3,"failsafe_cycles":4,"samples_lost":5}"#,
            r#"{"seq":0,"transition":"detected","kind":"hang-controller","at_s":1.5,"t_s":1.625,"detected_after_ms":12.5,"recovered_after_ms":-1.0}"#,
        ];
        assert_eq!(samples().len(), expected.len());
        let mut nulls = NullCount::default();
        for (record, expected) in samples().iter().zip(expected) {
            assert_eq!(encoded(record, &mut nulls), expected);
        }
        assert_eq!(nulls.get(), 3);
    }

    #[test]
    fn records_name_their_topic() {
        let names: Vec<&str> = samples().iter().map(|r| TOPICS[r.topic_index()]).collect();
        assert_eq!(
            names,
            [
                "/state", "/state", "/torque", "/torque", "/gains", "/gains", "/gains", "/events",
                "/events", "/timing", "/faults"
            ]
        );
        let seqs: Vec<u64> = samples().iter().map(Record::seq).collect();
        assert_eq!(seqs, [3, 4, 7, 8, 0, 1, 2, 1, 2, 1, 0]);
        let stamps: Vec<u64> = samples().iter().map(Record::publish_ns).collect();
        assert_eq!(
            stamps,
            [
                123_456_789,
                123_456_789,
                1_040_000,
                1_040_000,
                2_000_000,
                2_000_001,
                2_000_002,
                3_000_000,
                0,
                0,
                0
            ]
        );
    }

    /// Strict schemas that Foxglove can read: titled as before, every field required, described
    /// and of a type Foxglove's JSON Schema reader accepts (one type name, arrays of scalars,
    /// no `$ref`), nothing else allowed.
    #[test]
    fn schemas_are_strict_and_readable_by_foxglove() {
        let titles: Vec<String> = TOPIC_TABLE.iter().map(|t| t.schema_name().into()).collect();
        assert_eq!(
            titles,
            [
                "clmr.State",
                "clmr.Torque",
                "clmr.Gains",
                "clmr.Event",
                "clmr.Timing",
                "clmr.TimingHistogram",
                "clmr.Fault"
            ]
        );
        for topic in &TOPIC_TABLE {
            let schema = serde_json::to_value(topic.json_schema()).unwrap();
            let name = topic.name;
            assert_eq!(
                schema["$schema"], "https://json-schema.org/draft/2020-12/schema",
                "{name}"
            );
            assert_eq!(schema["title"], *topic.schema_name(), "{name}");
            assert!(schema["description"]
                .as_str()
                .is_some_and(|d| !d.is_empty()));
            assert_eq!(schema["type"], "object", "{name}");
            assert_eq!(schema["additionalProperties"], false, "{name}");
            assert!(schema.get("$defs").is_none(), "{name}: {schema}");
            let properties = schema["properties"].as_object().unwrap();
            let mut required: Vec<&str> = schema["required"]
                .as_array()
                .unwrap()
                .iter()
                .map(|r| r.as_str().unwrap())
                .collect();
            required.sort_unstable();
            let names: Vec<&str> = properties.keys().map(String::as_str).collect();
            assert_eq!(required, names, "{name}: every field is required");
            for (field, property) in properties {
                assert!(
                    property["description"]
                        .as_str()
                        .is_some_and(|d| !d.is_empty()),
                    "{name}.{field} has no description"
                );
                let scalar = |t: &Value| {
                    matches!(
                        t.as_str(),
                        Some("boolean" | "string" | "number" | "integer")
                    )
                };
                let t = &property["type"];
                assert!(
                    scalar(t) || (t == "array" && scalar(&property["items"]["type"])),
                    "{name}.{field}: Foxglove cannot read {property}"
                );
                assert!(!property.to_string().contains("$ref"), "{name}.{field}");
            }
        }
    }

    /// Sets element `i` of `field` in the record's wire sample to a value no default sample
    /// has.
    fn mark(record: &mut Record, field: &wire::layout::FieldLayout, i: usize) {
        let sample: *mut u8 = match record {
            Record::State(s) => (s as *mut StateSample).cast(),
            Record::Torque(t) => (t as *mut TorqueSample).cast(),
            Record::Gains(g) => (g as *mut GainSample).cast(),
            Record::Event(e) => (e as *mut EventSample).cast(),
            _ => unreachable!("not a wire sample"),
        };
        let size = field.size / field.count;
        let marker: &[u8] = match field.element {
            "f64" => &0.5f64.to_ne_bytes(),
            "u64" => &3u64.to_ne_bytes(),
            "i64" => &(-3i64).to_ne_bytes(),
            "u32" => &3u32.to_ne_bytes(),
            "i32" => &(-3i32).to_ne_bytes(),
            // A text's bytes up to this one, so the text (up to its first NUL) shows it.
            "u8" => &vec![b'a'; i + 1],
            other => panic!("element {other}"),
        };
        let at = field.offset + (i + 1) * size - marker.len();
        // SAFETY: the layout table places the field's elements inside the sample, so every
        // byte written is one of the field's; the samples are plain numbers and byte arrays,
        // for which any bytes are valid.
        unsafe { std::ptr::copy_nonoverlapping(marker.as_ptr(), sample.add(at), marker.len()) };
    }

    /// Every element of every field of the wire samples reaches its topic's message: set to a
    /// marker, it changes what is written. A field added to a wire struct (which the layout
    /// table must then list) is recorded, or this fails naming it.
    #[test]
    fn every_wire_field_is_recorded() {
        let samples = [
            Record::State(StateSample::default()),
            Record::Torque(TorqueSample::default()),
            Record::Gains(GainSample::default()),
            Record::Event(EventSample::default()),
        ];
        let layouts = wire::layout::payload_layouts();
        assert_eq!(samples.len(), layouts.len());
        let mut nulls = NullCount::default();
        for (record, layout) in samples.into_iter().zip(&layouts) {
            let unmarked = encoded(&record, &mut nulls);
            for field in &layout.fields {
                for i in 0..field.count {
                    let mut marked = record;
                    mark(&mut marked, field, i);
                    assert_ne!(
                        encoded(&marked, &mut nulls),
                        unmarked,
                        "{}.{}[{i}] is not recorded",
                        layout.rust,
                        field.name
                    );
                }
            }
        }
        assert_eq!(nulls.get(), 0);
    }

    #[test]
    fn a_fault_kind_crosses_the_queue_whole_or_cut_at_a_character() {
        let record = |kind: &str| FaultRecord {
            kind: kind.into(),
            at_s: 0.0,
            detected_after_ms: None,
            recovered_after_ms: None,
        };
        let note = |kind: &str| FaultNote::new(0, FaultTransition::Injected, &record(kind), 0.0);
        assert_eq!(note("torque-saturation").kind(), "torque-saturation");
        assert_eq!(note("").kind(), "");
        let long = "ü".repeat(20); // 40 bytes: cut to 16 characters (32 bytes)
        assert_eq!(note(&long).kind(), "ü".repeat(16));
    }

    /// JSON pointers of the nulls in `message`, as the validator names them.
    fn nulls_in(message: &Value) -> Vec<String> {
        let mut found = Vec::new();
        for (field, value) in message.as_object().unwrap() {
            match value {
                Value::Null => found.push(format!("/{field}")),
                Value::Array(items) => found.extend(
                    (items.iter().enumerate())
                        .filter(|(_, v)| v.is_null())
                        .map(|(i, _)| format!("/{field}/{i}")),
                ),
                _ => {}
            }
        }
        found.sort();
        found
    }

    /// Every sample's message is valid against its topic's schema but for its nulls (the schema
    /// says "number", the one type Foxglove reads), and the schema is not trivially so: a
    /// message with a field missing, added, or of another type is not.
    #[test]
    fn messages_validate_against_their_schemas() {
        let mut nulls = NullCount::default();
        let mut null_fields = 0;
        for record in samples() {
            let topic = &TOPIC_TABLE[record.topic_index()];
            let schema = serde_json::to_value(topic.json_schema()).unwrap();
            let message: Value = serde_json::from_str(&encoded(&record, &mut nulls)).unwrap();
            let mut found = violations(&schema, &message);
            found.sort();
            let expected: Vec<String> = nulls_in(&message)
                .iter()
                .map(|at| format!("{at}: null is not of type \"number\""))
                .collect();
            assert_eq!(found, expected, "{message}");
            null_fields += expected.len() as u64;

            let mut missing = message.clone();
            missing.as_object_mut().unwrap().remove("seq");
            let more = violations(&schema, &missing).len() - found.len();
            assert_eq!(more, 1, "{}", topic.name);
            let mut added = message.clone();
            added["unknown"] = 1.into();
            let more = violations(&schema, &added).len() - found.len();
            assert_eq!(more, 1, "{}", topic.name);
            for field in message.as_object().unwrap().keys() {
                let mut retyped = message.clone();
                retyped[field] = Value::Bool(true);
                let at = format!("/{field}: true is not of type");
                assert!(
                    violations(&schema, &retyped)
                        .iter()
                        .any(|v| v.starts_with(&at)),
                    "{}.{field}",
                    topic.name
                );
            }
        }
        assert_eq!(null_fields, nulls.get());
    }

    /// Every message path of the shipped Foxglove layout names a real topic and field, and
    /// every panel it places is configured.
    #[test]
    fn foxglove_layout_matches_the_topics() {
        fn walk<'a>(v: &'a Value, paths: &mut Vec<&'a str>, panels: &mut Vec<&'a str>) {
            match v {
                Value::Object(map) => {
                    for (key, value) in map {
                        match (key.as_str(), value.as_str()) {
                            ("value" | "topicPath", Some(p)) => paths.push(p),
                            ("first" | "second" | "layout", Some(p)) => panels.push(p),
                            _ => walk(value, paths, panels),
                        }
                    }
                }
                Value::Array(items) => items.iter().for_each(|item| walk(item, paths, panels)),
                _ => {}
            }
        }
        let layout: Value =
            serde_json::from_str(include_str!("../../foxglove/clmr-layout.json")).unwrap();
        for key in [
            "configById",
            "globalVariables",
            "userNodes",
            "playbackConfig",
            "layout",
        ] {
            assert!(layout.get(key).is_some(), "layout lacks {key}");
        }
        let (mut paths, mut panels) = (Vec::new(), Vec::new());
        walk(&layout, &mut paths, &mut panels);
        assert!(paths.len() >= 10, "{paths:?}");
        for path in paths {
            let (topic, field) = path.split_once('.').unwrap_or((path, ""));
            // `field[:]`: every element of an array field (the histogram's buckets).
            let field = field.strip_suffix("[:]").unwrap_or(field);
            let def = TOPIC_TABLE.iter().find(|d| d.name == topic);
            let def = def.unwrap_or_else(|| panic!("{path}: no topic {topic}"));
            let schema = serde_json::to_value(def.json_schema()).unwrap();
            assert!(
                field.is_empty() || schema["properties"].get(field).is_some(),
                "{path}: {topic} has no field {field}"
            );
        }
        let config = layout["configById"].as_object().unwrap();
        for panel in &panels {
            assert!(
                config.contains_key(*panel),
                "{panel} is placed but not configured"
            );
        }
        for id in config.keys() {
            assert!(
                panels.contains(&id.as_str()),
                "{id} is configured but not placed"
            );
        }
    }
}
