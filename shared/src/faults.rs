//! Fault plans: faults the supervisor injects into a running stack at given simulated times.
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
//! ```
//!
//! The process faults are supported so far: `kill-controller` (SIGKILL; the supervisor restarts
//! it), `hang-controller` (SIGSTOP for `duration_s`, then SIGCONT; no restart) and `kill-plant`
//! (SIGKILL; the run ends `aborted`). Any other kind is refused by name.

use crate::config::{load_toml, require_non_negative, require_positive, ConfigError, FieldError};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One fault and when it strikes (simulated time, s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Fault {
    KillController { at_s: f64 },
    HangController { at_s: f64, duration_s: f64 },
    KillPlant { at_s: f64 },
}

impl Fault {
    pub fn at_s(&self) -> f64 {
        match *self {
            Fault::KillController { at_s }
            | Fault::HangController { at_s, .. }
            | Fault::KillPlant { at_s } => at_s,
        }
    }

    /// The kind as written in the plan and in report.json.
    pub fn name(&self) -> &'static str {
        match self {
            Fault::KillController { .. } => "kill-controller",
            Fault::HangController { .. } => "hang-controller",
            Fault::KillPlant { .. } => "kill-plant",
        }
    }

    fn validate(&self, horizon: f64) -> Result<(), FieldError> {
        let at_s = self.at_s();
        require_non_negative("at_s", at_s)?;
        if at_s >= horizon {
            return Err(FieldError::new(
                "at_s",
                format!("is {at_s} s, outside the horizon of {horizon} s"),
            ));
        }
        if let Fault::HangController { duration_s, .. } = *self {
            require_positive("duration_s", duration_s)?;
        }
        Ok(())
    }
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
        let file = path.display().to_string();
        for (i, fault) in plan.fault.iter().enumerate() {
            fault
                .validate(horizon)
                .map_err(|e| e.within(&format!("fault[{i}]")).in_file(&file))?;
        }
        plan.fault.sort_by(|a, b| a.at_s().total_cmp(&b.at_s()));
        Ok(plan)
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
}
