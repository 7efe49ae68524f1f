//! A NaN or ±Inf sample resets the state of its channel and is counted; the output
//! stays finite (the channel holds its last good output), the other channels are
//! untouched, and the filter converges again.

use std::f64::consts::TAU;

use crate::common::{fit_tone, shipped_filter, t_ns};

const FS: f64 = 200.0;
const F_ROTOR: f64 = 850.0 / 60.0;

/// Accelerometer-like input: gravity plus the 1/rev vibration, a different phase per channel.
fn input(n: usize) -> [f64; 6] {
    let t = n as f64 / FS;
    std::array::from_fn(|k| -9.81 + 0.5 * (TAU * F_ROTOR * t + k as f64).sin())
}

#[test]
fn nan_and_inf_are_held_counted_and_do_not_reach_other_channels() {
    let mut filter = shipped_filter();
    let mut clean = shipped_filter();
    let mut last = [0.0; 6];
    let mut resets = 0;
    for n in 0..3000 {
        let mut x = input(n);
        match n {
            1000 => {
                x[2] = f64::NAN;
                resets += 1;
            }
            1001 => {
                x[4] = f64::INFINITY;
                x[2] = f64::NEG_INFINITY;
                resets += 2;
            }
            2000 => {
                x = [f64::NAN; 6];
                resets += 6;
            }
            _ => {}
        }
        let y = filter.process(t_ns(n, FS), x);
        let y_clean = clean.process(t_ns(n, FS), input(n));
        for k in 0..6 {
            assert!(y[k].is_finite(), "sample {n}, channel {k}: {}", y[k]);
            if !x[k].is_finite() {
                assert_eq!(
                    y[k], last[k],
                    "sample {n}, channel {k} holds its last good output"
                );
            }
        }
        // Channels 0, 1, 3 and 5 never saw a bad value before sample 2000: bit-identical.
        if n < 2000 {
            for k in [0, 1, 3, 5] {
                assert_eq!(y[k], y_clean[k], "sample {n}, channel {k}");
            }
        }
        last = y;
    }
    assert_eq!(filter.counters().nan_resets, resets);
    assert_eq!(filter.counters().samples, 3000);
}

#[test]
fn after_a_nan_the_channel_restarts_at_steady_state_and_removes_the_vibration_again() {
    let mut filter = shipped_filter();
    let mut fresh = shipped_filter();
    let n_bad = 1500;
    let mut ys = Vec::new();
    for n in 0..n_bad + 2000 {
        let mut x = input(n);
        if n == n_bad {
            x[3] = f64::NAN;
        }
        let y = filter.process(t_ns(n, FS), x);
        if n > n_bad {
            // The reset channel behaves exactly like a filter that starts at this sample.
            let y_fresh = fresh.process(t_ns(n, FS), input(n));
            assert_eq!(y[3], y_fresh[3], "sample {n}");
            if n == n_bad + 1 {
                let e = (y[3] - x[3]).abs();
                assert!(
                    e < 1e-12,
                    "restarts at steady state: output {} = input {}",
                    y[3],
                    x[3]
                );
            }
            ys.push(y[3]);
        }
    }
    assert_eq!(filter.counters().nan_resets, 1);
    // Converged: one second after the NaN the 1/rev line is down by more than 40 dB
    // and the mean is gravity.
    let w = TAU * F_ROTOR / FS;
    let tail = &ys[200..];
    let tone = fit_tone(tail, n_bad + 1 + 200, w);
    assert!(
        tone.abs() < 0.5 * 0.01,
        "residual 1/rev amplitude {}",
        tone.abs()
    );
    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
    assert!((mean + 9.81).abs() < 1e-3, "mean {mean}");
}

#[test]
fn a_channel_that_never_had_a_good_sample_outputs_zero() {
    let mut filter = shipped_filter();
    let y = filter.process(0, [f64::NAN, 1.0, 2.0, 3.0, 4.0, 5.0]);
    assert_eq!(y, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
    assert_eq!(filter.counters().nan_resets, 1);
}

#[test]
fn an_overflowing_finite_input_is_treated_like_a_nan() {
    let mut filter = shipped_filter();
    for n in 0..100 {
        filter.process(t_ns(n, FS), [1.0; 6]);
    }
    // Finite, but the sections' products overflow to ±inf.
    let y = filter.process(t_ns(100, FS), [f64::MAX, 1.0, 1.0, 1.0, 1.0, 1.0]);
    let y2 = filter.process(t_ns(101, FS), [-f64::MAX; 6]);
    assert!(y.iter().chain(&y2).all(|v| v.is_finite()), "{y:?} {y2:?}");
    let y3 = filter.process(t_ns(102, FS), [1.0; 6]);
    assert!(y3.iter().all(|v| v.is_finite()), "{y3:?}");
    assert!(filter.counters().nan_resets >= 1);
}
