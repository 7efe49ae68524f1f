//! The sample rate comes from the IMU timestamps: jitter within the tolerance is
//! absorbed, a sustained change beyond it redesigns the sections once, and the
//! notches stay at their frequencies in Hz.

use std::f64::consts::TAU;

use heliwind_notch_filter::NotchFilter;
use heliwind_notch_filter::notch::SectionKind;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::{C, fit_tone, h_from_coefficients, shipped_filter};

/// Runs `seconds` of samples at `fs` with relative interval jitter `±jitter`,
/// starting at `*t_ns`; the input is `x(t)` on every channel. Returns the outputs
/// of channel 0 with their times (s).
fn run(
    filter: &mut NotchFilter,
    t_ns: &mut u64,
    fs: f64,
    jitter: f64,
    seconds: f64,
    rng: &mut ChaCha8Rng,
    x: impl Fn(f64) -> f64,
) -> Vec<(f64, f64)> {
    let n = (seconds * fs) as usize;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let dt = 1e9 / fs * (1.0 + rng.random_range(-jitter..=jitter));
        *t_ns += dt.round() as u64;
        let t = *t_ns as f64 * 1e-9;
        let y = filter.process(*t_ns, [x(t); 6]);
        out.push((t, y[0]));
    }
    out
}

#[test]
fn two_percent_jitter_at_200_hz_does_not_redesign() {
    let mut filter = shipped_filter();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut t = 0;
    run(&mut filter, &mut t, 200.0, 0.02, 60.0, &mut rng, |t| {
        (TAU * 3.0 * t).sin()
    });
    assert_eq!(filter.counters().rate_changes, 0);
    assert_eq!(filter.design_rate_hz(), 200.0);

    // Single late or dropped samples do not either: every 50th interval is doubled.
    for k in 0..2000u64 {
        t += if k % 50 == 0 { 10_000_000 } else { 5_000_000 };
        filter.process(t, [0.0; 6]);
    }
    assert_eq!(filter.counters().rate_changes, 0);
    assert_eq!(filter.counters().timestamp_faults, 0);
}

#[test]
fn switching_to_400_hz_redesigns_once_and_keeps_the_notches_in_hz() {
    let mut filter = shipped_filter();
    let before: Vec<_> = filter.sections().collect();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut t = 0;
    run(&mut filter, &mut t, 200.0, 0.02, 10.0, &mut rng, |_| 0.0);
    assert_eq!(filter.counters().rate_changes, 0);

    // The IMU now runs at 400 Hz (exact intervals, so the sampled tone is a pure tone).
    let f_rotor = 850.0 / 60.0;
    let tone = |t: f64| -9.81 + (TAU * f_rotor * t).cos();
    let out = run(&mut filter, &mut t, 400.0, 0.0, 10.0, &mut rng, tone);
    assert_eq!(filter.counters().rate_changes, 1, "counted once");
    assert_eq!(filter.design_rate_hz(), 400.0);

    // Same frequencies in Hz, coefficients for 400 Hz.
    for (b, a) in before.iter().zip(filter.sections()) {
        assert_eq!(b.frequency_hz, a.frequency_hz);
        assert_eq!(b.bandwidth_hz, a.bandwidth_hz);
        assert_ne!(b.coefficients, a.coefficients);
        assert!(!a.bypassed);
        if a.kind != SectionKind::Lowpass {
            let h = h_from_coefficients(&a.coefficients, a.frequency_hz, 400.0);
            assert!(
                h.abs() < 1e-9,
                "{:?} at {} Hz: {}",
                a.kind,
                a.frequency_hz,
                h.abs()
            );
        }
    }
    // With the old (200 Hz) coefficients a 14.17 Hz tone sampled at 400 Hz would pass.
    let stale = before.iter().fold(C::ONE, |h, s| {
        h.mul(h_from_coefficients(&s.coefficients, f_rotor, 400.0))
    });
    assert!(stale.db() > -10.0, "{}", stale.db());

    // Measured: the 1/rev tone at the real 400 Hz sampling is removed (≥ 40 dB).
    let tail: Vec<f64> = out[2000..].iter().map(|&(_, y)| y).collect();
    let w = TAU * f_rotor / 400.0;
    let n0 = ((out[2000].0 * 400.0).round()) as usize;
    let gain = fit_tone(&tail, n0, w);
    assert!(
        gain.db() <= -40.0,
        "1/rev after the switch: {} dB",
        gain.db()
    );

    // Back to 200 Hz: a second redesign.
    run(&mut filter, &mut t, 200.0, 0.02, 5.0, &mut rng, |_| 0.0);
    assert_eq!(filter.counters().rate_changes, 2);
    assert!((filter.design_rate_hz() / 200.0 - 1.0).abs() < 0.02);
}

#[test]
fn a_rate_change_is_detected_within_two_windows() {
    let mut filter = shipped_filter();
    let mut t = 0u64;
    for _ in 0..100 {
        t += 5_000_000;
        filter.process(t, [0.0; 6]);
    }
    let mut n = 0;
    while filter.counters().rate_changes == 0 {
        t += 2_500_000;
        filter.process(t, [0.0; 6]);
        n += 1;
        assert!(n <= 32, "not detected after {n} samples at 400 Hz");
    }
    // A majority of the 16-interval window must be new: at least 9 intervals.
    assert!(n >= 9, "detected after only {n} samples");
}

#[test]
fn repeated_or_backward_timestamps_are_counted_and_ignored() {
    let mut filter = shipped_filter();
    let mut t = 1_000_000_000u64;
    for k in 0..500u64 {
        t += 5_000_000;
        filter.process(t, [0.0; 6]);
        if k % 100 == 0 {
            filter.process(t, [0.0; 6]); // repeated
            filter.process(t - 1_000_000, [0.0; 6]); // backward
        }
    }
    assert_eq!(filter.counters().timestamp_faults, 10);
    assert_eq!(filter.counters().rate_changes, 0);
}

#[test]
fn a_rate_too_low_for_a_line_bypasses_that_section() {
    let mut filter = shipped_filter();
    let mut t = 0u64;
    // 120 Hz: Nyquist 60 Hz is below the tail 1/rev (77.9 Hz).
    for _ in 0..200 {
        t += 8_333_333;
        filter.process(t, [1.0; 6]);
    }
    assert_eq!(filter.counters().rate_changes, 1);
    let bypassed: Vec<_> = filter
        .sections()
        .filter(|s| s.bypassed)
        .map(|s| s.kind)
        .collect();
    assert_eq!(bypassed, [SectionKind::TailRotor { harmonic: 1 }]);
    // Back at 200 Hz it is active again.
    for _ in 0..200 {
        t += 5_000_000;
        filter.process(t, [1.0; 6]);
    }
    assert_eq!(filter.counters().rate_changes, 2);
    assert!(filter.sections().all(|s| !s.bypassed));
}
