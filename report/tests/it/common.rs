//! Synthetic flights and captures built in memory: a reference wind (mean plus Gauss–Markov
//! turbulence) and estimates derived from it with known errors.

use heliwind_shared::capture::{AnyMessage, Capture, Record};
use heliwind_shared::messages::{Anemometer, Imu, TruthWind, WindEstimate};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// The estimate's (IMU) rate, Hz, and the base rate of the synthetic signals.
pub const BASE_HZ: f64 = 200.0;
/// Base sample interval, ns.
pub const BASE_NS: u64 = 5_000_000;
/// Metres per second in a knot.
pub const MPS_PER_KT: f64 = 1852.0 / 3600.0;
/// Truth is published every 4th base sample (50 Hz).
pub const TRUTH_EVERY: usize = 4;

/// The wind vector (where the air moves to) of a wind of `speed_kt` from `from_deg`.
pub fn wind_from(speed_kt: f64, from_deg: f64) -> [f64; 3] {
    let s = speed_kt * MPS_PER_KT;
    let d = from_deg.to_radians();
    [-s * d.cos(), -s * d.sin(), 0.0]
}

/// `mean` plus first-order Gauss–Markov turbulence per axis (σ `sigma`, corner `corner_radps`),
/// sampled at [`BASE_HZ`] for `duration_s`.
pub fn turbulent_wind(
    duration_s: f64,
    seed: u64,
    mean: [f64; 3],
    sigma: [f64; 3],
    corner_radps: f64,
) -> Vec<[f64; 3]> {
    let n = (duration_s * BASE_HZ) as usize;
    let dt = 1.0 / BASE_HZ;
    let a = (-corner_radps * dt).exp();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let normal = Normal::new(0.0, 1.0).expect("unit normal");
    let mut state = [0.0; 3];
    for (i, s) in state.iter_mut().enumerate() {
        *s = sigma[i] * normal.sample(&mut rng);
    }
    (0..n)
        .map(|_| {
            let mut w = [0.0; 3];
            for i in 0..3 {
                state[i] = a * state[i] + sigma[i] * (1.0 - a * a).sqrt() * normal.sample(&mut rng);
                w[i] = mean[i] + state[i];
            }
            w
        })
        .collect()
}

/// The signal through a first-order lag `1/(1 + s/ωc)` (exact discretisation at the base rate).
pub fn first_order_lag(x: &[[f64; 3]], corner_radps: f64) -> Vec<[f64; 3]> {
    let a = (-corner_radps / BASE_HZ).exp();
    let mut y = x.first().copied().unwrap_or([0.0; 3]);
    x.iter()
        .map(|v| {
            for i in 0..3 {
                y[i] = a * y[i] + (1.0 - a) * v[i];
            }
            y
        })
        .collect()
}

/// A filter step's message for a wind estimate at base sample `k`.
pub fn estimate(k: usize, wind: [f64; 3], yaw_rad: f64) -> WindEstimate {
    WindEstimate {
        seq: k as u64,
        t_ns: k as u64 * BASE_NS,
        wind_ned_mps: wind,
        wind_ned_std_mps: [0.3, 0.3, 0.2],
        euler_rad: [0.02, -0.03, yaw_rad],
        nis: 9.0,
        nis_dof: 9,
        status: 1 | 4,
        ..Default::default()
    }
}

/// A record as the capture reader makes it.
pub fn record(topic: &str, sequence: u32, message: impl Into<AnyMessage>) -> Record {
    let message = message.into();
    Record {
        topic: topic.to_owned(),
        log_time: message.t_ns(),
        publish_time: message.t_ns(),
        sequence,
        message,
    }
}

/// A log with the estimate at the base rate and (optionally) the truth every
/// [`TRUTH_EVERY`]th base sample, in time order.
pub fn capture(estimate_wind: &[[f64; 3]], truth: Option<&[[f64; 3]]>, yaw_rad: f64) -> Capture {
    let mut c = Capture::default();
    let mut truth_seq = 0;
    for (k, w) in estimate_wind.iter().enumerate() {
        if let Some(t) = truth
            && k % TRUTH_EVERY == 0
            && let Some(tw) = t.get(k)
        {
            c.records.push(record(
                "/truth/wind",
                truth_seq,
                TruthWind {
                    seq: truth_seq as u64,
                    t_ns: k as u64 * BASE_NS,
                    wind_ned_mps: *tw,
                    sustained_ned_mps: [0.0; 3],
                    ..Default::default()
                },
            ));
            truth_seq += 1;
        }
        c.records
            .push(record("/estimate/wind", k as u32, estimate(k, *w, yaw_rad)));
    }
    c
}

/// Linear interpolation of a base-rate signal at `t_s`.
pub fn at(x: &[[f64; 3]], t_s: f64) -> Option<[f64; 3]> {
    let f = t_s * BASE_HZ;
    if f < 0.0 {
        return None;
    }
    let i = f.floor() as usize;
    let (a, b) = (x.get(i)?, x.get(i + 1)?);
    let r = f - i as f64;
    Some(std::array::from_fn(|k| a[k] + r * (b[k] - a[k])))
}

/// Adds anemometer samples at `rate_hz` that see the base-rate wind `lead_s` earlier than the
/// vehicle: `anemometer(t) = wind(t + lead_s)` (an upwind sensor).
pub fn add_anemometer(c: &mut Capture, wind: &[[f64; 3]], rate_hz: f64, lead_s: f64) {
    let period_ns = (1e9 / rate_hz).round() as u64;
    let end_s = wind.len() as f64 / BASE_HZ;
    let mut k = 0u64;
    loop {
        let t_ns = k * period_ns;
        let t_s = t_ns as f64 * 1e-9;
        if t_s >= end_s {
            break;
        }
        if let Some(w) = at(wind, t_s + lead_s) {
            c.records.push(record(
                "/reference/anemometer",
                k as u32,
                Anemometer {
                    seq: k,
                    t_ns,
                    wind_ned_mps: w,
                    ..Default::default()
                },
            ));
        }
        k += 1;
    }
    c.records.sort_by_key(|r| r.log_time);
}

/// Rotates the horizontal part of a wind vector clockwise (seen from above) by `deg`.
pub fn rotate_horizontal(w: [f64; 3], deg: f64) -> [f64; 3] {
    let (s, c) = deg.to_radians().sin_cos();
    [w[0] * c - w[1] * s, w[0] * s + w[1] * c, w[2]]
}

/// Rotor-vibration IMU samples at 200 Hz for `duration_s`: 1/rev at `f1_hz` and 2/rev at
/// `2·f1_hz` on every axis, white noise, a slow 0.3 Hz manoeuvre and gravity on z.
pub fn vibrating_imu(duration_s: f64, seed: u64, f1_hz: f64, with_lines: bool) -> Vec<Imu> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let normal = Normal::new(0.0, 1.0).expect("unit normal");
    let n = (duration_s * BASE_HZ) as usize;
    let tau = std::f64::consts::TAU;
    // Per axis: (1/rev amplitude, 2/rev amplitude, noise σ, manoeuvre amplitude, phase).
    let gyro = [
        (0.02, 0.008, 0.003, 0.05, 0.3),
        (0.015, 0.01, 0.003, 0.04, 1.1),
        (0.01, 0.012, 0.003, 0.02, 2.0),
    ];
    let accel = [
        (0.3, 0.6, 0.05, 0.3, 0.7),
        (0.25, 0.5, 0.05, 0.3, 1.9),
        (0.4, 0.9, 0.05, 0.2, 2.6),
    ];
    let on = if with_lines { 1.0 } else { 0.0 };
    (0..n)
        .map(|k| {
            let t = k as f64 / BASE_HZ;
            let mut sample = |(a1, a2, sigma, slow, phase): (f64, f64, f64, f64, f64)| {
                on * a1 * (tau * f1_hz * t + phase).sin()
                    + on * a2 * (tau * 2.0 * f1_hz * t + 2.0 * phase).sin()
                    + slow * (tau * 0.3 * t + phase).sin()
                    + sigma * normal.sample(&mut rng)
            };
            let g = [sample(gyro[0]), sample(gyro[1]), sample(gyro[2])];
            let a = [sample(accel[0]), sample(accel[1]), sample(accel[2]) - 9.81];
            Imu {
                seq: k as u64,
                t_ns: k as u64 * BASE_NS,
                gyro_radps: g,
                accel_mps2: a,
                ..Default::default()
            }
        })
        .collect()
}

/// Per axis, the spectrum of `low` below `cut_radps` and of `high` above it (an ideal split
/// by FFT over the whole record; both at the base rate).
pub fn spectral_splice(low: &[[f64; 3]], high: &[[f64; 3]], cut_radps: f64) -> Vec<[f64; 3]> {
    use rustfft::FftPlanner;
    use rustfft::num_complex::Complex;
    let n = low.len().min(high.len());
    let mut planner = FftPlanner::new();
    let forward = planner.plan_fft_forward(n);
    let inverse = planner.plan_fft_inverse(n);
    let mut out = vec![[0.0; 3]; n];
    for axis in 0..3 {
        let mut a: Vec<Complex<f64>> = low[..n]
            .iter()
            .map(|v| Complex::new(v[axis], 0.0))
            .collect();
        let mut b: Vec<Complex<f64>> = high[..n]
            .iter()
            .map(|v| Complex::new(v[axis], 0.0))
            .collect();
        forward.process(&mut a);
        forward.process(&mut b);
        for k in 0..n {
            // Bin k and its mirror n − k carry the frequency min(k, n − k)·fs/n.
            let f_radps = std::f64::consts::TAU * k.min(n - k) as f64 * BASE_HZ / n as f64;
            if f_radps >= cut_radps && k != 0 {
                a[k] = b[k];
            }
        }
        inverse.process(&mut a);
        for (o, v) in out.iter_mut().zip(&a) {
            o[axis] = v.re / n as f64;
        }
    }
    out
}

/// The notch filter's own writer of the recommended configuration, as `heliwind vibe` passes it.
pub fn write_notch(rate_hz: f64, notches: &[(f64, f64)]) -> Result<String, String> {
    heliwind_notch_filter::NotchConfig::recommended_toml(rate_hz, notches)
        .map_err(|e| e.to_string())
}
