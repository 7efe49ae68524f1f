//! heliwind logger: every topic of the pipeline into MCAP, as the contract says (JSON + JSON
//! Schema, chunked, zstd, summary and indexes, `log_time` = `t_ns` — or on the realtime clock
//! with `--log-time utc` — and `publish_time` = when the logger received the message).
//!
//! - [`writer`]: the log file(s): chunk flushing on a timer (a crash loses at most the last
//!   flush interval), rotation by size and by time, and a full disk that stops logging with a
//!   clear error instead of blocking or crashing anything;
//! - [`taps`]: the topics it subscribes, the estimate drained first;
//! - [`recover`]: turns a file whose end is missing (power loss) into a complete one.
//!
//! The service binary subscribes every topic of the table (including `/health/*`; not the
//! internal `/pipeline/progress/*` acknowledgements) and feeds [`writer::LogWriter`].

pub mod recover;
pub mod taps;
pub mod writer;
