//! Helpers shared by the model and filter tests: vehicles, numerical Jacobians and a
//! model-consistent simulated flight (truth propagated by the estimator's own model under a
//! stabilising LQR, sensors produced by its observation function with Gaussian noise).
#![allow(dead_code)]

pub mod flight;

use heliwind_estimator::config::EstimatorConfig;
use heliwind_estimator::model::{Control, Model, N, NU, State, idx};
use heliwind_shared::vehicle::Vehicle;
use nalgebra::SMatrix;

/// The built-in R-50 hover vehicle.
pub fn r50() -> Vehicle {
    Vehicle::default_r50().expect("the default vehicle loads")
}

/// Central-difference Jacobians of the process function with respect to the state and the
/// controls, at `(x, u)`, with step `h`.
pub fn numerical_jacobian(
    model: &Model,
    x: &State,
    u: &Control,
    h: f64,
) -> (SMatrix<f64, N, N>, SMatrix<f64, N, NU>) {
    let mut jx = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        let mut xp = *x;
        let mut xm = *x;
        xp[j] += h;
        xm[j] -= h;
        let d = (model.derivative(&xp, u) - model.derivative(&xm, u)) / (2.0 * h);
        jx.set_column(j, &d);
    }
    let mut ju = SMatrix::<f64, N, NU>::zeros();
    for j in 0..NU {
        let mut up = *u;
        let mut um = *u;
        up[j] += h;
        um[j] -= h;
        let d = (model.derivative(x, &up) - model.derivative(x, &um)) / (2.0 * h);
        ju.set_column(j, &d);
    }
    (jx, ju)
}

/// The shipped configuration with the wind random walk of the model-consistent test flights:
/// their wind is constant, so the filter's wind process noise is small (the shipped 2 m/s/√s
/// is for real turbulence, which these flights do not have). Everything else is as shipped.
pub fn constant_wind_config() -> EstimatorConfig {
    let mut config = EstimatorConfig::builtin().expect("the shipped configuration loads");
    for k in 0..3 {
        config.filter.process_noise_per_sqrt_s[idx::WIND + k] = 0.05;
    }
    config
}
