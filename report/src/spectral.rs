//! Spectral estimation: Welch's averaged periodogram (Hann window, 50 % overlap, segment mean
//! removed, one-sided density scaling as scipy's `welch(..., scaling="density")`), the cross
//! spectrum, coherence, the magnitude ratio of two spectra and the tracking bandwidth read from
//! them. This is the frequency-domain comparison of the paper's Figs. 5, 6, 13 and 14.
//!
//! Signals are uniformly sampled with a validity mask: a segment is used only when every sample
//! in it is valid, so gaps cost segments instead of corrupting them.
//!
//! # Definitions
//!
//! With `X`, `Y` the windowed FFTs of a segment of the reference `x` and the estimate `y`,
//! `U = Σ w²` and `fs` the sample rate, the one-sided densities are
//! `Pxx = c·⟨|X|²⟩`, `Pyy = c·⟨|Y|²⟩`, `Pxy = c·⟨X* Y⟩` with `c = 2/(fs·U)` (1/(fs·U) at DC and
//! Nyquist), `⟨⟩` the mean over segments. Then
//! - magnitude ratio `10·log10(Pyy/Pxx)` dB (the two PSDs of the paper's figures, compared),
//! - coherence `γ² = |Pxy|²/(Pxx·Pyy)`,
//! - transfer function `H1 = Pxy/Pxx` (gain and phase of the estimate against the reference),
//! - tracking bandwidth: the highest frequency up to which, from the lowest non-zero bin on,
//!   `γ² ≥ 0.5` *and* the magnitude ratio stays within ±3 dB; the crossing is interpolated
//!   linearly between the last bin that passes and the first that fails. For an estimate that is
//!   the reference through a first-order lag `1/(1 + s/ωc)` the coherence is 1 and the ratio is
//!   `−10·log10(1 + (ω/ωc)²)`, which reaches −3 dB at `ω = 0.998·ωc`: the bandwidth is the lag's
//!   corner frequency.
//!
//! The bandwidth is read from spectra smoothed over 1/6-octave bands
//! ([`CrossSpectrum::smoothed`]): a single noisy bin must not end the band, and the smoothing
//! leaves the sparse low-frequency bins alone (below 12 bins it averages a bin with itself).

use std::sync::Arc;

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

/// The coherence a bin needs to count as tracked.
pub const MIN_COHERENCE: f64 = 0.5;

/// The largest magnitude-ratio deviation (dB) a bin may have to count as tracked.
pub const MAX_RATIO_DB: f64 = 3.0;

/// A Welch estimator of fixed segment length.
pub struct Welch {
    fs_hz: f64,
    nperseg: usize,
    hop: usize,
    window: Vec<f64>,
    window_power: f64,
    fft: Arc<dyn Fft<f64>>,
}

impl std::fmt::Debug for Welch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Welch")
            .field("fs_hz", &self.fs_hz)
            .field("nperseg", &self.nperseg)
            .finish()
    }
}

/// An auto spectrum.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    /// Bin frequencies, Hz (0 … fs/2).
    pub freq_hz: Vec<f64>,
    /// One-sided PSD, unit²/Hz.
    pub psd: Vec<f64>,
    /// Segments averaged.
    pub segments: usize,
}

/// Auto and cross spectra of a reference `x` and an estimate `y`.
#[derive(Debug, Clone, PartialEq)]
pub struct CrossSpectrum {
    /// Bin frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// PSD of the reference, unit²/Hz.
    pub pxx: Vec<f64>,
    /// PSD of the estimate, unit²/Hz.
    pub pyy: Vec<f64>,
    /// Cross spectrum `⟨X* Y⟩`, unit²/Hz.
    pub pxy: Vec<Complex<f64>>,
    /// Segments averaged.
    pub segments: usize,
}

impl Welch {
    /// An estimator for `fs_hz` with segments of `nperseg` samples (even, ≥ 8); `None` otherwise.
    pub fn new(fs_hz: f64, nperseg: usize) -> Option<Self> {
        if !(fs_hz.is_finite() && fs_hz > 0.0) || nperseg < 8 || !nperseg.is_multiple_of(2) {
            return None;
        }
        let window = hann(nperseg);
        let window_power = window.iter().map(|w| w * w).sum();
        let fft = FftPlanner::new().plan_fft_forward(nperseg);
        Some(Self {
            fs_hz,
            nperseg,
            hop: nperseg / 2,
            window,
            window_power,
            fft,
        })
    }

    /// Segment length, samples.
    pub fn nperseg(&self) -> usize {
        self.nperseg
    }

    /// Bin spacing, Hz.
    pub fn resolution_hz(&self) -> f64 {
        self.fs_hz / self.nperseg as f64
    }

    /// The bin frequencies, Hz.
    pub fn frequencies_hz(&self) -> Vec<f64> {
        (0..=self.nperseg / 2)
            .map(|k| k as f64 * self.resolution_hz())
            .collect()
    }

    /// Start indices of the segments that lie wholly in valid samples.
    pub fn segment_starts(&self, valid: &[bool]) -> Vec<usize> {
        segment_starts(valid, self.nperseg, self.hop)
    }

    fn spectrum_of(&self, x: &[f64], buffer: &mut [Complex<f64>]) {
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        for ((b, v), w) in buffer.iter_mut().zip(x).zip(&self.window) {
            *b = Complex::new((v - mean) * w, 0.0);
        }
        self.fft.process(buffer);
    }

    fn scale(&self, k: usize) -> f64 {
        let one_sided = if k == 0 || k == self.nperseg / 2 {
            1.0
        } else {
            2.0
        };
        one_sided / (self.fs_hz * self.window_power)
    }

    /// The PSD of `x`, using the segments where `valid` holds throughout.
    pub fn psd(&self, x: &[f64], valid: &[bool]) -> Spectrum {
        let bins = self.nperseg / 2 + 1;
        let mut psd = vec![0.0; bins];
        let mut buffer = vec![Complex::new(0.0, 0.0); self.nperseg];
        let starts = self.segment_starts(&valid[..valid.len().min(x.len())]);
        for &s in &starts {
            self.spectrum_of(&x[s..s + self.nperseg], &mut buffer);
            for (k, p) in psd.iter_mut().enumerate() {
                *p += buffer[k].norm_sqr() * self.scale(k);
            }
        }
        let segments = starts.len();
        if segments > 0 {
            psd.iter_mut().for_each(|p| *p /= segments as f64);
        }
        Spectrum {
            freq_hz: self.frequencies_hz(),
            psd,
            segments,
        }
    }

    /// Auto and cross spectra of the reference `x` and the estimate `y`.
    pub fn cross(&self, x: &[f64], y: &[f64], valid: &[bool]) -> CrossSpectrum {
        let bins = self.nperseg / 2 + 1;
        let mut pxx = vec![0.0; bins];
        let mut pyy = vec![0.0; bins];
        let mut pxy = vec![Complex::new(0.0, 0.0); bins];
        let mut bx = vec![Complex::new(0.0, 0.0); self.nperseg];
        let mut by = bx.clone();
        let n = x.len().min(y.len()).min(valid.len());
        let starts = self.segment_starts(&valid[..n]);
        for &s in &starts {
            self.spectrum_of(&x[s..s + self.nperseg], &mut bx);
            self.spectrum_of(&y[s..s + self.nperseg], &mut by);
            for k in 0..bins {
                let c = self.scale(k);
                pxx[k] += bx[k].norm_sqr() * c;
                pyy[k] += by[k].norm_sqr() * c;
                pxy[k] += bx[k].conj() * by[k] * c;
            }
        }
        let segments = starts.len();
        if segments > 0 {
            let m = segments as f64;
            pxx.iter_mut().for_each(|p| *p /= m);
            pyy.iter_mut().for_each(|p| *p /= m);
            pxy.iter_mut().for_each(|p| *p /= m);
        }
        CrossSpectrum {
            freq_hz: self.frequencies_hz(),
            pxx,
            pyy,
            pxy,
            segments,
        }
    }
}

impl CrossSpectrum {
    /// The spectra averaged over a band of `fraction` octave centred on each bin (for
    /// `fraction` = 1/6: the bins within ±1/12 octave). The lowest bins stay as they are, the
    /// high ones average many: the coherence and ratio read from the result have more degrees
    /// of freedom where the bins are dense, without blurring the low-frequency end.
    pub fn smoothed(&self, fraction: f64) -> CrossSpectrum {
        let n = self.pxx.len();
        let half = 2f64.powf(0.5 * fraction);
        let prefix = |v: &dyn Fn(usize) -> [f64; 4]| -> Vec<[f64; 4]> {
            let mut acc = [0.0; 4];
            let mut out = Vec::with_capacity(n + 1);
            out.push(acc);
            for k in 0..n {
                let x = v(k);
                for i in 0..4 {
                    acc[i] += x[i];
                }
                out.push(acc);
            }
            out
        };
        let sums = prefix(&|k| [self.pxx[k], self.pyy[k], self.pxy[k].re, self.pxy[k].im]);
        let mut out = self.clone();
        for k in 1..n {
            // Bins are uniform (f_j = j·df): the band is an index range.
            let lo = ((k as f64 / half).ceil() as usize).clamp(1, k);
            let hi = ((k as f64 * half).floor() as usize).clamp(k, n - 1);
            let m = (hi - lo + 1) as f64;
            let band = |i: usize| (sums[hi + 1][i] - sums[lo][i]) / m;
            out.pxx[k] = band(0);
            out.pyy[k] = band(1);
            out.pxy[k] = Complex::new(band(2), band(3));
        }
        out
    }

    /// Coherence `|Pxy|²/(Pxx·Pyy)` per bin (0 where a PSD is 0).
    pub fn coherence(&self) -> Vec<f64> {
        self.pxy
            .iter()
            .zip(self.pxx.iter().zip(&self.pyy))
            .map(|(xy, (xx, yy))| {
                let d = xx * yy;
                if d > 0.0 {
                    (xy.norm_sqr() / d).min(1.0)
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Magnitude ratio `10·log10(Pyy/Pxx)` per bin, dB.
    pub fn ratio_db(&self) -> Vec<f64> {
        self.pxx
            .iter()
            .zip(&self.pyy)
            .map(|(xx, yy)| db_ratio(*yy, *xx))
            .collect()
    }

    /// Gain of `H1 = Pxy/Pxx` per bin, dB.
    pub fn gain_db(&self) -> Vec<f64> {
        self.pxy
            .iter()
            .zip(&self.pxx)
            .map(|(xy, xx)| 2.0 * db_ratio(xy.norm(), *xx))
            .collect()
    }

    /// Phase of `H1 = Pxy/Pxx` per bin, degrees (negative: the estimate lags).
    pub fn phase_deg(&self) -> Vec<f64> {
        self.pxy.iter().map(|xy| xy.arg().to_degrees()).collect()
    }
}

/// `10·log10(a/b)`, floored at −300 dB for a zero numerator and 0 dB for an empty pair.
pub fn db_ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 && a > 0.0 {
        10.0 * (a / b).log10()
    } else if b > 0.0 {
        -300.0
    } else {
        0.0
    }
}

/// A PSD in dB (10·log10), floored at −300 dB.
pub fn to_db(psd: f64) -> f64 {
    if psd > 0.0 {
        10.0 * psd.log10()
    } else {
        -300.0
    }
}

/// The periodic Hann window of length `n` (scipy's `get_window("hann", n)`).
pub fn hann(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos())
        .collect()
}

/// Start indices of segments of `nperseg` samples, `hop` apart, lying wholly in valid samples;
/// after an invalid sample the next segment starts just past it.
pub fn segment_starts(valid: &[bool], nperseg: usize, hop: usize) -> Vec<usize> {
    let mut starts = Vec::new();
    if nperseg == 0 || hop == 0 {
        return starts;
    }
    let mut s = 0;
    while s + nperseg <= valid.len() {
        match valid[s..s + nperseg].iter().rposition(|v| !v) {
            Some(bad) => s += bad + 1,
            None => {
                starts.push(s);
                s += hop;
            }
        }
    }
    starts
}

/// The segment length for `valid`: the largest power of two `≤ target` (and `≥ min_len`) that
/// gives at least `min_segments` segments, else the largest that gives at least one; `None`
/// when not even `min_len` fits.
pub fn pick_nperseg(
    valid: &[bool],
    target: usize,
    min_len: usize,
    min_segments: usize,
) -> Option<usize> {
    let mut candidates = Vec::new();
    let mut n = target.max(min_len).next_power_of_two();
    if n > target {
        n /= 2;
    }
    while n >= min_len.max(8) {
        candidates.push(n);
        n /= 2;
    }
    let count = |n: usize| segment_starts(valid, n, n / 2).len();
    candidates
        .iter()
        .copied()
        .find(|&n| count(n) >= min_segments)
        .or_else(|| candidates.iter().copied().find(|&n| count(n) >= 1))
}

/// What ended the tracked band.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum BandLimit {
    /// The coherence fell below 0.5.
    Coherence,
    /// The estimate's PSD rose more than 3 dB above the reference's.
    RatioHigh,
    /// The estimate's PSD fell more than 3 dB below the reference's.
    RatioLow,
    /// Every bin up to the Nyquist frequency passed: the bandwidth is at least that.
    Nyquist,
}

/// A tracking bandwidth.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Bandwidth {
    /// The bandwidth, rad/s; `None` when even the lowest non-zero bin fails.
    pub radps: Option<f64>,
    /// What ended the band.
    pub limited_by: BandLimit,
}

/// The tracking bandwidth from the bin frequencies (any unit; the result is in the same unit),
/// the magnitude ratio (dB) and the coherence; see the module doc.
pub fn tracking_bandwidth(freq: &[f64], ratio_db: &[f64], coherence: &[f64]) -> Bandwidth {
    let n = freq.len().min(ratio_db.len()).min(coherence.len());
    let fails = |k: usize| -> Option<BandLimit> {
        if coherence[k] < MIN_COHERENCE {
            Some(BandLimit::Coherence)
        } else if ratio_db[k] > MAX_RATIO_DB {
            Some(BandLimit::RatioHigh)
        } else if ratio_db[k] < -MAX_RATIO_DB {
            Some(BandLimit::RatioLow)
        } else {
            None
        }
    };
    for k in 1..n {
        let Some(limit) = fails(k) else { continue };
        if k == 1 {
            return Bandwidth {
                radps: None,
                limited_by: limit,
            };
        }
        // Interpolate every criterion that fails here to its threshold; the earliest wins.
        let mut frac: f64 = 1.0;
        let crossing = |a: f64, b: f64, threshold: f64| -> f64 {
            if (a - b).abs() > 0.0 {
                ((a - threshold) / (a - b)).clamp(0.0, 1.0)
            } else {
                1.0
            }
        };
        if coherence[k] < MIN_COHERENCE {
            frac = frac.min(crossing(coherence[k - 1], coherence[k], MIN_COHERENCE));
        }
        if ratio_db[k] > MAX_RATIO_DB {
            frac = frac.min(crossing(ratio_db[k - 1], ratio_db[k], MAX_RATIO_DB));
        }
        if ratio_db[k] < -MAX_RATIO_DB {
            frac = frac.min(crossing(ratio_db[k - 1], ratio_db[k], -MAX_RATIO_DB));
        }
        return Bandwidth {
            radps: Some(freq[k - 1] + frac * (freq[k] - freq[k - 1])),
            limited_by: limit,
        };
    }
    Bandwidth {
        radps: (n > 1).then(|| freq[n - 1]),
        limited_by: BandLimit::Nyquist,
    }
}

/// Linear interpolation of `y(x)` at `x0` on increasing `x`; `None` outside.
pub fn interpolate(x: &[f64], y: &[f64], x0: f64) -> Option<f64> {
    let n = x.len().min(y.len());
    if n < 2 || x0.is_nan() || x0 < x[0] || x0 > x[n - 1] {
        return None;
    }
    let after = x[..n].partition_point(|&v| v <= x0).clamp(1, n - 1);
    let (x1, x2) = (x[after - 1], x[after]);
    let f = if x2 > x1 { (x0 - x1) / (x2 - x1) } else { 0.0 };
    Some(y[after - 1] + f * (y[after] - y[after - 1]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    #[test]
    fn white_noise_has_a_flat_density_of_variance_over_half_the_rate() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let normal = Normal::new(0.0, 2.0).unwrap();
        let x: Vec<f64> = (0..65_536).map(|_| normal.sample(&mut rng)).collect();
        let w = Welch::new(100.0, 1024).unwrap();
        let s = w.psd(&x, &vec![true; x.len()]);
        let mean: f64 = s.psd[10..500].iter().sum::<f64>() / 490.0;
        // σ² = 4 spread over 50 Hz: 0.08 /Hz.
        assert!((mean - 0.08).abs() < 0.08 * 0.03, "{mean}");
    }

    #[test]
    fn a_sine_integrates_to_its_power() {
        let fs = 200.0;
        let x: Vec<f64> = (0..20_000)
            .map(|i| 3.0 * (std::f64::consts::TAU * 14.0 * i as f64 / fs).sin())
            .collect();
        let w = Welch::new(fs, 2000).unwrap();
        let s = w.psd(&x, &vec![true; x.len()]);
        let power: f64 = s.psd.iter().sum::<f64>() * w.resolution_hz();
        assert!((power - 4.5).abs() < 4.5 * 1e-3, "{power}");
    }

    #[test]
    fn segments_skip_invalid_samples() {
        let mut valid = vec![true; 100];
        valid[30] = false;
        let starts = segment_starts(&valid, 20, 10);
        assert_eq!(starts, vec![0, 10, 31, 41, 51, 61, 71]);
    }

    #[test]
    fn a_delayed_copy_is_coherent_with_a_linear_phase() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let x: Vec<f64> = (0..40_000).map(|_| normal.sample(&mut rng)).collect();
        let y: Vec<f64> = (0..x.len())
            .map(|i| if i >= 2 { x[i - 2] } else { 0.0 })
            .collect();
        let w = Welch::new(100.0, 1024).unwrap();
        let c = w.cross(&x, &y, &vec![true; x.len()]);
        let coh = c.coherence();
        assert!(coh[5..400].iter().all(|&g| g > 0.98));
        // Two samples at 100 Hz: −360·f·0.02 degrees.
        let k = 100;
        let expected = -360.0 * c.freq_hz[k] * 0.02;
        assert!((c.phase_deg()[k] - expected).abs() < 1.0);
        assert!(c.ratio_db()[k].abs() < 0.2);
    }

    #[test]
    fn smoothing_keeps_a_flat_spectrum_and_low_bins() {
        let c = CrossSpectrum {
            freq_hz: (0..100).map(f64::from).collect(),
            pxx: (0..100).map(|k| if k == 3 { 5.0 } else { 1.0 }).collect(),
            pyy: vec![2.0; 100],
            pxy: vec![Complex::new(1.0, 1.0); 100],
            segments: 1,
        };
        let s = c.smoothed(1.0 / 6.0);
        assert_eq!(s.pxx[3], 5.0);
        assert!(s.pyy.iter().all(|v| (v - 2.0).abs() < 1e-12));
        assert!(s.pxy[80].re == 1.0 && s.pxy[80].im == 1.0);
    }

    #[test]
    fn bandwidth_interpolates_the_first_failure() {
        let f = [0.0, 1.0, 2.0, 3.0, 4.0];
        let ratio = [0.0, -1.0, -2.0, -4.0, -6.0];
        let coh = [1.0; 5];
        let b = tracking_bandwidth(&f, &ratio, &coh);
        assert_eq!(b.limited_by, BandLimit::RatioLow);
        assert!((b.radps.unwrap() - 2.5).abs() < 1e-12);
        let coh = [1.0, 0.9, 0.7, 0.3, 0.1];
        let b = tracking_bandwidth(&f, &[0.0; 5], &coh);
        assert_eq!(b.limited_by, BandLimit::Coherence);
        assert!((b.radps.unwrap() - 2.5).abs() < 1e-12);
        let b = tracking_bandwidth(&f, &[0.0; 5], &[1.0; 5]);
        assert_eq!(b.limited_by, BandLimit::Nyquist);
        assert_eq!(b.radps, Some(4.0));
    }

    #[test]
    fn nperseg_prefers_enough_segments() {
        let valid = vec![true; 10_000];
        assert_eq!(pick_nperseg(&valid, 4096, 64, 8), Some(2048));
        assert_eq!(pick_nperseg(&valid[..100], 4096, 64, 8), Some(64));
        assert_eq!(pick_nperseg(&valid[..50], 4096, 64, 8), None);
    }
}
