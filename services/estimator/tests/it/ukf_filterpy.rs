//! Against an independent implementation: a damped pendulum with a sensor bias, run through
//! filterpy 1.4.5's `UnscentedKalmanFilter` by `tests/data/make_ukf_reference.py`, must give
//! the same `X̂` and `P` after every predict and update (to 1e-9), with both sigma-point sets,
//! both measurement-sigma modes, partial measurements, and a pendulum that spins through ±π
//! with its angle treated as an angle.

use heliwind_estimator::ukf::{
    MeasurementModel, MeasurementSigmas, ProcessModel, SigmaSet, Ukf, UkfConfig, wrap_angle,
};
use nalgebra::{SMatrix, SVector, Vector2, Vector3};

/// `x = [θ rad, ω rad/s, b rad]`: θ̇ = ω, ω̇ = −(g/L) sin θ − c ω, ḃ = 0; one RK4 step.
struct Pendulum {
    g_mps2: f64,
    length_m: f64,
    damping_per_s: f64,
}

impl Pendulum {
    fn deriv(&self, s: &SVector<f64, 3>) -> SVector<f64, 3> {
        Vector3::new(
            s[1],
            -(self.g_mps2 / self.length_m) * s[0].sin() - self.damping_per_s * s[1],
            0.0,
        )
    }
}

impl ProcessModel<3> for Pendulum {
    type Input = ();
    fn propagate(&self, s: &SVector<f64, 3>, _: &(), dt: f64) -> SVector<f64, 3> {
        let k1 = self.deriv(s);
        let k2 = self.deriv(&(s + k1 * (0.5 * dt)));
        let k3 = self.deriv(&(s + k2 * (0.5 * dt)));
        let k4 = self.deriv(&(s + k3 * dt));
        s + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)
    }
}

/// `z = [θ + b, ω]`: a biased angle sensor and a rate gyro.
struct BiasedAngle;

impl MeasurementModel<3, 2> for BiasedAngle {
    type Input = ();
    fn measure(&self, s: &SVector<f64, 3>, _: &()) -> SVector<f64, 2> {
        Vector2::new(s[0] + s[2], s[1])
    }
}

/// One reference file, parsed.
struct Reference {
    config: UkfConfig<3, 2>,
    model: Pendulum,
    dt_s: f64,
    x0: SVector<f64, 3>,
    p0: SMatrix<f64, 3, 3>,
    q: SMatrix<f64, 3, 3>,
    r: SMatrix<f64, 2, 2>,
    steps: Vec<Vec<f64>>,
}

fn parse(text: &str) -> Reference {
    let mut config = UkfConfig::<3, 2>::default();
    let (mut model, mut dt_s) = (None, 0.0);
    let (mut x0, mut p0, mut q, mut r) = (vec![], vec![], vec![], vec![]);
    let mut steps = vec![];
    for line in text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
    {
        let mut words = line.split_whitespace();
        let tag = words.next().unwrap();
        let rest: Vec<&str> = words.collect();
        let nums = || {
            rest.iter()
                .map(|w| w.parse::<f64>().unwrap())
                .collect::<Vec<_>>()
        };
        match tag {
            "sigma" => {
                let v: Vec<f64> = rest[1..].iter().map(|w| w.parse().unwrap()).collect();
                config.sigma_set = match rest[0] {
                    "julier" => SigmaSet::Julier { kappa: v[0] },
                    "merwe" => SigmaSet::MerweScaled {
                        alpha: v[0],
                        beta: v[1],
                        kappa: v[2],
                    },
                    other => panic!("unknown sigma set {other}"),
                };
            }
            "mode" => {
                config.measurement_sigmas = match rest[0] {
                    "propagated" => MeasurementSigmas::Propagated,
                    "redrawn" => MeasurementSigmas::Redrawn,
                    other => panic!("unknown mode {other}"),
                }
            }
            "angles" => {
                let on = rest[0] == "1";
                config.state_angles = [on, false, false];
                config.measurement_angles = [on, false];
            }
            "pendulum" => {
                let v = nums();
                model = Some(Pendulum {
                    g_mps2: v[0],
                    length_m: v[1],
                    damping_per_s: v[2],
                });
                dt_s = v[3];
            }
            "x0" => x0 = nums(),
            "p0" => p0 = nums(),
            "q" => q = nums(),
            "r" => r = nums(),
            "step" => steps.push(nums()),
            other => panic!("unknown record {other}"),
        }
    }
    Reference {
        config,
        model: model.unwrap(),
        dt_s,
        x0: SVector::from_row_slice(&x0),
        p0: SMatrix::from_row_slice(&p0),
        q: SMatrix::from_row_slice(&q),
        r: SMatrix::from_row_slice(&r),
        steps,
    }
}

fn assert_close(what: &str, k: usize, got: &[f64], expected: &[f64], angle0: bool) {
    assert_eq!(got.len(), expected.len());
    for (i, (g, e)) in got.iter().zip(expected).enumerate() {
        let d = if angle0 && i == 0 {
            wrap_angle(g - e)
        } else {
            g - e
        };
        assert!(
            d.abs() <= 1e-9 * e.abs().max(1.0),
            "step {k} {what}[{i}]: {g} vs filterpy {e}"
        );
    }
}

fn check(text: &str) {
    let reference = parse(text);
    let angles = reference.config.state_angles[0];
    let mut ukf = Ukf::<3, 7, 2>::new(
        &reference.config,
        reference.x0,
        reference.p0,
        reference.q,
        reference.r,
    )
    .unwrap();
    for s in &reference.steps {
        // step K M0 M1 Z0 Z1 XPRIOR(3) PPRIOR(9) XPOST(3) PPOST(9) NIS DOF
        let k = s[0] as usize;
        let mask = [s[1] == 1.0, s[2] == 1.0];
        let z = Vector2::new(s[3], s[4]);
        ukf.predict(&reference.model, &(), reference.dt_s).unwrap();
        assert_close("x prior", k, ukf.x().as_slice(), &s[5..8], angles);
        assert_close(
            "P prior",
            k,
            ukf.p().transpose().as_slice(),
            &s[8..17],
            false,
        );
        let nis = ukf.update(&BiasedAngle, &(), &z, &mask).unwrap();
        assert_close("x post", k, ukf.x().as_slice(), &s[17..20], angles);
        assert_close(
            "P post",
            k,
            ukf.p().transpose().as_slice(),
            &s[20..29],
            false,
        );
        assert_close("NIS", k, &[nis.value], &s[29..30], false);
        assert_eq!(nis.dof, s[30] as usize);
    }
    assert_eq!(reference.steps.len(), 50);
}

#[test]
fn julier_propagated_matches_filterpy() {
    check(include_str!("../data/ukf_pendulum_julier_propagated.txt"));
}

#[test]
fn merwe_propagated_matches_filterpy() {
    check(include_str!("../data/ukf_pendulum_merwe_propagated.txt"));
}

#[test]
fn julier_redrawn_matches_filterpy_with_redrawn_points() {
    check(include_str!("../data/ukf_pendulum_julier_redrawn.txt"));
}

#[test]
fn merwe_redrawn_matches_filterpy_with_redrawn_points() {
    check(include_str!("../data/ukf_pendulum_merwe_redrawn.txt"));
}

#[test]
fn spinning_pendulum_with_wrapped_angle_matches_filterpy() {
    check(include_str!("../data/ukf_pendulum_julier_angles.txt"));
}

#[test]
fn spinning_pendulum_merwe_redrawn_with_wrapped_angle_matches_filterpy() {
    check(include_str!(
        "../data/ukf_pendulum_merwe_angles_redrawn.txt"
    ));
}
