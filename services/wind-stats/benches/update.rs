//! Cost of one estimate through the stage, and of one round of reports, with
//! the default four windows full (600 s of 200 Hz history).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use heliwind_shared::messages::{WindEstimate, status};
use heliwind_wind_stats::{WindStatsConfig, WindStatsStage};

const PERIOD_NS: u64 = 5_000_000;

fn estimate(i: u64) -> WindEstimate {
    let t = i as f64 * 5e-3;
    WindEstimate {
        t_ns: i * PERIOD_NS,
        wind_ned_mps: [
            3.0 + (t * 7.1).sin(),
            -2.0 + (t * 3.3).cos(),
            0.3 * (t * 11.0).sin(),
        ],
        euler_rad: [0.05 * (t * 0.7).sin(), -0.04, (t * 0.01).sin()],
        status: status::CONVERGED,
        ..WindEstimate::default()
    }
}

fn bench(c: &mut Criterion) {
    // Reports at most every 10 s so that the update benchmark measures updates.
    let config =
        WindStatsConfig::from_toml_str("report_rate_hz = 0.1\n", "bench").unwrap_or_default();
    let mut stage = WindStatsStage::new(&config);
    let mut i = 0;
    while i < 610 * 200 {
        stage.push(&estimate(i));
        i += 1;
    }
    c.bench_function("push one estimate (4 windows full)", |b| {
        b.iter(|| {
            i += 1;
            black_box(stage.push(black_box(&estimate(i))).is_some())
        })
    });
    c.bench_function("one round of reports (4 windows)", |b| {
        b.iter(|| black_box(stage.report_now()[0].speed_mps))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
