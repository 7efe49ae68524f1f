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
use heliwind_shared::frames::wrap_pi;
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

#[cfg(test)]
mod tests {
    use mavlink::dialects::ardupilotmega::{
        ATTITUDE_DATA, HIGHRES_IMU_DATA, LOCAL_POSITION_NED_DATA, SCALED_IMU_DATA,
        SCALED_PRESSURE_DATA, SERVO_OUTPUT_RAW_DATA,
    };

    use super::*;

    fn header(sequence: u8) -> MavHeader {
        MavHeader {
            system_id: 1,
            component_id: 1,
            sequence,
        }
    }

    fn imu(mapper: &mut Mapper, seq: u8, time_usec: u64) -> Option<Sample> {
        mapper.on_message(
            &header(seq),
            &MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
                time_usec,
                zacc: -9.81,
                ..Default::default()
            }),
        )
    }

    fn t(sample: Option<Sample>) -> u64 {
        sample.map(|s| s.message.t_ns()).unwrap_or(u64::MAX)
    }

    #[test]
    fn a_reboot_of_the_autopilot_continues_the_clock_after_a_one_second_hole() {
        let mut m = Mapper::new(None, 1.225);
        assert_eq!(t(imu(&mut m, 0, 10_000_000)), 10_000_000_000);
        assert_eq!(t(imu(&mut m, 1, 10_005_000)), 10_005_000_000);
        // Back to 0.5 s: a reboot.
        assert_eq!(t(imu(&mut m, 0, 500_000)), 11_005_000_000);
        assert_eq!(t(imu(&mut m, 1, 505_000)), 11_010_000_000);
        assert_eq!(m.stats().clock_resets, 1);
        // Jitter of a few ms backwards is no reboot (the validator refuses the sample).
        assert_eq!(t(imu(&mut m, 2, 503_000)), 11_008_000_000);
        assert_eq!(m.stats().clock_resets, 1);
    }

    #[test]
    fn a_wrapped_32_bit_servo_stamp_is_unwrapped_near_the_imu_clock() {
        let mut m = Mapper::new(None, 1.225);
        let near_wrap_us = (1u64 << 32) - 1_000;
        imu(&mut m, 0, near_wrap_us + 3_000);
        let ns = m.clock.unwrap_us32(1_500);
        assert_eq!(ns, ((1u64 << 32) + 1_500) * 1_000);
        // Before the wrap, still before it.
        assert_eq!(
            m.clock.unwrap_us32(near_wrap_us as u32),
            near_wrap_us * 1_000
        );
    }

    #[test]
    fn a_position_gets_the_attitude_of_its_time_interpolated_across_the_yaw_wrap() {
        let mut m = Mapper::new(None, 1.225);
        let attitude = |ms: u32, yaw: f32| {
            MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: ms,
                yaw,
                ..Default::default()
            })
        };
        let position = |ms: u32| {
            MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: ms,
                vx: 2.0,
                ..Default::default()
            })
        };
        assert!(m.on_message(&header(0), &attitude(0, 3.1)).is_none());
        assert!(m.on_message(&header(1), &attitude(20, -3.1)).is_none());
        let Some(Sample {
            message: AnyMessage::Ins(ins),
            ..
        }) = m.on_message(&header(2), &position(10))
        else {
            panic!("no INS sample");
        };
        assert_eq!(ins.t_ns, 10_000_000);
        assert!(
            (ins.euler_rad[2] - std::f64::consts::PI).abs() < 1e-6,
            "{:?}",
            ins.euler_rad
        );
        assert_eq!(ins.vel_ned_mps, [2.0, 0.0, 0.0]);
        // A position ahead of the attitude waits for the attitude of its time.
        assert!(m.on_message(&header(3), &position(30)).is_none());
        let ins = m.on_message(&header(4), &attitude(40, -3.0));
        assert_eq!(t(ins), 30_000_000);
        assert_eq!(m.stats().ins_unpaired, 0);
    }

    #[test]
    fn sequence_gaps_repeats_and_late_packets_are_told_apart() {
        let mut m = Mapper::new(None, 1.225);
        for (seq, us) in [(0, 0), (1, 5_000), (3, 15_000), (3, 15_000), (2, 10_000)] {
            imu(&mut m, seq, us);
        }
        let s = m.stats();
        assert_eq!((s.packets, s.lost, s.duplicated, s.reordered), (5, 0, 1, 1));
        // A sequence that starts again far behind is followed, not counted.
        imu(&mut m, 100, 20_000);
        imu(&mut m, 0, 25_000);
        imu(&mut m, 1, 30_000);
        let s = m.stats();
        assert_eq!((s.lost, s.reordered), (96, 1));
    }

    #[test]
    fn scaled_units_and_the_pitot_pressure_become_si() {
        let mut m = Mapper::new(None, 1.225);
        let Some(Sample {
            message: AnyMessage::Imu(i),
            ..
        }) = m.on_message(
            &header(0),
            &MavMessage::SCALED_IMU(SCALED_IMU_DATA {
                time_boot_ms: 7,
                zacc: -1000,
                xgyro: 250,
                ..Default::default()
            }),
        )
        else {
            panic!("no IMU sample");
        };
        assert_eq!(i.t_ns, 7_000_000);
        assert!((i.accel_mps2[2] + 9.80665).abs() < 1e-12);
        assert!((i.gyro_radps[0] - 0.25).abs() < 1e-12);
        // ISA sea level, 10 m/s: Δp = ½ ρ V².
        let rho = 101_325.0 / (287.05 * 288.15);
        let Some(Sample {
            message: AnyMessage::Air(a),
            ..
        }) = m.on_message(
            &header(1),
            &MavMessage::SCALED_PRESSURE(SCALED_PRESSURE_DATA {
                time_boot_ms: 8,
                press_abs: 1013.25,
                press_diff: (0.5 * rho * 100.0 / 100.0) as f32,
                temperature: 1500,
                ..Default::default()
            }),
        )
        else {
            panic!("no air sample");
        };
        assert!((a.airspeed_mps - 10.0).abs() < 1e-5, "{}", a.airspeed_mps);
        assert!((a.density_kgpm3 - rho).abs() < 1e-5);
    }

    #[test]
    fn controls_need_the_vehicle_files_table() {
        let mut m = Mapper::new(None, 1.225);
        let servo = MavMessage::SERVO_OUTPUT_RAW(SERVO_OUTPUT_RAW_DATA {
            servo1_raw: 1750,
            ..Default::default()
        });
        assert!(m.on_message(&header(0), &servo).is_none());
        assert_eq!(m.stats().ignored, 1);
    }

    #[test]
    fn the_reorder_buffer_lets_samples_go_in_time_order_after_the_hold() {
        let sample = |topic: &'static str, t_ns: u64| Sample {
            topic,
            message: match topic {
                "/sensors/imu" => AnyMessage::Imu(Imu {
                    t_ns,
                    ..Imu::default()
                }),
                _ => AnyMessage::Ins(Ins {
                    t_ns,
                    ..Ins::default()
                }),
            },
        };
        let (imu, ins) = (topics::SENSORS_IMU.name(), topics::SENSORS_INS.name());
        let mut r = Reorder::new(5);
        for s in [
            sample(imu, 10),
            sample(ins, 10),
            sample(ins, 8),
            sample(imu, 15),
        ] {
            assert!(r.push(s).is_none());
        }
        let mut out = Vec::new();
        while let Some(s) = r.pop_ready() {
            out.push((s.topic, s.message.t_ns()));
        }
        // INS before IMU at equal times; the IMU sample at 15 is still held.
        assert_eq!(out, [(ins, 8), (ins, 10), (imu, 10)]);
        assert_eq!(r.len(), 1);
        assert_eq!(r.pop_any().map(|s| s.message.t_ns()), Some(15));
        assert!(r.is_empty());
    }
}
