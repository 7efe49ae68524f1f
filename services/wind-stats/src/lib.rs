//! heliwind wind statistics: sustained wind, meteorological wind and
//! turbulence σ over trailing time windows, from the estimator's wind (the
//! paper's Eqs. 1–3, with the DCM of its Eq. 7).
//!
//! # Notation (as in the paper)
//!
//! * `W = [W_N, W_E, W_D]`: estimated wind, NED, the direction the air moves
//!   *to* (Eq. 2).
//! * `W0 = [W_N0, W_E0, 0]`: sustained wind, the moving time average of the
//!   horizontal `W` (Eq. 1).
//! * `δW = W − W0`: turbulence (Eq. 1); its vertical part is `W_D`.
//! * `W_meteo = −W0` (Eq. 3): speed and the direction the wind comes *from*,
//!   `atan2(−W_E0, −W_N0)`, 0° from north, 90° from east.
//! * `C_I^B(Φ, Θ, Ψ)`: NED-to-body DCM of 3-2-1 Euler angles (Eq. 7).
//! * Wind axes: along `W0`, across (to the right of along, seen from above),
//!   down; a right-handed frame. North, east, down when calm.
//!
//! # Layers
//!
//! * [`moving`]: moving mean and covariance over time windows (pure, generic):
//!   time-weighted with the 0.1 s gap rule, O(1) amortised, fixed memory,
//!   compensated sums that do not drift.
//! * [`wind`]: the wind report from estimates (pure): `W0`, speed, direction,
//!   σ in body and wind axes (exact for the report's `W0`), intensity, fill,
//!   flags.
//! * [`config`]: the TOML configuration and its validation.
//! * [`stage`]: `WindEstimate` → `WindReport`s at the report rate, by message time.
//!
//! # Choices (what an operator and a reviewer need to know)
//!
//! * **Time-weighted**, not sample-weighted: each estimate stands for the
//!   interval since the previous estimate; an interval longer than 0.1 s is a
//!   gap and carries no weight. `fill` is the covered share of the window,
//!   and the moments are time averages over the covered part.
//! * **One W0 per report**: every δWᵢ of a window uses the window's W0 at the
//!   report time; body-axis σ are exact for it (running moments of
//!   `[C·W, C_·N, C_·E]` per body axis, see [`wind`]).
//! * **σ** is the standard deviation about the window mean of each rotated
//!   component (the paper's moving variance), so a steady vertical wind or
//!   a steady attitude-induced offset is not turbulence.
//! * **Excluded** estimates (not converged, re-initialising) and rejected
//!   ones (bad values) are not wind: they advance time, their intervals are
//!   uncovered. A re-initialisation keeps the window (configurable).
//! * **Fixed memory**: one ring of 64-byte samples for the longest window
//!   at `max_input_rate_hz` (15 MB with the defaults); when it is full the
//!   oldest sample is dropped early, counted and flagged.
//! * **Time** is the estimates' `t_ns` only. A step back of up to 1 s is
//!   rejected; a longer one is a clock restart and drops the history.
//!
//! # Report flags (`WindReport::flags`)
//!
//! | bit | name | meaning |
//! |---|---|---|
//! | 1 | `WINDOW_NOT_FULL` | less history than the window since start (or a clock reset, or a clear on re-initialisation) |
//! | 2 | `EXCLUDED_NOT_CONVERGED` | estimates in the window were excluded: filter not converged (status bit 1 clear) or re-initialising (bit 16) |
//! | 4 | `CALM` | `\|W0\|` below `calm_speed_mps`: direction not meaningful, wind axes are north, east, down |
//! | 8 | `NO_DATA` | no covered time in the window; all numbers are 0 |
//! | 16 | `REINITIALISED` | the filter re-initialised within the window |
//! | 32 | `OVERFLOW` | estimates came faster than `max_input_rate_hz`; the oldest were dropped early |
//! | 64 | `REJECTED` | estimates in the window were rejected (non-finite or \|W\| > 1000 m/s, or time out of order) |

pub mod config;
pub mod moving;
pub mod stage;
pub mod wind;

pub use config::{RawWindStatsConfig, WindStatsConfig};
pub use stage::{StageCounters, WindStatsStage};
pub use wind::{Quality, WindObservation, WindStatistics, WindStatsCounters, WindSummary, flags};
