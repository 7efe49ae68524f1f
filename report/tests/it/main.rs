//! heliwind-report's integration tests, in one binary.

// Test helpers outside #[test] functions unwrap too: a failure there is a test failure.
#![allow(clippy::unwrap_used)]

mod common;

// Sustained-wind accuracy on synthetic logs with known errors (bias, rotation, north wrap, lag).
mod accuracy;
// The tracking bandwidth of an estimate that is the reference through a first-order lag.
mod bandwidth;
// A log without a reference: a report of the estimate alone.
mod no_reference;
// The gust-model identification on simulated flights with a known truth.
mod identify;
// Short logs, gaps, non-finite samples, missing topics.
mod robustness;
// run_report and run_vibe on MCAP files written to disk.
mod files;
// The vibration survey: peaks, the notch config it writes, and what the notches remove.
mod vibe;
