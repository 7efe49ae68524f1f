//! The report's and the survey's plots, as PNG files drawn with `plotters` (bitmap backend,
//! `ab_glyph` text). The text font is DejaVu Sans, embedded (`assets/fonts/`, its license
//! beside it) and registered once, so no system font is needed.
//!
//! Every figure is at most 1000×750 pixels. Missing values (NaN) break a line; long lines are
//! reduced to their per-bucket minimum and maximum so that peaks survive.

use std::error::Error;
use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{AsRangedCoord, Ranged, ValueFormatter};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::analysis::{Analysis, Curves};
use crate::error::ReportError;
use crate::files::*;
use crate::health::STATUS_NAMES;
use crate::summary::SustainedWind;
use crate::turbulence::FRAMES;
use crate::vibe::{AXES as IMU_AXES, VibeCurves, VibeSummary};

mod backend;
mod filter;
mod identify;
mod spectra;
mod turbulence;
mod vibe;
mod wind;

use backend::Backend;
use filter::filter;
use identify::responses;
use spectra::spectra;
use turbulence::turbulence;
use vibe::vibe;
use wind::{dial, sustained, wind_time};

const FONT_BYTES: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");
const FONT: &str = "sans-serif";

const ESTIMATE: RGBColor = RGBColor(31, 119, 180);
const REFERENCE: RGBColor = RGBColor(214, 39, 40);
const THIRD: RGBColor = RGBColor(44, 160, 44);
const GUIDE: RGBColor = RGBColor(150, 150, 150);

/// Longest line drawn as is; longer ones are reduced to bucket minima and maxima.
const MAX_POINTS: usize = 4000;

type PlotResult = Result<(), Box<dyn Error>>;
type Area<'a> = DrawingArea<Backend<'a>, Shift>;

/// Registers the embedded font (once).
fn font_ready() -> Result<(), String> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok()
            && plotters::style::register_font(FONT, FontStyle::Bold, FONT_BYTES).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err("the embedded DejaVu Sans font does not load".to_owned())
    }
}

fn draw(path: &Path, f: &dyn Fn(&Path) -> PlotResult) -> Result<(), ReportError> {
    let plot_error = |reason: String| ReportError::Plot {
        file: path.display().to_string(),
        reason,
    };
    font_ready().map_err(plot_error)?;
    f(path).map_err(|e| plot_error(e.to_string()))
}

/// One line of a chart.
struct Line {
    points: Vec<(f64, f64)>,
    style: ShapeStyle,
    label: Option<String>,
}

impl Line {
    fn new(xs: &[f64], ys: &[f64], color: RGBColor, label: Option<&str>) -> Self {
        Self {
            points: xs.iter().copied().zip(ys.iter().copied()).collect(),
            style: color.stroke_width(1),
            label: label.map(str::to_owned),
        }
    }

    /// A reference (truth, anemometer): wide and light, so that an estimate drawn over it
    /// leaves it visible on both sides where the two agree.
    fn reference(xs: &[f64], ys: &[f64], label: Option<&str>) -> Self {
        Self {
            style: REFERENCE.mix(0.5).stroke_width(3),
            ..Line::new(xs, ys, REFERENCE, label)
        }
    }

    fn width(mut self, w: u32) -> Self {
        self.style = self.style.stroke_width(w);
        self
    }
}

/// A reference level the reader judges the curve by (±3 dB, γ² = 0.5): dark and wide, and
/// named in the legend when `label` is given.
fn guide(x: (f64, f64), y: f64, label: Option<&str>) -> Line {
    Line {
        points: vec![(x.0, y), (x.1, y)],
        style: RGBColor(60, 60, 60).stroke_width(2),
        label: label.map(str::to_owned),
    }
}

fn horizontal(x: (f64, f64), y: f64, color: RGBColor) -> Line {
    Line {
        points: vec![(x.0, y), (x.1, y)],
        style: color.mix(0.8).stroke_width(1),
        label: None,
    }
}

fn vertical(x: f64, y: (f64, f64), color: RGBColor, label: Option<String>) -> Line {
    Line {
        points: vec![(x, y.0), (x, y.1)],
        style: color.mix(0.9).stroke_width(1),
        label,
    }
}

/// Splits at non-finite points, then reduces each piece to at most [`MAX_POINTS`].
fn segments(points: &[(f64, f64)]) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut current = Vec::new();
    for &(x, y) in points {
        if x.is_finite() && y.is_finite() {
            current.push((x, y));
        } else if !current.is_empty() {
            out.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out.into_iter().map(|s| decimate(&s, MAX_POINTS)).collect()
}

/// Bucket minima and maxima, in order, so that a long line keeps its envelope.
fn decimate(points: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    if points.len() <= max || max < 4 {
        return points.to_vec();
    }
    let bucket = points.len().div_ceil(max / 2);
    let mut out = Vec::with_capacity(max + 2);
    for chunk in points.chunks(bucket) {
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = i;
            }
            if p.1 > chunk[hi].1 {
                hi = i;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    out
}

/// The finite range of the lines' y values, padded; a fallback when empty or flat.
fn y_range(lines: &[Line], fallback: (f64, f64)) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for l in lines {
        for &(x, y) in &l.points {
            if x.is_finite() && y.is_finite() {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return fallback;
    }
    let span = hi - lo;
    let pad = if span > 1e-9 {
        0.08 * span
    } else {
        0.5f64.max(0.1 * hi.abs())
    };
    // The legend sits in the upper right: room above the data for it.
    let legend = if lines.iter().any(|l| l.label.is_some()) {
        0.35 * span.max(pad)
    } else {
        0.0
    };
    (lo - pad, hi + pad + legend)
}

fn x_range(xs: &[f64]) -> (f64, f64) {
    let lo = xs
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::INFINITY, f64::min);
    let hi = xs
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    if lo.is_finite() && hi > lo {
        (lo, hi)
    } else if lo.is_finite() {
        (lo, lo + 1.0)
    } else {
        (0.0, 1.0)
    }
}

fn draw_lines<'a, X, Y>(
    chart: &mut ChartContext<'a, Backend<'a>, Cartesian2d<X, Y>>,
    lines: Vec<Line>,
) -> PlotResult
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let mut any_label = false;
    for line in lines {
        let style = line.style;
        let mut label = line.label;
        for seg in segments(&line.points) {
            let drawn = chart.draw_series(LineSeries::new(seg, style))?;
            if let Some(l) = label.take() {
                any_label = true;
                drawn.label(l).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], style.stroke_width(2))
                });
            }
        }
    }
    if any_label {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(GUIDE)
            .label_font((FONT, 12))
            .draw()?;
    }
    Ok(())
}

/// The x axis of a panel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scale {
    /// Linear (time).
    Linear,
    /// Logarithmic (frequency); the panels are narrower, three in a row.
    Log,
}

/// A chart panel: `lines` over `x` (on `scale`) and `y`, the axes described by `descs`.
fn panel(
    area: &Area<'_>,
    scale: Scale,
    title: &str,
    descs: (&str, &str),
    x: (f64, f64),
    y: (f64, f64),
    lines: Vec<Line>,
) -> PlotResult {
    match scale {
        Scale::Linear => {
            let text = PanelText {
                caption: 15,
                y_labels: 56,
                x_format: None,
            };
            chart(area, title, text, descs, x.0..x.1, y, lines)
        }
        Scale::Log => {
            let text = PanelText {
                caption: 14,
                y_labels: 50,
                x_format: Some(&|v| format!("{v}")),
            };
            chart(area, title, text, descs, (x.0..x.1).log_scale(), y, lines)
        }
    }
}

/// The sizes and the x-label format of a panel.
struct PanelText<'f> {
    caption: u32,
    y_labels: u32,
    x_format: Option<&'f dyn Fn(&f64) -> String>,
}

/// A panel over the x axis `x` (a linear range, or one made logarithmic).
fn chart<X>(
    area: &Area<'_>,
    title: &str,
    text: PanelText<'_>,
    (x_desc, y_desc): (&str, &str),
    x: X,
    y: (f64, f64),
    lines: Vec<Line>,
) -> PlotResult
where
    X: AsRangedCoord<Value = f64>,
    X::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, text.caption))
        .margin(6)
        .x_label_area_size(if x_desc.is_empty() { 22 } else { 34 })
        .y_label_area_size(text.y_labels)
        .build_cartesian_2d(x, y.0..y.1)?;
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, 11))
        .axis_desc_style((FONT, 12))
        .light_line_style(RGBColor(235, 235, 235));
    if let Some(format) = text.x_format {
        mesh.x_label_formatter(format);
    }
    mesh.draw()?;
    draw_lines(&mut chart, lines)
}

fn titled<'b>(root: &Area<'b>, title: &str) -> Result<Area<'b>, Box<dyn Error>> {
    root.fill(&WHITE)?;
    Ok(root.titled(title, (FONT, 20))?)
}

/// Draws every plot of the report into `out_dir` in `format`; returns the file names.
///
/// # Errors
/// [`ReportError::Plot`] naming the plot that could not be drawn or written.
pub fn draw_report(
    analysis: &Analysis,
    out_dir: &Path,
    format: PlotFormat,
) -> Result<Vec<String>, ReportError> {
    let c = &analysis.curves;
    let mut written = Vec::new();
    let mut plot = |png_name: &str, f: &dyn Fn(&Path) -> PlotResult| {
        let name = format.name(png_name);
        draw(&out_dir.join(&name), f)?;
        written.push(name);
        Ok::<_, ReportError>(())
    };
    plot(WIND_TIME_PNG, &|p| wind_time(p, c))?;
    for (frame, file) in [("ned", SPECTRA_NED_PNG), ("body", SPECTRA_BODY_PNG)] {
        if let Some(fs) = c.spectra.iter().find(|s| s.frame == frame) {
            plot(file, &|p| spectra(p, fs, c.reference_name.as_deref()))?;
        }
    }
    if let Some(s) = &c.sustained {
        plot(SUSTAINED_PNG, &|p| {
            sustained(p, s, c.reference_name.as_deref())
        })?;
    }
    if let Some(t) = &c.turbulence {
        plot(TURBULENCE_PNG, &|p| {
            turbulence(p, t, c.reference_name.as_deref())
        })?;
    }
    if !c.filter.t_s.is_empty() {
        plot(FILTER_PNG, &|p| filter(p, c))?;
    }
    let primary = analysis.summary.primary();
    if let Some(est) = primary.and_then(|p| p.estimate_final) {
        let reference = primary
            .and_then(|p| p.reference_final)
            .zip(c.reference_name.as_deref());
        let window = analysis.summary.primary_window_s;
        plot(DIAL_PNG, &|p| dial(p, est, reference, window))?;
    }
    Ok(written)
}

/// Draws the survey's spectra with the peaks marked.
///
/// # Errors
/// [`ReportError::Plot`] naming the plot (PNG or SVG, by `path`'s extension).
pub fn draw_vibe(
    summary: &VibeSummary,
    curves: &VibeCurves,
    path: &Path,
) -> Result<(), ReportError> {
    draw(path, &|p| vibe(p, summary, curves))
}

/// Draws the identification's responses, flight against identified model (the paper's
/// Figs. 8–10), one figure per body-wind component that has fitted responses, into `out_dir`
/// in `format`; returns the file names.
///
/// # Errors
/// [`ReportError::Plot`] naming the plot that could not be drawn or written.
pub fn draw_identification(
    id: &crate::identify::Identification,
    out_dir: &Path,
    format: PlotFormat,
) -> Result<Vec<String>, ReportError> {
    let mut written = Vec::new();
    for (input, png_name) in crate::identify::INPUTS.iter().zip(GUST_RESPONSES_PNG) {
        let rs: Vec<_> = id.responses.iter().filter(|r| r.input == *input).collect();
        if rs.is_empty() {
            continue;
        }
        let name = format.name(png_name);
        draw(&out_dir.join(&name), &|p| responses(p, input, &rs))?;
        written.push(name);
    }
    Ok(written)
}
