//! Cost of the quasi-nonlinear model and of one filter step: the process function F alone,
//! one RK4 step of Φ, and one full filter step (predict with 33 sigma points + update with
//! all 13 measurement rows, gates on).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use heliwind_estimator::config::EstimatorConfig;
use heliwind_estimator::filter::{ImuSample, InsSample, StepInputs, WindFilter};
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

    c.bench_function("process function F", |b| {
        b.iter(|| model.derivative(black_box(&x), black_box(&u)))
    });
    c.bench_function("RK4 step (dt 5 ms)", |b| {
        b.iter(|| model.step(black_box(&x), black_box(&u), black_box(0.005)))
    });

    let mut config = EstimatorConfig::builtin().expect("config").filter;
    // Fuse the Pitot at any airspeed so that the update has all 13 rows.
    config.pitot_min_airspeed_mps = 0.0;
    config.pitot_hysteresis_mps = 0.0;
    let mut filter = WindFilter::new(&vehicle, &config).expect("filter");
    let imu = ImuSample {
        gyro_radps: Vector3::new(0.0, 0.01, 0.0),
        accel_mps2: Vector3::new(0.0, 0.0, -9.81),
    };
    let ins = InsSample {
        euler_rad: Vector3::new(0.0, 0.0, 1.0),
        vel_ned_mps: Vector3::new(0.1, 0.0, 0.0),
    };
    filter.initialise(&imu, &ins);
    let inputs = StepInputs {
        imu,
        ins: Some(ins),
        pitot_mps: Some(0.2),
        controls_predict: u,
        controls_observe: u,
    };
    let report = filter.step(0.005, &inputs);
    assert_eq!(report.nis_dof, 13, "the benchmarked step fuses every row");
    c.bench_function("filter step (predict + 13-row update)", |b| {
        b.iter(|| filter.step(black_box(0.005), black_box(&inputs)))
    });
}

criterion_group!(model_benches, benches);
criterion_main!(model_benches);
