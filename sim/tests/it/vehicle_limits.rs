//! A vehicle built in code is not validated by the loader: the simulator refuses a control
//! delay it cannot hold instead of sizing its command history for it.

use heliwind_shared::vehicle::Vehicle;
use heliwind_sim::{Scenario, SimError, Simulation};

#[test]
fn a_delay_beyond_one_second_is_refused_not_allocated() {
    let scenario = Scenario::by_name("calm").unwrap();
    for bad in [1e9, 1.5, -0.1, f64::NAN] {
        let mut vehicle = Vehicle::default_r50().unwrap();
        vehicle.delay_s[2] = bad;
        match Simulation::new(&scenario, &vehicle, 1, 10.0) {
            Err(SimError::Vehicle { reason, .. }) => {
                assert!(reason.contains("delay"), "{reason}");
                assert!(reason.contains("1 s"), "{reason}");
            }
            other => panic!("delay {bad} s: expected a vehicle error, got {other:?}"),
        }
    }
    let mut vehicle = Vehicle::default_r50().unwrap();
    vehicle.delay_s = [1.0, 0.0, 0.05, 0.0];
    Simulation::new(&scenario, &vehicle, 1, 10.0).unwrap();
}
