//! The notch-filter stage: `/sensors/imu` in, `/filtered/imu` out, one sample
//! for one sample, plus the rotor speed of `/sensors/rotor` when it is
//! published, and what the filter knows of the vibration lines
//! (`/filtered/imu/status`: when it changes and once per second of vehicle
//! time). Message → [`NotchFilter`] → message; no IPC, no clock (time is the
//! samples' `t_ns`), no logging per sample.

use std::collections::VecDeque;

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

/// What one wake-up of the service received, applied in time order.
///
/// The IMU is drained first, then the rotor speed: every rotor sample sensor-bridge published
/// before the newest IMU sample is then in hand, and [`TimeMerge::release`] applies each rotor
/// sample before the first IMU sample that is not earlier than it — so the filtered output does
/// not depend on how the event loop batched the two (replay determinism).
#[derive(Debug)]
pub struct TimeMerge {
    imu: VecDeque<Imu>,
    rotor: VecDeque<RotorSpeed>,
    refused: u64,
}

/// Rotor samples held for the IMU sample that follows them (seconds at the rotor's rate; the
/// queue is emptied on every wake-up that brings IMU samples).
pub const ROTOR_QUEUE: usize = 256;

impl Default for TimeMerge {
    fn default() -> Self {
        Self::new()
    }
}

impl TimeMerge {
    /// Empty queues, allocated once (the IMU queue holds a subscriber's whole buffer).
    pub fn new() -> Self {
        Self {
            imu: VecDeque::with_capacity(
                heliwind_shared::topics::SENSORS_IMU
                    .spec
                    .qos
                    .subscriber_buffer,
            ),
            rotor: VecDeque::with_capacity(ROTOR_QUEUE),
            refused: 0,
        }
    }

    /// An IMU sample, in the order received.
    pub fn imu(&mut self, imu: Imu) {
        self.imu.push_back(imu);
    }

    /// A rotor-speed sample; refused (and counted) when [`ROTOR_QUEUE`] are already waiting.
    pub fn rotor(&mut self, rotor: RotorSpeed) {
        if self.rotor.len() < ROTOR_QUEUE {
            self.rotor.push_back(rotor);
        } else {
            self.refused += 1;
        }
    }

    /// Rotor samples refused because the queue was full.
    pub fn refused(&self) -> u64 {
        self.refused
    }

    /// Filters every IMU sample held, each after the rotor samples not later than it; `out`
    /// gets the input, the filtered sample and the status to publish before it
    /// ([`NotchStage::take_status`]).
    pub fn release(
        &mut self,
        stage: &mut NotchStage,
        mut out: impl FnMut(&Imu, Imu, Option<NotchStatus>),
    ) {
        while let Some(imu) = self.imu.pop_front() {
            while let Some(r) = self.rotor.pop_front_if(|r| r.t_ns <= imu.t_ns) {
                stage.on_rotor(&r);
            }
            let filtered = stage.process(&imu);
            let status = stage.take_status(&imu);
            out(&imu, filtered, status);
        }
    }
}

/// One log line for a vibration status (call it when the flags change, never per sample).
pub fn log_status(s: &NotchStatus) {
    let lines = s.line_hz.get(..s.lines as usize).unwrap_or_default();
    let used = s.notch_hz.iter().take_while(|f| **f > 0.0).count();
    let notches = s.notch_hz.get(..used).unwrap_or_default();
    if s.flags & notch_status::SEARCHING != 0 {
        tracing::info!(
            "no rotor speed known: searching the IMU spectrum for the vibration lines; \
             estimates are marked (status bit 64) until one is found"
        );
    } else if s.flags & notch_status::NONE_FOUND != 0 {
        tracing::warn!("no vibration line above the tracker's margin: nothing to notch");
    } else {
        tracing::info!("vibration lines {lines:.2?} Hz; notches at {notches:.2?} Hz");
    }
    if s.flags & notch_status::MISMATCH != 0 {
        tracing::warn!(
            "cross-check: a measured vibration line ({lines:.2?} Hz) is far from every notch \
             ({notches:.2?} Hz); check the vehicle's [rotor] table or the notch config"
        );
    }
}
