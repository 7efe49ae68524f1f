//! The UKF's building blocks: sigma points reproduce the moments they were drawn from, the
//! weights are the documented ones, the guarded Cholesky repairs what rounding breaks and
//! refuses what is broken, errors leave the filter untouched, and the χ² quantiles match scipy.

use approx::assert_relative_eq;
use heliwind_estimator::ukf::{
    MeasurementModel, ProcessModel, SigmaPoints, SigmaSet, Ukf, UkfConfig, UkfError, chi2_quantile,
    chi2_quantiles, guarded_cholesky, sigma_count,
};
use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

/// xorshift64*: a deterministic generator, so a failure reproduces.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }

    fn spd<const N: usize>(&mut self) -> SMatrix<f64, N, N> {
        let a = SMatrix::<f64, N, N>::from_fn(|_, _| self.uniform());
        a * a.transpose() + SMatrix::identity() * 0.1
    }
}

const MERWE: SigmaSet = SigmaSet::MerweScaled {
    alpha: 0.5,
    beta: 2.0,
    kappa: 0.1,
};

fn assert_points_reproduce_moments<const N: usize, const S: usize>(set: SigmaSet, seed: u64) {
    let mut rng = Rng(seed);
    let points = SigmaPoints::<N, S>::new(set).unwrap();
    for _ in 0..20 {
        let x = SVector::<f64, N>::from_fn(|_, _| 10.0 * rng.uniform());
        let p = rng.spd::<N>();
        let chi = points.draw(&x, &p).unwrap();
        let mean = chi * points.wm();
        let mut cov = SMatrix::<f64, N, N>::zeros();
        for (c, &w) in chi.column_iter().zip(points.wc().iter()) {
            cov += (c - x) * (c - x).transpose() * w;
        }
        assert_relative_eq!(mean, x, epsilon = 1e-12, max_relative = 1e-12);
        assert_relative_eq!(cov, p, epsilon = 1e-12, max_relative = 1e-12);
        assert_eq!(chi.column(0), x.column(0), "point 0 is the mean itself");
    }
    assert_relative_eq!(points.wm().sum(), 1.0, epsilon = 1e-14);
}

#[test]
fn sigma_points_reproduce_mean_and_covariance_of_random_spd_matrices() {
    for set in [SigmaSet::default(), SigmaSet::Julier { kappa: 0.0 }, MERWE] {
        assert_points_reproduce_moments::<1, 3>(set, 1);
        assert_points_reproduce_moments::<4, 9>(set, 2);
        assert_points_reproduce_moments::<16, { sigma_count(16) }>(set, 3);
    }
}

#[test]
fn paper_set_has_the_weights_and_spread_of_eqs_30_to_32() {
    let points = SigmaPoints::<16, 33>::new(SigmaSet::default()).unwrap();
    assert_relative_eq!(points.spread(), 17f64.sqrt(), epsilon = 1e-15);
    assert_relative_eq!(points.wm()[0], 1.0 / 17.0, epsilon = 1e-15);
    for i in 1..33 {
        assert_relative_eq!(points.wm()[i], 0.5 / 17.0, epsilon = 1e-15);
    }
    assert_eq!(
        points.wm(),
        points.wc(),
        "Julier's set has one weight vector"
    );
    assert_relative_eq!(points.wm().sum(), 1.0, epsilon = 1e-14);
}

#[test]
fn scaled_set_has_merwe_weights() {
    let (alpha, beta, kappa, n) = (0.5f64, 2.0, 0.1, 3.0f64);
    let points = SigmaPoints::<3, 7>::new(MERWE).unwrap();
    let lambda = alpha * alpha * (n + kappa) - n;
    assert_relative_eq!(points.spread(), (n + lambda).sqrt(), epsilon = 1e-15);
    assert_relative_eq!(points.wm()[0], lambda / (n + lambda), epsilon = 1e-14);
    assert_relative_eq!(
        points.wc()[0],
        lambda / (n + lambda) + 1.0 - alpha * alpha + beta,
        epsilon = 1e-14
    );
    for i in 1..7 {
        assert_relative_eq!(points.wm()[i], 0.5 / (n + lambda), epsilon = 1e-15);
        assert_relative_eq!(points.wc()[i], 0.5 / (n + lambda), epsilon = 1e-15);
    }
    assert_relative_eq!(points.wm().sum(), 1.0, epsilon = 1e-14);
}

#[test]
fn invalid_sigma_parameters_are_rejected() {
    let bad = [
        SigmaSet::Julier { kappa: -3.0 },
        SigmaSet::Julier { kappa: -5.0 },
        SigmaSet::Julier { kappa: f64::NAN },
        SigmaSet::MerweScaled {
            alpha: 0.0,
            beta: 2.0,
            kappa: 0.0,
        },
        SigmaSet::MerweScaled {
            alpha: -0.5,
            beta: 2.0,
            kappa: 0.0,
        },
        SigmaSet::MerweScaled {
            alpha: 0.5,
            beta: f64::INFINITY,
            kappa: 0.0,
        },
        SigmaSet::MerweScaled {
            alpha: 0.5,
            beta: 2.0,
            kappa: -3.0,
        },
        SigmaSet::MerweScaled {
            alpha: f64::NAN,
            beta: 2.0,
            kappa: 0.0,
        },
    ];
    for set in bad {
        assert!(
            matches!(
                SigmaPoints::<3, 7>::new(set),
                Err(UkfError::InvalidParameter(_))
            ),
            "{set:?} must be rejected"
        );
    }
    // Negative κ is allowed while n + κ > 0 (W₀ < 0 is legal).
    assert!(SigmaPoints::<3, 7>::new(SigmaSet::Julier { kappa: -2.0 }).is_ok());
}

#[test]
fn guarded_cholesky_symmetrises_a_slightly_asymmetric_matrix() {
    let p = Rng(7).spd::<6>();
    let mut skewed = p;
    skewed[(0, 3)] += 1e-9;
    skewed[(4, 1)] -= 1e-9;
    let f = guarded_cholesky(&skewed, "P").unwrap();
    assert_eq!(f.jitter, 0.0);
    assert_relative_eq!(
        f.l * f.l.transpose(),
        (skewed + skewed.transpose()) * 0.5,
        epsilon = 1e-12
    );
    assert_eq!(
        f.l.upper_triangle(),
        SMatrix::<f64, 6, 6>::from_diagonal(&f.l.diagonal()),
        "L is lower-triangular"
    );
}

#[test]
fn guarded_cholesky_repairs_a_slightly_indefinite_matrix_with_a_small_jitter() {
    // A rank-deficient product pushed just below semi-definite: the eigenvalue −1e-11 is
    // rounding-level for a covariance whose scale is ~1.
    let mut rng = Rng(11);
    let b = SMatrix::<f64, 6, 5>::from_fn(|_, _| rng.uniform());
    let p = b * b.transpose() - SMatrix::<f64, 6, 6>::identity() * 1e-11;
    assert!(
        p.cholesky().is_none(),
        "the plain factorisation must fail for this test to mean anything"
    );
    let f = guarded_cholesky(&p, "P").unwrap();
    assert!(f.jitter > 0.0 && f.jitter < 1e-6 * p.diagonal().amax());
    assert_relative_eq!(f.l * f.l.transpose(), p, epsilon = 1e-7);
}

#[test]
fn guarded_cholesky_refuses_nan_and_clearly_indefinite_matrices() {
    let mut p = SMatrix::<f64, 3, 3>::identity();
    p[(1, 2)] = f64::NAN;
    assert_eq!(guarded_cholesky(&p, "P"), Err(UkfError::NonFinite("P")));
    p[(1, 2)] = f64::INFINITY;
    assert_eq!(guarded_cholesky(&p, "P"), Err(UkfError::NonFinite("P")));
    let indefinite = SMatrix::<f64, 2, 2>::new(1.0, 0.0, 0.0, -1.0);
    assert_eq!(
        guarded_cholesky(&indefinite, "P"),
        Err(UkfError::NotPositiveDefinite("P"))
    );
}

/// Propagates normally unless the state's first entry exceeds a threshold, then returns NaN.
struct Fragile;

impl ProcessModel<2> for Fragile {
    type Input = f64;
    fn propagate(&self, x: &SVector<f64, 2>, limit: &f64, dt_s: f64) -> SVector<f64, 2> {
        if x[0] > *limit {
            SVector::repeat(f64::NAN)
        } else {
            Vector2::new(x[0] + dt_s * x[1], x[1])
        }
    }
}

struct Position;

impl MeasurementModel<2, 2> for Position {
    type Input = bool;
    fn measure(&self, x: &SVector<f64, 2>, broken: &bool) -> SVector<f64, 2> {
        if *broken {
            Vector2::new(f64::NAN, 0.0)
        } else {
            Vector2::new(x[0], x[1])
        }
    }
}

fn small_filter() -> Ukf<2, 5, 2> {
    Ukf::new(
        &UkfConfig::default(),
        Vector2::new(0.0, 1.0),
        SMatrix::identity() * 0.01,
        SMatrix::identity() * 1e-4,
        SMatrix::identity() * 0.1,
    )
    .unwrap()
}

#[test]
fn a_failed_step_leaves_the_filter_as_it_was() {
    let mut ukf = small_filter();
    ukf.predict(&Fragile, &10.0, 0.1).unwrap();
    let before = ukf.clone();
    assert_eq!(
        ukf.predict(&Fragile, &0.05, 0.1),
        Err(UkfError::NonFinite("process model output"))
    );
    assert_eq!(ukf, before);
    assert_eq!(
        ukf.predict(&Fragile, &10.0, f64::NAN),
        Err(UkfError::NonFinite("time step dt"))
    );
    assert_eq!(ukf, before);

    let z = Vector2::new(0.1, f64::NAN);
    assert_eq!(
        ukf.update(&Position, &false, &z, &[true, true]),
        Err(UkfError::NonFinite("measurement Z"))
    );
    assert_eq!(ukf, before);
    assert_eq!(
        ukf.update(&Position, &true, &Vector2::new(0.1, 1.0), &[true, true]),
        Err(UkfError::NonFinite("measurement model output"))
    );
    assert_eq!(ukf, before);

    let mut bad_p = *ukf.p();
    bad_p[(0, 1)] = f64::NAN;
    assert!(ukf.reset(*ukf.x(), bad_p).is_err());
    assert!(ukf.set_q(bad_p).is_err());
    assert_eq!(ukf, before);

    // A NaN on a row that is not fresh is ignored, as a stale sensor value must be.
    let nis = ukf.update(&Position, &false, &z, &[true, false]).unwrap();
    assert_eq!(nis.dof, 1);
    assert!(ukf.x().iter().chain(ukf.p().iter()).all(|v| v.is_finite()));
}

#[test]
fn a_slightly_indefinite_covariance_is_repaired_and_counted() {
    let mut ukf = small_filter();
    let p = SMatrix::<f64, 2, 2>::new(1.0, 1.0, 1.0, 1.0 - 1e-13);
    ukf.reset(Vector2::new(0.0, 1.0), p).unwrap();
    assert_eq!(ukf.repairs(), 0);
    ukf.predict(&Fragile, &10.0, 0.1).unwrap();
    assert_eq!(ukf.repairs(), 1);
    assert!(
        ukf.reset(SVector::zeros(), Matrix2::new(1.0, 0.0, 0.0, -1.0))
            .is_err()
    );
    assert!(
        Ukf::<2, 5, 2>::new(
            &UkfConfig::default(),
            SVector::zeros(),
            Matrix2::new(1.0, 0.0, 0.0, -1.0),
            SMatrix::zeros(),
            SMatrix::identity()
        )
        .is_err()
    );
}

#[test]
fn an_innovation_from_before_a_change_is_refused() {
    let mut ukf = small_filter();
    ukf.predict(&Fragile, &10.0, 0.1).unwrap();
    let z = Vector2::new(0.1, 1.0);
    let innovation = ukf.innovation(&Position, &false, &z).unwrap();
    ukf.predict(&Fragile, &10.0, 0.1).unwrap();
    assert_eq!(
        ukf.update_with(&innovation, &[true, true]),
        Err(UkfError::StaleInnovation)
    );
    let fresh = ukf.innovation(&Position, &false, &z).unwrap();
    assert!(ukf.update_with(&fresh, &[true, true]).is_ok());
    assert_eq!(
        ukf.update_with(&fresh, &[true, true]),
        Err(UkfError::StaleInnovation)
    );
}

#[test]
fn an_update_with_no_fresh_row_changes_nothing() {
    let mut ukf = small_filter();
    ukf.predict(&Fragile, &10.0, 0.1).unwrap();
    let before = ukf.clone();
    let nis = ukf
        .update(&Position, &false, &Vector2::new(5.0, 5.0), &[false, false])
        .unwrap();
    assert_eq!((nis.value, nis.dof), (0.0, 0));
    assert_eq!(ukf, before);
}

#[test]
fn group_nis_is_the_nis_of_the_group_sub_block() {
    let mut ukf = small_filter();
    ukf.predict(&Fragile, &10.0, 0.1).unwrap();
    let inn = ukf
        .innovation(&Position, &false, &Vector2::new(0.3, 0.5))
        .unwrap();
    let nu = inn.residual;
    let pz = inn.p_z;
    assert_relative_eq!(
        inn.group_nis([1]).unwrap().value,
        nu[1] * nu[1] / pz[(1, 1)],
        epsilon = 1e-12
    );
    let full = nu.dot(&(pz.try_inverse().unwrap() * nu));
    let both = inn.group_nis(0..2).unwrap();
    assert_relative_eq!(both.value, full, epsilon = 1e-12);
    assert_eq!(both.dof, 2);
    assert!(inn.group_nis([2]).is_err(), "row 2 is out of range");
    // The NIS that the update reports is the same number.
    assert_relative_eq!(
        ukf.update_with(&inn, &[true, true]).unwrap().value,
        full,
        epsilon = 1e-12
    );
}

#[test]
fn chi2_quantiles_match_scipy() {
    let text = include_str!("../data/ukf_chi2_quantiles.txt");
    let mut checked = 0;
    for line in text.lines().filter(|l| l.starts_with("chi2 ")) {
        let f: Vec<&str> = line.split_whitespace().collect();
        let (p, dof, expected): (f64, usize, f64) = (
            f[1].parse().unwrap(),
            f[2].parse().unwrap(),
            f[3].parse().unwrap(),
        );
        assert_relative_eq!(
            chi2_quantile(dof, p).unwrap(),
            expected,
            max_relative = 1e-6
        );
        checked += 1;
    }
    assert_eq!(checked, 4 * 13);
    let table = chi2_quantiles::<13>(0.9999).unwrap();
    assert_relative_eq!(table[2], 21.107_513_466_160_444, max_relative = 1e-6);
    assert!(chi2_quantile(0, 0.99).is_err());
    assert!(chi2_quantile(3, 1.0).is_err());
    assert!(chi2_quantile(3, f64::NAN).is_err());
}
