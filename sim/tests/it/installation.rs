//! The installation options (IMU lever arm, per-channel control delays) and the harsh
//! scenarios that use them: the helicopter is built from the file with the installation
//! applied, the estimator is given the same file, and the autopilot still holds the hover.

use heliwind_shared::vehicle::Vehicle;
use heliwind_sim::{Installation, Sample, Scenario, simulate};

#[test]
fn the_harsh_scenarios_carry_their_installation_and_harsher_errors() {
    let file = Vehicle::default_r50().unwrap();
    for name in ["harsh", "sweep-harsh"] {
        let s = Scenario::by_name(name).unwrap();
        assert_eq!(s.truth.derivative_spread, 0.25, "{name}");
        assert_eq!(s.sensors.imu.accel_bias_std_mps2, 0.05, "{name}");
        assert_eq!(s.sensors.pitot.noise_mps, 0.3, "{name}");
        let v = s.vehicle_as_flown(&file);
        assert_eq!(v.imu_offset_m, [-0.1, 0.05, 0.25], "{name}");
        assert_eq!(v.delay_s, [0.02; 4], "{name}");
        let ratio = s.truth.mass_ratio.unwrap();
        assert!((v.mass.current_kg - ratio * file.mass.base_kg).abs() < 1e-12);
        // The installed vehicle is the file's mass: only the installation changes.
        let installed = s.installed_vehicle(&file);
        assert_eq!(installed.mass.current_kg, file.mass.current_kg);
    }
    assert_eq!(
        Scenario::by_name("sweep-harsh")
            .unwrap()
            .flight
            .heading_rate_degps,
        1.0
    );
}

#[test]
fn an_installation_outside_its_bounds_is_rejected_by_name() {
    let mut s = Scenario::by_name("harsh").unwrap();
    s.installation = Installation {
        imu_offset_m: Some([f64::NAN, 0.0, 0.0]),
        control_delay_s: None,
    };
    let e = s.validate(10.0).unwrap_err().to_string();
    assert!(e.contains("installation.imu_offset_m"), "{e}");
    s.installation = Installation {
        imu_offset_m: None,
        control_delay_s: Some([0.02, 0.02, 2.0, 0.02]),
    };
    let e = s.validate(10.0).unwrap_err().to_string();
    assert!(e.contains("installation.control_delay_s"), "{e}");
}

/// The IMU samples of 10 s of a flight.
fn imu(s: &Scenario) -> Vec<[f64; 3]> {
    let file = Vehicle::default_r50().unwrap();
    let mut out = Vec::new();
    simulate(s, &file, 3, 10.0, &mut |m| {
        if let Sample::Imu(m) = m {
            out.push(m.accel_mps2);
        }
    })
    .unwrap();
    out
}

#[test]
fn the_installation_reaches_the_simulated_helicopter() {
    // Same scenario and seed, with and without the installation: the IMU sees another
    // specific force (lever arm, delayed controls), and nothing else differs.
    let mut s = Scenario::by_name("harsh").unwrap();
    let with = imu(&s);
    s.installation = Installation::default();
    let without = imu(&s);
    assert_eq!(with.len(), without.len());
    let largest = with
        .iter()
        .zip(&without)
        .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    assert!(
        largest > 1e-3,
        "the installation changed nothing: {largest}"
    );
    s.installation.imu_offset_m = Some([0.0; 3]);
    s.installation.control_delay_s = Some(Vehicle::default_r50().unwrap().delay_s);
    assert_eq!(
        imu(&s),
        without,
        "an installation equal to the file's changes nothing"
    );
}
