//! The Pitot fusion window: fused only while both the measured and the predicted airspeed are
//! above the minimum, and, once fusing, until either drops below the minimum less the
//! hysteresis.

use heliwind_estimator::config::EstimatorConfig;
use heliwind_estimator::filter::{ImuSample, InsSample, StepInputs, WindFilter};
use heliwind_estimator::model::G_MPS2;
use heliwind_shared::vehicle::Vehicle;
use nalgebra::Vector3;

/// A filter flying north at `speed_mps` in still air, so that the predicted airspeed is it.
fn filter(speed_mps: f64) -> (WindFilter, ImuSample) {
    let config = EstimatorConfig::builtin().unwrap().filter;
    assert_eq!(config.pitot_min_airspeed_mps, 1.6);
    assert_eq!(config.pitot_hysteresis_mps, 0.3);
    let mut f = WindFilter::new(&Vehicle::default_r50().unwrap(), &config).unwrap();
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
fn the_pitot_window_has_hysteresis_on_the_measured_airspeed() {
    let (mut f, imu) = filter(2.0);
    let fused: Vec<bool> = [2.0, 1.45, 1.2, 1.45, 1.55, 1.7]
        .iter()
        .map(|v| pitot_step(&mut f, &imu, *v))
        .collect();
    // On at 2.0; held at 1.45 (above 1.6 − 0.3); off at 1.2; stays off until 1.6 again.
    assert_eq!(fused, [true, true, false, false, false, true]);
}

#[test]
fn the_pitot_is_not_fused_when_the_predicted_airspeed_is_low() {
    // A noisy reading of 2 m/s while the filter expects 0.5 m/s: gating on the measurement
    // alone would keep exactly the samples that noise lifted above the minimum.
    let (mut f, imu) = filter(0.5);
    assert!(!pitot_step(&mut f, &imu, 2.0));
    assert!(!pitot_step(&mut f, &imu, 0.0));
    let (mut f, imu) = filter(3.0);
    assert!(pitot_step(&mut f, &imu, 3.0));
    assert!(
        !pitot_step(&mut f, &imu, 0.0),
        "a Pitot reading 0 is not fused"
    );
}
