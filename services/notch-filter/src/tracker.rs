//! The vibration-line tracker: finds the rotor lines in the IMU stream itself, for a vehicle
//! whose rotor speed nobody told the filter (as PX4's gyro FFT and Betaflight's dynamic notch
//! do), and measures them as a cross-check where the lines are known.
//!
//! **Spectrum.** The last `N = fft_size` input samples of each of the six channels are kept in
//! a ring. Every `hop` samples a spectrum is made: channel `c`'s FFT runs on the `c`-th sample
//! of the hop (one 256-point FFT per sample at most, so no sample pays for six), on its ring
//! with the mean removed and a Hann window `w[n] = sin²(π n/N)`. Each channel's power
//! `|X[k]|²` is divided by its own median over the band (so gyro rad/s and accelerometer m/s²
//! weigh alike) and the six are summed: `S[k]`. The band is `[min_hz, max_rate_fraction·fs]`.
//!
//! **Peaks.** A bin `k` of the band is a line when `S[k] ≥ 10^(margin_db/10) · median(S)` and
//! `S[k]` is the largest of `S[k−2..=k+2]` (a Hann side lobe lies 2.5 bins from its main lobe),
//! and it is a tone: `S[k] ≥ 10^(tonality_db/10) · S[j]` for `j = k±3, k±4` (a tone's main lobe
//! spans ±2 bins and its side lobes are 31 dB down; the broad hump of the aircraft's own motion
//! near the bottom of the band is within a few dB over that span and gets no notch).
//! The strongest come first, and a peak within 4 bins of a stronger one is that line's
//! leakage. The frequency is refined by Grandke's estimator for the Hann window: with
//! `α = √(S[k±1]/S[k])` of the larger neighbour, a tone `δ` bins from `k` has
//! `α = (1 + δ)/(2 − δ)`, so `δ = (2α − 1)/(α + 1)` (exact for one tone without noise).
//!
//! **Lines and hysteresis.** Up to [`MAX_TRACKED_LINES`] lines are followed. A peak within two
//! bins of a followed line updates it; any other peak starts a candidate. A candidate seen in
//! `confirm` consecutive spectra is *confirmed*; a confirmed line not seen for `release_s` is
//! dropped (until then it holds its last frequency). The spectrum describes the middle of its
//! window, `N/2` samples ago, so a drifting line is extrapolated to now with its measured rate
//! of change (smoothed over spectra): `f = f_measured + ḟ · N/(2 fs)`.
//!
//! After [`Tracker::new`] nothing here allocates: the FFT plan, its scratch and every buffer
//! are made there.

use std::fmt;
use std::sync::Arc;

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

use crate::config::{MAX_TRACKED_LINES, TrackerSpec};
use crate::notch::CHANNELS;

/// Peaks considered per spectrum (the strongest are kept).
const MAX_PEAKS: usize = 32;

/// Bins either side within which a peak must be the largest (Hann side lobes are 2.5 bins out).
const PEAK_HALF_WIDTH: usize = 2;
/// Bins from a tone's peak to where the spectrum is clear of its main lobe (see the docs).
const TONE_CLEAR_BINS: usize = 3;

/// Bins around a stronger peak where a weaker one is taken for its leakage.
const LEAKAGE_BINS: f64 = 4.0;

/// Bins within which a peak continues a followed line.
const ASSOCIATION_BINS: f64 = 2.0;

/// Weight of the newest rate-of-change measurement of a line (exponential smoothing).
const RATE_SMOOTHING: f64 = 0.25;

/// One followed line.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Line {
    /// Whether the slot holds a line.
    pub used: bool,
    /// Seen in `confirm` consecutive spectra (it deserves a notch).
    pub confirmed: bool,
    /// Frequency now (extrapolated to the newest sample), Hz.
    pub frequency_hz: f64,
    /// Measured frequency at the middle of the latest window that saw it, Hz.
    measured_hz: f64,
    /// Smoothed rate of change of the frequency, Hz/s.
    rate_hzps: f64,
    /// Consecutive spectra that saw it.
    hits: u32,
    /// Spectrum index that saw it last.
    last_seen: u64,
    /// `S[k]/median(S)` of the latest sighting.
    pub strength: f64,
}

/// The line tracker (see the module doc).
#[derive(Clone)]
pub struct Tracker {
    spec: TrackerSpec,
    fft: Arc<dyn Fft<f64>>,
    window: Vec<f64>,
    /// Ring of the last N samples, channel after channel.
    ring: Vec<f64>,
    last_input: [f64; CHANNELS],
    head: usize,
    filled: usize,
    /// Position in the current hop (samples since the hop started).
    phase: usize,
    buffer: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
    /// Summed normalised power of the current spectrum, bins 0..=N/2.
    power: Vec<f64>,
    channel_power: Vec<f64>,
    median_scratch: Vec<f64>,
    lines: [Line; MAX_TRACKED_LINES],
    spectra: u64,
}

impl fmt::Debug for Tracker {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Tracker")
            .field("spec", &self.spec)
            .field("filled", &self.filled)
            .field("spectra", &self.spectra)
            .field("lines", &self.lines)
            .finish_non_exhaustive()
    }
}

/// Median of `values` using `scratch` (same length or longer); 0 for an empty slice.
fn median(values: &[f64], scratch: &mut [f64]) -> f64 {
    let Some(s) = scratch.get_mut(..values.len()) else {
        return 0.0;
    };
    if s.is_empty() {
        return 0.0;
    }
    s.copy_from_slice(values);
    let mid = s.len() / 2;
    let (_, m, _) = s.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

impl Tracker {
    /// A tracker for a validated `[tracker]` table; allocates its buffers and FFT plan.
    pub fn new(spec: &TrackerSpec) -> Self {
        let n = spec.fft_size;
        let fft = FftPlanner::new().plan_fft_forward(n);
        let scratch_len = fft.get_inplace_scratch_len();
        let window = (0..n)
            .map(|i| {
                let s = (std::f64::consts::PI * i as f64 / n as f64).sin();
                s * s
            })
            .collect();
        Self {
            spec: *spec,
            fft,
            window,
            ring: vec![0.0; n * CHANNELS],
            last_input: [0.0; CHANNELS],
            head: 0,
            filled: 0,
            phase: 0,
            buffer: vec![Complex::new(0.0, 0.0); n],
            scratch: vec![Complex::new(0.0, 0.0); scratch_len],
            power: vec![0.0; n / 2 + 1],
            channel_power: vec![0.0; n / 2 + 1],
            median_scratch: vec![0.0; n / 2 + 1],
            lines: [Line::default(); MAX_TRACKED_LINES],
            spectra: 0,
        }
    }

    /// The configuration.
    pub fn spec(&self) -> &TrackerSpec {
        &self.spec
    }

    /// The followed lines (slots; `used` says which hold one).
    pub fn lines(&self) -> &[Line; MAX_TRACKED_LINES] {
        &self.lines
    }

    /// Spectra analysed since start.
    pub fn spectra(&self) -> u64 {
        self.spectra
    }

    /// The band searched at `sample_rate_hz`: (lowest, highest) frequency, Hz.
    pub fn band_hz(&self, sample_rate_hz: f64) -> (f64, f64) {
        (
            self.spec.min_hz,
            self.spec.max_rate_fraction * sample_rate_hz,
        )
    }

    /// Forgets the window (after a change of the sample rate: old samples are at another
    /// spacing); the followed lines are kept.
    pub fn restart_window(&mut self) {
        self.filled = 0;
        self.phase = 0;
    }

    /// Takes one input sample (non-finite channels hold their last finite value). Returns
    /// true when a spectrum was analysed with this sample (the lines may have changed).
    pub fn push(&mut self, x: &[f64; CHANNELS], sample_rate_hz: f64) -> bool {
        let n = self.spec.fft_size;
        for (c, (v, last)) in x.iter().zip(self.last_input.iter_mut()).enumerate() {
            if v.is_finite() {
                *last = *v;
            }
            if let Some(slot) = self.ring.get_mut(c * n + self.head) {
                *slot = *last;
            }
        }
        self.head = (self.head + 1) % n;
        if self.filled < n {
            self.filled += 1;
            if self.filled < n {
                return false;
            }
        }
        let phase = self.phase;
        self.phase += 1;
        if self.phase >= self.spec.hop {
            self.phase = 0;
        }
        if phase < CHANNELS {
            self.channel_spectrum(phase, sample_rate_hz);
            false
        } else if phase == CHANNELS {
            self.analyse(sample_rate_hz);
            true
        } else {
            false
        }
    }

    /// Bins of the band at `sample_rate_hz`: (first, last), inclusive.
    fn band_bins(&self, sample_rate_hz: f64) -> (usize, usize) {
        let n = self.spec.fft_size as f64;
        let lo = (self.spec.min_hz * n / sample_rate_hz).ceil().max(1.0) as usize;
        let hi = ((self.spec.max_rate_fraction * n).floor() as usize).min(self.spec.fft_size / 2);
        (lo, hi)
    }

    /// Adds channel `c`'s normalised power to the spectrum (the first channel starts it).
    fn channel_spectrum(&mut self, c: usize, sample_rate_hz: f64) {
        let n = self.spec.fft_size;
        if c == 0 {
            self.power.fill(0.0);
        }
        let Some(ring) = self.ring.get(c * n..(c + 1) * n) else {
            return;
        };
        let mean = ring.iter().sum::<f64>() / n as f64;
        // Oldest sample first: the ring's head is the next slot to be written.
        let (newer, older) = ring.split_at(self.head);
        for ((b, v), w) in self
            .buffer
            .iter_mut()
            .zip(older.iter().chain(newer))
            .zip(&self.window)
        {
            *b = Complex::new((v - mean) * w, 0.0);
        }
        self.fft
            .process_with_scratch(&mut self.buffer, &mut self.scratch);
        for (p, b) in self.channel_power.iter_mut().zip(&self.buffer) {
            *p = b.norm_sqr();
        }
        let (lo, hi) = self.band_bins(sample_rate_hz);
        let floor = match self.channel_power.get(lo..=hi) {
            Some(band) => median(band, &mut self.median_scratch),
            None => 0.0,
        };
        // A channel without noise (a constant, a simulated ideal sensor) has no floor to
        // measure against; it cannot show a line either.
        if floor > 0.0 && floor.is_finite() {
            for (s, p) in self.power.iter_mut().zip(&self.channel_power) {
                *s += p / floor;
            }
        }
    }

    /// Finds the peaks of the finished spectrum and updates the lines.
    fn analyse(&mut self, sample_rate_hz: f64) {
        self.spectra += 1;
        let n = self.spec.fft_size;
        let bin_hz = sample_rate_hz / n as f64;
        let (lo, hi) = self.band_bins(sample_rate_hz);
        let floor = match self.power.get(lo..=hi) {
            Some(band) => median(band, &mut self.median_scratch),
            None => 0.0,
        };
        let mut peaks = [(0.0f64, 0.0f64); MAX_PEAKS];
        let mut found = 0;
        if floor > 0.0 && floor.is_finite() {
            let threshold = floor * 10f64.powf(self.spec.margin_db / 10.0);
            let tonality = 10f64.powf(self.spec.tonality_db / 10.0);
            found = self.peaks(lo, hi, threshold, tonality, floor, &mut peaks);
        }
        // Strongest first, then a weaker peak near a stronger one is its leakage.
        let peaks = peaks.get_mut(..found).unwrap_or_default();
        peaks.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
        let mut kept = [(0.0f64, 0.0f64); MAX_TRACKED_LINES];
        let mut n_kept = 0;
        for &(strength, bin) in peaks.iter() {
            if n_kept >= MAX_TRACKED_LINES {
                break;
            }
            let leak = kept
                .iter()
                .take(n_kept)
                .any(|(_, b)| (b - bin).abs() < LEAKAGE_BINS);
            if !leak && let Some(slot) = kept.get_mut(n_kept) {
                *slot = (strength, bin);
                n_kept += 1;
            }
        }
        let kept = kept.get(..n_kept).unwrap_or_default();
        self.update_lines(kept, bin_hz, sample_rate_hz);
    }

    /// Local maxima above `threshold` in bins `lo..=hi` that stand `tonality` (a power ratio)
    /// above the spectrum 3 and 4 bins to either side, refined: (S/floor, fractional bin).
    fn peaks(
        &self,
        lo: usize,
        hi: usize,
        threshold: f64,
        tonality: f64,
        floor: f64,
        out: &mut [(f64, f64); MAX_PEAKS],
    ) -> usize {
        let p = &self.power;
        let last = p.len().saturating_sub(1);
        let mut found = 0;
        for k in lo..=hi {
            let Some(&pk) = p.get(k) else { break };
            if pk < threshold {
                continue;
            }
            let from = k.saturating_sub(PEAK_HALF_WIDTH);
            let to = (k + PEAK_HALF_WIDTH).min(last);
            let is_max = (from..=to).all(|j| {
                let pj = p.get(j).copied().unwrap_or(0.0);
                // Ties go to the lower bin.
                j == k || (j < k && pj < pk) || (j > k && pj <= pk)
            });
            let tonal = [
                k.wrapping_sub(TONE_CLEAR_BINS),
                k.wrapping_sub(TONE_CLEAR_BINS + 1),
            ]
            .into_iter()
            .chain([k + TONE_CLEAR_BINS, k + TONE_CLEAR_BINS + 1])
            .all(|j| p.get(j).is_none_or(|pj| pk >= tonality * pj));
            if !is_max || !tonal {
                continue;
            }
            let left = if k > 0 {
                p.get(k - 1).copied().unwrap_or(0.0)
            } else {
                0.0
            };
            let right = p.get(k + 1).copied().unwrap_or(0.0);
            let (neighbour, side) = if right >= left {
                (right, 1.0)
            } else {
                (left, -1.0)
            };
            let alpha = (neighbour / pk).sqrt();
            // α < 1/2 only by noise on a tone at the bin centre.
            let delta = ((2.0 * alpha - 1.0) / (alpha + 1.0)).clamp(0.0, 0.5);
            let peak = (pk / floor, k as f64 + side * delta);
            if found < MAX_PEAKS {
                if let Some(slot) = out.get_mut(found) {
                    *slot = peak;
                }
                found += 1;
            } else if let Some(weakest) = out.iter_mut().min_by(|a, b| a.0.total_cmp(&b.0))
                && weakest.0 < peak.0
            {
                *weakest = peak;
            }
        }
        found
    }

    fn update_lines(&mut self, peaks: &[(f64, f64)], bin_hz: f64, sample_rate_hz: f64) {
        let spectrum = self.spectra;
        let hop_s = self.spec.hop as f64 / sample_rate_hz;
        // The window's middle is N/2 samples ago; the spectrum is taken CHANNELS samples into
        // the hop, after the first channel's FFT.
        let lag_s = (self.spec.fft_size as f64 / 2.0) / sample_rate_hz;
        let mut matched = [false; MAX_TRACKED_LINES];
        for &(strength, bin) in peaks {
            let f = bin * bin_hz;
            // The nearest followed line not yet matched in this spectrum.
            let nearest = self
                .lines
                .iter()
                .enumerate()
                .filter(|(i, l)| l.used && !matched.get(*i).copied().unwrap_or(true))
                .map(|(i, l)| (i, (l.measured_hz - f).abs()))
                .filter(|(_, d)| *d <= ASSOCIATION_BINS * bin_hz)
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(i, _)| i);
            match nearest {
                Some(i) => {
                    if let (Some(l), Some(m)) = (self.lines.get_mut(i), matched.get_mut(i)) {
                        *m = true;
                        let gap_s = (spectrum - l.last_seen) as f64 * hop_s;
                        if gap_s > 0.0 && l.hits > 0 {
                            let rate = (f - l.measured_hz) / gap_s;
                            l.rate_hzps += RATE_SMOOTHING * (rate - l.rate_hzps);
                        }
                        l.measured_hz = f;
                        l.frequency_hz = f + l.rate_hzps * lag_s;
                        l.strength = strength;
                        l.hits = if spectrum == l.last_seen + 1 {
                            l.hits.saturating_add(1)
                        } else {
                            1
                        };
                        l.last_seen = spectrum;
                        if l.hits >= self.spec.confirm {
                            l.confirmed = true;
                        }
                    }
                }
                None => {
                    if let Some((i, l)) = self.lines.iter_mut().enumerate().find(|(_, l)| !l.used) {
                        *l = Line {
                            used: true,
                            confirmed: self.spec.confirm <= 1,
                            frequency_hz: f,
                            measured_hz: f,
                            rate_hzps: 0.0,
                            hits: 1,
                            last_seen: spectrum,
                            strength,
                        };
                        if let Some(m) = matched.get_mut(i) {
                            *m = true;
                        }
                    }
                }
            }
        }
        let release_spectra = (self.spec.release_s / hop_s).ceil() as u64;
        for (l, m) in self.lines.iter_mut().zip(matched) {
            if !l.used || m {
                continue;
            }
            let unseen = spectrum - l.last_seen;
            // A candidate must be seen in consecutive spectra; a confirmed line holds its last
            // frequency (no extrapolation into the unknown) until it is released.
            if !l.confirmed || unseen > release_spectra {
                *l = Line::default();
            } else {
                l.frequency_hz = l.measured_hz;
                l.rate_hzps = 0.0;
            }
        }
    }
}
