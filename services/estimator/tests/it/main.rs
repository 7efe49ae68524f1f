//! Integration tests of heliwind-estimator, one binary (the two allocation tests, which need
//! a global allocator of their own, are binaries of their own).

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

mod common;

/// The optional `[realtime]` table of the estimator config.
mod config_realtime;
/// The accelerometer-bias model: calibrated in a turn, left in place in a steady hover.
mod filter_calibration;
/// The filter's configuration file: shipped defaults, strict loading, errors naming the key.
mod filter_config;
/// Bad input never reaches the filter and never makes a NaN; gaps and jumps are bridged.
mod filter_faults;
/// The gust model on flights whose truth has one: bandwidth and sustained-wind error.
mod filter_gust_model;
/// Model-consistent hovers: still air is zero wind, a constant wind is found from any side.
mod filter_hover;
/// The Pitot fusion window: switched on the predicted airspeed, no censoring bias.
mod filter_pitot;
/// The estimator on the simulator's scenarios, whose truth is not the filter's model.
mod filter_sim_scenarios;
/// The stage: what comes out for what goes in.
mod filter_stage;
/// The inbox: any batching of the inputs gives the outputs of time order.
mod inbox;
/// The dynamic gust model: inert without `[gust]`, Eqs. 46–50 with it.
mod model_gust;
/// The force and moment reconstruction linearised at trim reproduces A and B.
mod model_jacobian;
/// Physics of the quasi-nonlinear model: equilibria, mass forms, lever arm.
mod model_physics;
/// Yaw near ±π: sigma points straddling the cut average to ±π, not 0.
mod ukf_angles;
/// Against filterpy: the committed reference vectors agree to 1e-9.
mod ukf_filterpy;
/// On a linear-Gaussian model the UKF equals a linear Kalman filter.
mod ukf_linear;
/// The UKF's building blocks: sigma-point moments, guarded Cholesky, failed steps.
mod ukf_numerics;
