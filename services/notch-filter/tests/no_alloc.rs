//! The per-sample step allocates nothing: a counting global allocator around the
//! system allocator, counting on the test's own thread only.

use heliwind_notch_filter::{NotchConfig, NotchFilter, NotchStage};
use heliwind_shared::messages::{Imu, RotorSpeed};
use heliwind_shared::vehicle::Vehicle;
use heliwind_testkit::allocations;

#[global_allocator]
static ALLOCATOR: heliwind_testkit::Counting = heliwind_testkit::Counting;

#[test]
fn per_sample_step_does_not_allocate() {
    let config = NotchConfig::from_toml_str(
        "nominal_rate_hz = 200.0\nsource = \"vehicle\"\n\
         [[notch]]\ncentre_hz = 50.0\nq = 5.0\ndepth_db = -30.0\n[lowpass]\ncutoff_hz = 60.0\n\
         [vehicle]\nharmonics = [1, 2]\ntail_harmonics = [1]\nq = 4.0\n\
         [vehicle.follow]\nrange = 0.15\nmax_slew_rpm_per_s = 200.0\n",
        "no_alloc.toml",
    )
    .unwrap();
    let vehicle = Vehicle::default_r50().unwrap();
    let mut filter = NotchFilter::new(&config, vehicle.rotor.as_ref()).unwrap();
    let mut stage = NotchStage::new(&config, &vehicle).unwrap();
    let mut sink = 0.0;

    let before = allocations();
    let mut t = 0u64;
    for n in 0..20_000u64 {
        // 200 Hz, then 400 Hz (a redesign), with NaNs, repeated stamps and rotor retuning.
        if n % 997 == 0 {
            let _ = filter.process(t, [0.0; 6]);
        }
        t += if n < 10_000 { 5_000_000 } else { 2_500_000 };
        let v = (n as f64 * 0.37).sin();
        let mut x = [v, -v, 0.5 * v, 0.1, 0.2, -9.81 + v];
        if n % 1013 == 0 {
            x[n as usize % 6] = f64::NAN;
        }
        if n % 50 == 0 {
            filter.set_rotor_rpm(850.0 + 200.0 * v);
            stage.on_rotor(&RotorSpeed {
                seq: n,
                t_ns: t,
                ingest_ns: 0,
                main_rpm: 850.0 - 80.0 * v,
            });
        }
        let y = filter.process(t, x);
        let imu = Imu {
            seq: n,
            t_ns: t,
            ingest_ns: 0,
            gyro_radps: [x[0], x[1], x[2]],
            accel_mps2: [x[3], x[4], x[5]],
        };
        let out = stage.process(&imu);
        sink += y[5] + out.accel_mps2[2];
        let _ = filter.counters();
        let _ = stage.counters();
    }
    let during = allocations() - before;

    assert!(sink.is_finite());
    assert_eq!(filter.counters().rate_changes, 1);
    assert!(filter.counters().nan_resets > 0);
    assert!(filter.counters().rotor_clamped > 0);
    assert_eq!(during, 0, "{during} allocations in 20 000 samples");
}

#[test]
fn tracker_placing_and_moving_notches_does_not_allocate() {
    // No [rotor]: the tracker finds a line that moves, places a notch on it, moves it, and
    // releases it when the line stops; the stage builds its status messages.
    let config = NotchConfig::shipped_default().unwrap();
    let mut vehicle = Vehicle::default_r50().unwrap();
    vehicle.rotor = None;
    let mut stage = NotchStage::new(&config, &vehicle).unwrap();
    let mut sink = 0.0;
    let mut statuses = 0;
    let before = allocations();
    let mut phase = 0.0f64;
    for n in 0..12_000u64 {
        let t = n * 5_000_000;
        let f = 11.3 * (1.0 + 0.05 * (n as f64 / 2000.0).sin());
        phase += std::f64::consts::TAU * f / 200.0;
        let line = if n < 8_000 { 0.3 * phase.cos() } else { 0.0 };
        let noise = ((n * 7919) % 101) as f64 * 1e-4;
        let x = [line + noise, line, -line, noise, line, -9.81 + line];
        let imu = Imu {
            seq: n,
            t_ns: t,
            ingest_ns: 0,
            gyro_radps: [x[0], x[1], x[2]],
            accel_mps2: [x[3], x[4], x[5]],
        };
        let out = stage.process(&imu);
        if let Some(s) = stage.take_status(&imu) {
            statuses += 1;
            sink += s.line_hz[0];
        }
        sink += out.accel_mps2[2] + f64::from(stage.health_status());
    }
    let during = allocations() - before;
    assert!(sink.is_finite());
    assert!(statuses > 10);
    assert!(stage.filter().counters().spectra > 100);
    assert_eq!(during, 0, "{during} allocations in 12 000 samples");
}
