use heliwind_shared::frames::dcm_ned_to_body;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::{MS, S, statistics, wind_at};

const SIGMA_BODY: [f64; 3] = [1.0, 0.7, 0.5];
const SUSTAINED: [f64; 3] = [-6.0, 3.0, 0.0];
const RATE_HZ: u64 = 400;

fn transpose_times(c: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|j| (0..3).map(|k| c[k][j] * v[k]).sum())
}

/// Feeds 3 minutes of white Gaussian turbulence with σ `SIGMA_BODY` in body
/// axes, on top of `SUSTAINED`, at the attitude `attitude(t_s)`; at every
/// 20 s after the first window checks body and wind-axis σ within 2 %.
fn check_known_turbulence(attitude: impl Fn(f64) -> [f64; 3]) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let unit = Normal::new(0.0, 1.0).expect("unit normal");
    let mut stats = statistics(&[60.0], 400.0);
    let dt_ns = S / RATE_HZ;
    // Per-sample wind-axis covariance C^T diag(σ²) C in NED, for the expected σ.
    let mut expected_ned_cov: Vec<(u64, [[f64; 3]; 3])> = Vec::new();
    let mut checks = 0;
    for i in 0..180 * RATE_HZ {
        let t_ns = i * dt_ns;
        let euler = attitude(t_ns as f64 * 1e-9);
        let c = dcm_ned_to_body(euler);
        let body = [0, 1, 2].map(|k| SIGMA_BODY[k] * unit.sample(&mut rng));
        let gust = transpose_times(&c, &body);
        let w = [0, 1, 2].map(|k| SUSTAINED[k] + gust[k]);
        stats.observe(&wind_at(t_ns, w, euler));
        let mut cov = [[0.0; 3]; 3];
        for (a, row) in cov.iter_mut().enumerate() {
            for (b, e) in row.iter_mut().enumerate() {
                *e = (0..3)
                    .map(|k| c[k][a] * SIGMA_BODY[k].powi(2) * c[k][b])
                    .sum();
            }
        }
        expected_ned_cov.push((t_ns, cov));

        if t_ns >= 60 * S && t_ns.is_multiple_of(20 * S) {
            checks += 1;
            let s = stats.summary(0);
            for (k, (got, want)) in s.turbulence_std_body_mps.iter().zip(SIGMA_BODY).enumerate() {
                let rel = got / want - 1.0;
                assert!(rel.abs() < 0.02, "t {t_ns}: body axis {k}: {s:?}");
            }
            // Expected wind-axis σ: the window average of the per-sample covariances.
            let inside: Vec<_> = expected_ned_cov
                .iter()
                .filter(|(t, _)| *t + 60 * S > t_ns)
                .collect();
            let along =
                [SUSTAINED[0], SUSTAINED[1], 0.0].map(|x| x / SUSTAINED[0].hypot(SUSTAINED[1]));
            let axes = [along, [-along[1], along[0], 0.0], [0.0, 0.0, 1.0]];
            for (k, u) in axes.iter().enumerate() {
                let var: f64 = inside
                    .iter()
                    .map(|(_, m)| {
                        (0..3)
                            .map(|a| (0..3).map(|b| u[a] * m[a][b] * u[b]).sum::<f64>())
                            .sum::<f64>()
                    })
                    .sum::<f64>()
                    / inside.len() as f64;
                let rel = s.turbulence_std_wind_mps[k] / var.sqrt() - 1.0;
                assert!(
                    rel.abs() < 0.02,
                    "t {t_ns}: wind axis {k}: {} vs {}",
                    s.turbulence_std_wind_mps[k],
                    var.sqrt()
                );
            }
            assert!((s.sustained_ned_mps[0] - SUSTAINED[0]).abs() < 0.05);
            assert!((s.sustained_ned_mps[1] - SUSTAINED[1]).abs() < 0.05);
        }
    }
    assert_eq!(checks, 6);
}

#[test]
fn gaussian_body_turbulence_at_a_fixed_attitude_has_its_sigma_in_both_axis_sets() {
    check_known_turbulence(|_| [0.15, -0.08, 1.1]);
}

#[test]
fn gaussian_body_turbulence_under_a_turning_and_rocking_attitude_has_its_sigma() {
    // Yaw turns 2 rad a minute, roll and pitch rock by 0.2 rad: each sample's
    // own attitude matters, and W0 ≠ 0 makes the exact δW = W − W0(now) matter.
    check_known_turbulence(|t| {
        let tau = std::f64::consts::TAU;
        [
            0.2 * (tau * t / 17.0).sin(),
            0.2 * (tau * t / 23.0).cos(),
            (2.0 * t / 60.0 + 3.0).rem_euclid(tau) - std::f64::consts::PI,
        ]
    });
}

#[test]
fn vertical_sigma_sets_the_mil_f_8785c_intensity_class() {
    for (sigma_w, class) in [(0.2, 0), (0.77, 1), (1.54, 2), (2.31, 3)] {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let unit = Normal::new(0.0, 1.0).unwrap();
        let mut stats = statistics(&[60.0], 400.0);
        for i in 0..70 * 200u64 {
            let w = [-3.0, 0.0, sigma_w * unit.sample(&mut rng)];
            stats.observe(&wind_at(i * 5 * MS, w, [0.0; 3]));
        }
        let s = stats.summary(0);
        assert!((s.turbulence_std_wind_mps[2] / sigma_w - 1.0).abs() < 0.03);
        assert_eq!(s.intensity, class, "σ_w {sigma_w}: {s:?}");
    }
}
