//! Cost of one UKF predict + update at the wind filter's size (n = 16, M = 13), with a
//! trivial model so the figure is the filter's own overhead: `ukf_engine` (Julier's set, the
//! estimator's default) and `ukf_engine_merwe` (the scaled set).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use heliwind_estimator::ukf::{
    MeasurementModel, ProcessModel, SigmaSet, Ukf, UkfConfig, index_mask, sigma_count,
};
use nalgebra::{SMatrix, SVector};

const N: usize = 16;
const M: usize = 13;

/// A damped random-walk state with a weak nonlinearity, so the points do move.
struct Drift;

impl ProcessModel<N> for Drift {
    type Input = ();
    fn propagate(&self, x: &SVector<f64, N>, _: &(), dt_s: f64) -> SVector<f64, N> {
        x.map(|v| v - dt_s * 0.1 * v.sin())
    }
}

/// The first 13 states, observed directly.
struct FirstRows;

impl MeasurementModel<N, M> for FirstRows {
    type Input = ();
    fn measure(&self, x: &SVector<f64, N>, _: &()) -> SVector<f64, M> {
        x.fixed_rows::<M>(0).into_owned()
    }
}

fn bench(c: &mut Criterion) {
    for (id, set) in [
        ("ukf_engine", SigmaSet::default()),
        (
            "ukf_engine_merwe",
            SigmaSet::MerweScaled {
                alpha: 0.5,
                beta: 2.0,
                kappa: 0.0,
            },
        ),
    ] {
        let config = UkfConfig {
            sigma_set: set,
            state_angles: index_mask([8]).expect("yaw index"),
            measurement_angles: index_mask([8]).expect("yaw row"),
            ..UkfConfig::default()
        };
        let mut ukf = Ukf::<N, { sigma_count(N) }, M>::new(
            &config,
            SVector::zeros(),
            SMatrix::identity() * 0.1,
            SMatrix::identity() * 1e-4,
            SMatrix::identity() * 1e-2,
        )
        .expect("valid filter");
        let z = SVector::<f64, M>::repeat(0.01);
        let active = [true; M];
        c.bench_function(id, |b| {
            b.iter(|| {
                ukf.predict(&Drift, &(), black_box(0.01)).expect("predict");
                black_box(
                    ukf.update(&FirstRows, &(), black_box(&z), &active)
                        .expect("update"),
                )
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
