//! The stage: what comes out for what goes in. Initialisation on the first INS sample, multi-
//! rate fusion at the step a sample belongs to, status bits, decimation, the estimator-state
//! message, the counters.

use crate::common::flight::{FlightSpec, Msg, Run, feed, fly, run};
use crate::common::{constant_wind_config, r50};
use heliwind_estimator::config::EstimatorConfig;
use heliwind_estimator::model::{N, dcm_inertial_to_body};
use heliwind_estimator::stage::Stage;
use heliwind_shared::messages::{
    Air, Controls, ESTIMATOR_STATE_MAX, Imu, Ins, NotchStatus, WindEstimate, notch_status, status,
};
use nalgebra::Vector3;

const MS: u64 = 1_000_000;

fn imu(t_ms: u64) -> Imu {
    Imu {
        t_ns: t_ms * MS,
        ingest_ns: 7 + t_ms,
        gyro_radps: [0.0; 3],
        accel_mps2: [0.0, 0.0, -9.80665],
        ..Imu::default()
    }
}

fn ins(t_ms: u64) -> Ins {
    Ins {
        t_ns: t_ms * MS,
        euler_rad: [0.01, -0.02, 1.0],
        vel_ned_mps: [0.1, 0.2, 0.0],
        ..Ins::default()
    }
}

fn controls(t_ms: u64) -> Controls {
    Controls {
        t_ns: t_ms * MS,
        ..Controls::default()
    }
}

fn air(t_ms: u64, v: f64) -> Air {
    Air {
        t_ns: t_ms * MS,
        airspeed_mps: v,
        density_kgpm3: 1.2,
        ..Air::default()
    }
}

fn stage() -> Stage {
    Stage::new(&r50(), &EstimatorConfig::builtin().unwrap()).unwrap()
}

#[test]
fn nothing_is_published_before_the_first_ins_sample_and_the_first_estimate_says_initialised() {
    let mut s = stage();
    s.on_controls(&controls(0));
    for t in [0, 5, 10] {
        let out = s.on_imu(&imu(t));
        assert!(out.estimate.is_none() && out.state.is_none());
    }
    s.on_ins(&ins(12));
    // The INS sample belongs to the step at 15 ms.
    let out = s.on_imu(&imu(15));
    let e = out.estimate.unwrap();
    assert_eq!(e.t_ns, 15 * MS);
    assert_eq!(e.ingest_ns, 7 + 15);
    assert_ne!(e.status & status::REINITIALISED, 0);
    // Attitude from the INS, wind zero.
    assert_eq!(e.euler_rad, [0.01, -0.02, 1.0]);
    assert_eq!(e.wind_ned_mps, [0.0; 3]);
    // V_rel = V_B = C V_NED in still air.
    let c = dcm_inertial_to_body(0.01, -0.02, 1.0);
    let v_b = c * Vector3::new(0.1, 0.2, 0.0);
    for k in 0..3 {
        assert!((e.air_velocity_body_mps[k] - v_b[k]).abs() < 1e-12);
    }
    assert_eq!(e.nis_dof, 0);
    assert_eq!(e.nis, 0.0);
    assert_eq!(s.counters().reinitialisations, 0);
    // The next step is an ordinary one.
    let e = s.on_imu(&imu(20)).estimate.unwrap();
    assert_eq!(e.status & status::REINITIALISED, 0);
    assert_eq!(e.nis_dof, 6, "rates and accelerations only");
}

#[test]
fn ins_and_pitot_are_fused_at_the_step_that_reaches_them_and_set_their_bits() {
    let mut s = stage();
    s.on_controls(&controls(0));
    s.on_ins(&ins(0));
    s.on_imu(&imu(0)).estimate.unwrap();
    let e = s.on_imu(&imu(5)).estimate.unwrap();
    assert_eq!(e.status & (status::INS_FUSED | status::PITOT_FUSED), 0);
    assert_eq!(e.nis_dof, 6);
    // A sample later than the next IMU waits for the step that reaches it.
    s.on_ins(&ins(12));
    s.on_air(&air(12, 5.0));
    let e = s.on_imu(&imu(10)).estimate.unwrap();
    assert_eq!(e.status & (status::INS_FUSED | status::PITOT_FUSED), 0);
    let e = s.on_imu(&imu(15)).estimate.unwrap();
    assert_ne!(e.status & status::INS_FUSED, 0);
    // The predicted airspeed (0.2 m/s) is below the Pitot minimum: not fused, not rejected.
    assert_eq!(e.status & status::PITOT_FUSED, 0);
    assert_eq!(e.status & status::INPUT_REJECTED, 0);
    assert_eq!(e.nis_dof, 12);
    assert!(e.nis > 0.0 && e.nis.is_finite());
    // Fused once only.
    let e = s.on_imu(&imu(20)).estimate.unwrap();
    assert_eq!(e.status & status::INS_FUSED, 0);
}

#[test]
fn a_measurement_that_arrives_too_late_is_dropped_and_flagged() {
    let mut s = stage();
    s.on_controls(&controls(0));
    s.on_ins(&ins(0));
    for t in (0..=200).step_by(5) {
        s.on_imu(&imu(t));
    }
    // An INS sample 80 ms older than the next step (max age 50 ms).
    s.on_ins(&ins(125));
    let before = s.counters().rejected;
    let e = s.on_imu(&imu(205)).estimate.unwrap();
    assert_eq!(e.status & status::INS_FUSED, 0);
    assert_ne!(e.status & status::INPUT_REJECTED, 0);
    assert_eq!(s.counters().rejected, before + 1);
}

#[test]
fn the_pitot_is_fused_in_a_headwind() {
    let flight = fly(&FlightSpec::hover(r50(), 5.0, [-5.0, 0.0, 0.0], 0.0, 41));
    let mut s = Stage::new(&r50(), &constant_wind_config()).unwrap();
    let out = run(&mut s, &flight.messages);
    let fused: Vec<&WindEstimate> = out
        .estimates
        .iter()
        .filter(|e| e.status & status::PITOT_FUSED != 0)
        .collect();
    // Pitot at 50 Hz, IMU at 200 Hz: about one step in four once the wind is known.
    assert!(fused.len() > 150, "{}", fused.len());
    assert!(fused.iter().all(|e| e.nis_dof == 7 || e.nis_dof == 13));
}

#[test]
fn stale_or_missing_controls_are_flagged() {
    let mut s = stage();
    s.on_ins(&ins(0));
    let e = s.on_imu(&imu(0)).estimate.unwrap();
    assert_ne!(e.status & status::CONTROL_STALE, 0, "no control yet");
    for t in (5..=100).step_by(5) {
        if t % 10 == 0 {
            s.on_controls(&controls(t));
        }
        let e = s.on_imu(&imu(t)).estimate.unwrap();
        if t >= 20 {
            assert_eq!(e.status & status::CONTROL_STALE, 0, "fresh at {t} ms");
        }
    }
    // Controls stop at 100 ms; 0.2 s later they are stale.
    let mut stale_from = None;
    for t in (105..=500).step_by(5) {
        let e = s.on_imu(&imu(t)).estimate.unwrap();
        if e.status & status::CONTROL_STALE != 0 && stale_from.is_none() {
            stale_from = Some(t);
        }
    }
    assert_eq!(stale_from, Some(305));
}

#[test]
fn outputs_are_decimated_as_configured() {
    let mut config = EstimatorConfig::builtin().unwrap();
    config.output.estimate_every = 4;
    config.output.state_every = 10;
    let mut s = Stage::new(&r50(), &config).unwrap();
    s.on_controls(&controls(0));
    s.on_ins(&ins(0));
    let (mut e, mut st) = (0, 0);
    for t in (0..200).step_by(5) {
        let out = s.on_imu(&imu(t));
        e += usize::from(out.estimate.is_some());
        st += usize::from(out.state.is_some());
    }
    assert_eq!((e, st), (10, 4));
    assert_eq!(s.counters().estimates, 10);
    assert_eq!(s.counters().states, 4);
}

#[test]
fn a_rejection_between_decimated_estimates_is_reported_on_the_next_one() {
    let mut config = EstimatorConfig::builtin().unwrap();
    config.output.estimate_every = 4;
    let mut s = Stage::new(&r50(), &config).unwrap();
    s.on_controls(&controls(0));
    s.on_ins(&ins(0));
    s.on_imu(&imu(0)).estimate.unwrap();
    s.on_imu(&imu(5));
    s.on_air(&air(6, f64::NAN));
    s.on_imu(&imu(10));
    s.on_imu(&imu(15));
    let e = s.on_imu(&imu(20)).estimate.unwrap();
    assert_ne!(e.status & status::INPUT_REJECTED, 0);
    // And only there.
    for t in [25, 30, 35] {
        s.on_imu(&imu(t));
    }
    let e = s.on_imu(&imu(40)).estimate.unwrap();
    assert_eq!(e.status & status::INPUT_REJECTED, 0);
}

#[test]
fn the_estimator_state_carries_the_sixteen_states_and_their_sigmas() {
    let flight = fly(&FlightSpec::hover(r50(), 3.0, [2.0, -1.0, 0.0], 0.5, 42));
    let mut s = stage();
    let out = run(&mut s, &flight.messages);
    let last = out.states.last().unwrap();
    let est = out.estimates.last().unwrap();
    assert_eq!(last.n as usize, N);
    assert_eq!(last.t_ns, est.t_ns);
    let x = s.filter().x();
    let std = s.filter().std();
    for k in 0..N {
        assert_eq!(last.x[k], x[k]);
        assert_eq!(last.std[k], std[k]);
        assert!(last.std[k] > 0.0);
    }
    for k in N..ESTIMATOR_STATE_MAX {
        assert_eq!((last.x[k], last.std[k]), (0.0, 0.0));
    }
    // The estimate is consistent with the state: wind, its σ, attitude, body wind.
    assert_eq!(est.wind_ned_mps, [x[13], x[14], x[15]]);
    assert_eq!(est.wind_ned_std_mps, [std[13], std[14], std[15]]);
    assert_eq!(est.euler_rad, [x[6], x[7], x[8]]);
    let c = dcm_inertial_to_body(x[6], x[7], x[8]);
    let wb = c * Vector3::new(x[13], x[14], x[15]);
    for k in 0..3 {
        assert!((est.wind_body_mps[k] - wb[k]).abs() < 1e-12);
        assert!((est.air_velocity_body_mps[k] - (x[k] - wb[k])).abs() < 1e-12);
    }
    // Hovering: the aerodynamic force carries the weight.
    assert!(
        (est.aero_force_mps2[2] + 9.8).abs() < 0.3,
        "{:?}",
        est.aero_force_mps2
    );
}

#[test]
fn the_counters_count_every_input() {
    let flight = fly(&FlightSpec::hover(r50(), 2.0, [0.0; 3], 0.0, 43));
    let mut s = stage();
    let mut steps = 0;
    for m in &flight.messages {
        if feed(&mut s, m).estimate.is_some() {
            steps += 1;
        }
    }
    let c = *s.counters();
    assert_eq!(c.received as usize, flight.messages.len());
    assert_eq!(c.rejected, 0);
    assert_eq!(c.estimates, steps);
    assert_eq!(
        c.steps + 1,
        steps,
        "every estimate but the initialisation is a step"
    );
    let imus = flight
        .messages
        .iter()
        .filter(|m| matches!(m, Msg::Imu(_)))
        .count();
    assert_eq!(steps as usize, imus);
}

#[test]
fn the_same_input_gives_the_same_output() {
    let flight = fly(&FlightSpec::hover(r50(), 3.0, [1.0, 2.0, 0.0], 0.2, 44));
    let a = run(&mut stage(), &flight.messages);
    let b = run(&mut stage(), &flight.messages);
    // Two empty outputs would be "the same": one estimate per IMU sample, and some states.
    let imus = flight
        .messages
        .iter()
        .filter(|m| matches!(m, Msg::Imu(_)))
        .count();
    assert!(imus > 0);
    assert_eq!(a.estimates.len(), imus);
    assert!(!a.states.is_empty());
    assert_eq!(a.estimates, b.estimates);
    assert_eq!(a.states, b.states);
}

#[test]
fn the_converged_bit_is_set_once_every_wind_sigma_is_below_the_bound() {
    let flight = fly(&FlightSpec::hover(r50(), 10.0, [-3.0, 2.0, 0.0], 0.0, 45));
    let mut s = stage();
    let out = run(&mut s, &flight.messages);
    let bound = EstimatorConfig::builtin()
        .unwrap()
        .filter
        .converged_wind_std_mps;
    // P_w(0) is above the bound: not converged at the start.
    assert_eq!(out.estimates[0].status & status::CONVERGED, 0);
    assert!(
        out.estimates[0]
            .wind_ned_std_mps
            .iter()
            .any(|s| *s >= bound)
    );
    for e in &out.estimates {
        let below = e.wind_ned_std_mps.iter().all(|s| *s < bound);
        assert_eq!(e.status & status::CONVERGED != 0, below, "at {} ns", e.t_ns);
    }
    assert_ne!(out.estimates.last().unwrap().status & status::CONVERGED, 0);
}

#[test]
fn while_the_notch_filter_searches_every_estimate_says_so_and_none_is_converged() {
    let flight = fly(&FlightSpec::hover(r50(), 20.0, [-3.0, 2.0, 0.0], 0.0, 45));
    let mut s = stage();
    let searching = NotchStatus {
        flags: notch_status::TRACKER_LINES | notch_status::SEARCHING,
        ..NotchStatus::default()
    };
    s.on_notch_status(&searching);
    // Located at 15 s: long after the wind sigmas fell below the bound (converged otherwise).
    let located_ns = 15_000 * MS;
    let mut out = Run::default();
    let mut told = false;
    for m in &flight.messages {
        if !told && m.t_ns() >= located_ns {
            s.on_notch_status(&NotchStatus {
                t_ns: located_ns,
                flags: notch_status::TRACKER_LINES,
                lines: 1,
                ..NotchStatus::default()
            });
            told = true;
        }
        if let Some(e) = feed(&mut s, m).estimate {
            out.estimates.push(e);
        }
    }
    let bound = EstimatorConfig::builtin()
        .unwrap()
        .filter
        .converged_wind_std_mps;
    let mut below_while_searching = 0;
    for e in &out.estimates {
        let below = e.wind_ned_std_mps.iter().all(|s| *s < bound);
        if e.t_ns < located_ns {
            assert_ne!(
                e.status & status::VIBRATION_SEARCHING,
                0,
                "at {} ns",
                e.t_ns
            );
            assert_eq!(e.status & status::CONVERGED, 0, "at {} ns", e.t_ns);
            below_while_searching += usize::from(below);
        } else {
            assert_eq!(
                e.status & status::VIBRATION_SEARCHING,
                0,
                "at {} ns",
                e.t_ns
            );
            assert_eq!(e.status & status::CONVERGED != 0, below, "at {} ns", e.t_ns);
        }
    }
    // The bit really hid a converged filter.
    assert!(below_while_searching > 0);
    assert_ne!(out.estimates.last().unwrap().status & status::CONVERGED, 0);
}
