use heliwind_notch_filter::{NotchConfig, NotchFilter};
use heliwind_report::vibe::{survey, survey_with_curves};
use heliwind_shared::messages::Imu;

use crate::common::*;

const F1: f64 = 850.0 / 60.0;

/// Amplitude of the sinusoid at `f_hz` in `x` (sampled at 200 Hz), by a single-frequency DFT
/// over all of `x` (a line's power is this squared over 2).
fn amplitude(x: &[f64], f_hz: f64) -> f64 {
    let (mut re, mut im) = (0.0, 0.0);
    for (k, v) in x.iter().enumerate() {
        let phase = std::f64::consts::TAU * f_hz * k as f64 / BASE_HZ;
        re += v * phase.cos();
        im -= v * phase.sin();
    }
    2.0 * re.hypot(im) / x.len() as f64
}

fn channel(imu: &[Imu], a: usize) -> Vec<f64> {
    imu.iter()
        .map(|m| {
            if a < 3 {
                m.gyro_radps[a]
            } else {
                m.accel_mps2[a - 3]
            }
        })
        .collect()
}

#[test]
fn the_survey_finds_the_rotor_lines_within_a_fifth_of_a_hertz() {
    let imu = vibrating_imu(60.0, 71, F1, true);
    let s = survey(&imu, &write_notch).unwrap();
    let recommended: Vec<f64> = s.notches.iter().map(|n| n.centre_hz).collect();
    assert_eq!(recommended.len(), 2, "{:#?}", s.peaks);
    assert!((recommended[0] - F1).abs() < 0.2, "{recommended:?}");
    assert!((recommended[1] - 2.0 * F1).abs() < 0.2, "{recommended:?}");
    let two_per_rev = s
        .peaks
        .iter()
        .find(|p| (p.frequency_hz - 2.0 * F1).abs() < 0.2)
        .unwrap();
    assert_eq!(two_per_rev.harmonic, Some(2));
    // Both lines stand out on all six axes.
    for p in s.peaks.iter().filter(|p| p.recommended) {
        assert_eq!(p.axes.len(), 6, "{p:?}");
        assert!(p.prominence_db > 20.0, "{p:?}");
    }
    // Nothing else is recommended: the 0.3 Hz manoeuvre, if listed, is below the notch band.
    for p in s.peaks.iter().filter(|p| !p.recommended) {
        assert!(p.frequency_hz < 5.0, "{p:?}");
    }
}

#[test]
fn the_recommended_config_loads_and_removes_the_lines_by_at_least_30_db() {
    let imu = vibrating_imu(60.0, 72, F1, true);
    let s = survey(&imu, &write_notch).unwrap();
    let toml = s.notch_toml.as_deref().unwrap();
    let config = NotchConfig::from_toml_str(toml, "recommended notch.toml").unwrap();
    let mut filter = NotchFilter::new(&config, None).unwrap();
    let filtered: Vec<Imu> = imu
        .iter()
        .map(|m| {
            let y = filter.process(
                m.t_ns,
                [
                    m.gyro_radps[0],
                    m.gyro_radps[1],
                    m.gyro_radps[2],
                    m.accel_mps2[0],
                    m.accel_mps2[1],
                    m.accel_mps2[2],
                ],
            );
            Imu {
                gyro_radps: [y[0], y[1], y[2]],
                accel_mps2: [y[3], y[4], y[5]],
                ..*m
            }
        })
        .collect();
    // Skip the filters' first 2 s (their transient).
    let skip = (2.0 * BASE_HZ) as usize;
    for a in 0..6 {
        let before = channel(&imu, a);
        let after = channel(&filtered, a);
        for f in [F1, 2.0 * F1] {
            let drop_db =
                20.0 * (amplitude(&after[skip..], f) / amplitude(&before[skip..], f)).log10();
            assert!(drop_db <= -30.0, "axis {a} at {f:.2} Hz: {drop_db:.1} dB");
        }
        // The band the estimator uses (the 0.3 Hz manoeuvre) passes.
        let slow =
            20.0 * (amplitude(&after[skip..], 0.3) / amplitude(&before[skip..], 0.3)).log10();
        assert!(slow.abs() < 0.1, "axis {a}: {slow} dB at 0.3 Hz");
    }
    // And the survey, shown the filtered signal as `/filtered/imu`, measures the drop too.
    let (s2, curves) = survey_with_curves(&imu, Some(&filtered), "test", &write_notch).unwrap();
    assert!(s2.filtered_compared);
    assert!(curves.axes.iter().all(|a| a.filtered_db.is_some()));
    for p in s2.peaks.iter().filter(|p| p.recommended) {
        assert!(p.filtered_drop_db.unwrap() > 20.0, "{p:?}");
    }
}

#[test]
fn a_pause_and_bad_samples_do_not_hide_the_lines() {
    let mut imu = vibrating_imu(60.0, 73, F1, true);
    // A 1 s pause at 30 s and a few NaN samples.
    imu.retain(|m| !(30_000_000_000..31_000_000_000).contains(&m.t_ns));
    for m in imu.iter_mut().step_by(997).take(5) {
        m.accel_mps2[2] = f64::NAN;
    }
    let s = survey(&imu, &write_notch).unwrap();
    assert_eq!(s.breaks, 1);
    assert_eq!(s.non_finite_skipped, 5);
    assert_eq!(s.notches.len(), 2, "{:#?}", s.peaks);
    assert!((s.notches[0].centre_hz - F1).abs() < 0.2);
}

#[test]
fn a_quiet_imu_needs_no_notch() {
    let imu = vibrating_imu(60.0, 74, F1, false);
    let s = survey(&imu, &write_notch).unwrap();
    assert!(s.notches.is_empty(), "{:#?}", s.peaks);
    assert!(s.notch_toml.is_none());
}

#[test]
fn an_empty_or_tiny_imu_record_is_an_error_naming_the_topic() {
    let e = survey(&[], &write_notch).unwrap_err();
    assert!(e.to_string().contains("/sensors/imu"));
    let imu = vibrating_imu(0.5, 75, F1, true);
    let e = survey(&imu, &write_notch).unwrap_err();
    assert!(e.to_string().contains("/sensors/imu"), "{e}");
}

#[test]
fn samples_outside_the_physical_ranges_are_skipped_and_the_lines_still_found() {
    let mut imu = vibrating_imu(60.0, 73, F1, true);
    // A broken sensor now and then: a gyro reading of 1e30 rad/s, an accelerometer of 1e4 m/s².
    let mut spoiled = 0;
    for (k, m) in imu.iter_mut().enumerate() {
        if k % 1500 == 11 {
            m.gyro_radps[1] = 1e30;
            spoiled += 1;
        } else if k % 1500 == 700 {
            m.accel_mps2[2] = -1e4;
            spoiled += 1;
        }
    }
    let s = survey(&imu, &write_notch).unwrap();
    assert_eq!(s.out_of_range_skipped, spoiled);
    assert!(
        s.notes
            .iter()
            .any(|n| n.contains("outside the physical ranges")),
        "{:?}",
        s.notes
    );
    let recommended: Vec<f64> = s.notches.iter().map(|n| n.centre_hz).collect();
    assert_eq!(recommended.len(), 2, "{:#?}", s.peaks);
    assert!((recommended[0] - F1).abs() < 0.2, "{recommended:?}");
    for p in &s.peaks {
        assert!(p.prominence_db.is_finite(), "{p:?}");
    }
    // Nothing in range at all: an error naming the topic and the ranges, not a NaN spectrum.
    for m in &mut imu {
        m.gyro_radps[0] = 50.0;
    }
    let e = survey(&imu, &write_notch).unwrap_err();
    assert!(e.to_string().contains("/sensors/imu"), "{e}");
    assert!(e.to_string().contains("gyro ±10 rad/s"), "{e}");
}
