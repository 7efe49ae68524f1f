//! The notch-filter stage: `/sensors/imu` in, `/filtered/imu` out, one sample
//! for one sample, plus the rotor speed of `/sensors/rotor` when it is
//! published, and what the filter knows of the vibration lines
//! (`/filtered/imu/status`: when it changes and once per second of vehicle
//! time). Message → [`NotchFilter`] → message; no IPC, no clock (time is the
//! samples' `t_ns`), no logging per sample.

use heliwind_shared::messages::{Imu, NotchStatus, RotorSpeed, health_status, notch_status};
use heliwind_shared::vehicle::Vehicle;

use crate::config::{ConfigError, NotchConfig};
use crate::notch::{CHANNELS, Counters, NotchFilter};

/// The stage the `heliwind-notch-filter` binary runs.
#[derive(Debug, Clone)]
pub struct NotchStage {
    filter: NotchFilter,
    /// (t_ns, status_changes) of the last status handed out.
    last_status: Option<(u64, u64)>,
}

/// Vehicle time between two repeats of an unchanged status, ns (so that a subscriber that
/// starts late, or a restarted estimator, learns it within a second).
pub const STATUS_PERIOD_NS: u64 = 1_000_000_000;

impl NotchStage {
    /// Builds the stage; the vehicle's `[rotor]` table is used when the config
    /// has `source = "vehicle"` (without one the tracker finds the lines).
    ///
    /// # Errors
    /// As [`NotchFilter::new`]: `source = "vehicle"` with a vehicle that has no
    /// `[rotor]` and the tracker disabled, an unusable `[rotor]`, or a derived
    /// line at or above Nyquist.
    pub fn new(config: &NotchConfig, vehicle: &Vehicle) -> Result<Self, ConfigError> {
        Ok(Self {
            filter: NotchFilter::new(config, vehicle.rotor.as_ref())?,
            last_status: None,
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

    /// The status to publish *before* the filtered sample of `imu` (so that a subscriber has
    /// it when that sample arrives): after the first sample, on every change of the flags or
    /// of the set of notches, and every [`STATUS_PERIOD_NS`] of vehicle time; else `None`.
    /// Call it after [`NotchStage::process`] of the same sample.
    pub fn take_status(&mut self, imu: &Imu) -> Option<NotchStatus> {
        let changes = self.filter.status_changes();
        let due = match self.last_status {
            None => true,
            Some((t, c)) => c != changes || imu.t_ns.saturating_sub(t) >= STATUS_PERIOD_NS,
        };
        if !due {
            return None;
        }
        self.last_status = Some((imu.t_ns, changes));
        let v = self.filter.vibration_status();
        Some(NotchStatus {
            seq: 0,
            t_ns: imu.t_ns,
            ingest_ns: imu.ingest_ns,
            flags: v.flags,
            lines: v.lines as u32,
            line_hz: v.line_hz,
            notch_hz: v.notch_hz,
        })
    }

    /// The service's health condition bits ([`health_status`]): still searching for the
    /// vibration lines, none found, or a cross-check mismatch.
    pub fn health_status(&self) -> u32 {
        let flags = self.filter.vibration_status().flags;
        let mut bits = 0;
        if flags & notch_status::SEARCHING != 0 {
            bits |= health_status::VIBRATION_SEARCHING;
        }
        if flags & notch_status::NONE_FOUND != 0 {
            bits |= health_status::VIBRATION_NONE_FOUND;
        }
        if flags & notch_status::MISMATCH != 0 {
            bits |= health_status::VIBRATION_MISMATCH;
        }
        bits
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
