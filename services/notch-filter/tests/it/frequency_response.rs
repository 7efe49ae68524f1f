//! The implemented filter against the analytic transfer function of the notch
//! (and of the Butterworth low-pass), prewarped bilinear: H(e^{jω}) evaluated
//! from the coefficients, and measured by filtering sinusoids, at 200 frequencies.

use heliwind_notch_filter::{NotchConfig, NotchFilter};
use heliwind_shared::vehicle::Vehicle;

use crate::common::{
    C, analytic_lowpass, analytic_notch, filter_from, h_from_coefficients, measure_tone,
    settle_samples, shipped_filter,
};

/// What a section is, for the analytic formula.
#[derive(Debug, Clone, Copy)]
enum Spec {
    Notch { f0_hz: f64, q: f64, depth_gain: f64 },
    Lowpass { fc_hz: f64 },
}

fn analytic(specs: &[Spec], f_hz: f64, fs_hz: f64) -> C {
    specs.iter().fold(C::ONE, |h, s| {
        h.mul(match *s {
            Spec::Notch {
                f0_hz,
                q,
                depth_gain,
            } => analytic_notch(f_hz, fs_hz, f0_hz, q, depth_gain),
            Spec::Lowpass { fc_hz } => analytic_lowpass(f_hz, fs_hz, fc_hz),
        })
    })
}

fn from_coefficients(filter: &NotchFilter, f_hz: f64) -> C {
    filter.sections().fold(C::ONE, |h, s| {
        h.mul(h_from_coefficients(
            &s.coefficients,
            f_hz,
            filter.design_rate_hz(),
        ))
    })
}

/// 200 frequencies spread over (0, Nyquist).
fn grid(fs_hz: f64) -> Vec<f64> {
    (1..=200)
        .map(|k| k as f64 * (fs_hz / 2.0) / 201.0)
        .collect()
}

/// Checks the coefficients against the analytic response at 200 frequencies, and
/// the measured response of all six channels against the coefficients.
fn check_against_analytic(make: impl Fn() -> NotchFilter, specs: &[Spec], fs_hz: f64) {
    let probe = make();
    assert_eq!(probe.sections().len(), specs.len());
    let settle = settle_samples(&probe);
    let mut worst_analytic = 0.0f64;
    let mut worst_measured = 0.0f64;
    for f in grid(fs_hz) {
        let h_coeff = from_coefficients(&probe, f);
        let h_analytic = analytic(specs, f, fs_hz);
        let e = h_coeff.sub(h_analytic).abs();
        worst_analytic = worst_analytic.max(e);
        assert!(
            e < 1e-9,
            "f = {f} Hz: from coefficients {h_coeff:?}, analytic {h_analytic:?}"
        );

        let mut filter = make();
        for (ch, h_meas) in measure_tone(&mut filter, f, fs_hz, 0, settle, 1000, 0.0)
            .into_iter()
            .enumerate()
        {
            let e = h_meas.sub(h_coeff).abs();
            worst_measured = worst_measured.max(e);
            assert!(
                e < 1e-9,
                "f = {f} Hz, channel {ch}: measured {h_meas:?}, H {h_coeff:?}"
            );
        }
    }
    eprintln!(
        "fs {fs_hz} Hz: worst |H_coeff - H_analytic| = {worst_analytic:.2e}, \
         worst |H_measured - H_coeff| = {worst_measured:.2e}"
    );
}

#[test]
fn single_infinite_notch_matches_the_analytic_notch() {
    let toml = "nominal_rate_hz = 200.0\n[[notch]]\ncentre_hz = 14.17\nq = 4.0\n";
    check_against_analytic(
        || filter_from(toml),
        &[Spec::Notch {
            f0_hz: 14.17,
            q: 4.0,
            depth_gain: 0.0,
        }],
        200.0,
    );
}

#[test]
fn finite_depth_notch_matches_the_analytic_notch_at_400_hz() {
    let toml = "nominal_rate_hz = 400.0\n[[notch]]\ncentre_hz = 28.33\nbandwidth_hz = 14.165\n\
                depth_db = -40.0\n";
    check_against_analytic(
        || filter_from(toml),
        &[Spec::Notch {
            f0_hz: 28.33,
            q: 2.0,
            depth_gain: 0.01,
        }],
        400.0,
    );
}

#[test]
fn notch_and_lowpass_cascade_matches_the_analytic_product() {
    let toml = "nominal_rate_hz = 200.0\n[[notch]]\ncentre_hz = 50.0\nq = 5.0\n\
                [[notch]]\ncentre_hz = 90.0\nq = 3.0\ndepth_db = -30.0\n[lowpass]\ncutoff_hz = 40.0\n";
    check_against_analytic(
        || filter_from(toml),
        &[
            Spec::Notch {
                f0_hz: 50.0,
                q: 5.0,
                depth_gain: 0.0,
            },
            Spec::Notch {
                f0_hz: 90.0,
                q: 3.0,
                depth_gain: 10f64.powf(-1.5),
            },
            Spec::Lowpass { fc_hz: 40.0 },
        ],
        200.0,
    );
}

#[test]
fn shipped_cascade_matches_the_analytic_product_of_the_rotor_notches() {
    let config = NotchConfig::shipped_default().unwrap();
    let rotor = Vehicle::default_r50().unwrap().rotor.unwrap();
    let v = config.vehicle().unwrap();
    let q = match v.width {
        heliwind_notch_filter::config::Width::Q(q) => q,
        other => panic!("shipped width is {other:?}"),
    };
    let one_per_rev = rotor.main_rpm / 60.0;
    let mut specs: Vec<Spec> = v
        .harmonics
        .iter()
        .map(|&h| Spec::Notch {
            f0_hz: f64::from(h) * one_per_rev,
            q,
            depth_gain: 0.0,
        })
        .collect();
    specs.extend(v.tail_harmonics.iter().map(|&h| Spec::Notch {
        f0_hz: f64::from(h) * one_per_rev * rotor.tail_gear_ratio,
        q,
        depth_gain: 0.0,
    }));
    check_against_analytic(shipped_filter, &specs, config.nominal_rate_hz());
}

/// Finds f in (lo, hi) with |H(f)|² = 1/2 by bisection; `rising` says which side is below.
fn half_power(filter: &NotchFilter, mut lo: f64, mut hi: f64, rising: bool) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        let below = from_coefficients(filter, mid).abs().powi(2) < 0.5;
        if below == rising {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn minus_3_db_edges_are_q_apart_in_hz() {
    for (fs, f0, q) in [
        (200.0, 14.17, 4.0),
        (200.0, 77.9, 8.0),
        (400.0, 150.0, 10.0),
    ] {
        let filter = filter_from(&format!(
            "nominal_rate_hz = {fs}\n[[notch]]\ncentre_hz = {f0}\nq = {q}\n"
        ));
        let lower = half_power(&filter, 1e-6, f0, false);
        let upper = half_power(&filter, f0, fs / 2.0 - 1e-9, true);
        assert!(
            (upper - lower - f0 / q).abs() < 1e-9,
            "fs {fs}, f0 {f0}, q {q}: edges {lower} .. {upper} Hz, width {} Hz",
            upper - lower
        );
    }
}

#[test]
fn finite_depth_notch_has_its_depth_at_the_centre() {
    for depth_db in [-6.0, -20.0, -40.0, -60.0] {
        let mut filter = filter_from(&format!(
            "nominal_rate_hz = 200.0\n[[notch]]\ncentre_hz = 28.33\nq = 3.0\ndepth_db = {depth_db}\n"
        ));
        let h = from_coefficients(&filter, 28.33);
        assert!(
            (h.db() - depth_db).abs() < 1e-9,
            "{depth_db} dB: {} dB",
            h.db()
        );
        let settle = settle_samples(&filter);
        let measured = measure_tone(&mut filter, 28.33, 200.0, 0, settle, 2000, 0.0);
        for m in measured {
            assert!(
                (m.db() - depth_db).abs() < 1e-6,
                "{depth_db} dB: measured {} dB",
                m.db()
            );
        }
    }
}
