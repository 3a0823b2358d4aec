//! Interval type-2 fuzzy gain scheduler (paper sec. 5, docs/DESIGN.md §4).
//!
//! Each call maps the velocity errors (e_v, e_ψ̇) to the synergetic gains (k1, k2, T1, T2):
//! the inputs are normalised by a scale and fuzzified by three interval type-2 Gaussian sets
//! (N, Z, P) with uncertain standard deviation; the paper's nine rules fire with the product
//! t-norm; each output is type-reduced (Karnik–Mendel by default, EIASC or Nie–Tan on request)
//! and defuzzified as (y_l + y_r)/2.
//!
//! [`It2FuzzyScheduler::schedule`] allocates nothing and cannot panic: every array in the hot
//! path has a fixed size (3 sets, 9 rules), and the rule order of each output is sorted once,
//! when the scheduler is built. The firing is computed in the log domain and rescaled so that
//! the strongest rule fires at 1, which keeps the result exact for inputs so far out that the
//! products of memberships underflow. Far from every centre the lower memberships vanish faster
//! than the upper ones, so the type-reduced interval widens towards [min c_l, max c_r] and the
//! gains return towards the middle of their range; set `clamp` on an input to hold large errors
//! at the outer sets instead.

mod config;
mod rules;
mod scheduler;
mod sets;
#[cfg(test)]
mod test_support;
mod type_reduction;

pub use config::{
    FuzzyConfig, FuzzyConfigError, FuzzyInputsConfig, FuzzyOutputsConfig, GaussianSetConfig,
    InputVariableConfig, OutputSetsConfig,
};
pub use rules::{Rule, PAPER_RULES, RULES};
pub use scheduler::{FuzzyEvaluation, GainOutputs, It2FuzzyScheduler, ScheduledGains};
pub use sets::{InputTerm, IntervalType2Gaussian, OutputTerm, SETS};
pub use type_reduction::{Eiasc, KarnikMendel, NieTan, TypeReducedOutput, TypeReduction};
