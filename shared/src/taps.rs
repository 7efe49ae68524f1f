//! Subscribers of every data and health topic, as a process that watches the whole pipeline
//! sees them (the logger, the live view): each drains into one callback as [`AnyMessage`]s.
//! The `/pipeline/` acknowledgements are not among them (a consumer's
//! [`crate::pacing::Acknowledger`] reads those).
//!
//! The estimate is first, and drained first on every pass: every raw sample it derives from was
//! published before it, so after a pass that handled estimate k, the raw inputs up to k are
//! handled too.

use crate::capture::AnyMessage;
use crate::ipc::{Context, IpcError, Subscriber, WakeListener};
use crate::messages::Message;
use crate::topics::{self, TopicSpec};

/// A subscriber of any message type.
pub trait Tap {
    /// Hands every queued message to `sink` with its topic; how many there were.
    ///
    /// # Errors
    /// What iceoryx2 says when a receive fails.
    fn drain(&self, sink: &mut dyn FnMut(&'static str, AnyMessage)) -> Result<u64, IpcError>;
    /// Its wake-up listener, if it has one.
    fn listener(&self) -> Option<&WakeListener>;
    /// Messages lost before they were received.
    fn dropped(&self) -> u64;
}

impl<T: Message + Into<AnyMessage>> Tap for Subscriber<T> {
    fn drain(&self, sink: &mut dyn FnMut(&'static str, AnyMessage)) -> Result<u64, IpcError> {
        let mut n = 0;
        while let Some(msg) = self.receive()? {
            sink(self.topic().name(), msg.into());
            n += 1;
        }
        Ok(n)
    }
    fn listener(&self) -> Option<&WakeListener> {
        Subscriber::listener(self)
    }
    fn dropped(&self) -> u64 {
        Subscriber::dropped(self)
    }
}

macro_rules! observed {
    ($($topic:ident),* $(,)?) => {
        /// The topics a watcher of the whole pipeline subscribes, in the order they are
        /// drained: the estimate first.
        pub static OBSERVED: &[&TopicSpec] = &[$(topics::$topic.spec),*];

        /// Subscribes every topic of [`OBSERVED`], each with a listener when `wake`.
        fn open_all(ctx: &Context, wake: bool) -> Result<Vec<Box<dyn Tap>>, IpcError> {
            Ok(vec![$(Box::new(ctx.subscriber(topics::$topic, wake)?)),*])
        }
    };
}

observed!(
    ESTIMATE_WIND,
    SENSORS_IMU,
    SENSORS_INS,
    SENSORS_AIR,
    FCS_CONTROLS,
    SENSORS_ROTOR,
    REFERENCE_ANEMOMETER,
    TRUTH_WIND,
    TRUTH_STATE,
    FILTERED_IMU,
    FILTERED_IMU_STATUS,
    ESTIMATE_STATE,
    WIND_REPORT,
    WIND_REPORT_WINDOWS,
    HEALTH_SENSOR_BRIDGE,
    HEALTH_NOTCH_FILTER,
    HEALTH_ESTIMATOR,
    HEALTH_WIND_STATS,
    HEALTH_LOGGER,
    HEALTH_DOWNLINK,
    HEALTH_FOXGLOVE,
);

/// The subscribers of every [`OBSERVED`] topic.
pub struct Taps {
    all: Vec<Box<dyn Tap>>,
}

impl core::fmt::Debug for Taps {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Taps")
            .field("topics", &self.all.len())
            .finish()
    }
}

impl Taps {
    /// Subscribes every observed topic, each with a listener.
    ///
    /// # Errors
    /// A topic that cannot be opened (the error names it).
    pub fn open(ctx: &Context) -> Result<Self, IpcError> {
        Ok(Taps {
            all: open_all(ctx, true)?,
        })
    }

    /// Subscribes every observed topic without listeners: for a watcher that drains on a timer
    /// (no publisher then signals it per sample).
    ///
    /// # Errors
    /// As [`Taps::open`].
    pub fn open_polled(ctx: &Context) -> Result<Self, IpcError> {
        Ok(Taps {
            all: open_all(ctx, false)?,
        })
    }

    /// The listeners to wake on.
    pub fn listeners(&self) -> Vec<&WakeListener> {
        self.all.iter().filter_map(|t| t.listener()).collect()
    }

    /// Hands everything queued to `sink`, the estimate first; how many messages there were.
    ///
    /// # Errors
    /// What iceoryx2 says when a receive fails.
    pub fn drain(&self, mut sink: impl FnMut(&'static str, AnyMessage)) -> Result<u64, IpcError> {
        let mut n = 0;
        for tap in &self.all {
            n += tap.drain(&mut sink)?;
        }
        Ok(n)
    }

    /// Messages lost before they were received, over every topic.
    pub fn dropped(&self) -> u64 {
        self.all.iter().map(|t| t.dropped()).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_but_the_acknowledgements_is_observed_once_the_estimate_first() {
        let mut wanted: Vec<&str> = topics::ALL
            .iter()
            .filter(|s| !s.name.starts_with("/pipeline/"))
            .map(|s| s.name)
            .collect();
        let mut observed: Vec<&str> = OBSERVED.iter().map(|s| s.name).collect();
        assert_eq!(observed.first(), Some(&topics::ESTIMATE_WIND.name()));
        wanted.sort_unstable();
        observed.sort_unstable();
        assert!(!observed.is_empty());
        assert_eq!(observed, wanted);
    }
}
