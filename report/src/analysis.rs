//! The report's analysis of a capture, without files: reads the topics into [`Series`], picks
//! the reference, estimates its lag, and runs the sustained-wind accuracy ([`crate::accuracy`]),
//! the frequency-domain comparison ([`crate::frequency`]), the turbulence σ
//! ([`crate::turbulence`]) and the filter health ([`crate::health`]). The result is the
//! [`Summary`] plus the [`Curves`] the plots draw.

use std::path::Path;

use heliwind_shared::capture::{AnyMessage, Capture, CaptureError, MetadataRecord, stream_capture};
use heliwind_shared::limits;
use heliwind_shared::messages::{Anemometer, TruthWind, WindEstimate, WindReport};
use heliwind_shared::topics;

use crate::accuracy::{self, SustainedCurve};
use crate::error::AnalysisError;
use crate::frames::{self, unwrap_rad};
use crate::frequency::{self, FrameSpectra};
use crate::health::{self, FilterCurves};
use crate::lag;
use crate::series::{Grid, Series, grid_spacing};
use crate::summary::{
    InstantAccuracy, LogInfo, ReferenceInfo, ReferenceKind, SUMMARY_SCHEMA, Summary,
};
use crate::turbulence::{self, TurbulenceCurves};

/// The topic of the estimate.
pub const ESTIMATE_TOPIC: &str = topics::ESTIMATE_WIND.name();

/// The physical range of a wind component, m/s: estimates and references outside it are
/// skipped and counted, never averaged.
const WIND_RANGE: std::ops::RangeInclusive<f64> = -limits::WIND_MPS..=limits::WIND_MPS;

/// The topic of wind-stats' report.
pub const WIND_REPORT_TOPIC: &str = topics::WIND_REPORT.name();

/// Every topic the analysis reads (the report decodes no other).
pub const TOPICS: [&str; 4] = [
    ESTIMATE_TOPIC,
    topics::TRUTH_WIND.name(),
    topics::REFERENCE_ANEMOMETER.name(),
    WIND_REPORT_TOPIC,
];

/// The analysis grid's rate is the slowest of this, the estimate's and the reference's, Hz.
pub const MAX_ANALYSIS_RATE_HZ: f64 = 20.0;

/// Which reference to compare against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ReferenceChoice {
    /// `/truth/wind` when present, else `/reference/anemometer`, else none (estimate alone).
    #[default]
    Auto,
    /// `/truth/wind`; an error when absent.
    Truth,
    /// `/reference/anemometer`; an error when absent.
    Anemometer,
}

impl std::str::FromStr for ReferenceChoice {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            "truth" => Ok(Self::Truth),
            "anemometer" => Ok(Self::Anemometer),
            other => Err(format!(
                "unknown reference `{other}`: expected `truth`, `anemometer` or `auto`"
            )),
        }
    }
}

impl std::fmt::Display for ReferenceChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Auto => "auto",
            Self::Truth => "truth",
            Self::Anemometer => "anemometer",
        })
    }
}

/// The signals the plots draw. Missing values are NaN (a break in a line).
#[derive(Debug, Clone, Default)]
pub struct Curves {
    /// The analysis grid's instants, s.
    pub t_s: Vec<f64>,
    /// The estimate on the grid, N E D, m/s.
    pub estimate_ned: [Vec<f64>; 3],
    /// The reference on the grid (shifted by the applied lag), N E D, m/s.
    pub reference_ned: Option<[Vec<f64>; 3]>,
    /// The reference's name for legends.
    pub reference_name: Option<String>,
    /// Sustained speed and direction over time, primary window.
    pub sustained: Option<SustainedCurve>,
    /// Spectra in NED and body axes.
    pub spectra: Vec<FrameSpectra>,
    /// Moving σ over time.
    pub turbulence: Option<TurbulenceCurves>,
    /// NIS and status bits over time.
    pub filter: FilterCurves,
}

/// A summary with the curves behind it.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// The numbers.
    pub summary: Summary,
    /// The signals to plot.
    pub curves: Curves,
}

/// The estimate's series, read from the capture.
pub(crate) struct EstimateSeries {
    pub wind: Series<3>,
    pub std: Series<3>,
    /// Euler angles with the yaw unwrapped, so that a cell mean never averages across ±π.
    pub attitude: Series<3>,
    pub steps: Vec<health::Step>,
}

fn seconds(t_ns: u64, t0_ns: u64) -> f64 {
    t_ns.saturating_sub(t0_ns) as f64 * 1e-9
}

/// Analyses a capture against the chosen reference.
///
/// # Errors
/// [`AnalysisError::NoEstimate`] when the capture has no usable `/estimate/wind`,
/// [`AnalysisError::MissingReference`] when an explicitly chosen reference is absent.
pub fn analyse(capture: &Capture, reference: ReferenceChoice) -> Result<Summary, AnalysisError> {
    analyse_with_curves(capture, reference).map(|a| a.summary)
}

/// [`analyse`], keeping the curves for the plots.
///
/// # Errors
/// As [`analyse`].
pub fn analyse_with_curves(
    capture: &Capture,
    reference: ReferenceChoice,
) -> Result<Analysis, AnalysisError> {
    analyse_inputs(LogInputs::from_capture(capture), reference)
}

/// The messages of the [`TOPICS`] the analysis reads, typed: what a log costs in memory before
/// the analysis (a fraction of the decoded records it is read from).
#[derive(Debug, Clone, Default)]
pub struct LogInputs {
    /// `/estimate/wind`.
    pub estimates: Vec<WindEstimate>,
    /// `/truth/wind`.
    pub truth: Vec<TruthWind>,
    /// `/reference/anemometer`.
    pub anemometer: Vec<Anemometer>,
    /// `/wind/report`.
    pub reports: Vec<WindReport>,
}

impl LogInputs {
    /// The inputs of a capture in memory.
    pub fn from_capture(capture: &Capture) -> Self {
        LogInputs {
            estimates: capture.messages(ESTIMATE_TOPIC),
            truth: capture.messages(ReferenceKind::Truth.topic()),
            anemometer: capture.messages(ReferenceKind::Anemometer.topic()),
            reports: capture.messages(WIND_REPORT_TOPIC),
        }
    }

    /// Reads the inputs of the log at `path` in one streaming pass (no other topic is decoded),
    /// with the log's metadata records.
    ///
    /// # Errors
    /// As [`heliwind_shared::capture::stream_capture`].
    pub fn read(path: &Path) -> Result<(Self, Vec<MetadataRecord>), CaptureError> {
        let mut inputs = LogInputs::default();
        let streamed = stream_capture(path, &|t| TOPICS.contains(&t), |r| match r.message {
            AnyMessage::WindEstimate(m) if r.topic == ESTIMATE_TOPIC => inputs.estimates.push(m),
            AnyMessage::TruthWind(m) => inputs.truth.push(m),
            AnyMessage::Anemometer(m) => inputs.anemometer.push(m),
            AnyMessage::WindReport(m) if r.topic == WIND_REPORT_TOPIC => inputs.reports.push(m),
            _ => {}
        })?;
        Ok((inputs, streamed.metadata))
    }
}

/// [`analyse_with_curves`] on inputs already read.
///
/// # Errors
/// As [`analyse`].
pub fn analyse_inputs(
    inputs: LogInputs,
    reference: ReferenceChoice,
) -> Result<Analysis, AnalysisError> {
    let LogInputs {
        mut estimates,
        truth,
        anemometer,
        reports,
    } = inputs;
    if estimates.is_empty() {
        return Err(AnalysisError::NoEstimate {
            topic: ESTIMATE_TOPIC,
        });
    }
    estimates.sort_by_key(|e| e.t_ns);
    let kind = match reference {
        ReferenceChoice::Auto if !truth.is_empty() => Some(ReferenceKind::Truth),
        ReferenceChoice::Auto if !anemometer.is_empty() => Some(ReferenceKind::Anemometer),
        ReferenceChoice::Auto => None,
        ReferenceChoice::Truth if truth.is_empty() => {
            return Err(AnalysisError::MissingReference {
                topic: ReferenceKind::Truth.topic(),
            });
        }
        ReferenceChoice::Truth => Some(ReferenceKind::Truth),
        ReferenceChoice::Anemometer if anemometer.is_empty() => {
            return Err(AnalysisError::MissingReference {
                topic: ReferenceKind::Anemometer.topic(),
            });
        }
        ReferenceChoice::Anemometer => Some(ReferenceKind::Anemometer),
    };
    let raw_reference: Vec<(u64, [f64; 3])> = match kind {
        Some(ReferenceKind::Truth) => truth.iter().map(|m| (m.t_ns, m.wind_ned_mps)).collect(),
        Some(ReferenceKind::Anemometer) => anemometer
            .iter()
            .map(|m| (m.t_ns, m.wind_ned_mps))
            .collect(),
        None => Vec::new(),
    };
    let t0_ns = estimates
        .iter()
        .map(|e| e.t_ns)
        .chain(raw_reference.iter().map(|r| r.0))
        .min()
        .unwrap_or(0);

    let est = read_estimate(&estimates, t0_ns);
    if est.wind.len() < 2 {
        return Err(AnalysisError::NoEstimate {
            topic: ESTIMATE_TOPIC,
        });
    }
    let reference_series = kind
        .map(|k| {
            (
                k,
                Series::within(
                    raw_reference.iter().map(|(t, w)| (seconds(*t, t0_ns), *w)),
                    WIND_RANGE,
                ),
            )
        })
        .filter(|(_, s)| s.len() >= 2);

    let mut notes = Vec::new();
    let ei = est.wind.info();
    if ei.non_finite_skipped > 0 {
        notes.push(format!(
            "{} `{ESTIMATE_TOPIC}` samples with a non-finite wind were skipped",
            ei.non_finite_skipped
        ));
    }
    if ei.out_of_range_skipped > 0 {
        notes.push(format!(
            "{} `{ESTIMATE_TOPIC}` samples with a wind component beyond ±{} m/s were skipped: no flyable wind is that strong, so they are filter faults and are not judged",
            ei.out_of_range_skipped,
            limits::WIND_MPS
        ));
    }
    if ei.gaps > 0 {
        notes.push(format!(
            "`{ESTIMATE_TOPIC}` has {} gap(s) longer than {:.2} s (longest {:.1} s); gaps count as uncovered",
            ei.gaps, ei.gap_limit_s, ei.longest_gap_s
        ));
    }
    if let Some((k, r)) = &reference_series
        && r.info().out_of_range_skipped > 0
    {
        notes.push(format!(
            "{} `{}` samples beyond ±{} m/s were skipped (a faulty reference)",
            r.info().out_of_range_skipped,
            k.topic(),
            limits::WIND_MPS
        ));
    }
    if let (Some(k), None) = (kind, &reference_series) {
        notes.push(format!(
            "`{}` has fewer than two finite samples; the report shows the estimate alone",
            k.topic()
        ));
    }

    // The analysis grid: both topics resampled to the slower rate (at most 20 Hz) over the
    // union of their spans.
    let mut rate = MAX_ANALYSIS_RATE_HZ.min(ei.rate_hz.max(1.0));
    let (mut from, mut to) = (ei.first_s, ei.last_s);
    if let Some((_, r)) = &reference_series {
        let ri = r.info();
        rate = rate.min(ri.rate_hz.max(1.0));
        from = from.min(ri.first_s);
        to = to.max(ri.last_s);
    }
    let grid = Grid::covering(from, to, grid_spacing(to - from, rate));

    // The lag of the estimate behind the reference; compensated for the anemometer only (the
    // truth is at the CG: a lag behind it is the estimator's own error).
    let mut lag_estimate = None;
    let reference_series = reference_series.map(|(k, r)| {
        let found = lag::estimate_lag(&est.wind, &r, &grid, k);
        let shifted = match &found {
            Some(l) if l.applied => r.shifted(l.lag_s),
            _ => r,
        };
        if let Some(l) = &found
            && k == ReferenceKind::Anemometer
        {
            notes.push(l.note.clone());
        }
        lag_estimate = found;
        (k, shifted)
    });

    let reference_info = reference_series.as_ref().map(|(k, r)| ReferenceInfo {
        kind: *k,
        topic: k.topic().to_owned(),
        series: r.info(),
        lag: lag_estimate.clone(),
    });
    let reference_note = match &reference_series {
        Some((ReferenceKind::Truth, _)) => {
            "compared against `/truth/wind` `wind_ned_mps`: the simulator's wind at the CG".to_owned()
        }
        Some((ReferenceKind::Anemometer, _)) => {
            "compared against `/reference/anemometer`: a ground anemometer, its lag compensated as estimated".to_owned()
        }
        None => "the log has no reference (`/truth/wind` or `/reference/anemometer`): \
                 this report shows the estimate alone, without accuracy figures"
            .to_owned(),
    };
    let reference = reference_series.as_ref().map(|(_, r)| r);

    let overlap_s = reference.map_or(0.0, |r| {
        (ei.last_s.min(r.info().last_s) - ei.first_s.max(r.info().first_s)).max(0.0)
    });

    let (sustained, sustained_curve) = accuracy::sustained_all(&est.wind, reference);
    for s in &sustained {
        if let Some(n) = &s.note
            && !s.evaluated
        {
            notes.push(format!("{:.0} s average: {n}", s.window_s));
        }
    }

    let est_grid = est.wind.resample(&grid);
    let std_grid = est.std.resample(&grid);
    let att_grid = est.attitude.resample(&grid);
    let ref_grid = reference.map(|r| r.resample(&grid));

    let instantaneous = ref_grid
        .as_ref()
        .and_then(|rg| instant_accuracy(&grid, &est_grid, rg, &std_grid, &att_grid));

    let (spectra, spectra_curves) =
        frequency::compare(&grid, &est_grid, ref_grid.as_deref(), &att_grid);
    if let Some(n) = &spectra.note {
        notes.push(format!("spectra: {n}"));
    }
    let (turbulence, turbulence_curves) = turbulence::moving_sigma(
        &grid,
        &est.wind,
        &est_grid,
        reference,
        ref_grid.as_deref(),
        &att_grid,
    );
    if let Some(n) = &turbulence.note
        && !turbulence.evaluated
    {
        notes.push(format!("turbulence: {n}"));
    }
    let (filter, filter_curves) = health::summarise(&est.steps);
    let wind_report_check = accuracy::check_wind_reports(&est.wind, &reports, t0_ns);

    let nan_or = |v: Option<[f64; 3]>, k: usize| v.map_or(f64::NAN, |v| v[k]);
    let curves = Curves {
        t_s: grid.times().collect(),
        estimate_ned: std::array::from_fn(|k| est_grid.iter().map(|v| nan_or(*v, k)).collect()),
        reference_ned: ref_grid
            .as_ref()
            .map(|rg| std::array::from_fn(|k| rg.iter().map(|v| nan_or(*v, k)).collect())),
        reference_name: reference_info.as_ref().map(|r| r.kind.name().to_owned()),
        sustained: sustained_curve,
        spectra: spectra_curves,
        turbulence: turbulence_curves,
        filter: filter_curves,
    };

    let summary = Summary {
        schema: SUMMARY_SCHEMA.to_owned(),
        provenance: None,
        file: None,
        reference: reference_info,
        reference_note,
        log: LogInfo {
            start_ns: t0_ns,
            estimate_duration_s: ei.last_s - ei.first_s,
            estimate: ei,
            overlap_s,
        },
        primary_window_s: accuracy::PRIMARY_WINDOW_S,
        sustained,
        instantaneous,
        spectra,
        turbulence,
        filter,
        wind_report_check,
        notes,
        plots: Vec::new(),
    };
    Ok(Analysis { summary, curves })
}

pub(crate) fn read_estimate(estimates: &[WindEstimate], t0_ns: u64) -> EstimateSeries {
    let wind = Series::within(
        estimates
            .iter()
            .map(|e| (seconds(e.t_ns, t0_ns), e.wind_ned_mps)),
        WIND_RANGE,
    );
    let std = Series::within(
        estimates
            .iter()
            .map(|e| (seconds(e.t_ns, t0_ns), e.wind_ned_std_mps)),
        0.0..=limits::WIND_STD_MPS,
    );
    // Attitude within one turn either way (the yaw is unwrapped after this).
    let attitude_range = -std::f64::consts::TAU..=std::f64::consts::TAU;
    let finite: Vec<&WindEstimate> = estimates
        .iter()
        .filter(|e| e.euler_rad.iter().all(|v| attitude_range.contains(v)))
        .collect();
    let mut yaw: Vec<f64> = finite.iter().map(|e| e.euler_rad[2]).collect();
    unwrap_rad(&mut yaw);
    let attitude = Series::new(
        finite
            .iter()
            .zip(&yaw)
            .map(|(e, y)| (seconds(e.t_ns, t0_ns), [e.euler_rad[0], e.euler_rad[1], *y])),
    );
    let steps = estimates
        .iter()
        .map(|e| health::Step {
            t_s: seconds(e.t_ns, t0_ns),
            nis: e.nis,
            dof: e.nis_dof,
            status: e.status,
        })
        .collect();
    EstimateSeries {
        wind,
        std,
        attitude,
        steps,
    }
}

fn instant_accuracy(
    grid: &Grid,
    est: &[Option<[f64; 3]>],
    reference: &[Option<[f64; 3]>],
    std: &[Option<[f64; 3]>],
    attitude: &[Option<[f64; 3]>],
) -> Option<InstantAccuracy> {
    let mut n = 0usize;
    let mut sum = [0.0; 3];
    let mut sum_sq = [0.0; 3];
    let mut body_sq = [0.0; 3];
    let mut body_n = 0usize;
    let mut std_sum = [0.0; 3];
    let mut norm_sq = [0.0; 3];
    let mut norm_n = 0usize;
    for k in 0..grid.n {
        let (Some(Some(e)), Some(Some(r))) = (est.get(k), reference.get(k)) else {
            continue;
        };
        let d = [e[0] - r[0], e[1] - r[1], e[2] - r[2]];
        n += 1;
        for i in 0..3 {
            sum[i] += d[i];
            sum_sq[i] += d[i] * d[i];
        }
        if let Some(Some(att)) = attitude.get(k) {
            let b = frames::rotate(&frames::dcm_ned_to_body(*att), d);
            body_n += 1;
            for i in 0..3 {
                body_sq[i] += b[i] * b[i];
            }
        }
        if let Some(Some(s)) = std.get(k)
            && s.iter().all(|v| *v > 0.0)
        {
            norm_n += 1;
            for i in 0..3 {
                std_sum[i] += s[i];
                norm_sq[i] += (d[i] / s[i]).powi(2);
            }
        }
    }
    if n == 0 {
        return None;
    }
    let mean = |s: [f64; 3], n: usize| s.map(|v| if n > 0 { v / n as f64 } else { f64::NAN });
    let rms = |s: [f64; 3], n: usize| mean(s, n).map(f64::sqrt);
    Some(InstantAccuracy {
        grid_hz: grid.rate_hz(),
        points: n,
        ned_mean_error_mps: mean(sum, n),
        ned_rms_error_mps: rms(sum_sq, n),
        body_rms_error_mps: rms(body_sq, body_n),
        ned_mean_std_mps: mean(std_sum, norm_n),
        ned_rms_normalised_error: rms(norm_sq, norm_n),
    })
}
