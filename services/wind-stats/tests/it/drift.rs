//! Ten simulated hours at 200 Hz (7.2 M estimates, with jitter, dropouts
//! and non-converged stretches) through all four default windows, then the
//! final reports against the naive recomputation over the final windows.
//! About 15 s in a dev build (the crate at opt-level 0), 3–10 s in release.

use std::time::Instant;

use heliwind_wind_stats::wind::{Quality, WindObservation};
use heliwind_wind_stats::{WindStatistics, WindStatsConfig};

use crate::naive::reference;
use crate::{MS, S};

const HOURS: u64 = 10;
const PERIOD_NS: u64 = 5 * MS;

/// splitmix64: a counter-based generator, so any sample can be regenerated.
fn hash(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

fn uniform(i: u64, k: u64) -> f64 {
    (hash(i.wrapping_mul(8).wrapping_add(k)) >> 11) as f64 / (1u64 << 53) as f64
}

fn gaussian(i: u64, k: u64) -> f64 {
    let u1 = uniform(i, 2 * k).max(1e-300);
    let u2 = uniform(i, 2 * k + 1);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Estimate `i`, or `None` inside a dropout.
pub fn estimate(i: u64) -> Option<WindObservation> {
    let nominal = i * PERIOD_NS;
    // A 0.7 s dropout every 1000 s.
    if nominal % (1000 * S) < 700 * MS && nominal > S {
        return None;
    }
    let t_ns = nominal + (uniform(i, 7) * 2.0 * MS as f64) as u64;
    let t = t_ns as f64 * 1e-9;
    let tau = std::f64::consts::TAU;
    let quality = if t_ns % (2000 * S) < 3 * S {
        Quality::NotConverged
    } else {
        Quality::Converged
    };
    Some(WindObservation {
        t_ns,
        wind_ned_mps: [
            3.0 + 8.0 * (tau * t / 7200.0).sin() + 1.5 * gaussian(i, 0),
            6.0 * (tau * t / 5000.0).cos() + 1.5 * gaussian(i, 1),
            0.3 + 0.8 * gaussian(i, 2),
        ],
        euler_rad: [
            0.1 * (tau * t / 13.0).sin(),
            -0.05 + 0.05 * (tau * t / 29.0).cos(),
            (t / 300.0).rem_euclid(tau) - std::f64::consts::PI,
        ],
        quality,
    })
}

#[test]
fn ten_hours_at_200_hz_do_not_drift_from_exact_sums_over_the_final_window() {
    let config = WindStatsConfig::default();
    let mut stats = WindStatistics::new(&config);
    let n = HOURS * 3600 * S / PERIOD_NS;
    let started = Instant::now();
    for i in 0..n {
        if let Some(e) = estimate(i) {
            stats.observe(&e);
        }
    }
    let elapsed = started.elapsed();
    assert_eq!(stats.counters().received, n - 35 * 140);
    assert_eq!(stats.counters().overflow_evictions, 0);

    // Exact recomputation from the samples of the final windows alone.
    let longest = 600 * S;
    let first = (n * PERIOD_NS - longest) / PERIOD_NS - 200;
    let tail: Vec<WindObservation> = (first..n).filter_map(estimate).collect();
    let mut worst = 0.0f64;
    for (w, window_s) in config.windows_s().iter().enumerate() {
        let s = stats.summary(w);
        let r = reference(&tail, *window_s, config.calm_speed_mps(), false);
        let pairs = [
            (s.fill, r.fill),
            (s.sustained_ned_mps[0], r.sustained[0]),
            (s.sustained_ned_mps[1], r.sustained[1]),
            (s.speed_mps, r.speed_mps),
            (s.turbulence_std_body_mps[0].powi(2), r.var_body[0]),
            (s.turbulence_std_body_mps[1].powi(2), r.var_body[1]),
            (s.turbulence_std_body_mps[2].powi(2), r.var_body[2]),
            (s.turbulence_std_wind_mps[0].powi(2), r.var_wind[0]),
            (s.turbulence_std_wind_mps[1].powi(2), r.var_wind[1]),
            (s.turbulence_std_wind_mps[2].powi(2), r.var_wind[2]),
        ];
        for (k, (a, b)) in pairs.iter().enumerate() {
            let err = (a - b).abs();
            worst = worst.max(err);
            assert!(
                err <= 1e-9,
                "window {window_s} s, quantity {k}: {a} vs exact {b}"
            );
        }
        assert_eq!(s.flags, r.flags, "window {window_s} s");
        assert!(r.var_body[0] > 1.0, "the data must carry turbulence");
    }
    // The contract's 1e-9 is loose for this data: plain running sums of the
    // same shifted data (no compensation) end 2.3e-11 off here, while the
    // compensated ones stay at the rounding of the final window's content
    // (5e-14). This bound is the one that tells the two apart.
    assert!(
        worst <= 1e-12,
        "worst deviation {worst:e}: the running sums drift"
    );
    eprintln!(
        "10 h at 200 Hz: {n} estimates in {elapsed:?} ({:.0} ns each), worst deviation {worst:e}",
        elapsed.as_nanos() as f64 / n as f64
    );
}
