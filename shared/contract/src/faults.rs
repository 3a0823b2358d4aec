//! Fault plans: faults injected into a run at given simulated times, from a scenario's
//! `[[fault]]` list or a plan file (`supervisor run --faults FILE`, `tuner sim --faults FILE`).
//!
//! ```toml
//! [[fault]]
//! at_s = 3.0
//! kind = "kill-controller"
//!
//! [[fault]]
//! at_s = 5.0
//! kind = "hang-controller"
//! duration_s = 0.05
//!
//! [[fault]]
//! at_s = 2.0
//! kind = "disturbance"
//! shape = "step"          # paper | step | impulse | ramp
//! value = [20.0, 0.0]     # step, impulse: d; ramp: its slope per s; paper: the gain of eq. 43
//! duration_s = 0.5        # optional (required for impulse): without it, to the end of the run
//! ```
//!
//! Two families:
//! - process faults, which the supervisor injects with signals: `kill-controller` (SIGKILL; it
//!   restarts the controller), `hang-controller` (SIGSTOP for `duration_s`, then SIGCONT) and
//!   `kill-plant` (SIGKILL; the run ends `aborted`);
//! - physics faults, which act inside the plant (the same code in `tuner sim`): `disturbance`,
//!   `sensor-noise` and `sensor-bias` on the velocities the controller sees,
//!   `torque-saturation`, `torque-deadband`, `drop-torque` (torque samples lost) and
//!   `delay-torque` (torque applied `delay_s` late).
//!
//! Physics faults last `duration_s` (to the end of the run when it is left out).

use crate::config::{
    load_toml, require_finite, require_non_negative, require_positive, ConfigError, FieldError,
};
use crate::report::FaultRecord;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The shape of a [`Fault::Disturbance`]; its `value` means what the variant says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DisturbanceShape {
    /// d = value ∘ [sin πt, cos πt] (eq. 43 scaled by `value`).
    Paper,
    /// d = value.
    Step,
    /// d = value, for a short `duration_s`.
    Impulse,
    /// d = value · (t − at_s): `value` is the slope.
    Ramp,
}

/// One fault and when it strikes (simulated time, s). Its kebab-case name is its `kind` in the
/// plan and in report.json.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, strum::IntoStaticStr)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
#[strum(serialize_all = "kebab-case")]
pub enum Fault {
    KillController {
        at_s: f64,
    },
    HangController {
        at_s: f64,
        duration_s: f64,
    },
    KillPlant {
        at_s: f64,
    },
    /// An extra additive disturbance on the velocity dynamics (eq. 14), on at `at_s`.
    Disturbance {
        at_s: f64,
        shape: DisturbanceShape,
        value: [f64; 2],
        #[serde(default, skip_serializing_if = "Option::is_none")]
        duration_s: Option<f64>,
    },
    /// Zero-mean Gaussian noise on the sensed [v, ψ̇], drawn per period from (seed, step).
    SensorNoise {
        at_s: f64,
        std: [f64; 2],
        #[serde(default)]
        seed: u64,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        duration_s: Option<f64>,
    },
    /// A constant offset on the sensed [v, ψ̇].
    SensorBias {
        at_s: f64,
        value: [f64; 2],
        #[serde(default, skip_serializing_if = "Option::is_none")]
        duration_s: Option<f64>,
    },
    /// The actuators give at most `limit` (N·m per channel).
    TorqueSaturation {
        at_s: f64,
        limit: [f64; 2],
        #[serde(default, skip_serializing_if = "Option::is_none")]
        duration_s: Option<f64>,
    },
    /// The actuators give nothing for |τ_i| < width_i (stiction), τ beyond it.
    TorqueDeadband {
        at_s: f64,
        width: [f64; 2],
        #[serde(default, skip_serializing_if = "Option::is_none")]
        duration_s: Option<f64>,
    },
    /// Torque samples are lost: the plant holds its last torque, then brakes (fail-safe).
    DropTorque {
        at_s: f64,
        duration_s: f64,
    },
    /// Torque samples arrive `delay_s` late: the plant applies the torque of `delay_s` ago.
    DelayTorque {
        at_s: f64,
        delay_s: f64,
        duration_s: f64,
    },
}

impl Fault {
    pub fn at_s(&self) -> f64 {
        match *self {
            Fault::KillController { at_s }
            | Fault::HangController { at_s, .. }
            | Fault::KillPlant { at_s }
            | Fault::Disturbance { at_s, .. }
            | Fault::SensorNoise { at_s, .. }
            | Fault::SensorBias { at_s, .. }
            | Fault::TorqueSaturation { at_s, .. }
            | Fault::TorqueDeadband { at_s, .. }
            | Fault::DropTorque { at_s, .. }
            | Fault::DelayTorque { at_s, .. } => at_s,
        }
    }

    /// How long the fault acts; `None`: to the end of the run (or, for a kill, for good).
    pub fn duration_s(&self) -> Option<f64> {
        match *self {
            Fault::KillController { .. } | Fault::KillPlant { .. } => None,
            Fault::HangController { duration_s, .. }
            | Fault::DropTorque { duration_s, .. }
            | Fault::DelayTorque { duration_s, .. } => Some(duration_s),
            Fault::Disturbance { duration_s, .. }
            | Fault::SensorNoise { duration_s, .. }
            | Fault::SensorBias { duration_s, .. }
            | Fault::TorqueSaturation { duration_s, .. }
            | Fault::TorqueDeadband { duration_s, .. } => duration_s,
        }
    }

    /// Whether the fault acts at simulated time t: at_s ≤ t < at_s + duration_s.
    #[inline]
    pub fn active_at(&self, t: f64) -> bool {
        let at_s = self.at_s();
        t >= at_s && self.duration_s().is_none_or(|d| t < at_s + d)
    }

    /// The kind as written in the plan and in report.json.
    pub fn name(&self) -> &'static str {
        self.into()
    }

    /// A fault that acts inside the plant (and so in `tuner sim`), not on a process.
    pub fn is_physics(&self) -> bool {
        !matches!(
            self,
            Fault::KillController { .. } | Fault::HangController { .. } | Fault::KillPlant { .. }
        )
    }

    pub fn validate(&self, horizon: f64) -> Result<(), FieldError> {
        let at_s = self.at_s();
        require_non_negative("at_s", at_s)?;
        if at_s >= horizon {
            return Err(FieldError::new(
                "at_s",
                format!("is {at_s} s, outside the horizon of {horizon} s"),
            ));
        }
        if let Some(d) = self.duration_s() {
            require_positive("duration_s", d)?;
        }
        let pair = |name: &str, v: [f64; 2], check: fn(&str, f64) -> Result<(), FieldError>| {
            check(&format!("{name}[0]"), v[0])?;
            check(&format!("{name}[1]"), v[1])
        };
        match *self {
            Fault::Disturbance {
                shape,
                value,
                duration_s,
                ..
            } => {
                pair("value", value, require_finite)?;
                if shape == DisturbanceShape::Impulse && duration_s.is_none() {
                    return Err(FieldError::new(
                        "duration_s",
                        "is missing; an impulse needs its width (s)",
                    ));
                }
                Ok(())
            }
            Fault::SensorNoise { std, .. } => pair("std", std, require_non_negative),
            Fault::SensorBias { value, .. } => pair("value", value, require_finite),
            Fault::TorqueSaturation { limit, .. } => pair("limit", limit, require_positive),
            Fault::TorqueDeadband { width, .. } => pair("width", width, require_non_negative),
            Fault::DelayTorque { delay_s, .. } => {
                require_positive("delay_s", delay_s)?;
                if delay_s > MAX_TORQUE_DELAY_S {
                    return Err(FieldError::new(
                        "delay_s",
                        format!("is {delay_s} s; at most {MAX_TORQUE_DELAY_S} s is supported"),
                    ));
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }
}

/// The longest `delay-torque` (s): the plant keeps this much torque history.
pub const MAX_TORQUE_DELAY_S: f64 = 1.0;

/// Validates a list of faults against a horizon; errors name `fault[i].field`.
pub fn validate_faults(faults: &[Fault], horizon: f64) -> Result<(), FieldError> {
    for (i, fault) in faults.iter().enumerate() {
        fault
            .validate(horizon)
            .map_err(|e| e.within(&format!("fault[{i}]")))?;
    }
    Ok(())
}

/// A fault plan file: a list of `[[fault]]` tables, in any order.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultPlan {
    #[serde(default)]
    pub fault: Vec<Fault>,
}

impl FaultPlan {
    /// Loads and validates a plan against the run's horizon; sorted by time.
    pub fn load(path: &Path, horizon: f64) -> Result<Self, ConfigError> {
        let mut plan: FaultPlan = load_toml(path)?;
        validate_faults(&plan.fault, horizon).map_err(|e| e.in_file(path.display().to_string()))?;
        sort_by_time(&mut plan.fault);
        Ok(plan)
    }
}

/// Sorts faults by `at_s`, keeping the written order among equal times.
pub fn sort_by_time(faults: &mut [Fault]) {
    faults.sort_by(|a, b| a.at_s().total_cmp(&b.at_s()));
}

/// Errors inside this fraction of the reference's scale count as tracking (the 2 % band).
pub const TRACKING_BAND: f64 = 0.02;
/// The error must stay inside the band this long (s) for a fault to count as recovered, so
/// noise that grazes the band does not end it.
pub const RECOVERY_HOLD_S: f64 = 0.02;

/// What happened to a fault at a cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, strum::IntoStaticStr)]
#[strum(serialize_all = "lowercase")]
pub enum FaultTransition {
    Injected,
    Detected,
    Recovered,
}

impl FaultTransition {
    /// As `/faults` and the fault log name it.
    pub fn name(&self) -> &'static str {
        self.into()
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Pending,
    Injected,
    Detected,
    Recovered,
    /// The fault ended without its effect leaving the band.
    Absorbed,
}

/// Watches the physics faults of a run in simulated time, cycle by cycle: a fault is
/// *detected* when its effect shows while it acts (the plant brakes, or |e_i| leaves the 2 %
/// band of either channel) and *recovered* when the plant controls again and |e| has stayed
/// inside the band for [`RECOVERY_HOLD_S`]. Both are reported in ms after `at_s`. A fault the
/// controller absorbs without leaving the band is never detected: the report says null.
///
/// Pure: `tuner sim` and the supervisor feed it the same cycles and get the same records.
#[derive(Debug, Clone)]
pub struct FaultMonitor {
    faults: Vec<Fault>,
    phase: Vec<Phase>,
    /// When the error last entered the band, per fault awaiting recovery.
    inside_since: Vec<Option<f64>>,
    records: Vec<FaultRecord>,
    band: [f64; 2],
}

impl FaultMonitor {
    /// Monitors the physics faults of `faults`; `reference_scale` sets the band.
    pub fn new(faults: &[Fault], reference_scale: [f64; 2]) -> Self {
        let mut faults: Vec<Fault> = faults.iter().filter(|f| f.is_physics()).copied().collect();
        sort_by_time(&mut faults);
        let records = faults
            .iter()
            .map(|f| FaultRecord {
                kind: f.name().to_string(),
                at_s: f.at_s(),
                detected_after_ms: None,
                recovered_after_ms: None,
            })
            .collect();
        Self {
            phase: vec![Phase::Pending; faults.len()],
            inside_since: vec![None; faults.len()],
            faults,
            records,
            band: reference_scale.map(|s| (TRACKING_BAND * s.abs()).max(1e-3)),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }

    /// One cycle at simulated time `t`: `e` the true velocity error V_d − V, `failsafe` whether
    /// the plant applies its safe torque. `on` hears each transition with the fault's record.
    pub fn observe(
        &mut self,
        t: f64,
        e: [f64; 2],
        failsafe: bool,
        mut on: impl FnMut(FaultTransition, &FaultRecord),
    ) {
        let inside = !failsafe && e[0].abs() <= self.band[0] && e[1].abs() <= self.band[1];
        for i in 0..self.faults.len() {
            let at_s = self.faults[i].at_s();
            let after_ms = (t - at_s) * 1e3;
            match self.phase[i] {
                Phase::Pending if t >= at_s => {
                    self.phase[i] = Phase::Injected;
                    on(FaultTransition::Injected, &self.records[i]);
                }
                Phase::Injected if !self.faults[i].active_at(t) => {
                    self.phase[i] = Phase::Absorbed;
                }
                Phase::Injected if !inside => {
                    self.phase[i] = Phase::Detected;
                    self.records[i].detected_after_ms = Some(after_ms);
                    on(FaultTransition::Detected, &self.records[i]);
                }
                Phase::Detected if inside => {
                    let since = *self.inside_since[i].get_or_insert(t);
                    if t - since >= RECOVERY_HOLD_S - 1e-9 {
                        self.phase[i] = Phase::Recovered;
                        self.records[i].recovered_after_ms = Some((since - at_s) * 1e3);
                        on(FaultTransition::Recovered, &self.records[i]);
                    }
                }
                Phase::Detected => self.inside_since[i] = None,
                _ => {}
            }
        }
    }

    /// The records of the faults injected so far, in time order (a run that ended early never
    /// reached the later ones).
    pub fn records(&self) -> &[FaultRecord] {
        let injected = self
            .phase
            .iter()
            .take_while(|p| **p != Phase::Pending)
            .count();
        &self.records[..injected]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Result<FaultPlan, ConfigError> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("faults.toml");
        std::fs::write(&path, text).unwrap();
        FaultPlan::load(&path, 10.0)
    }

    /// The name strum derives is the `kind` serde writes, for every variant.
    #[test]
    fn names_are_the_kinds_of_the_plan() {
        let d = Some(1.0);
        let faults = [
            Fault::KillController { at_s: 0.0 },
            Fault::HangController {
                at_s: 0.0,
                duration_s: 1.0,
            },
            Fault::KillPlant { at_s: 0.0 },
            Fault::Disturbance {
                at_s: 0.0,
                shape: DisturbanceShape::Step,
                value: [0.0; 2],
                duration_s: d,
            },
            Fault::SensorNoise {
                at_s: 0.0,
                std: [0.0; 2],
                seed: 0,
                duration_s: d,
            },
            Fault::SensorBias {
                at_s: 0.0,
                value: [0.0; 2],
                duration_s: d,
            },
            Fault::TorqueSaturation {
                at_s: 0.0,
                limit: [1.0; 2],
                duration_s: d,
            },
            Fault::TorqueDeadband {
                at_s: 0.0,
                width: [0.0; 2],
                duration_s: d,
            },
            Fault::DropTorque {
                at_s: 0.0,
                duration_s: 1.0,
            },
            Fault::DelayTorque {
                at_s: 0.0,
                delay_s: 0.1,
                duration_s: 1.0,
            },
        ];
        for fault in faults {
            let written = serde_json::to_value(fault).unwrap();
            assert_eq!(written["kind"], fault.name(), "{fault:?}");
        }
        let names: Vec<&str> = faults.iter().map(Fault::name).collect();
        assert_eq!(names[0], "kill-controller");
        assert_eq!(names[6], "torque-saturation");
        assert_eq!(FaultTransition::Recovered.name(), "recovered");
    }

    #[test]
    fn a_plan_parses_and_sorts_by_time() {
        let plan = load("[[fault]]\nat_s = 5.0\nkind = \"hang-controller\"\nduration_s = 0.05\n\n[[fault]]\nat_s = 3\nkind = \"kill-controller\"\n").unwrap();
        assert_eq!(plan.fault[0], Fault::KillController { at_s: 3.0 });
        assert_eq!(plan.fault[1].name(), "hang-controller");
    }

    #[test]
    fn bad_entries_name_the_field() {
        let cases = [
            (
                "[[fault]]\nat_s = 12.0\nkind = \"kill-plant\"\n",
                "fault[0].at_s",
                "horizon",
            ),
            (
                "[[fault]]\nat_s = -1.0\nkind = \"kill-plant\"\n",
                "fault[0].at_s",
                ">= 0",
            ),
            (
                "[[fault]]\nat_s = 1.0\nkind = \"hang-controller\"\nduration_s = 0.0\n",
                "fault[0].duration_s",
                "> 0",
            ),
            (
                "[[fault]]\nat_s = 1.0\nkind = \"hang-controller\"\nduration_s = nan\n",
                "fault[0].duration_s",
                "NaN",
            ),
        ];
        for (text, field, reason) in cases {
            let err = load(text).unwrap_err();
            assert_eq!(err.field, field, "{err}");
            assert!(err.reason.contains(reason), "{err}");
            assert!(err.file.ends_with("faults.toml"));
        }
        let err = load("[[fault]]\nat_s = 1.0\nkind = \"melt-cpu\"\n").unwrap_err();
        assert!(err.to_string().contains("melt-cpu"), "{err}");
        let err = load("[[fault]]\nat_s = 1.0\nkind = \"kill-plant\"\nsignal = 9\n").unwrap_err();
        assert!(err.to_string().contains("signal"), "{err}");
    }

    #[test]
    fn physics_faults_parse_and_validate_their_parameters() {
        let plan = load("[[fault]]\nat_s = 2.0\nkind = \"disturbance\"\nshape = \"ramp\"\nvalue = [1.0, 0.0]\n\n[[fault]]\nat_s = 1.0\nkind = \"delay-torque\"\ndelay_s = 0.005\nduration_s = 0.5\n").unwrap();
        assert_eq!(plan.fault[0].name(), "delay-torque");
        assert!(plan.fault.iter().all(Fault::is_physics));
        assert_eq!(plan.fault[1].duration_s(), None);
        assert!(plan.fault[1].active_at(9.0) && !plan.fault[1].active_at(1.9));
        assert!(!plan.fault[0].active_at(1.5));
        let cases = [
            (
                "kind = \"sensor-noise\"\nstd = [0.1, -0.1]",
                "fault[0].std[1]",
                ">= 0",
            ),
            (
                "kind = \"sensor-bias\"\nvalue = [inf, 0.0]",
                "fault[0].value[0]",
                "finite",
            ),
            (
                "kind = \"torque-saturation\"\nlimit = [0.0, 1.0]",
                "fault[0].limit[0]",
                "> 0",
            ),
            (
                "kind = \"torque-deadband\"\nwidth = [nan, 1.0]",
                "fault[0].width[0]",
                "finite",
            ),
            (
                "kind = \"drop-torque\"\nduration_s = -0.1",
                "fault[0].duration_s",
                "> 0",
            ),
            (
                "kind = \"delay-torque\"\ndelay_s = 5.0\nduration_s = 1.0",
                "fault[0].delay_s",
                "at most",
            ),
            (
                "kind = \"disturbance\"\nshape = \"impulse\"\nvalue = [1.0, 0.0]",
                "fault[0].duration_s",
                "missing",
            ),
        ];
        for (body, field, reason) in cases {
            let err = load(&format!("[[fault]]\nat_s = 1.0\n{body}\n")).unwrap_err();
            assert_eq!(err.field, field, "{err}");
            assert!(err.reason.contains(reason), "{err}");
        }
        let err = load(
            "[[fault]]\nat_s = 1.0\nkind = \"disturbance\"\nshape = \"sine\"\nvalue = [1.0, 0.0]\n",
        )
        .unwrap_err();
        assert!(err.to_string().contains("sine"), "{err}");
        // docs/FAULTS.md: errors name the full path of the field, a wrong-length one too.
        let plan = "[[fault]]\nat_s = 1.0\nkind = \"kill-controller\"\n\n\
                    [[fault]]\nat_s = 2.0\nkind = \"sensor-bias\"\nvalue = [0.1, 0.0]\n\n";
        for (std, reason) in [
            (
                "[0.1]",
                "invalid length 1, expected an array of length 2 (at line 13)",
            ),
            (
                "[0.1, 0.2, 0.3]",
                "invalid length 3, expected 2 elements in sequence (at line 13)",
            ),
        ] {
            let err = load(&format!(
                "{plan}[[fault]]\nat_s = 3.0\nkind = \"sensor-noise\"\nstd = {std}\n"
            ))
            .unwrap_err();
            assert_eq!(
                (err.field.as_str(), err.reason.as_str()),
                ("fault[2].std", reason)
            );
        }
    }

    fn monitor_of(fault: Fault) -> FaultMonitor {
        FaultMonitor::new(&[fault, Fault::KillController { at_s: 0.0 }], [1.0, 1.0])
    }

    #[test]
    fn the_monitor_times_detection_and_recovery_in_simulated_time() {
        let mut m = monitor_of(Fault::DropTorque {
            at_s: 1.0,
            duration_s: 0.05,
        });
        assert!(m.records().is_empty(), "nothing injected yet");
        let mut seen = Vec::new();
        for k in 0..2000 {
            let t = k as f64 * 1e-3;
            let braking = (1.004..1.06).contains(&t);
            let e = if (1.004..1.1).contains(&t) { 0.1 } else { 0.0 };
            m.observe(t, [e, 0.0], braking, |tr, _| seen.push((k, tr)));
        }
        assert_eq!(
            seen,
            [
                (1000, FaultTransition::Injected),
                (1004, FaultTransition::Detected),
                (1120, FaultTransition::Recovered)
            ]
        );
        assert_eq!(m.records().len(), 1, "process faults are the supervisor's");
        let r = &m.records()[0];
        assert!((r.detected_after_ms.unwrap() - 4.0).abs() < 1e-6);
        assert!((r.recovered_after_ms.unwrap() - 100.0).abs() < 1e-6);
    }

    #[test]
    fn a_fault_absorbed_inside_the_band_is_never_detected() {
        let mut m = monitor_of(Fault::SensorBias {
            at_s: 0.5,
            value: [0.001, 0.0],
            duration_s: Some(0.1),
        });
        for k in 0..1000 {
            // The error leaves the band only after the fault ended: not its doing.
            let e = if k > 700 { 1.0 } else { 0.005 };
            m.observe(k as f64 * 1e-3, [e, 0.0], false, |_, _| {});
        }
        assert_eq!(m.records()[0].detected_after_ms, None);
        assert_eq!(m.records()[0].recovered_after_ms, None);
    }
}
