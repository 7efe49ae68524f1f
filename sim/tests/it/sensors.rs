//! Sensor physics: the accelerometer's lever-arm specific force, the rotor vibration lines, the
//! one-sided Pitot, the INS and the anemometer noise.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use crate::common::{run, welch};
use heliwind_shared::vehicle::{CONTROLS, Vehicle};
use heliwind_sim::truth::{self, ACT, GRAVITY_MPS2, N, POS, TruthModel};
use heliwind_sim::{KNOT_MPS, Mismatch, Sample, Scenario};

#[test]
fn the_accelerometer_measures_the_specific_force_of_its_own_point_with_lever_arm() {
    // Independent check of a = F̄a + ω̇×r + ω×(ω×r): differentiate the NED position of the IMU
    // point twice along the integrated truth motion and remove gravity.
    let v = Vehicle::default_r50().unwrap();
    let m = TruthModel::new(&v, &Mismatch::NONE, 0).unwrap();
    let r = [0.4, -0.2, 0.3];
    let mut x0 = [0.0; N];
    let init = [
        1.5, -0.7, 0.4, 0.6, -0.4, 0.8, 0.2, -0.15, 1.0, 0.02, -0.03, 0.01, 0.02,
    ];
    x0[..13].copy_from_slice(&init);
    let u = [0.05, -0.1, 0.08, 0.1];
    x0[ACT..ACT + CONTROLS].copy_from_slice(&u);
    let wind = |_: f64, _: &[f64; 3]| ([1.0, -2.0, 0.0], [0.3, 0.1, -0.2]);
    let point = |x: &[f64; N]| {
        let c = truth::dcm(x[6], x[7], x[8]);
        let o = truth::rotate_back(&c, &r);
        [x[POS] + o[0], x[POS + 1] + o[1], x[POS + 2] + o[2]]
    };
    let h = 1e-3;
    let advance = |dt: f64| {
        let mut x = x0;
        let n = 10;
        for i in 0..n {
            m.rk4_step(&mut x, i as f64 * dt / n as f64, dt / n as f64, &u, &wind);
        }
        x
    };
    let (xp, xm) = (advance(h), advance(-h));
    let (pp, p0, pm) = (point(&xp), point(&x0), point(&xm));
    let acc_ned: Vec<f64> = (0..3)
        .map(|k| (pp[k] - 2.0 * p0[k] + pm[k]) / (h * h))
        .collect();
    let sf_ned = [acc_ned[0], acc_ned[1], acc_ned[2] - GRAVITY_MPS2];
    let c = truth::dcm(x0[6], x0[7], x0[8]);
    let want = truth::rotate(&c, &sf_ned);
    let (w0, dw) = wind(0.0, &[0.0; 3]);
    let d = m.derivative(&x0, &u, &w0, &dw);
    let got = truth::imu_specific_force(&x0, &d, &r);
    for k in 0..3 {
        assert!(
            (got[k] - want[k]).abs() < 1e-4,
            "axis {k}: {got:?} vs {want:?}"
        );
    }
    // Without the centripetal term (the paper's Eq. 43) it would be off by |ω×(ω×r)| here.
    let omega = [init[3], init[4], init[5]];
    let centripetal = truth::cross(&omega, &truth::cross(&omega, &r));
    assert!(centripetal.iter().map(|v| v.abs()).fold(0.0, f64::max) > 0.1);
}

#[test]
fn the_imu_carries_the_rotor_lines_of_the_vehicle_file() {
    let s = Scenario::by_name("calm").unwrap();
    let (samples, _) = run(&s, 1, 60.0);
    let az: Vec<f64> = samples
        .iter()
        .filter_map(|s| match s {
            Sample::Imu(m) => Some(m.accel_mps2[2]),
            _ => None,
        })
        .collect();
    let psd = welch(&az, 4096, 1.0 / 200.0);
    let rotor = Vehicle::default_r50().unwrap().rotor.unwrap();
    let lines = [rotor.main_hz(), 2.0 * rotor.main_hz(), rotor.tail_hz()];
    assert!((lines[0] - 14.1667).abs() < 1e-3 && (lines[2] - 77.9167).abs() < 1e-3);
    let floor = psd
        .iter()
        .map(|p| p.1)
        .fold(f64::INFINITY, f64::min)
        .max(1e-12);
    let median = {
        let mut v: Vec<f64> = psd.iter().map(|p| p.1).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    for f in lines {
        let w = std::f64::consts::TAU * f;
        let peak = psd
            .iter()
            .filter(|(x, _)| (x - w).abs() < 0.5)
            .map(|p| p.1)
            .fold(0.0, f64::max);
        assert!(
            peak > 1000.0 * median,
            "line at {f:.2} Hz: {peak:.3e} vs median {median:.3e} (floor {floor:.1e})"
        );
    }
    // Away from the lines the spectrum is the white noise floor.
    let w = std::f64::consts::TAU * 50.0;
    let between = psd
        .iter()
        .filter(|(x, _)| (x - w).abs() < 0.5)
        .map(|p| p.1)
        .fold(0.0, f64::max);
    assert!(between < 10.0 * median);
}

#[test]
fn the_pitot_reads_the_body_x_airspeed_never_below_zero_and_zero_below_its_floor() {
    let s = Scenario::by_name("paper-closed").unwrap();
    let (samples, _) = run(&s, 1, 60.0);
    let air: Vec<f64> = samples
        .iter()
        .filter_map(|s| match s {
            Sample::Air(m) => Some(m.airspeed_mps),
            _ => None,
        })
        .collect();
    let mean = air.iter().sum::<f64>() / air.len() as f64;
    // Hovering 40° off a 10 kt wind: V_i = |W|·cos 40° (the gusts average out).
    let want = 10.0 * KNOT_MPS * 40f64.to_radians().cos();
    assert!((mean - want).abs() < 0.3, "mean Pitot {mean} vs {want}");
    assert!(air.iter().all(|v| *v >= 0.0));

    let calm = Scenario::by_name("calm").unwrap();
    let (samples, _) = run(&calm, 1, 20.0);
    for s in &samples {
        if let Sample::Air(m) = s {
            assert_eq!(
                m.airspeed_mps, 0.0,
                "in still air the Pitot is below its floor"
            );
        }
    }
}

#[test]
fn the_anemometer_reads_the_air_at_its_own_place_with_its_resolution() {
    let s = Scenario::by_name("paper-closed").unwrap();
    let (samples, _) = run(&s, 1, 30.0);
    let mut n = 0;
    let mut mean = [0.0; 3];
    for s in &samples {
        if let Sample::Anemometer(m) = s {
            n += 1;
            for k in 0..3 {
                let q = m.wind_ned_mps[k] / 0.01;
                assert!(
                    (q - q.round()).abs() < 1e-6,
                    "{:?} not on the 0.01 m/s grid",
                    m.wind_ned_mps
                );
                mean[k] += m.wind_ned_mps[k];
            }
        }
    }
    assert_eq!(n, 30 * 32);
    // From 135° the air moves to the north-west (N > 0, E < 0), about 10 kt.
    let (wn, we) = (mean[0] / n as f64, mean[1] / n as f64);
    assert!(wn > 0.0 && we < 0.0, "{wn} {we}");
    assert!((wn.hypot(we) / KNOT_MPS - 10.0).abs() < 2.0);
}

/// Peak of `psd` (ω, value) within 0.5 rad/s of `f_hz`, over its median.
fn line_over_median(psd: &[(f64, f64)], f_hz: f64) -> f64 {
    let w = std::f64::consts::TAU * f_hz;
    let mut v: Vec<f64> = psd.iter().map(|p| p.1).collect();
    v.sort_by(f64::total_cmp);
    let median = v[v.len() / 2];
    psd.iter()
        .filter(|(x, _)| (x - w).abs() < 0.5)
        .map(|p| p.1)
        .fold(0.0, f64::max)
        / median
}

#[test]
fn the_unknown_rotor_scenario_vibrates_at_a_speed_no_vehicle_file_gives_and_sends_no_rotor_speed() {
    let s = Scenario::by_name("unknown-rotor").unwrap();
    // A vehicle file without [rotor]: the lines are the scenario's rotor all the same.
    let mut vehicle = Vehicle::default_r50().unwrap();
    vehicle.rotor = None;
    let mut samples = Vec::new();
    heliwind_sim::simulate(&s, &vehicle, 1, 30.0, &mut |m| samples.push(m)).unwrap();
    assert!(!samples.iter().any(|m| matches!(m, Sample::Rotor(_))));
    let az: Vec<f64> = samples
        .iter()
        .filter_map(|s| match s {
            Sample::Imu(m) => Some(m.accel_mps2[2]),
            _ => None,
        })
        .collect();
    let psd = welch(&az, 4096, 1.0 / 200.0);
    let main_hz = heliwind_sim::UNKNOWN_ROTOR_RPM / 60.0;
    assert!((main_hz - 11.3).abs() < 1e-12);
    for f in [main_hz, 2.0 * main_hz, 5.5 * main_hz] {
        let r = line_over_median(&psd, f);
        assert!(r > 1000.0, "line at {f:.2} Hz only {r:.1} x the median");
    }
    // Nothing at the R-50's own lines.
    for f in [850.0 / 60.0, 850.0 / 30.0] {
        let r = line_over_median(&psd, f);
        assert!(r < 10.0, "{f:.2} Hz: {r:.1} x the median");
    }
}

#[test]
fn the_rotor_drift_scenario_moves_its_lines_five_percent() {
    let s = Scenario::by_name("rotor-drift").unwrap();
    assert_eq!(s.rotor.drift_fraction, 0.05);
    let (samples, _) = run(&s, 1, 40.0);
    assert!(!samples.iter().any(|m| matches!(m, Sample::Rotor(_))));
    let az: Vec<(f64, f64)> = samples
        .iter()
        .filter_map(|s| match s {
            Sample::Imu(m) => Some((m.t_ns as f64 * 1e-9, m.accel_mps2[2])),
            _ => None,
        })
        .collect();
    // The drift runs on the flight's clock, which starts `settle_s` (20 s) before the recording:
    // 10 s into the recording is three quarters of a period (5 % slow), 30 s is a quarter past
    // the next period (5 % fast).
    let segment = |t: f64| -> Vec<f64> {
        az.iter()
            .filter(|(ts, _)| (ts - t).abs() < 2.0)
            .map(|p| p.1)
            .collect()
    };
    let main_hz = heliwind_sim::UNKNOWN_ROTOR_RPM / 60.0;
    for (t, factor) in [(10.0, 0.95), (30.0, 1.05)] {
        assert!((s.rotor.speed_factor(t + s.settle_s) - factor).abs() < 1e-9);
        let psd = welch(&segment(t), 512, 1.0 / 200.0);
        let (w_peak, _) = psd
            .iter()
            .filter(|(w, _)| (w / std::f64::consts::TAU - main_hz).abs() < 1.5)
            .copied()
            .fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        let f_peak = w_peak / std::f64::consts::TAU;
        // 512-point segments: 0.39 Hz bins.
        assert!(
            (f_peak - main_hz * factor).abs() < 0.4,
            "at {t} s the 1/rev line is at {f_peak:.2} Hz, expected {:.2}",
            main_hz * factor
        );
    }
}
