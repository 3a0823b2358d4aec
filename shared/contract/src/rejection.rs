//! Why a process refused (or changed) a sample from one of its inputs: the reasons and their
//! tallies, as report.json and the `SamplesRejected` event carry them. Which samples are refused
//! is the wire layer's admission.

use crate::codes::variant_array;
use serde::de::{self, MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use strum::{EnumCount, VariantArray};

/// Why a sample was refused or changed; the discriminant is its code on the wire, the
/// snake_case name its key in report.json.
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
    strum::IntoStaticStr,
    strum::EnumString,
)]
#[strum(serialize_all = "snake_case")]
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
    pub const ALL: [Rejection; Rejection::COUNT] = variant_array(Rejection::VARIANTS);

    /// The name in report.json.
    pub fn as_str(self) -> &'static str {
        self.into()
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

/// Samples refused (or clamped) by reason: report.json's `rejected.<role>`, an object with
/// every reason's name as a key, in code order.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RejectionCounts([u64; Rejection::COUNT]);

impl RejectionCounts {
    /// The count of `reason`.
    pub fn get(&self, reason: Rejection) -> u64 {
        self.0[reason as usize]
    }

    /// Sets the count of `reason` (a reader filing a reported tally).
    pub fn set(&mut self, reason: Rejection, count: u64) {
        self.0[reason as usize] = count;
    }

    /// Counts one more of `reason`; returns the new count.
    pub fn count(&mut self, reason: Rejection) -> u64 {
        let slot = &mut self.0[reason as usize];
        *slot += 1;
        *slot
    }

    /// Every sample counted.
    pub fn total(&self) -> u64 {
        self.0.iter().sum()
    }
}

impl Serialize for RejectionCounts {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(Rejection::COUNT))?;
        for reason in Rejection::ALL {
            map.serialize_entry(reason.as_str(), &self.get(reason))?;
        }
        map.end()
    }
}

/// As a derived struct reads it: every reason required once, other keys ignored.
impl<'de> Deserialize<'de> for RejectionCounts {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Counts;

        impl<'de> Visitor<'de> for Counts {
            type Value = RejectionCounts;

            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("struct RejectionCounts")
            }

            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                let mut counts = [None; Rejection::COUNT];
                while let Some(key) = map.next_key::<std::borrow::Cow<'de, str>>()? {
                    let Ok(reason) = key.parse::<Rejection>() else {
                        map.next_value::<de::IgnoredAny>()?;
                        continue;
                    };
                    let slot = &mut counts[reason as usize];
                    if slot.is_some() {
                        return Err(de::Error::duplicate_field(reason.as_str()));
                    }
                    *slot = Some(map.next_value()?);
                }
                let mut read = RejectionCounts::default();
                for reason in Rejection::ALL {
                    let count = counts[reason as usize]
                        .ok_or_else(|| de::Error::missing_field(reason.as_str()))?;
                    read.set(reason, count);
                }
                Ok(read)
            }
        }

        deserializer.deserialize_map(Counts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejection_codes_round_trip() {
        for r in Rejection::ALL {
            assert_eq!(Rejection::try_from(r as u32), Ok(r));
        }
        assert!(Rejection::try_from(6).is_err());
    }

    #[test]
    fn counts_read_and_write_as_report_json_has_them() {
        let mut counts = RejectionCounts::default();
        counts.set(Rejection::StaleState, 7);
        assert_eq!(counts.count(Rejection::RepeatedSeq), 1);
        let text = serde_json::to_string(&counts).unwrap();
        assert_eq!(
            text,
            r#"{"foreign":0,"non_finite":0,"beyond_limits":0,"stale_state":7,"future_state":0,"repeated_seq":1}"#
        );
        assert_eq!(
            serde_json::from_str::<RejectionCounts>(&text).unwrap(),
            counts
        );
        assert_eq!(counts.total(), 8);
        let extra = text.replace("{", r#"{"newer_reason":3,"#);
        assert_eq!(
            serde_json::from_str::<RejectionCounts>(&extra).unwrap(),
            counts
        );
        let missing = text.replace(r#""foreign":0,"#, "");
        let err = serde_json::from_str::<RejectionCounts>(&missing).unwrap_err();
        assert!(err.to_string().contains("missing field `foreign`"), "{err}");
        let twice = text.replace("{", r#"{"foreign":1,"#);
        let err = serde_json::from_str::<RejectionCounts>(&twice).unwrap_err();
        assert!(
            err.to_string().contains("duplicate field `foreign`"),
            "{err}"
        );
    }
}
