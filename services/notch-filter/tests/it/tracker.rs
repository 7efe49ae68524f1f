//! The line tracker: with no `[rotor]` the filter finds vibration lines it was never told
//! (11.3 and 22.6 Hz, also drifting ±5 %) and cuts them ≥ 30 dB within 5 s while the band
//! below a third of the lowest line changes ≤ 0.5 dB; until then it says it is searching.
//! With the rotor known the tracker only cross-checks: a wrong `[rotor]` is flagged.

use std::f64::consts::TAU;

use heliwind_notch_filter::notch::SectionKind;
use heliwind_notch_filter::{NotchConfig, NotchFilter, NotchStage};
use heliwind_shared::messages::{Imu, health_status, notch_status};
use heliwind_shared::vehicle::{Rotor, Vehicle};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::t_ns;

const FS: f64 = 200.0;

/// Amplitude of every line on every channel (gyro rad/s and accelerometer m/s² alike).
const LINE: f64 = 0.2;

/// A test IMU signal: per channel a DC level (gravity on accel z), body motion at 0.7 and
/// 1.6 Hz, white noise, and vibration lines whose frequency may drift.
struct Signal {
    /// Lines at speed factor 1, Hz.
    lines_hz: Vec<f64>,
    /// Relative drift amplitude of every line (0.05: ±5 %) and its period, s.
    drift: f64,
    drift_period_s: f64,
    noise: f64,
    /// A broad resonance of the aircraft's own motion: white noise through a two-pole
    /// resonator (centre Hz, Q, output RMS), and its state per channel.
    hump: Option<(f64, f64, f64)>,
    hump_state: [[f64; 2]; 6],
    rng: ChaCha8Rng,
}

impl Signal {
    fn new(lines_hz: &[f64], drift: f64, seed: u64) -> Signal {
        Signal {
            lines_hz: lines_hz.to_vec(),
            drift,
            drift_period_s: 40.0,
            noise: 0.01,
            hump: None,
            hump_state: [[0.0; 2]; 6],
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// The next sample of the resonance on channel `c` (0 without one).
    fn hump(&mut self, c: usize) -> f64 {
        let Some((f0, q, rms)) = self.hump else {
            return 0.0;
        };
        let r = (-std::f64::consts::PI * f0 / q / FS).exp();
        let (a1, a2) = (2.0 * r * (TAU * f0 / FS).cos(), -r * r);
        // Output variance of y = x + a1 y1 + a2 y2 for unit white x, to scale it to `rms`.
        let var = (1.0 - a2) / ((1.0 + a2) * ((1.0 - a2).powi(2) - a1 * a1));
        let x = (self.rng.random::<f64>() - 0.5) * 12f64.sqrt();
        let [y1, y2] = self.hump_state[c];
        let y = x + a1 * y1 + a2 * y2;
        self.hump_state[c] = [y, y1];
        rms * y / var.sqrt()
    }

    /// ∫ speed factor dt at sample `n`: the phase of line `f` is 2π f × this.
    fn revolution_time_s(&self, n: usize) -> f64 {
        let t = n as f64 / FS;
        if self.drift == 0.0 {
            return t;
        }
        let w = TAU / self.drift_period_s;
        t + self.drift * (1.0 - (w * t).cos()) / w
    }

    /// The frequency of line `f` at sample `n`, Hz.
    fn line_hz_at(&self, f: f64, n: usize) -> f64 {
        let t = n as f64 / FS;
        f * (1.0 + self.drift * (TAU * t / self.drift_period_s).sin())
    }

    /// The phase of line `i` at sample `n` (channel 0), rad.
    fn line_phase(&self, i: usize, n: usize) -> f64 {
        TAU * self.lines_hz[i] * self.revolution_time_s(n)
    }

    fn sample(&mut self, n: usize) -> [f64; 6] {
        let t = n as f64 / FS;
        let revolutions = self.revolution_time_s(n);
        std::array::from_fn(|c| {
            let dc = if c == 5 { -9.81 } else { 0.0 };
            let motion = 0.3 * (TAU * 0.7 * t + c as f64).sin() + 0.2 * (TAU * 1.6 * t).cos();
            // Channel c's line has phase offset 0.4 c (the demodulation uses it).
            let lines: f64 = self
                .lines_hz
                .iter()
                .map(|f| LINE * (TAU * f * revolutions + 0.4 * c as f64).cos())
                .sum();
            let noise = self.noise * (self.rng.random::<f64>() - 0.5) * 12f64.sqrt();
            dc + motion + lines + noise + self.hump(c)
        })
    }
}

/// Amplitude of the component of `ys` (samples `n0..`) that has phase `phase(n)`: a
/// Hann-weighted demodulation (the other lines and the motion lie far outside its main lobe).
fn demodulated_amplitude(ys: &[f64], n0: usize, phase: impl Fn(usize) -> f64) -> f64 {
    let len = ys.len() as f64;
    let (mut re, mut im, mut wsum) = (0.0, 0.0, 0.0);
    for (k, y) in ys.iter().enumerate() {
        let w = (std::f64::consts::PI * k as f64 / len).sin().powi(2);
        let p = phase(n0 + k);
        re += w * y * p.cos();
        im -= w * y * p.sin();
        wsum += w;
    }
    2.0 * re.hypot(im) / wsum
}

/// Runs `signal` through `filter` for `seconds`; returns each channel's output.
fn run(filter: &mut NotchFilter, signal: &mut Signal, seconds: f64) -> Vec<[f64; 6]> {
    run_from(filter, signal, 0, seconds)
}

/// As [`run`], from sample `n0` on.
fn run_from(
    filter: &mut NotchFilter,
    signal: &mut Signal,
    n0: usize,
    seconds: f64,
) -> Vec<[f64; 6]> {
    let n = (seconds * FS) as usize;
    (n0..n0 + n)
        .map(|i| filter.process(t_ns(i, FS), signal.sample(i)))
        .collect()
}

/// Worst attenuation (dB, negative = cut) of line `i` over 2 s windows from `from_s` on,
/// every channel.
fn worst_line_gain_db(out: &[[f64; 6]], signal: &Signal, i: usize, from_s: f64) -> f64 {
    let window = (2.0 * FS) as usize;
    let mut worst = f64::NEG_INFINITY;
    let mut n0 = (from_s * FS) as usize;
    while n0 + window <= out.len() {
        for c in 0..6 {
            let ys: Vec<f64> = out[n0..n0 + window].iter().map(|s| s[c]).collect();
            let a = demodulated_amplitude(&ys, n0, |n| signal.line_phase(i, n) + 0.4 * c as f64);
            worst = worst.max(20.0 * (a / LINE).log10());
        }
        n0 += window / 2;
    }
    worst
}

/// Largest change of the filter's gain (dB) from DC to `top_hz`.
fn band_change_db(filter: &NotchFilter, top_hz: f64) -> f64 {
    (0..=200)
        .map(|k| top_hz * k as f64 / 200.0)
        .map(|f| filter.response(f).magnitude_db().abs())
        .fold(0.0, f64::max)
}

fn shipped_without_rotor() -> NotchFilter {
    let config = NotchConfig::shipped_default().unwrap();
    NotchFilter::new(&config, None).unwrap()
}

fn rotor(main_rpm: f64) -> Rotor {
    Rotor {
        main_rpm,
        blades: 2,
        tail_gear_ratio: 5.5,
    }
}

fn tracked_centres(filter: &NotchFilter) -> Vec<f64> {
    filter
        .sections()
        .filter(|s| matches!(s.kind, SectionKind::Tracked { .. }) && !s.bypassed)
        .map(|s| s.frequency_hz)
        .collect()
}

#[test]
fn unknown_lines_are_found_and_cut_30_db_within_5_s() {
    let mut filter = shipped_without_rotor();
    assert!(filter.searching());
    let mut signal = Signal::new(&[11.3, 22.6], 0.0, 1);
    // Before the spectrum window is full nothing can be known: searching, no notch.
    run(&mut filter, &mut signal, 1.0);
    assert!(filter.searching());
    assert_ne!(filter.vibration_status().flags & notch_status::SEARCHING, 0);
    assert!(tracked_centres(&filter).is_empty());

    let mut filter = shipped_without_rotor();
    let mut signal = Signal::new(&[11.3, 22.6], 0.0, 1);
    let out = run(&mut filter, &mut signal, 30.0);
    assert!(!filter.searching());
    let status = filter.vibration_status();
    assert_eq!(
        status.flags & (notch_status::SEARCHING | notch_status::NONE_FOUND),
        0
    );
    assert_ne!(status.flags & notch_status::TRACKER_LINES, 0);
    let mut centres = tracked_centres(&filter);
    centres.sort_by(f64::total_cmp);
    assert_eq!(centres.len(), 2, "{centres:?}");
    assert!((centres[0] - 11.3).abs() < 0.02, "{centres:?}");
    assert!((centres[1] - 22.6).abs() < 0.04, "{centres:?}");
    for i in 0..2 {
        let db = worst_line_gain_db(&out, &signal, i, 5.0);
        assert!(
            db <= -30.0,
            "line {}: {db:.1} dB after 5 s",
            signal.lines_hz[i]
        );
    }
    let change = band_change_db(&filter, 11.3 / 3.0);
    assert!(change <= 0.5, "{change:.3} dB below 11.3/3 Hz");
}

#[test]
fn drifting_lines_are_followed_and_stay_cut() {
    let mut filter = shipped_without_rotor();
    // ±5 % over 40 s: 11.3 Hz moves up to 0.089 Hz/s, 22.6 Hz twice that.
    let mut signal = Signal::new(&[11.3, 22.6], 0.05, 2);
    let out = run(&mut filter, &mut signal, 80.0);
    for i in 0..2 {
        let db = worst_line_gain_db(&out, &signal, i, 5.0);
        assert!(
            db <= -30.0,
            "drifting line {}: {db:.1} dB",
            signal.lines_hz[i]
        );
    }
    // The notches are where the lines are now.
    let n = out.len() - 1;
    let mut centres = tracked_centres(&filter);
    centres.sort_by(f64::total_cmp);
    assert_eq!(centres.len(), 2, "{centres:?}");
    for (c, f) in centres.iter().zip(&signal.lines_hz) {
        let now = signal.line_hz_at(*f, n);
        assert!(
            (c - now).abs() < 0.01 * now,
            "notch {c} for a line at {now}"
        );
    }
    let lowest = signal.lines_hz[0] * 0.95;
    let change = band_change_db(&filter, lowest / 3.0);
    assert!(change <= 0.5, "{change:.3} dB below {lowest}/3 Hz");
}

#[test]
fn without_lines_the_search_ends_in_none_found_and_nothing_is_notched() {
    let mut filter = shipped_without_rotor();
    let mut signal = Signal::new(&[], 0.0, 3);
    run(&mut filter, &mut signal, 9.0);
    assert!(filter.searching());
    run_from(&mut filter, &mut signal, (9.0 * FS) as usize, 3.0);
    assert_eq!(filter.counters().timestamp_faults, 0);
    assert!(!filter.searching());
    assert_ne!(
        filter.vibration_status().flags & notch_status::NONE_FOUND,
        0
    );
    assert!(tracked_centres(&filter).is_empty());
    assert!(band_change_db(&filter, 90.0) < 1e-9);
}

#[test]
fn a_correct_rotor_table_notches_the_lines_and_the_cross_check_agrees() {
    let config = NotchConfig::shipped_default().unwrap();
    // 678 rpm: 1/rev 11.3 Hz, 2/rev 22.6 Hz, tail 62.15 Hz.
    let r = rotor(678.0);
    let mut filter = NotchFilter::new(&config, Some(&r)).unwrap();
    assert!(!filter.searching());
    let mut signal = Signal::new(&[11.3, 22.6, 62.15], 0.0, 4);
    let out = run(&mut filter, &mut signal, 20.0);
    let status = filter.vibration_status();
    assert_ne!(status.flags & notch_status::ROTOR_LINES, 0);
    assert_eq!(status.flags & notch_status::MISMATCH, 0, "{status:?}");
    assert_eq!(status.lines, 3, "{status:?}");
    assert!(tracked_centres(&filter).is_empty());
    for i in 0..3 {
        let db = worst_line_gain_db(&out, &signal, i, 1.0);
        assert!(db <= -30.0, "line {}: {db:.1} dB", signal.lines_hz[i]);
    }
}

#[test]
fn a_wrong_rotor_table_is_flagged_by_the_cross_check() {
    let config = NotchConfig::shipped_default().unwrap();
    let vehicle = Vehicle::default_r50().unwrap();
    // The file says 850 rpm (14.17 / 28.33 Hz); the rotor really turns at 678 rpm.
    let mut stage = NotchStage::new(&config, &vehicle).unwrap();
    let mut signal = Signal::new(&[11.3, 22.6], 0.0, 5);
    let mut flagged_at = None;
    for n in 0..(10.0 * FS) as usize {
        let x = signal.sample(n);
        let imu = Imu {
            t_ns: t_ns(n, FS),
            gyro_radps: [x[0], x[1], x[2]],
            accel_mps2: [x[3], x[4], x[5]],
            ..Imu::default()
        };
        stage.process(&imu);
        if let Some(s) = stage.take_status(&imu)
            && s.flags & notch_status::MISMATCH != 0
            && flagged_at.is_none()
        {
            flagged_at = Some(n);
        }
    }
    let at = flagged_at.expect("no mismatch reported");
    assert!(
        at as f64 / FS < 5.0,
        "mismatch reported after {} s",
        at as f64 / FS
    );
    assert_ne!(stage.health_status() & health_status::VIBRATION_MISMATCH, 0);
    // As without the tracker: the notches stay where the rotor table puts them.
    let s = stage.filter().vibration_status();
    assert!((s.notch_hz[0] - 850.0 / 60.0).abs() < 1e-9, "{s:?}");
}

#[test]
fn the_stage_reports_searching_in_status_and_health_until_a_line_is_found() {
    let config = NotchConfig::shipped_default().unwrap();
    let mut vehicle = Vehicle::default_r50().unwrap();
    vehicle.rotor = None;
    assert!(vehicle.rotor.is_none());
    let mut stage = NotchStage::new(&config, &vehicle).unwrap();
    let mut signal = Signal::new(&[11.3, 22.6], 0.0, 6);
    let mut statuses = Vec::new();
    let mut searching_health_until = 0;
    for n in 0..(6.0 * FS) as usize {
        let x = signal.sample(n);
        let imu = Imu {
            t_ns: t_ns(n, FS),
            gyro_radps: [x[0], x[1], x[2]],
            accel_mps2: [x[3], x[4], x[5]],
            ..Imu::default()
        };
        stage.process(&imu);
        if let Some(s) = stage.take_status(&imu) {
            statuses.push((n, s));
        }
        if stage.health_status() & health_status::VIBRATION_SEARCHING != 0 {
            searching_health_until = n;
        }
    }
    // The first sample says "searching"; the next status is the change to "located", within
    // 5 s, and health agrees.
    let (n0, first) = statuses[0];
    assert_eq!(n0, 0);
    assert_ne!(first.flags & notch_status::SEARCHING, 0);
    let (n1, located) = statuses
        .iter()
        .find(|(_, s)| s.flags & notch_status::SEARCHING == 0)
        .copied()
        .unwrap();
    assert!((n1 as f64 / FS) < 5.0, "located after {} s", n1 as f64 / FS);
    assert_eq!(searching_health_until + 1, n1);
    assert!(located.lines >= 1, "{located:?}");
    assert_eq!(statuses.last().unwrap().1.lines, 2, "{statuses:?}");
    // Unchanged afterwards: repeated once per second of vehicle time.
    let repeats: Vec<_> = statuses.iter().filter(|(n, _)| *n > n1).collect();
    assert!(!repeats.is_empty());
    for w in statuses.windows(2).filter(|w| w[0].0 >= n1) {
        assert!(w[1].0 - w[0].0 <= (FS as usize), "{:?}", (w[0].0, w[1].0));
    }
}

/// The broad hump of the aircraft's own motion near the bottom of the band (here 5.5 Hz,
/// Q 2, stronger than the margin above the floor) is not a line: no notch on it, at any time,
/// while the rotor line beside it gets one. With the tonality test switched off (0 dB) the
/// same hump draws a notch — the test is what keeps it out.
#[test]
fn the_broad_hump_of_the_flight_gets_no_notch_a_tone_does() {
    let tracked_lows = |config: &NotchConfig| {
        let mut filter = NotchFilter::new(config, None).unwrap();
        let mut signal = Signal::new(&[14.2], 0.0, 7);
        signal.hump = Some((5.5, 2.0, 0.3));
        let mut lows = Vec::new();
        let mut tone = true;
        for second in 0..60 {
            run_from(&mut filter, &mut signal, second * FS as usize, 1.0);
            let centres = tracked_centres(&filter);
            lows.extend(centres.iter().copied().filter(|f| *f < 10.0));
            // On the hump's noise the line's estimate wanders by a tenth of a hertz, far
            // inside the Q 4 notch's half-width (1.8 Hz).
            if second >= 5 {
                tone &= centres.iter().any(|f| (f - 14.2).abs() < 0.2);
            }
        }
        (lows, tone)
    };
    let (lows, tone) = tracked_lows(&NotchConfig::shipped_default().unwrap());
    assert!(lows.is_empty(), "notches on the hump: {lows:?}");
    assert!(tone, "the 14.2 Hz line has a notch from 5 s on");

    let untested = format!(
        "{}\n[tracker]\ntonality_db = 0.001\n",
        heliwind_notch_filter::config::DEFAULT_CONFIG_TOML
    );
    let config = NotchConfig::from_toml_str(&untested, "untested.toml").unwrap();
    let (lows, _) = tracked_lows(&config);
    assert!(
        !lows.is_empty(),
        "without the tonality test the hump draws a notch"
    );
}
