//! Where a run's gains come from, cycle by cycle: one fixed set, or the IT2 fuzzy scheduler of
//! paper sec. 5 (docs/DESIGN.md §4).
//!
//! The timing is the same offline and in the process graph: cycle 0 runs with the initial set;
//! the scheduler maps the errors e_k = V_d(t_k) − V_k of cycle k to a gain set that the
//! controller applies, without re-initialising the integral, at the start of cycle k+1. The
//! supervisor computes each handover with [`scheduled_gains`], the offline loop with the same
//! function, so lockstep and offline runs stay equal.

use crate::fuzzy::{FuzzyConfig, FuzzyConfigError, It2FuzzyScheduler};
use contract::inputs::INITIAL_FUZZY_SOURCE;
use contract::{
    validate_gains, ConfigError, GainSet, LawKind, ResolvedRun, Scenario, SchedulerChoice,
    SchedulerKind,
};
use std::path::Path;

/// How the gains of a run change over time.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum GainSchedule {
    /// The initial gain set for the whole run.
    #[default]
    Fixed,
    /// A new set every cycle from the IT2 fuzzy scheduler, applied one cycle late. Boxed: the
    /// scheduler's sorted rule tables take about 2 kB.
    Fuzzy(Box<It2FuzzyScheduler>),
}

impl GainSchedule {
    /// The schedule `choice` asks for, for `run`'s law and period: for fuzzy, the
    /// configuration loaded, validated and checked against the law, so that no scheduled set
    /// can be refused. A fuzzy run without `--gains` or `--gains-file` starts from the
    /// scheduler's set for the initial error, so that every cycle runs on scheduled gains.
    pub fn resolve(choice: &SchedulerChoice, run: &mut ResolvedRun) -> Result<Self, ConfigError> {
        let schedule = match choice.kind {
            SchedulerKind::Fixed => GainSchedule::Fixed,
            SchedulerKind::Fuzzy => GainSchedule::Fuzzy(Box::new(fuzzy_scheduler_for_law(
                choice.fuzzy_config.as_deref(),
                run.law,
                run.scenario.dt_s,
            )?)),
        };
        if !run.gains_given {
            if let Some(gains) = schedule.initial_gains(&run.scenario) {
                // The law check of the fuzzy configuration covers this set too.
                run.gains = gains;
                run.gain_source = INITIAL_FUZZY_SOURCE.to_string();
            }
        }
        Ok(schedule)
    }

    pub fn kind(&self) -> SchedulerKind {
        match self {
            GainSchedule::Fixed => SchedulerKind::Fixed,
            GainSchedule::Fuzzy(_) => SchedulerKind::Fuzzy,
        }
    }

    /// `report.json`'s `scheduler`: `fixed` or `fuzzy`.
    pub fn name(&self) -> &'static str {
        self.kind().name()
    }

    /// The set to apply at the start of the next cycle, given this cycle's errors; `None` keeps
    /// the current one.
    #[inline]
    pub fn next_gains(&self, e: [f64; 2]) -> Option<GainSet> {
        match self {
            GainSchedule::Fixed => None,
            GainSchedule::Fuzzy(scheduler) => Some(scheduled_gains(scheduler, e)),
        }
    }

    /// The set for the cycle after the state of `step` whose sensed velocities are `sensed_v`,
    /// from the errors the controller sees, e = V_d(t_step) − sensed V (eq. 24): what the
    /// supervisor hands over, and what `tuner replay` computes again from a recorded state.
    #[inline]
    pub fn next_gains_after_state(
        &self,
        scenario: &Scenario,
        step: u64,
        sensed_v: [f64; 2],
    ) -> Option<GainSet> {
        let v_d = scenario.reference.value(step as f64 * scenario.dt_s);
        self.next_gains(crate::velocity_error(v_d, sensed_v))
    }

    /// report.json's record of the scheduled sets: from the second cycle on, a new set every
    /// cycle (id 1 is the first the supervisor hands over; the trace has them all). `None` for
    /// `Fixed`.
    pub fn scheduled_use(&self, scenario: &Scenario) -> Option<contract::report::GainSetUse> {
        Some(contract::report::GainSetUse {
            id: 1,
            from_s: scenario.dt_s,
            gains: self.initial_gains(scenario)?,
            source: format!(
                "{} scheduler: a new set every cycle, applied one cycle late (trace.csv k1..t2)",
                self.name()
            ),
        })
    }

    /// The scheduler's set for the errors of the scenario's initial state, e_0 = V_d(0) − V(0):
    /// what a fuzzy run uses in cycle 0 when no initial set is given. `None` for `Fixed`.
    pub fn initial_gains(&self, scenario: &Scenario) -> Option<GainSet> {
        let v_d = scenario.reference.value(0.0);
        self.next_gains(crate::velocity_error(v_d, scenario.initial.v))
    }
}

/// The gain set the IT2 scheduler chooses for the errors `e = [e_v, e_ψ̇]` of one cycle.
/// Allocation-free (about half a microsecond); the supervisor hands the result to the
/// controller for the next cycle, with `bumpless = false`.
#[inline]
pub fn scheduled_gains(scheduler: &It2FuzzyScheduler, e: [f64; 2]) -> GainSet {
    GainSet::from_array(scheduler.schedule(e[0], e[1]).to_array())
}

/// A fuzzy configuration: the defaults of docs/DESIGN.md §4 without a path, else the TOML file,
/// parsed and validated; errors name the file and the field (`outputs.t1.S`, `type_reduction`).
pub fn load_fuzzy_config(path: Option<&Path>) -> Result<FuzzyConfig, ConfigError> {
    let Some(path) = path else {
        return Ok(FuzzyConfig::default());
    };
    let file = path.display().to_string();
    let config: FuzzyConfig = contract::config::load_toml(path)?;
    config
        .validate()
        .map_err(|err| fuzzy_config_error(&file, err))?;
    Ok(config)
}

/// The scheduler of the configuration at `path` (the defaults without one), loaded, validated
/// and checked against `law` at period `dt`, so that no scheduled set can be refused; errors
/// name the file (`<default fuzzy configuration>` for the defaults) and the field.
pub fn fuzzy_scheduler_for_law(
    path: Option<&Path>,
    law: LawKind,
    dt: f64,
) -> Result<It2FuzzyScheduler, ConfigError> {
    let config = load_fuzzy_config(path)?;
    let file = path.map_or_else(
        || "<default fuzzy configuration>".to_string(),
        |p| p.display().to_string(),
    );
    check_fuzzy_config_for_law(&config, law, dt, &file)?;
    It2FuzzyScheduler::new(config).map_err(|e| fuzzy_config_error(&file, e))
}

/// A [`FuzzyConfigError`] as a [`ConfigError`] of `file`.
pub fn fuzzy_config_error(file: &str, err: FuzzyConfigError) -> ConfigError {
    match err {
        FuzzyConfigError::Invalid { field, reason } => ConfigError::new(file, field, reason),
        FuzzyConfigError::Toml(err) => ConfigError::new(file, "", err.message().to_string()),
    }
}

/// Refuses a configuration whose outputs can leave what `law` accepts at sampling period `dt`.
///
/// Each type-reduced output is a weighted average of its sets' centroids, so it stays within
/// [min c_l, max c_r]; checking the smallest c_l of every output against the law's limits
/// (for `sc`, k and T ≥ h/2) proves that no scheduled set will be refused at run time.
pub fn check_fuzzy_config_for_law(
    config: &FuzzyConfig,
    law: LawKind,
    dt: f64,
    file: &str,
) -> Result<(), ConfigError> {
    let outputs = [
        ("k1", &config.outputs.k1),
        ("k2", &config.outputs.k2),
        ("t1", &config.outputs.t1),
        ("t2", &config.outputs.t2),
    ];
    for (output, sets) in outputs {
        for (term, [cl, _]) in ["S", "M", "B"].into_iter().zip(sets.centroids()) {
            // The probe changes only this output, so the refusal names it.
            let mut probe = GainSet::PAPER_DEFAULT.to_array();
            let index = ["k1", "k2", "t1", "t2"]
                .iter()
                .position(|n| *n == output)
                .expect("output names are the gain names");
            probe[index] = cl;
            if let Err(err) = validate_gains(law, &GainSet::from_array(probe), dt) {
                return Err(ConfigError::new(
                    file,
                    format!("outputs.{output}.{term}"),
                    format!("c_l = {cl} can be scheduled but law `{law}` refuses it: {err}"),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn write(text: &str) -> tempfile::NamedTempFile {
        let mut file = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
        file.write_all(text.as_bytes()).unwrap();
        file
    }

    #[test]
    fn no_path_means_the_design_defaults() {
        assert_eq!(load_fuzzy_config(None).unwrap(), FuzzyConfig::default());
    }

    #[test]
    fn file_errors_name_the_file_and_the_field() {
        for (text, field) in [
            (
                "[outputs.t1]\nS = [0.003, 0.002]\nM = [0.0095, 0.0105]\nB = [0.018, 0.02]\n",
                "outputs.t1.S",
            ),
            ("type_reduction = \"ekm\"\n", "type_reduction"),
            ("[inputs.e_v]\nscale = -1.0\n", "inputs.e_v.scale"),
            ("[inputs.e_v]\nscael = 1.0\n", "inputs.e_v"),
        ] {
            let file = write(text);
            let err = load_fuzzy_config(Some(file.path())).unwrap_err();
            assert_eq!(err.file, file.path().display().to_string());
            assert!(err.field.starts_with(field), "{err}");
        }
        let missing = load_fuzzy_config(Some(Path::new("/nonexistent/fuzzy.toml"))).unwrap_err();
        assert!(missing.reason.contains("cannot read"), "{missing}");
    }

    #[test]
    fn law_check_names_the_output_set_the_law_would_refuse() {
        let mut config = FuzzyConfig::default();
        assert!(check_fuzzy_config_for_law(&config, LawKind::Sc, 1e-3, "f").is_ok());
        config.outputs.t2.s = [0.0002, 0.003];
        let err = check_fuzzy_config_for_law(&config, LawKind::Sc, 1e-3, "f").unwrap_err();
        assert_eq!(err.field, "outputs.t2.S");
        assert!(check_fuzzy_config_for_law(&config, LawKind::ScDiscrete, 1e-3, "f").is_ok());
    }

    #[test]
    fn initial_gains_are_the_schedule_of_the_initial_error() {
        let scenario = Scenario::resolve("slalom").unwrap();
        let scheduler = It2FuzzyScheduler::new(FuzzyConfig::default()).unwrap();
        let schedule = GainSchedule::Fuzzy(Box::new(scheduler.clone()));
        // At rest with V_d(0) = [1, 1]: both errors are 1, the P sets dominate.
        let expected = scheduled_gains(&scheduler, [1.0, 1.0]);
        assert_eq!(schedule.initial_gains(&scenario), Some(expected));
        assert!(expected.k1 > 440.0 && expected.t1 > 0.014, "{expected}");
        assert_eq!(GainSchedule::Fixed.initial_gains(&scenario), None);
        assert_eq!(schedule.name(), "fuzzy");
    }
}
