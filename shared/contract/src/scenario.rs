//! Scenarios (docs/DESIGN.md §3): references, plant options, disturbances, horizon.
//!
//! The four shipped scenarios are TOML files embedded in the binary; wherever a name is accepted,
//! a path to a user's own file works too.

use crate::config::{
    load_toml, parse_toml, require_finite, require_non_negative, require_positive, ConfigError,
    FieldError,
};
use crate::faults::{sort_by_time, validate_faults, Fault, FaultMonitor};
use crate::metrics::MetricsAccumulator;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The scenarios shipped with the product, by name.
pub const BUILTIN_SCENARIOS: [(&str, &str); 4] = [
    ("paper", include_str!("../../scenarios/paper.toml")),
    (
        "paper-disturbed",
        include_str!("../../scenarios/paper-disturbed.toml"),
    ),
    ("slalom", include_str!("../../scenarios/slalom.toml")),
    (
        "slalom-disturbed",
        include_str!("../../scenarios/slalom-disturbed.toml"),
    ),
];

/// A reference or disturbance signal of time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Signal {
    /// `value`.
    Constant { value: f64 },
    /// `offset + amplitude · cos(omega · t + phase)`.
    Cosine {
        amplitude: f64,
        omega: f64,
        #[serde(default)]
        phase: f64,
        #[serde(default)]
        offset: f64,
    },
}

impl Signal {
    #[inline]
    pub fn value(&self, t: f64) -> f64 {
        match *self {
            Signal::Constant { value } => value,
            Signal::Cosine {
                amplitude,
                omega,
                phase,
                offset,
            } => offset + amplitude * (omega * t + phase).cos(),
        }
    }

    /// [`value`](Self::value) and the derivative at t, from one `sin_cos` of ωt + φ: its
    /// cosine has the bits of `cos` (glibc's sincos is its sin and its cos), so the value is
    /// [`value`](Self::value)'s, at one libm call a period for both.
    #[inline]
    pub fn value_and_derivative(&self, t: f64) -> (f64, f64) {
        match *self {
            Signal::Constant { value } => (value, 0.0),
            Signal::Cosine {
                amplitude,
                omega,
                phase,
                offset,
            } => {
                let (sin, cos) = (omega * t + phase).sin_cos();
                (offset + amplitude * cos, -amplitude * omega * sin)
            }
        }
    }

    /// The signal's kind and parameters as bits: two signals with the same bits give the same
    /// bits at every t (`==` takes −0 for +0, which a sine does not).
    pub fn bits(&self) -> [u64; 5] {
        match *self {
            Signal::Constant { value } => [0, value.to_bits(), 0, 0, 0],
            Signal::Cosine {
                amplitude,
                omega,
                phase,
                offset,
            } => [
                1,
                amplitude.to_bits(),
                omega.to_bits(),
                phase.to_bits(),
                offset.to_bits(),
            ],
        }
    }

    /// The size of the signal, used for the 2 % settling band and the fuzzy input scale.
    pub fn scale(&self) -> f64 {
        match *self {
            Signal::Constant { value } => value.abs(),
            Signal::Cosine {
                amplitude, offset, ..
            } => offset.abs() + amplitude.abs(),
        }
    }

    pub fn constant_value(&self) -> Option<f64> {
        match *self {
            Signal::Constant { value } => Some(value),
            Signal::Cosine { .. } => None,
        }
    }

    fn validate(&self) -> Result<(), FieldError> {
        match *self {
            Signal::Constant { value } => require_finite("value", value),
            Signal::Cosine {
                amplitude,
                omega,
                phase,
                offset,
            } => {
                require_finite("amplitude", amplitude)?;
                require_finite("omega", omega)?;
                require_finite("phase", phase)?;
                require_finite("offset", offset)
            }
        }
    }
}

/// The desired velocities V_d = [v_d, ψ̇_d].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reference {
    pub v: Signal,
    pub psi_dot: Signal,
}

impl Reference {
    #[inline]
    pub fn value(&self, t: f64) -> [f64; 2] {
        [self.v.value(t), self.psi_dot.value(t)]
    }

    /// V_d and V̇_d at t ([`Signal::value_and_derivative`]).
    #[inline]
    pub fn value_and_derivative(&self, t: f64) -> ([f64; 2], [f64; 2]) {
        let (v, v_dot) = self.v.value_and_derivative(t);
        let (psi_dot, psi_ddot) = self.psi_dot.value_and_derivative(t);
        ([v, psi_dot], [v_dot, psi_ddot])
    }

    /// Whether `other` gives the same bits at every t ([`Signal::bits`]).
    #[inline]
    pub fn same_bits(&self, other: &Reference) -> bool {
        // Word by word without short cuts: `==` on the arrays called memcmp, 7 % of a batched
        // period.
        let same =
            |a: [u64; 5], b: [u64; 5]| a.iter().zip(&b).fold(true, |ok, (x, y)| ok & (x == y));
        same(self.v.bits(), other.v.bits()) & same(self.psi_dot.bits(), other.psi_dot.bits())
    }

    pub fn scale(&self) -> [f64; 2] {
        [self.v.scale(), self.psi_dot.scale()]
    }
}

/// Robot parameters (Tab. 1) and the plant's options.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantOptions {
    /// I_θ (kg m²).
    pub inertia_body: f64,
    /// I_w (kg m²).
    pub inertia_wheel: f64,
    /// m (kg).
    pub mass: f64,
    /// d (m), distance between front and rear wheels.
    pub wheelbase: f64,
    /// a (m): not given by the paper.
    pub wheel_radius: f64,
    /// The run ends `singular` when ψ comes this close to π/2 + nπ (rad).
    pub singularity_margin: f64,
    /// |ψ| ≤ steering_limit (rad), a hard stop; 0 means off.
    pub steering_limit: f64,
    /// |τ_i| ≤ torque_limit[i]; 0 means off for that channel.
    pub torque_limit: [f64; 2],
    /// |v| or |ψ̇| above this ends the run `diverged`.
    pub divergence_speed: f64,
}

impl Default for PlantOptions {
    fn default() -> Self {
        Self {
            inertia_body: 1.35,
            inertia_wheel: 5e-3,
            mass: 25.0,
            wheelbase: 0.2,
            wheel_radius: 0.1,
            singularity_margin: 0.05,
            steering_limit: 0.0,
            torque_limit: [0.0, 0.0],
            divergence_speed: 1.0e3,
        }
    }
}

impl PlantOptions {
    pub fn validate(&self) -> Result<(), FieldError> {
        ModelParameters::of(self).validate()?;
        require_positive("singularity_margin", self.singularity_margin)?;
        if self.singularity_margin >= std::f64::consts::FRAC_PI_2 {
            return Err(FieldError::new("singularity_margin", "must be below π/2"));
        }
        require_non_negative("steering_limit", self.steering_limit)?;
        if self.steering_limit >= std::f64::consts::FRAC_PI_2 - self.singularity_margin {
            return Err(FieldError::new(
                "steering_limit",
                "must stay below π/2 − singularity_margin (0 turns it off)",
            ));
        }
        require_non_negative("torque_limit[0]", self.torque_limit[0])?;
        require_non_negative("torque_limit[1]", self.torque_limit[1])?;
        require_positive("divergence_speed", self.divergence_speed)
    }
}

/// Tab. 1's parameters as the controller's law models them (the M, V_m and N of eq. 13 it
/// inverts in eq. 27), where they differ from the plant's: a sweep over model uncertainty draws
/// the plant's and leaves the law on the nominal ones.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelParameters {
    /// I_θ (kg m²).
    pub inertia_body: f64,
    /// I_w (kg m²).
    pub inertia_wheel: f64,
    /// m (kg).
    pub mass: f64,
    /// d (m).
    pub wheelbase: f64,
    /// a (m).
    pub wheel_radius: f64,
}

impl ModelParameters {
    /// The parameters of `plant`: a model that is exact.
    pub fn of(plant: &PlantOptions) -> Self {
        Self {
            inertia_body: plant.inertia_body,
            inertia_wheel: plant.inertia_wheel,
            mass: plant.mass,
            wheelbase: plant.wheelbase,
            wheel_radius: plant.wheel_radius,
        }
    }

    pub fn validate(&self) -> Result<(), FieldError> {
        require_positive("inertia_body", self.inertia_body)?;
        require_positive("inertia_wheel", self.inertia_wheel)?;
        require_positive("mass", self.mass)?;
        require_positive("wheelbase", self.wheelbase)?;
        require_positive("wheel_radius", self.wheel_radius)
    }
}

/// One additive disturbance d on the velocity dynamics (eq. 14, 42).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DisturbanceSpec {
    /// The paper's eq. 43: d = gain ∘ [sin ωt, cos ωt], with ω = π as the paper has it unless
    /// `omega` says otherwise (a sweep draws it).
    Paper {
        #[serde(default = "unit_gain")]
        gain: [f64; 2],
        #[serde(default = "paper_omega", skip_serializing_if = "is_paper_omega")]
        omega: f64,
    },
    /// d = value for t ≥ at_s (until until_s, if given).
    Step {
        at_s: f64,
        value: [f64; 2],
        #[serde(default)]
        until_s: Option<f64>,
    },
    /// A rectangular pulse of `value` over [at_s, at_s + duration_s).
    Impulse {
        at_s: f64,
        duration_s: f64,
        value: [f64; 2],
    },
    /// d = slope · (t − at_s) for t ≥ at_s (until until_s, if given).
    Ramp {
        at_s: f64,
        slope: [f64; 2],
        #[serde(default)]
        until_s: Option<f64>,
    },
    /// Zero-mean Gaussian, drawn once per control period and held, reproducible from the seed.
    Noise { std: [f64; 2], seed: u64 },
}

fn unit_gain() -> [f64; 2] {
    [1.0, 1.0]
}

/// ω of eq. 43 (rad/s).
pub const PAPER_OMEGA: f64 = std::f64::consts::PI;

fn paper_omega() -> f64 {
    PAPER_OMEGA
}

fn is_paper_omega(omega: &f64) -> bool {
    *omega == PAPER_OMEGA
}

impl DisturbanceSpec {
    /// The paper's disturbance (eq. 43) as written: unit gain, ω = π.
    pub const PAPER: DisturbanceSpec = DisturbanceSpec::Paper {
        gain: [1.0, 1.0],
        omega: PAPER_OMEGA,
    };
}

impl DisturbanceSpec {
    fn validate(&self, horizon: f64) -> Result<(), FieldError> {
        let pair = |name: &str, v: [f64; 2]| -> Result<(), FieldError> {
            require_finite(&format!("{name}[0]"), v[0])?;
            require_finite(&format!("{name}[1]"), v[1])
        };
        let time = |name: &str, t: f64| -> Result<(), FieldError> {
            require_non_negative(name, t)?;
            if t > horizon {
                return Err(FieldError::new(
                    name,
                    format!("is {t} s, outside the horizon of {horizon} s"),
                ));
            }
            Ok(())
        };
        match *self {
            DisturbanceSpec::Paper { gain, omega } => {
                pair("gain", gain)?;
                require_finite("omega", omega)
            }
            DisturbanceSpec::Step {
                at_s,
                value,
                until_s,
            } => {
                time("at_s", at_s)?;
                pair("value", value)?;
                check_until(at_s, until_s)
            }
            DisturbanceSpec::Impulse {
                at_s,
                duration_s,
                value,
            } => {
                time("at_s", at_s)?;
                require_positive("duration_s", duration_s)?;
                pair("value", value)
            }
            DisturbanceSpec::Ramp {
                at_s,
                slope,
                until_s,
            } => {
                time("at_s", at_s)?;
                pair("slope", slope)?;
                check_until(at_s, until_s)
            }
            DisturbanceSpec::Noise { std, .. } => {
                require_non_negative("std[0]", std[0])?;
                require_non_negative("std[1]", std[1])
            }
        }
    }
}

fn check_until(at_s: f64, until_s: Option<f64>) -> Result<(), FieldError> {
    if let Some(until) = until_s {
        require_finite("until_s", until)?;
        if until <= at_s {
            return Err(FieldError::new(
                "until_s",
                format!("is {until} s; it must be after at_s = {at_s} s"),
            ));
        }
    }
    Ok(())
}

/// Where the robot starts: q = [x, y, θ, ψ, φ] and V = [v, ψ̇].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialState {
    pub q: [f64; 5],
    pub v: [f64; 2],
}

/// A complete experiment: what to track, on which plant, under which disturbances, how long.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Horizon (s).
    pub duration_s: f64,
    /// Sampling period h (s).
    #[serde(default = "default_dt")]
    pub dt_s: f64,
    pub reference: Reference,
    #[serde(default)]
    pub initial: InitialState,
    #[serde(default)]
    pub plant: PlantOptions,
    /// The plant as the controller's law models it; absent, the law models it exactly.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<ModelParameters>,
    #[serde(default)]
    pub disturbance: Vec<DisturbanceSpec>,
    /// Faults injected during the run (see [`crate::faults`]), in time order once validated.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub fault: Vec<Fault>,
}

fn default_dt() -> f64 {
    1e-3
}

impl Scenario {
    /// Parses and validates a scenario; `file` names it in errors.
    pub fn parse(file: &str, text: &str) -> Result<Self, ConfigError> {
        let mut scenario: Scenario = parse_toml(file, text)?;
        scenario.validate().map_err(|e| e.in_file(file))?;
        sort_by_time(&mut scenario.fault);
        Ok(scenario)
    }

    /// A shipped scenario by name, or a TOML file by path.
    pub fn resolve(name_or_path: &str) -> Result<Self, ConfigError> {
        if let Some((_, text)) = BUILTIN_SCENARIOS.iter().find(|(n, _)| *n == name_or_path) {
            return Self::parse(&format!("<builtin scenario {name_or_path}>"), text);
        }
        let path = Path::new(name_or_path);
        if path.exists() || name_or_path.ends_with(".toml") || name_or_path.contains('/') {
            let mut scenario: Scenario = load_toml(path)?;
            scenario
                .validate()
                .map_err(|e| e.in_file(path.display().to_string()))?;
            sort_by_time(&mut scenario.fault);
            return Ok(scenario);
        }
        let names: Vec<&str> = BUILTIN_SCENARIOS.iter().map(|(n, _)| *n).collect();
        Err(ConfigError::new(
            name_or_path,
            "scenario",
            format!(
                "no such scenario or file; built-in scenarios: {}",
                names.join(", ")
            ),
        ))
    }

    /// Number of control periods in the horizon.
    pub fn cycles(&self) -> u64 {
        (self.duration_s / self.dt_s).round() as u64
    }

    pub fn validate(&self) -> Result<(), FieldError> {
        require_positive("duration_s", self.duration_s)?;
        require_positive("dt_s", self.dt_s)?;
        if self.dt_s > self.duration_s {
            return Err(FieldError::new("dt_s", "is longer than duration_s"));
        }
        self.reference
            .v
            .validate()
            .map_err(|e| e.within("reference.v"))?;
        self.reference
            .psi_dot
            .validate()
            .map_err(|e| e.within("reference.psi_dot"))?;
        for (i, v) in self.initial.q.iter().enumerate() {
            require_finite(&format!("initial.q[{i}]"), *v)?;
        }
        for (i, v) in self.initial.v.iter().enumerate() {
            require_finite(&format!("initial.v[{i}]"), *v)?;
        }
        self.plant.validate().map_err(|e| e.within("plant"))?;
        if let Some(model) = &self.model {
            model.validate().map_err(|e| e.within("model"))?;
        }
        for (i, d) in self.disturbance.iter().enumerate() {
            d.validate(self.duration_s)
                .map_err(|e| e.within(&format!("disturbance[{i}]")))?;
        }
        validate_faults(&self.fault, self.duration_s)
    }

    /// The plant as the controller's law models it: the plant's options with
    /// [`Scenario::model`]'s parameters, or the plant itself.
    pub fn modelled_plant(&self) -> PlantOptions {
        let mut plant = self.plant;
        if let Some(m) = &self.model {
            plant.inertia_body = m.inertia_body;
            plant.inertia_wheel = m.inertia_wheel;
            plant.mass = m.mass;
            plant.wheelbase = m.wheelbase;
            plant.wheel_radius = m.wheel_radius;
        }
        plant
    }

    /// The faults that act on the physics (what the plant and `tuner sim` inject).
    pub fn physics_faults(&self) -> impl Iterator<Item = &Fault> {
        self.fault.iter().filter(|f| f.is_physics())
    }

    /// Adds a plan's faults to the scenario's own, keeping them in time order.
    pub fn add_faults(&mut self, faults: &[Fault]) {
        self.fault.extend_from_slice(faults);
        sort_by_time(&mut self.fault);
    }
}

// What a run of a scenario measures with, here beside the scenario so that the fault and
// metrics modules need none.

impl MetricsAccumulator {
    /// The accumulator a scenario calls for: its period, the reference's scale and constant
    /// parts, and the initial velocities.
    pub fn for_scenario(scenario: &Scenario) -> Self {
        let r = &scenario.reference;
        Self::new(
            scenario.dt_s,
            r.scale(),
            [r.v.constant_value(), r.psi_dot.constant_value()],
            scenario.initial.v,
        )
    }
}

impl FaultMonitor {
    /// The monitor of a scenario's physics faults, its band from the reference's scale.
    pub fn for_scenario(scenario: &Scenario) -> Self {
        Self::new(&scenario.fault, scenario.reference.scale())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_scenario_parses_and_matches_the_design_table() {
        let slalom = Scenario::resolve("slalom").unwrap();
        assert_eq!(slalom.duration_s, 10.0);
        assert_eq!(slalom.reference.value(0.0), [1.0, 1.0]);
        assert!((slalom.reference.value(0.3)[1] - (0.6f64).cos()).abs() < 1e-15);
        assert!(slalom.disturbance.is_empty());
        let disturbed = Scenario::resolve("slalom-disturbed").unwrap();
        assert_eq!(disturbed.disturbance, vec![DisturbanceSpec::PAPER]);
        let paper = Scenario::resolve("paper").unwrap();
        assert_eq!(paper.duration_s, 1.4);
        assert_eq!(paper.reference.value(1.0), [1.0, 1.0]);
        for k in 0..20_000 {
            let t = k as f64 * 1e-3 + 0.000_37 * (k % 7) as f64;
            let (value, derivative) = slalom.reference.value_and_derivative(t);
            assert_eq!(
                format!("{value:?}"),
                format!("{:?}", slalom.reference.value(t)),
                "t = {t}"
            );
            let Signal::Cosine {
                amplitude,
                omega,
                phase,
                ..
            } = slalom.reference.psi_dot
            else {
                panic!("slalom's ψ̇_d is a cosine")
            };
            assert_eq!(derivative[0], 0.0);
            assert_eq!(
                derivative[1].to_bits(),
                (-amplitude * omega * (omega * t + phase).sin()).to_bits(),
                "t = {t}"
            );
        }
        let paper_d = Scenario::resolve("paper-disturbed").unwrap();
        assert_eq!(paper_d.disturbance.len(), 1);
        for (name, _) in BUILTIN_SCENARIOS {
            assert_eq!(Scenario::resolve(name).unwrap().name, name);
        }
    }

    #[test]
    fn a_scenario_carries_its_own_fault_plan_in_time_order() {
        let text = format!(
            "{}\n[[fault]]\nat_s = 3.0\nkind = \"kill-controller\"\n\n[[fault]]\nat_s = 1.0\nkind = \"sensor-bias\"\nvalue = [0.1, 0.0]\n",
            BUILTIN_SCENARIOS[2].1
        );
        let s = Scenario::parse("s.toml", &text).unwrap();
        assert_eq!(s.fault.len(), 2);
        assert_eq!(s.fault[0].name(), "sensor-bias");
        assert_eq!(s.physics_faults().count(), 1);
        // Written back (the supervisor hands the plant its scenario as a file) it reads the same.
        let again = Scenario::parse("again.toml", &toml::to_string(&s).unwrap()).unwrap();
        assert_eq!(again, s);
    }

    #[test]
    fn a_scenario_may_give_the_law_a_model_other_than_its_plant() {
        let model = "[model]\ninertia_body = 1.35\ninertia_wheel = 0.005\nmass = 25.0\nwheelbase = 0.2\nwheel_radius = 0.1\n";
        let text = format!("{}\n{model}", BUILTIN_SCENARIOS[0].1)
            .replace("[plant]\n", "[plant]\nmass = 30.0\n");
        let s = Scenario::parse("s.toml", &text).unwrap();
        assert_eq!(s.plant.mass, 30.0);
        let modelled = s.modelled_plant();
        assert_eq!(modelled.mass, 25.0);
        assert_eq!(
            PlantOptions {
                mass: 30.0,
                ..modelled
            },
            s.plant
        );
        // Written back (a sweep's worst draw, the supervisor's copy for the processes) it reads
        // the same.
        let again = Scenario::parse("again.toml", &toml::to_string(&s).unwrap()).unwrap();
        assert_eq!(again, s);
        // Without a [model] the law models the plant.
        let plain = Scenario::resolve("slalom").unwrap();
        assert_eq!(plain.model, None);
        assert_eq!(plain.modelled_plant(), plain.plant);
        for (bad, field) in [
            (model.replace("mass = 25.0", "mass = -1.0"), "model.mass"),
            (
                model.replace("wheel_radius = 0.1\n", ""),
                "model.wheel_radius",
            ),
        ] {
            let err = Scenario::parse("s.toml", &format!("{}\n{bad}", BUILTIN_SCENARIOS[0].1))
                .unwrap_err();
            assert_eq!(err.field, field, "{err}");
        }
    }

    #[test]
    fn unknown_name_lists_the_builtins() {
        let err = Scenario::resolve("slalon").unwrap_err();
        assert!(err.reason.contains("slalom-disturbed"), "{err}");
    }

    #[test]
    fn a_path_works_where_a_name_does() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mine.toml");
        std::fs::write(
            &path,
            BUILTIN_SCENARIOS[2]
                .1
                .replace("name = \"slalom\"", "name = \"mine\""),
        )
        .unwrap();
        let s = Scenario::resolve(path.to_str().unwrap()).unwrap();
        assert_eq!(s.name, "mine");
        let missing =
            Scenario::resolve(dir.path().join("none.toml").to_str().unwrap()).unwrap_err();
        assert!(missing.reason.contains("cannot read"), "{missing}");
    }

    #[test]
    fn bad_fields_are_named() {
        let base = BUILTIN_SCENARIOS[2].1;
        // The shipped scenario has a [plant] table already: a field goes into it.
        let in_plant = |line: &str| base.replace("[plant]\n", &format!("[plant]\n{line}\n"));
        assert!(base.contains("[plant]\n"), "{base}");
        let cases = [
            (base.replace("duration_s = 10.0", "duration_s = -1.0"), "duration_s"),
            (base.replace("duration_s = 10.0", "duration_s = nan"), "duration_s"),
            (in_plant("wheel_radius = 0.0"), "plant.wheel_radius"),
            (in_plant("mass = \"heavy\""), "plant.mass"),
            (
                format!("{base}\n[[disturbance]]\nkind = \"step\"\nat_s = 12.0\nvalue = [1.0, 0.0]\n"),
                "disturbance[0].at_s",
            ),
            (
                format!("{base}\n[[disturbance]]\nkind = \"impulse\"\nat_s = 1.0\nduration_s = 0.0\nvalue = [1.0, 0.0]\n"),
                "disturbance[0].duration_s",
            ),
            (
                format!("{base}\n[[fault]]\nkind = \"drop-torque\"\nat_s = 10.0\nduration_s = 0.1\n"),
                "fault[0].at_s",
            ),
        ];
        for (text, field) in cases {
            let err = Scenario::parse("s.toml", &text).unwrap_err();
            assert_eq!(err.field, field, "{err}");
            assert_eq!(err.file, "s.toml");
        }
        let err = Scenario::parse("s.toml", &format!("{base}\nhorizon = 3\n")).unwrap_err();
        assert!(err.reason.contains("horizon"), "{err}");
    }
}
