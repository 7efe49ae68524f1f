use heliwind_wind_stats::wind::{ObserveOutcome, Quality, WindObservation};
use heliwind_wind_stats::{WindStatistics, flags};

use crate::naive::reference;
use crate::{MS, S, config, statistics, wind_at};

const WIND: [f64; 3] = [-4.0, 2.0, 0.0];

/// 100 Hz of constant wind from `from_s` to `to_s` (exclusive), except the
/// estimates that `skip` drops and the ones `quality` marks.
fn feed(
    stats: &mut WindStatistics,
    from_s: f64,
    to_s: f64,
    skip: impl Fn(u64) -> bool,
    quality: impl Fn(u64) -> Quality,
) {
    let mut t = (from_s * 1e9) as u64;
    while t < (to_s * 1e9) as u64 {
        if !skip(t) {
            let q = quality(t);
            let wind = if q == Quality::Converged {
                WIND
            } else {
                [30.0, -30.0, 9.0]
            };
            stats.observe(&WindObservation {
                quality: q,
                ..wind_at(t, wind, [0.0; 3])
            });
        }
        t += 10 * MS;
    }
}

fn converged(_: u64) -> Quality {
    Quality::Converged
}

#[test]
fn an_evenly_covered_window_is_full() {
    let mut stats = statistics(&[60.0], 400.0);
    feed(&mut stats, 0.0, 30.0, |_| false, converged);
    let half = stats.summary(0);
    assert!(
        (half.fill - (30.0 - 0.01) / 60.0).abs() < 1e-12,
        "{}",
        half.fill
    );
    assert_ne!(half.flags & flags::WINDOW_NOT_FULL, 0);
    feed(&mut stats, 30.0, 90.0, |_| false, converged);
    let full = stats.summary(0);
    assert_eq!(full.fill, 1.0);
    assert_eq!(full.flags, 0);
    assert_eq!(full.sustained_ned_mps, [WIND[0], WIND[1]]);
}

#[test]
fn a_dropout_longer_than_a_tenth_of_a_second_reduces_fill_by_its_duration() {
    for (gap_ms, uncovered_ms) in [(500u64, 500u64), (100, 0), (110, 110), (2_000, 2_000)] {
        let mut stats = statistics(&[60.0], 400.0);
        // Estimates every 10 ms; the dropout removes those strictly inside it.
        let (a, b) = (70 * S, 70 * S + gap_ms * MS);
        feed(&mut stats, 0.0, 100.0, |t| t > a && t < b, converged);
        let s = stats.summary(0);
        let expected = 1.0 - uncovered_ms as f64 / 60_000.0;
        assert!(
            (s.fill - expected).abs() < 1e-12,
            "gap {gap_ms} ms: fill {}",
            s.fill
        );
        assert_eq!(s.sustained_ned_mps, [WIND[0], WIND[1]]);
    }
}

#[test]
fn a_dropout_counts_only_while_it_is_inside_the_window() {
    let mut stats = statistics(&[10.0, 60.0], 400.0);
    feed(
        &mut stats,
        0.0,
        100.0,
        |t| t > 80 * S && t < 81 * S,
        converged,
    );
    // 19 s after the dropout it has left the 10 s window but not the 60 s one.
    assert_eq!(stats.summary(0).fill, 1.0);
    assert!((stats.summary(1).fill - 59.0 / 60.0).abs() < 1e-12);
}

#[test]
fn not_converged_estimates_are_excluded_flagged_and_uncovered() {
    let mut stats = statistics(&[60.0], 400.0);
    let bad = |t: u64| {
        if (70 * S..72 * S).contains(&t) {
            Quality::NotConverged
        } else {
            Quality::Converged
        }
    };
    feed(&mut stats, 0.0, 100.0, |_| false, bad);
    let s = stats.summary(0);
    // Their wind (30 m/s) would pull W0 far off; it is not in the mean.
    assert_eq!(s.sustained_ned_mps, [WIND[0], WIND[1]]);
    assert!((s.fill - 58.0 / 60.0).abs() < 1e-12, "{}", s.fill);
    assert_ne!(s.flags & flags::EXCLUDED_NOT_CONVERGED, 0);
    assert_eq!(stats.counters().excluded_not_converged, 200);
    // Once they leave the window, the flag and the hole go.
    feed(&mut stats, 100.0, 135.0, |_| false, converged);
    let later = stats.summary(0);
    assert_eq!(later.flags & flags::EXCLUDED_NOT_CONVERGED, 0);
    assert_eq!(later.fill, 1.0);
}

#[test]
fn a_reinitialisation_keeps_the_converged_history_by_default() {
    let mut stats = statistics(&[60.0], 400.0);
    let q = |t: u64| match t {
        t if t == 70 * S => Quality::Reinitialised,
        t if t > 70 * S && t < 75 * S => Quality::NotConverged,
        _ => Quality::Converged,
    };
    feed(&mut stats, 0.0, 72.0, |_| false, q);
    let s = stats.summary(0);
    assert_eq!(s.sustained_ned_mps, [WIND[0], WIND[1]]);
    assert_ne!(s.flags & flags::REINITIALISED, 0);
    assert_ne!(s.flags & flags::EXCLUDED_NOT_CONVERGED, 0);
    assert_eq!(s.flags & (flags::NO_DATA | flags::WINDOW_NOT_FULL), 0);
    assert!((s.fill - 58.0 / 60.0).abs() < 1e-12, "{}", s.fill);
}

#[test]
fn a_reinitialisation_clears_the_windows_when_configured() {
    let mut stats = WindStatistics::new(&config("clear_on_reinit = true\nextra_windows_s = []\n"));
    let q = |t: u64| {
        if t == 70 * S {
            Quality::Reinitialised
        } else {
            Quality::Converged
        }
    };
    feed(&mut stats, 0.0, 70.0, |_| false, converged);
    feed(&mut stats, 70.0, 72.0, |_| false, q);
    let s = stats.summary(0);
    assert_ne!(s.flags & flags::WINDOW_NOT_FULL, 0);
    assert!((s.fill - 1.99 / 60.0).abs() < 1e-12, "{}", s.fill);
    assert_eq!(stats.counters().clears_on_reinit, 1);
}

#[test]
fn broken_values_are_rejected_not_averaged() {
    let mut stats = statistics(&[60.0], 400.0);
    feed(&mut stats, 0.0, 70.0, |_| false, converged);
    for (k, bad) in [f64::NAN, f64::INFINITY, 5e3].into_iter().enumerate() {
        let t = 70 * S + k as u64 * 10 * MS;
        let outcome = stats.observe(&wind_at(t, [bad, 0.0, 0.0], [0.0; 3]));
        assert_eq!(outcome, ObserveOutcome::RejectedInvalid);
    }
    let s = stats.summary(0);
    assert_eq!(s.sustained_ned_mps, [WIND[0], WIND[1]]);
    assert!(s.speed_mps.is_finite() && s.turbulence_std_body_mps.iter().all(|x| x.is_finite()));
    assert_ne!(s.flags & flags::REJECTED, 0);
    assert_eq!(stats.counters().rejected_invalid, 3);
}

#[test]
fn no_estimates_in_the_window_is_no_data() {
    let mut stats = statistics(&[10.0], 400.0);
    feed(&mut stats, 0.0, 5.0, |_| false, converged);
    // One estimate 30 s later: the window holds it, with no covered time.
    stats.observe(&wind_at(35 * S, WIND, [0.0; 3]));
    let s = stats.summary(0);
    assert_ne!(s.flags & flags::NO_DATA, 0);
    assert_eq!((s.fill, s.speed_mps, s.intensity), (0.0, 0.0, 0));
}

#[test]
fn a_full_ring_evicts_the_oldest_and_says_so() {
    // A 1 s window sized for 10 Hz (11 samples), fed at 100 Hz.
    let mut stats = statistics(&[1.0], 10.0);
    let mut seen = Vec::new();
    let mut last = ObserveOutcome::Used;
    for i in 0..300u64 {
        let w = [
            -4.0 + (i % 7) as f64,
            2.0 - (i % 3) as f64,
            0.1 * (i % 5) as f64,
        ];
        let o = wind_at(i * 10 * MS, w, [0.1, 0.0, 0.01 * i as f64]);
        last = stats.observe(&o);
        seen.push(o);
    }
    assert_eq!(last, ObserveOutcome::UsedEvictingOldest);
    assert_eq!(stats.counters().overflow_evictions, 300 - 11);
    let s = stats.summary(0);
    assert_ne!(s.flags & flags::OVERFLOW, 0);
    // What is left is exactly the newest 11 samples (the oldest of them
    // standing for its own 10 ms): 0.11 s of the 1 s window.
    let r = reference(&seen[seen.len() - 12..], 1.0, 0.5, false);
    assert!((s.fill - 0.11).abs() < 1e-12, "{}", s.fill);
    assert!((s.fill - r.fill).abs() < 1e-12);
    for k in 0..2 {
        assert!((s.sustained_ned_mps[k] - r.sustained[k]).abs() < 1e-9);
    }
    for k in 0..3 {
        assert!((s.turbulence_std_body_mps[k].powi(2) - r.var_body[k]).abs() < 1e-9);
    }
}

#[test]
fn flag_bits_are_the_documented_ones() {
    assert_eq!(
        [
            flags::WINDOW_NOT_FULL,
            flags::EXCLUDED_NOT_CONVERGED,
            flags::CALM,
            flags::NO_DATA,
            flags::REINITIALISED,
            flags::OVERFLOW,
            flags::REJECTED,
        ],
        [1, 2, 4, 8, 16, 32, 64]
    );
}
