//! What the logger subscribes: [`heliwind_shared::taps::OBSERVED`], every topic of the table
//! but the `/pipeline/` acknowledgements (its [`heliwind_shared::pacing::Acknowledger`] reads
//! those), the estimate first.

use heliwind_shared::capture::AnyMessage;
use heliwind_shared::ipc::{IpcError, mono_ns};
use heliwind_shared::messages::WindEstimate;
pub use heliwind_shared::taps::Taps;

use crate::writer::LogWriter;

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
