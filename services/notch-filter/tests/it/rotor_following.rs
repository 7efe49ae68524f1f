//! `set_rotor_rpm` retunes the rotor-derived notches: to the measured speed, within
//! the configured band, no faster than the configured slew rate.

use std::f64::consts::TAU;

use heliwind_notch_filter::notch::SectionKind;

use crate::common::{filter_from, measure_tone, settle_samples, shipped_filter, t_ns};

const FS: f64 = 200.0;

fn rotor_lines(filter: &heliwind_notch_filter::NotchFilter) -> Vec<(SectionKind, f64)> {
    filter
        .sections()
        .filter(|s| {
            matches!(
                s.kind,
                SectionKind::MainRotor { .. } | SectionKind::TailRotor { .. }
            )
        })
        .map(|s| (s.kind, s.frequency_hz))
        .collect()
}

#[test]
fn notches_follow_a_faster_rotor_and_remove_its_new_lines() {
    let mut filter = shipped_filter();
    assert_eq!(filter.rotor_rpm(), Some(850.0));
    filter.set_rotor_rpm(900.0);
    let mut n = 0;
    while filter.rotor_rpm() != Some(900.0) {
        filter.process(t_ns(n, FS), [0.0; 6]);
        n += 1;
        assert!(n < 1000);
    }
    // 50 rpm at 200 rpm/s, one step per 5 ms sample: 50 samples.
    assert_eq!(n, 50);
    let lines = rotor_lines(&filter);
    let one_per_rev = 900.0 / 60.0;
    let expected = [one_per_rev, 2.0 * one_per_rev, 5.5 * one_per_rev];
    for ((_, f), e) in lines.iter().zip(expected) {
        assert!((f - e).abs() < 1e-9, "{lines:?}");
    }
    // Constant Q: the bandwidth scaled with the centre.
    let s = filter.sections().next().unwrap();
    assert!((s.bandwidth_hz.unwrap() - one_per_rev / 4.0).abs() < 1e-12);

    let settle = settle_samples(&filter);
    for f in expected {
        let mut f2 = filter.clone();
        let g = measure_tone(&mut f2, f, FS, n, settle, 2000, -9.81);
        assert!(g[5].db() <= -40.0, "{f} Hz: {} dB", g[5].db());
    }
}

#[test]
fn retuning_is_rate_limited() {
    let mut filter = shipped_filter();
    filter.set_rotor_rpm(800.0);
    filter.process(0, [0.0; 6]);
    // 200 rpm/s / 200 Hz = 1 rpm per sample.
    assert_eq!(filter.rotor_rpm(), Some(849.0));
    filter.process(t_ns(1, FS), [0.0; 6]);
    assert_eq!(filter.rotor_rpm(), Some(848.0));
    // A new target reverses the slew from where it is.
    filter.set_rotor_rpm(848.5);
    filter.process(t_ns(2, FS), [0.0; 6]);
    assert_eq!(filter.rotor_rpm(), Some(848.5));
}

#[test]
fn rotor_speed_is_bounded_and_bad_values_are_ignored() {
    let mut filter = shipped_filter();
    filter.set_rotor_rpm(5000.0);
    assert_eq!(filter.counters().rotor_clamped, 1);
    for n in 0..1000 {
        filter.process(t_ns(n, FS), [0.0; 6]);
    }
    let top = 850.0 * 1.15;
    assert!((filter.rotor_rpm().unwrap() - top).abs() < 1e-9);
    for bad in [f64::NAN, f64::INFINITY, 0.0, -850.0] {
        filter.set_rotor_rpm(bad);
    }
    assert_eq!(filter.counters().rotor_rejected, 4);
    for n in 1000..1100 {
        filter.process(t_ns(n, FS), [0.0; 6]);
    }
    assert!((filter.rotor_rpm().unwrap() - top).abs() < 1e-9);
    // The tail 1/rev at the top of the band is still below Nyquist and active.
    assert!(filter.sections().all(|s| !s.bypassed));
}

#[test]
fn retuning_while_filtering_adds_no_step() {
    // Gravity on a slowly sweeping rotor: the output mean stays at gravity.
    let mut filter = shipped_filter();
    let mut worst = 0.0f64;
    for n in 0..4000 {
        if n % 20 == 0 {
            filter.set_rotor_rpm(850.0 + 60.0 * (TAU * n as f64 / 4000.0).sin());
        }
        let y = filter.process(t_ns(n, FS), [-9.81; 6]);
        worst = worst.max((y[5] + 9.81).abs());
    }
    eprintln!("largest deviation from gravity while retuning: {worst:.2e} m/s²");
    assert!(
        worst < 1e-9,
        "largest deviation from gravity while retuning: {worst}"
    );
}

#[test]
fn without_follow_set_rotor_rpm_changes_nothing() {
    let toml =
        "nominal_rate_hz = 200.0\nsource = \"vehicle\"\n[vehicle]\nharmonics = [1]\nq = 4.0\n";
    let config = heliwind_notch_filter::NotchConfig::from_toml_str(toml, "t.toml").unwrap();
    let rotor = heliwind_shared::vehicle::Vehicle::default_r50()
        .unwrap()
        .rotor
        .unwrap();
    let mut filter = heliwind_notch_filter::NotchFilter::new(&config, Some(&rotor)).unwrap();
    let before: Vec<_> = filter.sections().collect();
    filter.set_rotor_rpm(900.0);
    filter.process(0, [0.0; 6]);
    assert_eq!(filter.rotor_rpm(), None);
    assert_eq!(before, filter.sections().collect::<Vec<_>>());
    // Fixed [[notch]] sections never follow.
    let mut fixed = filter_from("nominal_rate_hz = 200.0\n[[notch]]\ncentre_hz = 14.0\nq = 4.0\n");
    fixed.set_rotor_rpm(900.0);
    fixed.process(0, [0.0; 6]);
    assert_eq!(fixed.sections().next().unwrap().frequency_hz, 14.0);
}
