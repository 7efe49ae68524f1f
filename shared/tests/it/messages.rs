//! Every message type: struct → JSON → struct is the identity, the generated schema types and
//! describes every field, and a message lacking a field is rejected naming the topic and the
//! field. That each message validates against its schema is checked by the independent Python
//! validator (`tests/tests/it/schemas.rs`, and every logged message in `tests/tests/it/pipeline.rs`).

use std::collections::BTreeMap;
use std::io::Cursor;

use heliwind_shared::capture::{CaptureError, CaptureWriter, read_capture_bytes};
use heliwind_shared::messages::*;
use proptest::prelude::*;

fn check<T: Message + PartialEq>(msg: T) {
    let json = serde_json::to_value(msg).unwrap();
    let back: T = serde_json::from_value(json.clone()).unwrap();
    assert_eq!(back, msg, "{}", T::SCHEMA_NAME);
    let schema = T::schema_json();
    assert_eq!(
        schema["$schema"],
        "https://json-schema.org/draft/2020-12/schema",
        "{}",
        T::SCHEMA_NAME
    );
    // Every field is typed and has a description with its unit; the schema also declares the
    // list of non-finite floats.
    let props = schema["properties"].as_object().unwrap();
    assert_eq!(
        props.len(),
        json.as_object().unwrap().len() + 1,
        "{}",
        T::SCHEMA_NAME
    );
    assert!(props.contains_key(NONFINITE), "{}", T::SCHEMA_NAME);
    // What a file holds reads back as the message.
    assert_eq!(T::from_json(&msg.to_json().unwrap()).unwrap(), msg);
    for (name, prop) in props {
        assert!(
            prop.get("description")
                .and_then(|d| d.as_str())
                .is_some_and(|d| !d.is_empty()),
            "{}.{name}",
            T::SCHEMA_NAME
        );
        assert!(prop.get("type").is_some(), "{}.{name}", T::SCHEMA_NAME);
    }
}

fn arr<const N: usize>(x: &[f64]) -> [f64; N] {
    core::array::from_fn(|i| x[i % x.len()] + i as f64)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn every_message_round_trips_and_its_schema_describes_it(
        t in 0u64..(1u64 << 53), seq in 0u64..(1u64 << 53), ingest in 0u64..(1u64 << 53),
        x in proptest::collection::vec(-1e6f64..1e6, 1..8), k in 0u32..64,
    ) {
        check(Imu { seq, t_ns: t, ingest_ns: ingest, gyro_radps: arr(&x), accel_mps2: arr(&x) });
        check(Ins { seq, t_ns: t, ingest_ns: ingest, euler_rad: arr(&x), vel_ned_mps: arr(&x), pos_ned_m: arr(&x) });
        check(Air { seq, t_ns: t, ingest_ns: ingest, airspeed_mps: x[0].abs(), density_kgpm3: 1.2 });
        check(Controls { seq, t_ns: t, ingest_ns: ingest, controls: arr(&x) });
        check(Anemometer { seq, t_ns: t, ingest_ns: ingest, wind_ned_mps: arr(&x) });
        check(TruthWind { seq, t_ns: t, ingest_ns: ingest, wind_ned_mps: arr(&x), sustained_ned_mps: arr(&x) });
        check(TruthState { seq, t_ns: t, ingest_ns: ingest, state: arr(&x), controls: arr(&x), mass_kg: 60.0 });
        check(WindEstimate { seq, t_ns: t, ingest_ns: ingest, wind_ned_mps: arr(&x), wind_ned_std_mps: arr(&x),
            euler_rad: arr(&x), wind_body_mps: arr(&x), air_velocity_body_mps: arr(&x), aero_force_mps2: arr(&x),
            aero_moment_nm: arr(&x), nis: x[0].abs(), nis_dof: k, status: k });
        check(EstimatorState { seq, t_ns: t, ingest_ns: ingest, n: 16, x: arr(&x), std: arr(&x) });
        check(WindReport { seq, t_ns: t, ingest_ns: ingest, window_s: 60.0, fill: 0.5, sustained_ned_mps: arr(&x),
            speed_mps: 1.0, speed_kt: 2.0, direction_from_deg: 90.0, turbulence_std_body_mps: arr(&x),
            turbulence_std_wind_mps: arr(&x), intensity: k % 4, flags: k });
        check(Health { seq, t_ns: t, ingest_ns: ingest, received: seq, published: seq, dropped: k as u64,
            rejected: k as u64, restarts: 1, last_latency_ns: ingest, max_latency_ns: ingest, status: k });
        check(RotorSpeed { seq, t_ns: t, ingest_ns: ingest, main_rpm: 850.0 });
        check(Progress { seq, t_ns: t, ingest_ns: ingest, processed: seq });
        let mut hz = [0.0; NOTCH_STATUS_LINES];
        hz[0] = x[0].abs();
        check(NotchStatus { seq, t_ns: t, ingest_ns: ingest, flags: k, lines: 1, line_hz: hz, notch_hz: hz });
    }
}

#[test]
fn non_finite_floats_in_a_file_are_listed_left_out_or_zero_and_come_back_as_nan() {
    let imu = Imu {
        t_ns: 5,
        gyro_radps: [f64::NAN, 1.0, f64::INFINITY],
        ..Default::default()
    };
    let json: serde_json::Value = serde_json::from_slice(&imu.to_json().unwrap()).unwrap();
    assert_eq!(json["gyro_radps"], serde_json::json!([0, 1.0, 0]));
    assert_eq!(
        json[NONFINITE],
        serde_json::json!(["gyro_radps[0]", "gyro_radps[2]"])
    );
    let back = Imu::from_json(&imu.to_json().unwrap()).unwrap();
    assert!(back.gyro_radps[0].is_nan() && back.gyro_radps[2].is_nan());
    assert_eq!(back.gyro_radps[1], 1.0);

    let air = Air {
        t_ns: 5,
        airspeed_mps: f64::NAN,
        density_kgpm3: 1.2,
        ..Default::default()
    };
    let json: serde_json::Value = serde_json::from_slice(&air.to_json().unwrap()).unwrap();
    assert!(json.get("airspeed_mps").is_none(), "{json}");
    assert_eq!(json[NONFINITE], serde_json::json!(["airspeed_mps"]));
    let back = Air::from_json(&air.to_json().unwrap()).unwrap();
    assert!(back.airspeed_mps.is_nan());
    assert_eq!(back.density_kgpm3, 1.2);
}

#[test]
fn a_finite_message_is_plain_json_and_older_files_null_still_reads_as_nan() {
    let air = Air {
        t_ns: 5,
        airspeed_mps: 3.0,
        ..Default::default()
    };
    assert_eq!(air.to_json().unwrap(), serde_json::to_vec(&air).unwrap());
    let old = Air::from_json(br#"{"t_ns": 1, "airspeed_mps": null, "density_kgpm3": 0}"#).unwrap();
    assert!(old.airspeed_mps.is_nan());
    let old =
        Imu::from_json(br#"{"t_ns": 1, "gyro_radps": [null, 0, 0], "accel_mps2": [0, 0, -9.81]}"#)
            .unwrap();
    assert!(old.gyro_radps[0].is_nan());
}

#[test]
fn a_field_neither_present_nor_listed_is_still_missing_and_a_bad_list_is_named() {
    let err = |json: &str| Air::from_json(json.as_bytes()).unwrap_err().to_string();
    let missing = err(r#"{"t_ns": 1, "density_kgpm3": 0, "nonfinite": []}"#);
    assert!(missing.contains("airspeed_mps"), "{missing}");
    for (json, says) in [
        (
            r#"{"t_ns": 1, "density_kgpm3": 0, "nonfinite": 3}"#,
            "not an array",
        ),
        (
            r#"{"t_ns": 1, "density_kgpm3": 0, "nonfinite": [3]}"#,
            "not a string",
        ),
        (
            r#"{"t_ns": 1, "airspeed_mps": 2, "density_kgpm3": 0, "nonfinite": ["airspeed_mps"]}"#,
            "holds a value",
        ),
        (
            r#"{"t_ns": 1, "airspeed_mps": 2, "density_kgpm3": 0, "nonfinite": ["density_kgpm3[1]"]}"#,
            "no element",
        ),
    ] {
        let text = err(json);
        assert!(
            text.contains(NONFINITE) && text.contains(says),
            "{json}: {text}"
        );
    }
    let imu = r#"{"t_ns": 1, "gyro_radps": [0, 0, 0], "accel_mps2": [0, 0, 0], "nonfinite": ["gyro_radps[3]"]}"#;
    let text = Imu::from_json(imu.as_bytes()).unwrap_err().to_string();
    assert!(text.contains("gyro_radps[3]"), "{text}");
}

#[test]
fn seq_and_ingest_may_be_absent_but_data_fields_may_not() {
    let ok: Air =
        serde_json::from_str(r#"{"t_ns": 7, "airspeed_mps": 3.5, "density_kgpm3": 0}"#).unwrap();
    assert_eq!((ok.seq, ok.ingest_ns, ok.t_ns), (0, 0, 7));
    let unknown_fields_are_ignored: Air = serde_json::from_str(
        r#"{"t_ns": 7, "airspeed_mps": 3.5, "density_kgpm3": 0, "vendor": 1}"#,
    )
    .unwrap();
    assert_eq!(unknown_fields_are_ignored.airspeed_mps, 3.5);
}

#[test]
fn a_message_lacking_a_field_is_rejected_naming_topic_and_field() {
    // Write a capture by hand whose IMU message lacks `accel_mps2`.
    let mut w = mcap::WriteOptions::new()
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let schema = serde_json::to_vec(&Imu::schema_json()).unwrap();
    let sid = w.add_schema("heliwind.Imu", "jsonschema", &schema).unwrap();
    let cid = w
        .add_channel(sid, "/sensors/imu", "json", &BTreeMap::new())
        .unwrap();
    let header = mcap::records::MessageHeader {
        channel_id: cid,
        sequence: 0,
        log_time: 1,
        publish_time: 1,
    };
    w.write_to_known_channel(&header, br#"{"t_ns": 1, "gyro_radps": [0, 0, 0]}"#)
        .unwrap();
    w.finish().unwrap();
    let bytes = w.into_inner().into_inner();
    let err = read_capture_bytes(&bytes, "bad.mcap").unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, CaptureError::Decode { .. }), "{text}");
    assert!(
        text.contains("bad.mcap") && text.contains("/sensors/imu") && text.contains("accel_mps2"),
        "{text}"
    );
}

#[test]
fn a_topic_with_the_wrong_schema_is_rejected() {
    let mut w = CaptureWriter::new(Cursor::new(Vec::new()), "mem").unwrap();
    w.write(
        "/sensors/imu",
        &Air {
            t_ns: 1,
            ..Default::default()
        },
    )
    .unwrap();
    let bytes = w.finish().unwrap().into_inner();
    let err = read_capture_bytes(&bytes, "wrong.mcap").unwrap_err();
    assert!(matches!(err, CaptureError::WrongSchema { .. }), "{err}");
    assert!(err.to_string().contains("heliwind.Imu"), "{err}");
}
