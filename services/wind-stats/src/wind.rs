//! Sustained wind, meteorological wind and turbulence statistics from the
//! estimated wind (the paper's Eqs. 1–3, with the DCM of Eq. 7).
//!
//! For every window, at the current time `now` (the latest estimate):
//!
//! * `W0 = [W̄_N, W̄_E, 0]`, the time-weighted mean of the horizontal
//!   estimated wind over the window (Eq. 1, sustained wind; its vertical part
//!   is zero by definition).
//! * `W_meteo = −W0` (Eq. 3): speed `|W0|` in m/s and kt, and the direction
//!   the wind comes *from*, `atan2(−W_E0, −W_N0)` in degrees in [0, 360).
//! * `δWᵢ = Wᵢ − W0`, with the **one** `W0` of the report time for every
//!   sample of the window (Eq. 1; its vertical part is `W_D`). Turbulence σ is
//!   the time-weighted standard deviation over the window (about the window
//!   mean, the paper's "moving variance") of the components of
//!   - `C_I^B(Φᵢ, Θᵢ, Ψᵢ) δWᵢ` (body axes, each sample with its own attitude),
//!   - `R_w δWᵢ` (wind axes: along `W0`, across it to the right, down).
//!
//! # Exact O(1) body-axis variance
//!
//! Body axis `k` of sample `i` is `yᵢₖ = aᵢₖ − Cᵢₖ₁ W0_N − Cᵢₖ₂ W0_E` with
//! `aᵢ = Cᵢ Wᵢ` (the `D` column drops out because `W0_D = 0`). With
//! `zᵢₖ = [aᵢₖ, Cᵢₖ₁, Cᵢₖ₂]` and `v = [1, −W0_N, −W0_E]`, `yᵢₖ = v·zᵢₖ`, so
//! `var(y_k) = vᵀ Cov(z_k) v`: the moving covariance of the three vectors
//! `z_k` (kept by [`crate::moving`]) gives the exact variance for whatever
//! `W0` the window has at report time, with no approximation such as
//! `δWᵢ = Wᵢ − W0(tᵢ)`. In wind axes the rotation is the same for every
//! sample, so `σ² = diag(R_w Cov(W) R_wᵀ)`.
//!
//! # Calm
//!
//! When `|W0|` is below `calm_speed_mps` the direction is not meaningful: the
//! report sets [`flags::CALM`], still gives the direction by the formula
//! (0 when `W0` is exactly zero), and takes the wind axes as north, east,
//! down, i.e. the axes of a wind from the north, the direction that a calm
//! METAR reports (`00000KT`); the σ are the same for a wind from the south
//! (a sign flip), so the choice only names the axes.
//!
//! # Which estimates count
//!
//! An estimate is wind when its filter is converged and was not
//! re-initialised in that step ([`Quality::Converged`]) and its values are
//! finite and plausible (`|W| ≤` [`MAX_WIND_MPS`] per component). Any other
//! estimate is excluded (not converged, re-initialising: flag 2) or rejected
//! (bad values: flag 64): it advances time, and the interval it stands for
//! counts as uncovered, so `fill` drops by it. An estimate earlier than the
//! previous one is rejected without effect, unless it is earlier by more
//! than [`TIME_RESET_NS`], which is a restart of the clock (a new capture):
//! then all history is dropped.
//! A re-initialisation keeps the window by default (the converged estimates
//! before it are still valid wind history; the filter needs a while to
//! converge again, and meanwhile the operator keeps a sustained wind, with
//! `fill` and [`flags::REINITIALISED`] saying why it ages); with
//! `clear_on_reinit` the windows start afresh instead.

use heliwind_shared::frames::{dcm_ned_to_body, direction_from_deg, kt};

use crate::config::WindStatsConfig;
use crate::moving::{BlockSample, Moments, MovingStats, PushOutcome};

/// Gap rule of the contract: a gap longer than this between consecutive
/// estimates counts as uncovered, ns (0.1 s).
pub const COVERAGE_GAP_NS: u64 = 100_000_000;

/// A wind component beyond this is not wind but a broken estimate, m/s.
pub const MAX_WIND_MPS: f64 = 1000.0;

/// A time step backwards by more than this is a restart of the clock (a new
/// capture, say): the history is dropped. A smaller one is rejected, ns.
pub const TIME_RESET_NS: u64 = 1_000_000_000;

/// MIL-F-8785C low-altitude vertical σ for light, moderate and severe
/// turbulence (W20 = 15, 30, 45 kt), m/s.
pub const MIL_F_8785C_VERTICAL_SIGMA_MPS: [f64; 3] = [0.77, 1.54, 2.31];

/// Boundaries between the intensity classes 0|1|2|3 (midpoints of 0 and the
/// σ above), m/s; a σ on a boundary goes to the higher class.
pub const INTENSITY_BOUNDARIES_MPS: [f64; 3] = [0.385, 1.155, 1.925];

/// Bits of [`WindSummary::flags`] (the report's `flags`).
pub mod flags {
    /// Less history than the window: the stage has seen estimates for less
    /// than the window's span (since its start, a clock reset or a clear).
    pub const WINDOW_NOT_FULL: u32 = 1;
    /// Estimates in the window were excluded as not wind: not converged
    /// (status bit 1 clear) or a re-initialisation step (status bit 16).
    pub const EXCLUDED_NOT_CONVERGED: u32 = 2;
    /// `|W0|` below the calm speed: direction not meaningful, wind axes are
    /// north, east, down.
    pub const CALM: u32 = 4;
    /// No covered time in the window: every number of the report is 0.
    pub const NO_DATA: u32 = 8;
    /// The filter re-initialised within the window.
    pub const REINITIALISED: u32 = 16;
    /// Estimates arrived faster than the configured maximum rate within the
    /// window, and the oldest were dropped early (the window is shorter).
    pub const OVERFLOW: u32 = 32;
    /// Estimates in the window were rejected: non-finite or implausible
    /// values, or a time earlier than the previous estimate.
    pub const REJECTED: u32 = 64;
}

/// What the estimator says about an estimate (from its `status` bits).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quality {
    /// Converged and not re-initialised in this step: wind.
    Converged,
    /// Not converged (status bit 1 clear): excluded.
    NotConverged,
    /// Re-initialised in this step (status bit 16): excluded.
    Reinitialised,
}

/// One wind estimate, as the statistics need it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WindObservation {
    /// Time the estimate refers to, vehicle clock, ns.
    pub t_ns: u64,
    /// Estimated wind W (air velocity over ground) in NED, m/s.
    pub wind_ned_mps: [f64; 3],
    /// Estimated attitude [Φ, Θ, Ψ] (3-2-1 Euler angles), rad.
    pub euler_rad: [f64; 3],
    /// Filter status of this step.
    pub quality: Quality,
}

/// What happened to an observation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObserveOutcome {
    /// Used as wind.
    Used,
    /// Used as wind, but the ring was full and the oldest sample was dropped.
    UsedEvictingOldest,
    /// Excluded as not converged or re-initialising; time advanced.
    Excluded,
    /// Rejected: non-finite or implausible values; time advanced.
    RejectedInvalid,
    /// Rejected: earlier than the previous estimate (by at most
    /// [`TIME_RESET_NS`]); nothing changed.
    RejectedOutOfOrder,
    /// Earlier than the previous estimate by more than [`TIME_RESET_NS`]:
    /// the history was dropped and the observation taken as the first one.
    TimeReset,
}

/// Counters since construction, for the health topic.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WindStatsCounters {
    /// Observations received.
    pub received: u64,
    /// Observations used as wind.
    pub used: u64,
    /// Excluded because the filter was not converged.
    pub excluded_not_converged: u64,
    /// Excluded because the filter re-initialised in that step.
    pub excluded_reinitialised: u64,
    /// Rejected for non-finite or implausible values.
    pub rejected_invalid: u64,
    /// Rejected for a time earlier than the previous observation.
    pub rejected_out_of_order: u64,
    /// Clock restarts (history dropped).
    pub time_resets: u64,
    /// Samples dropped early because the ring was full.
    pub overflow_evictions: u64,
    /// Windows cleared because of a re-initialisation (`clear_on_reinit`).
    pub clears_on_reinit: u64,
}

/// The statistics of one window at the current time (the report without
/// its message header).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WindSummary {
    /// Window span, s.
    pub window_s: f64,
    /// Share of the window covered by wind estimates, 0..1.
    pub fill: f64,
    /// Sustained wind W0 (north, east), NED, m/s.
    pub sustained_ned_mps: [f64; 2],
    /// Meteorological wind speed |W0|, m/s.
    pub speed_mps: f64,
    /// Meteorological wind speed |W0|, kt.
    pub speed_kt: f64,
    /// Direction the wind comes from, degrees clockwise from true north, [0, 360).
    pub direction_from_deg: f64,
    /// σ of C_I^B δW (body FRD x, y, z), m/s.
    pub turbulence_std_body_mps: [f64; 3],
    /// σ of δW in wind axes (along W0, across to the right, down), m/s.
    pub turbulence_std_wind_mps: [f64; 3],
    /// MIL-F-8785C class of the vertical σ: 0 none, 1 light, 2 moderate, 3 severe.
    pub intensity: u32,
    /// Bit set of [`flags`].
    pub flags: u32,
}

/// The sample stored per estimate: wind and attitude, 48 bytes. Its blocks
/// are `W` and the three `z_k` of the module doc.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct WindSample {
    wind_ned_mps: [f64; 3],
    euler_rad: [f64; 3],
}

impl BlockSample<4> for WindSample {
    #[inline]
    fn blocks(&self) -> [[f64; 3]; 4] {
        let c = dcm_ned_to_body(self.euler_rad);
        let w = &self.wind_ned_mps;
        let z = |row: &[f64; 3]| {
            [
                row[0] * w[0] + row[1] * w[1] + row[2] * w[2],
                row[0],
                row[1],
            ]
        };
        [*w, z(&c[0]), z(&c[1]), z(&c[2])]
    }
}

/// Intensity class (0 none, 1 light, 2 moderate, 3 severe) whose
/// MIL-F-8785C low-altitude vertical σ is nearest to `vertical_std_mps`.
pub fn intensity_class(vertical_std_mps: f64) -> u32 {
    INTENSITY_BOUNDARIES_MPS
        .iter()
        .filter(|&&b| vertical_std_mps >= b)
        .count() as u32
}

/// Per-window bookkeeping besides the moments.
#[derive(Clone, Copy, Debug)]
struct WindowTimes {
    span_ns: u64,
    window_s: f64,
}

/// Times of the latest events that the flags report while they are inside a window.
#[derive(Clone, Copy, Debug, Default)]
struct Events {
    history_start_ns: Option<u64>,
    excluded_ns: Option<u64>,
    reinit_ns: Option<u64>,
    overflow_ns: Option<u64>,
    rejected_ns: Option<u64>,
}

/// Wind statistics over several windows (the first is the primary).
#[derive(Clone, Debug)]
pub struct WindStatistics {
    stats: MovingStats<WindSample, 4>,
    windows: Vec<WindowTimes>,
    calm_speed_mps: f64,
    clear_on_reinit: bool,
    events: Events,
    counters: WindStatsCounters,
    /// Latest time seen (any observation), for the out-of-order rule.
    latest_ns: Option<u64>,
}

impl WindStatistics {
    /// Allocates the ring for the longest window at the configured maximum
    /// input rate; nothing allocates afterwards.
    pub fn new(config: &WindStatsConfig) -> Self {
        let windows: Vec<WindowTimes> = config
            .windows_s()
            .iter()
            .map(|&s| WindowTimes {
                span_ns: seconds_to_ns(s),
                window_s: s,
            })
            .collect();
        let spans: Vec<u64> = windows.iter().map(|w| w.span_ns).collect();
        Self {
            stats: MovingStats::new(&spans, config.ring_capacity(), COVERAGE_GAP_NS),
            windows,
            calm_speed_mps: config.calm_speed_mps(),
            clear_on_reinit: config.clear_on_reinit(),
            events: Events::default(),
            counters: WindStatsCounters::default(),
            latest_ns: None,
        }
    }

    /// Takes one estimate. Cannot fail; see [`ObserveOutcome`].
    pub fn observe(&mut self, obs: &WindObservation) -> ObserveOutcome {
        self.counters.received += 1;
        let t = obs.t_ns;
        let mut reset = false;
        if let Some(latest) = self.latest_ns
            && t < latest
        {
            if latest - t <= TIME_RESET_NS {
                self.counters.rejected_out_of_order += 1;
                self.events.rejected_ns = Some(latest);
                return ObserveOutcome::RejectedOutOfOrder;
            }
            self.stats.reset();
            self.events = Events::default();
            self.counters.time_resets += 1;
            reset = true;
        }
        self.latest_ns = Some(t);
        if self.events.history_start_ns.is_none() {
            self.events.history_start_ns = Some(t);
        }

        let outcome = match obs.quality {
            Quality::Converged if !plausible(obs) => {
                self.counters.rejected_invalid += 1;
                self.events.rejected_ns = Some(t);
                self.stats.mark(t);
                ObserveOutcome::RejectedInvalid
            }
            Quality::Converged => {
                let sample = WindSample {
                    wind_ned_mps: obs.wind_ned_mps,
                    euler_rad: obs.euler_rad,
                };
                self.counters.used += 1;
                match self.stats.push(t, sample) {
                    PushOutcome::StoredEvictingOldest => {
                        self.counters.overflow_evictions += 1;
                        self.events.overflow_ns = Some(t);
                        ObserveOutcome::UsedEvictingOldest
                    }
                    _ => ObserveOutcome::Used,
                }
            }
            Quality::NotConverged => {
                self.counters.excluded_not_converged += 1;
                self.events.excluded_ns = Some(t);
                self.stats.mark(t);
                ObserveOutcome::Excluded
            }
            Quality::Reinitialised => {
                self.counters.excluded_reinitialised += 1;
                if self.clear_on_reinit {
                    // A fresh start: nothing before this step is in any window.
                    self.stats.clear();
                    self.events = Events {
                        history_start_ns: Some(t),
                        ..Events::default()
                    };
                    self.counters.clears_on_reinit += 1;
                }
                self.events.excluded_ns = Some(t);
                self.events.reinit_ns = Some(t);
                self.stats.mark(t);
                ObserveOutcome::Excluded
            }
        };
        if reset {
            ObserveOutcome::TimeReset
        } else {
            outcome
        }
    }

    /// Number of windows (the first is the primary).
    pub fn window_count(&self) -> usize {
        self.windows.len()
    }

    /// Window spans, s, primary first.
    pub fn windows_s(&self) -> impl Iterator<Item = f64> + '_ {
        self.windows.iter().map(|w| w.window_s)
    }

    /// Counters since construction.
    pub fn counters(&self) -> WindStatsCounters {
        self.counters
    }

    /// Ring capacity, samples (fixed at construction).
    pub fn capacity(&self) -> usize {
        self.stats.capacity()
    }

    /// Latest observation time, ns (`None` before the first).
    pub fn now_ns(&self) -> Option<u64> {
        self.latest_ns
    }

    /// The statistics of window `window` at the latest observation's time.
    /// An index past the last window gives an all-zero summary.
    pub fn summary(&self, window: usize) -> WindSummary {
        let Some(times) = self.windows.get(window) else {
            return WindSummary::default();
        };
        let now = self.stats.now_ns();
        let recent = |t: Option<u64>| t.is_some_and(|t| t.saturating_add(times.span_ns) > now);
        let mut flags = 0;
        let full = self
            .events
            .history_start_ns
            .is_some_and(|s| now - s.min(now) >= times.span_ns);
        if !full {
            flags |= flags::WINDOW_NOT_FULL;
        }
        if recent(self.events.excluded_ns) {
            flags |= flags::EXCLUDED_NOT_CONVERGED;
        }
        if recent(self.events.reinit_ns) {
            flags |= flags::REINITIALISED;
        }
        if recent(self.events.overflow_ns) {
            flags |= flags::OVERFLOW;
        }
        if recent(self.events.rejected_ns) {
            flags |= flags::REJECTED;
        }
        let fill = (self.stats.covered_ns(window) as f64 / times.span_ns as f64).clamp(0.0, 1.0);
        let Some(m) = self.stats.moments(window) else {
            return WindSummary {
                window_s: times.window_s,
                fill,
                flags: flags | flags::NO_DATA,
                ..WindSummary::default()
            };
        };
        let (summary_flags, summary) = summarise(&m, self.calm_speed_mps);
        WindSummary {
            window_s: times.window_s,
            fill,
            flags: flags | summary_flags,
            ..summary
        }
    }
}

/// Speed, direction, σ and intensity from the moments of a window.
fn summarise(m: &Moments<4>, calm_speed_mps: f64) -> (u32, WindSummary) {
    let [wind, z_x, z_y, z_z] = &m.covariance;
    let w0 = [m.mean[0][0], m.mean[0][1]];
    let speed = w0[0].hypot(w0[1]);
    let calm = speed < calm_speed_mps || speed == 0.0;
    let along = if calm {
        [1.0, 0.0, 0.0]
    } else {
        [w0[0] / speed, w0[1] / speed, 0.0]
    };
    let across = [-along[1], along[0], 0.0];
    let down = [0.0, 0.0, 1.0];
    let v = [1.0, -w0[0], -w0[1]];
    let std = |cov: &[[f64; 3]; 3], u: &[f64; 3]| quadratic_form(cov, u).max(0.0).sqrt();
    let vertical = std(wind, &down);
    let summary = WindSummary {
        sustained_ned_mps: w0,
        speed_mps: speed,
        speed_kt: kt(speed),
        direction_from_deg: direction_from_deg(w0[0], w0[1]),
        turbulence_std_body_mps: [std(z_x, &v), std(z_y, &v), std(z_z, &v)],
        turbulence_std_wind_mps: [std(wind, &along), std(wind, &across), vertical],
        intensity: intensity_class(vertical),
        ..WindSummary::default()
    };
    (if calm { flags::CALM } else { 0 }, summary)
}

/// `uᵀ M u`.
fn quadratic_form(m: &[[f64; 3]; 3], u: &[f64; 3]) -> f64 {
    m.iter()
        .zip(u)
        .map(|(row, ui)| ui * row.iter().zip(u).map(|(mij, uj)| mij * uj).sum::<f64>())
        .sum()
}

/// Finite values and a wind that can be wind.
fn plausible(obs: &WindObservation) -> bool {
    obs.wind_ned_mps
        .iter()
        .all(|w| w.is_finite() && w.abs() <= MAX_WIND_MPS)
        && obs.euler_rad.iter().all(|a| a.is_finite())
}

/// Seconds to whole nanoseconds (at least 1).
pub(crate) fn seconds_to_ns(s: f64) -> u64 {
    let ns = (s * 1e9).round();
    if ns.is_finite() && ns >= 1.0 {
        ns as u64
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dcm_of_zero_attitude_is_identity() {
        let c = dcm_ned_to_body([0.0; 3]);
        for (i, row) in c.iter().enumerate() {
            for (j, e) in row.iter().enumerate() {
                assert_eq!(*e, if i == j { 1.0 } else { 0.0 });
            }
        }
    }

    #[test]
    fn yaw_east_puts_an_east_wind_on_the_nose() {
        let c = dcm_ned_to_body([0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        let b: Vec<f64> = c.iter().map(|r| r[1]).collect();
        assert!((b[0] - 1.0).abs() < 1e-15 && b[1].abs() < 1e-15);
    }

    #[test]
    fn intensity_boundaries_are_the_midpoints() {
        assert_eq!(intensity_class(0.0), 0);
        assert_eq!(intensity_class(0.384), 0);
        assert_eq!(intensity_class(0.385), 1);
        assert_eq!(intensity_class(1.154), 1);
        assert_eq!(intensity_class(1.155), 2);
        assert_eq!(intensity_class(1.925), 3);
        assert_eq!(intensity_class(10.0), 3);
        for (i, s) in MIL_F_8785C_VERTICAL_SIGMA_MPS.iter().enumerate() {
            assert_eq!(intensity_class(*s), i as u32 + 1);
        }
    }
}
