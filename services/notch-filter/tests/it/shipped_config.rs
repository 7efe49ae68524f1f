//! The shipped `notch.toml` on the default vehicle: the rotor lines are removed
//! (≥ 40 dB for a pure tone in steady state), the band the estimator uses is left
//! alone (< 0.1 dB below a third of the lowest notch), and the phase lag at 2 Hz is
//! the number the crate doc states.

use std::f64::consts::TAU;

use heliwind_notch_filter::NotchFilter;
use heliwind_notch_filter::notch::SectionKind;

use crate::common::{
    C, fit_tone, h_from_coefficients, measure_tone, settle_samples, shipped_filter, t_ns,
};

fn response(filter: &NotchFilter, f_hz: f64) -> C {
    filter.sections().fold(C::ONE, |h, s| {
        h.mul(h_from_coefficients(
            &s.coefficients,
            f_hz,
            filter.design_rate_hz(),
        ))
    })
}

fn notch_centres(filter: &NotchFilter) -> Vec<f64> {
    filter
        .sections()
        .filter(|s| s.kind != SectionKind::Lowpass)
        .map(|s| s.frequency_hz)
        .collect()
}

#[test]
fn shipped_config_notches_the_r50_rotor_lines() {
    let filter = shipped_filter();
    let centres = notch_centres(&filter);
    let expected = [850.0 / 60.0, 2.0 * 850.0 / 60.0, 5.5 * 850.0 / 60.0];
    assert_eq!(centres.len(), expected.len(), "{centres:?}");
    for (c, e) in centres.iter().zip(expected) {
        assert!((c - e).abs() < 1e-9, "{centres:?}");
    }
    assert_eq!(filter.design_rate_hz(), 200.0);
}

#[test]
fn pure_tone_at_each_rotor_line_is_attenuated_by_at_least_40_db() {
    let probe = shipped_filter();
    let settle = settle_samples(&probe);
    for f0 in notch_centres(&probe) {
        let mut filter = shipped_filter();
        // On top of gravity, as the accelerometer sees it.
        let gains = measure_tone(&mut filter, f0, 200.0, 0, settle, 2000, -9.81);
        for (ch, g) in gains.iter().enumerate() {
            assert!(g.db() <= -40.0, "{f0} Hz, channel {ch}: {} dB", g.db());
        }
        eprintln!("tone at {f0:.3} Hz: {:.1} dB", gains[5].db());
    }
}

#[test]
fn estimator_band_below_a_third_of_the_lowest_notch_changes_by_less_than_0_1_db() {
    let filter = shipped_filter();
    let lowest = notch_centres(&filter)
        .into_iter()
        .fold(f64::INFINITY, f64::min);
    let top = lowest / 3.0;
    let mut worst_db = 0.0f64;
    for k in 0..=2000 {
        let f = top * k as f64 / 2000.0;
        let db = response(&filter, f).db();
        assert!(db.abs() < 0.1, "{f} Hz: {db} dB");
        worst_db = worst_db.max(db.abs());
    }
    eprintln!("band 0..{top:.3} Hz: worst change {worst_db:.4} dB");

    // Measured with sinusoids as well, at the band edge and inside it.
    let settle = settle_samples(&filter);
    for f in [0.5, 1.0, 2.0, 3.0, top] {
        let mut filter = shipped_filter();
        let g = measure_tone(&mut filter, f, 200.0, 0, settle, 4000, 0.0);
        assert!(g[0].db().abs() < 0.1, "{f} Hz measured: {} dB", g[0].db());
        assert!(g[0].sub(response(&filter, f)).abs() < 1e-9);
    }
}

/// The phase lag (degrees) that lib.rs's crate doc states for 2 Hz.
fn documented_phase_lag_deg() -> f64 {
    let doc = include_str!("../../src/lib.rs");
    let marker = "phase lag at 2 Hz is **";
    let start = doc
        .find(marker)
        .expect("crate doc states the phase lag at 2 Hz")
        + marker.len();
    let rest = &doc[start..];
    let end = rest.find('°').expect("the number ends with °");
    rest[..end].trim().parse().expect("a number")
}

#[test]
fn shipped_config_phase_lag_at_2_hz_is_what_the_crate_doc_says() {
    let filter = shipped_filter();
    let lag_deg = -response(&filter, 2.0).arg().to_degrees();

    // Measured: a 2 Hz sinusoid through the filter, phase of the steady-state output.
    let mut measured = shipped_filter();
    let w = TAU * 2.0 / 200.0;
    let settle = settle_samples(&measured);
    let n_total = settle + 4000;
    let mut ys = Vec::new();
    for n in 0..n_total {
        let y = measured.process(t_ns(n, 200.0), [(w * n as f64).cos(); 6]);
        if n >= settle {
            ys.push(y[1]);
        }
    }
    let measured_lag_deg = -fit_tone(&ys, settle, w).arg().to_degrees();

    let documented = documented_phase_lag_deg();
    eprintln!(
        "phase lag at 2 Hz: {lag_deg:.4}° from coefficients, {measured_lag_deg:.4}° measured, \
         {documented}° documented"
    );
    assert!((measured_lag_deg - lag_deg).abs() < 1e-6);
    assert!(
        (lag_deg - documented).abs() <= 0.05,
        "phase lag at 2 Hz is {lag_deg:.4}°, the crate doc says {documented}°"
    );
}
