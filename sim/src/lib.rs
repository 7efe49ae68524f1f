//! # heliwind-sim: simulated hover flights with truth
//!
//! `heliwind sim SCENARIO` writes a capture as a real flight would give it (`/sensors/imu`,
//! `/sensors/ins`, `/sensors/air`, `/sensors/rotor`, `/fcs/controls`), plus what a real flight does
//! not have: a ground anemometer upwind (`/reference/anemometer`) and the truth
//! (`/truth/wind`, `/truth/state`). The estimator is validated against it, so the simulated
//! helicopter is **not** the estimator's model: it is the vehicle file's quasi-nonlinear model
//! (written here independently of the estimator) made to differ from the file the way a real
//! helicopter differs from its identified model.
//!
//! ## Scenarios
//!
//! | scenario | flown | for | truth vs. model |
//! |---|---|---|---|
//! | `paper-closed` | the paper's flight test on autopilot: hover at 4.5 m, 10 kt from 135° (MIL-F-8785C turbulence for that wind), nose 40° off the wind, anemometer 5 m upwind, 6 min | headline accuracy (paper: 0.3 kt / 4.2° RMS) | all mismatches (below) |
//! | `paper-open` | the same, flown by a loose pilot loop with small random stick inputs | the paper's open-loop test | all mismatches |
//! | `model-consistent` | `paper-closed` | the filter alone: any error is the estimator's | none: the truth *is* the file |
//! | `calm` | no wind, no turbulence, heading north, 2 min | zero-wind bias; vibration survey | all mismatches |
//! | `strong` | the paper set-up in 25 kt | the limit of a hover model | all mismatches |
//! | `gusty` | 15 kt, moderate turbulence (W20 = 30 kt), speed ±10 % and direction ±15° drifting over minutes | turbulence estimate, moving sustained wind | all mismatches |
//! | `heading-sweep` | 10 kt, a slow 360° turn at 1°/s: the wind from every side, 6 min | direction-dependent errors | all mismatches |
//! | `faults` | `paper-closed` with dropouts, outliers, NaN bursts and timestamp jitter on IMU, INS, Pitot, controls | robustness | all mismatches |
//! | `unknown-rotor` | `paper-closed` vibrating at a 678 rpm rotor (11.3, 22.6, 62.15 Hz) whatever the vehicle file says, no `/sensors/rotor` | the notch filter finding lines it was never told | all mismatches |
//! | `rotor-drift` | `unknown-rotor` with the rotor speed drifting ±5 % (40 s period) | the notch filter following drifting lines | all mismatches |
//!
//! How well the flight is held (seed 1, default duration; `max / RMS` distance of the CG from
//! the hover point and of the heading from its command):
//!
//! | scenario | position | heading |
//! |---|---|---|
//! | `paper-closed`, `faults` | 0.20 / 0.07 m | 1.0° / 0.3° |
//! | `paper-open` | 1.06 / 0.54 m | 15° / 5.3° |
//! | `model-consistent` | 0.25 / 0.10 m | 1.1° / 0.3° |
//! | `calm` | 0 (nothing disturbs it) | 0 |
//! | `strong` | 0.69 / 0.21 m | 2.3° / 0.7° |
//! | `gusty` | 0.54 / 0.21 m | 2.7° / 0.8° |
//! | `heading-sweep` | 0.19 / 0.08 m | 1.2° / 0.4° (against the turning command) |
//!
//! A 6-minute capture takes about 0.7 s to write in a release build (0.3 s in memory).
//!
//! "All mismatches" (each a public scenario parameter, [`Mismatch`]): the truth is **20 %
//! heavier** than the file's base mass (`F̄a = (m·F̄a0 + ΔFa)/m_c`: it hovers at a larger
//! collective, which the controls show — give the estimator `current_kg = 1.2 × base_kg`);
//! every aerodynamic derivative is multiplied by a seeded factor in **[0.85, 1.15]**; each
//! control acts through a **30 ms first-order actuator lag** on top of the file's delays; and the
//! **turbulence reaches the aerodynamics through a 0.15 s rotor-disc lag and scaled by
//! 0.9 / 0.8 / 0.9** (body x / y / z), while the sustained wind enters exactly like airspeed.
//! [`Scenario::model_consistent`] switches all of it off; [`Scenario::ideal_sensors`] removes
//! sensor noise, biases, vibration and faults.
//!
//! Sensors (defaults, [`SensorParams::DEFAULT`]): IMU 200 Hz, gyro noise 0.003 rad/s, accel
//! 0.04 m/s², constant biases per seed (σ 0.001 rad/s, 0.02 m/s²), rotor vibration lines at
//! main 1/rev, 2/rev and tail 1/rev from the vehicle's `[rotor]` (R-50: 14.17, 28.33, 77.9 Hz),
//! specific force at the IMU offset `a = F̄a + ω̇×r + ω×(ω×r)`; INS 50 Hz (attitude 0.11°/0.29°
//! yaw, velocity 0.03 m/s, position 0.3/0.5 m); Pitot 50 Hz (true airspeed along body x,
//! noise 0.15 m/s, reads 0 below 1 m/s, never negative); controls 100 Hz as commanded;
//! rotor speed 10 Hz; anemometer 32 Hz (air velocity in NED, 0.02 m/s noise, 0.01 m/s
//! resolution); truth 50 Hz.
//!
//! ## Wind
//!
//! Sustained wind with the MIL-F-8785C log profile (z0 = 0.15 ft) and optional sinusoidal drift,
//! plus MIL-F-8785C low-altitude Dryden turbulence in all three axes, exactly discretised
//! ([`dryden`]). In hover Taylor's frozen field degenerates (V → 0), so the field is frozen in
//! the air mass and blown past at the mean wind speed (floor 1 m/s): it is a function of the
//! along-wind coordinate, and the anemometer upwind sees each eddy `distance / speed` seconds
//! before the helicopter ([`wind`]).
//!
//! ## Flight control
//!
//! An LQR designed on the file's A, B (augmented with position error, its integral and the
//! heading-error integral; discrete Riccati equation by doubling) holds the hover point and a
//! heading relative to the wind; `paper-open` uses a low-gain version with random stick inputs.
//! The controller sees the true state ([`control`]).
//!
//! ## Timing and determinism
//!
//! RK4 at a fixed 2.5 ms step; `t_ns` from 0 when recording starts (after 20 s of settling);
//! messages in non-decreasing `t_ns` order across topics, each topic's `seq` from 0. A sensor
//! sample at `t` reflects the controls that acted before `t`; a command at `t` acts from `t` on
//! ([`simulation`]). The same scenario, seed, vehicle and version give byte-identical captures:
//! every random source is its own ChaCha20 stream of the seed ([`rng`]), no clock, no hash
//! iteration.
//!
//! ## API
//!
//! ```no_run
//! use heliwind_sim::{Scenario, write_capture};
//! use heliwind_shared::vehicle::Vehicle;
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let scenario = Scenario::by_name("paper-closed").ok_or("no such scenario")?;
//! let vehicle = Vehicle::default_r50()?;
//! let summary = write_capture(&scenario, &vehicle, 1, scenario.duration_s,
//!                             std::path::Path::new("paper.mcap"))?;
//! println!("hover error max {:.2} m", summary.position_error_max_m);
//! # Ok(()) }
//! ```

pub mod control;
pub mod dryden;
pub mod error;
pub mod linalg;
pub mod rng;
pub mod scenario;
pub mod sensors;
pub mod simulation;
pub mod truth;
pub mod wind;

use std::collections::BTreeMap;
use std::path::Path;

use heliwind_shared::capture::CaptureWriter;
use heliwind_shared::vehicle::Vehicle;

pub use control::FlightMode;
pub use error::SimError;
pub use scenario::{
    FlightParams, Installation, KNOT_MPS, Rates, STEP_NS, Scenario, ScenarioInfo, SensorParams,
    UNKNOWN_ROTOR_RPM, scenarios,
};
pub use sensors::{Faults, RotorTruth, TopicFaults};
pub use simulation::{Sample, Simulation, Summary};
pub use truth::Mismatch;
pub use wind::{TurbulenceParams, WindParams};

/// Runs `scenario` on `vehicle` with `seed` for `duration_s` of recording, handing every message
/// to `sink` in time order.
pub fn simulate(
    scenario: &Scenario,
    vehicle: &Vehicle,
    seed: u64,
    duration_s: f64,
    sink: &mut impl FnMut(Sample),
) -> Result<Summary, SimError> {
    let mut sim = Simulation::new(scenario, vehicle, seed, duration_s)?;
    for sample in sim.by_ref() {
        sink(sample);
    }
    Ok(sim.summary())
}

/// The metadata record of a simulated capture (name `heliwind.sim`).
pub fn capture_metadata(
    scenario: &Scenario,
    vehicle: &Vehicle,
    seed: u64,
    duration_s: f64,
) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("scenario".into(), scenario.name.clone());
    m.insert("seed".into(), seed.to_string());
    m.insert("duration_s".into(), format!("{duration_s}"));
    m.insert("vehicle".into(), vehicle.name.clone());
    m.insert(
        "simulator".into(),
        concat!("heliwind-sim ", env!("CARGO_PKG_VERSION")).into(),
    );
    m.insert(
        "parameters".into(),
        // Plain numbers, flags and names: serde_json cannot fail on them.
        serde_json::to_string(scenario).unwrap_or_else(|e| format!(r#"{{"error": "{e}"}}"#)),
    );
    m
}

/// Writes the capture of `scenario` on `vehicle` with `seed` and `duration_s` of recording to
/// `path` (MCAP, the contract's encoding) and returns its summary.
pub fn write_capture(
    scenario: &Scenario,
    vehicle: &Vehicle,
    seed: u64,
    duration_s: f64,
    path: &Path,
) -> Result<Summary, SimError> {
    let mut sim = Simulation::new(scenario, vehicle, seed, duration_s)?;
    let mut writer = CaptureWriter::create(path)?;
    writer.metadata(
        "heliwind.sim",
        capture_metadata(scenario, vehicle, seed, duration_s),
    )?;
    for sample in sim.by_ref() {
        sample
            .message()
            .write_to(&mut writer, sample.topic(), sample.t_ns())?;
    }
    writer.finish()?;
    Ok(sim.summary())
}
