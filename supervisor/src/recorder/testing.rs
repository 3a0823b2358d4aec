//! What the recorder's tests share: samples, reading a recording back, and the JSON Schema
//! check of its messages.

use std::path::PathBuf;

use ipc::os::clock::monotonic_ns;
use mcap::McapError;
use serde_json::Value;
use wire::{StateSample, TorqueSample};

pub(crate) use super::topics::violations;
use super::topics::TOPICS;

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

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    /// The check finds what it is there to find, each at its JSON pointer.
    #[test]
    fn violations_are_found() {
        let schema = json!({
            "$schema": "https://json-schema.org/draft/2020-12/schema",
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
        assert_eq!(
            violations(&schema, &bad),
            [
                "/: Additional properties are not allowed ('extra' was unexpected)",
                "/n: -1 is less than the minimum of 0",
                "/v/1: \"a\" is not of type \"number\"",
                "/v: [1,\"a\",3] has more than 2 items",
                "/x: null is not of type \"number\"",
            ]
        );
        assert_eq!(
            violations(&schema, &json!({"n": 1.5, "v": []})),
            [
                "/: \"x\" is a required property",
                "/n: 1.5 is not of type \"integer\"",
                "/v: [] has less than 2 items",
            ]
        );
    }

    #[test]
    #[should_panic(expected = "not a valid JSON Schema")]
    fn a_schema_that_is_not_one_is_refused() {
        violations(&json!({"type": "colour"}), &json!("a"));
    }
}
