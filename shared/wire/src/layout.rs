//! The wire payloads' layout as a table: type name, size, alignment and every field's offset,
//! type and unit, taken from the structs themselves (`offset_of!`, `size_of`). docs/WIRE.md
//! quotes [`layout_markdown`] and a test checks that it still does, so the contract a foreign
//! controller is written from cannot drift from the Rust; the Python example prints
//! [`layout_text`] from its ctypes mirrors and the end-to-end test compares the two.

use super::{EventSample, GainSample, StateSample, TorqueSample, EVENT_TEXT_LEN};
use iceoryx2::prelude::ZeroCopySend;
use std::mem::{align_of, offset_of, size_of};

/// One field: where it is, what it is, in which unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldLayout {
    pub name: &'static str,
    pub offset: usize,
    /// The element type (`u64`, `i64`, `u32`, `i32`, `f64`, `u8`).
    pub element: &'static str,
    /// Elements: 1 for a scalar, n for an array `[element; n]`.
    pub count: usize,
    pub unit: &'static str,
}

impl FieldLayout {
    pub fn size(&self) -> usize {
        let element = match self.element {
            "u8" => 1,
            "u32" | "i32" => 4,
            _ => 8,
        };
        element * self.count
    }

    /// `u64`, or `f64[5]` for an array.
    pub fn type_text(&self) -> String {
        if self.count == 1 {
            self.element.to_string()
        } else {
            format!("{}[{}]", self.element, self.count)
        }
    }
}

/// One payload: its iceoryx2 type name, size, alignment and fields in memory order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PayloadLayout {
    /// The Rust struct.
    pub rust: &'static str,
    /// The name iceoryx2 compares when a port opens the service.
    pub type_name: &'static str,
    pub size: usize,
    pub align: usize,
    pub fields: Vec<FieldLayout>,
}

macro_rules! field {
    ($t:ty, $f:ident, $el:literal, $n:expr, $unit:literal) => {
        FieldLayout {
            name: stringify!($f),
            offset: offset_of!($t, $f),
            element: $el,
            count: $n,
            unit: $unit,
        }
    };
}

fn type_name<T: ZeroCopySend>() -> &'static str {
    // SAFETY: the name is only read.
    unsafe { <T as ZeroCopySend>::type_name() }
}

/// The four payloads, in the order of the topics (state, torque, gains, events).
pub fn payload_layouts() -> Vec<PayloadLayout> {
    vec![
        PayloadLayout {
            rust: "StateSample",
            type_name: type_name::<StateSample>(),
            size: size_of::<StateSample>(),
            align: align_of::<StateSample>(),
            fields: vec![
                field!(
                    StateSample,
                    seq,
                    "u64",
                    1,
                    "per-publisher count, +1 per sample"
                ),
                field!(StateSample, step, "u64", 1, "cycle index k (t = k·h)"),
                field!(StateSample, t_s, "f64", 1, "s"),
                field!(StateSample, q, "f64", 5, "x m, y m, θ rad, ψ rad, φ rad"),
                field!(StateSample, v, "f64", 2, "v m/s, ψ̇ rad/s (true)"),
                field!(
                    StateSample,
                    sensed_v,
                    "f64",
                    2,
                    "v m/s, ψ̇ rad/s (what the law uses)"
                ),
                field!(StateSample, d, "f64", 2, "disturbance at t_s, m/s², rad/s²"),
                field!(StateSample, publish_ns, "u64", 1, "CLOCK_MONOTONIC ns"),
                field!(StateSample, wake_lateness_ns, "i64", 1, "ns"),
                field!(StateSample, missed_cycles, "u32", 1, "cumulative count"),
                field!(StateSample, failsafe, "u32", 1, "1 while the plant brakes"),
                field!(
                    StateSample,
                    flags,
                    "u32",
                    1,
                    "bit 0 final, 1 singular, 2 diverged"
                ),
            ],
        },
        PayloadLayout {
            rust: "TorqueSample",
            type_name: type_name::<TorqueSample>(),
            size: size_of::<TorqueSample>(),
            align: align_of::<TorqueSample>(),
            fields: vec![
                field!(TorqueSample, seq, "u64", 1, "per-publisher count, from 0"),
                field!(
                    TorqueSample,
                    state_seq,
                    "u64",
                    1,
                    "seq of the state answered"
                ),
                field!(TorqueSample, tau, "f64", 2, "τ1, τ2 N·m"),
                field!(
                    TorqueSample,
                    sigma,
                    "f64",
                    2,
                    "σ1 m, σ2 rad (eq. 19: k∘e + ∫e)"
                ),
                field!(TorqueSample, e, "f64", 2, "e_v m/s, e_ψ̇ rad/s (eq. 24)"),
                field!(TorqueSample, gains, "f64", 4, "k1 s, k2 s, t1 s, t2 s used"),
                field!(
                    TorqueSample,
                    gain_set_id,
                    "u64",
                    1,
                    "id of those gains (0: initial)"
                ),
                field!(
                    TorqueSample,
                    state_publish_ns,
                    "u64",
                    1,
                    "the state's publish_ns"
                ),
                field!(
                    TorqueSample,
                    receive_ns,
                    "u64",
                    1,
                    "CLOCK_MONOTONIC ns, state taken"
                ),
                field!(
                    TorqueSample,
                    publish_ns,
                    "u64",
                    1,
                    "CLOCK_MONOTONIC ns, just before send"
                ),
                field!(TorqueSample, compute_ns, "u64", 1, "ns in the law"),
            ],
        },
        PayloadLayout {
            rust: "GainSample",
            type_name: type_name::<GainSample>(),
            size: size_of::<GainSample>(),
            align: align_of::<GainSample>(),
            fields: vec![
                field!(
                    GainSample,
                    id,
                    "u64",
                    1,
                    "gain-set id = per-publisher count, from 1"
                ),
                field!(GainSample, gains, "f64", 4, "k1, k2, t1, t2 (s)"),
                field!(GainSample, bumpless, "u32", 1, "1: keep σ continuous"),
                field!(GainSample, source, "u32", 1, "0 file/CLI, 1 fuzzy, 2 GWO"),
                field!(GainSample, publish_ns, "u64", 1, "CLOCK_MONOTONIC ns"),
                field!(
                    GainSample,
                    state_seq,
                    "u64",
                    1,
                    "state it was computed from, or 2⁶⁴−1"
                ),
            ],
        },
        PayloadLayout {
            rust: "EventSample",
            type_name: type_name::<EventSample>(),
            size: size_of::<EventSample>(),
            align: align_of::<EventSample>(),
            fields: vec![
                field!(EventSample, seq, "u64", 1, "per-publisher count, from 0"),
                field!(EventSample, kind, "u32", 1, "EventKind"),
                field!(EventSample, code, "i32", 1, "per kind"),
                field!(
                    EventSample,
                    t_s,
                    "f64",
                    1,
                    "s (simulated), 0 before the run"
                ),
                field!(EventSample, publish_ns, "u64", 1, "CLOCK_MONOTONIC ns"),
                field!(EventSample, values, "f64", 4, "per kind"),
                field!(EventSample, text, "u8", EVENT_TEXT_LEN, "UTF-8, NUL-padded"),
            ],
        },
    ]
}

/// The table docs/WIRE.md quotes: one block per payload.
pub fn layout_markdown() -> String {
    let mut out = String::new();
    for p in payload_layouts() {
        out += &format!(
            "`{}` — type name `{}`, {} bytes, alignment {}\n\n",
            p.rust, p.type_name, p.size, p.align
        );
        out += "| offset | field | type | unit / meaning |\n|---:|---|---|---|\n";
        for f in &p.fields {
            out += &format!(
                "| {} | `{}` | {} | {} |\n",
                f.offset,
                f.name,
                f.type_text(),
                f.unit
            );
        }
        out += "\n";
    }
    out
}

/// The same layouts as plain lines (`<type name> <size> <align>`, then `<field> <offset>
/// <type>`), which the Python example prints from its ctypes mirrors for comparison.
pub fn layout_text() -> String {
    let mut out = String::new();
    for p in payload_layouts() {
        out += &format!("{} {} {}\n", p.type_name, p.size, p.align);
        for f in &p.fields {
            out += &format!("  {} {} {}\n", f.name, f.offset, f.type_text());
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fields follow each other with no hole and fill the struct but for its tail padding,
    /// so the table lists every byte a foreign writer must fill.
    #[test]
    fn the_table_covers_every_field() {
        for p in payload_layouts() {
            let mut end = 0;
            for f in &p.fields {
                assert_eq!(
                    f.offset, end,
                    "{}::{} is not right after its predecessor",
                    p.rust, f.name
                );
                end = f.offset + f.size();
            }
            assert!(
                end <= p.size && p.size - end < p.align,
                "{}: {end} of {}",
                p.rust,
                p.size
            );
            assert_eq!(p.align, 8, "{}", p.rust);
        }
    }

    #[test]
    fn docs_wire_quotes_the_table() {
        let wire = include_str!("../../../docs/WIRE.md");
        let table = layout_markdown();
        assert!(
            wire.contains(&table),
            "docs/WIRE.md does not quote the layout table; paste this:\n{table}"
        );
    }
}
