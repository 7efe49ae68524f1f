//! Physical ranges of the contract's signals: a value outside them is a broken sensor, a unit
//! error or a corrupt file, not flight. They are wide on purpose (a hard manoeuvre stays well
//! inside) and shared, so that sensor-bridge's validation, the report and the vibration survey
//! draw the line in the same place.

/// Largest body rate, rad/s (573°/s).
pub const GYRO_RADPS: f64 = 10.0;
/// Largest specific force, m/s² (16 g).
pub const ACCEL_MPS2: f64 = 160.0;
/// Largest velocity component, m/s.
pub const VELOCITY_MPS: f64 = 150.0;
/// Largest airspeed, m/s.
pub const AIRSPEED_MPS: f64 = 150.0;
/// Largest control signal, units of B.
pub const CONTROL: f64 = 1e3;
/// Largest wind component, m/s (155 kt: beyond any flyable wind).
pub const WIND_MPS: f64 = 80.0;
/// Largest reported 1σ of a wind component, m/s (the filter's initial uncertainty is far below).
pub const WIND_STD_MPS: f64 = 1e3;
