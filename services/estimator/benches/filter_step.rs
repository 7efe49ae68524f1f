//! Cost of the quasi-nonlinear model and of one filter step: the process function F alone
//! (`process_function`), one RK4 step of Φ (`rk4_step`), and one full filter step of the paper
//! configuration (`filter_step`: n = 16, predict with 33 sigma points, update with all 13
//! measurement rows, every gate on). The estimator-v2 configurations the same way:
//! `filter_step_accel_bias` (`configs/accel-bias.toml`, n = 19) and
//! `filter_step_gust_accel_bias` (`configs/gust.toml` with the paper's `[gust]` table, n = 23).
//! Each measured step starts from the same filter state, so every iteration does the same work.

use std::hint::black_box;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use heliwind_estimator::config::EstimatorConfig;
use heliwind_estimator::config::FilterConfig;
use heliwind_estimator::filter::{AnyFilter, ImuSample, InsSample, StepInputs};
use heliwind_estimator::model::{Control, MassForm, Model, idx};
use heliwind_shared::vehicle::Vehicle;
use nalgebra::Vector3;

fn benches(c: &mut Criterion) {
    let vehicle = Vehicle::default_r50().expect("default vehicle");
    let model = Model::new(&vehicle, MassForm::Physical).expect("model");
    let mut x = model.trim_state();
    x[0] = 0.5;
    x[4] = 0.05;
    x[idx::PSI] = 1.0;
    x[idx::WIND] = -4.0;
    x[idx::WIND + 1] = 2.0;
    let u = Control::new(0.01, -0.02, 0.03, 0.05);

    c.bench_function("process_function", |b| {
        b.iter(|| model.derivative(black_box(&x), black_box(&u)))
    });
    c.bench_function("rk4_step", |b| {
        b.iter(|| model.step(black_box(&x), black_box(&u), black_box(0.005)))
    });

    let shipped = EstimatorConfig::builtin().expect("config").filter;
    let configs = |name: &str| -> FilterConfig {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("configs")
            .join(name);
        EstimatorConfig::load(&path).expect("config").filter
    };
    let mut gust_vehicle = vehicle.clone();
    gust_vehicle.gust = Some(heliwind_shared::vehicle::Gust::PAPER_TABLE_3);
    for (id, vehicle, config, states) in [
        ("filter_step", &vehicle, shipped, 16),
        (
            "filter_step_accel_bias",
            &vehicle,
            configs("accel-bias.toml"),
            19,
        ),
        (
            "filter_step_gust_accel_bias",
            &gust_vehicle,
            configs("gust.toml"),
            23,
        ),
    ] {
        let filter = settled(vehicle, config, &u);
        assert_eq!(filter.states(), states, "{id}");
        let inputs = inputs(&u);
        c.bench_function(id, |b| {
            b.iter_batched_ref(
                || filter.clone(),
                |f| f.step(black_box(0.005), black_box(&inputs)),
                BatchSize::SmallInput,
            )
        });
    }
}

/// The measured step's inputs: every measurement present.
fn inputs(u: &Control) -> StepInputs {
    StepInputs {
        imu: ImuSample {
            gyro_radps: Vector3::new(0.0, 0.01, 0.0),
            accel_mps2: Vector3::new(0.0, 0.0, -9.81),
        },
        ins: Some(InsSample {
            euler_rad: Vector3::new(0.0, 0.0, 1.0),
            vel_ned_mps: Vector3::new(0.1, 0.0, 0.0),
        }),
        pitot_mps: Some(0.2),
        controls_predict: *u,
        controls_observe: *u,
    }
}

/// A filter of `config` for `vehicle` after one second of steps, so that the measured one
/// starts from a settled covariance; the step it will take fuses all 13 rows.
fn settled(vehicle: &Vehicle, mut config: FilterConfig, u: &Control) -> AnyFilter {
    // Fuse the Pitot at any airspeed so that the update has all 13 rows, and gate every group
    // from the first step.
    config.pitot_min_airspeed_mps = 0.0;
    config.pitot_hysteresis_mps = 0.0;
    config.pitot_floor_mps = 0.0;
    config.ungated_after_start_s = 0.0;
    let mut filter = AnyFilter::new(vehicle, &config).expect("filter");
    let inputs = inputs(u);
    let ins = inputs.ins.expect("INS");
    filter.initialise(&inputs.imu, &ins);
    for _ in 0..200 {
        filter.step(0.005, &inputs);
    }
    let report = filter.clone().step(0.005, &inputs);
    assert_eq!(report.nis_dof, 13, "the benchmarked step fuses every row");
    assert!(!report.reinitialised && report.rejected.iter().all(|r| !r));
    filter
}

criterion_group!(model_benches, benches);
criterion_main!(model_benches);
