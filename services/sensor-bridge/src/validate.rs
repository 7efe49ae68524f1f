//! Validation of raw input samples: finite, strictly increasing time per topic, plausible.
//!
//! The limits are wide on purpose: they catch a broken sensor or a corrupt file (a NaN burst, a
//! spike of 1e6, a clock that jumps back), not a hard manoeuvre. The estimator gates innovations
//! on top of this.

use std::collections::BTreeMap;

use heliwind_shared::capture::AnyMessage;
use heliwind_shared::limits;

/// Why a sample was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Rejection {
    /// A field is NaN or infinite.
    NonFinite,
    /// Its time is not after the previous sample of its topic.
    TimeNotIncreasing,
    /// Its time is beyond 2^53 ns (JSON readers lose precision).
    TimeTooLarge,
    /// A value is outside the plausible range.
    OutOfRange,
}

impl Rejection {
    /// A short name for summaries.
    pub fn name(self) -> &'static str {
        match self {
            Rejection::NonFinite => "non_finite",
            Rejection::TimeNotIncreasing => "time_not_increasing",
            Rejection::TimeTooLarge => "time_too_large",
            Rejection::OutOfRange => "out_of_range",
        }
    }
}

/// Plausibility limits (absolute values).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Body rate, rad/s.
    pub gyro_radps: f64,
    /// Specific force, m/s².
    pub accel_mps2: f64,
    /// Velocity, m/s.
    pub velocity_mps: f64,
    /// Airspeed, m/s.
    pub airspeed_mps: f64,
    /// Control signal, units of B.
    pub control: f64,
    /// Wind (reference topics), m/s.
    pub wind_mps: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            gyro_radps: limits::GYRO_RADPS,
            accel_mps2: limits::ACCEL_MPS2,
            velocity_mps: limits::VELOCITY_MPS,
            airspeed_mps: limits::AIRSPEED_MPS,
            control: limits::CONTROL,
            wind_mps: limits::WIND_MPS,
        }
    }
}

/// Checks samples one topic at a time, in arrival order.
#[derive(Debug, Clone, Default)]
pub struct Validator {
    limits: Limits,
    last_t: BTreeMap<String, u64>,
}

fn within(values: &[f64], limit: f64) -> Result<(), Rejection> {
    if values.iter().any(|v| !v.is_finite()) {
        return Err(Rejection::NonFinite);
    }
    if values.iter().any(|v| v.abs() > limit) {
        return Err(Rejection::OutOfRange);
    }
    Ok(())
}

impl Validator {
    /// A validator with the given limits.
    pub fn new(limits: Limits) -> Self {
        Validator {
            limits,
            last_t: BTreeMap::new(),
        }
    }

    /// Accepts or rejects `msg` arriving on `topic`.
    pub fn check(&mut self, topic: &str, msg: &AnyMessage) -> Result<(), Rejection> {
        let t = msg.t_ns();
        if t >= 1 << 53 {
            return Err(Rejection::TimeTooLarge);
        }
        if let Some(last) = self.last_t.get(topic)
            && t <= *last
        {
            return Err(Rejection::TimeNotIncreasing);
        }
        let l = &self.limits;
        match msg {
            AnyMessage::Imu(m) => {
                within(&m.gyro_radps, l.gyro_radps)?;
                within(&m.accel_mps2, l.accel_mps2)?;
            }
            AnyMessage::Ins(m) => {
                within(&m.euler_rad, 2.0 * core::f64::consts::PI)?;
                if m.euler_rad[1].abs() > core::f64::consts::FRAC_PI_2 {
                    return Err(Rejection::OutOfRange);
                }
                within(&m.vel_ned_mps, l.velocity_mps)?;
                within(&m.pos_ned_m, 1e7)?;
            }
            AnyMessage::Air(m) => {
                within(&[m.airspeed_mps], l.airspeed_mps)?;
                within(&[m.density_kgpm3], 3.0)?;
                if m.airspeed_mps < 0.0 || m.density_kgpm3 < 0.0 {
                    return Err(Rejection::OutOfRange);
                }
            }
            AnyMessage::Controls(m) => within(&m.controls, l.control)?,
            AnyMessage::RotorSpeed(m) => within(&[m.main_rpm], 1e5)?,
            AnyMessage::Anemometer(m) => within(&m.wind_ned_mps, l.wind_mps)?,
            AnyMessage::TruthWind(m) => {
                within(&m.wind_ned_mps, l.wind_mps)?;
                within(&m.sustained_ned_mps, l.wind_mps)?;
            }
            AnyMessage::TruthState(m) => {
                within(&m.state, 1e6)?;
                within(&m.controls, l.control)?;
            }
            // Pipeline outputs in a log are not inputs: they are not republished.
            _ => {}
        }
        self.last_t.insert(topic.to_owned(), t);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use heliwind_shared::messages::{Air, Imu};

    #[test]
    fn nan_time_reversal_and_spikes_are_rejected_with_their_reason() {
        let mut v = Validator::default();
        let imu = |t, g: f64| {
            AnyMessage::Imu(Imu {
                t_ns: t,
                gyro_radps: [g, 0.0, 0.0],
                accel_mps2: [0.0, 0.0, -9.81],
                ..Default::default()
            })
        };
        assert_eq!(v.check("/sensors/imu", &imu(10, 0.1)), Ok(()));
        assert_eq!(
            v.check("/sensors/imu", &imu(20, f64::NAN)),
            Err(Rejection::NonFinite)
        );
        assert_eq!(
            v.check("/sensors/imu", &imu(5, 0.1)),
            Err(Rejection::TimeNotIncreasing)
        );
        assert_eq!(
            v.check("/sensors/imu", &imu(10, 0.1)),
            Err(Rejection::TimeNotIncreasing)
        );
        assert_eq!(
            v.check("/sensors/imu", &imu(30, 1e6)),
            Err(Rejection::OutOfRange)
        );
        assert_eq!(v.check("/sensors/imu", &imu(40, 0.2)), Ok(()));
        let air = |s| {
            AnyMessage::Air(Air {
                t_ns: 1,
                airspeed_mps: s,
                density_kgpm3: 1.2,
                ..Default::default()
            })
        };
        assert_eq!(
            v.check("/sensors/air", &air(-1.0)),
            Err(Rejection::OutOfRange)
        );
        assert_eq!(v.check("/sensors/air", &air(3.0)), Ok(()));
    }
}
