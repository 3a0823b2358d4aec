//! What the recorder's tests share: samples, reading a recording back, and a validator for the
//! JSON Schema keywords the topic schemas use.

use std::path::PathBuf;

use ipc::os::clock::monotonic_ns;
use mcap::McapError;
use serde_json::Value;
use wire::{StateSample, TorqueSample};

use super::TOPICS;

pub fn temp_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("clmr-recorder-{}-{name}.mcap", std::process::id()))
}

pub fn state(seq: u64) -> StateSample {
    StateSample {
        seq,
        step: seq,
        t_s: seq as f64 * 1e-3,
        q: [seq as f64 * 1e-3, 0.5, 0.25, 0.1, 2.0],
        v: [1.0, 0.5],
        d: [0.0, 0.0],
        publish_ns: monotonic_ns(),
        wake_lateness_ns: 12_345,
        ..Default::default()
    }
}

pub fn torque(seq: u64) -> TorqueSample {
    let publish_ns = monotonic_ns();
    TorqueSample {
        seq,
        state_seq: seq,
        tau: [seq as f64 * 0.5, -1.25],
        gains: [5.0, 4.0, 0.1, 0.2],
        gain_set_id: 1,
        state_publish_ns: publish_ns - 40_000,
        receive_ns: publish_ns - 30_000,
        publish_ns,
        compute_ns: 2_500,
        ..Default::default()
    }
}

/// Messages per topic index, in file order, plus the error that ended the stream, if any.
pub fn read_messages(bytes: &[u8]) -> (Vec<Vec<mcap::Message<'static>>>, Option<McapError>) {
    let mut by_topic = vec![Vec::new(); TOPICS.len()];
    let stream = match mcap::MessageStream::new(bytes) {
        Ok(s) => s,
        Err(e) => return (by_topic, Some(e)),
    };
    for message in stream {
        match message {
            Ok(m) => {
                let i = TOPICS.iter().position(|t| *t == m.channel.topic).unwrap();
                by_topic[i].push(m);
            }
            Err(e) => return (by_topic, Some(e)),
        }
    }
    (by_topic, None)
}

pub fn json(m: &mcap::Message) -> Value {
    serde_json::from_slice(&m.data).unwrap()
}

pub fn assert_gap_free(states: &[mcap::Message]) {
    for (i, m) in states.iter().enumerate() {
        assert_eq!(json(m)["seq"], i as u64, "state seq gap at {i}");
        assert_eq!(m.sequence, i as u32);
    }
}

/// Where `value` breaks `schema`, one line per violation naming its JSON pointer.
///
/// Checks the JSON Schema keywords the derived topic schemas use and panics on any other, so a
/// schema can never pass by having a keyword this validator silently skips.
pub fn violations(schema: &Value, value: &Value) -> Vec<String> {
    let mut found = Vec::new();
    check(schema, value, "", &mut found);
    found
}

fn check(schema: &Value, value: &Value, at: &str, found: &mut Vec<String>) {
    let schema = schema.as_object().expect("a schema is an object");
    let here = if at.is_empty() { "/" } else { at };
    for (keyword, arg) in schema {
        match keyword.as_str() {
            "$schema" | "title" | "description" | "$comment" => {}
            "type" => {
                let allowed: Vec<&str> = match arg {
                    Value::String(t) => vec![t.as_str()],
                    Value::Array(ts) => ts.iter().map(|t| t.as_str().unwrap()).collect(),
                    _ => panic!("type {arg}"),
                };
                if !allowed.iter().any(|t| is_of_type(value, t)) {
                    found.push(format!("{here}: {value} is not of type {arg}"));
                }
            }
            "format" => {
                let (min, max) = match arg.as_str().unwrap() {
                    "double" => continue,
                    "uint8" => (0, u8::MAX.into()),
                    "uint16" => (0, u16::MAX.into()),
                    "uint32" => (0, u32::MAX.into()),
                    "uint64" => (0, u64::MAX.into()),
                    "int8" => (i8::MIN.into(), i8::MAX.into()),
                    "int16" => (i16::MIN.into(), i16::MAX.into()),
                    "int32" => (i32::MIN.into(), i32::MAX.into()),
                    "int64" => (i64::MIN.into(), i64::MAX.into()),
                    "int128" => (i128::MIN, i128::MAX),
                    other => panic!("format {other} not understood"),
                };
                let n: Option<i128> = value
                    .as_u64()
                    .map(i128::from)
                    .or(value.as_i64().map(i128::from));
                if n.is_some_and(|n| !(min..=max).contains(&n)) {
                    found.push(format!("{here}: {value} is outside {arg}"));
                }
            }
            "minimum" | "maximum" => {
                let (Some(v), Some(bound)) = (value.as_f64(), arg.as_f64()) else {
                    continue;
                };
                if (keyword == "minimum" && v < bound) || (keyword == "maximum" && v > bound) {
                    found.push(format!("{here}: {value} breaks {keyword} {arg}"));
                }
            }
            "properties" => {
                if let Some(object) = value.as_object() {
                    for (name, sub) in arg.as_object().unwrap() {
                        if let Some(v) = object.get(name) {
                            check(sub, v, &format!("{at}/{name}"), found);
                        }
                    }
                }
            }
            "required" => {
                if let Some(object) = value.as_object() {
                    for name in arg.as_array().unwrap() {
                        if !object.contains_key(name.as_str().unwrap()) {
                            found.push(format!("{here}: required {name} is missing"));
                        }
                    }
                }
            }
            "additionalProperties" => {
                assert_eq!(arg, &Value::Bool(false), "additionalProperties {arg}");
                let properties = schema["properties"].as_object().unwrap();
                for name in value.as_object().into_iter().flat_map(|o| o.keys()) {
                    if !properties.contains_key(name) {
                        found.push(format!("{here}: {name} is not allowed"));
                    }
                }
            }
            "items" => {
                for (i, item) in value.as_array().into_iter().flatten().enumerate() {
                    check(arg, item, &format!("{at}/{i}"), found);
                }
            }
            "minItems" | "maxItems" => {
                let bound = arg.as_u64().unwrap() as usize;
                if let Some(len) = value.as_array().map(Vec::len) {
                    if (keyword == "minItems" && len < bound)
                        || (keyword == "maxItems" && len > bound)
                    {
                        found.push(format!("{here}: {len} items break {keyword} {bound}"));
                    }
                }
            }
            other => panic!("schema keyword {other} not understood"),
        }
    }
}

fn is_of_type(value: &Value, t: &str) -> bool {
    match t {
        "null" => value.is_null(),
        "boolean" => value.is_boolean(),
        "integer" => value.is_i64() || value.is_u64(),
        "number" => value.is_number(),
        "string" => value.is_string(),
        "array" => value.is_array(),
        "object" => value.is_object(),
        other => panic!("type {other} not understood"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// The validator finds what it is there to find.
    #[test]
    fn violations_are_found() {
        let schema = json!({
            "type": "object",
            "properties": {
                "n": {"type": "integer", "format": "uint32", "minimum": 0},
                "x": {"type": "number"},
                "v": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2},
            },
            "required": ["n", "x", "v"],
            "additionalProperties": false,
        });
        assert!(violations(&schema, &json!({"n": 1, "x": 1.5, "v": [1, 2.5]})).is_empty());
        let bad = json!({"n": -1, "x": null, "v": [1, "a", 3], "extra": 0});
        let mut found = violations(&schema, &bad);
        found.sort();
        assert_eq!(
            found,
            [
                "/: extra is not allowed",
                "/n: -1 breaks minimum 0",
                "/n: -1 is outside \"uint32\"",
                "/v/1: \"a\" is not of type \"number\"",
                "/v: 3 items break maxItems 2",
                "/x: null is not of type \"number\"",
            ]
        );
        assert_eq!(
            violations(&schema, &json!({"n": 1.5, "v": []})),
            [
                "/n: 1.5 is not of type \"integer\"",
                "/v: 0 items break minItems 2",
                "/: required \"x\" is missing",
            ]
        );
    }

    #[test]
    #[should_panic(expected = "not understood")]
    fn unknown_keywords_are_refused() {
        violations(&json!({"pattern": "^a"}), &json!("a"));
    }
}
