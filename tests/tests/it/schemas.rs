//! Every message type, with the values a sensor can produce at the edges (zero, −0, tiny, huge,
//! NaN and ±∞, which travel as `null`), validates against its generated JSON Schema in the
//! independent Python `jsonschema` validator (draft 2020-12), through a real MCAP file.

use std::process::Command;

use heliwind_shared::capture::CaptureWriter;
use heliwind_shared::messages::*;
use heliwind_shared::topics;
use heliwind_tests::{project_root, python};

const EDGES: [f64; 8] = [
    0.0,
    -0.0,
    -1.5,
    1e300,
    -1e-300,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
];

#[test]
fn every_message_type_at_the_edges_validates_against_its_schema_in_python() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("edges.mcap");
    let mut w = CaptureWriter::create(&path).unwrap();
    let mut written = 0;
    for (i, x) in EDGES.into_iter().enumerate() {
        let t = 1 + i as u64;
        let (seq, ingest, k) = (i as u64, u64::MAX >> 1, i as u32);
        let a3 = [x, -x, 1.0];
        macro_rules! put {
            ($topic:expr, $msg:expr) => {{
                w.write($topic.name(), &$msg).unwrap();
                written += 1;
            }};
        }
        put!(
            topics::SENSORS_IMU,
            Imu {
                seq,
                t_ns: t,
                ingest_ns: ingest,
                gyro_radps: a3,
                accel_mps2: a3
            }
        );
        put!(
            topics::SENSORS_INS,
            Ins {
                seq,
                t_ns: t,
                ingest_ns: ingest,
                euler_rad: a3,
                vel_ned_mps: a3,
                pos_ned_m: a3
            }
        );
        put!(
            topics::SENSORS_AIR,
            Air {
                seq,
                t_ns: t,
                ingest_ns: ingest,
                airspeed_mps: x,
                density_kgpm3: x
            }
        );
        put!(
            topics::FCS_CONTROLS,
            Controls {
                seq,
                t_ns: t,
                ingest_ns: ingest,
                controls: [x, -x, 0.5, x]
            }
        );
        put!(
            topics::SENSORS_ROTOR,
            RotorSpeed {
                seq,
                t_ns: t,
                ingest_ns: ingest,
                main_rpm: x
            }
        );
        put!(
            topics::REFERENCE_ANEMOMETER,
            Anemometer {
                seq,
                t_ns: t,
                ingest_ns: ingest,
                wind_ned_mps: a3
            }
        );
        put!(
            topics::TRUTH_WIND,
            TruthWind {
                seq,
                t_ns: t,
                ingest_ns: ingest,
                wind_ned_mps: a3,
                sustained_ned_mps: a3
            }
        );
        put!(
            topics::TRUTH_STATE,
            TruthState {
                seq,
                t_ns: t,
                ingest_ns: ingest,
                state: [x; 13],
                controls: [x; 4],
                mass_kg: x
            }
        );
        put!(
            topics::ESTIMATE_WIND,
            WindEstimate {
                seq,
                t_ns: t,
                ingest_ns: ingest,
                wind_ned_mps: a3,
                wind_ned_std_mps: a3,
                euler_rad: a3,
                wind_body_mps: a3,
                air_velocity_body_mps: a3,
                aero_force_mps2: a3,
                aero_moment_nm: a3,
                nis: x,
                nis_dof: k,
                status: k
            }
        );
        put!(
            topics::ESTIMATE_STATE,
            EstimatorState {
                seq,
                t_ns: t,
                ingest_ns: ingest,
                n: 16,
                x: [x; ESTIMATOR_STATE_MAX],
                std: [x; ESTIMATOR_STATE_MAX]
            }
        );
        put!(
            topics::WIND_REPORT,
            WindReport {
                seq,
                t_ns: t,
                ingest_ns: ingest,
                window_s: 60.0,
                fill: x,
                sustained_ned_mps: [x, -x],
                speed_mps: x,
                speed_kt: x,
                direction_from_deg: x,
                turbulence_std_body_mps: a3,
                turbulence_std_wind_mps: a3,
                intensity: k % 4,
                flags: k
            }
        );
        put!(
            topics::HEALTH_ESTIMATOR,
            Health {
                seq,
                t_ns: t,
                ingest_ns: ingest,
                received: u64::MAX >> 1,
                published: seq,
                dropped: 0,
                rejected: seq,
                restarts: seq,
                last_latency_ns: ingest,
                max_latency_ns: ingest,
                status: k
            }
        );
        put!(
            topics::PROGRESS_ESTIMATOR,
            Progress {
                seq,
                t_ns: t,
                ingest_ns: ingest,
                processed: seq
            }
        );
        let mut hz = [0.0; NOTCH_STATUS_LINES];
        hz[0] = x;
        put!(
            topics::FILTERED_IMU_STATUS,
            NotchStatus {
                seq,
                t_ns: t,
                ingest_ns: ingest,
                flags: k,
                lines: 1,
                line_hz: hz,
                notch_hz: hz
            }
        );
    }
    w.finish().unwrap();
    let out = Command::new(python())
        .arg(project_root().join("tests/data/validate_mcap.py"))
        .arg(&path)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.starts_with(&format!("OK {written} 14")),
        "every message of the 14 types read and validated: {text}"
    );
}
