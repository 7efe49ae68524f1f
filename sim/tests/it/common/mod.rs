//! Helpers shared by the integration tests: spectra, interpolation, runs in memory.
#![allow(dead_code)]

use heliwind_shared::vehicle::Vehicle;
use heliwind_sim::{Sample, Scenario, Summary, simulate};
use rustfft::FftPlanner;
use rustfft::num_complex::Complex;

/// One-sided Welch PSD (Hann window, 50 % overlap) of `x` sampled every `dt_s`:
/// `(ω rad/s, PSD (unit)²/(rad/s))` for bins 1 … seg/2 − 1.
pub fn welch(x: &[f64], seg: usize, dt_s: f64) -> Vec<(f64, f64)> {
    let window: Vec<f64> = (0..seg)
        .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / seg as f64).cos())
        .collect();
    let w2: f64 = window.iter().map(|w| w * w).sum();
    let fft = FftPlanner::<f64>::new().plan_fft_forward(seg);
    let mut acc = vec![0.0; seg / 2];
    let mut count = 0usize;
    let mut start = 0;
    while start + seg <= x.len() {
        let mut buf: Vec<Complex<f64>> = x[start..start + seg]
            .iter()
            .zip(&window)
            .map(|(v, w)| Complex::new(v * w, 0.0))
            .collect();
        fft.process(&mut buf);
        for (a, b) in acc.iter_mut().zip(&buf) {
            *a += b.norm_sqr();
        }
        count += 1;
        start += seg / 2;
    }
    let dw = std::f64::consts::TAU / (seg as f64 * dt_s);
    (1..seg / 2)
        .map(|k| {
            (
                k as f64 * dw,
                acc[k] / count as f64 * dt_s / (std::f64::consts::PI * w2),
            )
        })
        .collect()
}

/// Mean of `f` over the bins of `psd` with ω in [lo, hi].
pub fn band_mean(psd: &[(f64, f64)], lo: f64, hi: f64, f: impl Fn(f64, f64) -> f64) -> f64 {
    let v: Vec<f64> = psd
        .iter()
        .filter(|(w, _)| *w >= lo && *w <= hi)
        .map(|(w, p)| f(*w, *p))
        .collect();
    assert!(!v.is_empty(), "no bins in [{lo}, {hi}]");
    v.iter().sum::<f64>() / v.len() as f64
}

/// Linear interpolation of the samples `(t, v)` (sorted by t) at `t`.
pub fn interp(samples: &[(f64, f64)], t: f64) -> Option<f64> {
    let i = samples.partition_point(|(ts, _)| *ts <= t);
    if i == 0 || i >= samples.len() {
        return None;
    }
    let (t0, v0) = samples[i - 1];
    let (t1, v1) = samples[i];
    Some(v0 + (v1 - v0) * (t - t0) / (t1 - t0))
}

/// Runs a scenario in memory.
pub fn run(scenario: &Scenario, seed: u64, duration_s: f64) -> (Vec<Sample>, Summary) {
    let vehicle = Vehicle::default_r50().unwrap();
    let mut out = Vec::new();
    let summary = simulate(scenario, &vehicle, seed, duration_s, &mut |s| out.push(s)).unwrap();
    (out, summary)
}

pub fn std_dev(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    (x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / n).sqrt()
}
