//! The wire payloads' layout as a table: type name, size, alignment and every field's offset,
//! type and unit, taken from the structs themselves: offsets from `offset_of!`, sizes from
//! `size_of`, element types and counts from the fields' Rust types, and a field missing from
//! the table fails to compile. Only the units are written here. docs/WIRE.md quotes
//! [`layout_markdown`] and the Python example mirrors the structs in ctypes; the tests in
//! `tests/copies.rs` hold both to this table, and the Python example's `--print-layout` is
//! compared with [`layout_text`] end to end.

use crate::events::EventSample;
use crate::{GainSample, StateSample, TorqueSample};
use iceoryx2::prelude::ZeroCopySend;
use std::mem::{align_of, size_of};

/// One field: where it is, what it is, in which unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldLayout {
    pub name: &'static str,
    pub offset: usize,
    /// Bytes, `size_of` the field's type.
    pub size: usize,
    /// The element type (`u64`, `i64`, `u32`, `i32`, `f64`, `u8`).
    pub element: &'static str,
    /// Elements: 1 for a scalar, n for an array `[element; n]`.
    pub count: usize,
    pub unit: &'static str,
}

impl FieldLayout {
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

/// A type a wire field may have: a number, or an array of numbers, as a foreign reader
/// declares it.
trait FieldType {
    /// The element's name, as Rust spells it.
    const ELEMENT: &'static str;
    /// 1 for a number, n for an array of n.
    const COUNT: usize;
}

macro_rules! numbers {
    ($($t:ty),*) => {$(
        impl FieldType for $t {
            const ELEMENT: &'static str = stringify!($t);
            const COUNT: usize = 1;
        }
        impl<const N: usize> FieldType for [$t; N] {
            const ELEMENT: &'static str = stringify!($t);
            const COUNT: usize = N;
        }
    )*};
}

numbers!(u64, i64, u32, i32, f64, u8);

/// The layout of `field`, whose type the accessor gives.
fn field<S, F: FieldType>(
    name: &'static str,
    offset: usize,
    _: fn(&S) -> &F,
    unit: &'static str,
) -> FieldLayout {
    FieldLayout {
        name,
        offset,
        size: size_of::<F>(),
        element: F::ELEMENT,
        count: F::COUNT,
        unit,
    }
}

fn type_name<T: ZeroCopySend>() -> &'static str {
    // SAFETY: the name is only read.
    unsafe { <T as ZeroCopySend>::type_name() }
}

/// The layout of a wire struct from its fields in memory order, each with its unit. The
/// struct pattern names every field, so one added to the struct and not here (or one here and
/// not in the struct) is a compile error.
macro_rules! payload {
    ($t:ident { $($f:ident: $unit:expr),* $(,)? }) => {{
        let _every_field = |$t { $($f: _),* }: $t| ();
        PayloadLayout {
            rust: stringify!($t),
            type_name: type_name::<$t>(),
            size: size_of::<$t>(),
            align: align_of::<$t>(),
            fields: vec![$(field(
                stringify!($f),
                std::mem::offset_of!($t, $f),
                |s: &$t| &s.$f,
                $unit,
            )),*],
        }
    }};
}

/// The four payloads, in the order of the topics (state, torque, gains, events).
pub fn payload_layouts() -> Vec<PayloadLayout> {
    vec![
        payload!(StateSample {
            seq: "per-publisher count, +1 per sample",
            step: "cycle index k (t = k·h)",
            t_s: "s",
            q: "x m, y m, θ rad, ψ rad, φ rad",
            v: "v m/s, ψ̇ rad/s (true)",
            sensed_v: "v m/s, ψ̇ rad/s (what the law uses)",
            d: "disturbance at t_s, m/s², rad/s²",
            publish_ns: "CLOCK_MONOTONIC ns",
            wake_lateness_ns: "ns",
            missed_cycles: "cumulative count",
            failsafe: "1 while the plant brakes",
            flags: "bit 0 final, 1 singular, 2 diverged",
        }),
        payload!(TorqueSample {
            seq: "per-publisher count, from 0",
            state_seq: "seq of the state answered",
            tau: "τ1, τ2 N·m",
            sigma: "σ1 m, σ2 rad (eq. 19: k∘e + ∫e)",
            e: "e_v m/s, e_ψ̇ rad/s (eq. 24)",
            gains: "k1 s, k2 s, t1 s, t2 s used",
            gain_set_id: "id of those gains (0: initial)",
            state_publish_ns: "the state's publish_ns",
            receive_ns: "CLOCK_MONOTONIC ns, state taken",
            publish_ns: "CLOCK_MONOTONIC ns, just before send",
            compute_ns: "ns in the law",
        }),
        payload!(GainSample {
            id: "gain-set id = per-publisher count, from 1",
            gains: "k1, k2, t1, t2 (s)",
            bumpless: "1: keep σ continuous",
            source: "0 file/CLI, 1 fuzzy, 2 GWO",
            publish_ns: "CLOCK_MONOTONIC ns",
            state_seq: "state it was computed from, or 2⁶⁴−1",
        }),
        payload!(EventSample {
            seq: "per-publisher count, from 0",
            kind: "EventKind",
            code: "per kind",
            t_s: "s (simulated), 0 before the run",
            publish_ns: "CLOCK_MONOTONIC ns",
            values: "per kind",
            text: "UTF-8, NUL-padded",
        }),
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
                end = f.offset + f.size;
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
}
