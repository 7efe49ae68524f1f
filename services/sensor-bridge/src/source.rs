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

use crate::validate::Validator;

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
) -> Result<Stream, CaptureError> {
    capture.require_raw_inputs(file)?;
    Ok(from_capture_part(capture, &mut Intake::new(ins_offset_m)))
}

/// [`from_capture`] on a part of a capture (a window of its time, by a restarted bridge) that
/// need not hold every raw input; `intake` carries on from the part before.
pub fn from_capture_part(capture: &Capture, intake: &mut Intake) -> Stream {
    let mut stream = Stream::default();
    for record in &capture.records {
        let Some(rank) = rank(&record.topic) else {
            continue;
        };
        if let Some(sample) = intake.take(rank, record.message) {
            stream.samples.push(sample);
        }
    }
    stream.rejected = std::mem::take(&mut intake.rejected);
    order(&mut stream);
    stream
}

/// The samples of a capture on their way in, in file order: validated, counted when rejected,
/// and the INS velocity moved to the CG with the latest gyro sample before it.
#[derive(Debug, Clone, Default)]
pub struct Intake {
    validator: Validator,
    /// The latest gyro sample, for the lever arm.
    gyro: [f64; 3],
    ins_offset_m: [f64; 3],
    /// Rejections since they were last taken, by topic and reason.
    pub rejected: BTreeMap<(String, &'static str), u64>,
}

impl Intake {
    /// An intake for an INS whose velocity point sits `ins_offset_m` (body FRD) from the CG.
    pub fn new(ins_offset_m: [f64; 3]) -> Self {
        Intake {
            ins_offset_m,
            ..Default::default()
        }
    }

    /// The next message of the file, on topic `rank` of [`REPUBLISHED`]: the sample to
    /// publish, or `None` when it is rejected (and counted).
    pub fn take(&mut self, rank: usize, mut message: AnyMessage) -> Option<Sample> {
        let topic = REPUBLISHED[rank];
        if let Err(reason) = self.validator.check(topic, &message) {
            *self
                .rejected
                .entry((topic.to_owned(), reason.name()))
                .or_insert(0) += 1;
            return None;
        }
        match &mut message {
            AnyMessage::Imu(Imu { gyro_radps, .. }) => self.gyro = *gyro_radps,
            AnyMessage::Ins(ins) => correct_ins_lever_arm(ins, self.gyro, self.ins_offset_m),
            _ => {}
        }
        Some(Sample { topic, message })
    }
}

/// Sorts by time, ties in [`REPUBLISHED`] order, and notes the last IMU time.
pub fn order(stream: &mut Stream) {
    stream
        .samples
        .sort_by_key(|s| (s.message.t_ns(), rank(s.topic).unwrap_or(0)));
    stream.last_imu_t_ns = stream
        .samples
        .iter()
        .rev()
        .find(|s| s.topic == topics::SENSORS_IMU.name())
        .map(|s| s.message.t_ns());
}

/// Puts the samples of a capture read in file order back into time order with bounded memory.
///
/// Each topic's accepted samples are strictly increasing in time (the validator rejects the
/// others), so the merged stream is the same as [`order`]'s sort as long as a sample leaves only
/// when no topic can still bring an earlier one: when every topic that has messages left in the
/// file has one waiting. The summary's statistics say how many messages each topic has; a
/// topic without a count (no summary) is never done before the end of the file, so a capture
/// without one is held whole, as before. What is held is the skew between the topics in the
/// file: a fraction of a second for a capture written in time order.
#[derive(Debug)]
pub struct Merge {
    waiting: [std::collections::VecDeque<Sample>; REPUBLISHED.len()],
    /// Messages of each topic still to come in the file; `None`: not known.
    left: [Option<u64>; REPUBLISHED.len()],
    /// The key of the last sample out: nothing earlier may follow.
    last_out: Option<(u64, usize)>,
}

/// Where the file breaks the merge's premise: its summary counts fewer messages on a topic than
/// the file holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SummaryMismatch {
    /// The topic.
    pub topic: &'static str,
}

impl std::fmt::Display for SummaryMismatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "its summary counts fewer messages on {} than the file holds",
            self.topic
        )
    }
}

/// The place of `topic` in [`REPUBLISHED`].
pub fn rank(topic: &str) -> Option<usize> {
    REPUBLISHED.iter().position(|t| *t == topic)
}

impl Merge {
    /// A merge for a capture whose summary counts `counts` messages per topic (`None`: no
    /// summary).
    pub fn new(counts: Option<&BTreeMap<String, u64>>) -> Self {
        Merge {
            waiting: Default::default(),
            left: REPUBLISHED.map(|t| counts.map(|c| c.get(t).copied().unwrap_or(0))),
            last_out: None,
        }
    }

    /// A message of topic `rank` was met in the file (taken, rejected or skipped).
    ///
    /// # Errors
    /// The summary counted fewer.
    pub fn met(&mut self, rank: usize) -> Result<(), SummaryMismatch> {
        if let Some(left) = &mut self.left[rank] {
            *left = left.checked_sub(1).ok_or(SummaryMismatch {
                topic: REPUBLISHED[rank],
            })?;
        }
        Ok(())
    }

    /// An accepted sample, of topic `rank`, after [`Merge::met`].
    pub fn push(&mut self, rank: usize, sample: Sample) {
        self.waiting[rank].push_back(sample);
    }

    /// The next sample in time order, if no message still to come can be earlier; at the end
    /// of the file (`end`), whatever waits. `Err` when a sample waits that is earlier than one
    /// already out (only a summary that undercounts a topic allows it).
    pub fn pop(&mut self, end: bool) -> Result<Option<Sample>, SummaryMismatch> {
        let mut best: Option<(u64, usize)> = None;
        for (rank, queue) in self.waiting.iter().enumerate() {
            match queue.front() {
                Some(s) => {
                    let key = (s.message.t_ns(), rank);
                    if best.is_none_or(|b| key < b) {
                        best = Some(key);
                    }
                }
                None if !end && self.left[rank] != Some(0) => return Ok(None),
                None => {}
            }
        }
        let Some(key) = best else {
            return Ok(None);
        };
        if self.last_out.is_some_and(|last| key < last) {
            return Err(SummaryMismatch {
                topic: REPUBLISHED[key.1],
            });
        }
        self.last_out = Some(key);
        Ok(self.waiting[key.1].pop_front())
    }

    /// Samples waiting.
    pub fn held(&self) -> usize {
        self.waiting
            .iter()
            .map(std::collections::VecDeque::len)
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use heliwind_shared::capture::Record;
    use heliwind_shared::messages::Air;

    fn record(topic: &str, message: AnyMessage) -> Record {
        Record {
            topic: topic.to_owned(),
            log_time: message.t_ns(),
            publish_time: message.t_ns(),
            sequence: 0,
            message,
        }
    }

    /// IMU every 5 ms, INS every 20 ms written 0.3 s late in the file, air every 100 ms written
    /// in blocks of ten, one IMU sample whose clock jumps back, and equal times across topics.
    fn skewed_file() -> Vec<Record> {
        let imu = |t: u64| {
            AnyMessage::Imu(Imu {
                t_ns: t,
                ..Default::default()
            })
        };
        let ins = |t: u64| {
            AnyMessage::Ins(Ins {
                t_ns: t,
                ..Default::default()
            })
        };
        let air = |t: u64| {
            AnyMessage::Air(Air {
                t_ns: t,
                airspeed_mps: 5.0,
                density_kgpm3: 1.2,
                ..Default::default()
            })
        };
        let ms = 1_000_000;
        let mut file = Vec::new();
        for k in 0..400u64 {
            let t = k * 5 * ms;
            file.push(record(
                topics::SENSORS_IMU.name(),
                imu(if k == 77 { t - 40 * ms } else { t }),
            ));
            if k >= 60 && (k - 60) % 4 == 0 {
                file.push(record(topics::SENSORS_INS.name(), ins((k - 60) * 5 * ms)));
            }
            if k % 200 == 199 {
                for j in 0..10 {
                    file.push(record(
                        topics::SENSORS_AIR.name(),
                        air((k - 199 + j * 20) * 5 * ms),
                    ));
                }
            }
        }
        file
    }

    fn merged(
        file: &[Record],
        counts: Option<&BTreeMap<String, u64>>,
    ) -> Result<(Vec<Sample>, usize), SummaryMismatch> {
        let mut merge = Merge::new(counts);
        let mut intake = Intake::default();
        let mut out = Vec::new();
        let mut most_held = 0;
        for r in file {
            let rank = rank(&r.topic).unwrap();
            merge.met(rank)?;
            if let Some(sample) = intake.take(rank, r.message) {
                merge.push(rank, sample);
            }
            while let Some(sample) = merge.pop(false)? {
                out.push(sample);
            }
            most_held = most_held.max(merge.held());
        }
        while let Some(sample) = merge.pop(true)? {
            out.push(sample);
        }
        Ok((out, most_held))
    }

    fn counts(file: &[Record]) -> BTreeMap<String, u64> {
        let mut counts = BTreeMap::new();
        for r in file {
            *counts.entry(r.topic.clone()).or_insert(0) += 1;
        }
        counts
    }

    #[test]
    fn the_merge_gives_the_sorted_stream_holding_only_the_skew_and_without_counts_everything() {
        let file = skewed_file();
        let sorted = from_capture_part(
            &Capture {
                records: file.clone(),
                ..Default::default()
            },
            &mut Intake::default(),
        );
        assert_eq!(
            sorted.samples.len(),
            file.len() - 1,
            "the IMU sample back in time is rejected"
        );
        let (out, held) = merged(&file, Some(&counts(&file))).unwrap();
        assert_eq!(out, sorted.samples);
        // The air topic's blocks of ten (1 s) bound what waits: a second of IMU and INS.
        assert!(held > 100 && held < 300, "held {held}");
        let (out, held) = merged(&file, None).unwrap();
        assert_eq!(out, sorted.samples);
        assert_eq!(
            held,
            sorted.samples.len(),
            "without counts nothing leaves before the end"
        );
    }

    #[test]
    fn a_summary_that_undercounts_a_topic_is_an_error_naming_it() {
        let file = skewed_file();
        let mut counts = counts(&file);
        *counts.get_mut(topics::SENSORS_AIR.name()).unwrap() -= 10;
        let e = merged(&file, Some(&counts)).unwrap_err();
        assert_eq!(e.topic, topics::SENSORS_AIR.name());
        assert!(e.to_string().contains("/sensors/air"), "{e}");
    }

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
