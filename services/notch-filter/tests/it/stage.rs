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

/// One flight as the bridge publishes it: IMU at 200 Hz with the vibration of a rotor that
/// speeds up from 850 to 900 rpm, and its rotor speed at 10 Hz, 2.5 ms off the IMU grid.
enum Published {
    Imu(Imu),
    Rotor(RotorSpeed),
}

fn flight() -> Vec<Published> {
    let rpm = |t: f64| 850.0 + 50.0 * (t / 5.0).min(1.0);
    let mut out = Vec::new();
    let mut phase = 0.0;
    for n in 0..2000 {
        let t = n as f64 / 200.0;
        phase += std::f64::consts::TAU * rpm(t) / 60.0 / 200.0;
        let v = phase.sin();
        out.push(Published::Imu(Imu {
            seq: n as u64,
            t_ns: t_ns(n, 200.0),
            ingest_ns: 0,
            gyro_radps: [0.01 * v, 0.02 * v, -0.03 * v],
            accel_mps2: [0.1 * v, -0.2 * v, -9.81 + 0.3 * v],
        }));
        if n % 20 == 0 {
            out.push(Published::Rotor(RotorSpeed {
                seq: 0,
                t_ns: t_ns(n, 200.0) + 2_500_000,
                ingest_ns: 0,
                main_rpm: rpm(t + 0.0125),
            }));
        }
    }
    // In time order, as sensor-bridge publishes.
    out.sort_by_key(|p| match p {
        Published::Imu(m) => m.t_ns,
        Published::Rotor(r) => r.t_ns,
    });
    out
}

/// The filtered samples when the service wakes after each of `wakes` (positions in the
/// published stream): at each wake-up it has everything published before that position, and
/// drains the IMU, then the rotor speed.
fn filtered(wakes: &[usize], with_rotor: bool) -> Vec<Imu> {
    let published = flight();
    let mut stage = stage();
    let mut merge = heliwind_notch_filter::TimeMerge::new();
    let mut out = Vec::new();
    let mut from = 0;
    for &to in wakes.iter().chain([&published.len()]) {
        let batch = &published[from..to.max(from)];
        for p in batch {
            if let Published::Imu(m) = p {
                merge.imu(*m);
            }
        }
        for p in batch {
            if let (Published::Rotor(r), true) = (p, with_rotor) {
                merge.rotor(*r);
            }
        }
        merge.release(&mut stage, |_, filtered, _| out.push(filtered));
        from = to.max(from);
    }
    assert_eq!(merge.refused(), 0);
    out
}

#[test]
fn the_time_merge_filters_the_same_whatever_the_wake_up_batches() {
    use rand::{Rng, SeedableRng};
    let n = flight().len();
    let once = filtered(&[], true);
    assert_eq!(once.len(), 2000);
    // The rotor speed matters here: without it the notches stay at 850 rpm.
    assert_ne!(once, filtered(&[], false));
    let every_sample: Vec<usize> = (1..n).collect();
    assert_eq!(filtered(&every_sample, true), once);
    for seed in 0..5 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut wakes = Vec::new();
        let mut at = 0;
        while at < n {
            at += rng.random_range(1..60);
            wakes.push(at.min(n));
        }
        assert_eq!(filtered(&wakes, true), once, "seed {seed}");
    }
}
