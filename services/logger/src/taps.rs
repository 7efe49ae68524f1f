//! What the logger subscribes: [`heliwind_shared::taps::OBSERVED`], every topic of the table
//! but the `/pipeline/` acknowledgements (its [`heliwind_shared::pacing::Acknowledger`] reads
//! those), the estimate first.

use std::time::Duration;

use heliwind_shared::capture::AnyMessage;
use heliwind_shared::cli::BadInput;
use heliwind_shared::ipc::{Context, IpcError, mono_ns};
use heliwind_shared::messages::WindEstimate;
use heliwind_shared::service::{Pass, Service};
pub use heliwind_shared::taps::Taps;

use crate::writer::LogWriter;

/// The longest `--coalesce-ms`: the shortest queue of the topic table (64 samples of a 1 Hz
/// topic, 512 of a 50 Hz one) holds far more, and a log flushed every 0.5 s needs no longer.
pub const MAX_COALESCE_MS: f64 = 200.0;

/// When the logger drains its queues.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// On every sample (a `--max` replay: the bridge waits for the logger's acknowledgements).
    EverySample,
    /// On a timer: no listener, so no publisher signals the logger per sample.
    Every(Duration),
}

impl Wake {
    /// From `--coalesce-ms` (0: every sample).
    ///
    /// # Errors
    /// A value outside `0..=`[`MAX_COALESCE_MS`].
    pub fn from_coalesce_ms(ms: f64) -> Result<Self, BadInput> {
        if !(ms.is_finite() && (0.0..=MAX_COALESCE_MS).contains(&ms)) {
            return Err(BadInput(format!(
                "--coalesce-ms must be within 0..={MAX_COALESCE_MS}, got {ms}"
            )));
        }
        Ok(if ms == 0.0 {
            Wake::EverySample
        } else {
            Wake::Every(Duration::from_secs_f64(ms * 1e-3))
        })
    }

    /// Subscribes the observed topics, with listeners only when they wake the logger.
    ///
    /// # Errors
    /// A topic that cannot be opened.
    pub fn open(self, ctx: &Context) -> Result<Taps, IpcError> {
        match self {
            Wake::EverySample => Taps::open(ctx),
            Wake::Every(_) => Taps::open_polled(ctx),
        }
    }

    /// The logger's loop until a stop: each pass logs what is queued, acknowledges the
    /// latest estimate and keeps the counters.
    ///
    /// # Errors
    /// An IPC error.
    pub fn run(
        self,
        service: &mut Service,
        taps: &Taps,
        log: &mut LogWriter,
    ) -> anyhow::Result<()> {
        let mut received = 0;
        let mut pass = |pass: &mut Pass<'_>| {
            let drained = drain_into(taps, log)?;
            received += drained.messages;
            if let Some(e) = drained.last_estimate {
                pass.processed(e.t_ns, e.ingest_ns);
            }
            log.maybe_flush(mono_ns());
            let counters = pass.counters();
            counters.received = received;
            counters.published = log.counters().written;
            counters.dropped = taps.dropped() + log.counters().dropped;
            Ok(())
        };
        match self {
            Wake::EverySample => service.run(taps.listeners().into_iter().map(Some), &mut pass),
            Wake::Every(period) => service.run_every(period, &mut pass),
        }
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

/// Logs everything queued, the estimate first.
///
/// # Errors
/// What iceoryx2 says when a receive fails.
pub fn drain_into(taps: &Taps, log: &mut LogWriter) -> Result<Drained, IpcError> {
    let mut last_estimate = None;
    let messages = taps.drain(|topic, message| {
        if let AnyMessage::WindEstimate(e) = message {
            last_estimate = Some(e);
        }
        log.log(topic, &message, mono_ns());
    })?;
    Ok(Drained {
        messages,
        last_estimate,
    })
}

#[cfg(test)]
mod tests {
    use heliwind_shared::taps::OBSERVED;
    use heliwind_shared::topics;

    #[test]
    fn the_coalescing_interval_is_checked_and_zero_wakes_on_every_sample() {
        use super::Wake;
        assert_eq!(Wake::from_coalesce_ms(0.0).unwrap(), Wake::EverySample);
        assert_eq!(
            Wake::from_coalesce_ms(20.0).unwrap(),
            Wake::Every(std::time::Duration::from_millis(20))
        );
        for bad in [-1.0, 201.0, f64::NAN] {
            let e = Wake::from_coalesce_ms(bad).unwrap_err();
            assert!(e.to_string().contains("--coalesce-ms"), "{e}");
        }
    }

    #[test]
    fn every_topic_that_names_the_logger_is_logged_once() {
        let mut wanted: Vec<&str> = topics::ALL
            .iter()
            .filter(|s| s.subscribers.contains(&"logger") && !s.name.starts_with("/pipeline/"))
            .map(|s| s.name)
            .collect();
        let mut logged: Vec<&str> = OBSERVED.iter().map(|s| s.name).collect();
        wanted.sort_unstable();
        logged.sort_unstable();
        assert!(!logged.is_empty());
        assert_eq!(logged, wanted);
    }
}
