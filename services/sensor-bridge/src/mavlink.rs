//! A live source: the autopilot's MAVLink stream mapped onto the raw topics.
//!
//! [`Mapper`] is the mapping alone (no socket, no clock), message by message:
//!
//! | MAVLink | topic | conversion |
//! |---|---|---|
//! | `HIGHRES_IMU` (105), or `SCALED_IMU` (26) / `RAW_IMU` (27) | `/sensors/imu` | m/s², rad/s as sent; `SCALED_IMU`/`RAW_IMU` in milli-g and mrad/s (ArduPilot sends `RAW_IMU` scaled so) |
//! | `ATTITUDE` (30) + `LOCAL_POSITION_NED` (32) | `/sensors/ins` | one INS sample per position, at its time, with the attitude of the same time or interpolated between the two around it |
//! | `SCALED_PRESSURE` (29) | `/sensors/air` | V = √(2 Δp / ρ), ρ = p / (R T) from its static pressure and temperature (the vehicle file's density when those are missing) |
//! | `VFR_HUD` (74), when the vehicle file asks | `/sensors/air` | its indicated airspeed made true, √(ρ₀/ρ) with ρ of the latest `SCALED_PRESSURE` |
//! | `SERVO_OUTPUT_RAW` (36) or `ACTUATOR_OUTPUT_STATUS` (375) | `/fcs/controls` | through the vehicle file's `[mavlink]` table (normalised outputs, inverse mixer) |
//!
//! **The vehicle clock** is the autopilot's time since boot (`time_usec`, `time_boot_ms`), in ns.
//! The first IMU message type that arrives is the IMU source; the others are ignored (an
//! ArduPilot sends several). `SERVO_OUTPUT_RAW`'s 32-bit µs stamp wraps every 71.6 min: it is
//! unwrapped to the value nearest the IMU clock. `VFR_HUD` carries no time: it gets the latest IMU
//! time. **A reboot of the autopilot** (its IMU clock goes back by more than
//! [`CLOCK_RESET_NS`]) is counted, and from then on the autopilot's times are shifted so that the
//! vehicle clock of the pipeline goes on 1 s after the last sample before the reboot: the
//! pipeline sees a 1 s hole (the estimator re-initialises from the next INS sample, keeping the
//! wind), never time going back.
//!
//! **Arrival order** is not time order on a real link: the autopilot sends each message type
//! from its own schedule, a packet can overtake another, and an INS sample is made only when
//! the attitude of its time has arrived. [`Reorder`] holds each sample for a short span of
//! vehicle time (25 ms by default) and lets them go in time order, so that the estimator fuses
//! every sample at the filter step of its time, as a replay of the same samples does.
//!
//! **Link accounting** ([`LinkStats`]) follows each sender's packet sequence number: a gap is
//! counted lost, a repeat duplicated, a packet older than the last one reordered. Duplicated and
//! reordered samples then fail the per-topic time check of the validator and are never
//! published twice or out of order.

use std::collections::VecDeque;

use heliwind_shared::capture::AnyMessage;
use heliwind_shared::messages::{Air, Controls, Imu, Ins};
use heliwind_shared::topics;
use heliwind_shared::vehicle::mavlink::{AirspeedFrom, ControlsFrom, MAX_OUTPUTS, MavlinkMap};
use mavlink::MavHeader;
use mavlink::dialects::ardupilotmega::MavMessage;

use crate::source::{REPUBLISHED, Sample};

/// An IMU clock that goes back by more than this is an autopilot reboot, ns.
pub const CLOCK_RESET_NS: u64 = 1_000_000_000;
/// The hole the pipeline sees at a reboot, ns.
pub const REBOOT_HOLE_NS: u64 = 1_000_000_000;
/// Two attitude samples further apart than this are not interpolated between, ns.
pub const ATTITUDE_SPAN_NS: u64 = 100_000_000;

/// A packet at most this many behind the last one of its sender is a reordered one (modulo 256:
/// 224 is 32 behind); further behind, the sender restarted its sequence.
const REORDER_WINDOW: u16 = 224;

/// Standard gravity, m/s² (the milli-g of `SCALED_IMU`).
const G0: f64 = 9.80665;
/// Specific gas constant of dry air, J/(kg·K).
const R_AIR: f64 = 287.05;
/// Sea-level standard density, kg/m³ (indicated airspeed's reference).
const RHO0: f64 = 1.225;

/// What the link did, for health and the summary.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// MAVLink packets received (any message).
    pub packets: u64,
    /// Packets missing from a sender's sequence.
    pub lost: u64,
    /// Packets received twice.
    pub duplicated: u64,
    /// Packets received after a later one of the same sender.
    pub reordered: u64,
    /// Reboots of the autopilot (its clock went back).
    pub clock_resets: u64,
    /// Messages that map to no topic (other types, a second IMU type, controls without a
    /// `[mavlink]` table).
    pub ignored: u64,
    /// Position samples that found no attitude around their time (no INS sample made).
    pub ins_unpaired: u64,
    /// Frames the reader could not decode (bad checksum, unknown message).
    pub undecodable: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ImuSource {
    HighRes,
    Scaled,
    Raw,
}

#[derive(Debug, Clone, Copy)]
struct Attitude {
    t_ns: u64,
    euler_rad: [f64; 3],
}

#[derive(Debug, Clone, Copy)]
struct Position {
    t_ns: u64,
    pos_ned_m: [f64; 3],
    vel_ned_mps: [f64; 3],
}

/// The autopilot's clock mapped onto the pipeline's vehicle clock.
#[derive(Debug, Clone, Copy, Default)]
struct Clock {
    /// Added to the autopilot's times, ns (nonzero after a reboot).
    offset_ns: u64,
    /// The latest IMU time of this boot, autopilot clock, ns.
    imu_raw_ns: Option<u64>,
}

impl Clock {
    /// An IMU time: detects a reboot (returns true) and maps it.
    fn imu(&mut self, raw_ns: u64) -> (u64, bool) {
        let reset = self
            .imu_raw_ns
            .is_some_and(|last| raw_ns.saturating_add(CLOCK_RESET_NS) < last);
        if reset && let Some(last) = self.imu_raw_ns {
            let last_t = last.saturating_add(self.offset_ns);
            self.offset_ns = last_t.saturating_add(REBOOT_HOLE_NS).saturating_sub(raw_ns);
        }
        if self.imu_raw_ns.is_none_or(|last| raw_ns > last) || reset {
            self.imu_raw_ns = Some(raw_ns);
        }
        (raw_ns.saturating_add(self.offset_ns), reset)
    }

    /// Any other time of the autopilot.
    fn map(&self, raw_ns: u64) -> u64 {
        raw_ns.saturating_add(self.offset_ns)
    }

    /// A wrapping 32-bit µs stamp, unwrapped to the value nearest the IMU clock, in ns.
    fn unwrap_us32(&self, us: u32) -> u64 {
        let Some(reference) = self.imu_raw_ns.map(|ns| ns / 1_000) else {
            return u64::from(us) * 1_000;
        };
        let delta = i64::from(us.wrapping_sub(reference as u32) as i32);
        (reference as i64 + delta).max(0) as u64 * 1_000
    }

    /// The latest IMU time on the pipeline's clock.
    fn now(&self) -> Option<u64> {
        self.imu_raw_ns.map(|raw| self.map(raw))
    }
}

/// MAVLink messages → raw samples (see the module documentation).
#[derive(Debug)]
pub struct Mapper {
    map: Option<MavlinkMap>,
    fallback_density_kgpm3: f64,
    clock: Clock,
    imu_source: Option<ImuSource>,
    attitude: [Option<Attitude>; 2],
    pending_position: Option<Position>,
    density_kgpm3: Option<f64>,
    gyro_radps: [f64; 3],
    /// Per sender (system, component): 1 + the last in-order sequence number, 0 before the first.
    next_seq: Box<[u16]>,
    stats: LinkStats,
}

impl Mapper {
    /// A mapper with the vehicle file's `[mavlink]` table (`None`: no controls from MAVLink) and
    /// its air density (used when the autopilot sends no static pressure and temperature).
    pub fn new(map: Option<MavlinkMap>, fallback_density_kgpm3: f64) -> Self {
        Mapper {
            map,
            fallback_density_kgpm3,
            clock: Clock::default(),
            imu_source: None,
            attitude: [None, None],
            pending_position: None,
            density_kgpm3: None,
            gyro_radps: [0.0; 3],
            next_seq: vec![0; 1 << 16].into_boxed_slice(),
            stats: LinkStats::default(),
        }
    }

    /// What the link did so far.
    pub fn stats(&self) -> LinkStats {
        self.stats
    }

    /// The latest gyro sample (for the INS lever-arm correction), rad/s.
    pub fn gyro_radps(&self) -> [f64; 3] {
        self.gyro_radps
    }

    /// Counts a frame the reader could not decode.
    pub fn undecodable(&mut self) {
        self.stats.undecodable += 1;
    }

    /// One received message; the sample it completes, if any.
    pub fn on_message(&mut self, header: &MavHeader, message: &MavMessage) -> Option<Sample> {
        self.count_packet(header);
        match message {
            MavMessage::HIGHRES_IMU(m) => self.imu(
                ImuSource::HighRes,
                m.time_usec.saturating_mul(1_000),
                [m.xgyro, m.ygyro, m.zgyro].map(f64::from),
                [m.xacc, m.yacc, m.zacc].map(f64::from),
            ),
            MavMessage::SCALED_IMU(m) => self.imu(
                ImuSource::Scaled,
                u64::from(m.time_boot_ms) * 1_000_000,
                [m.xgyro, m.ygyro, m.zgyro].map(|w| f64::from(w) * 1e-3),
                [m.xacc, m.yacc, m.zacc].map(|a| f64::from(a) * 1e-3 * G0),
            ),
            MavMessage::RAW_IMU(m) => self.imu(
                ImuSource::Raw,
                m.time_usec.saturating_mul(1_000),
                [m.xgyro, m.ygyro, m.zgyro].map(|w| f64::from(w) * 1e-3),
                [m.xacc, m.yacc, m.zacc].map(|a| f64::from(a) * 1e-3 * G0),
            ),
            MavMessage::ATTITUDE(m) => self.attitude(Attitude {
                t_ns: self.clock.map(u64::from(m.time_boot_ms) * 1_000_000),
                euler_rad: [m.roll, m.pitch, m.yaw].map(f64::from),
            }),
            MavMessage::LOCAL_POSITION_NED(m) => self.position(Position {
                t_ns: self.clock.map(u64::from(m.time_boot_ms) * 1_000_000),
                pos_ned_m: [m.x, m.y, m.z].map(f64::from),
                vel_ned_mps: [m.vx, m.vy, m.vz].map(f64::from),
            }),
            MavMessage::SCALED_PRESSURE(m) => self.pressure(
                self.clock.map(u64::from(m.time_boot_ms) * 1_000_000),
                f64::from(m.press_abs),
                f64::from(m.press_diff),
                f64::from(m.temperature),
            ),
            MavMessage::VFR_HUD(m) => self.indicated_airspeed(f64::from(m.airspeed)),
            MavMessage::SERVO_OUTPUT_RAW(m) if m.port == 0 => {
                let t_ns = self.clock.map(self.clock.unwrap_us32(m.time_usec));
                let raw = [
                    m.servo1_raw,
                    m.servo2_raw,
                    m.servo3_raw,
                    m.servo4_raw,
                    m.servo5_raw,
                    m.servo6_raw,
                    m.servo7_raw,
                    m.servo8_raw,
                    m.servo9_raw,
                    m.servo10_raw,
                    m.servo11_raw,
                    m.servo12_raw,
                    m.servo13_raw,
                    m.servo14_raw,
                    m.servo15_raw,
                    m.servo16_raw,
                ];
                let mut values = [0.0; MAX_OUTPUTS];
                for (v, r) in values.iter_mut().zip(raw) {
                    *v = f64::from(r);
                }
                self.controls(ControlsFrom::ServoOutputRaw, t_ns, &values)
            }
            MavMessage::ACTUATOR_OUTPUT_STATUS(m) => {
                let t_ns = self.clock.map(m.time_usec.saturating_mul(1_000));
                let values = m.actuator.map(f64::from);
                self.controls(ControlsFrom::ActuatorOutputStatus, t_ns, &values)
            }
            MavMessage::HEARTBEAT(_) => None,
            _ => self.ignore(),
        }
    }

    fn ignore(&mut self) -> Option<Sample> {
        self.stats.ignored += 1;
        None
    }

    fn count_packet(&mut self, header: &MavHeader) {
        self.stats.packets += 1;
        let sender = (usize::from(header.system_id as u8) << 8) | usize::from(header.component_id);
        let slot = &mut self.next_seq[sender];
        let seq = u16::from(header.sequence);
        if *slot == 0 {
            *slot = seq + 1;
            return;
        }
        let expected = *slot & 0xFF;
        match (seq + 256 - expected) & 0xFF {
            0 => *slot = seq + 1,
            // The same number as the last one: a duplicate.
            255 => self.stats.duplicated += 1,
            gap @ 1..=127 => {
                self.stats.lost += u64::from(gap);
                *slot = seq + 1;
            }
            // A little behind the last one: it arrived late and was counted lost when its
            // successor came.
            REORDER_WINDOW..=254 => {
                self.stats.reordered += 1;
                self.stats.lost = self.stats.lost.saturating_sub(1);
            }
            // Far behind: the sender started its sequence again (a reboot): follow it.
            _ => *slot = seq + 1,
        }
    }

    fn imu(
        &mut self,
        source: ImuSource,
        raw_ns: u64,
        gyro_radps: [f64; 3],
        accel_mps2: [f64; 3],
    ) -> Option<Sample> {
        if *self.imu_source.get_or_insert(source) != source {
            return self.ignore();
        }
        let (t_ns, reset) = self.clock.imu(raw_ns);
        if reset {
            self.stats.clock_resets += 1;
            // What was buffered belongs to the old boot.
            self.attitude = [None, None];
            self.pending_position = None;
            tracing::warn!(
                clock_resets = self.stats.clock_resets,
                "the autopilot's clock went back (a reboot): the pipeline's vehicle clock goes on after a 1 s hole"
            );
        }
        self.gyro_radps = gyro_radps;
        Some(Sample {
            topic: topics::SENSORS_IMU.name(),
            message: AnyMessage::Imu(Imu {
                t_ns,
                gyro_radps,
                accel_mps2,
                ..Imu::default()
            }),
        })
    }

    fn attitude(&mut self, a: Attitude) -> Option<Sample> {
        self.attitude = [self.attitude[1], Some(a)];
        let p = self.pending_position?;
        if p.t_ns > a.t_ns {
            return None;
        }
        self.pending_position = None;
        self.paired(p)
    }

    fn position(&mut self, p: Position) -> Option<Sample> {
        match self.attitude[1] {
            Some(latest) if latest.t_ns < p.t_ns => {
                // The attitude of its time has not come yet: wait for the next one.
                if self.pending_position.replace(p).is_some() {
                    self.stats.ins_unpaired += 1;
                }
                None
            }
            _ => self.paired(p),
        }
    }

    /// An INS sample for `p` with the attitude at its time, if the attitude samples reach it.
    fn paired(&mut self, p: Position) -> Option<Sample> {
        let euler_rad = match self.attitude {
            [_, Some(b)] if b.t_ns == p.t_ns => Some(b.euler_rad),
            [Some(a), Some(b)]
                if a.t_ns <= p.t_ns && p.t_ns < b.t_ns && b.t_ns - a.t_ns <= ATTITUDE_SPAN_NS =>
            {
                let w = (p.t_ns - a.t_ns) as f64 / (b.t_ns - a.t_ns) as f64;
                Some(std::array::from_fn(|i| {
                    a.euler_rad[i] + w * wrap_pi(b.euler_rad[i] - a.euler_rad[i])
                }))
            }
            _ => None,
        };
        let Some(euler_rad) = euler_rad else {
            self.stats.ins_unpaired += 1;
            return None;
        };
        Some(Sample {
            topic: topics::SENSORS_INS.name(),
            message: AnyMessage::Ins(Ins {
                t_ns: p.t_ns,
                euler_rad,
                vel_ned_mps: p.vel_ned_mps,
                pos_ned_m: p.pos_ned_m,
                ..Ins::default()
            }),
        })
    }

    fn pressure(
        &mut self,
        t_ns: u64,
        press_abs_hpa: f64,
        press_diff_hpa: f64,
        temperature_cdeg: f64,
    ) -> Option<Sample> {
        let kelvin = temperature_cdeg * 0.01 + 273.15;
        let measured = (press_abs_hpa > 0.0 && kelvin > 150.0)
            .then(|| press_abs_hpa * 100.0 / (R_AIR * kelvin))
            .filter(|rho| rho.is_finite());
        self.density_kgpm3 = measured;
        if self.airspeed_from() != AirspeedFrom::ScaledPressure {
            return None;
        }
        let rho = measured.unwrap_or(self.fallback_density_kgpm3);
        // A Pitot's differential pressure below zero is noise about zero airspeed.
        let airspeed_mps = (2.0 * press_diff_hpa.max(0.0) * 100.0 / rho).sqrt();
        Some(air_sample(t_ns, airspeed_mps, measured.unwrap_or(0.0)))
    }

    fn indicated_airspeed(&mut self, ias_mps: f64) -> Option<Sample> {
        if self.airspeed_from() != AirspeedFrom::VfrHud {
            return self.ignore();
        }
        let t_ns = self.clock.now()?;
        let rho = self.density_kgpm3.unwrap_or(self.fallback_density_kgpm3);
        Some(air_sample(
            t_ns,
            ias_mps.max(0.0) * (RHO0 / rho).sqrt(),
            self.density_kgpm3.unwrap_or(0.0),
        ))
    }

    fn airspeed_from(&self) -> AirspeedFrom {
        self.map
            .as_ref()
            .map_or(AirspeedFrom::ScaledPressure, |m| m.airspeed_from)
    }

    fn controls(&mut self, from: ControlsFrom, t_ns: u64, values: &[f64]) -> Option<Sample> {
        let Some(controls) = self
            .map
            .as_ref()
            .filter(|m| m.controls_from == from)
            .and_then(|m| m.controls(values))
        else {
            return self.ignore();
        };
        Some(Sample {
            topic: topics::FCS_CONTROLS.name(),
            message: AnyMessage::Controls(Controls {
                t_ns,
                controls,
                ..Controls::default()
            }),
        })
    }
}

fn air_sample(t_ns: u64, airspeed_mps: f64, density_kgpm3: f64) -> Sample {
    Sample {
        topic: topics::SENSORS_AIR.name(),
        message: AnyMessage::Air(Air {
            t_ns,
            airspeed_mps,
            density_kgpm3,
            ..Air::default()
        }),
    }
}

/// An angle difference wrapped to (−π, π].
fn wrap_pi(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w == -PI { PI } else { w }
}

/// Samples in flight in a [`Reorder`] (seconds of a fast link).
pub const REORDER_CAPACITY: usize = 1024;

/// Holds samples for `hold_ns` of vehicle time behind the newest IMU sample and releases them in
/// time order (ties in [`REPUBLISHED`] order, the IMU last). Allocated once; when full, the
/// oldest sample goes out first.
#[derive(Debug)]
pub struct Reorder {
    hold_ns: u64,
    newest_imu_ns: Option<u64>,
    samples: VecDeque<Sample>,
}

fn order_key(s: &Sample) -> (u64, usize) {
    let rank = REPUBLISHED
        .iter()
        .position(|t| *t == s.topic)
        .unwrap_or(REPUBLISHED.len());
    (s.message.t_ns(), rank)
}

impl Reorder {
    /// A buffer that holds samples for `hold_ns` (0: they go out as they come).
    pub fn new(hold_ns: u64) -> Self {
        Reorder {
            hold_ns,
            newest_imu_ns: None,
            samples: VecDeque::with_capacity(REORDER_CAPACITY),
        }
    }

    /// Adds a sample in its place; returns the oldest one when the buffer was full.
    pub fn push(&mut self, sample: Sample) -> Option<Sample> {
        if matches!(sample.message, AnyMessage::Imu(_)) {
            let t = sample.message.t_ns();
            self.newest_imu_ns = Some(self.newest_imu_ns.map_or(t, |n| n.max(t)));
        }
        let evicted = if self.samples.len() == REORDER_CAPACITY {
            self.samples.pop_front()
        } else {
            None
        };
        let key = order_key(&sample);
        let at = self
            .samples
            .iter()
            .rposition(|s| order_key(s) <= key)
            .map_or(0, |i| i + 1);
        self.samples.insert(at, sample);
        evicted
    }

    /// The oldest sample, if it is `hold_ns` or more behind the newest IMU sample.
    pub fn pop_ready(&mut self) -> Option<Sample> {
        let front = self.samples.front()?;
        let ready = self.hold_ns == 0
            || self
                .newest_imu_ns
                .is_some_and(|n| front.message.t_ns().saturating_add(self.hold_ns) <= n);
        if ready {
            self.samples.pop_front()
        } else {
            None
        }
    }

    /// The oldest sample, whatever its time (the link paused, or the bridge stops).
    pub fn pop_any(&mut self) -> Option<Sample> {
        self.samples.pop_front()
    }

    /// Samples held.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Nothing held.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }
}
