//! Against an independent implementation: coefficients and outputs equal those of
//! scipy (`iirnotch`, `bilinear` of the finite-depth analog notch, `butter`, with
//! `lfilter` / `sosfilt`) for the vectors in `tests/data/scipy_reference.json`,
//! written by `tests/data/make_scipy_reference.py`.

use heliwind_notch_filter::notch::Biquad;
use heliwind_notch_filter::{Coefficients, NotchFilter};
use serde_json::Value;

use crate::common::{filter_from, t_ns};

const REFERENCE: &str = include_str!("../data/scipy_reference.json");

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn num(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("no {key} in {v}"))
}

/// Our coefficients for a reference section's parameters.
fn design(section: &Value) -> Coefficients {
    let fs = num(section, "fs");
    match section["kind"].as_str().unwrap() {
        "notch" => {
            let f0 = num(section, "centre_hz");
            Coefficients::notch(fs, f0, f0 / num(section, "q"), 0.0).unwrap()
        }
        "depth" => Coefficients::notch(
            fs,
            num(section, "centre_hz"),
            num(section, "bandwidth_hz"),
            10f64.powf(num(section, "depth_db") / 20.0),
        )
        .unwrap(),
        "lowpass" => Coefficients::lowpass_butterworth(fs, num(section, "cutoff_hz")).unwrap(),
        other => panic!("unknown kind {other}"),
    }
}

/// The same section as a `[[notch]]` / `[lowpass]` TOML table.
fn toml_table(section: &Value) -> String {
    match section["kind"].as_str().unwrap() {
        "notch" => format!(
            "[[notch]]\ncentre_hz = {:?}\nq = {:?}\n",
            num(section, "centre_hz"),
            num(section, "q")
        ),
        "lowpass" => format!("[lowpass]\ncutoff_hz = {:?}\n", num(section, "cutoff_hz")),
        other => panic!("no TOML for {other}"),
    }
}

fn assert_coefficients_equal(ours: &Coefficients, b: &[f64], a: &[f64], what: &str) {
    assert_eq!(a[0], 1.0, "{what}: scipy's a0");
    let pairs = [
        (ours.b0, b[0], "b0"),
        (ours.b1, b[1], "b1"),
        (ours.b2, b[2], "b2"),
        (ours.a1, a[1], "a1"),
        (ours.a2, a[2], "a2"),
    ];
    for (o, r, name) in pairs {
        assert!(
            (o - r).abs() <= 1e-9 * r.abs(),
            "{what}: {name} = {o:e}, scipy {r:e}"
        );
    }
}

#[test]
fn single_sections_equal_scipy_coefficients_and_lfilter_outputs() {
    let reference: Value = serde_json::from_str(REFERENCE).unwrap();
    let input = numbers(&reference["input"]);
    assert_eq!(input.len(), 500);
    let sections = reference["sections"].as_array().unwrap();
    assert!(sections.len() >= 8);
    for section in sections {
        let what = format!("{section:.80}");
        let ours = design(section);
        assert_coefficients_equal(
            &ours,
            &numbers(&section["b"]),
            &numbers(&section["a"]),
            &what,
        );

        let expected = numbers(&section["output"]);
        let mut biquad = Biquad::new(ours);
        for (n, (&x, &e)) in input.iter().zip(&expected).enumerate() {
            let y = biquad.process(x);
            assert!(
                (y - e).abs() <= 1e-9,
                "{what}: sample {n}: {y} vs scipy {e}"
            );
        }
    }
}

#[test]
fn cascades_equal_scipy_sosfilt_from_steady_state() {
    let reference: Value = serde_json::from_str(REFERENCE).unwrap();
    let input = numbers(&reference["input"]);
    for cascade in reference["cascades"].as_array().unwrap() {
        let fs = num(cascade, "fs");
        let sections = cascade["sections"].as_array().unwrap();
        let toml = format!(
            "nominal_rate_hz = {fs:?}\n{}",
            sections.iter().map(toml_table).collect::<String>()
        );
        let mut filter: NotchFilter = filter_from(&toml);

        // The config path designs the same coefficients as scipy.
        for (ours, section) in filter.sections().zip(sections) {
            assert_coefficients_equal(
                &ours.coefficients,
                &numbers(&section["b"]),
                &numbers(&section["a"]),
                &toml,
            );
        }

        // Channel k carries (k + 1) × the input: the channels are independent and linear.
        let expected = numbers(&cascade["output"]);
        let mut worst = 0.0f64;
        for (n, (&x, &e)) in input.iter().zip(&expected).enumerate() {
            let y = filter.process(t_ns(n, fs), std::array::from_fn(|k| (k + 1) as f64 * x));
            for (k, yk) in y.iter().enumerate() {
                let err = (yk - (k + 1) as f64 * e).abs();
                worst = worst.max(err);
                assert!(
                    err <= 1e-9,
                    "fs {fs}: sample {n}, channel {k}: {yk} vs scipy {e}"
                );
            }
        }
        assert_eq!(filter.counters().rate_changes, 0);
        eprintln!("cascade at {fs} Hz: worst |y - scipy| = {worst:.2e}");
    }
}
