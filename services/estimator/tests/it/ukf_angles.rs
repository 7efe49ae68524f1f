//! Yaw near ±π: sigma points straddling the cut must average to ±π (not 0), the covariance
//! must stay the small spread it is, and a measurement just across the cut must give a small
//! innovation, not one of almost 2π.

use std::f64::consts::PI;

use approx::assert_relative_eq;
use heliwind_estimator::ukf::{
    MeasurementModel, ProcessModel, Ukf, UkfConfig, index_mask, residual, weighted_mean, wrap_angle,
};
use nalgebra::{SMatrix, SVector, Vector2, Vector3};

/// `[Ψ rad, r rad/s]`: yaw integrates the yaw rate and is reported in (−π, π], as an INS does.
struct YawRate;

impl ProcessModel<2> for YawRate {
    type Input = ();
    fn propagate(&self, x: &SVector<f64, 2>, _: &(), dt_s: f64) -> SVector<f64, 2> {
        Vector2::new(wrap_angle(x[0] + dt_s * x[1]), x[1])
    }
}

/// `[Ψ, r]` measured directly (INS yaw and gyro).
struct YawSensor;

impl MeasurementModel<2, 2> for YawSensor {
    type Input = ();
    fn measure(&self, x: &SVector<f64, 2>, _: &()) -> SVector<f64, 2> {
        Vector2::new(wrap_angle(x[0]), x[1])
    }
}

const SIGMA_YAW_RAD: f64 = 0.05;

fn filter(angles: bool) -> Ukf<2, 5, 2> {
    let config = UkfConfig {
        state_angles: index_mask(if angles { vec![0] } else { vec![] }).unwrap(),
        measurement_angles: index_mask(if angles { vec![0] } else { vec![] }).unwrap(),
        ..UkfConfig::default()
    };
    Ukf::new(
        &config,
        Vector2::new(PI - 0.02, 0.0),
        SMatrix::from_diagonal(&Vector2::new(SIGMA_YAW_RAD.powi(2), 1e-4)),
        SMatrix::from_diagonal(&Vector2::new(1e-6, 1e-6)),
        SMatrix::from_diagonal(&Vector2::new(0.02f64.powi(2), 1e-4)),
    )
    .unwrap()
}

#[test]
fn yaw_sigma_points_straddling_pi_average_to_pi_not_zero() {
    let mut ukf = filter(true);
    ukf.predict(&YawRate, &(), 0.01).unwrap();
    // One point came back as ≈ −π: a plain weighted mean would land near 2π/3.
    let prop = ukf.propagated_sigmas().unwrap();
    assert!(prop.row(0).iter().any(|v| *v < 0.0) && prop.row(0).iter().any(|v| *v > 0.0));
    assert_relative_eq!(wrap_angle(ukf.x()[0] - (PI - 0.02)), 0.0, epsilon = 1e-12);
    let spread_yaw = SIGMA_YAW_RAD.powi(2) + 0.01f64.powi(2) * 1e-4;
    assert_relative_eq!(ukf.p()[(0, 0)], spread_yaw + 1e-6, max_relative = 1e-9);

    // Without the angle configuration the same filter is wrong in exactly that way.
    let mut naive = filter(false);
    naive.predict(&YawRate, &(), 0.01).unwrap();
    assert!(wrap_angle(naive.x()[0] - (PI - 0.02)).abs() > 0.5 && naive.p()[(0, 0)] > 1.0);
}

#[test]
fn circular_mean_of_points_at_plus_and_minus_pi_is_pi() {
    let points = SMatrix::<f64, 2, 3>::new(PI, PI - 0.1, -PI + 0.1, 1.0, 2.0, 3.0);
    let w = Vector3::new(0.5, 0.25, 0.25);
    let mean = weighted_mean(&points, &w, &[true, false]);
    assert_relative_eq!(mean[0].abs(), PI, epsilon = 1e-12);
    assert_relative_eq!(mean[1], 1.75, epsilon = 1e-15);
    let d = residual(
        &Vector2::new(-PI + 0.1, 5.0),
        &Vector2::new(PI - 0.1, 1.0),
        &[true, false],
    );
    assert_relative_eq!(d, Vector2::new(0.2, 4.0), epsilon = 1e-12);
}

#[test]
fn a_yaw_measurement_across_the_cut_gives_a_small_innovation() {
    let mut ukf = filter(true);
    ukf.predict(&YawRate, &(), 0.01).unwrap();
    let (yaw_prior, p_prior) = (ukf.x()[0], ukf.p()[(0, 0)]);
    let z = Vector2::new(-PI + 0.03, 0.0);
    let innovation = ukf.innovation(&YawSensor, &(), &z).unwrap();
    assert_relative_eq!(innovation.residual[0], 0.05, epsilon = 1e-9);
    let r_yaw = ukf.r()[(0, 0)];
    assert_relative_eq!(
        innovation.p_z[(0, 0)],
        p_prior - 1e-6 + r_yaw,
        max_relative = 1e-9
    );
    assert!(innovation.group_nis([0]).unwrap().value < 2.0);

    ukf.update_with(&innovation, &[true, false]).unwrap();
    // The scalar Kalman step, done on the circle (Q of this step is not in P_z: propagated mode).
    let gain = (p_prior - 1e-6) / (p_prior - 1e-6 + r_yaw);
    let expected = wrap_angle(yaw_prior + gain * 0.05);
    assert!(
        expected < 0.0,
        "the update must carry the estimate across the cut"
    );
    assert_relative_eq!(ukf.x()[0], expected, epsilon = 1e-9);
    assert!(ukf.x()[0] > -PI && ukf.x()[0] <= PI);
}

#[test]
fn wrap_angle_maps_onto_minus_pi_exclusive_to_pi_inclusive() {
    for (a, w) in [
        (0.0, 0.0),
        (PI, PI),
        (-PI, PI),
        (3.0 * PI, PI),
        (-1.5 * PI, 0.5 * PI),
        (2.0 * PI + 0.1, 0.1),
    ] {
        assert_relative_eq!(wrap_angle(a), w, epsilon = 1e-12);
    }
    assert!(index_mask::<3>([3]).is_err());
    assert_eq!(
        index_mask::<4>([0, 2, 2]).unwrap(),
        [true, false, true, false]
    );
}
