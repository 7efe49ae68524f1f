//! Where a live source's samples go: validated, published in the order they come, counted, and
//! the watermark said at most every [`WATERMARK_EVERY_NS`] of vehicle time. Behind the [`Sink`]
//! trait, so that the logic is tested without IPC; the pipeline's sink is [`Ports`].

use std::collections::BTreeMap;

use heliwind_shared::ipc::{HealthCounters, IpcError};

use crate::ports::{Ports, WATERMARK_EVERY_NS};
use crate::source::{REPUBLISHED, Sample};
use crate::validate::Validator;

/// Where samples are published.
pub trait Sink {
    /// Publishes one validated sample.
    fn publish(&mut self, sample: &Sample) -> Result<(), IpcError>;
    /// Says that every sample up to `t_ns` is out.
    fn announce_at(&mut self, t_ns: u64) -> Result<(), IpcError>;
}

impl Sink for Ports {
    fn publish(&mut self, sample: &Sample) -> Result<(), IpcError> {
        Ports::publish(self, sample)
    }
    fn announce_at(&mut self, t_ns: u64) -> Result<(), IpcError> {
        self.watermark.announce_at(t_ns)
    }
}

/// Validates, publishes and counts; see the module docs.
#[derive(Debug)]
pub struct Outlet<S: Sink> {
    sink: S,
    validator: Validator,
    /// The health counters it keeps: published, rejected, the latest time.
    pub counters: HealthCounters,
    published: [u64; REPUBLISHED.len()],
    rejected: BTreeMap<(&'static str, &'static str), u64>,
    watermark: Option<u64>,
}

impl<S: Sink> Outlet<S> {
    /// Publishes into `sink`.
    pub fn new(sink: S) -> Self {
        Outlet {
            sink,
            validator: Validator::default(),
            counters: HealthCounters::default(),
            published: [0; REPUBLISHED.len()],
            rejected: BTreeMap::new(),
            watermark: None,
        }
    }

    /// Validates `sample`, then publishes it or counts why not.
    pub fn publish(&mut self, sample: &Sample) -> Result<(), IpcError> {
        if let Err(reason) = self.validator.check(sample.topic, &sample.message) {
            self.counters.rejected += 1;
            *self
                .rejected
                .entry((sample.topic, reason.name()))
                .or_insert(0) += 1;
            return Ok(());
        }
        self.sink.publish(sample)?;
        if let Some(k) = REPUBLISHED.iter().position(|t| *t == sample.topic) {
            self.published[k] += 1;
        }
        let t = sample.message.t_ns();
        self.counters.t_ns = self.counters.t_ns.max(t);
        self.counters.published += 1;
        // Every sample up to this one is out (they leave in time order).
        if self
            .watermark
            .is_none_or(|w| t >= w.saturating_add(WATERMARK_EVERY_NS))
        {
            self.sink.announce_at(t)?;
            self.watermark = Some(t);
        }
        Ok(())
    }

    /// Samples published per topic of [`REPUBLISHED`].
    pub fn published(&self) -> &[u64; REPUBLISHED.len()] {
        &self.published
    }

    /// Samples rejected per (topic, reason).
    pub fn rejected(&self) -> &BTreeMap<(&'static str, &'static str), u64> {
        &self.rejected
    }
}

#[cfg(test)]
mod tests {
    use heliwind_shared::capture::AnyMessage;
    use heliwind_shared::messages::Imu;
    use heliwind_shared::topics;

    use super::*;

    /// A sink that records what it was given.
    #[derive(Debug, Default)]
    struct Recorder {
        published: Vec<u64>,
        announced: Vec<u64>,
    }

    impl Sink for Recorder {
        fn publish(&mut self, sample: &Sample) -> Result<(), IpcError> {
            self.published.push(sample.message.t_ns());
            Ok(())
        }
        fn announce_at(&mut self, t_ns: u64) -> Result<(), IpcError> {
            self.announced.push(t_ns);
            Ok(())
        }
    }

    fn imu(t_ms: u64, gyro: f64) -> Sample {
        Sample {
            topic: topics::SENSORS_IMU.name(),
            message: AnyMessage::Imu(Imu {
                t_ns: t_ms * 1_000_000,
                gyro_radps: [gyro, 0.0, 0.0],
                accel_mps2: [0.0, 0.0, -9.81],
                ..Imu::default()
            }),
        }
    }

    #[test]
    fn bad_samples_are_counted_by_reason_good_ones_published_and_the_watermark_said_every_20_ms() {
        let mut outlet = Outlet::new(Recorder::default());
        for (t_ms, gyro) in [
            (5, 0.1),
            (10, f64::NAN),
            (10, 0.1),
            (8, 0.1),
            (25, 0.1),
            (30, 0.1),
        ] {
            outlet.publish(&imu(t_ms, gyro)).unwrap();
        }
        let ms = |v: &[u64]| v.iter().map(|t| t / 1_000_000).collect::<Vec<_>>();
        assert_eq!(ms(&outlet.sink.published), [5, 10, 25, 30]);
        // First at once, then not before 20 ms more.
        assert_eq!(ms(&outlet.sink.announced), [5, 25]);
        assert_eq!(outlet.counters.published, 4);
        assert_eq!(outlet.counters.rejected, 2);
        assert_eq!(outlet.counters.t_ns, 30_000_000);
        let imu_topic = topics::SENSORS_IMU.name();
        assert_eq!(outlet.rejected()[&(imu_topic, "non_finite")], 1);
        assert_eq!(outlet.rejected()[&(imu_topic, "time_not_increasing")], 1);
        let k = REPUBLISHED.iter().position(|t| *t == imu_topic).unwrap();
        assert_eq!(outlet.published()[k], 4);
    }
}
