//! The scheduler's configuration (docs/DESIGN.md §4): the input sets, the output centroids and the
//! type-reduction method, loadable from TOML, each bad value refused by the path of its field.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::sets::{InputVariable, IntervalType2Gaussian, SETS};
use super::type_reduction::TypeReduction;

/// Names of the outputs in the order used by the internal arrays.
const OUTPUT_NAMES: [&str; 4] = ["k1", "k2", "t1", "t2"];

/// One input set: centre and the `[σ_lower, σ_upper]` of its lower and upper membership functions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaussianSetConfig {
    pub centre: f64,
    pub sigma: [f64; 2],
}

/// One input: the scale that normalises it (error / scale), whether to clamp the normalised
/// value to [min centre, max centre], and its sets N, Z, P. Read from TOML with every key
/// optional ([`PartialInput`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "PartialInput")]
pub struct InputVariableConfig {
    pub scale: f64,
    /// Off by default: the Gaussians are defined everywhere. Far from every centre, though, the
    /// lower memberships vanish faster than the upper ones, so the type-reduced interval widens
    /// to the whole output range and the gains drift back to its middle; clamping keeps large
    /// errors at the values of the outer sets.
    pub clamp: bool,
    #[serde(rename = "N")]
    pub n: GaussianSetConfig,
    #[serde(rename = "Z")]
    pub z: GaussianSetConfig,
    #[serde(rename = "P")]
    pub p: GaussianSetConfig,
}

impl Default for InputVariableConfig {
    /// Scale 1, centres −1, 0, 1, σ ∈ [0.4, 0.6] (docs/DESIGN.md §4).
    fn default() -> Self {
        let set = |centre| GaussianSetConfig {
            centre,
            sigma: [0.4, 0.6],
        };
        Self {
            scale: 1.0,
            clamp: false,
            n: set(-1.0),
            z: set(0.0),
            p: set(1.0),
        }
    }
}

impl InputVariableConfig {
    /// The input variable this configures, as the scheduler evaluates it.
    pub(super) fn input_variable(&self) -> InputVariable {
        let sets = [self.n, self.z, self.p].map(|s| IntervalType2Gaussian {
            centre: s.centre,
            sigma_lower: s.sigma[0],
            sigma_upper: s.sigma[1],
        });
        InputVariable::new(self.scale, self.clamp, sets)
    }

    fn sets(&self) -> [(&'static str, &GaussianSetConfig); SETS] {
        [("N", &self.n), ("Z", &self.z), ("P", &self.p)]
    }
}

/// Both inputs. The scales default to 1 m/s and 1 rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FuzzyInputsConfig {
    pub e_v: InputVariableConfig,
    pub e_psi_dot: InputVariableConfig,
}

/// What a file gives of an input: each key optional, a set's `centre` and `sigma` too; the rest
/// keeps [`InputVariableConfig::default`].
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct PartialInput {
    scale: Option<f64>,
    clamp: Option<bool>,
    #[serde(rename = "N")]
    n: Option<PartialGaussianSet>,
    #[serde(rename = "Z")]
    z: Option<PartialGaussianSet>,
    #[serde(rename = "P")]
    p: Option<PartialGaussianSet>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PartialGaussianSet {
    centre: Option<f64>,
    sigma: Option<[f64; 2]>,
}

impl PartialGaussianSet {
    fn over(set: Option<Self>, default: GaussianSetConfig) -> GaussianSetConfig {
        let Some(set) = set else { return default };
        GaussianSetConfig {
            centre: set.centre.unwrap_or(default.centre),
            sigma: set.sigma.unwrap_or(default.sigma),
        }
    }
}

impl From<PartialInput> for InputVariableConfig {
    fn from(given: PartialInput) -> Self {
        let default = Self::default();
        Self {
            scale: given.scale.unwrap_or(default.scale),
            clamp: given.clamp.unwrap_or(default.clamp),
            n: PartialGaussianSet::over(given.n, default.n),
            z: PartialGaussianSet::over(given.z, default.z),
            p: PartialGaussianSet::over(given.p, default.p),
        }
    }
}

/// One output's sets S, M, B, each an interval centroid `[c_l, c_r]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSetsConfig {
    #[serde(rename = "S")]
    pub s: [f64; 2],
    #[serde(rename = "M")]
    pub m: [f64; 2],
    #[serde(rename = "B")]
    pub b: [f64; 2],
}

impl OutputSetsConfig {
    /// Default sets of k1 and k2: S = [300, 320], M = [390, 410], B = [480, 500].
    pub const K_DEFAULT: Self = Self {
        s: [300.0, 320.0],
        m: [390.0, 410.0],
        b: [480.0, 500.0],
    };

    /// Default sets of T1 and T2 (s): S = [0.002, 0.003], M = [0.0095, 0.0105],
    /// B = [0.018, 0.020].
    pub const T_DEFAULT: Self = Self {
        s: [0.002, 0.003],
        m: [0.0095, 0.0105],
        b: [0.018, 0.020],
    };

    /// `[c_l, c_r]` of S, M, B.
    pub fn centroids(&self) -> [[f64; 2]; SETS] {
        [self.s, self.m, self.b]
    }
}

/// The four outputs' sets. Read from TOML with every key optional ([`PartialOutputs`]): an
/// output's sets left out keep its own defaults (k's or T's).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "PartialOutputs")]
pub struct FuzzyOutputsConfig {
    pub k1: OutputSetsConfig,
    pub k2: OutputSetsConfig,
    pub t1: OutputSetsConfig,
    pub t2: OutputSetsConfig,
}

impl Default for FuzzyOutputsConfig {
    fn default() -> Self {
        Self {
            k1: OutputSetsConfig::K_DEFAULT,
            k2: OutputSetsConfig::K_DEFAULT,
            t1: OutputSetsConfig::T_DEFAULT,
            t2: OutputSetsConfig::T_DEFAULT,
        }
    }
}

/// What a file gives of the outputs: each output, and each of its sets, optional.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct PartialOutputs {
    k1: Option<PartialOutputSets>,
    k2: Option<PartialOutputSets>,
    t1: Option<PartialOutputSets>,
    t2: Option<PartialOutputSets>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PartialOutputSets {
    #[serde(rename = "S")]
    s: Option<[f64; 2]>,
    #[serde(rename = "M")]
    m: Option<[f64; 2]>,
    #[serde(rename = "B")]
    b: Option<[f64; 2]>,
}

impl PartialOutputSets {
    fn over(sets: Option<Self>, default: OutputSetsConfig) -> OutputSetsConfig {
        let Some(sets) = sets else { return default };
        OutputSetsConfig {
            s: sets.s.unwrap_or(default.s),
            m: sets.m.unwrap_or(default.m),
            b: sets.b.unwrap_or(default.b),
        }
    }
}

impl From<PartialOutputs> for FuzzyOutputsConfig {
    fn from(given: PartialOutputs) -> Self {
        let default = Self::default();
        Self {
            k1: PartialOutputSets::over(given.k1, default.k1),
            k2: PartialOutputSets::over(given.k2, default.k2),
            t1: PartialOutputSets::over(given.t1, default.t1),
            t2: PartialOutputSets::over(given.t2, default.t2),
        }
    }
}

impl FuzzyOutputsConfig {
    pub(super) fn by_index(&self) -> [&OutputSetsConfig; 4] {
        [&self.k1, &self.k2, &self.t1, &self.t2]
    }
}

/// The scheduler's configuration, loadable from TOML; every table and key is optional and
/// defaults to docs/DESIGN.md §4:
///
/// ```toml
/// type_reduction = "km"            # or "eiasc", "nie-tan"
/// [inputs.e_v]
/// scale = 1.0                      # m/s; the input is e_v / scale
/// clamp = false
/// N = { centre = -1.0, sigma = [0.4, 0.6] }
/// [outputs.t1]
/// S = [0.002, 0.003]
/// M = [0.0095, 0.0105]
/// B = [0.018, 0.020]
/// ```
///
/// Down to a set's `centre` and `sigma` and an output's `S`, `M` and `B`, what a file leaves out
/// keeps its default: `[outputs.t1]` with only `S` keeps T's M and B.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FuzzyConfig {
    pub inputs: FuzzyInputsConfig,
    pub outputs: FuzzyOutputsConfig,
    pub type_reduction: TypeReduction,
}

/// Why a fuzzy configuration was refused.
#[derive(Debug, Error)]
pub enum FuzzyConfigError {
    /// The TOML did not parse or did not match the schema; toml's message names the key.
    #[error(transparent)]
    Toml(#[from] toml::de::Error),
    /// A value is out of range; `field` is its path, e.g. `outputs.t1.S[0]`, and `reason`
    /// says what it is and what it must be.
    #[error("{field}: {reason}")]
    Invalid { field: String, reason: String },
}

impl FuzzyConfigError {
    fn invalid(field: String, reason: impl Into<String>) -> Self {
        Self::Invalid {
            field,
            reason: reason.into(),
        }
    }

    /// The path of the offending field, for a validation error.
    pub fn field(&self) -> Option<&str> {
        match self {
            Self::Invalid { field, .. } => Some(field),
            Self::Toml(_) => None,
        }
    }
}

impl From<contract::config::FieldError> for FuzzyConfigError {
    fn from(err: contract::config::FieldError) -> Self {
        Self::invalid(err.field, err.reason)
    }
}

impl FuzzyConfig {
    /// Parses and validates a TOML document.
    pub fn from_toml_str(text: &str) -> Result<Self, FuzzyConfigError> {
        let config: Self = toml::from_str(text)?;
        config.validate()?;
        Ok(config)
    }

    /// Rejects what the scheduler cannot use: non-finite numbers, non-positive scales, sigmas,
    /// or output centroids (gains and time constants must be > 0), σ_lower > σ_upper, c_l > c_r.
    /// A bad number is named to the element (`inputs.e_v.N.sigma[1]`, `outputs.t2.M[0]`) with
    /// its value.
    pub fn validate(&self) -> Result<(), FuzzyConfigError> {
        use contract::config::{require_finite, require_positive};
        let inputs = [
            ("e_v", &self.inputs.e_v),
            ("e_psi_dot", &self.inputs.e_psi_dot),
        ];
        for (name, input) in inputs {
            require_positive(&format!("inputs.{name}.scale"), input.scale)?;
            for (term, set) in input.sets() {
                let field = format!("inputs.{name}.{term}");
                require_finite(&format!("{field}.centre"), set.centre)?;
                let [lower, upper] = set.sigma;
                require_positive(&format!("{field}.sigma[0]"), lower)?;
                require_positive(&format!("{field}.sigma[1]"), upper)?;
                if lower > upper {
                    return Err(FuzzyConfigError::invalid(
                        format!("{field}.sigma"),
                        "the lower-MF sigma (first) must be <= the upper-MF sigma (second)",
                    ));
                }
            }
        }
        for (name, sets) in OUTPUT_NAMES.iter().zip(self.outputs.by_index()) {
            for (term, [cl, cr]) in ["S", "M", "B"].into_iter().zip(sets.centroids()) {
                let field = format!("outputs.{name}.{term}");
                require_positive(&format!("{field}[0]"), cl)?;
                require_positive(&format!("{field}[1]"), cr)?;
                if cl > cr {
                    return Err(FuzzyConfigError::invalid(field, "c_l must be <= c_r"));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fuzzy::It2FuzzyScheduler;

    #[test]
    fn config_defaults_round_trip_and_partial_files_keep_defaults() {
        let default = FuzzyConfig::default();
        let text = toml::to_string(&default).unwrap();
        assert_eq!(FuzzyConfig::from_toml_str(&text).unwrap(), default);
        assert_eq!(FuzzyConfig::from_toml_str("").unwrap(), default);

        let config = FuzzyConfig::from_toml_str(
            r#"
            type_reduction = "nie-tan"
            [inputs.e_psi_dot]
            scale = 2
            P = { centre = 1.2, sigma = [0.3, 0.5] }
            [outputs.t2]
            S = [0.001, 0.002]
            M = [0.01, 0.01]
            B = [0.05, 0.06]
            "#,
        )
        .unwrap();
        assert_eq!(config.type_reduction, TypeReduction::NieTan);
        assert_eq!(config.inputs.e_psi_dot.scale, 2.0);
        assert_eq!(config.inputs.e_psi_dot.p.sigma, [0.3, 0.5]);
        assert_eq!(config.inputs.e_psi_dot.n, default.inputs.e_psi_dot.n);
        assert_eq!(config.inputs.e_v, default.inputs.e_v);
        assert_eq!(config.outputs.t2.m, [0.01, 0.01]);
        assert_eq!(config.outputs.t1, OutputSetsConfig::T_DEFAULT);
        assert_eq!(config.outputs.k1, OutputSetsConfig::K_DEFAULT);
        for (name, method) in [
            ("km", TypeReduction::KarnikMendel),
            ("eiasc", TypeReduction::Eiasc),
            ("nie-tan", TypeReduction::NieTan),
        ] {
            let text = format!("type_reduction = \"{name}\"");
            assert_eq!(
                FuzzyConfig::from_toml_str(&text).unwrap().type_reduction,
                method
            );
        }
    }

    /// docs/TUNING.md: every key optional, down to one set of one output or one half of a set.
    #[test]
    fn a_key_left_out_keeps_its_default() {
        let default = FuzzyConfig::default();
        let config = FuzzyConfig::from_toml_str("[outputs.t1]\nS = [0.001, 0.002]\n").unwrap();
        assert_eq!(
            config.outputs.t1,
            OutputSetsConfig {
                s: [0.001, 0.002],
                ..OutputSetsConfig::T_DEFAULT
            }
        );
        assert_eq!(
            FuzzyConfig {
                outputs: FuzzyOutputsConfig {
                    t1: default.outputs.t1,
                    ..config.outputs
                },
                ..config
            },
            default
        );
        let config = FuzzyConfig::from_toml_str("[outputs.k2]\nB = [470, 490]\n").unwrap();
        assert_eq!(
            config.outputs.k2.s,
            OutputSetsConfig::K_DEFAULT.s,
            "k's own defaults"
        );
        assert_eq!(config.outputs.k2.b, [470.0, 490.0]);

        let config = FuzzyConfig::from_toml_str(
            "[inputs.e_v]\nN = { centre = -1.5 }\nZ = { sigma = [0.3, 0.5] }\n",
        )
        .unwrap();
        let e_v = config.inputs.e_v;
        assert_eq!((e_v.n.centre, e_v.n.sigma), (-1.5, [0.4, 0.6]));
        assert_eq!((e_v.z.centre, e_v.z.sigma), (0.0, [0.3, 0.5]));
        assert_eq!(e_v.p, default.inputs.e_v.p);
        assert_eq!(e_v.scale, 1.0);
        assert_eq!(config.inputs.e_psi_dot, default.inputs.e_psi_dot);
        assert_eq!(
            FuzzyConfig::from_toml_str("[inputs.e_psi_dot]\nP = {}\n[outputs.k1]\n").unwrap(),
            default
        );
    }

    fn invalid_field(text: &str) -> String {
        let err = FuzzyConfig::from_toml_str(text).unwrap_err();
        let field = err.field().unwrap_or_else(|| panic!("{err}")).to_string();
        assert!(err.to_string().starts_with(&format!("{field}: ")));
        field
    }

    #[test]
    fn config_errors_name_the_field() {
        assert_eq!(
            invalid_field("[outputs.t1]\nS = [0.003, 0.002]\nM = [0.01, 0.01]\nB = [0.02, 0.02]"),
            "outputs.t1.S"
        );
        let err = FuzzyConfig::from_toml_str(
            "[outputs.t1]\nS = [0.003, 0.002]\nM = [0.01, 0.01]\nB = [0.02, 0.02]",
        )
        .unwrap_err();
        assert_eq!(err.to_string(), "outputs.t1.S: c_l must be <= c_r");
        assert_eq!(
            invalid_field("[outputs.k2]\nS = [300, 320]\nM = [0, 410]\nB = [480, 500]"),
            "outputs.k2.M[0]"
        );
        assert_eq!(
            invalid_field("[outputs.k1]\nS = [300, 320]\nM = [390, 410]\nB = [480, inf]"),
            "outputs.k1.B[1]"
        );
        assert_eq!(
            invalid_field("[outputs.t2]\nS = [nan, 0.003]\nM = [0.01, 0.01]\nB = [0.02, 0.02]"),
            "outputs.t2.S[0]"
        );
        assert_eq!(invalid_field("[inputs.e_v]\nscale = 0"), "inputs.e_v.scale");
        assert_eq!(
            invalid_field("[inputs.e_psi_dot]\nscale = -1"),
            "inputs.e_psi_dot.scale"
        );
        assert_eq!(
            invalid_field("[inputs.e_v]\nZ = { centre = 0, sigma = [0.0, 0.6] }"),
            "inputs.e_v.Z.sigma[0]"
        );
        assert_eq!(
            invalid_field("[inputs.e_v]\nN = { centre = -1, sigma = [0.4, nan] }"),
            "inputs.e_v.N.sigma[1]"
        );
        assert_eq!(
            invalid_field("[inputs.e_psi_dot]\nP = { centre = 1, sigma = [0.6, 0.4] }"),
            "inputs.e_psi_dot.P.sigma"
        );
        assert_eq!(
            invalid_field("[inputs.e_psi_dot]\nP = { centre = inf, sigma = [0.4, 0.6] }"),
            "inputs.e_psi_dot.P.centre"
        );

        // A bad number is named to the element, with its value.
        let err = FuzzyConfig::from_toml_str(
            "[outputs.t2]\nS = [0.002, 0.003]\nM = [0.0095, nan]\nB = [0.02, 0.02]",
        )
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "outputs.t2.M[1]: is NaN; it must be a finite number > 0"
        );
        let err = FuzzyConfig::from_toml_str("[inputs.e_v]\nscale = -2").unwrap_err();
        assert_eq!(err.to_string(), "inputs.e_v.scale: is -2; it must be > 0");

        // Schema errors come from toml, whose message names the key.
        let err = FuzzyConfig::from_toml_str("[inputs.e_v]\nscael = 1").unwrap_err();
        assert!(matches!(err, FuzzyConfigError::Toml(_)));
        assert!(err.to_string().contains("scael"), "{err}");
        let err = FuzzyConfig::from_toml_str("type_reduction = \"ekm\"").unwrap_err();
        assert!(err.to_string().contains("ekm"), "{err}");
        let err =
            FuzzyConfig::from_toml_str("[outputs.k1]\nS = [300, 320]\nL = [1, 2]").unwrap_err();
        assert!(err.to_string().contains("unknown field `L`"), "{err}");
        let err =
            FuzzyConfig::from_toml_str("[inputs.e_v]\nN = { centre = -1, width = 1 }").unwrap_err();
        assert!(err.to_string().contains("unknown field `width`"), "{err}");

        // The scheduler validates too, for configs built in code.
        let mut config = FuzzyConfig::default();
        config.outputs.k1.s = [-1.0, 2.0];
        let err = It2FuzzyScheduler::new(config).unwrap_err();
        assert_eq!(err.field(), Some("outputs.k1.S[0]"));
    }
}
