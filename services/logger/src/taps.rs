//! What the logger subscribes: every topic of the table that names it as a subscriber, except
//! the `/pipeline/` acknowledgements (its [`heliwind_shared::pacing::Acknowledger`] reads those).
//!
//! The estimate is drained first on every pass: every raw sample it derives from was published
//! before it, so after a pass that logged estimate k, the raw inputs up to k are logged too.

use heliwind_shared::capture::AnyMessage;
use heliwind_shared::ipc::{Context, IpcError, Subscriber, WakeListener, mono_ns};
use heliwind_shared::messages::{Message, WindEstimate};
use heliwind_shared::topics::{self, TopicSpec};

use crate::writer::LogWriter;

/// A subscriber of any type, as the logger sees it.
trait Tap {
    fn drain(&self, log: &mut LogWriter) -> Result<u64, IpcError>;
    fn listener(&self) -> Option<&WakeListener>;
    fn dropped(&self) -> u64;
}

impl<T: Message + Into<AnyMessage>> Tap for Subscriber<T> {
    fn drain(&self, log: &mut LogWriter) -> Result<u64, IpcError> {
        let mut n = 0;
        while let Some(msg) = self.receive()? {
            log.log(self.topic().name(), &msg.into(), mono_ns());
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

macro_rules! logged {
    ($($topic:ident),* $(,)?) => {
        /// The topics logged besides `/estimate/wind`, in the order they are drained.
        pub static LOGGED: &[&TopicSpec] = &[$(topics::$topic.spec),*];

        fn open_taps(ctx: &Context) -> Result<Vec<Box<dyn Tap>>, IpcError> {
            Ok(vec![$(Box::new(ctx.subscriber(topics::$topic, true)?)),*])
        }
    };
}

logged!(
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
);

/// The logger's subscribers.
pub struct Taps {
    estimate: Subscriber<WindEstimate>,
    rest: Vec<Box<dyn Tap>>,
}

impl core::fmt::Debug for Taps {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Taps")
            .field("topics", &(1 + self.rest.len()))
            .finish()
    }
}

/// What one pass logged.
#[derive(Debug, Clone, Copy, Default)]
pub struct Drained {
    /// Messages logged.
    pub messages: u64,
    /// The latest estimate among them.
    pub last_estimate: Option<WindEstimate>,
}

impl Taps {
    /// Subscribes every logged topic, each with a listener.
    pub fn open(ctx: &Context) -> Result<Self, IpcError> {
        Ok(Taps {
            estimate: ctx.subscriber(topics::ESTIMATE_WIND, true)?,
            rest: open_taps(ctx)?,
        })
    }

    /// The listeners to wake on.
    pub fn listeners(&self) -> Vec<&WakeListener> {
        self.estimate
            .listener()
            .into_iter()
            .chain(self.rest.iter().filter_map(|t| t.listener()))
            .collect()
    }

    /// Logs everything queued, the estimate first.
    pub fn drain(&self, log: &mut LogWriter) -> Result<Drained, IpcError> {
        let mut drained = Drained::default();
        while let Some(e) = self.estimate.receive()? {
            log.log(self.estimate.topic().name(), &e.into(), mono_ns());
            drained.last_estimate = Some(e);
            drained.messages += 1;
        }
        for tap in &self.rest {
            drained.messages += tap.drain(log)?;
        }
        Ok(drained)
    }

    /// Messages lost before they were received, over every topic.
    pub fn dropped(&self) -> u64 {
        self.estimate.dropped() + self.rest.iter().map(|t| t.dropped()).sum::<u64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_that_names_the_logger_is_logged_once() {
        let mut wanted: Vec<&str> = topics::ALL
            .iter()
            .filter(|s| s.subscribers.contains(&"logger") && !s.name.starts_with("/pipeline/"))
            .map(|s| s.name)
            .collect();
        let mut logged: Vec<&str> = LOGGED.iter().map(|s| s.name).collect();
        logged.push(topics::ESTIMATE_WIND.name());
        wanted.sort_unstable();
        logged.sort_unstable();
        assert!(!logged.is_empty());
        assert_eq!(logged, wanted);
    }
}
