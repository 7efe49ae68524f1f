//! The paper's flight test: the autopilot holds the hover point and the heading 40° off a 10 kt
//! wind; the pilot loop stays near it; the truth sustained wind is what the scenario says.
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use crate::common::run;
use heliwind_sim::{KNOT_MPS, Sample, Scenario};

fn wrap_deg(a: f64) -> f64 {
    (a + 180.0).rem_euclid(360.0) - 180.0
}

#[test]
fn paper_closed_holds_the_hover_point_within_1_m_and_the_heading_within_3_deg() {
    let s = Scenario::by_name("paper-closed").unwrap();
    assert_eq!(s.duration_s, 360.0);
    // The autopilot flies on the true state, so perfect sensors do not change the flight; they
    // make the INS position the true position.
    let (samples, summary) = run(&s.clone().ideal_sensors(), 1, s.duration_s);
    let heading = 135.0 - 40.0;
    let mut max_pos = 0.0f64;
    let mut max_heading = 0.0f64;
    let mut n = 0;
    for sample in &samples {
        if let Sample::Ins(m) = sample {
            n += 1;
            let [pn, pe, pd] = m.pos_ned_m;
            max_pos = max_pos.max((pn * pn + pe * pe + (pd + 4.5) * (pd + 4.5)).sqrt());
            max_heading = max_heading.max(wrap_deg(m.euler_rad[2].to_degrees() - heading).abs());
        }
    }
    eprintln!(
        "paper-closed: position error max {max_pos:.3} m (rms {:.3} m), heading error max \
         {max_heading:.2}° (rms {:.2}°)",
        summary.position_error_rms_m, summary.heading_error_rms_deg
    );
    assert_eq!(n, 18_000, "50 Hz INS over 6 min");
    assert!(max_pos < 1.0, "hover error {max_pos:.3} m");
    assert!(max_heading < 3.0, "heading error {max_heading:.2}°");
    assert!((summary.position_error_max_m - max_pos).abs() < 0.05);

    // With the default sensors the flight is the same one.
    let (_, noisy) = run(&s, 1, 60.0);
    let (_, ideal) = run(&s.clone().ideal_sensors(), 1, 60.0);
    assert_eq!(noisy.position_error_max_m, ideal.position_error_max_m);
}

#[test]
fn paper_closed_truth_sustained_wind_is_10_kt_from_the_set_direction() {
    let s = Scenario::by_name("paper-closed").unwrap();
    let (samples, _) = run(&s, 2, 60.0);
    let mut n = 0;
    for sample in &samples {
        if let Sample::TruthWind(m) = sample {
            n += 1;
            let [wn, we, wd] = m.sustained_ned_mps;
            let kt = wn.hypot(we) / KNOT_MPS;
            let from = (-we).atan2(-wn).to_degrees().rem_euclid(360.0);
            assert!((kt - 10.0).abs() < 0.2, "{kt} kt at {}", m.t_ns);
            assert!(wrap_deg(from - 135.0).abs() < 0.5, "from {from}°");
            assert_eq!(wd, 0.0);
            // The instantaneous wind is the sustained wind plus turbulence, not equal to it.
            assert!(m.wind_ned_mps.iter().all(|v| v.is_finite()));
        }
    }
    assert_eq!(n, 3000);
}

#[test]
fn the_heavier_truth_hovers_at_a_larger_collective_than_the_file_trim() {
    let s = Scenario::by_name("paper-closed").unwrap();
    let (samples, summary) = run(&s, 1, 30.0);
    assert!((summary.truth_mass_kg - 60.0).abs() < 1e-9);
    // 20 % more weight with Zcol ≈ −14 m/s²/unit (±15 %): about 0.14 units more collective.
    let col: Vec<f64> = samples
        .iter()
        .filter_map(|s| match s {
            Sample::Controls(m) => Some(m.controls[3]),
            _ => None,
        })
        .collect();
    let mean = col.iter().sum::<f64>() / col.len() as f64;
    assert!(mean > 0.11 && mean < 0.17, "mean collective {mean}");
    for s in &samples {
        if let Sample::TruthState(m) = s {
            assert_eq!(m.mass_kg, 60.0);
        }
    }
}

#[test]
fn paper_open_pilot_stays_near_the_hover_point_with_visible_control_activity() {
    let closed = Scenario::by_name("paper-closed").unwrap();
    let open = Scenario::by_name("paper-open").unwrap();
    let (_, c) = run(&closed, 4, 120.0);
    let (samples, o) = run(&open, 4, 120.0);
    eprintln!(
        "paper-open: position error max {:.2} m, heading error max {:.1}°",
        o.position_error_max_m, o.heading_error_max_deg
    );
    assert!(o.position_error_max_m < 3.0, "{}", o.position_error_max_m);
    assert!(
        o.heading_error_max_deg < 25.0,
        "{}",
        o.heading_error_max_deg
    );
    // The loose loop wanders more than the autopilot.
    assert!(o.position_error_rms_m > 2.0 * c.position_error_rms_m);
    assert!(samples.iter().any(|s| matches!(s, Sample::Controls(_))));
}
