//! The numbers of a report: what `summary.json` carries (every field below, serialised as is)
//! and what the demo prints ([`Summary::headline`]).
//!
//! Units are in the field names. Times are seconds on the report's time axis, which starts at
//! the earliest `t_ns` of the estimate and the reference (`log.start_ns`). Errors are
//! *estimate − reference*; direction errors are wrapped to [−180°, 180°).

use heliwind_shared::topics;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::series::SeriesInfo;
use crate::spectral::{BandLimit, Bandwidth};

/// Schema tag of `summary.json`.
pub const SUMMARY_SCHEMA: &str = "heliwind.report.v1";

/// Where the JSON Schema of `summary.json` is published, from the project root.
pub const SUMMARY_SCHEMA_FILE: &str = "docs/schemas/heliwind.report.v1.json";

/// The JSON Schema (draft 2020-12) of `summary.json`, generated from [`Summary`]: what
/// [`SUMMARY_SCHEMA_FILE`] holds.
pub fn summary_schema() -> serde_json::Value {
    let mut schema =
        serde_json::to_value(schemars::schema_for!(Summary)).unwrap_or(serde_json::Value::Null);
    if let Some(object) = schema.as_object_mut() {
        object.insert("title".into(), SUMMARY_SCHEMA.into());
    }
    schema
}

/// The paper's sustained-wind result (60 s moving average, closed-loop hover test): RMS errors.
pub const PAPER_RMS_KT_DEG: (f64, f64) = (0.3, 4.2);
/// The paper's sustained-wind result: maximum errors.
pub const PAPER_MAX_KT_DEG: (f64, f64) = (0.6, 8.3);
/// The paper's tracking bandwidths (Fig. 5): horizontal and vertical, rad/s.
pub const PAPER_BANDWIDTH_RADPS: (f64, f64) = (2.0, 10.0);

/// Which reference a report compares against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceKind {
    /// `/truth/wind` `wind_ned_mps`: the simulator's wind at the CG.
    Truth,
    /// `/reference/anemometer`: a ground anemometer, possibly upwind of the vehicle.
    Anemometer,
}

impl ReferenceKind {
    /// The topic it is read from.
    pub fn topic(self) -> &'static str {
        match self {
            Self::Truth => topics::TRUTH_WIND.name(),
            Self::Anemometer => topics::REFERENCE_ANEMOMETER.name(),
        }
    }

    /// A short name for text.
    pub fn name(self) -> &'static str {
        match self {
            Self::Truth => "truth",
            Self::Anemometer => "anemometer",
        }
    }
}

/// Error statistics of one quantity over the evaluated points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ErrorStats {
    /// Mean (signed) error.
    pub mean: f64,
    /// Root mean square error.
    pub rms: f64,
    /// Largest absolute error.
    pub max_abs: f64,
    /// 95th percentile of the absolute error.
    pub p95_abs: f64,
    /// Points evaluated.
    pub points: usize,
}

impl ErrorStats {
    /// The statistics of `errors`; `None` when empty.
    pub fn of(errors: &[f64]) -> Option<Self> {
        if errors.is_empty() {
            return None;
        }
        let n = errors.len() as f64;
        let mean = errors.iter().sum::<f64>() / n;
        let rms = (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
        let mut abs: Vec<f64> = errors.iter().map(|e| e.abs()).collect();
        abs.sort_by(f64::total_cmp);
        let max_abs = abs.last().copied().unwrap_or(0.0);
        // Nearest-rank percentile.
        let rank = ((0.95 * n).ceil() as usize).clamp(1, abs.len());
        Some(Self {
            mean,
            rms,
            max_abs,
            p95_abs: abs[rank - 1],
            points: errors.len(),
        })
    }
}

/// A sustained (moving-average) wind at one instant, meteorological form.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SustainedWind {
    /// The instant (end of the trailing window), s.
    pub t_s: f64,
    /// W0 north (where the air moves to), m/s.
    pub north_mps: f64,
    /// W0 east (where the air moves to), m/s.
    pub east_mps: f64,
    /// Speed |W0|, m/s.
    pub speed_mps: f64,
    /// Speed |W0|, kt.
    pub speed_kt: f64,
    /// Direction the wind comes from, degrees, [0, 360).
    pub direction_from_deg: f64,
    /// Covered share of the window, 0..1.
    pub fill: f64,
}

/// Sustained-wind accuracy for one averaging window (the paper's Fig. 15 for 60 s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SustainedAccuracy {
    /// Length of the trailing moving-average window, s.
    pub window_s: f64,
    /// Whether any point could be evaluated.
    pub evaluated: bool,
    /// Why not, or what limited the evaluation.
    pub note: Option<String>,
    /// Start of the evaluated part (the end of the first full window), s.
    pub from_s: f64,
    /// End of the evaluated part, s.
    pub to_s: f64,
    /// Rate of the evaluation grid, Hz.
    pub grid_hz: f64,
    /// Grid points evaluated.
    pub points: usize,
    /// Grid points skipped because a window was less than half covered.
    pub points_skipped_fill: usize,
    /// Points left out of the direction statistics because the reference speed was below
    /// `min_speed_for_direction_kt`.
    pub direction_points_skipped_calm: usize,
    /// Below this reference speed the direction is not compared, kt.
    pub min_speed_for_direction_kt: f64,
    /// Speed error |W0_est| − |W0_ref|, kt.
    pub speed_error_kt: Option<ErrorStats>,
    /// Direction error (from-direction, wrapped), degrees.
    pub direction_error_deg: Option<ErrorStats>,
    /// Magnitude of the horizontal vector error |W0_est − W0_ref|, kt (mean is the mean magnitude).
    pub vector_error_kt: Option<ErrorStats>,
    /// The estimate's sustained wind at the last evaluated point.
    pub estimate_final: Option<SustainedWind>,
    /// The reference's sustained wind at the last evaluated point.
    pub reference_final: Option<SustainedWind>,
}

/// The estimated lag of the estimate behind the reference (cross-correlation of the along-wind
/// component): `estimate(t) ≈ reference(t − lag_s)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct LagEstimate {
    /// The lag, s (positive: the estimate lags, as behind an upwind anemometer).
    pub lag_s: f64,
    /// Normalised cross-correlation at the lag.
    pub correlation: f64,
    /// Lags searched: ±search_s, s.
    pub search_s: f64,
    /// Whether the comparison was made at this lag (the anemometer reference, when the
    /// correlation is clear).
    pub applied: bool,
    /// Why it was or was not applied.
    pub note: String,
}

/// The reference a report compares against.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ReferenceInfo {
    /// Truth or anemometer.
    pub kind: ReferenceKind,
    /// Its topic.
    pub topic: String,
    /// Its sampling.
    pub series: SeriesInfo,
    /// The lag of the estimate behind it.
    pub lag: Option<LagEstimate>,
}

/// The estimate's topic and time span.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct LogInfo {
    /// `t_ns` of the report's time zero, ns.
    pub start_ns: u64,
    /// Span of the estimate, s.
    pub estimate_duration_s: f64,
    /// Sampling of `/estimate/wind` `wind_ned_mps`.
    pub estimate: SeriesInfo,
    /// Time span where estimate and reference overlap, s (0 without a reference).
    pub overlap_s: f64,
}

/// Instantaneous (unaveraged) errors on the analysis grid, per axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct InstantAccuracy {
    /// Rate of the analysis grid, Hz.
    pub grid_hz: f64,
    /// Grid points compared.
    pub points: usize,
    /// Mean error N E D, m/s.
    pub ned_mean_error_mps: [f64; 3],
    /// RMS error N E D, m/s.
    pub ned_rms_error_mps: [f64; 3],
    /// RMS error in body axes x y z (both rotated with the estimate's attitude), m/s.
    pub body_rms_error_mps: [f64; 3],
    /// Mean 1σ the filter reported, N E D, m/s.
    pub ned_mean_std_mps: [f64; 3],
    /// RMS of the error divided by the reported 1σ, N E D (≈ 1 for a consistent filter).
    pub ned_rms_normalised_error: [f64; 3],
}

/// One value of a frequency response.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ResponsePoint {
    /// Frequency, rad/s.
    pub radps: f64,
    /// Magnitude ratio 10·log10(Pyy/Pxx), dB.
    pub ratio_db: f64,
    /// Coherence.
    pub coherence: f64,
    /// Phase of H1 = Pxy/Pxx, degrees.
    pub phase_deg: f64,
}

/// The frequency-domain comparison of one axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct AxisSpectrum {
    /// `ned` or `body`.
    pub frame: String,
    /// `north`, `east`, `down` or `x`, `y`, `z`.
    pub axis: String,
    /// Standard deviation of the estimate on the analysis grid, m/s.
    pub estimate_std_mps: f64,
    /// Standard deviation of the reference on the analysis grid, m/s.
    pub reference_std_mps: Option<f64>,
    /// Tracking bandwidth, rad/s (coherence ≥ 0.5 and ratio within ±3 dB).
    pub bandwidth_radps: Option<f64>,
    /// What ended the tracked band.
    pub limited_by: Option<BandLimit>,
    /// The response at 0.5, 1, 2, 5, 10, 20 rad/s (those below the Nyquist frequency).
    pub response: Vec<ResponsePoint>,
}

impl AxisSpectrum {
    pub(crate) fn set_bandwidth(&mut self, b: Bandwidth) {
        self.bandwidth_radps = b.radps;
        self.limited_by = Some(b.limited_by);
    }
}

/// The frequency-domain comparison (the paper's Figs. 5, 6, 13, 14).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SpectraSummary {
    /// Whether spectra could be computed.
    pub evaluated: bool,
    /// Why not, or what limited them.
    pub note: Option<String>,
    /// Rate of the common grid both signals were resampled to, Hz.
    pub rate_hz: f64,
    /// Welch segment length, samples.
    pub nperseg: usize,
    /// Segments averaged.
    pub segments: usize,
    /// Bin spacing, rad/s.
    pub resolution_radps: f64,
    /// Nyquist frequency of the grid, rad/s.
    pub nyquist_radps: f64,
    /// The bandwidth criterion, in words.
    pub criterion: String,
    /// NED axes, then body axes.
    pub axes: Vec<AxisSpectrum>,
}

/// Moving σ of the turbulence on one axis (the paper's Fig. 16).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TurbulenceAxis {
    /// `body`, `ned` or `wind` (along W0, across it, vertical).
    pub frame: String,
    /// Axis name.
    pub axis: String,
    /// Mean of the estimate's moving σ over the evaluated part, m/s.
    pub estimate_mean_sigma_mps: f64,
    /// Mean of the reference's moving σ over the same points, m/s.
    pub reference_mean_sigma_mps: Option<f64>,
    /// Ratio of those means (estimate / reference).
    pub sigma_ratio: Option<f64>,
    /// RMS of the σ difference (estimate − reference), m/s.
    pub rms_difference_mps: Option<f64>,
    /// The estimate's moving σ at the last evaluated point, m/s.
    pub estimate_final_sigma_mps: f64,
    /// The reference's moving σ at the last evaluated point, m/s.
    pub reference_final_sigma_mps: Option<f64>,
}

/// Turbulence statistics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TurbulenceSummary {
    /// Whether they could be computed.
    pub evaluated: bool,
    /// Why not, or what limited them.
    pub note: Option<String>,
    /// Window of the moving σ (and of the W0 it is taken around), s.
    pub window_s: f64,
    /// Start of the evaluated part, s.
    pub from_s: f64,
    /// Points evaluated.
    pub points: usize,
    /// Per frame and axis.
    pub axes: Vec<TurbulenceAxis>,
    /// MIL-F-8785C class of the estimate's final vertical σ: 0 none, 1 light, 2 moderate, 3 severe.
    pub estimate_intensity: Option<u32>,
    /// The same class for the reference.
    pub reference_intensity: Option<u32>,
}

/// Share of filter steps with each status bit set.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct StatusShares {
    /// Bit 1: converged.
    pub converged: f64,
    /// Bit 2: Pitot fused.
    pub pitot_fused: f64,
    /// Bit 4: INS fused.
    pub ins_fused: f64,
    /// Bit 8: an input rejected.
    pub input_rejected: f64,
    /// Bit 16: (re)initialised.
    pub reinitialised: f64,
    /// Bit 32: control stale.
    pub control_stale: f64,
}

/// The filter's own health from `/estimate/wind`: NIS and status bits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FilterSummary {
    /// Filter steps in the log.
    pub steps: usize,
    /// Steps whose update fused at least one row (nis_dof > 0).
    pub updates: usize,
    /// Mean NIS over those steps.
    pub nis_mean: f64,
    /// Mean nis_dof over those steps.
    pub nis_dof_mean: f64,
    /// Σ NIS / Σ dof (≈ 1 for a consistent filter).
    pub nis_per_dof: f64,
    /// Share of updates whose NIS exceeds the χ²(dof) 95 % quantile (≈ 0.05 when consistent;
    /// Wilson–Hilferty quantiles).
    pub share_above_chi2_95: f64,
    /// Share of steps with each status bit.
    pub status: StatusShares,
    /// Steps with the (re)initialised bit.
    pub reinitialisations: usize,
    /// Steps with the input-rejected bit.
    pub rejections: usize,
    /// First step with the converged bit, s.
    pub first_converged_s: Option<f64>,
    /// Share of steps after the first converged one that are converged.
    pub converged_share_after_first: Option<f64>,
}

/// wind-stats' published `/wind/report` against the report's own moving average of the estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct WindReportCheck {
    /// Window of the compared reports, s.
    pub window_s: f64,
    /// Reports compared (those with fill ≥ 0.99).
    pub compared: usize,
    /// Largest speed difference, kt.
    pub max_speed_difference_kt: f64,
    /// Largest direction difference, degrees.
    pub max_direction_difference_deg: f64,
}

/// Everything a report found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Summary {
    /// [`SUMMARY_SCHEMA`].
    pub schema: String,
    /// The log (set by `run_report`).
    pub file: Option<String>,
    /// The reference compared against; `null` when the log has none.
    pub reference: Option<ReferenceInfo>,
    /// The reference in words (also when there is none).
    pub reference_note: String,
    /// The estimate's topic and span.
    pub log: LogInfo,
    /// The primary averaging window (the paper's one minute), s.
    pub primary_window_s: f64,
    /// Sustained-wind accuracy per window (10 s, 60 s, 120 s).
    pub sustained: Vec<SustainedAccuracy>,
    /// Instantaneous errors.
    pub instantaneous: Option<InstantAccuracy>,
    /// Frequency domain.
    pub spectra: SpectraSummary,
    /// Turbulence σ.
    pub turbulence: TurbulenceSummary,
    /// NIS and status bits.
    pub filter: FilterSummary,
    /// wind-stats' output against this report's averaging, when the log holds `/wind/report`.
    pub wind_report_check: Option<WindReportCheck>,
    /// Things a reader should know (short log, gaps, skipped samples, …).
    pub notes: Vec<String>,
    /// Plot files written (set by `run_report`).
    pub plots: Vec<String>,
    /// Where the log came from: its provenance metadata (set by `run_report`; `null` for a log
    /// without it).
    #[serde(default)]
    pub provenance: Option<Provenance>,
}

/// A log's provenance, from the MCAP metadata records heliwind writes into every log.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct Provenance {
    /// heliwind's version.
    pub version: Option<String>,
    /// The git commit it was built from (`-modified` when the tree had changes).
    pub git: Option<String>,
    /// The command line that made the log.
    pub command: Option<Vec<String>>,
    /// The capture it replayed.
    pub capture: Option<String>,
    /// The vehicle file (or the built-in one).
    pub vehicle: Option<String>,
    /// The pipeline configuration file, if one was given.
    pub config: Option<String>,
}

impl Provenance {
    /// From a log's metadata records (name, entries whose values are JSON documents); `None`
    /// when it has none of heliwind's.
    pub fn from_metadata(
        records: &[heliwind_shared::capture::MetadataRecord],
    ) -> Option<Provenance> {
        let entry = |record: &str, key: &str| -> Option<serde_json::Value> {
            let (_, entries) = records.iter().find(|(name, _)| name == record)?;
            serde_json::from_str(entries.get(key)?).ok()
        };
        let text = |record: &str, key: &str| {
            entry(record, key).and_then(|v| v.as_str().map(str::to_owned))
        };
        let p = Provenance {
            version: text("heliwind.version", "version"),
            git: text("heliwind.version", "git"),
            command: entry("heliwind.command", "argv").and_then(|v| serde_json::from_value(v).ok()),
            capture: text("heliwind.capture", "path"),
            vehicle: text("heliwind.vehicle", "path"),
            config: text("heliwind.config", "path"),
        };
        (p != Provenance::default()).then_some(p)
    }

    /// One line for a terminal.
    pub fn line(&self) -> String {
        format!(
            "made by heliwind {} (git {}): {}",
            self.version.as_deref().unwrap_or("?"),
            self.git.as_deref().unwrap_or("?"),
            self.command
                .as_ref()
                .map_or_else(|| "?".to_owned(), |c| c.join(" "))
        )
    }
}

impl Summary {
    /// The accuracy of the primary (60 s) window.
    pub fn primary(&self) -> Option<&SustainedAccuracy> {
        self.sustained
            .iter()
            .find(|s| (s.window_s - self.primary_window_s).abs() < 1e-9)
    }

    /// The bandwidth of a frame/axis, rad/s.
    pub fn bandwidth_radps(&self, frame: &str, axis: &str) -> Option<f64> {
        self.spectra
            .axes
            .iter()
            .find(|a| a.frame == frame && a.axis == axis)
            .and_then(|a| a.bandwidth_radps)
    }

    /// Two to four lines for a terminal: the final sustained wind, its accuracy against the
    /// reference (with the paper's numbers), the bandwidths, the filter's health.
    pub fn headline(&self) -> Vec<String> {
        let mut lines = Vec::new();
        if let Some(p) = &self.provenance {
            lines.push(p.line());
        }
        // The paper's window when the log is long enough, else the longest one that was.
        let primary = self.primary();
        let shown = primary.filter(|p| p.evaluated).or_else(|| {
            self.sustained
                .iter()
                .filter(|s| s.evaluated)
                .max_by(|a, b| a.window_s.total_cmp(&b.window_s))
        });
        if let Some(p) = primary.filter(|p| !p.evaluated) {
            lines.push(format!(
                "sustained wind ({:.0} s average): {}",
                p.window_s,
                p.note.as_deref().unwrap_or("not evaluated")
            ));
        }
        let Some(p) = shown else {
            if self.reference.is_none() {
                lines.push(format!("accuracy: {}", self.reference_note));
            }
            return self.finish_headline(lines);
        };
        let w = p.window_s;
        if let Some(e) = p.estimate_final {
            let mut line = format!(
                "sustained wind ({w:.0} s average): {:.1} kt from {:03.0}°",
                e.speed_kt, e.direction_from_deg
            );
            if let (Some(r), Some(info)) = (p.reference_final, &self.reference) {
                line.push_str(&format!(
                    " ({} {:.1} kt from {:03.0}°)",
                    info.kind.name(),
                    r.speed_kt,
                    r.direction_from_deg
                ));
            }
            lines.push(line);
        }
        let paper = if (w - self.primary_window_s).abs() < 1e-9 {
            format!(
                " (paper: {:.1} kt / {:.1}°, max {:.1} kt / {:.1}°)",
                PAPER_RMS_KT_DEG.0, PAPER_RMS_KT_DEG.1, PAPER_MAX_KT_DEG.0, PAPER_MAX_KT_DEG.1
            )
        } else {
            String::new()
        };
        match &self.reference {
            None => lines.push(format!("accuracy: {}", self.reference_note)),
            Some(info) => match (p.speed_error_kt, p.direction_error_deg) {
                (Some(s), Some(d)) => lines.push(format!(
                    "error vs {} ({w:.0} s): speed RMS {:.2} kt, max {:.2} kt; direction RMS {:.1}°, max {:.1}°{paper}",
                    info.kind.name(),
                    s.rms,
                    s.max_abs,
                    d.rms,
                    d.max_abs,
                )),
                (Some(s), None) => lines.push(format!(
                    "error vs {} ({w:.0} s): speed RMS {:.2} kt, max {:.2} kt; direction not compared (calm)",
                    info.kind.name(),
                    s.rms,
                    s.max_abs
                )),
                _ => {}
            },
        }
        self.finish_headline(lines)
    }

    fn finish_headline(&self, mut lines: Vec<String>) -> Vec<String> {
        if self.reference.is_some() && self.spectra.evaluated {
            let bw = |axis: &str| {
                let a = self
                    .spectra
                    .axes
                    .iter()
                    .find(|a| a.frame == "ned" && a.axis == axis);
                match a.map(|a| (a.bandwidth_radps, a.limited_by)) {
                    Some((Some(b), Some(BandLimit::Nyquist))) => format!("≥{b:.1}"),
                    Some((Some(b), _)) => format!("{b:.1}"),
                    _ => "–".to_owned(),
                }
            };
            lines.push(format!(
                "tracking bandwidth (coherence ≥ 0.5, ±3 dB): N {} E {} D {} rad/s (paper: horizontal {:.0}, vertical {:.0})",
                bw("north"),
                bw("east"),
                bw("down"),
                PAPER_BANDWIDTH_RADPS.0,
                PAPER_BANDWIDTH_RADPS.1
            ));
        }
        let f = &self.filter;
        if f.steps > 0 {
            let mut line = format!(
                "filter: {} steps, NIS/dof {:.2}, {:.0} % converged, {} re-initialisations",
                f.steps,
                f.nis_per_dof,
                100.0 * f.status.converged,
                f.reinitialisations
            );
            let ratio = self
                .instantaneous
                .as_ref()
                .map(|i| i.ned_rms_normalised_error);
            if let Some(r) = ratio {
                line.push_str(&format!(
                    "; wind error/σ N {:.2} E {:.2} D {:.2}",
                    r[0], r[1], r[2]
                ));
            }
            let warnings = consistency_warnings(f.nis_per_dof, ratio);
            if !warnings.is_empty() {
                line.push_str(&format!(" — WARNING: {}", warnings.join("; ")));
            }
            lines.push(line);
        }
        lines.truncate(4);
        lines
    }
}

/// A consistent filter's mean NIS/dof lies in this range (method.md §6).
pub const NIS_PER_DOF_RANGE: (f64, f64) = (0.5, 2.0);
/// A consistent filter's stated wind σ matches the actual error within this factor: the RMS of
/// error/σ lies in [1/F, F].
pub const ERROR_SIGMA_FACTOR: f64 = 2.0;

/// The consistency problems of a flight: a mean NIS/dof outside [`NIS_PER_DOF_RANGE`], a wind
/// error/σ (RMS, per NED axis) outside the [`ERROR_SIGMA_FACTOR`] band. Empty when consistent
/// (a NaN, e.g. no update or no reference, is not judged).
pub fn consistency_warnings(nis_per_dof: f64, error_per_sigma: Option<[f64; 3]>) -> Vec<String> {
    let mut out = Vec::new();
    let (lo, hi) = NIS_PER_DOF_RANGE;
    if nis_per_dof.is_finite() && !(lo..=hi).contains(&nis_per_dof) {
        out.push(format!(
            "NIS/dof {nis_per_dof:.2} outside [{lo}, {hi}]: the stated uncertainty is not honest"
        ));
    }
    if let Some(r) = error_per_sigma {
        let f = ERROR_SIGMA_FACTOR;
        let bad: Vec<String> = ["N", "E", "D"]
            .iter()
            .zip(r)
            .filter(|(_, v)| v.is_finite() && !(1.0 / f..=f).contains(v))
            .map(|(axis, v)| format!("{axis} {v:.2}"))
            .collect();
        if !bad.is_empty() {
            out.push(format!(
                "wind error/σ {} outside [{}, {f}]: the stated wind σ does not match the error",
                bad.join(", "),
                1.0 / f
            ));
        }
    }
    out
}

#[cfg(test)]
mod consistency_tests {
    use super::*;

    #[test]
    fn a_consistent_filter_gets_no_warning() {
        assert!(consistency_warnings(1.0, Some([1.0, 0.6, 1.9])).is_empty());
        assert!(consistency_warnings(f64::NAN, None).is_empty());
    }

    #[test]
    fn an_overconfident_or_pessimistic_filter_is_warned_about() {
        let w = consistency_warnings(0.07, Some([0.4, 1.0, 2.5]));
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(w[0].contains("NIS/dof 0.07"), "{w:?}");
        assert!(w[1].contains("N 0.40") && w[1].contains("D 2.50") && !w[1].contains("E "));
        assert_eq!(consistency_warnings(2.1, None).len(), 1);
    }
}
