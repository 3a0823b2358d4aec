//! The scheduler proper (paper sec. 5): from the velocity errors (e_v, e_ψ̇) to the gains
//! (k1, k2, T1, T2), by fuzzification, rule firing and one type reduction per output.

use serde::Serialize;

use super::config::{FuzzyConfig, FuzzyConfigError, OutputSetsConfig};
use super::rules::{LogFiring, PAPER_RULES, RULES};
use super::sets::{InputVariable, OutputTerm, SETS};
use super::type_reduction::{PreparedFiring, SortedConsequents, TypeReducedOutput};

/// The gains chosen for one control cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ScheduledGains {
    pub k1: f64,
    pub k2: f64,
    pub t1: f64,
    pub t2: f64,
}

impl ScheduledGains {
    /// `[k1, k2, t1, t2]`.
    pub fn to_array(&self) -> [f64; 4] {
        [self.k1, self.k2, self.t1, self.t2]
    }

    fn from_array([k1, k2, t1, t2]: [f64; 4]) -> Self {
        Self { k1, k2, t1, t2 }
    }
}

/// One value per output.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GainOutputs<T> {
    pub k1: T,
    pub k2: T,
    pub t1: T,
    pub t2: T,
}

impl<T: Copy> GainOutputs<T> {
    fn from_array([k1, k2, t1, t2]: [T; 4]) -> Self {
        Self { k1, k2, t1, t2 }
    }
}

/// Everything one inference computed, for inspection (`tuner fuzzy-eval` prints it as JSON).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FuzzyEvaluation {
    /// `[lower, upper]` firing of each rule, in the paper's order ([`PAPER_RULES`]).
    pub firing: [[f64; 2]; RULES],
    /// `[c_l, c_r]` of each output's sets S, M, B.
    pub consequents: GainOutputs<[[f64; 2]; SETS]>,
    /// Each output's type-reduced interval and crisp value.
    pub outputs: GainOutputs<TypeReducedOutput>,
}

/// An output's rule consequents, sorted once for type reduction.
#[derive(Debug, Clone, Copy, PartialEq)]
struct OutputVariable {
    sets: [[f64; 2]; SETS],
    left: SortedConsequents<RULES>,
    right: SortedConsequents<RULES>,
    midpoints: [f64; RULES],
    /// The M centroid midpoint, returned when nothing fires or the input is not a number.
    fallback: f64,
}

impl OutputVariable {
    fn new(config: &OutputSetsConfig, output: usize) -> Self {
        let sets = config.centroids();
        // Per rule, not per set: rules that share a set are separate terms of the KM sums,
        // which equals summing their firing onto the set.
        let consequent = PAPER_RULES.map(|rule| sets[rule.consequent(output).index()]);
        let [ml, mr] = sets[OutputTerm::M.index()];
        Self {
            sets,
            left: SortedConsequents::new(&consequent.map(|c| c[0])),
            right: SortedConsequents::new(&consequent.map(|c| c[1])),
            midpoints: consequent.map(|[cl, cr]| 0.5 * (cl + cr)),
            fallback: 0.5 * (ml + mr),
        }
    }
}

/// The interval type-2 fuzzy gain scheduler of paper sec. 5.
#[derive(Debug, Clone, PartialEq)]
pub struct It2FuzzyScheduler {
    config: FuzzyConfig,
    inputs: [InputVariable; 2],
    outputs: [OutputVariable; 4],
}

impl It2FuzzyScheduler {
    pub fn new(config: FuzzyConfig) -> Result<Self, FuzzyConfigError> {
        config.validate()?;
        let outputs = config.outputs.by_index();
        Ok(Self {
            config,
            inputs: [
                config.inputs.e_v.input_variable(),
                config.inputs.e_psi_dot.input_variable(),
            ],
            outputs: std::array::from_fn(|o| OutputVariable::new(outputs[o], o)),
        })
    }

    pub fn config(&self) -> &FuzzyConfig {
        &self.config
    }

    /// The gains returned when no rule fires: each output's M centroid midpoint.
    pub fn fallback_gains(&self) -> ScheduledGains {
        ScheduledGains::from_array(self.outputs.map(|o| o.fallback))
    }

    /// The gains for errors e_v (m/s) and e_ψ̇ (rad/s). Allocation-free and panic-free; a NaN
    /// input (or ±inf without clamping) yields [`fallback_gains`](Self::fallback_gains).
    pub fn schedule(&self, e_v: f64, e_psi_dot: f64) -> ScheduledGains {
        let reduced = self.reduce_all(&self.log_firing(e_v, e_psi_dot));
        ScheduledGains::from_array(reduced.map(|o| o.y))
    }

    /// [`schedule`](Self::schedule) with its intermediate results.
    pub fn evaluate_detailed(&self, e_v: f64, e_psi_dot: f64) -> FuzzyEvaluation {
        let log_firing = self.log_firing(e_v, e_psi_dot);
        FuzzyEvaluation {
            firing: log_firing.absolute(),
            consequents: GainOutputs::from_array(self.outputs.map(|o| o.sets)),
            outputs: GainOutputs::from_array(self.reduce_all(&log_firing)),
        }
    }

    /// The rules' log firing for errors e_v and e_ψ̇: both inputs normalised and fuzzified, then
    /// combined by the product t-norm.
    fn log_firing(&self, e_v: f64, e_psi_dot: f64) -> LogFiring {
        let v = self.inputs[0].log_memberships(self.inputs[0].normalise(e_v));
        let psi = self.inputs[1].log_memberships(self.inputs[1].normalise(e_psi_dot));
        LogFiring::product(&v, &psi)
    }

    fn reduce_all(&self, log_firing: &LogFiring) -> [TypeReducedOutput; 4] {
        let firing = PreparedFiring::new(&log_firing.0);
        let method = self.config.type_reduction;
        // A loop over references: mapping the outputs by value would copy them each call.
        let mut reduced = [TypeReducedOutput::crisp(0.0); 4];
        for (slot, o) in reduced.iter_mut().zip(&self.outputs) {
            let y = firing
                .as_ref()
                .and_then(|f| method.reduce_prepared(f, &o.left, &o.right, &o.midpoints));
            *slot = y.unwrap_or(TypeReducedOutput::crisp(o.fallback));
        }
        reduced
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fuzzy::test_support::{assert_close, brute_force, brute_force_log};
    use crate::fuzzy::TypeReduction;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// ln(Σ exp(a_i)), for summing firing in the log domain.
    fn log_sum_exp(a: &[f64]) -> f64 {
        let m = a.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if m == f64::NEG_INFINITY {
            return m;
        }
        m + a.iter().map(|v| (v - m).exp()).sum::<f64>().ln()
    }

    #[test]
    fn worked_case_ev_0_3_epsi_minus_0_2_matches_a_hand_computation() {
        let scheduler = It2FuzzyScheduler::new(FuzzyConfig::default()).unwrap();
        let (e_v, e_psi) = (0.3, -0.2);

        // Memberships [lower (σ = 0.4), upper (σ = 0.6)] of e_v = 0.3 and e_ψ̇ = −0.2.
        let v_n = [
            (-(0.3f64 + 1.0).powi(2) / (2.0 * 0.4 * 0.4)).exp(),
            (-(0.3f64 + 1.0).powi(2) / (2.0 * 0.6 * 0.6)).exp(),
        ];
        let v_z = [
            (-(0.3f64).powi(2) / (2.0 * 0.4 * 0.4)).exp(),
            (-(0.3f64).powi(2) / (2.0 * 0.6 * 0.6)).exp(),
        ];
        let v_p = [
            (-(0.3f64 - 1.0).powi(2) / (2.0 * 0.4 * 0.4)).exp(),
            (-(0.3f64 - 1.0).powi(2) / (2.0 * 0.6 * 0.6)).exp(),
        ];
        let p_n = [
            (-(-0.2f64 + 1.0).powi(2) / (2.0 * 0.4 * 0.4)).exp(),
            (-(-0.2f64 + 1.0).powi(2) / (2.0 * 0.6 * 0.6)).exp(),
        ];
        let p_z = [
            (-(-0.2f64).powi(2) / (2.0 * 0.4 * 0.4)).exp(),
            (-(-0.2f64).powi(2) / (2.0 * 0.6 * 0.6)).exp(),
        ];
        let p_p = [
            (-(-0.2f64 - 1.0).powi(2) / (2.0 * 0.4 * 0.4)).exp(),
            (-(-0.2f64 - 1.0).powi(2) / (2.0 * 0.6 * 0.6)).exp(),
        ];
        // Rough magnitudes, to catch a slip in the formulas above.
        assert_close(v_z[0], 0.7548, 1e-4, "lower Z(e_v)");
        assert_close(v_p[1], 0.5063, 1e-4, "upper P(e_v)");
        assert_close(p_n[0], 0.1353, 1e-4, "lower N(e_psi)");

        // Rules in the paper's order: (N,N), (N,Z), (N,P), (Z,N), …, (P,P).
        let f = |a: [f64; 2], b: [f64; 2]| [a[0] * b[0], a[1] * b[1]];
        let firing = [
            f(v_n, p_n),
            f(v_n, p_z),
            f(v_n, p_p),
            f(v_z, p_n),
            f(v_z, p_z),
            f(v_z, p_p),
            f(v_p, p_n),
            f(v_p, p_z),
            f(v_p, p_p),
        ];
        let detailed = scheduler.evaluate_detailed(e_v, e_psi);
        for (rule, (got, want)) in detailed.firing.iter().zip(&firing).enumerate() {
            assert_close(got[0], want[0], 1e-15, &format!("rule {rule} lower firing"));
            assert_close(got[1], want[1], 1e-15, &format!("rule {rule} upper firing"));
        }

        // Consequents: k1 and T1 by the e_v term, k2 and T2 by the e_ψ̇ term.
        let (ks, km, kb) = ([300.0, 320.0], [390.0, 410.0], [480.0, 500.0]);
        let (ts, tm, tb) = ([0.002, 0.003], [0.0095, 0.0105], [0.018, 0.020]);
        let by_v = |s, m, b| [s, s, s, m, m, m, b, b, b];
        let by_psi = |s, m, b| [s, m, b, s, m, b, s, m, b];
        let expected = [
            brute_force(&firing, &by_v(ks, km, kb)).unwrap(),
            brute_force(&firing, &by_psi(ks, km, kb)).unwrap(),
            brute_force(&firing, &by_v(ts, tm, tb)).unwrap(),
            brute_force(&firing, &by_psi(ts, tm, tb)).unwrap(),
        ]
        .map(|(yl, yr)| (yl + yr) / 2.0);

        let gains = scheduler.schedule(e_v, e_psi);
        let names = ["k1", "k2", "t1", "t2"];
        for ((name, got), want) in names.iter().zip(gains.to_array()).zip(expected) {
            assert_close(got, want, 1e-12 * want, name);
        }
        let outputs = [
            detailed.outputs.k1,
            detailed.outputs.k2,
            detailed.outputs.t1,
            detailed.outputs.t2,
        ];
        assert_eq!(outputs.map(|o| o.y), gains.to_array());

        // e_v > 0 pulls k1 and T1 from M towards B; e_ψ̇ < 0 pulls k2 and T2 towards S.
        assert!(400.0 < gains.k1 && gains.k1 < 490.0, "k1 = {}", gains.k1);
        assert!(310.0 < gains.k2 && gains.k2 < 400.0, "k2 = {}", gains.k2);
        assert!(gains.t1 > scheduler.schedule(0.0, e_psi).t1);
        assert!(gains.t2 < scheduler.schedule(e_v, 0.0).t2);
    }

    #[test]
    fn zero_errors_give_the_mean_centroids_of_symmetric_sets() {
        let scheduler = It2FuzzyScheduler::new(FuzzyConfig::default()).unwrap();
        let g = scheduler.schedule(0.0, 0.0);
        // The default k sets are symmetric about M (300/390/480 and 320/410/500).
        assert_close(g.k1, 400.0, 1e-9, "k1");
        assert_close(g.k2, 400.0, 1e-9, "k2");

        // The default T sets are not symmetric about M (B − M ≠ M − S at both ends), so T(0, 0)
        // is not 0.01; with sets mirrored about 0.01 it is.
        let mut config = FuzzyConfig::default();
        let symmetric = OutputSetsConfig {
            s: [0.002, 0.003],
            m: [0.0095, 0.0105],
            b: [0.017, 0.018],
        };
        config.outputs.t1 = symmetric;
        config.outputs.t2 = symmetric;
        for method in [
            TypeReduction::KarnikMendel,
            TypeReduction::Eiasc,
            TypeReduction::NieTan,
        ] {
            config.type_reduction = method;
            let g = It2FuzzyScheduler::new(config).unwrap().schedule(0.0, 0.0);
            assert_close(g.k1, 400.0, 1e-9, "k1");
            assert_close(g.t1, 0.01, 1e-9, "t1");
            assert_close(g.t2, 0.01, 1e-9, "t2");
        }

        // With the default sets B lies farther from M than S does, which lifts T(0, 0) above
        // 0.01 (its exact value is checked against enumeration in the random-config test).
        assert!(g.t1 > 0.01 && g.t1 < 0.0105, "default T(0, 0) = {}", g.t1);
        assert_eq!(g.t1, g.t2);
    }

    #[test]
    fn schedule_equals_the_exact_centroid_for_random_inputs_and_configs() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        for case in 0..300 {
            let mut config = FuzzyConfig::default();
            let interval = |rng: &mut ChaCha8Rng, lo: f64, hi: f64| {
                let a = rng.gen_range(lo..hi);
                [a, a + rng.gen_range(0.0..(hi - lo) * 0.1)]
            };
            for sets in [
                &mut config.outputs.k1,
                &mut config.outputs.k2,
                &mut config.outputs.t1,
                &mut config.outputs.t2,
            ] {
                // Unordered and overlapping on purpose: the sort must cope.
                sets.s = interval(&mut rng, 1.0, 500.0);
                sets.m = interval(&mut rng, 1.0, 500.0);
                sets.b = interval(&mut rng, 1.0, 500.0);
            }
            for input in [&mut config.inputs.e_v, &mut config.inputs.e_psi_dot] {
                input.scale = rng.gen_range(0.1..3.0);
                for set in [&mut input.n, &mut input.z, &mut input.p] {
                    set.centre = rng.gen_range(-1.5..1.5);
                    let lower = rng.gen_range(0.1..1.0);
                    set.sigma = [lower, lower * rng.gen_range(1.0..2.0)];
                }
            }
            config.type_reduction = if case % 2 == 0 {
                TypeReduction::KarnikMendel
            } else {
                TypeReduction::Eiasc
            };
            let scheduler = It2FuzzyScheduler::new(config).unwrap();
            let (e_v, e_psi) = (rng.gen_range(-3.0..3.0), rng.gen_range(-3.0..3.0));
            // Narrow sets and small scales put some inputs far out, where only the log-domain
            // reference is exact.
            let log_firing = scheduler.log_firing(e_v, e_psi).0;
            let gains = scheduler.schedule(e_v, e_psi);
            let sets = [
                config.outputs.k1,
                config.outputs.k2,
                config.outputs.t1,
                config.outputs.t2,
            ];
            for (o, sets) in sets.iter().enumerate() {
                let c = sets.centroids();
                let per_rule = PAPER_RULES.map(|r| c[r.consequent(o).index()]);
                let (yl, yr) = brute_force_log(&log_firing, &per_rule).unwrap();
                let got = gains.to_array()[o];
                let what = format!("case {case} output {o}");
                assert_close(got, (yl + yr) / 2.0, 1e-12 * got, &what);

                // The same rule base seen as three sets with summed firing.
                let summed: [[f64; 2]; SETS] = std::array::from_fn(|set| {
                    let of_set = |end: usize| {
                        let logs: Vec<f64> = PAPER_RULES
                            .iter()
                            .zip(&log_firing)
                            .filter(|(rule, _)| rule.consequent(o).index() == set)
                            .map(|(_, f)| f[end])
                            .collect();
                        log_sum_exp(&logs)
                    };
                    [of_set(0), of_set(1)]
                });
                let left = SortedConsequents::new(&c.map(|c| c[0]));
                let right = SortedConsequents::new(&c.map(|c| c[1]));
                let midpoints = c.map(|[cl, cr]| 0.5 * (cl + cr));
                let by_set = config
                    .type_reduction
                    .reduce_prepared(
                        &PreparedFiring::new(&summed).unwrap(),
                        &left,
                        &right,
                        &midpoints,
                    )
                    .unwrap();
                assert_close(got, by_set.y, 1e-12 * got, &format!("{what} per-set view"));
            }
        }
    }

    #[test]
    fn far_out_the_interval_widens_to_all_sets_and_stays_exact() {
        let scheduler = It2FuzzyScheduler::new(FuzzyConfig::default()).unwrap();
        let sets = [
            OutputSetsConfig::K_DEFAULT,
            OutputSetsConfig::K_DEFAULT,
            OutputSetsConfig::T_DEFAULT,
            OutputSetsConfig::T_DEFAULT,
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for case in 0..1000 {
            // Up to 1000 normalised units: beyond about 19 the linear products underflow.
            let spread = [3.0, 30.0, 1000.0][case % 3];
            let e_v = rng.gen_range(-spread..spread);
            let e_psi = rng.gen_range(-spread..spread);
            let g = scheduler.schedule(e_v, e_psi).to_array();
            let log_firing = scheduler.log_firing(e_v, e_psi).0;
            for (o, sets) in sets.iter().enumerate() {
                let c = sets.centroids();
                let per_rule = PAPER_RULES.map(|r| c[r.consequent(o).index()]);
                let (yl, yr) = brute_force_log(&log_firing, &per_rule).unwrap();
                let what = format!("output {o} at ({e_v}, {e_psi})");
                assert_close(g[o], (yl + yr) / 2.0, 1e-12 * g[o], &what);
                assert!(c[0][0] <= g[o] && g[o] <= c[2][1], "{what}: {}", g[o]);
            }
        }
        // The lower memberships decay faster than the upper ones, so far from every centre each
        // rule's lower firing is negligible next to any upper firing: y_l puts all weight on the
        // smallest centroid and y_r on the largest, whatever the direction of the error.
        for (e_v, e_psi) in [(1e3, 0.0), (-1e3, 1e3), (0.0, -500.0)] {
            let g = scheduler.schedule(e_v, e_psi);
            assert_close(g.k1, (300.0 + 500.0) / 2.0, 1e-9, "k1 far out");
            assert_close(g.k2, (300.0 + 500.0) / 2.0, 1e-9, "k2 far out");
            assert_close(g.t1, (0.002 + 0.020) / 2.0, 1e-12, "t1 far out");
            assert_close(g.t2, (0.002 + 0.020) / 2.0, 1e-12, "t2 far out");
        }
    }

    #[test]
    fn non_numbers_fall_back_to_the_mean_sets_and_clamping_saturates() {
        let scheduler = It2FuzzyScheduler::new(FuzzyConfig::default()).unwrap();
        let fallback = ScheduledGains {
            k1: 400.0,
            k2: 400.0,
            t1: 0.01,
            t2: 0.01,
        };
        assert_eq!(scheduler.fallback_gains(), fallback);
        assert_eq!(scheduler.schedule(f64::NAN, 0.0), fallback);
        assert_eq!(scheduler.schedule(0.0, f64::INFINITY), fallback);
        let detailed = scheduler.evaluate_detailed(f64::NAN, 0.0);
        assert_eq!(detailed.outputs.k1, TypeReducedOutput::crisp(400.0));

        let mut config = FuzzyConfig::default();
        config.inputs.e_v.clamp = true;
        config.inputs.e_v.scale = 2.0;
        let clamped = It2FuzzyScheduler::new(config).unwrap();
        // Normalised e_v = 5/2 clamps to the P centre, 1, as does +inf.
        assert_eq!(clamped.schedule(5.0, 0.3), scheduler.schedule(1.0, 0.3));
        assert_eq!(
            clamped.schedule(f64::INFINITY, 0.3),
            scheduler.schedule(1.0, 0.3)
        );
        assert_eq!(clamped.schedule(1.0, 0.3), scheduler.schedule(0.5, 0.3));
    }

    #[test]
    fn evaluation_serialises_with_the_documented_fields() {
        let scheduler = It2FuzzyScheduler::new(FuzzyConfig::default()).unwrap();
        let detailed = scheduler.evaluate_detailed(0.3, -0.2);
        assert_eq!(
            detailed.consequents.t1,
            OutputSetsConfig::T_DEFAULT.centroids()
        );
        let text = toml::to_string(&detailed).unwrap();
        for key in [
            "firing",
            "consequents",
            "outputs",
            "k1",
            "t2",
            "yl",
            "yr",
            "y =",
        ] {
            assert!(text.contains(key), "{key} missing from\n{text}");
        }
    }
}
