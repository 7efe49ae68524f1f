//! heliwind sensor-bridge: where samples enter the pipeline.
//!
//! - [`validate`]: every input sample is checked (finite fields, strictly increasing time per
//!   topic, plausible ranges); a rejected sample is counted by reason and never published;
//! - [`source`]: a capture (or a simulated flight) becomes one time-ordered stream of samples,
//!   validated in the order the file holds them, with the INS lever-arm correction applied, and
//!   merged back into time order with bounded memory ([`source::Merge`]);
//! - [`mavlink`]: the autopilot's MAVLink messages become the same raw samples;
//! - [`live`]: the live source — the link, its reader thread, reordering, silence, HEARTBEAT;
//! - [`replay`]: a capture streamed by a reader thread and published at real time × rate or
//!   paced by acknowledgement;
//! - [`options`]: the command line, and the options of the two sources;
//! - [`outlet`]: validation, publication and counts of a live source, behind a sink trait;
//! - [`ports`]: the raw topics' publishers and the watermark;
//! - [`pacing`]: when the next sample may go out: at real time × rate, or — for `--max` —
//!   by acknowledgement, never more than a bounded window of vehicle time ahead of the slowest
//!   consumer that is alive.

pub mod live;
pub mod mavlink;
pub mod options;
pub mod outlet;
pub mod pacing;
pub mod ports;
pub mod replay;
pub mod source;
pub mod validate;
