//! The hot path allocates nothing: after start-up, a filter step (a message into the stage,
//! the estimate and state out) makes no heap allocation. A counting global allocator watches
//! the test's own thread.

// Test helpers may unwrap like the tests they serve (clippy.toml allows it in tests).
#![allow(clippy::unwrap_used)]

#[path = "it/common/mod.rs"]
mod common;

use common::flight::{FlightSpec, feed, fly};
use common::r50;
use heliwind_estimator::config::EstimatorConfig;
use heliwind_estimator::stage::Stage;

#[global_allocator]
static ALLOCATOR: heliwind_testkit::Counting = heliwind_testkit::Counting;

fn allocations_during(f: impl FnOnce()) -> u64 {
    heliwind_testkit::count_allocations(f).1
}

#[test]
fn a_filter_step_allocates_nothing_after_start_up() {
    steps_allocate_nothing(&EstimatorConfig::builtin().unwrap(), &r50());
}

#[test]
fn a_filter_step_with_the_gust_model_allocates_nothing() {
    let mut vehicle = r50();
    vehicle.gust = Some(heliwind_shared::vehicle::Gust::PAPER_TABLE_3);
    steps_allocate_nothing(&EstimatorConfig::builtin().unwrap(), &vehicle);
}

#[test]
fn a_filter_step_of_the_accel_bias_model_allocates_nothing() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/accel-bias.toml");
    steps_allocate_nothing(&EstimatorConfig::load(&path).unwrap(), &r50());
}

#[test]
fn a_filter_step_of_the_gust_tuning_with_a_gust_table_allocates_nothing() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/gust.toml");
    let mut vehicle = r50();
    vehicle.gust = Some(heliwind_shared::vehicle::Gust::PAPER_TABLE_3);
    steps_allocate_nothing(&EstimatorConfig::load(&path).unwrap(), &vehicle);
}

/// Steps of a stage for `vehicle` (the flight itself is the R-50's) with `config`.
fn steps_allocate_nothing(config: &EstimatorConfig, vehicle: &heliwind_shared::vehicle::Vehicle) {
    // A wind from ahead so that every path runs: Pitot fused, INS fused, gates active.
    let messages = fly(&FlightSpec::hover(r50(), 20.0, [-5.0, 1.0, 0.0], 0.0, 31)).messages;
    let (warm, hot) = messages.split_at(messages.len() / 2);
    let mut stage = Stage::new(vehicle, config).unwrap();
    for m in warm {
        feed(&mut stage, m);
    }
    assert!(stage.filter().is_initialised());
    assert_eq!(
        stage.filter().gust_states().is_some(),
        vehicle.gust.is_some()
    );
    let mut estimates = 0u64;
    let mut flags = 0u32;
    let n = allocations_during(|| {
        for m in hot {
            if let Some(e) = feed(&mut stage, m).estimate {
                estimates += 1;
                flags |= e.status;
            }
        }
    });
    assert!(estimates > 1500);
    assert_ne!(flags & heliwind_shared::messages::status::PITOT_FUSED, 0);
    assert_eq!(n, 0, "{n} heap allocations in {estimates} filter steps");
    // The counter does count: a Vec allocates.
    let check = allocations_during(|| drop(std::hint::black_box(vec![1u8; 16])));
    assert_eq!(check, 1);
}
