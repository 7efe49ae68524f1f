//! Every scenario's capture validates against the contract when read back with the project's
//! reader: topics and schemas, fields, rates, `log_time = publish_time = t_ns`, time order,
//! `seq` and MCAP sequence from 0, finite values (NaN only where the faults scenario puts it).
#![allow(clippy::unwrap_used, clippy::needless_range_loop)]

use std::collections::BTreeMap;

use heliwind_shared::capture::{AnyMessage, read_capture};
use heliwind_shared::topics;
use heliwind_shared::vehicle::Vehicle;
use heliwind_sim::{Scenario, scenarios, write_capture};

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The data fields of a message and whether they are all finite.
fn all_finite(m: &AnyMessage) -> bool {
    match m {
        AnyMessage::Imu(m) => finite(&m.gyro_radps) && finite(&m.accel_mps2),
        AnyMessage::Ins(m) => {
            finite(&m.euler_rad) && finite(&m.vel_ned_mps) && finite(&m.pos_ned_m)
        }
        AnyMessage::Air(m) => finite(&[m.airspeed_mps, m.density_kgpm3]),
        AnyMessage::Controls(m) => finite(&m.controls),
        AnyMessage::RotorSpeed(m) => m.main_rpm.is_finite(),
        AnyMessage::Anemometer(m) => finite(&m.wind_ned_mps),
        AnyMessage::TruthWind(m) => finite(&m.wind_ned_mps) && finite(&m.sustained_ned_mps),
        AnyMessage::TruthState(m) => finite(&m.state) && finite(&m.controls) && m.mass_kg > 0.0,
        _ => false,
    }
}

fn seq_of(m: &AnyMessage) -> u64 {
    match m {
        AnyMessage::Imu(m) => m.seq,
        AnyMessage::Ins(m) => m.seq,
        AnyMessage::Air(m) => m.seq,
        AnyMessage::Controls(m) => m.seq,
        AnyMessage::RotorSpeed(m) => m.seq,
        AnyMessage::Anemometer(m) => m.seq,
        AnyMessage::TruthWind(m) => m.seq,
        AnyMessage::TruthState(m) => m.seq,
        _ => u64::MAX,
    }
}

const RATES: [(&str, f64); 8] = [
    ("/sensors/imu", 200.0),
    ("/sensors/ins", 50.0),
    ("/sensors/air", 50.0),
    ("/fcs/controls", 100.0),
    ("/sensors/rotor", 10.0),
    ("/reference/anemometer", 32.0),
    ("/truth/state", 50.0),
    ("/truth/wind", 50.0),
];

fn check(name: &str, duration_s: f64) {
    let scenario = Scenario::by_name(name).unwrap();
    let faulty = name == "faults";
    let vehicle = Vehicle::default_r50().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(format!("{name}.mcap"));
    let summary = write_capture(&scenario, &vehicle, 3, duration_s, &path).unwrap();
    let capture = read_capture(&path).unwrap();
    capture.require_raw_inputs(name).unwrap();
    assert!(capture.ignored.is_empty(), "{name}: {:?}", capture.ignored);

    let counts = capture.counts();
    // A scenario whose rotor speed is not measured publishes no `/sensors/rotor`.
    let expected: BTreeMap<String, usize> = RATES
        .iter()
        .filter(|(t, _)| *t != "/sensors/rotor" || scenario.rates.rotor_hz > 0.0)
        .map(|(t, hz)| (t.to_string(), (hz * duration_s).round() as usize))
        .collect();
    assert_eq!(
        counts.keys().collect::<Vec<_>>(),
        expected.keys().collect::<Vec<_>>(),
        "{name}: topics"
    );
    for (topic, want) in &expected {
        let got = counts[topic];
        assert_eq!(
            summary.messages[topic] as usize, got,
            "{name} {topic}: summary count"
        );
        if faulty && topics::RAW_INPUTS.contains(&topic.as_str()) {
            assert!(
                got < *want && got * 10 > *want * 8,
                "{name} {topic}: {got} of {want}"
            );
        } else {
            assert_eq!(got, *want, "{name} {topic}: count");
        }
    }

    let mut last = 0u64;
    let mut next_seq: BTreeMap<&str, u64> = BTreeMap::new();
    let mut last_t: BTreeMap<&str, u64> = BTreeMap::new();
    let mut nan = 0;
    let mut jittered = 0;
    let mut gaps = 0;
    for r in &capture.records {
        let topic = r.topic.as_str();
        assert_eq!(
            Some(r.message.schema()),
            topics::schema_of(topic),
            "{name} {topic}: schema"
        );
        let t = r.message.t_ns();
        assert_eq!(r.log_time, t, "{name} {topic}: log_time = t_ns");
        assert_eq!(r.publish_time, t, "{name} {topic}: publish_time = t_ns");
        assert!(
            t >= last,
            "{name}: {topic} at {t} after {last}: not in time order"
        );
        assert!(t < 1u64 << 53);
        last = t;
        let seq = next_seq
            .entry(topics::spec(topic).unwrap().name)
            .or_insert(0);
        assert_eq!(seq_of(&r.message), *seq, "{name} {topic}: seq");
        assert_eq!(u64::from(r.sequence), *seq, "{name} {topic}: MCAP sequence");
        *seq += 1;
        let period = 1e9 / RATES.iter().find(|(n, _)| *n == topic).unwrap().1;
        if let Some(prev) = last_t.insert(topics::spec(topic).unwrap().name, t) {
            assert!(t > prev, "{name} {topic}: t_ns not increasing");
            let dt = (t - prev) as f64;
            if dt > 1.5 * period {
                gaps += 1;
            }
        }
        if (t as f64 / period).fract().abs() > 1e-9 && (t as f64 / period).fract() < 1.0 - 1e-9 {
            jittered += 1;
        }
        let ok = all_finite(&r.message);
        if !ok {
            nan += 1;
            assert!(
                faulty && topics::RAW_INPUTS.contains(&topic),
                "{name} {topic}: non-finite value"
            );
        }
        match &r.message {
            AnyMessage::Air(m) => {
                assert!(
                    m.airspeed_mps.is_nan() || m.airspeed_mps >= 0.0,
                    "{name}: Pitot below 0"
                );
                assert_eq!(m.density_kgpm3, 1.225);
            }
            AnyMessage::Ins(m) if m.euler_rad[2].is_finite() => {
                let yaw = m.euler_rad[2];
                assert!(yaw > -std::f64::consts::PI && yaw <= std::f64::consts::PI);
            }
            AnyMessage::TruthState(m) => {
                let yaw = m.state[8];
                assert!(yaw > -std::f64::consts::PI && yaw <= std::f64::consts::PI);
            }
            _ => {}
        }
    }
    if faulty {
        assert!(nan > 0, "faults: no NaN burst");
        assert!(gaps > 0, "faults: no dropout");
        assert!(jittered > 100, "faults: no timestamp jitter ({jittered})");
    } else {
        assert_eq!((nan, gaps, jittered), (0, 0, 0), "{name}");
    }
}

#[test]
fn every_scenario_capture_validates_against_the_contract() {
    for info in scenarios() {
        if info.name != "faults" {
            check(info.name, 6.0);
        }
    }
}

#[test]
fn the_faults_capture_has_gaps_nan_and_jitter_and_still_validates() {
    check("faults", 240.0);
}

#[test]
fn every_listed_scenario_exists_with_its_default_duration() {
    assert!(scenarios().len() >= 7);
    for info in scenarios() {
        let s = Scenario::by_name(info.name).unwrap();
        assert_eq!(s.name, info.name);
        assert!(!info.description.is_empty() && !info.purpose.is_empty());
        s.validate(s.duration_s).unwrap();
    }
    for name in [
        "paper-closed",
        "paper-open",
        "calm",
        "strong",
        "gusty",
        "heading-sweep",
        "faults",
        "unknown-rotor",
        "rotor-drift",
    ] {
        assert!(Scenario::by_name(name).is_some(), "{name}");
    }
    assert_eq!(Scenario::by_name("paper-closed").unwrap().duration_s, 360.0);
    assert_eq!(Scenario::by_name("paper-open").unwrap().duration_s, 360.0);
    assert!(Scenario::by_name("no-such").is_none());
}

#[test]
fn an_invalid_scenario_is_an_error_that_names_the_parameter() {
    let mut s = Scenario::by_name("paper-closed").unwrap();
    s.rates.imu_hz = 300.0;
    let v = Vehicle::default_r50().unwrap();
    let e = heliwind_sim::Simulation::new(&s, &v, 1, 10.0).unwrap_err();
    assert!(e.to_string().contains("rates.imu_hz"), "{e}");
    let s = Scenario::by_name("paper-closed").unwrap();
    let e = heliwind_sim::Simulation::new(&s, &v, 1, -1.0).unwrap_err();
    assert!(e.to_string().contains("duration_s"), "{e}");
}

#[test]
fn the_capture_records_its_scenario_as_json() {
    let scenario = Scenario::by_name("paper-closed").unwrap();
    let vehicle = Vehicle::default_r50().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("meta.mcap");
    write_capture(&scenario, &vehicle, 7, 1.0, &path).unwrap();
    let capture = read_capture(&path).unwrap();
    let (_, entries) = capture
        .metadata
        .iter()
        .find(|(name, _)| name == "heliwind.sim")
        .unwrap();
    assert_eq!(entries["seed"], "7");
    let parameters: serde_json::Value = serde_json::from_str(&entries["parameters"]).unwrap();
    assert_eq!(parameters["name"], "paper-closed");
    assert_eq!(
        parameters["wind"]["speed_mps"].as_f64(),
        Some(scenario.wind.speed_mps)
    );
    assert_eq!(parameters["truth"]["mass_ratio"].as_f64(), Some(1.2));
    assert_eq!(
        parameters["rates"]["imu_hz"].as_f64(),
        Some(scenario.rates.imu_hz)
    );
}
