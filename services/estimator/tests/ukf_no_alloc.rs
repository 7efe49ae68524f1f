//! The per-sample path must not touch the heap: 100 predict + gate + update steps at the wind
//! filter's size (n = 16, M = 13, yaw wrapped), for both sigma sets and both modes, under a
//! counting global allocator (its own test binary, since the allocator is per binary).

// Tests may unwrap (clippy.toml); these helpers are test code too.
#![allow(clippy::unwrap_used)]

use heliwind_estimator::ukf::{
    MeasurementModel, MeasurementSigmas, ProcessModel, SigmaSet, Ukf, UkfConfig, index_mask,
    sigma_count,
};
use nalgebra::{SMatrix, SVector};

#[global_allocator]
static ALLOCATOR: heliwind_testkit::Counting = heliwind_testkit::Counting;

fn allocations_during(f: impl FnOnce()) -> u64 {
    heliwind_testkit::count_allocations(f).1
}

const N: usize = 16;
const M: usize = 13;
const YAW: usize = 8;

/// A weakly nonlinear stand-in for the helicopter model: every state relaxes, yaw turns.
struct Relax;

impl ProcessModel<N> for Relax {
    type Input = [f64; 4];
    fn propagate(&self, x: &SVector<f64, N>, u: &[f64; 4], dt_s: f64) -> SVector<f64, N> {
        let mut next = x.map(|v| v - dt_s * (0.5 * v + 0.1 * v.sin()));
        next[YAW] = x[YAW] + dt_s * (x[5] + u[0]);
        next
    }
}

/// The first 13 states, observed directly, with a product term so `H` is nonlinear.
struct Sensors;

impl MeasurementModel<N, M> for Sensors {
    type Input = ();
    fn measure(&self, x: &SVector<f64, N>, _: &()) -> SVector<f64, M> {
        let mut z: SVector<f64, M> = x.fixed_rows::<M>(0).into_owned();
        z[3] += x[0] * x[13];
        z
    }
}

fn filter(set: SigmaSet, mode: MeasurementSigmas) -> Ukf<N, { sigma_count(N) }, M> {
    let config = UkfConfig {
        sigma_set: set,
        measurement_sigmas: mode,
        state_angles: index_mask([YAW]).unwrap(),
        measurement_angles: index_mask([YAW]).unwrap(),
    };
    let mut x0 = SVector::<f64, N>::repeat(0.1);
    x0[YAW] = 3.1;
    Ukf::new(
        &config,
        x0,
        SMatrix::identity() * 0.05,
        SMatrix::identity() * 1e-4,
        SMatrix::identity() * 1e-2,
    )
    .unwrap()
}

#[test]
fn predict_and_update_allocate_nothing_at_the_wind_filter_size() {
    // The counter must see an allocation when there is one, or a zero below proves nothing.
    assert_eq!(
        allocations_during(|| drop(std::hint::black_box(vec![1u8; 64]))),
        1
    );

    let sets = [
        SigmaSet::default(),
        SigmaSet::MerweScaled {
            alpha: 0.5,
            beta: 2.0,
            kappa: 0.0,
        },
    ];
    for set in sets {
        for mode in [MeasurementSigmas::Propagated, MeasurementSigmas::Redrawn] {
            let mut ukf = filter(set, mode);
            let gate = 30.0;
            let mut steps = 0;
            let count = allocations_during(|| {
                for k in 0..100 {
                    let u = [0.2, 0.0, 0.0, 0.0];
                    ukf.predict(&Relax, &u, 0.01).unwrap();
                    let mut z = SVector::<f64, M>::repeat(0.05 * (k as f64 * 0.1).sin());
                    z[YAW] = -3.1;
                    let mut active = [true; M];
                    if k % 3 != 0 {
                        // Attitude and velocity only with a (slower) INS sample.
                        for row in [6, 7, 8, 10, 11, 12] {
                            active[row] = false;
                        }
                        z[10] = f64::NAN;
                    }
                    let innovation = ukf.innovation(&Sensors, &(), &z).unwrap();
                    if innovation.group_nis(9..10).unwrap().value > gate {
                        active[9] = false;
                    }
                    ukf.update_with(&innovation, &active).unwrap();
                    if k % 10 == 0 {
                        ukf.update(&Sensors, &(), &z, &[false; M]).unwrap();
                    }
                    steps += 1;
                }
            });
            assert_eq!(steps, 100);
            assert_eq!(
                count, 0,
                "{set:?} {mode:?} allocated {count} times in 100 steps"
            );
            assert!(ukf.x().iter().all(|v| v.is_finite()));
        }
    }
}
