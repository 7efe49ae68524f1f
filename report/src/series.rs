//! Time series of a log as the analysis sees them: samples of an `N`-vector at irregular,
//! possibly gappy instants, read as the piecewise-linear signal through them.
//!
//! Every average in the report — the trailing moving averages of the sustained wind (the paper's
//! Eq. 1, by time, not by sample count), the moving variance of the turbulence and the cell means
//! that put two topics of different rates onto one uniform grid — is an exact integral of that
//! interpolant over the covered part of an interval. An interval between two samples that is
//! longer than the series' gap limit is not interpolated: it is a gap, counted as uncovered.
//!
//! Non-finite samples, and with [`Series::within`] samples outside a physical range, are dropped
//! when a series is built (and counted); samples are sorted by time and a repeated instant keeps
//! its first sample.

/// Shortest interval that counts as a gap, s (the contract's `fill` rule).
pub const GAP_S: f64 = 0.1;

/// How many median sampling intervals an interval may span before it is a gap, for slow topics.
const GAP_INTERVALS: f64 = 2.5;

/// Integrals of a series over an interval: `∫x dt`, `∫x² dt` per component and the covered time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moments<const N: usize> {
    /// `∫ x dt` per component.
    pub sum: [f64; N],
    /// `∫ x² dt` per component.
    pub sum_sq: [f64; N],
    /// Covered time, s.
    pub covered_s: f64,
}

impl<const N: usize> Moments<N> {
    const ZERO: Self = Self {
        sum: [0.0; N],
        sum_sq: [0.0; N],
        covered_s: 0.0,
    };

    fn minus(&self, other: &Self) -> Self {
        let mut out = *self;
        for i in 0..N {
            out.sum[i] -= other.sum[i];
            out.sum_sq[i] -= other.sum_sq[i];
        }
        out.covered_s -= other.covered_s;
        out
    }

    /// Time mean per component; `None` when nothing is covered.
    pub fn mean(&self) -> Option<[f64; N]> {
        (self.covered_s > 0.0).then(|| self.sum.map(|s| s / self.covered_s))
    }

    /// Time (population) standard deviation per component; `None` when nothing is covered.
    pub fn std(&self) -> Option<[f64; N]> {
        let mean = self.mean()?;
        let mut out = [0.0; N];
        for i in 0..N {
            out[i] = (self.sum_sq[i] / self.covered_s - mean[i] * mean[i])
                .max(0.0)
                .sqrt();
        }
        Some(out)
    }
}

/// Sampling statistics of a series, for the summary.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    schemars::JsonSchema,
)]
pub struct SeriesInfo {
    /// Samples kept.
    pub samples: usize,
    /// Samples dropped because a component was not finite.
    pub non_finite_skipped: usize,
    /// Samples dropped because a component was outside the signal's physical range.
    #[serde(default)]
    pub out_of_range_skipped: usize,
    /// Samples dropped because their instant repeated an earlier one.
    pub duplicates_skipped: usize,
    /// Median sampling rate, Hz (0 with fewer than two samples).
    pub rate_hz: f64,
    /// Intervals longer than the gap limit.
    pub gaps: usize,
    /// Longest interval between samples, s.
    pub longest_gap_s: f64,
    /// The gap limit used, s.
    pub gap_limit_s: f64,
    /// First sample, s on the report's time axis.
    pub first_s: f64,
    /// Last sample, s on the report's time axis.
    pub last_s: f64,
}

/// An `N`-vector signal sampled at irregular instants (seconds on the report's time axis).
#[derive(Debug, Clone)]
pub struct Series<const N: usize> {
    t_s: Vec<f64>,
    x: Vec<[f64; N]>,
    /// `cum[i]`: the moments from the first sample to sample `i`.
    cum: Vec<Moments<N>>,
    gap_limit_s: f64,
    info: SeriesInfo,
}

impl<const N: usize> Series<N> {
    /// Builds a series; non-finite samples are dropped, samples sorted, repeated instants dropped.
    pub fn new(samples: impl IntoIterator<Item = (f64, [f64; N])>) -> Self {
        Self::within(samples, f64::NEG_INFINITY..=f64::INFINITY)
    }

    /// Like [`Series::new`], also dropping (and counting) samples with a component outside
    /// `range`: a value no sensor or filter of a flying helicopter gives is a fault, and its
    /// square would swamp (or overflow) every sum it entered.
    pub fn within(
        samples: impl IntoIterator<Item = (f64, [f64; N])>,
        range: std::ops::RangeInclusive<f64>,
    ) -> Self {
        let mut raw: Vec<(f64, [f64; N])> = Vec::new();
        let mut non_finite = 0;
        let mut out_of_range = 0;
        for (t, x) in samples {
            if !(t.is_finite() && x.iter().all(|v| v.is_finite())) {
                non_finite += 1;
            } else if !x.iter().all(|v| range.contains(v)) {
                out_of_range += 1;
            } else {
                raw.push((t, x));
            }
        }
        raw.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut t_s = Vec::with_capacity(raw.len());
        let mut x = Vec::with_capacity(raw.len());
        let mut duplicates = 0;
        for (t, v) in raw {
            if t_s.last().is_some_and(|&last| t <= last) {
                duplicates += 1;
                continue;
            }
            t_s.push(t);
            x.push(v);
        }
        let median_dt = median_interval(&t_s);
        let gap_limit_s = GAP_S.max(GAP_INTERVALS * median_dt);
        let mut cum = Vec::with_capacity(t_s.len());
        let mut acc = Moments::ZERO;
        let mut gaps = 0;
        let mut longest = 0.0f64;
        for i in 0..t_s.len() {
            if i > 0 {
                let h = t_s[i] - t_s[i - 1];
                longest = longest.max(h);
                if h <= gap_limit_s {
                    for (k, (&a, &b)) in x[i - 1].iter().zip(&x[i]).enumerate() {
                        acc.sum[k] += 0.5 * h * (a + b);
                        acc.sum_sq[k] += h * (a * a + a * b + b * b) / 3.0;
                    }
                    acc.covered_s += h;
                } else {
                    gaps += 1;
                }
            }
            cum.push(acc);
        }
        let info = SeriesInfo {
            samples: t_s.len(),
            non_finite_skipped: non_finite,
            out_of_range_skipped: out_of_range,
            duplicates_skipped: duplicates,
            rate_hz: if median_dt > 0.0 {
                1.0 / median_dt
            } else {
                0.0
            },
            gaps,
            longest_gap_s: longest,
            gap_limit_s,
            first_s: t_s.first().copied().unwrap_or(0.0),
            last_s: t_s.last().copied().unwrap_or(0.0),
        };
        Self {
            t_s,
            x,
            cum,
            gap_limit_s,
            info,
        }
    }

    /// Sampling statistics.
    pub fn info(&self) -> SeriesInfo {
        self.info
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// True when there is no sample.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// Sample instants, s.
    pub fn times(&self) -> &[f64] {
        &self.t_s
    }

    /// Sample values.
    pub fn values(&self) -> &[[f64; N]] {
        &self.x
    }

    /// The same samples with every instant moved by `dt_s`.
    pub fn shifted(&self, dt_s: f64) -> Self {
        Self::new(self.t_s.iter().zip(&self.x).map(|(t, x)| (t + dt_s, *x)))
    }

    /// Index `i` of the interval `[t_i, t_{i+1})` holding `t`, if `t` is inside the series.
    fn interval(&self, t: f64) -> Option<usize> {
        let n = self.t_s.len();
        if n < 2 || t.is_nan() || t < self.t_s[0] || t > self.t_s[n - 1] {
            return None;
        }
        // partition_point gives the first sample after t; t lies in the interval before it.
        let after = self.t_s.partition_point(|&s| s <= t);
        Some(after.saturating_sub(1).min(n - 2))
    }

    /// The interpolated value at `t`; `None` outside the series or inside a gap.
    pub fn value_at(&self, t: f64) -> Option<[f64; N]> {
        let i = self.interval(t)?;
        let (t0, t1) = (self.t_s[i], self.t_s[i + 1]);
        let h = t1 - t0;
        if t == t0 {
            return Some(self.x[i]);
        }
        if t == t1 {
            return Some(self.x[i + 1]);
        }
        if h > self.gap_limit_s {
            return None;
        }
        let f = (t - t0) / h;
        let mut out = [0.0; N];
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.x[i][k] + f * (self.x[i + 1][k] - self.x[i][k]);
        }
        Some(out)
    }

    /// The cumulative moments from the first sample to `t`.
    fn cumulative(&self, t: f64) -> Moments<N> {
        let n = self.t_s.len();
        if n < 2 || t.is_nan() || t <= self.t_s[0] {
            return Moments::ZERO;
        }
        if t >= self.t_s[n - 1] {
            return self.cum[n - 1];
        }
        let Some(i) = self.interval(t) else {
            return Moments::ZERO;
        };
        let mut m = self.cum[i];
        let (t0, t1) = (self.t_s[i], self.t_s[i + 1]);
        let h = t1 - t0;
        if h <= self.gap_limit_s {
            let tau = t - t0;
            for k in 0..N {
                let a = self.x[i][k];
                let slope = (self.x[i + 1][k] - a) / h;
                m.sum[k] += a * tau + 0.5 * slope * tau * tau;
                m.sum_sq[k] +=
                    a * a * tau + a * slope * tau * tau + slope * slope * tau * tau * tau / 3.0;
            }
            m.covered_s += tau;
        }
        m
    }

    /// The moments of the interpolant over `[a, b]`.
    pub fn moments(&self, a: f64, b: f64) -> Moments<N> {
        if a.is_nan() || b.is_nan() || b <= a {
            return Moments::ZERO;
        }
        self.cumulative(b).minus(&self.cumulative(a))
    }

    /// The time mean over the trailing window `(t − window_s, t]`, with its fill (covered share
    /// of the window); `None` when less than `min_fill` of the window is covered.
    pub fn trailing_mean(&self, t: f64, window_s: f64, min_fill: f64) -> Option<([f64; N], f64)> {
        let m = self.moments(t - window_s, t);
        let fill = m.covered_s / window_s;
        if fill < min_fill {
            return None;
        }
        m.mean().map(|mean| (mean, fill))
    }

    /// The mean over the cell `[t − dt/2, t + dt/2]` (a box filter: the anti-alias step of a
    /// resampling to a coarser grid, and close to linear interpolation for a finer one); `None`
    /// when less than half of the cell is covered.
    pub fn cell_mean(&self, t: f64, dt: f64) -> Option<[f64; N]> {
        let m = self.moments(t - 0.5 * dt, t + 0.5 * dt);
        if m.covered_s < 0.5 * dt {
            return None;
        }
        m.mean()
    }

    /// Cell means on every point of `grid`.
    pub fn resample(&self, grid: &Grid) -> Vec<Option<[f64; N]>> {
        grid.times().map(|t| self.cell_mean(t, grid.dt_s)).collect()
    }
}

/// The median interval between consecutive instants, s (0 with fewer than two).
pub fn median_interval(t_s: &[f64]) -> f64 {
    let mut d: Vec<f64> = t_s.windows(2).map(|w| w[1] - w[0]).collect();
    if d.is_empty() {
        return 0.0;
    }
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

/// Most points a grid of the report may have (a day at 20 Hz is 1.7 million): a bogus timestamp
/// far from the others must coarsen the grid, not exhaust the memory.
pub const MAX_GRID_POINTS: usize = 5_000_000;

/// The spacing for a grid over `span_s` at `rate_hz`, coarsened to stay within
/// [`MAX_GRID_POINTS`].
pub fn grid_spacing(span_s: f64, rate_hz: f64) -> f64 {
    (1.0 / rate_hz).max(span_s / MAX_GRID_POINTS as f64)
}

/// A uniform time grid `t0 + k·dt`, `k = 0..n`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// First instant, s.
    pub t0_s: f64,
    /// Spacing, s.
    pub dt_s: f64,
    /// Number of points.
    pub n: usize,
}

impl Grid {
    /// The grid of spacing `dt_s` covering `[from_s, to_s]`.
    pub fn covering(from_s: f64, to_s: f64, dt_s: f64) -> Self {
        let n = if to_s >= from_s && dt_s > 0.0 {
            // Truncation is the intent: the last point must not pass to_s.
            ((to_s - from_s) / dt_s + 1e-9).floor() as usize + 1
        } else {
            0
        };
        Self {
            t0_s: from_s,
            dt_s,
            n,
        }
    }

    /// Sample rate, Hz.
    pub fn rate_hz(&self) -> f64 {
        1.0 / self.dt_s
    }

    /// The instant of point `k`.
    pub fn time(&self, k: usize) -> f64 {
        self.t0_s + k as f64 * self.dt_s
    }

    /// Every instant.
    pub fn times(&self) -> impl ExactSizeIterator<Item = f64> + '_ {
        (0..self.n).map(|k| self.time(k))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> Series<1> {
        Series::new((0..=100).map(|i| (i as f64 * 0.01, [i as f64 * 0.01])))
    }

    #[test]
    fn the_mean_of_a_ramp_is_its_midpoint() {
        let s = ramp();
        let m = s.moments(0.2, 0.6);
        assert!((m.covered_s - 0.4).abs() < 1e-12);
        assert!((m.mean().unwrap()[0] - 0.4).abs() < 1e-12);
        // ∫ t² dt over [0.2, 0.6] = (0.216 − 0.008)/3.
        assert!((m.sum_sq[0] - 0.208 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn partial_intervals_are_integrated_exactly() {
        let s = ramp();
        let m = s.moments(0.123, 0.4567);
        assert!((m.mean().unwrap()[0] - 0.5 * (0.123 + 0.4567)).abs() < 1e-12);
    }

    #[test]
    fn a_gap_is_not_covered_and_not_interpolated() {
        let s = Series::new(
            (0..10)
                .map(|i| (i as f64 * 0.01, [1.0]))
                .chain((0..10).map(|i| (1.0 + i as f64 * 0.01, [3.0]))),
        );
        assert_eq!(s.info().gaps, 1);
        assert!(s.value_at(0.5).is_none());
        let m = s.moments(0.0, 2.0);
        assert!((m.covered_s - 0.18).abs() < 1e-12);
        assert!((m.mean().unwrap()[0] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn non_finite_and_repeated_samples_are_dropped() {
        let s = Series::new([
            (0.0, [1.0]),
            (0.01, [f64::NAN]),
            (0.01, [2.0]),
            (0.01, [5.0]),
            (0.02, [3.0]),
        ]);
        assert_eq!(s.len(), 3);
        assert_eq!(s.info().non_finite_skipped, 1);
        assert_eq!(s.info().duplicates_skipped, 1);
        assert_eq!(s.value_at(0.015), Some([2.5]));
    }

    #[test]
    fn samples_outside_the_range_are_dropped_and_counted() {
        let s = Series::within(
            [
                (0.0, [1.0]),
                (0.01, [1e300]),
                (0.02, [-1e300]),
                (0.03, [3.0]),
            ],
            -80.0..=80.0,
        );
        assert_eq!(s.len(), 2);
        assert_eq!(s.info().out_of_range_skipped, 2);
        assert_eq!(s.info().non_finite_skipped, 0);
        let sd = s.moments(0.0, 0.03).std().unwrap()[0];
        assert!(sd.is_finite() && sd > 0.0, "{sd}");
    }

    #[test]
    fn the_standard_deviation_of_a_sine_is_amplitude_over_root_two() {
        let s = Series::new((0..=20_000).map(|i| {
            let t = i as f64 * 0.001;
            (t, [2.0 * (std::f64::consts::TAU * t).sin()])
        }));
        let sd = s.moments(0.0, 20.0).std().unwrap()[0];
        assert!((sd - 2.0 / 2f64.sqrt()).abs() < 1e-4, "{sd}");
    }

    #[test]
    fn a_grid_covers_its_interval_inclusively() {
        let g = Grid::covering(0.0, 1.0, 0.1);
        assert_eq!(g.n, 11);
        assert!((g.time(10) - 1.0).abs() < 1e-12);
    }
}
