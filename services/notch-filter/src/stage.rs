//! The notch-filter stage: `/sensors/imu` in, `/filtered/imu` out, one sample
//! for one sample, plus the rotor speed of `/sensors/rotor` when it is
//! published. Message → [`NotchFilter`] → message; no IPC, no clock (time is
//! the samples' `t_ns`), no logging per sample.

use heliwind_shared::messages::{Imu, RotorSpeed};
use heliwind_shared::vehicle::Vehicle;

use crate::config::{ConfigError, NotchConfig};
use crate::notch::{CHANNELS, Counters, NotchFilter};

/// The stage the `heliwind-notch-filter` binary runs.
#[derive(Debug, Clone)]
pub struct NotchStage {
    filter: NotchFilter,
}

impl NotchStage {
    /// Builds the stage; the vehicle's `[rotor]` table is used when the config
    /// has `source = "vehicle"`.
    ///
    /// # Errors
    /// As [`NotchFilter::new`]: `source = "vehicle"` with a vehicle that has no
    /// usable `[rotor]`, or a derived line at or above Nyquist.
    pub fn new(config: &NotchConfig, vehicle: &Vehicle) -> Result<Self, ConfigError> {
        Ok(Self {
            filter: NotchFilter::new(config, vehicle.rotor.as_ref())?,
        })
    }

    /// Filters one IMU sample. `t_ns` and `ingest_ns` are carried over, so is
    /// `seq` (the publisher numbers what it publishes). Never fails.
    pub fn process(&mut self, imu: &Imu) -> Imu {
        let [g0, g1, g2] = imu.gyro_radps;
        let [a0, a1, a2] = imu.accel_mps2;
        let x: [f64; CHANNELS] = [g0, g1, g2, a0, a1, a2];
        let [g0, g1, g2, a0, a1, a2] = self.filter.process(imu.t_ns, x);
        Imu {
            seq: imu.seq,
            t_ns: imu.t_ns,
            ingest_ns: imu.ingest_ns,
            gyro_radps: [g0, g1, g2],
            accel_mps2: [a0, a1, a2],
        }
    }

    /// Takes a measured rotor speed (`/sensors/rotor`): see
    /// [`NotchFilter::set_rotor_rpm`] (bounded, rate-limited, no effect without
    /// `[vehicle.follow]`).
    pub fn on_rotor(&mut self, rotor: &RotorSpeed) {
        self.filter.set_rotor_rpm(rotor.main_rpm);
    }

    /// What the filter absorbed, for `/health/notch-filter`: `nan_resets` and
    /// `timestamp_faults` are rejected input, `rate_changes` redesigns.
    pub fn counters(&self) -> Counters {
        self.filter.counters()
    }

    /// The filter, for inspection (sections, design rate, tuned rotor speed).
    pub fn filter(&self) -> &NotchFilter {
        &self.filter
    }
}
