//! Bad input never reaches the filter and never makes a NaN: non-finite fields, time going
//! backwards, gaps in the INS, the Pitot and the IMU, a GPS velocity jump. Each is flagged in
//! the status bits and counted, and the estimate recovers.

use crate::common::flight::{FlightSpec, Msg, feed, fly, max_wind_error_after};
use crate::common::{constant_wind_config, r50};
use heliwind_estimator::stage::Stage;
use heliwind_shared::messages::{WindEstimate, status};

/// A wind from straight ahead, so that the Pitot is fused.
const WIND: [f64; 3] = [-5.0, 0.0, 0.0];

fn stage() -> Stage {
    Stage::new(&r50(), &constant_wind_config()).unwrap()
}

fn flight(seconds: f64, seed: u64) -> Vec<Msg> {
    fly(&FlightSpec::hover(r50(), seconds, WIND, 0.0, seed)).messages
}

fn all_finite(e: &WindEstimate) -> bool {
    [
        e.wind_ned_mps,
        e.wind_ned_std_mps,
        e.euler_rad,
        e.wind_body_mps,
        e.air_velocity_body_mps,
        e.aero_force_mps2,
        e.aero_moment_nm,
    ]
    .iter()
    .flatten()
    .all(|v| v.is_finite())
        && e.nis.is_finite()
}

fn t_s(e: &WindEstimate) -> f64 {
    e.t_ns as f64 * 1e-9
}

/// Runs the messages; asserts every estimate is finite; returns them.
fn run_checked(stage: &mut Stage, messages: &[Msg]) -> Vec<WindEstimate> {
    let mut out = Vec::new();
    for m in messages {
        if let Some(e) = feed(stage, m).estimate {
            assert!(
                all_finite(&e),
                "non-finite estimate at {} s: {e:?}",
                t_s(&e)
            );
            out.push(e);
        }
    }
    out
}

/// Picks the messages of one input topic.
type IsKind = fn(&Msg) -> bool;

/// Every way of putting a NaN or an infinity into one field of one message.
fn poison(msg: &mut Msg, field: usize, value: f64) -> bool {
    match msg {
        Msg::Imu(m) => match field {
            0..3 => m.gyro_radps[field] = value,
            3..6 => m.accel_mps2[field - 3] = value,
            _ => return false,
        },
        Msg::Ins(m) => match field {
            0..3 => m.euler_rad[field] = value,
            3..6 => m.vel_ned_mps[field - 3] = value,
            6..9 => m.pos_ned_m[field - 6] = value,
            _ => return false,
        },
        Msg::Air(m) => match field {
            0 => m.airspeed_mps = value,
            1 => m.density_kgpm3 = value,
            _ => return false,
        },
        Msg::Controls(m) => match field {
            0..4 => m.controls[field] = value,
            _ => return false,
        },
    }
    true
}

#[test]
fn a_nan_or_infinity_in_any_input_field_is_rejected_and_flagged() {
    let mut messages = flight(60.0, 21);
    // (kind, field) for every field of every input message, each with NaN, +inf and −inf.
    let kinds: [(IsKind, usize); 4] = [
        (|m| matches!(m, Msg::Imu(_)), 6),
        (|m| matches!(m, Msg::Ins(_)), 9),
        (|m| matches!(m, Msg::Air(_)), 2),
        (|m| matches!(m, Msg::Controls(_)), 4),
    ];
    let mut injected_at = Vec::new();
    let mut t_next = 10.0;
    for (is_kind, fields) in kinds {
        for field in 0..fields {
            for value in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let i = messages
                    .iter()
                    .position(|m| m.t_ns() as f64 * 1e-9 >= t_next && is_kind(m))
                    .unwrap();
                assert!(poison(&mut messages[i], field, value));
                injected_at.push(messages[i].t_ns());
                t_next += 0.25;
            }
        }
    }
    assert!(t_next < 55.0);
    let mut stage = stage();
    let before = stage.counters().rejected;
    let est = run_checked(&mut stage, &messages);
    assert_eq!(stage.counters().rejected - before, injected_at.len() as u64);
    for t in injected_at {
        // The next estimate after the bad sample says an input was rejected.
        let next = est.iter().find(|e| e.t_ns >= t).unwrap();
        assert!(
            next.status & status::INPUT_REJECTED != 0,
            "no rejection flag after the fault at {} s",
            t as f64 * 1e-9
        );
        assert!(next.t_ns - t <= 10_000_000);
    }
    assert_eq!(stage.counters().reinitialisations, 0);
    let err = max_wind_error_after(&est, WIND, 55.0);
    assert!(err < 0.2, "the estimate is disturbed: {err} m/s");
}

#[test]
fn a_time_that_goes_backwards_is_rejected_on_every_topic() {
    let mut messages = flight(30.0, 22);
    // Replay an old sample of each topic late: an IMU, an INS, a Pitot and a control sample.
    let mut late = Vec::new();
    for kind in 0..4 {
        let old = messages
            .iter()
            .find(|m| {
                m.t_ns() >= 5_000_000_000
                    && matches!(
                        (kind, m),
                        (0, Msg::Imu(_))
                            | (1, Msg::Ins(_))
                            | (2, Msg::Air(_))
                            | (3, Msg::Controls(_))
                    )
            })
            .copied()
            .unwrap();
        late.push(old);
    }
    let at = messages
        .iter()
        .position(|m| m.t_ns() >= 15_000_000_000)
        .unwrap();
    for (k, m) in late.into_iter().enumerate() {
        messages.insert(at + k, m);
    }
    let mut stage = stage();
    let est = run_checked(&mut stage, &messages);
    assert_eq!(stage.counters().rejected, 4);
    let next = est.iter().find(|e| e.t_ns >= 15_000_000_000).unwrap();
    assert!(next.status & status::INPUT_REJECTED != 0);
    // Time in the output never goes backwards either.
    assert!(est.windows(2).all(|w| w[1].t_ns > w[0].t_ns));
    assert!(max_wind_error_after(&est, WIND, 20.0) < 0.2);
}

#[test]
fn a_five_second_ins_gap_is_bridged_and_the_ins_is_fused_again_after_it() {
    let messages: Vec<Msg> = flight(50.0, 23)
        .into_iter()
        .filter(|m| !(matches!(m, Msg::Ins(_)) && (20e9..25e9).contains(&(m.t_ns() as f64))))
        .collect();
    let mut stage = stage();
    let est = run_checked(&mut stage, &messages);
    let during: Vec<_> = est
        .iter()
        .filter(|e| (20.1..25.0).contains(&t_s(e)))
        .collect();
    assert!(!during.is_empty());
    assert!(during.iter().all(|e| e.status & status::INS_FUSED == 0));
    // The first INS sample after the gap is fused (the gate does not lock it out).
    let first_after = est
        .iter()
        .filter(|e| t_s(e) >= 25.0)
        .find(|e| e.status & status::INS_FUSED != 0)
        .unwrap();
    assert!(
        t_s(first_after) < 25.05,
        "INS fused again only at {} s",
        t_s(first_after)
    );
    assert_eq!(stage.counters().reinitialisations, 0);
    // The wind is held through the gap (the IMU and the Pitot still inform it) and recovers.
    let err_gap = during
        .iter()
        .map(|e| (e.wind_ned_mps[0] - WIND[0]).hypot(e.wind_ned_mps[1] - WIND[1]))
        .fold(0.0, f64::max);
    assert!(
        err_gap < 1.0,
        "wind during the INS gap off by {err_gap} m/s"
    );
    assert!(max_wind_error_after(&est, WIND, 35.0) < 0.2);
}

#[test]
fn a_five_second_pitot_gap_is_bridged_and_the_pitot_is_fused_again_after_it() {
    let messages: Vec<Msg> = flight(50.0, 24)
        .into_iter()
        .filter(|m| !(matches!(m, Msg::Air(_)) && (20e9..25e9).contains(&(m.t_ns() as f64))))
        .collect();
    let mut stage = stage();
    let est = run_checked(&mut stage, &messages);
    assert!(
        est.iter()
            .filter(|e| (10.0..20.0).contains(&t_s(e)))
            .any(|e| e.status & status::PITOT_FUSED != 0),
        "the Pitot is fused before the gap (headwind of 5 m/s)"
    );
    assert!(
        est.iter()
            .filter(|e| (20.02..25.0).contains(&t_s(e)))
            .all(|e| e.status & status::PITOT_FUSED == 0)
    );
    let first_after = est
        .iter()
        .filter(|e| t_s(e) >= 25.0)
        .find(|e| e.status & status::PITOT_FUSED != 0)
        .unwrap();
    assert!(t_s(first_after) < 25.05);
    assert!(max_wind_error_after(&est, WIND, 20.0) < 0.2);
}

fn jump_velocity(messages: &mut [Msg], from_s: f64, to_s: f64, dv_north_mps: f64) -> usize {
    let mut n = 0;
    for m in messages.iter_mut() {
        if let Msg::Ins(ins) = m
            && (from_s..to_s).contains(&(ins.t_ns as f64 * 1e-9))
        {
            ins.vel_ned_mps[0] += dv_north_mps;
            n += 1;
        }
    }
    n
}

#[test]
fn a_single_gps_velocity_jump_of_ten_metres_per_second_is_gated_out() {
    let mut messages = flight(40.0, 25);
    assert_eq!(jump_velocity(&mut messages, 20.0, 20.015, 10.0), 1);
    let mut stage = stage();
    let est = run_checked(&mut stage, &messages);
    let at = est.iter().find(|e| t_s(e) >= 20.0).unwrap();
    assert!(at.status & status::INPUT_REJECTED != 0, "{:#b}", at.status);
    // Rejected: the wind does not move.
    assert!(max_wind_error_after(&est, WIND, 15.0) < 0.2);
    assert_eq!(stage.counters().reinitialisations, 0);
}

#[test]
fn a_lasting_gps_velocity_jump_is_flagged_never_locks_the_ins_out_and_the_filter_recovers() {
    let mut messages = flight(70.0, 26);
    assert!(jump_velocity(&mut messages, 20.0, 22.0, 10.0) > 90);
    let mut stage = stage();
    let est = run_checked(&mut stage, &messages);
    let jump: Vec<_> = est
        .iter()
        .filter(|e| (20.0..22.0).contains(&t_s(e)))
        .collect();
    assert!(jump.iter().any(|e| e.status & status::INPUT_REJECTED != 0));
    // A gate that would reject for ever is capped: the INS is fused during the jump too.
    assert!(jump.iter().any(|e| e.status & status::INS_FUSED != 0));
    // After the jump the INS is fused again and the estimate comes back.
    assert!(
        est.iter()
            .filter(|e| (23.0..24.0).contains(&t_s(e)))
            .any(|e| e.status & status::INS_FUSED != 0)
    );
    // The capped gate resets the velocity to the INS instead of dragging the wind along.
    assert!(stage.filter().counters().forced[4] > 0);
    let err = max_wind_error_after(&est, WIND, 32.0);
    assert!(err < 0.3, "not recovered 10 s after the jump: {err} m/s");
}

#[test]
fn an_imu_gap_longer_than_max_dt_restarts_the_filter_and_keeps_the_wind() {
    let messages: Vec<Msg> = flight(45.0, 27)
        .into_iter()
        .filter(|m| !(matches!(m, Msg::Imu(_)) && (20e9..21e9).contains(&(m.t_ns() as f64))))
        .collect();
    let mut stage = stage();
    let est = run_checked(&mut stage, &messages);
    let restart = est.iter().find(|e| t_s(e) >= 21.0).unwrap();
    assert!(restart.status & status::REINITIALISED != 0);
    assert!(restart.status & status::INPUT_REJECTED != 0);
    assert_eq!(stage.counters().reinitialisations, 1);
    // The wind survives the restart.
    let w = restart.wind_ned_mps;
    assert!((w[0] - WIND[0]).hypot(w[1] - WIND[1]) < 0.3, "{w:?}");
    assert!(max_wind_error_after(&est, WIND, 30.0) < 0.2);
}

#[test]
fn garbage_everywhere_never_panics_and_never_publishes_a_nan() {
    // Deterministic junk: huge values, zero times, repeated times, negative airspeeds.
    let mut messages = flight(30.0, 28);
    let n = messages.len();
    for (k, m) in messages.iter_mut().enumerate().filter(|(k, _)| k % 97 == 0) {
        let big = if k % 2 == 0 { 1e300 } else { -1e300 };
        match m {
            Msg::Imu(x) => x.accel_mps2[k % 3] = big,
            Msg::Ins(x) => x.euler_rad[k % 3] = big,
            Msg::Air(x) => x.airspeed_mps = -1.0,
            Msg::Controls(x) => x.controls[k % 4] = big,
        }
    }
    messages[n / 2] = Msg::Imu(heliwind_shared::messages::Imu::default());
    let mut stage = stage();
    let est = run_checked(&mut stage, &messages);
    assert!(!est.is_empty());
    // Implausible magnitudes are rejected as input, not left to break the filter.
    assert!(stage.counters().rejected >= 100, "{:?}", stage.counters());
    assert_eq!(
        stage.counters().reinitialisations,
        0,
        "{:?}",
        stage.filter().counters()
    );
    assert!(max_wind_error_after(&est, WIND, 20.0) < 0.3);
}

/// During the ungated start (`gating.ungated_after_start_s`) a gross outlier is still refused
/// (`gating.start_gross_nis_per_row`): an accelerometer sample 100 m/s² off one second after
/// the start leaves the estimate within 1 cm/s of the clean flight's, and is counted as rejected.
/// Without the key it is fused and throws the wind off.
#[test]
fn a_gross_outlier_in_the_ungated_start_is_refused() {
    use heliwind_estimator::config::Group;
    let clean = flight(3.0, 61);
    let mut faulty = clean.clone();
    let at = faulty
        .iter()
        .position(|m| matches!(m, Msg::Imu(i) if i.t_ns >= 1_000_000_000))
        .unwrap();
    if let Msg::Imu(i) = &mut faulty[at] {
        i.accel_mps2[1] += 100.0;
    }
    let outlier_ns = faulty[at].t_ns();
    let wind_after = |config: &heliwind_estimator::config::EstimatorConfig, messages: &[Msg]| {
        let mut stage = Stage::new(&r50(), config).unwrap();
        let estimates = run_checked(&mut stage, messages);
        let rejected = stage.filter().counters().rejections[Group::Accel as usize];
        let e = estimates
            .iter()
            .find(|e| e.t_ns > outlier_ns)
            .copied()
            .unwrap();
        (e.wind_ned_mps, rejected)
    };
    let config = constant_wind_config();
    assert!(config.filter.ungated_after_start_s > 1.5);
    assert!(config.filter.start_gross_nis_per_row.is_some());
    let (reference, _) = wind_after(&config, &clean);
    let (kept_out, rejected) = wind_after(&config, &faulty);
    let mut fusing = config.clone();
    fusing.filter.start_gross_nis_per_row = None;
    let (fused, fused_rejected) = wind_after(&fusing, &faulty);
    let off = |w: [f64; 3]| {
        (0..3)
            .map(|k| (w[k] - reference[k]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    eprintln!(
        "refused: {:.4} m/s off, fused: {:.4} m/s off",
        off(kept_out),
        off(fused)
    );
    assert_eq!((rejected, fused_rejected), (1, 0));
    // The step without that sample fuses the other rows only: within a centimetre per second.
    assert!(off(kept_out) < 0.01, "{kept_out:?} against {reference:?}");
    assert!(off(fused) > 0.1, "{fused:?} against {reference:?}");
}
