//! The accelerometer-bias model (`model = "accel-bias"`, docs/estimator-v2.md) on
//! model-consistent flights with a known accelerometer bias: a heading turn calibrates the
//! horizontal biases and the wind stays right; a steady hover with a fixed heading leaves them
//! where they are (they cannot be seen there) and the wind is not traded for them.

use std::f64::consts::PI;

use crate::common::flight::{FlightSpec, Heading, Noise, fly, run};
use crate::common::r50;
use heliwind_estimator::config::EstimatorConfig;
use heliwind_estimator::filter::ACCEL_BIAS;
use heliwind_estimator::model::idx;
use heliwind_estimator::stage::Stage;
use heliwind_shared::messages::WindEstimate;

const BIAS: [f64; 3] = [0.06, -0.05, 0.0];

/// The shipped accel-bias configuration with a constant-wind random walk (these flights have
/// no turbulence).
fn stage() -> Stage {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/accel-bias.toml");
    let mut config = EstimatorConfig::load(&path).unwrap();
    for k in 0..3 {
        config.filter.process_noise_per_sqrt_s[idx::WIND + k] = 0.05;
    }
    Stage::new(&r50(), &config).unwrap()
}

fn spec(duration_s: f64, heading: Heading, seed: u64) -> FlightSpec {
    let mut s = FlightSpec::hover(r50(), duration_s, [-4.0, 3.0, 0.0], 0.3, seed);
    s.heading = heading;
    s.noise = Noise {
        accel_bias_mps2: BIAS,
        ..Noise::default()
    };
    s
}

fn horizontal_error(e: &WindEstimate, truth: [f64; 3]) -> f64 {
    (e.wind_ned_mps[0] - truth[0]).hypot(e.wind_ned_mps[1] - truth[1])
}

#[test]
fn a_heading_turn_calibrates_the_horizontal_accelerometer_biases() {
    let turn = Heading::Sweep {
        from_rad: 0.3,
        rate_radps: 2.0 * PI / 60.0,
        start_s: 10.0,
        duration_s: 60.0,
    };
    let flight = fly(&spec(100.0, turn, 7));
    let mut stage = stage();
    let out = run(&mut stage, &flight.messages);
    let bias = stage.filter().accel_bias_mps2().unwrap();
    let std = stage.filter().std();
    eprintln!(
        "bias estimate {:.4} {:.4} {:.4} (σ {:.4} {:.4} {:.4}), truth {BIAS:?}",
        bias[0],
        bias[1],
        bias[2],
        std[ACCEL_BIAS],
        std[ACCEL_BIAS + 1],
        std[ACCEL_BIAS + 2]
    );
    for k in 0..2 {
        assert!(
            (bias[k] - BIAS[k]).abs() < 0.015,
            "bias {k}: {} against {}",
            bias[k],
            BIAS[k]
        );
    }
    // After the turn the wind is right and stays so (0.1 m/s ≈ 0.2 kt).
    let worst = out
        .estimates
        .iter()
        .filter(|e| e.t_ns as f64 * 1e-9 >= 75.0)
        .map(|e| horizontal_error(e, [-4.0, 3.0, 0.0]))
        .fold(0.0, f64::max);
    assert!(worst < 0.1, "wind error after the turn {worst} m/s");
}

#[test]
fn a_ten_minute_steady_hover_leaves_the_biases_and_the_wind_in_place() {
    let flight = fly(&spec(600.0, Heading::Constant(0.3), 8));
    let mut stage = stage();
    let out = run(&mut stage, &flight.messages);
    let std = stage.filter().std();
    let bias = stage.filter().accel_bias_mps2().unwrap();
    eprintln!(
        "bias estimate {:.4} {:.4} {:.4} (σ {:.4} {:.4} {:.4})",
        bias[0],
        bias[1],
        bias[2],
        std[ACCEL_BIAS],
        std[ACCEL_BIAS + 1],
        std[ACCEL_BIAS + 2]
    );
    // The estimate moves by less than its stated σ from wherever it is at 30 s (it may sit
    // anywhere within its prior there: without a turn it is not observable).
    let at = |t_s: f64| {
        out.states
            .iter()
            .find(|s| s.t_ns as f64 * 1e-9 >= t_s)
            .map(|s| [s.x[ACCEL_BIAS], s.x[ACCEL_BIAS + 1], s.x[ACCEL_BIAS + 2]])
            .unwrap()
    };
    let (early, late) = (at(30.0), at(599.0));
    eprintln!(
        "bias moved {:.4} {:.4} {:.4} between 30 s and 599 s",
        late[0] - early[0],
        late[1] - early[1],
        late[2] - early[2]
    );
    for k in 0..3 {
        assert!(
            (late[k] - early[k]).abs() < std[ACCEL_BIAS + k],
            "bias {k} drifted {} (σ {})",
            late[k] - early[k],
            std[ACCEL_BIAS + k]
        );
    }
    let worst = out
        .estimates
        .iter()
        .filter(|e| e.t_ns as f64 * 1e-9 >= 30.0)
        .map(|e| horizontal_error(e, [-4.0, 3.0, 0.0]))
        .fold(0.0, f64::max);
    eprintln!("largest horizontal wind error after 30 s: {worst:.3} m/s");
    assert!(worst < 0.3 * 1852.0 / 3600.0, "wind error {worst} m/s");
}
