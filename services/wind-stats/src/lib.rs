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
