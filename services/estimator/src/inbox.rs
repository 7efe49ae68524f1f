//! The estimator's inbox: puts the samples of its input topics back into one time order
//! before they reach the [`Stage`], so that the filter's result does not depend on how the
//! samples happened to be batched by the event loop (the determinism contract of a replay).
//!
//! sensor-bridge publishes in time order, ties with the IMU last, and the IMU reaches the
//! estimator through one more hop (notch-filter). So when the estimator has drained the IMU
//! topic *first*, every INS, Pitot and control sample published before the newest IMU sample is
//! already in its queues. The inbox then releases everything up to and including that IMU
//! sample in time order (non-IMU first at equal times) and keeps later non-IMU samples for the
//! next wake-up. Where the IMU has a hole, the pipeline's watermark (see
//! `heliwind_shared::pacing`) says how far every input is in hand: the non-IMU samples up to it
//! are released too, in the same order, since no IMU sample before it can still arrive. The queues are allocated once; a push beyond capacity is refused (counted by
//! the caller as a drop), never an allocation.

use std::collections::VecDeque;

use heliwind_shared::messages::{Air, Controls, Imu, Ins, NotchStatus};

use crate::stage::{Stage, StageOutput};

/// Capacity of each input queue, samples (several seconds at the nominal rates).
pub const INBOX_CAPACITY: usize = 4096;

/// Samples waiting to be released to the stage in time order.
#[derive(Debug)]
pub struct Inbox {
    imu: VecDeque<Imu>,
    ins: VecDeque<Ins>,
    air: VecDeque<Air>,
    controls: VecDeque<Controls>,
    notch: VecDeque<NotchStatus>,
    refused: u64,
}

impl Default for Inbox {
    fn default() -> Self {
        Inbox::new()
    }
}

fn push<T>(q: &mut VecDeque<T>, v: T, refused: &mut u64) {
    if q.len() < INBOX_CAPACITY {
        q.push_back(v);
    } else {
        *refused += 1;
    }
}

impl Inbox {
    /// An empty inbox with its queues allocated.
    pub fn new() -> Self {
        Inbox {
            imu: VecDeque::with_capacity(INBOX_CAPACITY),
            ins: VecDeque::with_capacity(INBOX_CAPACITY),
            air: VecDeque::with_capacity(INBOX_CAPACITY),
            controls: VecDeque::with_capacity(INBOX_CAPACITY),
            notch: VecDeque::with_capacity(INBOX_CAPACITY),
            refused: 0,
        }
    }

    /// Queues an IMU sample.
    pub fn imu(&mut self, m: Imu) {
        push(&mut self.imu, m, &mut self.refused);
    }
    /// Queues an INS sample.
    pub fn ins(&mut self, m: Ins) {
        push(&mut self.ins, m, &mut self.refused);
    }
    /// Queues a Pitot sample.
    pub fn air(&mut self, m: Air) {
        push(&mut self.air, m, &mut self.refused);
    }
    /// Queues a control sample.
    pub fn controls(&mut self, m: Controls) {
        push(&mut self.controls, m, &mut self.refused);
    }

    /// Queues a notch-filter status (`/filtered/imu/status`, published before the filtered
    /// IMU sample it holds from).
    pub fn notch_status(&mut self, m: NotchStatus) {
        push(&mut self.notch, m, &mut self.refused);
    }

    /// Samples refused because a queue was full.
    pub fn refused(&self) -> u64 {
        self.refused
    }

    /// Feeds the stage, in time order, everything up to the newest queued IMU sample or up to
    /// `watermark` (every input up to it is in hand), whichever is later; calls `out` with each
    /// IMU sample and what its step produced.
    pub fn release(
        &mut self,
        stage: &mut Stage,
        watermark: Option<u64>,
        mut out: impl FnMut(&Imu, StageOutput),
    ) {
        let Some(horizon) = self.imu.back().map(|m| m.t_ns).max(watermark) else {
            return;
        };
        loop {
            // The earliest non-IMU sample at or before the horizon, if it is not after the
            // next IMU sample, goes first.
            let next_imu = self.imu.front().map(|m| m.t_ns);
            let candidates = [
                self.controls.front().map(|m| (m.t_ns, 0u8)),
                self.ins.front().map(|m| (m.t_ns, 1)),
                self.air.front().map(|m| (m.t_ns, 2)),
                self.notch.front().map(|m| (m.t_ns, 3)),
            ];
            let earliest = candidates
                .iter()
                .flatten()
                .filter(|(t, _)| *t <= horizon)
                .min()
                .copied();
            match (earliest, next_imu) {
                (Some((t, which)), next) if next.is_none_or(|ti| t <= ti) => match which {
                    0 => {
                        if let Some(m) = self.controls.pop_front() {
                            stage.on_controls(&m);
                        }
                    }
                    1 => {
                        if let Some(m) = self.ins.pop_front() {
                            stage.on_ins(&m);
                        }
                    }
                    2 => {
                        if let Some(m) = self.air.pop_front() {
                            stage.on_air(&m);
                        }
                    }
                    _ => {
                        if let Some(m) = self.notch.pop_front() {
                            stage.on_notch_status(&m);
                        }
                    }
                },
                (_, Some(_)) => {
                    if let Some(imu) = self.imu.pop_front() {
                        let produced = stage.on_imu(&imu);
                        out(&imu, produced);
                    }
                }
                (_, None) => break,
            }
        }
    }
}
