//! Cost of simulating: one minute of the paper's flight in memory, and the Dryden grid alone.
#![allow(clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use heliwind_shared::vehicle::Vehicle;
use heliwind_sim::dryden::{DrydenParams, SpatialDryden};
use heliwind_sim::rng::{self, Stream};
use heliwind_sim::{Scenario, simulate};

fn one_minute_of_paper_closed(c: &mut Criterion) {
    let scenario = Scenario::by_name("paper-closed").unwrap();
    let vehicle = Vehicle::default_r50().unwrap();
    c.bench_function("simulate paper-closed 60 s", |b| {
        b.iter(|| {
            let mut n = 0u64;
            simulate(&scenario, &vehicle, 1, 60.0, &mut |_| n += 1).map(|_| n)
        })
    });
}

fn dryden_grid(c: &mut Criterion) {
    let params = DrydenParams::mil_f_8785c_low_altitude(4.5, 5.5);
    let mut rng = rng::stream(1, Stream::Turbulence);
    let mut generator = SpatialDryden::new(params, 0.045, &mut rng).unwrap();
    c.bench_function("dryden grid 10k points", |b| {
        b.iter(|| {
            let mut s = 0.0;
            for _ in 0..10_000 {
                s += generator.step(&mut rng)[2];
            }
            s
        })
    });
}

criterion_group!(benches, one_minute_of_paper_closed, dryden_grid);
criterion_main!(benches);
