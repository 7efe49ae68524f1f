//! A vehicle file without `[rotor]` (the contract's optional table) and a capture without
//! `/sensors/rotor`, its vibration at 1/rev and 2/rev of a rotor speed nobody told the
//! pipeline (678 rpm: 11.3 and 22.6 Hz): `heliwind sim` writes it, `heliwind replay` runs it,
//! the notch filter finds the lines and cuts them ≥ 30 dB, the estimates say "searching" until
//! then. With the R-50's `[rotor]` (850 rpm, wrong for this rotor) the cross-check flags it.

use std::f64::consts::TAU;
use std::path::Path;
use std::time::Duration;

use heliwind_shared::capture::{Capture, read_capture};
use heliwind_shared::messages::{Imu, NotchStatus, TruthWind, WindEstimate, notch_status, status};
use heliwind_shared::vehicle::DEFAULT_VEHICLE_TOML;
use heliwind_tests::{bin, project_root, replay_max_args, run_bounded};

/// Runs `heliwind ARGS`, bounded by `timeout`; returns (status code, stdout + stderr).
fn heliwind(args: &[&str], timeout: Duration) -> (Option<i32>, String) {
    let ran = run_bounded(&bin("heliwind"), args, timeout);
    (ran.code, ran.output())
}

/// The default vehicle file with its `[rotor]` table removed (every other line kept).
fn vehicle_without_rotor() -> String {
    without_rotor(DEFAULT_VEHICLE_TOML)
}

/// `text` with its `[rotor]` table removed.
fn without_rotor(text: &str) -> String {
    let mut out = String::new();
    let mut in_rotor = false;
    for line in text.lines() {
        let trimmed = line.trim_start();
        if trimmed.starts_with('[') {
            in_rotor = trimmed.starts_with("[rotor]");
        }
        if !in_rotor {
            out.push_str(line);
            out.push('\n');
        }
    }
    assert!(!out.contains("main_rpm"));
    out
}

/// Amplitude of the `f_hz` component of `ys` sampled at `t_s` (Hann-weighted demodulation).
fn amplitude(ys: &[f64], t_s: &[f64], f_hz: f64) -> f64 {
    let len = ys.len() as f64;
    let (mut re, mut im, mut wsum) = (0.0, 0.0, 0.0);
    for (k, (y, t)) in ys.iter().zip(t_s).enumerate() {
        let w = (std::f64::consts::PI * k as f64 / len).sin().powi(2);
        re += w * y * (TAU * f_hz * t).cos();
        im -= w * y * (TAU * f_hz * t).sin();
        wsum += w;
    }
    2.0 * re.hypot(im) / wsum
}

/// Attenuation (dB) of `f_hz` from `/sensors/imu` to `/filtered/imu` after `from_s`, on the
/// channel where the line is strongest.
fn line_cut_db(log: &Capture, f_hz: f64, from_s: f64) -> f64 {
    let raw: Vec<Imu> = log.messages("/sensors/imu");
    let filtered: Vec<Imu> = log.messages("/filtered/imu");
    assert_eq!(raw.len(), filtered.len());
    let t0 = raw[0].t_ns;
    let keep = |m: &&Imu| (m.t_ns - t0) as f64 * 1e-9 >= from_s;
    let t_s: Vec<f64> = raw
        .iter()
        .filter(keep)
        .map(|m| m.t_ns as f64 * 1e-9)
        .collect();
    let channel = |ms: &[Imu], c: usize| -> Vec<f64> {
        ms.iter()
            .filter(keep)
            .map(|m| {
                if c < 3 {
                    m.gyro_radps[c]
                } else {
                    m.accel_mps2[c - 3]
                }
            })
            .collect()
    };
    let (c, a_in) = (0..6)
        .map(|c| (c, amplitude(&channel(&raw, c), &t_s, f_hz)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    let a_out = amplitude(&channel(&filtered, c), &t_s, f_hz);
    20.0 * (a_out / a_in).log10()
}

fn sim_and_replay(dir: &Path, scenario: &str, replay_vehicle: Option<&Path>) -> (Capture, String) {
    let no_rotor = dir.join("no-rotor.toml");
    std::fs::write(&no_rotor, vehicle_without_rotor()).unwrap();
    let capture = dir.join(format!("{scenario}.mcap"));
    let (code, out) = heliwind(
        &[
            "sim",
            scenario,
            "--vehicle",
            no_rotor.to_str().unwrap(),
            "--minutes",
            "0.5",
            "--out",
            capture.to_str().unwrap(),
        ],
        Duration::from_secs(120),
    );
    assert_eq!(code, Some(0), "{out}");
    let cap = read_capture(&capture).unwrap();
    assert!(
        cap.on("/sensors/rotor").next().is_none(),
        "no /sensors/rotor"
    );
    let log = dir.join(format!("{scenario}.log.mcap"));
    let vehicle = replay_vehicle.unwrap_or(no_rotor.as_path());
    let ran = run_bounded(
        &bin("heliwind"),
        &replay_max_args(&capture, vehicle, &log),
        Duration::from_secs(180),
    );
    let out = ran.output();
    assert_eq!(ran.code, Some(0), "{out}");
    (read_capture(&log).unwrap(), out)
}

#[test]
fn a_vehicle_without_rotor_replays_and_the_unknown_lines_are_found_and_cut() {
    let dir = tempfile::tempdir().unwrap();
    let (log, _) = sim_and_replay(dir.path(), "unknown-rotor", None);
    let statuses: Vec<NotchStatus> = log.messages("/filtered/imu/status");
    let first = statuses.first().unwrap();
    assert_ne!(first.flags & notch_status::SEARCHING, 0, "{first:?}");
    let located = statuses
        .iter()
        .find(|s| s.flags & notch_status::SEARCHING == 0)
        .unwrap();
    assert_eq!(located.flags & notch_status::NONE_FOUND, 0, "{located:?}");
    let t0 = first.t_ns;
    let located_s = (located.t_ns - t0) as f64 * 1e-9;
    assert!(located_s < 5.0, "located after {located_s} s");
    let last = statuses.last().unwrap();
    let lines = &last.line_hz[..last.lines as usize];
    for f in [11.3, 22.6] {
        assert!(
            lines.iter().any(|l| (l - f).abs() < 0.05),
            "{f} Hz not among {lines:?}"
        );
        let db = line_cut_db(&log, f, 5.0);
        assert!(db <= -30.0, "{f} Hz cut only {db:.1} dB");
    }
    // Every estimate before the lines were located says so, and none of them is converged.
    let estimates: Vec<WindEstimate> = log.messages("/estimate/wind");
    assert!(!estimates.is_empty());
    for e in &estimates {
        let searching = e.status & status::VIBRATION_SEARCHING != 0;
        assert_eq!(searching, e.t_ns < located.t_ns, "at {} ns", e.t_ns);
        if searching {
            assert_eq!(e.status & status::CONVERGED, 0);
        }
    }
}

#[test]
fn drifting_unknown_lines_are_followed() {
    let dir = tempfile::tempdir().unwrap();
    let (log, _) = sim_and_replay(dir.path(), "rotor-drift", None);
    let statuses: Vec<NotchStatus> = log.messages("/filtered/imu/status");
    let t0 = statuses[0].t_ns;
    let located = statuses
        .iter()
        .find(|s| s.flags & notch_status::SEARCHING == 0)
        .unwrap();
    assert!((located.t_ns - t0) as f64 * 1e-9 < 5.0);
    // The 1/rev line moves over ±5 % of 11.3 Hz: its notch (the one nearest 11.3 Hz; the
    // tracker may also hold weaker lines of the flight elsewhere in the band) follows it.
    let lowest: Vec<f64> = statuses
        .iter()
        .filter(|s| s.lines > 0)
        .map(|s| {
            s.notch_hz
                .iter()
                .copied()
                .filter(|f| *f > 0.0)
                .min_by(|a, b| (a - 11.3).abs().total_cmp(&(b - 11.3).abs()))
                .unwrap_or(f64::NAN)
        })
        .collect();
    let lo = lowest.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = lowest.iter().copied().fold(0.0, f64::max);
    assert!(
        hi - lo > 0.5,
        "the 1/rev notch stayed within {lo:.2}..{hi:.2} Hz"
    );
    assert!(lo > 11.3 * 0.94 && hi < 11.3 * 1.06, "{lo:.2}..{hi:.2} Hz");
}

#[test]
fn a_wrong_rotor_table_is_flagged_by_the_cross_check() {
    let dir = tempfile::tempdir().unwrap();
    let r50 = dir.path().join("r50.toml");
    std::fs::write(&r50, DEFAULT_VEHICLE_TOML).unwrap();
    let (log, _) = sim_and_replay(dir.path(), "unknown-rotor", Some(&r50));
    let statuses: Vec<NotchStatus> = log.messages("/filtered/imu/status");
    assert!(
        statuses
            .iter()
            .all(|s| s.flags & notch_status::ROTOR_LINES != 0)
    );
    let t0 = statuses[0].t_ns;
    let flagged = statuses
        .iter()
        .find(|s| s.flags & notch_status::MISMATCH != 0)
        .unwrap();
    assert!((flagged.t_ns - t0) as f64 * 1e-9 < 5.0);
    // No estimate is marked searching: the rotor table says where the lines are.
    let estimates: Vec<WindEstimate> = log.messages("/estimate/wind");
    assert!(
        estimates
            .iter()
            .all(|e| e.status & status::VIBRATION_SEARCHING == 0)
    );
}

/// RMS of the horizontal wind error (kt) over the last `last_s` of the log, each estimate
/// against the latest truth sample at or before it.
fn rms_horizontal_error_kt(log: &Capture, last_s: f64) -> f64 {
    let estimates: Vec<WindEstimate> = log.messages("/estimate/wind");
    let truth: Vec<TruthWind> = log.messages("/truth/wind");
    let t_end = estimates.last().unwrap().t_ns;
    let from = t_end - (last_s * 1e9) as u64;
    let (mut sum, mut n) = (0.0, 0usize);
    for e in estimates.iter().filter(|e| e.t_ns >= from) {
        let i = truth.partition_point(|t| t.t_ns <= e.t_ns);
        let t = &truth[i.saturating_sub(1)];
        let de = e.wind_ned_mps[0] - t.wind_ned_mps[0];
        let dn = e.wind_ned_mps[1] - t.wind_ned_mps[1];
        sum += de * de + dn * dn;
        n += 1;
    }
    (sum / n as f64).sqrt() / 0.514_444
}

#[test]
fn the_paper_capture_replayed_without_rotor_is_as_accurate_as_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let data = project_root().join("tests/data");
    let capture = data.join("paper-closed-30s.mcap");
    let with_rotor = data.join("r50-60kg.toml");
    let no_rotor = dir.path().join("r50-60kg-no-rotor.toml");
    let text = std::fs::read_to_string(&with_rotor).unwrap();
    std::fs::write(&no_rotor, without_rotor(&text)).unwrap();
    let mut rms = Vec::new();
    for (name, vehicle) in [("with", &with_rotor), ("without", &no_rotor)] {
        let log = dir.path().join(format!("{name}.mcap"));
        let (code, out) = heliwind(
            &[
                "replay",
                capture.to_str().unwrap(),
                "--vehicle",
                vehicle.to_str().unwrap(),
                "--max",
                "--out",
                log.to_str().unwrap(),
            ],
            Duration::from_secs(180),
        );
        assert_eq!(code, Some(0), "{name} [rotor]: {out}");
        rms.push(rms_horizontal_error_kt(&read_capture(&log).unwrap(), 15.0));
    }
    let (with, without) = (rms[0], rms[1]);
    assert!(
        (with - without).abs() <= 0.05,
        "RMS horizontal wind error over the last 15 s: {with:.3} kt with [rotor], \
         {without:.3} kt without"
    );
}
