//! A capture (or a simulated flight) as one validated, time-ordered stream of samples.
//!
//! Validation runs per topic in the order the file holds the samples — a clock that jumps back
//! is seen as such — and only then are the accepted samples merged by time. Samples of equal
//! time go out in a fixed topic order with the IMU last, so that when the estimator steps on an
//! IMU sample, everything up to that instant has already been published to it.

use std::collections::BTreeMap;

use heliwind_shared::capture::{AnyMessage, Capture, CaptureError};
use heliwind_shared::frames::{dcm_ned_to_body, rotate_back};
use heliwind_shared::messages::{Imu, Ins};
use heliwind_shared::topics;

use crate::validate::{Rejection, Validator};

/// One sample to publish.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Its topic (a name of the topic table).
    pub topic: &'static str,
    /// The sample.
    pub message: AnyMessage,
}

/// The topics sensor-bridge republishes, in the order used for samples of equal time.
pub const REPUBLISHED: [&str; 8] = [
    topics::FCS_CONTROLS.name(),
    topics::SENSORS_INS.name(),
    topics::SENSORS_AIR.name(),
    topics::SENSORS_ROTOR.name(),
    topics::REFERENCE_ANEMOMETER.name(),
    topics::TRUTH_WIND.name(),
    topics::TRUTH_STATE.name(),
    topics::SENSORS_IMU.name(),
];

/// A validated stream.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stream {
    /// Accepted samples, ordered by time (ties in [`REPUBLISHED`] order).
    pub samples: Vec<Sample>,
    /// Rejected samples by topic and reason.
    pub rejected: BTreeMap<(String, &'static str), u64>,
    /// Time of the last IMU sample (the last filter step), ns.
    pub last_imu_t_ns: Option<u64>,
}

impl Stream {
    /// Appends `later`, whose samples all come after this stream's (the next part of a capture).
    pub fn append(&mut self, later: Stream) {
        self.samples.extend(later.samples);
        for (key, n) in later.rejected {
            *self.rejected.entry(key).or_insert(0) += n;
        }
        self.last_imu_t_ns = later.last_imu_t_ns.or(self.last_imu_t_ns);
    }

    /// Total rejected samples.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.values().sum()
    }

    /// Time of the last sample of any topic, ns (0 for an empty stream).
    pub fn last_t_ns(&self) -> u64 {
        self.samples.last().map_or(0, |s| s.message.t_ns())
    }
}

/// Lever-arm correction of an INS that reports the velocity of a point `offset_m` (body FRD)
/// away from the CG: V_cg = V_ins − Cᵀ (ω × r), with ω the latest gyro sample.
pub fn correct_ins_lever_arm(ins: &mut Ins, gyro_radps: [f64; 3], offset_m: [f64; 3]) {
    if offset_m == [0.0; 3] {
        return;
    }
    let [p, q, r] = gyro_radps;
    let [x, y, z] = offset_m;
    let v_body = [q * z - r * y, r * x - p * z, p * y - q * x];
    // Cᵀ = C_B^I, the transpose of the paper's Eq. 7.
    let v_ned = rotate_back(&dcm_ned_to_body(ins.euler_rad), v_body);
    for (v, d) in ins.vel_ned_mps.iter_mut().zip(v_ned) {
        *v -= d;
    }
}

/// Validates and orders the republishable samples of a capture. A capture that lacks a raw
/// input topic is an error naming the file and the topic.
pub fn from_capture(
    capture: &Capture,
    file: &str,
    ins_offset_m: [f64; 3],
    validator: &mut Validator,
) -> Result<Stream, CaptureError> {
    capture.require_raw_inputs(file)?;
    Ok(from_capture_part(
        capture,
        ins_offset_m,
        validator,
        &mut [0.0; 3],
    ))
}

/// [`from_capture`] on a part of a capture (a window of its time, by a restarted bridge) that
/// need not hold every raw input; `validator` and `gyro` (the latest gyro sample, for the lever
/// arm) carry on from the part before.
pub fn from_capture_part(
    capture: &Capture,
    ins_offset_m: [f64; 3],
    validator: &mut Validator,
    gyro: &mut [f64; 3],
) -> Stream {
    let mut stream = Stream::default();
    for record in &capture.records {
        let Some(topic) = REPUBLISHED.iter().copied().find(|t| *t == record.topic) else {
            continue;
        };
        let mut message = record.message;
        if let Err(reason) = validator.check(topic, &message) {
            *stream
                .rejected
                .entry((topic.to_owned(), reason.name()))
                .or_insert(0) += 1;
            continue;
        }
        match &mut message {
            AnyMessage::Imu(Imu { gyro_radps, .. }) => *gyro = *gyro_radps,
            AnyMessage::Ins(ins) => correct_ins_lever_arm(ins, *gyro, ins_offset_m),
            _ => {}
        }
        stream.samples.push(Sample { topic, message });
    }
    order(&mut stream);
    stream
}

/// Sorts by time, ties in [`REPUBLISHED`] order, and notes the last IMU time.
pub fn order(stream: &mut Stream) {
    let rank = |t: &str| REPUBLISHED.iter().position(|x| *x == t).unwrap_or(0);
    stream
        .samples
        .sort_by_key(|s| (s.message.t_ns(), rank(s.topic)));
    stream.last_imu_t_ns = stream
        .samples
        .iter()
        .rev()
        .find(|s| s.topic == topics::SENSORS_IMU.name())
        .map(|s| s.message.t_ns());
}

/// Counts a rejection (for sources that validate sample by sample).
pub fn count_rejection(stream: &mut Stream, topic: &str, reason: Rejection) {
    *stream
        .rejected
        .entry((topic.to_owned(), reason.name()))
        .or_insert(0) += 1;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pure_yaw_rate_with_a_forward_offset_is_corrected_sideways() {
        // INS 1 m ahead of the CG, yawing right at 1 rad/s, heading north: the INS point moves
        // east at 1 m/s more than the CG.
        let mut ins = Ins {
            vel_ned_mps: [0.0, 1.0, 0.0],
            ..Default::default()
        };
        correct_ins_lever_arm(&mut ins, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]);
        assert!(
            ins.vel_ned_mps.iter().all(|v| v.abs() < 1e-12),
            "{:?}",
            ins.vel_ned_mps
        );
    }
}
