//! Integration tests of heliwind-sim, one binary.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

mod common;

/// The upwind anemometer leads the truth wind by distance over mean wind speed.
mod anemometer_lag;
/// Every scenario's capture validates against the contract when read back.
mod capture_contract;
/// Same scenario and seed → byte-identical captures; another seed → other turbulence.
mod determinism;
/// MIL-F-8785C Dryden turbulence: intensities and spectral shapes.
mod dryden_spectra;
/// The installation options (lever arm, control delays) and the harsh scenarios.
mod installation;
/// With every mismatch off the truth vehicle is the vehicle file.
mod model_consistency;
/// The paper's flight test: the autopilot holds the hover point and the heading.
mod paper_hover;
/// Sensor physics: lever-arm specific force, rotor vibration lines, noise.
mod sensors;
/// A vehicle built in code with a delay beyond 1 s is refused, not sized into memory.
mod vehicle_limits;
