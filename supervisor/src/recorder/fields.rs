//! Field types of the topic messages whose JSON needs care: floats that may not be finite (JSON
//! has no NaN) and enum discriminants this build may not know.

use std::borrow::Cow;
use std::fmt::Debug;

use schemars::{json_schema, JsonSchema, Schema, SchemaGenerator};
use serde::{Serialize, Serializer};

/// A recorded float: the number when finite, `null` when NaN or infinite (JSON has neither).
///
/// Build it with [`NullCount::finite_or_null`], which counts the nulls: a serializer has no
/// counter, and the count is the recording's own check that nothing diverged (expected 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FiniteOrNull(f64);

impl FiniteOrNull {
    /// The value as measured, finite or not.
    pub const fn get(self) -> f64 {
        self.0
    }
}

impl Serialize for FiniteOrNull {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        if self.0.is_finite() {
            serializer.serialize_f64(self.0)
        } else {
            serializer.serialize_none()
        }
    }
}

impl JsonSchema for FiniteOrNull {
    fn inline_schema() -> bool {
        // Foxglove resolves no `$ref`: every field's schema must be written out in place.
        true
    }

    fn schema_name() -> Cow<'static, str> {
        "FiniteOrNull".into()
    }

    /// `"number"` alone rather than `["number", "null"]`: Foxglove's JSON Schema reader refuses
    /// a field whose `type` is an array, and with it the whole topic. The null is stated in
    /// `$comment`, which validators and Foxglove ignore.
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "type": "number",
            "$comment": "null where the value was NaN or infinite (counted as the recording's \
                         nulls; never expected)",
        })
    }
}

/// Counts the non-finite floats of the messages built with it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NullCount(u64);

impl NullCount {
    /// `v` as recorded, counted if it will be written as `null`.
    pub fn finite_or_null(&mut self, v: f64) -> FiniteOrNull {
        self.0 += u64::from(!v.is_finite());
        FiniteOrNull(v)
    }

    /// [`Self::finite_or_null`] of each element.
    pub fn all_finite_or_null<const N: usize>(&mut self, vs: [f64; N]) -> [FiniteOrNull; N] {
        vs.map(|v| self.finite_or_null(v))
    }

    /// Non-finite floats seen so far.
    pub const fn get(self) -> u64 {
        self.0
    }
}

/// An enum's variant name, or its raw discriminant as a string when this build does not know it
/// (a newer peer), so the field keeps one type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VariantName<E>(Result<E, u32>);

impl<E> VariantName<E> {
    /// The name of `known`, or `raw` if it names no variant.
    pub fn new<X>(known: Result<E, X>, raw: u32) -> Self {
        Self(known.map_err(|_| raw))
    }
}

impl<E: Debug> Serialize for VariantName<E> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        // collect_str formats straight into serde_json's output: no String per message.
        match &self.0 {
            Ok(variant) => serializer.collect_str(&format_args!("{variant:?}")),
            Err(raw) => serializer.collect_str(raw),
        }
    }
}

impl<E> JsonSchema for VariantName<E> {
    fn inline_schema() -> bool {
        true
    }

    fn schema_name() -> Cow<'static, str> {
        "VariantName".into()
    }

    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({"type": "string"})
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use wire::EventKind;

    fn json<T: Serialize>(v: &T) -> String {
        serde_json::to_string(v).unwrap()
    }

    #[test]
    fn non_finite_floats_are_written_as_counted_nulls() {
        let mut nulls = NullCount::default();
        let values = nulls.all_finite_or_null([1.5, f64::NAN, f64::INFINITY, -0.25, f64::MIN]);
        assert_eq!(
            json(&values),
            format!("[1.5,null,null,-0.25,{}]", json(&f64::MIN))
        );
        assert_eq!(nulls.get(), 2);
        assert!(nulls.finite_or_null(f64::NEG_INFINITY).get().is_infinite());
        assert_eq!(nulls.get(), 3);
    }

    #[test]
    fn finite_floats_are_written_as_serde_json_writes_f64() {
        let mut nulls = NullCount::default();
        for v in [0.0, -0.0, 1e-3, 12.345, 1e300, f64::EPSILON, 38.5] {
            assert_eq!(json(&nulls.finite_or_null(v)), json(&v));
        }
        assert_eq!(nulls.get(), 0);
    }

    #[test]
    fn unknown_variants_keep_the_string_type() {
        let known = VariantName::new(EventKind::try_from(10), 10);
        let unknown = VariantName::new(EventKind::try_from(999), 999);
        assert_eq!(json(&known), "\"Started\"");
        assert_eq!(json(&unknown), "\"999\"");
    }
}
