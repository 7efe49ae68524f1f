//! The wind filter on model-consistent hovers: still air estimates zero wind, a constant wind
//! from any direction is found, a heading through ±180° does not disturb it.

use std::f64::consts::PI;

use crate::common::flight::{FlightSpec, Heading, fly, max_wind_error_after, mean_wind_after, run};
use crate::common::{constant_wind_config, r50};
use heliwind_estimator::stage::Stage;
use heliwind_shared::messages::status;

fn stage() -> Stage {
    Stage::new(&r50(), &constant_wind_config()).unwrap()
}

fn report(name: &str, est: &[heliwind_shared::messages::WindEstimate], truth: [f64; 3]) {
    for t in [1.0, 5.0, 10.0, 20.0, 30.0, 40.0, 59.0] {
        if let Some(e) = est.iter().find(|e| e.t_ns as f64 * 1e-9 >= t) {
            eprintln!(
                "{name} t={t:5.1} wind=[{:6.3} {:6.3} {:6.3}] truth=[{:5.2} {:5.2} {:5.2}] std=[{:5.3} {:5.3} {:5.3}] status={} nis={:.1}/{}",
                e.wind_ned_mps[0],
                e.wind_ned_mps[1],
                e.wind_ned_mps[2],
                truth[0],
                truth[1],
                truth[2],
                e.wind_ned_std_mps[0],
                e.wind_ned_std_mps[1],
                e.wind_ned_std_mps[2],
                e.status,
                e.nis,
                e.nis_dof
            );
        }
    }
}

#[test]
fn hover_in_still_air_estimates_zero_wind() {
    let flight = fly(&FlightSpec::hover(r50(), 40.0, [0.0; 3], 0.3, 1));
    let mut stage = stage();
    let out = run(&mut stage, &flight.messages);
    report("still", &out.estimates, [0.0; 3]);
    assert!(out.estimates.len() > 7000);
    let err = max_wind_error_after(&out.estimates, [0.0; 3], 10.0);
    assert!(err < 0.2, "max error after 10 s: {err} m/s");
    assert!(
        out.estimates
            .iter()
            .all(|e| e.status & status::REINITIALISED == 0 || e.t_ns == out.estimates[0].t_ns)
    );
}

#[test]
fn a_constant_five_metre_per_second_wind_from_each_of_eight_directions_is_found_in_thirty_seconds()
{
    for k in 0..8 {
        let from = k as f64 * PI / 4.0;
        // A wind from `from` moves the air towards from + π.
        let wind = [-5.0 * from.cos(), -5.0 * from.sin(), 0.0];
        let flight = fly(&FlightSpec::hover(r50(), 45.0, wind, 0.0, 10 + k));
        let mut stage = stage();
        let out = run(&mut stage, &flight.messages);
        report(
            &format!("from {:3.0}", from.to_degrees()),
            &out.estimates,
            wind,
        );
        let err = max_wind_error_after(&out.estimates, wind, 30.0);
        assert!(
            err < 0.2,
            "wind from {:.0}°: max error after 30 s {err} m/s",
            from.to_degrees()
        );
    }
}

#[test]
fn a_heading_through_plus_minus_180_degrees_does_not_disturb_the_estimate() {
    let wind = [3.0, -4.0, 0.0];
    let spec = FlightSpec {
        heading: Heading::Sweep {
            from_rad: 170f64.to_radians(),
            rate_radps: 2f64.to_radians(),
            start_s: 30.0,
            duration_s: 10.0,
        },
        ..FlightSpec::hover(r50(), 55.0, wind, 0.0, 7)
    };
    let flight = fly(&spec);
    // The truth heading did cross ±180°.
    let yaws: Vec<f64> = flight.truth.iter().map(|(_, x)| x[8]).collect();
    assert!(yaws.iter().any(|y| *y > 175f64.to_radians()));
    assert!(yaws.iter().any(|y| *y < -175f64.to_radians()));
    let mut stage = stage();
    let out = run(&mut stage, &flight.messages);
    report("sweep", &out.estimates, wind);
    let err = max_wind_error_after(&out.estimates, wind, 25.0);
    assert!(err < 0.25, "max error through the sweep: {err} m/s");
    let mean = mean_wind_after(&out.estimates, 25.0);
    assert!(
        (mean[0] - wind[0]).abs() < 0.1 && (mean[1] - wind[1]).abs() < 0.1,
        "{mean:?}"
    );
    // The estimated yaw follows the truth across the wrap.
    for e in out.estimates.iter().filter(|e| e.t_ns as f64 * 1e-9 > 25.0) {
        let (_, x) = flight.truth.iter().find(|(t, _)| *t == e.t_ns).unwrap();
        let d = heliwind_estimator::model::wrap_pi(e.euler_rad[2] - x[8]);
        assert!(d.abs() < 0.02, "yaw error {d} at {}", e.t_ns);
        assert!(e.euler_rad[2] > -PI && e.euler_rad[2] <= PI);
    }
}

/// Each measurement group's own NIS per row (`FilterCounters::group_nis_per_dof`) reads ≈ 1
/// on a filter that is consistent with its data: the truth is the filter's model, the wind is
/// constant, the filter's R is the flight's sensor noise and its Q is small. The diagnostic
/// that says which sensor's stated noise disagrees with the model's prediction
/// (docs/estimator-v2.md, "NIS per group").
#[test]
fn each_groups_nis_per_row_is_one_when_the_filter_matches_its_data() {
    use heliwind_estimator::config::{GROUPS, Group};
    use heliwind_estimator::model::{N, zidx};

    let spec = FlightSpec::hover(r50(), 60.0, [-4.0, 2.0, 0.0], 0.3, 51);
    let noise = spec.noise;
    let flight = fly(&spec);
    let mut config = constant_wind_config();
    let f = &mut config.filter;
    for i in 0..N {
        f.process_noise_per_sqrt_s[i] = 1e-4;
    }
    let sigma = &mut f.measurement_std;
    for k in 0..3 {
        sigma[zidx::RATES + k] = noise.gyro_radps;
        sigma[zidx::ACCEL + k] = noise.accel_mps2;
        sigma[zidx::VEL + k] = noise.velocity_mps;
    }
    sigma[zidx::PHI] = noise.attitude_rad;
    sigma[zidx::THETA] = noise.attitude_rad;
    sigma[zidx::PSI] = noise.yaw_rad;
    sigma[zidx::PITOT] = noise.pitot_mps;
    let mut stage = Stage::new(&r50(), &config).unwrap();
    run(&mut stage, &flight.messages);
    let counters = *stage.filter().counters();
    let per_dof = counters.group_nis_per_dof();
    eprintln!("NIS per row, rates accel attitude Pitot velocity: {per_dof:.3?}");
    assert_eq!(
        counters.group_rows[Group::Rates as usize],
        counters.group_rows[Group::Accel as usize]
    );
    assert!(counters.group_rows[Group::Rates as usize] > 3 * 10_000);
    assert_eq!(per_dof.len(), GROUPS);
    for (group, v) in Group::ALL.iter().zip(per_dof) {
        let v = v.expect("every group reached the filter");
        assert!((0.8..1.25).contains(&v), "{group:?}: NIS per row {v:.3}");
    }
}
