//! heliwind's shared crate: the contract in code.
//!
//! - [`messages`]: every message type of the contract, as iceoryx2 payloads with their JSON form
//!   and generated JSON Schema;
//! - [`topics`]: the topic table (name, payload, rate, publisher, subscribers, iceoryx2 settings);
//! - [`ipc`]: the only code that calls iceoryx2 builders;
//! - [`namespace`]: one holder per role, owner-only files, removing what dead pipelines left;
//! - [`pacing`]: watermarks and acknowledgements, so that a replay loses nothing whatever its gaps;
//! - [`service`]: the service runtime (signals, health, acknowledgement, the loop);
//! - [`capture`]: MCAP captures and logs (JSON + JSON Schema, chunked, zstd);
//! - [`frames`]: the DCM, knots, the wind's direction, angle wrapping;
//! - [`config`] and [`vehicle`]: strict TOML loading and the vehicle-model file;
//! - `mavlink` (feature `mavlink`): the link helpers sensor-bridge and downlink share;
//! - `live` (feature `live`): a client of the live view (Foxglove's WebSocket protocol);
//! - [`limits`]: the physical ranges of the signals;
//! - [`latency`]: a latency histogram of fixed size (quantiles without keeping the samples);
//! - [`cli`]: arguments every binary shares, telemetry set-up, exit codes, output checks.

pub mod capture;
pub mod cli;
pub mod config;
pub mod frames;
pub mod ipc;
pub mod latency;
pub mod limits;
#[cfg(feature = "live")]
pub mod live;
#[cfg(feature = "mavlink")]
pub mod mavlink;
pub mod messages;
pub mod namespace;
pub mod pacing;
pub mod service;
pub mod taps;
pub mod topics;
pub mod vehicle;
