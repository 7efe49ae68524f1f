use heliwind_report::{ReferenceChoice, analyse};

use crate::common::*;

fn mean_wind() -> [f64; 3] {
    wind_from(10.0, 120.0)
}

#[test]
fn a_constant_half_knot_bias_along_the_wind_is_recovered_as_a_speed_error() {
    let truth = turbulent_wind(420.0, 11, mean_wind(), [0.8, 0.8, 0.4], 1.0);
    let m = mean_wind();
    let speed = m[0].hypot(m[1]);
    let b = 0.5 * MPS_PER_KT;
    let est: Vec<[f64; 3]> = truth
        .iter()
        .map(|w| [w[0] + b * m[0] / speed, w[1] + b * m[1] / speed, w[2]])
        .collect();
    let s = analyse(&capture(&est, Some(&truth), 0.4), ReferenceChoice::Auto).unwrap();
    let p = s.primary().unwrap();
    assert!(p.evaluated);
    let speed_err = p.speed_error_kt.unwrap();
    assert!((speed_err.mean - 0.5).abs() < 0.025, "{speed_err:?}");
    assert!((speed_err.rms - 0.5).abs() < 0.025, "{speed_err:?}");
    assert!((speed_err.max_abs - 0.5).abs() < 0.025, "{speed_err:?}");
    let dir = p.direction_error_deg.unwrap();
    assert!(dir.rms < 0.5, "{dir:?}");
    // The bias is the same for every window.
    for w in &s.sustained {
        let e = w.speed_error_kt.unwrap();
        assert!((e.mean - 0.5).abs() < 0.025, "{} s: {e:?}", w.window_s);
    }
    // After the first full window only: 420 s log, 60 s window, 10 Hz.
    assert!((p.from_s - 60.0).abs() < 0.1);
    assert!(p.points >= 3590 && p.points <= 3601, "{}", p.points);
}

#[test]
fn a_ten_degree_rotation_is_recovered_as_a_direction_error() {
    let truth = turbulent_wind(420.0, 12, mean_wind(), [0.8, 0.8, 0.4], 1.0);
    let est: Vec<[f64; 3]> = truth.iter().map(|w| rotate_horizontal(*w, 10.0)).collect();
    let s = analyse(&capture(&est, Some(&truth), 0.4), ReferenceChoice::Truth).unwrap();
    let p = s.primary().unwrap();
    let dir = p.direction_error_deg.unwrap();
    assert!((dir.mean - 10.0).abs() < 0.5, "{dir:?}");
    assert!((dir.rms - 10.0).abs() < 0.5, "{dir:?}");
    assert!((dir.max_abs - 10.0).abs() < 0.5, "{dir:?}");
    let speed = p.speed_error_kt.unwrap();
    assert!(speed.rms < 0.01, "{speed:?}");
    // The vector error of a 10° turn of 10 kt is 2·10·sin(5°) = 1.74 kt.
    let v = p.vector_error_kt.unwrap();
    assert!((v.rms - 1.743).abs() < 0.1, "{v:?}");
}

#[test]
fn direction_errors_wrap_across_north() {
    // Truth from 359°, estimate from 1°: a 2° error, not 358°.
    let truth = turbulent_wind(200.0, 13, wind_from(12.0, 359.0), [0.05, 0.05, 0.05], 1.0);
    let est: Vec<[f64; 3]> = truth.iter().map(|w| rotate_horizontal(*w, 2.0)).collect();
    let s = analyse(&capture(&est, Some(&truth), 0.0), ReferenceChoice::Auto).unwrap();
    let p = s.primary().unwrap();
    let dir = p.direction_error_deg.unwrap();
    assert!((dir.mean - 2.0).abs() < 0.05, "{dir:?}");
    assert!((dir.max_abs - 2.0).abs() < 0.1, "{dir:?}");
    let e = p.estimate_final.unwrap();
    let r = p.reference_final.unwrap();
    assert!(e.direction_from_deg < 5.0, "{e:?}");
    assert!(r.direction_from_deg > 355.0, "{r:?}");
}

#[test]
fn an_upwind_anemometer_is_compared_at_its_estimated_lag() {
    let truth = turbulent_wind(300.0, 14, mean_wind(), [0.8, 0.8, 0.4], 1.0);
    // A perfect estimate, and an anemometer that sees every eddy 1.5 s earlier.
    let mut c = capture(&truth, None, 0.4);
    add_anemometer(&mut c, &truth, 32.0, 1.5);
    let s = analyse(&c, ReferenceChoice::Anemometer).unwrap();
    let r = s.reference.as_ref().unwrap();
    assert_eq!(r.topic, "/reference/anemometer");
    let lag = r.lag.as_ref().unwrap();
    assert!(lag.applied, "{lag:?}");
    assert!((lag.lag_s - 1.5).abs() < 0.05, "{lag:?}");
    assert!(lag.correlation > 0.9, "{lag:?}");
    // Compared at the lag, the instantaneous errors vanish (they would be ~0.9 m/s without it).
    let inst = s.instantaneous.as_ref().unwrap();
    for k in 0..3 {
        assert!(inst.ned_rms_error_mps[k] < 0.05, "{inst:?}");
    }
    let p = s.primary().unwrap();
    assert!(p.speed_error_kt.unwrap().rms < 0.05);
}

#[test]
fn a_lag_behind_the_truth_is_reported_but_not_compensated() {
    let truth = turbulent_wind(300.0, 15, mean_wind(), [0.8, 0.8, 0.4], 1.0);
    // The estimate is the truth 0.5 s late.
    let delay = (0.5 * BASE_HZ) as usize;
    let est: Vec<[f64; 3]> = (0..truth.len())
        .map(|k| truth[k.saturating_sub(delay)])
        .collect();
    let s = analyse(&capture(&est, Some(&truth), 0.4), ReferenceChoice::Auto).unwrap();
    let lag = s.reference.as_ref().unwrap().lag.as_ref().unwrap();
    assert!((lag.lag_s - 0.5).abs() < 0.05, "{lag:?}");
    assert!(!lag.applied);
    let inst = s.instantaneous.as_ref().unwrap();
    assert!(inst.ned_rms_error_mps[0] > 0.3, "{inst:?}");
}

#[test]
fn a_perfect_estimate_has_consistent_turbulence_and_unit_coherence() {
    let truth = turbulent_wind(400.0, 16, mean_wind(), [0.8, 0.6, 0.4], 1.0);
    let s = analyse(&capture(&truth, Some(&truth), 0.4), ReferenceChoice::Auto).unwrap();
    assert!(s.turbulence.evaluated);
    for a in &s.turbulence.axes {
        let ratio = a.sigma_ratio.unwrap();
        assert!((ratio - 1.0).abs() < 0.02, "{a:?}");
    }
    // The body-axis σ are nonzero and the wind-axes vertical σ is the NED down σ.
    let get = |frame: &str, axis: &str| {
        s.turbulence
            .axes
            .iter()
            .find(|a| a.frame == frame && a.axis == axis)
            .unwrap()
            .estimate_mean_sigma_mps
    };
    assert!((get("wind", "vertical") - get("ned", "down")).abs() < 1e-12);
    assert!(get("body", "x") > 0.3);
    for a in &s.spectra.axes {
        let at1 = a.response.iter().find(|p| p.radps == 1.0).unwrap();
        assert!(at1.coherence > 0.99 && at1.ratio_db.abs() < 0.1, "{a:?}");
    }
}

#[test]
fn published_wind_reports_are_checked_against_the_reports_own_average() {
    use heliwind_shared::messages::WindReport;
    // A steady estimate of 10 kt from 120°: any 60 s average of it is that wind.
    let steady = vec![mean_wind(); (200.0 * BASE_HZ) as usize];
    let mut c = capture(&steady, Some(&steady), 0.0);
    for (i, t_s) in (61..200).step_by(10).enumerate() {
        // Every third report is 1 kt too fast.
        let speed_kt = if i % 3 == 0 { 11.0 } else { 10.0 };
        c.records.push(record(
            "/wind/report",
            i as u32,
            WindReport {
                t_ns: t_s as u64 * 1_000_000_000,
                window_s: 60.0,
                fill: 1.0,
                speed_kt,
                direction_from_deg: 120.0,
                ..Default::default()
            },
        ));
    }
    let s = analyse(&c, ReferenceChoice::Auto).unwrap();
    let check = s.wind_report_check.unwrap();
    assert_eq!(check.compared, 14);
    assert!(
        (check.max_speed_difference_kt - 1.0).abs() < 1e-6,
        "{check:?}"
    );
    assert!(check.max_direction_difference_deg < 1e-6, "{check:?}");
}
