//! The stage maps `/sensors/imu` samples to `/filtered/imu` samples one for one:
//! timestamps carried over, the gyro and accelerometer filtered per axis.

use heliwind_notch_filter::{NotchConfig, NotchStage};
use heliwind_shared::messages::{Imu, RotorSpeed};
use heliwind_shared::vehicle::Vehicle;

use crate::common::{shipped_filter, t_ns};

fn stage() -> NotchStage {
    NotchStage::new(
        &NotchConfig::shipped_default().unwrap(),
        &Vehicle::default_r50().unwrap(),
    )
    .unwrap()
}

fn imu(n: usize) -> Imu {
    let t = n as f64 / 200.0;
    let v = (std::f64::consts::TAU * 850.0 / 60.0 * t).sin();
    Imu {
        seq: n as u64,
        t_ns: t_ns(n, 200.0),
        ingest_ns: 1_000_000 + 17 * n as u64,
        gyro_radps: [0.01 * v, 0.02 * v, -0.03 * v],
        accel_mps2: [0.1 * v, -0.2 * v, -9.81 + 0.3 * v],
    }
}

#[test]
fn stage_carries_timestamps_and_filters_each_axis_like_the_filter() {
    let mut stage = stage();
    let mut filter = shipped_filter();
    for n in 0..1000 {
        let raw = imu(n);
        let out = stage.process(&raw);
        assert_eq!(
            (out.seq, out.t_ns, out.ingest_ns),
            (raw.seq, raw.t_ns, raw.ingest_ns)
        );
        let [g0, g1, g2] = raw.gyro_radps;
        let [a0, a1, a2] = raw.accel_mps2;
        let y = filter.process(raw.t_ns, [g0, g1, g2, a0, a1, a2]);
        assert_eq!(out.gyro_radps, [y[0], y[1], y[2]]);
        assert_eq!(out.accel_mps2, [y[3], y[4], y[5]]);
    }
    // Vibration removed: the last output is near the still, level values.
    let out = stage.process(&imu(1000));
    assert!(out.gyro_radps.iter().all(|g| g.abs() < 1e-3), "{out:?}");
    assert!((out.accel_mps2[2] + 9.81).abs() < 1e-2, "{out:?}");
    assert_eq!(stage.counters().samples, 1001);
}

#[test]
fn stage_counts_a_nan_sample_and_publishes_finite_values() {
    let mut stage = stage();
    for n in 0..10 {
        stage.process(&imu(n));
    }
    let mut bad = imu(10);
    bad.gyro_radps[1] = f64::NAN;
    bad.accel_mps2 = [f64::INFINITY; 3];
    let out = stage.process(&bad);
    assert!(
        out.gyro_radps
            .iter()
            .chain(&out.accel_mps2)
            .all(|v| v.is_finite())
    );
    assert_eq!(stage.counters().nan_resets, 4);
}

#[test]
fn stage_takes_the_rotor_speed_topic() {
    let mut stage = stage();
    stage.on_rotor(&RotorSpeed {
        seq: 0,
        t_ns: 0,
        ingest_ns: 0,
        main_rpm: 860.0,
    });
    for n in 0..100 {
        stage.process(&imu(n));
    }
    assert_eq!(stage.filter().rotor_rpm(), Some(860.0));
}
