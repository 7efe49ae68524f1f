//! The report's cost on a six-minute log (estimate at 200 Hz, truth at 50 Hz) and the survey's
//! on a minute of 200 Hz IMU: the analysis must stay at a few seconds for a real flight.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use heliwind_report::{ReferenceChoice, analyse, survey};

#[allow(dead_code)]
#[path = "../tests/it/common.rs"]
mod common;

fn six_minute_report(c: &mut Criterion) {
    let truth = common::turbulent_wind(
        360.0,
        1,
        common::wind_from(10.0, 120.0),
        [0.8, 0.8, 0.4],
        1.0,
    );
    let est = common::first_order_lag(&truth, 2.0);
    let capture = common::capture(&est, Some(&truth), 0.5);
    let mut group = c.benchmark_group("report");
    group.sample_size(10);
    group.bench_function("analyse_6_min_log", |b| {
        b.iter(|| analyse(black_box(&capture), ReferenceChoice::Auto))
    });
    group.finish();
}

fn one_minute_survey(c: &mut Criterion) {
    let imu = common::vibrating_imu(60.0, 2, 850.0 / 60.0, true);
    let mut group = c.benchmark_group("vibe");
    group.sample_size(10);
    group.bench_function("survey_1_min_imu", |b| {
        b.iter(|| survey(black_box(&imu), &write_notch))
    });
    group.finish();
}

criterion_group!(benches, six_minute_report, one_minute_survey);
criterion_main!(benches);

/// The notch filter's own writer, as `heliwind vibe` passes it.
fn write_notch(rate_hz: f64, notches: &[(f64, f64)]) -> Result<String, String> {
    heliwind_notch_filter::NotchConfig::recommended_toml(rate_hz, notches)
        .map_err(|e| e.to_string())
}
