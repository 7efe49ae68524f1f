//! The wind-statistics stage: `/estimate/wind` in, `/wind/report` (primary
//! window) and `/wind/report/windows` (every window) out. No IPC and no clock:
//! time is the estimates' `t_ns`, so a replay gives the same reports.
//!
//! Reports fall due on a grid of the message clock, every `1/report_rate_hz`
//! seconds: the first estimate at or after a grid instant triggers one round
//! of reports (one per window) for the window ending at that estimate's
//! `t_ns`. Missed grid instants (a gap in the estimates) are skipped, not
//! caught up. A report carries `t_ns` and `ingest_ns` of that estimate.

use heliwind_shared::messages::{WindEstimate, WindReport, status};

use crate::config::WindStatsConfig;
use crate::wind::{
    ObserveOutcome, Quality, WindObservation, WindStatistics, WindStatsCounters, WindSummary,
};

/// The stage's counters, for `/health/wind-stats`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StageCounters {
    /// The statistics' counters (received, used, excluded, rejected, …).
    pub stats: WindStatsCounters,
    /// Report rounds produced (each round is one report per window).
    pub report_rounds: u64,
}

impl StageCounters {
    /// Estimates rejected as bad input (non-finite or implausible values,
    /// time out of order): the health topic's `rejected`.
    pub fn rejected(&self) -> u64 {
        self.stats.rejected_invalid + self.stats.rejected_out_of_order
    }

    /// Samples lost from a window before their time (ring overflow): the
    /// health topic's `dropped`.
    pub fn dropped(&self) -> u64 {
        self.stats.overflow_evictions
    }

    /// Clock restarts seen in the input: the health topic's `restarts`.
    pub fn restarts(&self) -> u64 {
        self.stats.time_resets
    }
}

/// Estimates in, reports out.
#[derive(Clone, Debug)]
pub struct WindStatsStage {
    stats: WindStatistics,
    period_ns: u64,
    next_due_ns: u64,
    /// The latest round, primary first; allocated once.
    reports: Vec<WindReport>,
    report_rounds: u64,
    latest_t_ns: u64,
    latest_ingest_ns: u64,
}

impl WindStatsStage {
    /// A stage for a validated configuration. Allocates the sample ring
    /// (64 bytes × [`WindStatsConfig::ring_capacity`]); nothing afterwards.
    pub fn new(config: &WindStatsConfig) -> Self {
        let stats = WindStatistics::new(config);
        let reports = vec![WindReport::default(); stats.window_count()];
        let period_ns = (1e9 / config.report_rate_hz()).round().max(1.0) as u64;
        Self {
            stats,
            period_ns,
            next_due_ns: 0,
            reports,
            report_rounds: 0,
            latest_t_ns: 0,
            latest_ingest_ns: 0,
        }
    }

    /// Takes one estimate; returns a round of reports (primary first) when
    /// one fell due. Cannot fail and does not allocate.
    pub fn push(&mut self, estimate: &WindEstimate) -> Option<&[WindReport]> {
        let outcome = self.stats.observe(&observation(estimate));
        match outcome {
            ObserveOutcome::RejectedOutOfOrder => return None,
            ObserveOutcome::TimeReset => self.next_due_ns = 0,
            _ => {}
        }
        self.latest_t_ns = estimate.t_ns;
        self.latest_ingest_ns = estimate.ingest_ns;
        if estimate.t_ns < self.next_due_ns {
            return None;
        }
        self.next_due_ns = (estimate.t_ns / self.period_ns + 1).saturating_mul(self.period_ns);
        Some(self.report_now())
    }

    /// Produces a round of reports now (at the latest estimate), whether or
    /// not one is due — e.g. at the end of a replay. Does not move the grid.
    pub fn report_now(&mut self) -> &[WindReport] {
        let seq = self.report_rounds;
        for (i, report) in self.reports.iter_mut().enumerate() {
            *report = to_report(
                &self.stats.summary(i),
                seq,
                self.latest_t_ns,
                self.latest_ingest_ns,
            );
        }
        self.report_rounds += 1;
        &self.reports
    }

    /// The latest round of reports, primary first (all zero before the first).
    pub fn reports(&self) -> &[WindReport] {
        &self.reports
    }

    /// The latest primary-window report.
    pub fn primary(&self) -> WindReport {
        self.reports.first().copied().unwrap_or_default()
    }

    /// Window spans, s, primary first (the order of [`reports`](Self::reports)).
    pub fn windows_s(&self) -> impl Iterator<Item = f64> + '_ {
        self.stats.windows_s()
    }

    /// Counters since construction.
    pub fn counters(&self) -> StageCounters {
        StageCounters {
            stats: self.stats.counters(),
            report_rounds: self.report_rounds,
        }
    }

    /// Time of the latest accepted estimate, ns (0 before the first).
    pub fn latest_t_ns(&self) -> u64 {
        self.latest_t_ns
    }
}

/// The statistics' view of an estimate: a re-initialisation step is never
/// wind, even when its converged bit is set.
pub fn observation(estimate: &WindEstimate) -> WindObservation {
    let quality = if estimate.status & status::REINITIALISED != 0 {
        Quality::Reinitialised
    } else if estimate.status & status::CONVERGED == 0 {
        Quality::NotConverged
    } else {
        Quality::Converged
    };
    WindObservation {
        t_ns: estimate.t_ns,
        wind_ned_mps: estimate.wind_ned_mps,
        euler_rad: estimate.euler_rad,
        quality,
    }
}

fn to_report(s: &WindSummary, seq: u64, t_ns: u64, ingest_ns: u64) -> WindReport {
    WindReport {
        seq,
        t_ns,
        ingest_ns,
        window_s: s.window_s,
        fill: s.fill,
        sustained_ned_mps: s.sustained_ned_mps,
        speed_mps: s.speed_mps,
        speed_kt: s.speed_kt,
        direction_from_deg: s.direction_from_deg,
        turbulence_std_body_mps: s.turbulence_std_body_mps,
        turbulence_std_wind_mps: s.turbulence_std_wind_mps,
        intensity: s.intensity,
        flags: s.flags,
    }
}
