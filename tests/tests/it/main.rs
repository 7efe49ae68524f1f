//! heliwind's whole-pipeline tests, one binary: a module per subject. They run the real
//! processes (each test in its own iceoryx2 namespace, its children cleaned up by process id,
//! every wait bounded) or, for the golden replay, the stages in process.
//!
//! Select a subject with nextest: `scripts/test.sh -E 'test(/^mavlink::/)'`.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used)]

mod architecture;
mod gaps;
mod golden;
mod inputs;
mod ipc;
mod json;
mod lifecycle;
mod live;
mod log_time;
mod mavlink;
mod no_rotor;
mod pipeline;
mod schemas;
mod services;
