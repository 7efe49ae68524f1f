//! Cost of the per-sample step: the shipped config (three rotor notches, six
//! channels), and with rotor retuning on every sample.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use heliwind_notch_filter::{NotchConfig, NotchFilter};
use heliwind_shared::vehicle::Vehicle;

fn shipped() -> NotchFilter {
    let config = NotchConfig::shipped_default().expect("shipped config");
    let vehicle = Vehicle::default_r50().expect("default vehicle");
    NotchFilter::new(&config, vehicle.rotor.as_ref()).expect("filter")
}

fn bench_process(c: &mut Criterion) {
    let mut filter = shipped();
    let mut n = 0u64;
    c.bench_function("process one 6-channel sample (shipped config)", |b| {
        b.iter(|| {
            n += 1;
            let v = (n as f64 * 0.37).sin();
            black_box(filter.process(n * 5_000_000, black_box([v, -v, v, 0.1, 0.2, -9.81 + v])))
        });
    });

    let mut filter = shipped();
    let mut n = 0u64;
    c.bench_function("process one sample while retuning to the rotor", |b| {
        b.iter(|| {
            n += 1;
            // Alternating targets keep the follower slewing on every sample.
            filter.set_rotor_rpm(if n.is_multiple_of(2) { 800.0 } else { 900.0 });
            black_box(filter.process(n * 5_000_000, black_box([0.0, 0.0, 0.0, 0.0, 0.0, -9.81])))
        });
    });
}

criterion_group!(benches, bench_process);
criterion_main!(benches);
