//! The model uncertainty that sweeps and robust tuning draw from: which numbers of a scenario
//! vary, and how.
//!
//! A spec is a TOML file (docs/SWEEPS.md), or the shorthands `--uncertainty PCT` (every plant
//! parameter uniform within ±PCT %) and `--delay-ms MS` (a fixed torque delay on every draw).
//! Draw `i` of seed `s` is a pure function of (spec, nominal scenario, s, i), and each quantity
//! takes its random numbers from its own stretch of the draw's stream: the same draw comes out
//! whatever the thread count, the shard or the other quantities of the spec.

use contract::config::parse_toml;
use contract::faults::{Fault, MAX_TORQUE_DELAY_S};
use contract::{ConfigError, DisturbanceSpec, FieldError, ModelParameters, Scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

/// A normal draw is clamped at this many standard deviations, so that a parameter that must
/// stay positive can be checked to stay so.
pub const NORMAL_CLAMP_SIGMAS: f64 = 3.0;

/// The shape of a relative spread.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Spread {
    #[default]
    Uniform,
    Normal,
}

/// How one number of the model is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Quantity {
    /// Always this value (TOML: a bare number).
    Fixed(f64),
    /// The scenario's value × (1 + δ): δ uniform within ±pct %, or normal with σ = pct %
    /// (TOML: `{ pct = 20 }`, `{ pct = 5, dist = "normal" }`).
    Relative { pct: f64, spread: Spread },
    /// Uniform on [min, max] (TOML: `{ min = 0.0, max = 0.02 }`).
    Uniform { min: f64, max: f64 },
    /// Normal(mean, std) (TOML: `{ mean = 0.01, std = 0.002 }`).
    Normal { mean: f64, std: f64 },
}

impl fmt::Display for Quantity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Quantity::Fixed(v) => write!(f, "{v}"),
            Quantity::Relative {
                pct,
                spread: Spread::Uniform,
            } => write!(f, "±{pct} % uniform"),
            Quantity::Relative {
                pct,
                spread: Spread::Normal,
            } => write!(f, "σ = {pct} % normal"),
            Quantity::Uniform { min, max } => write!(f, "uniform on [{min}, {max}]"),
            Quantity::Normal { mean, std } => write!(f, "normal ({mean}, σ = {std})"),
        }
    }
}

/// The table form of a [`Quantity`], as written in TOML.
#[derive(Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct QuantityTable {
    #[serde(skip_serializing_if = "Option::is_none")]
    pct: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    dist: Option<Spread>,
    #[serde(skip_serializing_if = "Option::is_none")]
    min: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    max: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    mean: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    std: Option<f64>,
}

impl QuantityTable {
    fn quantity(self) -> Result<Quantity, String> {
        let dist = self.dist;
        match self {
            QuantityTable {
                pct: Some(pct),
                min: None,
                max: None,
                mean: None,
                std: None,
                ..
            } => Ok(Quantity::Relative {
                pct,
                spread: dist.unwrap_or_default(),
            }),
            QuantityTable {
                pct: None,
                min: Some(min),
                max: Some(max),
                mean: None,
                std: None,
                dist: None | Some(Spread::Uniform),
            } => Ok(Quantity::Uniform { min, max }),
            QuantityTable {
                pct: None,
                min: None,
                max: None,
                mean: Some(mean),
                std: Some(std),
                dist: None | Some(Spread::Normal),
            } => Ok(Quantity::Normal { mean, std }),
            _ => Err("give a number, { pct [, dist] }, { min, max } or { mean, std }".into()),
        }
    }
}

impl Serialize for Quantity {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let table = match *self {
            Quantity::Fixed(value) => return serializer.serialize_f64(value),
            Quantity::Relative { pct, spread } => QuantityTable {
                pct: Some(pct),
                dist: Some(spread),
                ..Default::default()
            },
            Quantity::Uniform { min, max } => QuantityTable {
                min: Some(min),
                max: Some(max),
                ..Default::default()
            },
            Quantity::Normal { mean, std } => QuantityTable {
                mean: Some(mean),
                std: Some(std),
                ..Default::default()
            },
        };
        table.serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Quantity {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct QuantityVisitor;
        impl<'de> Visitor<'de> for QuantityVisitor {
            type Value = Quantity;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number, { pct [, dist] }, { min, max } or { mean, std }")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Quantity, E> {
                Ok(Quantity::Fixed(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Quantity, E> {
                Ok(Quantity::Fixed(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Quantity, E> {
                Ok(Quantity::Fixed(v as f64))
            }
            fn visit_map<M: MapAccess<'de>>(self, map: M) -> Result<Quantity, M::Error> {
                let table = QuantityTable::deserialize(de::value::MapAccessDeserializer::new(map))?;
                table.quantity().map_err(de::Error::custom)
            }
        }
        deserializer.deserialize_any(QuantityVisitor)
    }
}

/// What values a quantity may take, for the checks of [`Quantity::validate`].
#[derive(Debug, Clone, Copy)]
struct Support {
    /// The scenario's value, which a relative spread scales.
    nominal: f64,
    /// Draws must stay above this (strictly, when `strict`).
    lower: f64,
    strict: bool,
    upper: f64,
}

impl Quantity {
    /// The smallest and largest value this quantity can draw.
    fn range(&self, nominal: f64) -> (f64, f64) {
        match *self {
            Quantity::Fixed(v) => (v, v),
            Quantity::Relative { pct, spread } => {
                let width = match spread {
                    Spread::Uniform => pct / 100.0,
                    Spread::Normal => NORMAL_CLAMP_SIGMAS * pct / 100.0,
                };
                let (a, b) = (nominal * (1.0 - width), nominal * (1.0 + width));
                (a.min(b), a.max(b))
            }
            Quantity::Uniform { min, max } => (min, max),
            Quantity::Normal { mean, std } => (
                mean - NORMAL_CLAMP_SIGMAS * std,
                mean + NORMAL_CLAMP_SIGMAS * std,
            ),
        }
    }

    fn validate(&self, support: Support) -> Result<(), FieldError> {
        let numbers: &[(&str, f64)] = match self {
            Quantity::Fixed(v) => &[("", *v)],
            Quantity::Relative { pct, .. } => &[("pct", *pct)],
            Quantity::Uniform { min, max } => &[("min", *min), ("max", *max)],
            Quantity::Normal { mean, std } => &[("mean", *mean), ("std", *std)],
        };
        for (field, v) in numbers {
            if !v.is_finite() {
                return Err(FieldError::new(
                    *field,
                    format!("is {v}; it must be finite"),
                ));
            }
        }
        match *self {
            Quantity::Relative { pct, .. } => {
                if pct < 0.0 {
                    return Err(FieldError::new("pct", format!("is {pct}; it must be >= 0")));
                }
                if support.nominal == 0.0 {
                    return Err(FieldError::new(
                        "pct",
                        "is relative to the scenario's value, which is 0 here; give { min, max } or { mean, std }",
                    ));
                }
            }
            Quantity::Uniform { min, max } if min > max => {
                return Err(FieldError::new(
                    "max",
                    format!("is {max}; it must be >= min = {min}"),
                ));
            }
            Quantity::Normal { std, .. } if std < 0.0 => {
                return Err(FieldError::new("std", format!("is {std}; it must be >= 0")));
            }
            _ => {}
        }
        let (lo, hi) = self.range(support.nominal);
        let below = if support.strict {
            lo <= support.lower
        } else {
            lo < support.lower
        };
        if below || hi > support.upper {
            let lower = if support.strict { "(" } else { "[" };
            let normal = if matches!(
                self,
                Quantity::Normal { .. }
                    | Quantity::Relative {
                        spread: Spread::Normal,
                        ..
                    }
            ) {
                format!(" (a normal draw is clamped at ±{NORMAL_CLAMP_SIGMAS}σ)")
            } else {
                String::new()
            };
            return Err(FieldError::new(
                "",
                format!(
                    "draws [{lo}, {hi}]{normal}, outside the allowed {lower}{}, {}]",
                    support.lower, support.upper
                ),
            ));
        }
        Ok(())
    }

    /// One draw from `rng`; `nominal` is the scenario's value.
    fn sample(&self, nominal: f64, rng: &mut ChaCha8Rng) -> f64 {
        let clamped_normal = |rng: &mut ChaCha8Rng| -> f64 {
            let z: f64 = StandardNormal.sample(rng);
            z.clamp(-NORMAL_CLAMP_SIGMAS, NORMAL_CLAMP_SIGMAS)
        };
        match *self {
            Quantity::Fixed(v) => v,
            Quantity::Relative { pct, spread } => {
                let delta = match spread {
                    Spread::Uniform => rng.gen_range(-1.0..=1.0) * pct / 100.0,
                    Spread::Normal => clamped_normal(rng) * pct / 100.0,
                };
                nominal * (1.0 + delta)
            }
            Quantity::Uniform { min, max } => {
                if min == max {
                    min
                } else {
                    rng.gen_range(min..=max)
                }
            }
            Quantity::Normal { mean, std } => mean + std * clamped_normal(rng),
        }
    }
}

/// Plant parameters of Tab. 1 (relative spreads scale the scenario's values).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantUncertainty {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mass: Option<Quantity>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inertia_body: Option<Quantity>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inertia_wheel: Option<Quantity>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wheelbase: Option<Quantity>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wheel_radius: Option<Quantity>,
}

/// Factors on the scenario's disturbances (nominal 1).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceUncertainty {
    /// Multiplies every disturbance term's size (gain, value, slope, noise σ).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<Quantity>,
    /// Multiplies ω of the paper's disturbance (eq. 43).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frequency: Option<Quantity>,
}

/// What the controller's sensors add to the true [v, ψ̇] (nominal 0).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorUncertainty {
    /// σ of Gaussian noise on v (m/s), drawn per period.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_std_v: Option<Quantity>,
    /// σ of Gaussian noise on ψ̇ (rad/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise_std_psi_dot: Option<Quantity>,
    /// A constant offset on v (m/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bias_v: Option<Quantity>,
    /// A constant offset on ψ̇ (rad/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bias_psi_dot: Option<Quantity>,
}

/// The actuators (nominal 0).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorUncertainty {
    /// The torque arrives this late (ms), rounded to whole periods by the plant.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delay_ms: Option<Quantity>,
}

/// Offsets added to the scenario's initial state (nominal 0).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialUncertainty {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x: Option<Quantity>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub y: Option<Quantity>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta: Option<Quantity>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub psi: Option<Quantity>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub v: Option<Quantity>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub psi_dot: Option<Quantity>,
}

/// Everything a sweep may draw. Left out, a number keeps the scenario's value.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UncertaintySpec {
    pub plant: PlantUncertainty,
    pub disturbance: DisturbanceUncertainty,
    pub sensor: SensorUncertainty,
    pub actuator: ActuatorUncertainty,
    pub initial: InitialUncertainty,
}

/// Where a quantity lives, what bounds it, and where its random numbers come from.
struct Slot {
    /// The dotted TOML path, also the key of a draw's values.
    name: &'static str,
    /// Its own stretch of the draw's ChaCha stream (word position = slot × 2¹⁶).
    stream_slot: u128,
    support: Support,
}

/// A draw of one spec: the drawn values by dotted name, and the scenario they make.
#[derive(Debug, Clone, PartialEq)]
pub struct Draw {
    pub index: u64,
    pub values: BTreeMap<String, f64>,
    pub scenario: Scenario,
}

/// The stream slot that seeds a draw's sensor noise.
const NOISE_SEED_SLOT: u128 = 63;

impl UncertaintySpec {
    /// Every plant parameter uniform within ±`pct` % (`--uncertainty PCT`).
    pub fn plant_percent(pct: f64) -> Self {
        let q = Some(Quantity::Relative {
            pct,
            spread: Spread::Uniform,
        });
        Self {
            plant: PlantUncertainty {
                mass: q,
                inertia_body: q,
                inertia_wheel: q,
                wheelbase: q,
                wheel_radius: q,
            },
            ..Default::default()
        }
    }

    /// The quantities the spec sets, by dotted name, in slot order.
    pub fn entries(&self, nominal: &Scenario) -> Vec<(&'static str, Quantity)> {
        self.quantities(nominal)
            .into_iter()
            .map(|(q, slot)| (slot.name, q))
            .collect()
    }

    /// Reads a spec file; errors name the file and the field.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|err| ConfigError::new(&file, "", format!("cannot read file: {err}")))?;
        parse_toml(&file, &text)
    }

    /// The spec in a few words, for a plot's title: a section whose every quantity is drawn
    /// alike is named once (`plant ±20 % uniform`), the others quantity by quantity, and a
    /// quantity in ms says so after its value (`actuator.delay 3 ms`).
    pub fn brief(&self, nominal: &Scenario) -> String {
        let all = self.all_quantities(nominal);
        let mut parts: Vec<String> = Vec::new();
        let mut i = 0;
        while i < all.len() {
            let section = section_of(all[i].0);
            let end = (i..all.len())
                .find(|&j| section_of(all[j].0) != section)
                .unwrap_or(all.len());
            let members = &all[i..end];
            let first = members[0].1;
            if first.is_some() && members.len() > 1 && members.iter().all(|m| m.1 == first) {
                parts.push(format!("{section} {}", brief_quantity(members[0].0, first)));
            } else {
                parts.extend(
                    members
                        .iter()
                        .filter_map(|(name, q)| q.map(|q| brief_entry(name, q))),
                );
            }
            i = end;
        }
        if parts.is_empty() {
            "none (every draw is the scenario)".into()
        } else {
            parts.join(", ")
        }
    }

    /// Every quantity a spec can set, set or not, in slot order.
    fn all_quantities(&self, nominal: &Scenario) -> Vec<(&'static str, Option<Quantity>)> {
        self.slots(nominal)
            .into_iter()
            .map(|(name, q, _)| (name, q))
            .collect()
    }

    /// The quantities the spec sets, in slot order, each with its slot.
    fn quantities(&self, nominal: &Scenario) -> Vec<(Quantity, Slot)> {
        self.slots(nominal)
            .into_iter()
            .enumerate()
            .filter_map(|(i, (name, q, support))| {
                q.map(|q| {
                    (
                        q,
                        Slot {
                            name,
                            stream_slot: i as u128,
                            support,
                        },
                    )
                })
            })
            .collect()
    }

    /// Every slot: its dotted name, the spec's quantity there, and what bounds it.
    fn slots(&self, nominal: &Scenario) -> [(&'static str, Option<Quantity>, Support); 18] {
        let p = &nominal.plant;
        let positive = |nominal: f64| Support {
            nominal,
            lower: 0.0,
            strict: true,
            upper: f64::INFINITY,
        };
        let non_negative = |upper: f64| Support {
            nominal: 0.0,
            lower: 0.0,
            strict: false,
            upper,
        };
        let any = Support {
            nominal: 0.0,
            lower: f64::NEG_INFINITY,
            strict: false,
            upper: f64::INFINITY,
        };
        let factor = Support {
            nominal: 1.0,
            ..any
        };
        // Initial-state entries are offsets added to the scenario's state, so their nominal is
        // 0 (and a relative spread of them is refused).
        let entries: [(&'static str, Option<Quantity>, Support); 18] = [
            ("plant.mass", self.plant.mass, positive(p.mass)),
            (
                "plant.inertia_body",
                self.plant.inertia_body,
                positive(p.inertia_body),
            ),
            (
                "plant.inertia_wheel",
                self.plant.inertia_wheel,
                positive(p.inertia_wheel),
            ),
            (
                "plant.wheelbase",
                self.plant.wheelbase,
                positive(p.wheelbase),
            ),
            (
                "plant.wheel_radius",
                self.plant.wheel_radius,
                positive(p.wheel_radius),
            ),
            ("disturbance.amplitude", self.disturbance.amplitude, factor),
            ("disturbance.frequency", self.disturbance.frequency, factor),
            (
                "sensor.noise_std_v",
                self.sensor.noise_std_v,
                non_negative(f64::INFINITY),
            ),
            (
                "sensor.noise_std_psi_dot",
                self.sensor.noise_std_psi_dot,
                non_negative(f64::INFINITY),
            ),
            ("sensor.bias_v", self.sensor.bias_v, any),
            ("sensor.bias_psi_dot", self.sensor.bias_psi_dot, any),
            (
                "actuator.delay_ms",
                self.actuator.delay_ms,
                non_negative(MAX_TORQUE_DELAY_S * 1e3),
            ),
            ("initial.x", self.initial.x, any),
            ("initial.y", self.initial.y, any),
            ("initial.theta", self.initial.theta, any),
            ("initial.psi", self.initial.psi, any),
            ("initial.v", self.initial.v, any),
            ("initial.psi_dot", self.initial.psi_dot, any),
        ];
        entries
    }

    /// Refuses quantities that could draw an impossible model (a mass ≤ 0, a negative σ, a
    /// delay beyond what the plant buffers); errors name `plant.mass.pct` and the like.
    pub fn validate(&self, nominal: &Scenario) -> Result<(), FieldError> {
        for (q, slot) in self.quantities(nominal) {
            q.validate(slot.support).map_err(|e| e.within(slot.name))?;
        }
        Ok(())
    }

    /// Draws `indices` of `seed`, each a scenario that validates; errors name `draw i.field`.
    pub fn draws(
        &self,
        nominal: &Scenario,
        seed: u64,
        indices: impl IntoIterator<Item = u64>,
    ) -> Result<Vec<Draw>, FieldError> {
        indices
            .into_iter()
            .map(|i| {
                let draw = self.draw(nominal, seed, i);
                draw.scenario
                    .validate()
                    .map_err(|e| e.within(&format!("draw {i}")))?;
                Ok(draw)
            })
            .collect()
    }

    /// Draw `index` of `seed`.
    pub fn draw(&self, nominal: &Scenario, seed: u64, index: u64) -> Draw {
        let mut values = BTreeMap::new();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(index);
        for (q, slot) in self.quantities(nominal) {
            rng.set_word_pos(slot.stream_slot << 16);
            values.insert(
                slot.name.to_string(),
                q.sample(slot.support.nominal, &mut rng),
            );
        }
        rng.set_word_pos(NOISE_SEED_SLOT << 16);
        // 63 bits: the worst draw is written as a scenario file, and a TOML integer is an i64.
        let noise_seed: u64 = rng.gen::<u64>() >> 1;
        let scenario = apply(nominal, &values, noise_seed, index);
        Draw {
            index,
            values,
            scenario,
        }
    }
}

/// `plant` of `plant.mass`.
fn section_of(name: &str) -> &str {
    name.split_once('.').map_or(name, |(section, _)| section)
}

/// One quantity for [`UncertaintySpec::brief`]: `actuator.delay_ms` reads `actuator.delay 3 ms`.
fn brief_entry(name: &str, q: Quantity) -> String {
    let shown = name.strip_suffix("_ms").unwrap_or(name);
    format!("{shown} {}", brief_quantity(name, Some(q)))
}

/// A quantity's value with the unit its name ends in (`_ms`); a relative spread has none.
fn brief_quantity(name: &str, q: Option<Quantity>) -> String {
    let Some(q) = q else {
        return String::new();
    };
    let unit = if name.ends_with("_ms") { " ms" } else { "" };
    match q {
        Quantity::Relative { .. } => q.to_string(),
        _ => format!("{q}{unit}"),
    }
}

/// The scenario of one draw: `values` by dotted name (as [`UncertaintySpec::draw`] makes them).
fn apply(
    nominal: &Scenario,
    values: &BTreeMap<String, f64>,
    noise_seed: u64,
    index: u64,
) -> Scenario {
    let get = |name: &str| values.get(name).copied();
    let mut s = nominal.clone();
    // The law keeps the model it had: a drawn parameter is the plant's error, not the law's.
    let drawn_plant = values.keys().any(|name| name.starts_with("plant."));
    if drawn_plant && s.model.is_none() {
        s.model = Some(ModelParameters::of(&s.plant));
    }
    let p = &mut s.plant;
    for (name, field) in [
        ("plant.mass", &mut p.mass),
        ("plant.inertia_body", &mut p.inertia_body),
        ("plant.inertia_wheel", &mut p.inertia_wheel),
        ("plant.wheelbase", &mut p.wheelbase),
        ("plant.wheel_radius", &mut p.wheel_radius),
    ] {
        if let Some(v) = get(name) {
            *field = v;
        }
    }
    let amplitude = get("disturbance.amplitude").unwrap_or(1.0);
    let frequency = get("disturbance.frequency").unwrap_or(1.0);
    for term in &mut s.disturbance {
        let scale = |x: &mut [f64; 2]| {
            x[0] *= amplitude;
            x[1] *= amplitude;
        };
        match term {
            DisturbanceSpec::Paper { gain, omega } => {
                scale(gain);
                *omega *= frequency;
            }
            DisturbanceSpec::Step { value, .. } | DisturbanceSpec::Impulse { value, .. } => {
                scale(value)
            }
            DisturbanceSpec::Ramp { slope, .. } => scale(slope),
            DisturbanceSpec::Noise { std, .. } => {
                std[0] *= amplitude.abs();
                std[1] *= amplitude.abs();
            }
        }
    }
    let noise = [
        get("sensor.noise_std_v").unwrap_or(0.0),
        get("sensor.noise_std_psi_dot").unwrap_or(0.0),
    ];
    if noise != [0.0; 2] {
        s.fault.push(Fault::SensorNoise {
            at_s: 0.0,
            std: noise,
            seed: noise_seed,
            duration_s: None,
        });
    }
    let bias = [
        get("sensor.bias_v").unwrap_or(0.0),
        get("sensor.bias_psi_dot").unwrap_or(0.0),
    ];
    if bias != [0.0; 2] {
        s.fault.push(Fault::SensorBias {
            at_s: 0.0,
            value: bias,
            duration_s: None,
        });
    }
    if let Some(ms) = get("actuator.delay_ms").filter(|ms| *ms > 0.0) {
        s.fault.push(Fault::DelayTorque {
            at_s: 0.0,
            delay_s: ms * 1e-3,
            duration_s: s.duration_s,
        });
    }
    for (i, name) in ["initial.x", "initial.y", "initial.theta", "initial.psi"]
        .iter()
        .enumerate()
    {
        if let Some(v) = get(name) {
            s.initial.q[i] += v;
        }
    }
    for (i, name) in ["initial.v", "initial.psi_dot"].iter().enumerate() {
        if let Some(v) = get(name) {
            s.initial.v[i] += v;
        }
    }
    if !values.is_empty() {
        s.name = format!("{}-draw-{index}", nominal.name);
        s.description = format!("{} with draw {index} of a sweep", nominal.name);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A spec that sets every quantity, each away from the scenario's value.
    fn everything() -> UncertaintySpec {
        let r = Some(Quantity::Relative {
            pct: 10.0,
            spread: Spread::Uniform,
        });
        let off = Some(Quantity::Uniform {
            min: 0.01,
            max: 0.02,
        });
        UncertaintySpec {
            plant: PlantUncertainty {
                mass: r,
                inertia_body: r,
                inertia_wheel: r,
                wheelbase: r,
                wheel_radius: r,
            },
            disturbance: DisturbanceUncertainty {
                amplitude: Some(Quantity::Fixed(2.0)),
                frequency: Some(Quantity::Fixed(3.0)),
            },
            sensor: SensorUncertainty {
                noise_std_v: off,
                noise_std_psi_dot: off,
                bias_v: off,
                bias_psi_dot: off,
            },
            actuator: ActuatorUncertainty {
                delay_ms: Some(Quantity::Fixed(3.0)),
            },
            initial: InitialUncertainty {
                x: off,
                y: off,
                theta: off,
                psi: off,
                v: off,
                psi_dot: off,
            },
        }
    }

    #[test]
    fn the_brief_names_a_section_drawn_alike_once() {
        let nominal = Scenario::resolve("slalom-disturbed").unwrap();
        assert_eq!(
            everything().brief(&nominal),
            "plant ±10 % uniform, disturbance.amplitude 2, disturbance.frequency 3, \
             sensor uniform on [0.01, 0.02], actuator.delay 3 ms, initial uniform on [0.01, 0.02]"
        );
        let mut some = UncertaintySpec::plant_percent(20.0);
        some.plant.mass = Some(Quantity::Normal {
            mean: 30.0,
            std: 2.0,
        });
        some.actuator.delay_ms = Some(Quantity::Uniform { min: 0.0, max: 4.0 });
        assert_eq!(
            some.brief(&nominal),
            "plant.mass normal (30, σ = 2), plant.inertia_body ±20 % uniform, \
             plant.inertia_wheel ±20 % uniform, plant.wheelbase ±20 % uniform, \
             plant.wheel_radius ±20 % uniform, actuator.delay uniform on [0, 4] ms"
        );
    }

    #[test]
    fn every_quantity_of_the_spec_reaches_the_drawn_scenario() {
        let nominal = Scenario::resolve("slalom-disturbed").unwrap();
        let spec = everything();
        spec.validate(&nominal).unwrap();
        let draw = spec.draw(&nominal, 1, 0);
        assert_eq!(draw.values.len(), spec.entries(&nominal).len());
        let (n, s) = (&nominal, &draw.scenario);
        let v = |name: &str| draw.values[name];
        assert_eq!(s.plant.mass, v("plant.mass"));
        assert_eq!(s.plant.inertia_body, v("plant.inertia_body"));
        assert_eq!(s.plant.inertia_wheel, v("plant.inertia_wheel"));
        assert_eq!(s.plant.wheelbase, v("plant.wheelbase"));
        assert_eq!(s.plant.wheel_radius, v("plant.wheel_radius"));
        assert_ne!(s.plant.mass, n.plant.mass);
        // The plant is drawn, the law's model stays the nominal one.
        assert_eq!(s.model, Some(ModelParameters::of(&n.plant)));
        assert_eq!(s.modelled_plant(), n.plant);
        let DisturbanceSpec::Paper { gain, omega } = s.disturbance[0] else {
            panic!("{:?}", s.disturbance)
        };
        assert_eq!((gain, omega), ([2.0, 2.0], 3.0 * std::f64::consts::PI));
        for i in 0..5 {
            let name = ["initial.x", "initial.y", "initial.theta", "initial.psi"].get(i);
            if let Some(name) = name {
                assert_eq!(s.initial.q[i], n.initial.q[i] + v(name), "{name}");
            }
        }
        assert_eq!(s.initial.v[0], n.initial.v[0] + v("initial.v"));
        assert_eq!(s.initial.v[1], n.initial.v[1] + v("initial.psi_dot"));
        let faults: Vec<&str> = s.fault.iter().map(|f| f.name()).collect();
        assert_eq!(faults, ["sensor-noise", "sensor-bias", "delay-torque"]);
        assert!(s
            .fault
            .iter()
            .any(|f| matches!(f, Fault::SensorNoise { std, .. }
            if *std == [v("sensor.noise_std_v"), v("sensor.noise_std_psi_dot")])));
        assert!(s
            .fault
            .iter()
            .any(|f| matches!(f, Fault::SensorBias { value, .. }
            if *value == [v("sensor.bias_v"), v("sensor.bias_psi_dot")])));
        s.validate().unwrap();
    }

    /// A sweep writes its worst draws as scenario files: every draw, sensor noise and all,
    /// writes as TOML and reads back as the same scenario.
    #[test]
    fn every_draw_round_trips_through_a_scenario_file() {
        let nominal = Scenario::resolve("slalom-disturbed").unwrap();
        let spec = everything();
        for index in 0..64 {
            let drawn = spec.draw(&nominal, 1, index).scenario;
            let text = toml::to_string(&drawn).unwrap_or_else(|e| panic!("draw {index}: {e}"));
            assert_eq!(
                Scenario::parse("draw", &text).unwrap(),
                drawn,
                "draw {index}"
            );
        }
    }

    #[test]
    fn initial_offsets_take_no_relative_spread() {
        let mut nominal = Scenario::resolve("slalom").unwrap();
        nominal.initial.v = [0.5, 0.0];
        let mut spec = UncertaintySpec::default();
        spec.initial.v = Some(Quantity::Relative {
            pct: 10.0,
            spread: Spread::Uniform,
        });
        let err = spec.validate(&nominal).unwrap_err();
        assert_eq!(err.field, "initial.v.pct");
    }
}
