//! heliwind-report: judges a heliwind log (`heliwind report`) and surveys a capture's vibration
//! (`heliwind vibe`).
//!
//! # The report (issue 8)
//!
//! [`run_report`] reads a log, compares `/estimate/wind` against a reference (`/truth/wind`
//! `wind_ned_mps`, or `/reference/anemometer` with its upwind lag compensated) and writes, into
//! the output directory:
//! - `summary.json`: every number ([`Summary`]; its `reference` is `null` without a reference),
//! - `report.md`: the same in words and tables, with the plots embedded,
//! - `spectra.json`: the spectra behind the frequency plots,
//! - the plots: `wind_time.png` (Figs. 3–4), `spectra_ned.png` and `spectra_body.png` (Figs. 5,
//!   6, 13, 14), `sustained.png` (Fig. 15), `turbulence.png` (Fig. 16), `filter.png` (NIS and
//!   status bits) and `dial.png` (the ground-station display of the final sustained wind);
//!   `sustained.png`, `dial.png` and `turbulence.png` need a log longer than their window, and
//!   the report says so when it is not.
//!
//! What is computed, and where:
//! - [`accuracy`]: the paper's headline — the 60 s trailing moving average (by time) of the
//!   estimate against the same average of the reference, RMS and maximum error of speed (kt) and
//!   direction (deg) after the first full window; also for 10 s and 120 s;
//! - [`frequency`] on [`spectral`]: Welch PSDs, magnitude ratio, coherence and the tracking
//!   bandwidth per axis in NED and body axes, in rad/s like the paper;
//! - [`turbulence`]: the moving σ (60 s) of δW in body, NED and wind axes;
//! - [`health`]: NIS and status bits; [`lag`]: the reference's lag.
//!
//! [`analyse`] does all of it on a [`Capture`] in memory, without files.
//!
//! # The vibration survey (issue 5)
//!
//! [`run_vibe`] computes the Welch PSD of each raw IMU axis, finds the vibration lines, plots
//! them and writes a notch-filter configuration for the lines it recommends
//! ([`vibe`] explains how).
//!
//! # Conventions
//!
//! Wind `W` is the velocity of the air (where it moves to), NED; the direction is where it comes
//! *from*, `atan2(−W_E0, −W_N0)` in [0, 360); 1 kt = 1852/3600 m/s; body axes by the 3-2-1 DCM
//! of the paper's Eq. 7 with the estimate's attitude.

pub mod accuracy;
pub mod analysis;
pub mod compare;
pub mod error;
pub mod files;
pub use heliwind_shared::frames;
pub mod frequency;
pub mod health;
pub mod identify;
pub mod lag;
pub mod markdown;
pub mod plot;
pub mod series;
pub mod spectral;
pub mod summary;
pub mod turbulence;
pub mod vibe;

use std::path::{Path, PathBuf};

pub use analysis::{Analysis, Curves, ReferenceChoice, analyse, analyse_with_curves};
pub use error::{AnalysisError, ReportError};
pub use files::PlotFormat;
pub use heliwind_shared::capture::Capture;
pub use summary::{ReferenceKind, Summary};
pub use vibe::{VibeSummary, run_vibe, survey};

/// What [`run_report`] produced.
#[derive(Debug, Clone)]
pub struct ReportSummary {
    /// Every number (also in `summary.json`).
    pub summary: Summary,
    /// The output directory.
    pub out_dir: PathBuf,
    /// Every file written.
    pub files: Vec<PathBuf>,
}

impl ReportSummary {
    /// Two to four lines for a terminal ([`Summary::headline`]).
    pub fn headline(&self) -> Vec<String> {
        self.summary.headline()
    }
}

pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    std::fs::write(path, bytes).map_err(|source| ReportError::Write {
        file: path.display().to_string(),
        source,
    })
}

pub(crate) fn create_dir(dir: &Path) -> Result<(), ReportError> {
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Write {
        file: dir.display().to_string(),
        source,
    })
}

pub(crate) fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), ReportError> {
    let mut text = serde_json::to_string_pretty(value).map_err(|source| ReportError::Json {
        file: path.display().to_string(),
        source,
    })?;
    text.push('\n');
    write_file(path, text.as_bytes())
}

/// Reads the log `other`, analyses it against the kind of reference `report` was judged
/// against (an error when `other` lacks it; the best available when `report` had none, and
/// the comparison's `references` say which) and puts it beside
/// `report`: the comparison goes into `report.md` as a section and into `comparison.json`,
/// beside `report`'s files.
///
/// # Errors
/// As [`run_report`] for `other`.
pub fn compare_with(
    report: &ReportSummary,
    other: &Path,
) -> Result<compare::Comparison, ReportError> {
    let reference = match report.summary.reference.as_ref().map(|r| r.kind) {
        Some(summary::ReferenceKind::Truth) => ReferenceChoice::Truth,
        Some(summary::ReferenceKind::Anemometer) => ReferenceChoice::Anemometer,
        None => ReferenceChoice::Auto,
    };
    let (inputs, _) = analysis::LogInputs::read(other)?;
    let analysis =
        analysis::analyse_inputs(inputs, reference).map_err(|source| ReportError::Analysis {
            file: other.display().to_string(),
            source,
        })?;
    let name = report.summary.file.clone().unwrap_or_default();
    let comparison = compare::Comparison::of(
        [&name, &other.display().to_string()],
        &report.summary,
        &analysis.summary,
    );
    write_json(&report.out_dir.join(files::COMPARISON_JSON), &comparison)?;
    let md_path = report.out_dir.join(files::REPORT_MD);
    let mut md = markdown::render(&report.summary);
    md.push_str(&comparison.markdown());
    write_file(&md_path, md.as_bytes())?;
    Ok(comparison)
}

/// Reads `log`, analyses it against `reference` and writes `summary.json`, `report.md`,
/// `spectra.json` and the plots, in `format`, into `out_dir` (created if needed).
///
/// # Errors
/// [`ReportError::Capture`] for an unreadable log, [`ReportError::Analysis`] for a log without
/// an estimate (or without the reference asked for), [`ReportError::Write`] /
/// [`ReportError::Plot`] when an output cannot be written. Every error names the file.
pub fn run_report(
    log: &Path,
    out_dir: &Path,
    reference: ReferenceChoice,
    format: files::PlotFormat,
) -> Result<ReportSummary, ReportError> {
    let (inputs, metadata) = analysis::LogInputs::read(log)?;
    let mut analysis =
        analysis::analyse_inputs(inputs, reference).map_err(|source| ReportError::Analysis {
            file: log.display().to_string(),
            source,
        })?;
    create_dir(out_dir)?;
    analysis.summary.file = Some(log.display().to_string());
    analysis.summary.provenance = summary::Provenance::from_metadata(&metadata);
    let plots = plot::draw_report(&analysis, out_dir, format)?;
    analysis.summary.plots = plots.clone();
    let mut files: Vec<PathBuf> = plots.iter().map(|p| out_dir.join(p)).collect();

    let summary_path = out_dir.join(files::SUMMARY_JSON);
    write_json(&summary_path, &analysis.summary)?;
    files.push(summary_path);
    let spectra_path = out_dir.join(files::SPECTRA_JSON);
    write_json(&spectra_path, &analysis.curves.spectra)?;
    files.push(spectra_path);
    let md_path = out_dir.join(files::REPORT_MD);
    write_file(&md_path, markdown::render(&analysis.summary).as_bytes())?;
    files.push(md_path);
    tracing::info!(log = %log.display(), out = %out_dir.display(), "report written");
    Ok(ReportSummary {
        summary: analysis.summary,
        out_dir: out_dir.to_owned(),
        files,
    })
}
