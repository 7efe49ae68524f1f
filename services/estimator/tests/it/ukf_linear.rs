//! On a linear-Gaussian model the unscented transform is exact, so the UKF must equal a linear
//! Kalman filter: a 2-D constant-velocity target (n = 4) seen through its position (M = 2),
//! with partial measurements. The reference filter below is written independently, on
//! dynamically sized matrices, updating with only the fresh rows.

use approx::assert_relative_eq;
use heliwind_estimator::ukf::{
    MeasurementModel, MeasurementSigmas, ProcessModel, SigmaSet, Ukf, UkfConfig,
};
use nalgebra::{DMatrix, DVector, SMatrix, SVector, Vector2, Vector4};

const DT_S: f64 = 0.1;
const STEPS: usize = 120;

struct ConstantVelocity;

impl ProcessModel<4> for ConstantVelocity {
    type Input = ();
    fn propagate(&self, x: &SVector<f64, 4>, _: &(), dt_s: f64) -> SVector<f64, 4> {
        Vector4::new(x[0] + dt_s * x[2], x[1] + dt_s * x[3], x[2], x[3])
    }
}

struct PositionFix;

impl MeasurementModel<4, 2> for PositionFix {
    type Input = ();
    fn measure(&self, x: &SVector<f64, 4>, _: &()) -> SVector<f64, 2> {
        Vector2::new(x[0], x[1])
    }
}

fn f_matrix() -> DMatrix<f64> {
    let mut f = DMatrix::identity(4, 4);
    f[(0, 2)] = DT_S;
    f[(1, 3)] = DT_S;
    f
}

/// White-acceleration process noise of spectral density `q`.
fn q_matrix(q: f64) -> SMatrix<f64, 4, 4> {
    let (a, b, c) = (DT_S.powi(3) / 3.0, DT_S.powi(2) / 2.0, DT_S);
    SMatrix::<f64, 4, 4>::from_row_slice(&[
        a, 0.0, b, 0.0, //
        0.0, a, 0.0, b, //
        b, 0.0, c, 0.0, //
        0.0, b, 0.0, c,
    ]) * q
}

/// Box–Muller on xorshift64*: deterministic Gaussian noise.
struct Noise(u64);

impl Noise {
    fn gauss(&mut self) -> f64 {
        let mut u = || {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let (u1, u2) = (u(), u());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// Mask cycle: both rows, x only, y only, none.
fn mask(k: usize) -> [bool; 2] {
    [[true, true], [true, false], [false, true], [false, false]][k % 4]
}

/// The linear Kalman filter. `q_in_pz` false is the propagated-points variant of the UKF:
/// the measurement statistics see `F P Fᵀ` (this step's `Q` left out), the state `F P Fᵀ + Q`.
fn kalman_reference(
    q: &SMatrix<f64, 4, 4>,
    r: &SMatrix<f64, 2, 2>,
    zs: &[SVector<f64, 2>],
    q_in_pz: bool,
) -> Vec<(DVector<f64>, DMatrix<f64>, f64)> {
    let f = f_matrix();
    let q = DMatrix::from_column_slice(4, 4, q.as_slice());
    let mut x = DVector::from_row_slice(&[0.0, 0.0, 1.0, 0.5]);
    let mut p = DMatrix::from_diagonal(&DVector::from_row_slice(&[1.0, 1.0, 0.5, 0.5]));
    let mut out = Vec::new();
    for (k, z) in zs.iter().enumerate() {
        x = &f * &x;
        let p_propagated = &f * &p * f.transpose();
        p = &p_propagated + &q;
        let p_meas = if q_in_pz { p.clone() } else { p_propagated };
        let rows: Vec<usize> = (0..2).filter(|&i| mask(k)[i]).collect();
        let mut nis = 0.0;
        if !rows.is_empty() {
            let h = DMatrix::from_fn(rows.len(), 4, |i, j| if j == rows[i] { 1.0 } else { 0.0 });
            let r_a = DMatrix::from_fn(rows.len(), rows.len(), |i, j| r[(rows[i], rows[j])]);
            let nu = DVector::from_fn(rows.len(), |i, _| z[rows[i]]) - &h * &x;
            let s = &h * &p_meas * h.transpose() + r_a;
            let s_inv = s.clone().try_inverse().unwrap();
            let k_gain = &p_meas * h.transpose() * &s_inv;
            nis = (nu.transpose() * &s_inv * &nu)[(0, 0)];
            x += &k_gain * nu;
            p -= &k_gain * s * k_gain.transpose();
        }
        out.push((x.clone(), p.clone(), nis));
    }
    out
}

fn run_ukf(
    set: SigmaSet,
    mode: MeasurementSigmas,
    q: &SMatrix<f64, 4, 4>,
    r: &SMatrix<f64, 2, 2>,
    zs: &[SVector<f64, 2>],
) -> Vec<(SVector<f64, 4>, SMatrix<f64, 4, 4>, f64)> {
    let config = UkfConfig {
        sigma_set: set,
        measurement_sigmas: mode,
        ..UkfConfig::default()
    };
    let x0 = Vector4::new(0.0, 0.0, 1.0, 0.5);
    let p0 = SMatrix::from_diagonal(&Vector4::new(1.0, 1.0, 0.5, 0.5));
    let mut ukf = Ukf::<4, 9, 2>::new(&config, x0, p0, *q, *r).unwrap();
    let mut out = Vec::new();
    for (k, z) in zs.iter().enumerate() {
        ukf.predict(&ConstantVelocity, &(), DT_S).unwrap();
        let nis = ukf.update(&PositionFix, &(), z, &mask(k)).unwrap();
        assert_eq!(nis.dof, mask(k).iter().filter(|m| **m).count());
        out.push((*ukf.x(), *ukf.p(), nis.value));
    }
    out
}

fn measurements(q: &SMatrix<f64, 4, 4>, r: &SMatrix<f64, 2, 2>) -> Vec<SVector<f64, 2>> {
    let mut noise = Noise(0x5eed);
    let q_l = q.cholesky().unwrap().l();
    let mut truth = SVector::<f64, 4>::new(0.3, -0.2, 1.2, 0.4);
    (0..STEPS)
        .map(|_| {
            let w = SVector::<f64, 4>::from_fn(|_, _| noise.gauss());
            truth = ConstantVelocity.propagate(&truth, &(), DT_S) + q_l * w;
            Vector2::new(
                truth[0] + r[(0, 0)].sqrt() * noise.gauss(),
                truth[1] + r[(1, 1)].sqrt() * noise.gauss(),
            )
        })
        .collect()
}

fn assert_matches(
    ukf: &[(SVector<f64, 4>, SMatrix<f64, 4, 4>, f64)],
    kf: &[(DVector<f64>, DMatrix<f64>, f64)],
) {
    for ((x, p, nis), (x_ref, p_ref, nis_ref)) in ukf.iter().zip(kf) {
        assert_relative_eq!(x.as_slice(), x_ref.as_slice(), epsilon = 1e-9);
        assert_relative_eq!(p.as_slice(), p_ref.as_slice(), epsilon = 1e-9);
        assert_relative_eq!(*nis, *nis_ref, epsilon = 1e-9);
    }
    assert_eq!(ukf.len(), STEPS);
}

const SETS: [SigmaSet; 3] = [
    SigmaSet::Julier { kappa: 1.0 },
    SigmaSet::Julier { kappa: 0.0 },
    SigmaSet::MerweScaled {
        alpha: 0.5,
        beta: 2.0,
        kappa: 0.0,
    },
];

#[test]
fn redrawn_ukf_equals_the_linear_kalman_filter() {
    let (q, r) = (
        q_matrix(0.5),
        SMatrix::<f64, 2, 2>::new(0.25, 0.05, 0.05, 0.09),
    );
    let zs = measurements(&q, &r);
    let kf = kalman_reference(&q, &r, &zs, true);
    for set in SETS {
        assert_matches(&run_ukf(set, MeasurementSigmas::Redrawn, &q, &r, &zs), &kf);
    }
}

#[test]
fn propagated_ukf_equals_the_kalman_filter_whose_update_misses_this_steps_q() {
    let (q, r) = (
        q_matrix(0.5),
        SMatrix::<f64, 2, 2>::new(0.25, 0.05, 0.05, 0.09),
    );
    let zs = measurements(&q, &r);
    let variant = kalman_reference(&q, &r, &zs, false);
    for set in SETS {
        assert_matches(
            &run_ukf(set, MeasurementSigmas::Propagated, &q, &r, &zs),
            &variant,
        );
    }
    // The two modes are really different filters when Q ≠ 0 ...
    let standard = kalman_reference(&q, &r, &zs, true);
    let gap = variant
        .iter()
        .zip(&standard)
        .map(|(a, b)| (&a.1 - &b.1).amax())
        .fold(0.0, f64::max);
    assert!(gap > 1e-4, "modes differ by only {gap}");
}

#[test]
fn both_modes_equal_the_kalman_filter_without_process_noise() {
    let (q, r) = (
        q_matrix(0.0),
        SMatrix::<f64, 2, 2>::new(0.25, 0.0, 0.0, 0.09),
    );
    let zs = measurements(&q_matrix(1e-12), &r);
    let kf = kalman_reference(&q, &r, &zs, true);
    for set in SETS {
        for mode in [MeasurementSigmas::Propagated, MeasurementSigmas::Redrawn] {
            assert_matches(&run_ukf(set, mode, &q, &r, &zs), &kf);
        }
    }
}
