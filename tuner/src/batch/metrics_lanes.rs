//! [`MetricsAccumulator`] of several runs at once, one run a lane, for the batched offline loop.
//!
//! The same criteria (eq. 31-34), error and torque peaks, torque variation, settling time and
//! Lyapunov summary as the scalar accumulator, bit for bit: every lane performs the scalar
//! code's operations in its order, written without branches (a select where the scalar code
//! has an `if`), so that the loop over the lanes vectorises. The 10-90 % rise time, defined only
//! for a constant reference and settled once the output passed 90 %, stays the scalar code's,
//! run for the lanes that still need it.

// A loop over the lane index reads several lane arrays at the same index: that is the form the
// compiler vectorises.
#![allow(clippy::needless_range_loop)]

use contract::metrics::{
    ChannelAccumulator, LyapunovSummary, Metrics, MetricsAccumulator, RiseTime, TotalCriteria,
};
use multiversion::multiversion;

/// One channel's accumulators, by lane.
#[derive(Debug, Clone, Copy)]
struct ChannelLanes<const N: usize> {
    sum_abs: [f64; N],
    max_abs: [f64; N],
    ise: [f64; N],
    itse: [f64; N],
    iae: [f64; N],
    itae: [f64; N],
    band: [f64; N],
    /// The scalar `settled_since`, NaN for none (a sample's time is never NaN).
    settled_since: [f64; N],
    prev_e: [f64; N],
    prev_y: [f64; N],
    rise: [RiseTime; N],
}

impl<const N: usize> Default for ChannelLanes<N> {
    fn default() -> Self {
        let zero = [0.0; N];
        Self {
            sum_abs: zero,
            max_abs: zero,
            ise: zero,
            itse: zero,
            iae: zero,
            itae: zero,
            band: zero,
            settled_since: [f64::NAN; N],
            prev_e: zero,
            prev_y: zero,
            rise: [RiseTime::default(); N],
        }
    }
}

/// The accumulators of `N` runs, one a lane; a lane takes a run's with [`MetricsLanes::set`]
/// and gives it back with [`MetricsLanes::get`].
#[derive(Debug, Clone, Copy)]
pub struct MetricsLanes<const N: usize> {
    channels: [ChannelLanes<N>; 2],
    prev_t: [f64; N],
    prev_tau: [[f64; N]; 2],
    peak: [[f64; N]; 2],
    variation: [[f64; N]; 2],
    lyapunov_initial: [f64; N],
    lyapunov_final: [f64; N],
    lyapunov_max: [f64; N],
    samples: [u64; N],
    dt: [f64; N],
    /// Lanes with a rise time still to settle.
    rising: [bool; N],
}

impl<const N: usize> Default for MetricsLanes<N> {
    fn default() -> Self {
        let zero = [0.0; N];
        Self {
            channels: [ChannelLanes::default(); 2],
            prev_t: zero,
            prev_tau: [zero; 2],
            peak: [zero; 2],
            variation: [zero; 2],
            lyapunov_initial: zero,
            lyapunov_final: zero,
            lyapunov_max: zero,
            samples: [0; N],
            dt: zero,
            rising: [false; N],
        }
    }
}

impl<const N: usize> MetricsLanes<N> {
    /// Gives lane `lane` the accumulator `m`.
    pub fn set(&mut self, lane: usize, m: &MetricsAccumulator) {
        let (prev_t, prev_e) = m.prev.unwrap_or((0.0, [0.0; 2]));
        for (c, (lanes, ch)) in self.channels.iter_mut().zip(&m.channels).enumerate() {
            lanes.sum_abs[lane] = ch.sum_abs;
            lanes.max_abs[lane] = ch.max_abs;
            lanes.ise[lane] = ch.ise;
            lanes.itse[lane] = ch.itse;
            lanes.iae[lane] = ch.iae;
            lanes.itae[lane] = ch.itae;
            lanes.band[lane] = ch.band;
            lanes.settled_since[lane] = ch.settled_since.unwrap_or(f64::NAN);
            lanes.prev_e[lane] = prev_e[c];
            lanes.prev_y[lane] = ch.prev_y;
            lanes.rise[lane] = ch.rise;
        }
        let prev_tau = m.prev_tau.unwrap_or([0.0; 2]);
        for c in 0..2 {
            self.prev_tau[c][lane] = prev_tau[c];
            self.peak[c][lane] = m.peak[c];
            self.variation[c][lane] = m.variation[c];
        }
        self.prev_t[lane] = prev_t;
        self.lyapunov_initial[lane] = m.lyapunov.initial;
        self.lyapunov_final[lane] = m.lyapunov.final_value;
        self.lyapunov_max[lane] = m.lyapunov.max;
        self.samples[lane] = m.samples;
        self.dt[lane] = m.dt;
        self.rising[lane] = m.channels.iter().any(|ch| ch.rise.pending());
    }

    /// Lane `lane`'s accumulator.
    pub fn get(&self, lane: usize) -> MetricsAccumulator {
        let recorded = self.samples[lane] > 0;
        let channel = |c: usize| {
            let l = &self.channels[c];
            let settled = l.settled_since[lane];
            ChannelAccumulator {
                sum_abs: l.sum_abs[lane],
                max_abs: l.max_abs[lane],
                ise: l.ise[lane],
                itse: l.itse[lane],
                iae: l.iae[lane],
                itae: l.itae[lane],
                rise: l.rise[lane],
                band: l.band[lane],
                settled_since: (!settled.is_nan()).then_some(settled),
                prev_y: l.prev_y[lane],
            }
        };
        let pair = |x: &[[f64; N]; 2]| [x[0][lane], x[1][lane]];
        MetricsAccumulator {
            channels: [channel(0), channel(1)],
            prev: recorded.then(|| {
                let e = [self.channels[0].prev_e[lane], self.channels[1].prev_e[lane]];
                (self.prev_t[lane], e)
            }),
            prev_tau: recorded.then(|| pair(&self.prev_tau)),
            peak: pair(&self.peak),
            variation: pair(&self.variation),
            lyapunov: LyapunovSummary {
                initial: self.lyapunov_initial[lane],
                final_value: self.lyapunov_final[lane],
                max: self.lyapunov_max[lane],
            },
            samples: self.samples[lane],
            dt: self.dt[lane],
        }
    }

    /// [`MetricsAccumulator::samples`] of lane `lane`.
    #[inline]
    pub fn samples(&self, lane: usize) -> u64 {
        self.samples[lane]
    }

    /// [`MetricsAccumulator::total`] of lane `lane`.
    #[inline]
    pub fn total(&self, lane: usize) -> TotalCriteria {
        let [a, b] = &self.channels;
        TotalCriteria {
            ise: a.ise[lane] + b.ise[lane],
            itse: a.itse[lane] + b.itse[lane],
            iae: a.iae[lane] + b.iae[lane],
            itae: a.itae[lane] + b.itae[lane],
        }
    }

    /// [`MetricsAccumulator::record`] of every lane: lane i records `t[i]`, `e[c][i]`,
    /// `y[c][i]`, `tau[c][i]` and `lyapunov[i]`. A lane whose run is over records too; the
    /// caller takes its accumulator before, and sets the next run's after.
    #[inline]
    pub fn record(
        &mut self,
        t: &[f64; N],
        e: &[[f64; N]; 2],
        y: &[[f64; N]; 2],
        tau: &[[f64; N]; 2],
        lyapunov: &[f64; N],
    ) {
        if self.rising.iter().any(|&r| r) {
            self.record_rise(t, y);
        }
        record_for_cpu(self, t, e, y, tau, lyapunov)
    }

    /// The rise times of the lanes that have one to settle, by the scalar code, before the
    /// lanes' previous outputs move on.
    fn record_rise(&mut self, t: &[f64; N], y: &[[f64; N]; 2]) {
        for lane in 0..N {
            if !self.rising[lane] {
                continue;
            }
            let prev_t = (self.samples[lane] > 0).then_some(self.prev_t[lane]);
            for (c, ch) in self.channels.iter_mut().enumerate() {
                let prev = prev_t.map(|t0| (t0, ch.prev_y[lane]));
                ch.rise[lane].record(prev, t[lane], y[c][lane]);
            }
            self.rising[lane] = self.channels.iter().any(|ch| ch.rise[lane].pending());
        }
    }

    /// Everything of [`MetricsAccumulator::record`] but the rise time, lane by lane.
    #[inline(always)]
    fn record_lanes(
        &mut self,
        t: &[f64; N],
        e: &[[f64; N]; 2],
        y: &[[f64; N]; 2],
        tau: &[[f64; N]; 2],
        lyapunov: &[f64; N],
    ) {
        for i in 0..N {
            // The scalar code's `if let Some(prev)`: the first sample integrates nothing.
            let first = self.samples[i] == 0;
            let (t0, t) = (self.prev_t[i], t[i]);
            let half = 0.5 * (t - t0);
            for c in 0..2 {
                let ch = &mut self.channels[c];
                let (e0, e) = (ch.prev_e[i], e[c][i]);
                let abs = e.abs();
                ch.sum_abs[i] += abs;
                ch.max_abs[i] = if abs > ch.max_abs[i] {
                    abs
                } else {
                    ch.max_abs[i]
                };
                let ise = ch.ise[i] + half * (e0 * e0 + e * e);
                let itse = ch.itse[i] + half * (t0 * e0 * e0 + t * e * e);
                let iae = ch.iae[i] + half * (e0.abs() + abs);
                let itae = ch.itae[i] + half * (t0 * e0.abs() + t * abs);
                ch.ise[i] = if first { ch.ise[i] } else { ise };
                ch.itse[i] = if first { ch.itse[i] } else { itse };
                ch.iae[i] = if first { ch.iae[i] } else { iae };
                ch.itae[i] = if first { ch.itae[i] } else { itae };
                let settled = ch.settled_since[i];
                ch.settled_since[i] = if abs > ch.band[i] {
                    f64::NAN
                } else if settled.is_nan() {
                    t
                } else {
                    settled
                };
                ch.prev_e[i] = e;
                ch.prev_y[i] = y[c][i];
                let abs_tau = tau[c][i].abs();
                self.peak[c][i] = if abs_tau > self.peak[c][i] {
                    abs_tau
                } else {
                    self.peak[c][i]
                };
                let variation = self.variation[c][i] + (tau[c][i] - self.prev_tau[c][i]).abs();
                self.variation[c][i] = if first {
                    self.variation[c][i]
                } else {
                    variation
                };
                self.prev_tau[c][i] = tau[c][i];
            }
            let l = lyapunov[i];
            self.lyapunov_initial[i] = if first { l } else { self.lyapunov_initial[i] };
            self.lyapunov_final[i] = l;
            self.lyapunov_max[i] = if l > self.lyapunov_max[i] {
                l
            } else {
                self.lyapunov_max[i]
            };
            self.prev_t[i] = t;
            self.samples[i] += 1;
        }
    }
}

/// [`MetricsLanes::record_lanes`] compiled for the widest vector unit the CPU has.
#[multiversion(targets("x86_64+avx512f", "x86_64+avx2"))]
fn record_for_cpu<const N: usize>(
    m: &mut MetricsLanes<N>,
    t: &[f64; N],
    e: &[[f64; N]; 2],
    y: &[[f64; N]; 2],
    tau: &[[f64; N]; 2],
    lyapunov: &[f64; N],
) {
    m.record_lanes(t, e, y, tau, lyapunov)
}

/// The metrics of a run under way, as the batched loop's caller sees them: the run's own
/// accumulator, or its lane of a [`MetricsLanes`].
#[derive(Debug, Clone, Copy)]
pub enum MetricsSoFar<'a, const N: usize> {
    Run(&'a MetricsAccumulator),
    Lane(&'a MetricsLanes<N>, usize),
}

impl<const N: usize> MetricsSoFar<'_, N> {
    /// [`MetricsAccumulator::samples`].
    #[inline]
    pub fn samples(&self) -> u64 {
        match *self {
            MetricsSoFar::Run(m) => m.samples(),
            MetricsSoFar::Lane(m, lane) => m.samples(lane),
        }
    }

    /// [`MetricsAccumulator::total`].
    #[inline]
    pub fn total(&self) -> TotalCriteria {
        match *self {
            MetricsSoFar::Run(m) => m.total(),
            MetricsSoFar::Lane(m, lane) => m.total(lane),
        }
    }

    /// [`MetricsAccumulator::finish`].
    pub fn finish(&self) -> Metrics {
        match *self {
            MetricsSoFar::Run(m) => m.finish(),
            MetricsSoFar::Lane(m, lane) => m.get(lane).finish(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Four runs of different references, outputs and torques, one starting late and one
    /// with a rise time, recorded in lanes and one by one.
    #[test]
    fn every_lane_accumulates_what_the_scalar_accumulator_does_bit_for_bit() {
        let dt = 1e-3;
        let start = |k: usize| {
            MetricsAccumulator::new(
                dt,
                [1.0 + k as f64, 0.5],
                [(k == 1).then_some(2.0), None],
                [0.1 * k as f64, 0.0],
            )
        };
        let mut lanes = MetricsLanes::<4>::default();
        let mut scalar: Vec<MetricsAccumulator> = (0..4).map(start).collect();
        for (k, m) in scalar.iter().enumerate() {
            lanes.set(k, m);
        }
        for step in 0..3000u32 {
            let mut t = [0.0; 4];
            let (mut e, mut y, mut tau) = ([[0.0; 4]; 2], [[0.0; 4]; 2], [[0.0; 4]; 2]);
            let mut lyapunov = [0.0; 4];
            for (k, m) in scalar.iter_mut().enumerate() {
                let s = f64::from(step) * dt;
                let decay = (-(3.0 + k as f64) * s).exp();
                t[k] = s;
                for c in 0..2 {
                    e[c][k] = decay * (1.0 + c as f64) * (7.0 * s + k as f64).cos();
                    y[c][k] = 2.0 * (1.0 - decay) + 0.1 * k as f64;
                    tau[c][k] = 40.0 * (13.0 * s).sin() - 3.0 * c as f64 + k as f64;
                }
                lyapunov[k] = 0.5 * (e[0][k] * e[0][k] + e[1][k] * e[1][k]);
                m.record(
                    t[k],
                    [e[0][k], e[1][k]],
                    [y[0][k], y[1][k]],
                    [tau[0][k], tau[1][k]],
                    lyapunov[k],
                );
            }
            lanes.record(&t, &e, &y, &tau, &lyapunov);
            // A run that starts late: lane 3 takes a fresh accumulator at step 1000.
            if step == 1000 {
                scalar[3] = start(3);
                lanes.set(3, &scalar[3]);
            }
            if step % 500 == 0 {
                for (k, m) in scalar.iter().enumerate() {
                    assert_eq!(lanes.samples(k), m.samples());
                    assert_eq!(lanes.total(k), m.total());
                }
            }
        }
        for (k, m) in scalar.iter().enumerate() {
            let (got, want) = (lanes.get(k).finish(), m.finish());
            assert_eq!(format!("{got:?}"), format!("{want:?}"), "lane {k}");
        }
        assert!(scalar[1].finish().v.rise_time_s.is_some(), "lane 1 rises");
    }
}
