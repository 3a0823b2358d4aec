//! Tracking metrics, accumulated online so the simulation loop stores nothing per step.
//!
//! The integral criteria are the paper's eq. 31-34 (ISE, ITSE, IAE, ITAE), by the trapezoidal
//! rule over the sampled errors; rise time is 10-90 % for a constant reference, settling time is
//! the first time after which |e| stays within 2 % of the reference's scale.

use crate::codes::variant_array;
use serde::{Deserialize, Serialize};
use strum::{EnumCount, VariantArray};

/// Per-channel results.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChannelMetrics {
    pub mean_abs_error: f64,
    pub max_abs_error: f64,
    pub ise: f64,
    pub itse: f64,
    pub iae: f64,
    pub itae: f64,
    /// 10-90 % rise time (s); only for a constant reference that differs from the start.
    pub rise_time_s: Option<f64>,
    /// 2 % settling time (s); `None` when the error is outside the band at the end.
    pub settling_time_s: Option<f64>,
}

impl ChannelMetrics {
    /// The error measures in the order report tables print them: mean |e|, max |e|, ISE, ITSE,
    /// IAE, ITAE (eq. 31-34).
    pub fn error_measures(&self) -> [f64; 6] {
        [
            self.mean_abs_error,
            self.max_abs_error,
            self.ise,
            self.itse,
            self.iae,
            self.itae,
        ]
    }
}

/// Criteria summed over both channels (what the optimiser minimises).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TotalCriteria {
    pub ise: f64,
    pub itse: f64,
    pub iae: f64,
    pub itae: f64,
}

impl TotalCriteria {
    pub fn get(&self, criterion: Criterion) -> f64 {
        match criterion {
            Criterion::Ise => self.ise,
            Criterion::Itse => self.itse,
            Criterion::Iae => self.iae,
            Criterion::Itae => self.itae,
        }
    }
}

/// The four error criteria of the paper (eq. 31-34); the lower-case name is the one in
/// report.json, tuned gain files and on command lines.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    Serialize,
    Deserialize,
    strum::VariantArray,
    strum::EnumCount,
    strum::IntoStaticStr,
)]
#[serde(rename_all = "lowercase")]
#[strum(serialize_all = "lowercase")]
pub enum Criterion {
    Ise,
    Itse,
    Iae,
    Itae,
}

impl Criterion {
    pub const ALL: [Criterion; Criterion::COUNT] = variant_array(Criterion::VARIANTS);

    pub fn name(&self) -> &'static str {
        self.into()
    }
}

/// Actuator effort: chattering shows as total variation.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TorqueMetrics {
    pub peak: [f64; 2],
    pub total_variation_per_s: [f64; 2],
}

/// The Lyapunov value L = ½σᵀσ (eq. 28) over the run.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LyapunovSummary {
    pub initial: f64,
    pub final_value: f64,
    pub max: f64,
}

/// `metrics` of report.json.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    pub v: ChannelMetrics,
    pub psi_dot: ChannelMetrics,
    pub total: TotalCriteria,
    pub torque: TorqueMetrics,
    pub lyapunov: LyapunovSummary,
    pub samples: u64,
}

/// One channel's running sums. Public, like [`MetricsAccumulator`]'s state, so that the batched
/// offline loop can keep eight accumulators in structure-of-arrays lanes and hand each back
/// bit for bit.
#[derive(Debug, Clone, Copy)]
pub struct ChannelAccumulator {
    pub sum_abs: f64,
    pub max_abs: f64,
    pub ise: f64,
    pub itse: f64,
    pub iae: f64,
    pub itae: f64,
    pub rise: RiseTime,
    pub band: f64,
    /// Time of the first sample after the last one outside the band.
    pub settled_since: Option<f64>,
    pub prev_y: f64,
}

impl ChannelAccumulator {
    fn new(reference_scale: f64, constant_reference: Option<f64>, initial_output: f64) -> Self {
        let levels = constant_reference
            .filter(|r| (r - initial_output).abs() > f64::EPSILON)
            .map(|r| (initial_output, r));
        Self {
            sum_abs: 0.0,
            max_abs: 0.0,
            ise: 0.0,
            itse: 0.0,
            iae: 0.0,
            itae: 0.0,
            rise: RiseTime {
                levels,
                t10: None,
                t90: None,
            },
            band: 0.02 * reference_scale,
            settled_since: None,
            prev_y: initial_output,
        }
    }

    #[inline]
    fn record(&mut self, prev: Option<(f64, f64)>, t: f64, e: f64, y: f64) {
        let abs = e.abs();
        self.sum_abs += abs;
        if abs > self.max_abs {
            self.max_abs = abs;
        }
        if let Some((t0, e0)) = prev {
            let half = 0.5 * (t - t0);
            self.ise += half * (e0 * e0 + e * e);
            self.itse += half * (t0 * e0 * e0 + t * e * e);
            self.iae += half * (e0.abs() + abs);
            self.itae += half * (t0 * e0.abs() + t * abs);
        }
        self.rise
            .record(prev.map(|(t0, _)| (t0, self.prev_y)), t, y);
        if abs > self.band {
            self.settled_since = None;
        } else if self.settled_since.is_none() {
            self.settled_since = Some(t);
        }
        self.prev_y = y;
    }

    fn finish(&self, samples: u64) -> ChannelMetrics {
        let n = samples.max(1) as f64;
        ChannelMetrics {
            mean_abs_error: self.sum_abs / n,
            max_abs_error: self.max_abs,
            ise: self.ise,
            itse: self.itse,
            iae: self.iae,
            itae: self.itae,
            rise_time_s: match (self.rise.t10, self.rise.t90) {
                (Some(a), Some(b)) => Some(b - a),
                _ => None,
            },
            settling_time_s: self.settled_since,
        }
    }
}

/// The 10-90 % rise time of one channel, for a constant reference.
#[derive(Debug, Clone, Copy, Default)]
pub struct RiseTime {
    /// (start value y0, constant reference r) when a rise time is defined.
    pub levels: Option<(f64, f64)>,
    pub t10: Option<f64>,
    pub t90: Option<f64>,
}

impl RiseTime {
    /// Whether a sample can still change it: once past 90 %, past 10 % too.
    pub fn pending(&self) -> bool {
        self.levels.is_some() && self.t90.is_none()
    }

    /// The sample y at t; `prev` is the previous sample's (t0, y0), if any.
    #[inline]
    pub fn record(&mut self, prev: Option<(f64, f64)>, t: f64, y: f64) {
        let Some((y0, r)) = self.levels else {
            return;
        };
        let progress = |y: f64| (y - y0) / (r - y0);
        match prev {
            Some((t0, prev_y)) => {
                let (p0, p1) = (progress(prev_y), progress(y));
                let crossing = |level: f64| t0 + (t - t0) * (level - p0) / (p1 - p0);
                if self.t10.is_none() && p1 >= 0.1 {
                    self.t10 = Some(if p0 < 0.1 { crossing(0.1) } else { t0 });
                }
                if self.t90.is_none() && p1 >= 0.9 {
                    self.t90 = Some(if p0 < 0.9 { crossing(0.9) } else { t0 });
                }
            }
            None => {
                let p = progress(y);
                if p >= 0.1 {
                    self.t10 = Some(t);
                }
                if p >= 0.9 {
                    self.t90 = Some(t);
                }
            }
        }
    }
}

/// Accumulates [`Metrics`] sample by sample without allocating.
#[derive(Debug, Clone)]
pub struct MetricsAccumulator {
    pub channels: [ChannelAccumulator; 2],
    pub prev: Option<(f64, [f64; 2])>,
    pub prev_tau: Option<[f64; 2]>,
    pub peak: [f64; 2],
    pub variation: [f64; 2],
    pub lyapunov: LyapunovSummary,
    pub samples: u64,
    pub dt: f64,
}

impl MetricsAccumulator {
    /// `reference_scale` sets the settling band, `constant_reference` enables rise times,
    /// `initial_output` is the measured V at the start.
    pub fn new(
        dt: f64,
        reference_scale: [f64; 2],
        constant_reference: [Option<f64>; 2],
        initial_output: [f64; 2],
    ) -> Self {
        Self {
            channels: [
                ChannelAccumulator::new(
                    reference_scale[0],
                    constant_reference[0],
                    initial_output[0],
                ),
                ChannelAccumulator::new(
                    reference_scale[1],
                    constant_reference[1],
                    initial_output[1],
                ),
            ],
            prev: None,
            prev_tau: None,
            peak: [0.0; 2],
            variation: [0.0; 2],
            lyapunov: LyapunovSummary::default(),
            samples: 0,
            dt,
        }
    }

    /// One control period: time, error e = V_d − V, measured V, applied torque, L.
    #[inline]
    pub fn record(&mut self, t: f64, e: [f64; 2], y: [f64; 2], tau: [f64; 2], lyapunov: f64) {
        let prev = self.prev.map(|(t0, e0)| [(t0, e0[0]), (t0, e0[1])]);
        for i in 0..2 {
            self.channels[i].record(prev.map(|p| p[i]), t, e[i], y[i]);
            let abs_tau = tau[i].abs();
            if abs_tau > self.peak[i] {
                self.peak[i] = abs_tau;
            }
            if let Some(p) = self.prev_tau {
                self.variation[i] += (tau[i] - p[i]).abs();
            }
        }
        if self.samples == 0 {
            self.lyapunov.initial = lyapunov;
        }
        self.lyapunov.final_value = lyapunov;
        if lyapunov > self.lyapunov.max {
            self.lyapunov.max = lyapunov;
        }
        self.prev = Some((t, e));
        self.prev_tau = Some(tau);
        self.samples += 1;
    }

    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The summed criteria so far; what the optimiser reads without building a report.
    pub fn total(&self) -> TotalCriteria {
        let c = &self.channels;
        TotalCriteria {
            ise: c[0].ise + c[1].ise,
            itse: c[0].itse + c[1].itse,
            iae: c[0].iae + c[1].iae,
            itae: c[0].itae + c[1].itae,
        }
    }

    pub fn finish(&self) -> Metrics {
        let span = (self.samples as f64 * self.dt).max(self.dt);
        Metrics {
            v: self.channels[0].finish(self.samples),
            psi_dot: self.channels[1].finish(self.samples),
            total: self.total(),
            torque: TorqueMetrics {
                peak: self.peak,
                total_variation_per_s: [self.variation[0] / span, self.variation[1] / span],
            },
            lyapunov: self.lyapunov,
            samples: self.samples,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// strum's name and serde's agree, so `--criterion` and report.json say the same.
    #[test]
    fn criterion_names_are_those_serde_writes() {
        let names: Vec<&str> = Criterion::ALL.iter().map(Criterion::name).collect();
        assert_eq!(names, ["ise", "itse", "iae", "itae"]);
        for c in Criterion::ALL {
            assert_eq!(serde_json::to_value(c).unwrap(), c.name());
        }
    }

    fn run(n: usize, span: f64, f: impl Fn(f64) -> f64) -> Metrics {
        let dt = span / n as f64;
        let mut acc = MetricsAccumulator::new(dt, [1.0, 1.0], [None, None], [0.0, 0.0]);
        for k in 0..=n {
            let t = k as f64 * dt;
            let e = f(t);
            acc.record(t, [e, -e], [0.0, 0.0], [0.0, 0.0], 0.0);
        }
        acc.finish()
    }

    #[test]
    fn integrals_of_sin_over_a_half_period() {
        let m = run(100_000, PI, f64::sin);
        let tol = 1e-8;
        assert!((m.v.iae - 2.0).abs() < tol, "{}", m.v.iae);
        assert!((m.v.ise - PI / 2.0).abs() < tol, "{}", m.v.ise);
        assert!((m.v.itse - PI * PI / 4.0).abs() < tol, "{}", m.v.itse);
        assert!((m.v.itae - PI).abs() < tol, "{}", m.v.itae);
        assert_eq!(m.psi_dot.iae, m.v.iae);
        assert!((m.total.iae - 4.0).abs() < 2.0 * tol);
        assert!((m.v.max_abs_error - 1.0).abs() < 1e-9);
        assert!((m.v.mean_abs_error - 2.0 / PI).abs() < 1e-4);
    }

    #[test]
    fn integrals_of_a_decaying_exponential() {
        // ∫₀^∞ e^{-t} = 1, ∫ t e^{-t} = 1, ∫ e^{-2t} = 1/2, ∫ t e^{-2t} = 1/4.
        let m = run(200_000, 40.0, |t| (-t).exp());
        assert!((m.v.iae - 1.0).abs() < 1e-7);
        assert!((m.v.itae - 1.0).abs() < 1e-7);
        assert!((m.v.ise - 0.5).abs() < 1e-7);
        assert!((m.v.itse - 0.25).abs() < 1e-7);
        // |e| < 0.02 from t = ln 50.
        let settle = m.v.settling_time_s.unwrap();
        assert!((settle - 50f64.ln()).abs() < 1e-3, "{settle}");
    }

    #[test]
    fn rise_time_of_a_first_order_step_response() {
        // y = 1 − e^{−t/τ}: t10 = τ ln(10/9), t90 = τ ln 10, rise = τ ln 9.
        let tau = 0.2;
        let dt = 1e-5;
        let mut acc = MetricsAccumulator::new(dt, [1.0, 1.0], [Some(1.0), None], [0.0, 0.0]);
        for k in 0..200_000 {
            let t = k as f64 * dt;
            let y = 1.0 - (-t / tau).exp();
            acc.record(t, [1.0 - y, 0.0], [y, 0.0], [0.0; 2], 0.0);
        }
        let m = acc.finish();
        let rise = m.v.rise_time_s.unwrap();
        assert!((rise - tau * 9f64.ln()).abs() < 1e-7, "{rise}");
        assert_eq!(m.psi_dot.rise_time_s, None);
    }

    #[test]
    fn torque_variation_and_peak() {
        let dt = 1e-3;
        let mut acc = MetricsAccumulator::new(dt, [1.0; 2], [None; 2], [0.0; 2]);
        for k in 0..1000 {
            let s = if k % 2 == 0 { 1.0 } else { -1.0 };
            acc.record(k as f64 * dt, [0.0; 2], [0.0; 2], [s, 3.0], 0.5);
        }
        let m = acc.finish();
        // 999 jumps of 2 over one second.
        assert!((m.torque.total_variation_per_s[0] - 1998.0).abs() < 1e-9);
        assert_eq!(m.torque.total_variation_per_s[1], 0.0);
        assert_eq!(m.torque.peak, [1.0, 3.0]);
        assert_eq!(m.lyapunov.max, 0.5);
    }

    #[test]
    fn unsettled_error_has_no_settling_time() {
        let m = run(1000, 1.0, |t| t);
        assert_eq!(m.v.settling_time_s, None);
    }
}
