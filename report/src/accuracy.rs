//! Sustained-wind accuracy, the paper's headline result (Fig. 15, "Final Results"): the trailing
//! moving average `W0` of the horizontal wind over a window of T seconds, *by time* (Eq. 1 and
//! `method.md` §4), of the estimate and of the reference, compared as meteorological speed and
//! direction (Eq. 3: `W_meteo = −W0`).
//!
//! Both averages are exact time means of the piecewise-linear signals over the covered part of
//! `(t − T, t]` ([`Series::trailing_mean`]), evaluated on a 10 Hz grid from the end of the first
//! full window (the later of the two topics' starts plus T) to the earlier of their ends. A grid
//! point whose window is less than half covered on either side is skipped and counted. The
//! direction is compared only where the reference speed is at least 1 kt: below that it is
//! noise.

use heliwind_shared::messages::WindReport;

use crate::frames::{self, kt};
use crate::series::{Grid, Series, grid_spacing};
use crate::summary::{ErrorStats, SustainedAccuracy, SustainedWind, WindReportCheck};

/// The windows evaluated, s: the paper's one minute, and a shorter and a longer one.
pub const WINDOWS_S: [f64; 3] = [10.0, 60.0, 120.0];

/// The primary window (the paper's), s.
pub const PRIMARY_WINDOW_S: f64 = 60.0;

/// Rate of the evaluation grid, Hz.
pub const EVALUATION_RATE_HZ: f64 = 10.0;

/// Least covered share of a window for its average to count.
pub const MIN_FILL: f64 = 0.5;

/// Below this reference speed the direction is not compared, kt.
pub const MIN_SPEED_FOR_DIRECTION_KT: f64 = 1.0;

/// Sustained speed and direction over time, for the plot.
#[derive(Debug, Clone, Default)]
pub struct SustainedCurve {
    /// Window, s.
    pub window_s: f64,
    /// Instants, s.
    pub t_s: Vec<f64>,
    /// Estimate speed, kt (NaN where not evaluated).
    pub estimate_speed_kt: Vec<f64>,
    /// Estimate direction from, degrees.
    pub estimate_direction_deg: Vec<f64>,
    /// Reference speed, kt.
    pub reference_speed_kt: Option<Vec<f64>>,
    /// Reference direction from, degrees.
    pub reference_direction_deg: Option<Vec<f64>>,
}

/// The meteorological form of a horizontal mean.
pub fn sustained_wind(t_s: f64, mean_ned: [f64; 3], fill: f64) -> SustainedWind {
    let speed = frames::speed_mps(mean_ned[0], mean_ned[1]);
    SustainedWind {
        t_s,
        north_mps: mean_ned[0],
        east_mps: mean_ned[1],
        speed_mps: speed,
        speed_kt: kt(speed),
        direction_from_deg: frames::direction_from_deg(mean_ned[0], mean_ned[1]),
        fill,
    }
}

/// Every window of [`WINDOWS_S`], and the curve of the primary one.
pub fn sustained_all(
    est: &Series<3>,
    reference: Option<&Series<3>>,
) -> (Vec<SustainedAccuracy>, Option<SustainedCurve>) {
    let mut out = Vec::new();
    let mut curve = None;
    for w in WINDOWS_S {
        let (acc, c) = sustained(est, reference, w);
        if (w - PRIMARY_WINDOW_S).abs() < 1e-9 {
            curve = c;
        }
        out.push(acc);
    }
    (out, curve)
}

/// The accuracy of the `window_s` moving average.
pub fn sustained(
    est: &Series<3>,
    reference: Option<&Series<3>>,
    window_s: f64,
) -> (SustainedAccuracy, Option<SustainedCurve>) {
    let ei = est.info();
    let (first, last) = match reference {
        Some(r) => (
            ei.first_s.max(r.info().first_s),
            ei.last_s.min(r.info().last_s),
        ),
        None => (ei.first_s, ei.last_s),
    };
    let from_s = first + window_s;
    let mut acc = SustainedAccuracy {
        window_s,
        evaluated: false,
        note: None,
        from_s,
        to_s: last,
        grid_hz: EVALUATION_RATE_HZ,
        points: 0,
        points_skipped_fill: 0,
        direction_points_skipped_calm: 0,
        min_speed_for_direction_kt: MIN_SPEED_FOR_DIRECTION_KT,
        speed_error_kt: None,
        direction_error_deg: None,
        vector_error_kt: None,
        estimate_final: None,
        reference_final: None,
    };
    let span = (last - first).max(0.0);
    if from_s > last {
        acc.note = Some(format!(
            "not evaluated: the log covers {span:.1} s{}, shorter than the {window_s:.0} s window",
            if reference.is_some() {
                " with both estimate and reference"
            } else {
                ""
            }
        ));
        return (acc, None);
    }
    let grid = Grid::covering(
        from_s,
        last,
        grid_spacing(last - from_s, EVALUATION_RATE_HZ),
    );
    let mut curve = SustainedCurve {
        window_s,
        t_s: Vec::with_capacity(grid.n),
        estimate_speed_kt: Vec::with_capacity(grid.n),
        estimate_direction_deg: Vec::with_capacity(grid.n),
        reference_speed_kt: reference.map(|_| Vec::with_capacity(grid.n)),
        reference_direction_deg: reference.map(|_| Vec::with_capacity(grid.n)),
    };
    let mut speed_err = Vec::new();
    let mut dir_err = Vec::new();
    let mut vec_err = Vec::new();
    for t in grid.times() {
        curve.t_s.push(t);
        let e = est.trailing_mean(t, window_s, MIN_FILL);
        let r = reference.map(|r| r.trailing_mean(t, window_s, MIN_FILL));
        let ew = e.map(|(m, fill)| sustained_wind(t, m, fill));
        let rw = r.flatten().map(|(m, fill)| sustained_wind(t, m, fill));
        curve
            .estimate_speed_kt
            .push(ew.map_or(f64::NAN, |w| w.speed_kt));
        curve
            .estimate_direction_deg
            .push(ew.map_or(f64::NAN, |w| w.direction_from_deg));
        if let Some(v) = curve.reference_speed_kt.as_mut() {
            v.push(rw.map_or(f64::NAN, |w| w.speed_kt));
        }
        if let Some(v) = curve.reference_direction_deg.as_mut() {
            v.push(rw.map_or(f64::NAN, |w| w.direction_from_deg));
        }
        let Some(ew) = ew else {
            acc.points_skipped_fill += 1;
            continue;
        };
        match (reference.is_some(), rw) {
            (false, _) => {
                acc.points += 1;
                acc.estimate_final = Some(ew);
            }
            (true, None) => acc.points_skipped_fill += 1,
            (true, Some(rw)) => {
                acc.points += 1;
                speed_err.push(ew.speed_kt - rw.speed_kt);
                vec_err.push(kt(frames::speed_mps(
                    ew.north_mps - rw.north_mps,
                    ew.east_mps - rw.east_mps,
                )));
                if rw.speed_kt >= MIN_SPEED_FOR_DIRECTION_KT {
                    dir_err.push(frames::direction_error_deg(
                        ew.direction_from_deg,
                        rw.direction_from_deg,
                    ));
                } else {
                    acc.direction_points_skipped_calm += 1;
                }
                acc.estimate_final = Some(ew);
                acc.reference_final = Some(rw);
            }
        }
    }
    acc.evaluated = acc.points > 0;
    acc.speed_error_kt = ErrorStats::of(&speed_err);
    acc.direction_error_deg = ErrorStats::of(&dir_err);
    acc.vector_error_kt = ErrorStats::of(&vec_err);
    if !acc.evaluated {
        acc.note = Some(format!(
            "not evaluated: no point from {from_s:.1} s to {last:.1} s had both windows at least half covered"
        ));
    } else if acc.points_skipped_fill > 0 {
        acc.note = Some(format!(
            "{} of {} grid points skipped: a window less than half covered (gaps)",
            acc.points_skipped_fill, grid.n
        ));
    }
    (acc, Some(curve))
}

/// wind-stats' `/wind/report` (the primary window's reports) against this module's average of
/// the same estimate; `None` when the log holds no full-window report.
pub fn check_wind_reports(
    est: &Series<3>,
    reports: &[WindReport],
    t0_ns: u64,
) -> Option<WindReportCheck> {
    let mut compared = 0;
    let mut max_speed = 0.0f64;
    let mut max_dir = 0.0f64;
    let mut window = f64::NAN;
    for r in reports {
        if !(r.fill >= 0.99 && r.window_s.is_finite() && r.window_s > 0.0) {
            continue;
        }
        if (r.window_s - PRIMARY_WINDOW_S).abs() > 1e-6 {
            continue;
        }
        let t = r.t_ns.saturating_sub(t0_ns) as f64 * 1e-9;
        let Some((m, _)) = est.trailing_mean(t, r.window_s, 0.99) else {
            continue;
        };
        let own = sustained_wind(t, m, 1.0);
        if !(r.speed_kt.is_finite() && r.direction_from_deg.is_finite()) {
            continue;
        }
        compared += 1;
        window = r.window_s;
        max_speed = max_speed.max((own.speed_kt - r.speed_kt).abs());
        if own.speed_kt >= MIN_SPEED_FOR_DIRECTION_KT {
            max_dir = max_dir.max(
                frames::direction_error_deg(own.direction_from_deg, r.direction_from_deg).abs(),
            );
        }
    }
    (compared > 0).then_some(WindReportCheck {
        window_s: window,
        compared,
        max_speed_difference_kt: max_speed,
        max_direction_difference_deg: max_dir,
    })
}
