//! The Pitot fusion window (method.md §2): switched on and off, with hysteresis, on the
//! *predicted* airspeed only; the measured value is checked only against a low fixed floor
//! (where the sensor still reads) and by the χ² gate. Gating on the measurement keeps only the
//! samples noise lifted above the threshold and biases the wind; the last test shows the bias
//! of that rule and that the shipped rule has none.

use crate::common::flight::{FlightSpec, Noise, fly, mean_wind_after, run};
use crate::common::{constant_wind_config, r50};
use heliwind_estimator::config::EstimatorConfig;
use heliwind_estimator::filter::{ImuSample, InsSample, StepInputs, WindFilter, pitot_window};
use heliwind_estimator::model::G_MPS2;
use heliwind_estimator::stage::Stage;
use heliwind_shared::vehicle::Vehicle;
use nalgebra::Vector3;

fn shipped() -> heliwind_estimator::config::FilterConfig {
    let config = EstimatorConfig::builtin().unwrap().filter;
    assert_eq!(config.pitot_min_airspeed_mps, 1.6);
    assert_eq!(config.pitot_hysteresis_mps, 0.3);
    assert_eq!(config.pitot_floor_mps, 1.0);
    config
}

#[test]
fn the_window_switches_with_hysteresis_on_the_predicted_airspeed() {
    let config = shipped();
    let mut on = false;
    let fused: Vec<bool> = [2.0, 1.45, 1.2, 1.45, 1.55, 1.7]
        .iter()
        .map(|predicted| {
            let (window, fuse) = pitot_window(&config, on, 2.0, *predicted);
            on = window;
            fuse
        })
        .collect();
    // On at 2.0; held at 1.45 (above 1.6 − 0.3); off at 1.2; stays off until 1.6 again.
    assert_eq!(fused, [true, true, false, false, false, true]);
}

#[test]
fn the_measured_value_never_switches_the_window() {
    let config = shipped();
    // A noisy reading of 2 m/s while 0.5 m/s is predicted: not fused, the window stays off.
    assert_eq!(pitot_window(&config, false, 2.0, 0.5), (false, false));
    // 3 m/s predicted: a reading of 1.2 m/s (below the minimum, above the floor) is fused,
    // one below the floor is not, and neither switches the window off.
    assert_eq!(pitot_window(&config, false, 1.2, 3.0), (true, true));
    assert_eq!(pitot_window(&config, true, 0.5, 3.0), (true, false));
    assert_eq!(pitot_window(&config, true, 0.0, 3.0), (true, false));
}

/// A filter flying north at `speed_mps` in still air, so that the predicted airspeed is it.
fn filter(speed_mps: f64) -> (WindFilter, ImuSample) {
    let mut f = WindFilter::new(&Vehicle::default_r50().unwrap(), &shipped()).unwrap();
    let imu = ImuSample {
        gyro_radps: Vector3::zeros(),
        accel_mps2: Vector3::new(0.0, 0.0, -G_MPS2),
    };
    let ins = InsSample {
        euler_rad: Vector3::zeros(),
        vel_ned_mps: Vector3::new(speed_mps, 0.0, 0.0),
    };
    assert!(f.initialise(&imu, &ins));
    (f, imu)
}

fn pitot_step(f: &mut WindFilter, imu: &ImuSample, pitot_mps: f64) -> bool {
    let u = f.model().trim_controls();
    let report = f.step(
        0.005,
        &StepInputs {
            imu: *imu,
            ins: None,
            pitot_mps: Some(pitot_mps),
            controls_predict: u,
            controls_observe: u,
        },
    );
    assert!(!report.reinitialised);
    report.pitot_fused
}

#[test]
fn the_filter_fuses_on_its_prediction_and_not_below_the_floor() {
    let (mut f, imu) = filter(0.5);
    assert!(!pitot_step(&mut f, &imu, 2.0));
    assert!(!pitot_step(&mut f, &imu, 0.0));
    let (mut f, imu) = filter(3.0);
    assert!(pitot_step(&mut f, &imu, 3.0));
    assert!(pitot_step(&mut f, &imu, 1.4), "above the floor: fused");
    assert!(
        !pitot_step(&mut f, &imu, 0.0),
        "a Pitot reading 0 is not fused"
    );
}

/// The mean north wind error after 20 s of a 60 s model-consistent hover, nose north, in a
/// 1.7 m/s headwind (just above the 1.6 m/s minimum) with 0.3 m/s of Pitot noise, m/s.
fn headwind_bias(floor_mps: f64, seed: u64) -> f64 {
    let wind = [-1.7, 0.0, 0.0];
    let mut spec = FlightSpec::hover(r50(), 60.0, wind, 0.0, seed);
    spec.noise = Noise {
        pitot_mps: 0.3,
        ..Noise::default()
    };
    let flight = fly(&spec);
    let mut config = constant_wind_config();
    config.filter.pitot_floor_mps = floor_mps;
    config.filter.measurement_std[heliwind_estimator::model::zidx::PITOT] = 0.3;
    let mut stage = Stage::new(&r50(), &config).unwrap();
    let out = run(&mut stage, &flight.messages);
    mean_wind_after(&out.estimates, 20.0)[0] - wind[0]
}

#[test]
fn switching_on_the_prediction_removes_the_censoring_bias() {
    for seed in [41, 42] {
        // The floor at the minimum airspeed: the measurement gates as the prediction does.
        let censored = headwind_bias(1.6, seed);
        let shipped = headwind_bias(1.0, seed);
        eprintln!(
            "seed {seed}: north wind bias {censored:+.3} m/s censored, {shipped:+.3} m/s shipped"
        );
        // A Pitot read too high makes the headwind too strong: the north wind too negative.
        assert!(
            censored < -0.04,
            "seed {seed}: the censored rule's bias {censored} m/s"
        );
        assert!(
            shipped.abs() < 0.02,
            "seed {seed}: the shipped rule's bias {shipped} m/s"
        );
        assert!(shipped.abs() < censored.abs() / 3.0);
    }
}
