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
use plotters::coord::ranged1d::Ranged;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::analysis::{Analysis, Curves};
use crate::error::ReportError;
use crate::health::STATUS_NAMES;
use crate::summary::SustainedWind;
use crate::turbulence::FRAMES;
use crate::vibe::{AXES as IMU_AXES, VibeCurves, VibeSummary};

/// Wind components against time (Figs. 3–4).
pub const WIND_TIME_PNG: &str = "wind_time.png";
/// Spectra, ratio and coherence in NED axes (Figs. 5, 13).
pub const SPECTRA_NED_PNG: &str = "spectra_ned.png";
/// Spectra, ratio and coherence in body axes (Figs. 6, 14).
pub const SPECTRA_BODY_PNG: &str = "spectra_body.png";
/// Sustained speed and direction (Fig. 15).
pub const SUSTAINED_PNG: &str = "sustained.png";
/// Moving σ of the turbulence (Fig. 16).
pub const TURBULENCE_PNG: &str = "turbulence.png";
/// NIS and status bits.
pub const FILTER_PNG: &str = "filter.png";
/// The ground-station dial of the final sustained wind.
pub const DIAL_PNG: &str = "dial.png";
/// The vibration survey's spectra.
pub const VIBE_PNG: &str = "vibe_spectra.png";

const FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
const FONT: &str = "sans-serif";

const ESTIMATE: RGBColor = RGBColor(31, 119, 180);
const REFERENCE: RGBColor = RGBColor(214, 39, 40);
const THIRD: RGBColor = RGBColor(44, 160, 44);
const GUIDE: RGBColor = RGBColor(150, 150, 150);

/// Longest line drawn as is; longer ones are reduced to bucket minima and maxima.
const MAX_POINTS: usize = 4000;

type PlotResult = Result<(), Box<dyn Error>>;
type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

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

fn draw(path: &Path, f: impl FnOnce(&Path) -> PlotResult) -> Result<(), ReportError> {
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

    fn width(mut self, w: u32) -> Self {
        self.style = self.style.stroke_width(w);
        self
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
    (lo - pad, hi + pad)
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
    chart: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<X, Y>>,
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

/// A linear chart panel.
fn panel(
    area: &Area<'_>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    x: (f64, f64),
    y: (f64, f64),
    lines: Vec<Line>,
) -> PlotResult {
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 15))
        .margin(6)
        .x_label_area_size(if x_desc.is_empty() { 22 } else { 34 })
        .y_label_area_size(56)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, 11))
        .axis_desc_style((FONT, 12))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    draw_lines(&mut chart, lines)
}

/// A chart panel with a logarithmic x axis.
fn log_panel(
    area: &Area<'_>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    x: (f64, f64),
    y: (f64, f64),
    lines: Vec<Line>,
) -> PlotResult {
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 14))
        .margin(6)
        .x_label_area_size(if x_desc.is_empty() { 22 } else { 34 })
        .y_label_area_size(50)
        .build_cartesian_2d((x.0..x.1).log_scale(), y.0..y.1)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style((FONT, 11))
        .axis_desc_style((FONT, 12))
        .light_line_style(RGBColor(235, 235, 235))
        .x_label_formatter(&|v| format!("{v}"))
        .draw()?;
    draw_lines(&mut chart, lines)
}

fn titled<'b>(root: &Area<'b>, title: &str) -> Result<Area<'b>, Box<dyn Error>> {
    root.fill(&WHITE)?;
    Ok(root.titled(title, (FONT, 20))?)
}

/// Draws every plot of the report into `out_dir`; returns the file names.
///
/// # Errors
/// [`ReportError::Plot`] naming the PNG that could not be drawn or written.
pub fn draw_report(analysis: &Analysis, out_dir: &Path) -> Result<Vec<String>, ReportError> {
    let c = &analysis.curves;
    let mut written = Vec::new();
    let path = out_dir.join(WIND_TIME_PNG);
    draw(&path, |p| wind_time(p, c))?;
    written.push(WIND_TIME_PNG.to_owned());
    for (frame, file) in [("ned", SPECTRA_NED_PNG), ("body", SPECTRA_BODY_PNG)] {
        if let Some(fs) = c.spectra.iter().find(|s| s.frame == frame) {
            let path = out_dir.join(file);
            draw(&path, |p| spectra(p, fs, c.reference_name.as_deref()))?;
            written.push(file.to_owned());
        }
    }
    if let Some(s) = &c.sustained {
        let path = out_dir.join(SUSTAINED_PNG);
        draw(&path, |p| sustained(p, s, c.reference_name.as_deref()))?;
        written.push(SUSTAINED_PNG.to_owned());
    }
    if let Some(t) = &c.turbulence {
        let path = out_dir.join(TURBULENCE_PNG);
        draw(&path, |p| turbulence(p, t, c.reference_name.as_deref()))?;
        written.push(TURBULENCE_PNG.to_owned());
    }
    if !c.filter.t_s.is_empty() {
        let path = out_dir.join(FILTER_PNG);
        draw(&path, |p| filter(p, c))?;
        written.push(FILTER_PNG.to_owned());
    }
    let primary = analysis.summary.primary();
    if let Some(est) = primary.and_then(|p| p.estimate_final) {
        let reference = primary
            .and_then(|p| p.reference_final)
            .zip(c.reference_name.as_deref());
        let window = analysis.summary.primary_window_s;
        let path = out_dir.join(DIAL_PNG);
        draw(&path, |p| dial(p, est, reference, window))?;
        written.push(DIAL_PNG.to_owned());
    }
    Ok(written)
}

fn wind_time(path: &Path, c: &Curves) -> PlotResult {
    let root = BitMapBackend::new(path, (1000, 750)).into_drawing_area();
    let title = match &c.reference_name {
        Some(r) => format!("Wind components: estimate and {r}"),
        None => "Wind components: estimate (no reference)".to_owned(),
    };
    let area = titled(&root, &title)?;
    let rows = area.split_evenly((3, 1));
    let x = x_range(&c.t_s);
    for (i, (row, name)) in rows
        .iter()
        .zip(["W_N north", "W_E east", "W_D down"])
        .enumerate()
    {
        let mut lines = Vec::new();
        if let Some(r) = &c.reference_ned {
            lines.push(Line::new(
                &c.t_s,
                &r[i],
                REFERENCE,
                c.reference_name.as_deref(),
            ));
        }
        lines.push(Line::new(
            &c.t_s,
            &c.estimate_ned[i],
            ESTIMATE,
            Some("estimate"),
        ));
        let y = y_range(&lines, (-1.0, 1.0));
        let x_desc = if i == 2 { "time (s)" } else { "" };
        panel(row, name, x_desc, "m/s", x, y, lines)?;
    }
    root.present()?;
    Ok(())
}

fn positive_x(freq: &[f64], ys: &[f64]) -> (Vec<f64>, Vec<f64>) {
    freq.iter()
        .zip(ys)
        .skip(1)
        .filter(|(f, _)| **f > 0.0)
        .map(|(f, y)| (*f, *y))
        .unzip()
}

fn spectra(
    path: &Path,
    fs: &crate::frequency::FrameSpectra,
    reference: Option<&str>,
) -> PlotResult {
    let root = BitMapBackend::new(path, (1000, 750)).into_drawing_area();
    let frame_name = if fs.frame == "ned" {
        "NED axes"
    } else {
        "body axes"
    };
    let title = match reference {
        Some(r) => format!("Spectra in {frame_name}: estimate against {r}"),
        None => format!("Spectra in {frame_name}: estimate (no reference)"),
    };
    let area = titled(&root, &title)?;
    let cols = if reference.is_some() { 3 } else { 1 };
    let cells = area.split_evenly((3, cols));
    let f = &fs.freq_radps;
    let x = (
        f.get(1).copied().unwrap_or(0.01).max(1e-3),
        f.last().copied().unwrap_or(1.0).max(0.01),
    );
    let db = |v: &[f64]| -> Vec<f64> { v.iter().map(|p| crate::spectral::to_db(*p)).collect() };
    for (i, axis) in fs.axes.iter().enumerate() {
        let last_row = i + 1 == fs.axes.len();
        let x_desc = if last_row { "frequency (rad/s)" } else { "" };
        let mut lines = Vec::new();
        if let Some(r) = &axis.reference_psd {
            let (fx, y) = positive_x(f, &db(r));
            lines.push(Line::new(&fx, &y, REFERENCE, reference));
        }
        let (fx, y) = positive_x(f, &db(&axis.estimate_psd));
        lines.push(Line::new(&fx, &y, ESTIMATE, Some("estimate")));
        let mut yr = y_range(&lines, (-60.0, 0.0));
        yr.0 = yr.0.max(yr.1 - 90.0);
        let Some(psd_cell) = cells.get(i * cols) else {
            continue;
        };
        log_panel(
            psd_cell,
            &format!("PSD {}", axis.axis),
            x_desc,
            "dB (m/s)²/Hz",
            x,
            yr,
            lines,
        )?;
        let (Some(ratio), Some(coh)) = (&axis.ratio_db, &axis.coherence) else {
            continue;
        };
        let bw = axis.bandwidth_radps;
        let (fx, ry) = positive_x(f, ratio);
        let mut lines = vec![
            horizontal(x, 3.0, GUIDE),
            horizontal(x, -3.0, GUIDE),
            horizontal(x, 0.0, RGBColor(200, 200, 200)),
            Line::new(&fx, &ry, THIRD, None).width(2),
        ];
        if let Some(b) = bw {
            lines.push(vertical(
                b,
                (-20.0, 20.0),
                REFERENCE,
                Some(format!("bandwidth {b:.2} rad/s")),
            ));
        }
        if let Some(cell) = cells.get(i * cols + 1) {
            log_panel(
                cell,
                &format!("magnitude ratio {}", axis.axis),
                x_desc,
                "dB",
                x,
                (-20.0, 20.0),
                lines,
            )?;
        }
        let (fx, cy) = positive_x(f, coh);
        let mut lines = vec![
            horizontal(x, 0.5, GUIDE),
            Line::new(&fx, &cy, THIRD, None).width(2),
        ];
        if let Some(b) = bw {
            lines.push(vertical(b, (0.0, 1.05), REFERENCE, None));
        }
        if let Some(cell) = cells.get(i * cols + 2) {
            log_panel(
                cell,
                &format!("coherence {}", axis.axis),
                x_desc,
                "",
                x,
                (0.0, 1.05),
                lines,
            )?;
        }
    }
    root.present()?;
    Ok(())
}

/// Unwraps a direction curve (degrees) so that it does not jump at north; NaN stays NaN.
fn unwrap_deg(v: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(v.len());
    let mut prev: Option<f64> = None;
    for &d in v {
        if !d.is_finite() {
            out.push(f64::NAN);
            continue;
        }
        let u = match prev {
            Some(p) => p + crate::frames::direction_error_deg(d, crate::frames::wrap_360(p)),
            None => d,
        };
        prev = Some(u);
        out.push(u);
    }
    out
}

fn mean_finite(v: &[f64]) -> Option<f64> {
    let (s, n) = v
        .iter()
        .filter(|x| x.is_finite())
        .fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

fn sustained(
    path: &Path,
    s: &crate::accuracy::SustainedCurve,
    reference: Option<&str>,
) -> PlotResult {
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    let area = titled(
        &root,
        &format!(
            "Sustained wind: {:.0} s trailing moving average",
            s.window_s
        ),
    )?;
    let rows = area.split_evenly((2, 1));
    let x = x_range(&s.t_s);
    let mut speed = Vec::new();
    if let Some(r) = &s.reference_speed_kt {
        speed.push(Line::new(&s.t_s, r, REFERENCE, reference).width(2));
    }
    speed.push(Line::new(&s.t_s, &s.estimate_speed_kt, ESTIMATE, Some("estimate")).width(2));
    let y = y_range(&speed, (0.0, 10.0));
    if let Some(row) = rows.first() {
        panel(row, "speed", "", "kt", x, y, speed)?;
    }
    let est_dir = unwrap_deg(&s.estimate_direction_deg);
    let mut dir = Vec::new();
    if let Some(r) = &s.reference_direction_deg {
        let mut rd = unwrap_deg(r);
        // Put the reference on the same turn as the estimate.
        if let (Some(me), Some(mr)) = (mean_finite(&est_dir), mean_finite(&rd)) {
            let turns = ((me - mr) / 360.0).round() * 360.0;
            rd.iter_mut().for_each(|v| *v += turns);
        }
        dir.push(Line::new(&s.t_s, &rd, REFERENCE, reference).width(2));
    }
    dir.push(Line::new(&s.t_s, &est_dir, ESTIMATE, Some("estimate")).width(2));
    let y = y_range(&dir, (0.0, 360.0));
    if let Some(row) = rows.get(1) {
        panel(row, "direction (from)", "time (s)", "deg", x, y, dir)?;
    }
    root.present()?;
    Ok(())
}

fn turbulence(
    path: &Path,
    t: &crate::turbulence::TurbulenceCurves,
    reference: Option<&str>,
) -> PlotResult {
    let root = BitMapBackend::new(path, (1000, 750)).into_drawing_area();
    let area = titled(&root, "Turbulence: moving σ (60 s) of δW = W − W0")?;
    let cells = area.split_evenly((3, 2));
    let x = x_range(&t.t_s);
    // Body axes (the paper's Fig. 16) on the left, NED on the right.
    for (col, f) in [0usize, 1].iter().enumerate() {
        let (frame, names) = FRAMES[*f];
        let Some(est) = t.estimate.get(*f) else {
            continue;
        };
        for i in 0..3 {
            let mut lines = Vec::new();
            if let Some(r) = t.reference.as_ref().and_then(|r| r.get(*f)) {
                lines.push(Line::new(&t.t_s, &r[i], REFERENCE, reference));
            }
            lines.push(Line::new(&t.t_s, &est[i], ESTIMATE, Some("estimate")));
            let y = y_range(&lines, (0.0, 1.0));
            let y = (y.0.max(0.0), y.1);
            let x_desc = if i == 2 { "time (s)" } else { "" };
            if let Some(cell) = cells.get(i * 2 + col) {
                panel(
                    cell,
                    &format!("{frame} {}", names[i]),
                    x_desc,
                    "σ (m/s)",
                    x,
                    y,
                    lines,
                )?;
            }
        }
    }
    root.present()?;
    Ok(())
}

fn filter(path: &Path, c: &Curves) -> PlotResult {
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    let area = titled(
        &root,
        "Filter health: NIS per degree of freedom and status bits (1 s bins)",
    )?;
    let (top, bottom) = area.split_vertically(250);
    let f = &c.filter;
    let x = x_range(&f.t_s);
    let nis = vec![
        horizontal(x, 1.0, GUIDE),
        Line::new(&f.t_s, &f.nis_per_dof, ESTIMATE, Some("NIS / dof")),
    ];
    let mut finite: Vec<f64> = f
        .nis_per_dof
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .collect();
    finite.sort_by(f64::total_cmp);
    let p99 = finite
        .get((finite.len() as f64 * 0.99) as usize)
        .or(finite.last())
        .copied()
        .unwrap_or(2.0);
    panel(
        &top,
        "NIS / dof (1 = consistent)",
        "",
        "",
        x,
        (0.0, (1.2 * p99).max(2.0)),
        nis,
    )?;
    // Row i spans i ± 0.4: its baseline is "never set", its top "set on every step".
    let mut lines = Vec::new();
    for (i, series) in f.status.iter().enumerate() {
        let row = i as f64;
        let ys: Vec<f64> = series.iter().map(|v| row - 0.4 + 0.8 * v).collect();
        lines.push(horizontal(x, row - 0.4, RGBColor(215, 215, 215)));
        lines.push(horizontal(x, row + 0.4, RGBColor(235, 235, 235)));
        lines.push(
            Line::new(
                &f.t_s,
                &ys,
                if i % 2 == 0 { ESTIMATE } else { REFERENCE },
                None,
            )
            .width(2),
        );
    }
    let mut chart = ChartBuilder::on(&bottom)
        .caption(
            "status bits: share of steps per bin (row bottom 0, top 1)",
            (FONT, 15),
        )
        .margin(6)
        .x_label_area_size(34)
        .y_label_area_size(110)
        .build_cartesian_2d(x.0..x.1, -0.6..5.6)?;
    let label = |y: &f64| {
        // A label sits at each integer row; round to find it.
        let i = y.round();
        if (y - i).abs() < 1e-6 && (0.0..6.0).contains(&i) {
            STATUS_NAMES
                .get(i as usize)
                .copied()
                .unwrap_or("")
                .to_owned()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_labels(6)
        .y_label_formatter(&label)
        .label_style((FONT, 11))
        .axis_desc_style((FONT, 12))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()?;
    draw_lines(&mut chart, lines)?;
    root.present()?;
    Ok(())
}

/// A point on the dial at `radius` for a bearing (degrees clockwise from north, screen up).
fn on_dial(centre: (i32, i32), radius: f64, bearing_deg: f64) -> (i32, i32) {
    let b = bearing_deg.to_radians();
    (
        centre.0 + (radius * b.sin()).round() as i32,
        centre.1 - (radius * b.cos()).round() as i32,
    )
}

fn arrow(
    root: &Area<'_>,
    centre: (i32, i32),
    radius: f64,
    from_deg: f64,
    color: RGBColor,
    width: u32,
) -> PlotResult {
    // On the circle, pointing to the centre from where the wind comes.
    let tail = on_dial(centre, radius + 45.0, from_deg);
    let tip = on_dial(centre, radius - 35.0, from_deg);
    let base = on_dial(centre, radius - 5.0, from_deg);
    let left = on_dial(centre, radius - 5.0, from_deg - 6.0);
    let right = on_dial(centre, radius - 5.0, from_deg + 6.0);
    root.draw(&PathElement::new(
        vec![tail, base],
        color.stroke_width(width),
    ))?;
    root.draw(&Polygon::new(vec![tip, left, right], color.filled()))?;
    Ok(())
}

fn dial(
    path: &Path,
    est: SustainedWind,
    reference: Option<(SustainedWind, &str)>,
    window_s: f64,
) -> PlotResult {
    let root = BitMapBackend::new(path, (600, 640)).into_drawing_area();
    root.fill(&WHITE)?;
    let centre = (300, 320);
    let radius = 190.0;
    let centred = |size: f64| {
        TextStyle::from((FONT, size).into_font()).pos(Pos::new(HPos::Center, VPos::Center))
    };
    root.draw(&Text::new(
        format!("Sustained wind ({window_s:.0} s average)"),
        (300, 28),
        centred(22.0),
    ))?;
    root.draw(&Circle::new(centre, radius as i32, BLACK.stroke_width(3)))?;
    for tick in (0..360).step_by(10) {
        let long = tick % 30 == 0;
        let a = on_dial(centre, radius, f64::from(tick));
        let b = on_dial(
            centre,
            radius - if long { 16.0 } else { 8.0 },
            f64::from(tick),
        );
        root.draw(&PathElement::new(
            vec![a, b],
            BLACK.stroke_width(if long { 2 } else { 1 }),
        ))?;
    }
    for (name, bearing) in [("N", 0.0), ("E", 90.0), ("S", 180.0), ("W", 270.0)] {
        let p = on_dial(centre, radius - 34.0, bearing);
        root.draw(&Text::new(name, p, centred(22.0)))?;
    }
    if let Some((r, _)) = reference {
        arrow(&root, centre, radius, r.direction_from_deg, GUIDE, 5)?;
    }
    arrow(&root, centre, radius, est.direction_from_deg, ESTIMATE, 7)?;
    root.draw(&Text::new(
        format!("{:.1}", est.speed_kt),
        (300, 305),
        centred(72.0),
    ))?;
    root.draw(&Text::new("kt", (300, 360), centred(24.0)))?;
    root.draw(&Text::new(
        format!(
            "estimate: {:.1} kt from {:03.0}° ({:.2} m/s)",
            est.speed_kt, est.direction_from_deg, est.speed_mps
        ),
        (300, 585),
        centred(17.0).color(&ESTIMATE),
    ))?;
    if let Some((r, name)) = reference {
        root.draw(&Text::new(
            format!(
                "{name}: {:.1} kt from {:03.0}°",
                r.speed_kt, r.direction_from_deg
            ),
            (300, 612),
            centred(17.0).color(&GUIDE),
        ))?;
    }
    root.present()?;
    Ok(())
}

/// Draws the survey's spectra with the peaks marked.
///
/// # Errors
/// [`ReportError::Plot`] naming the PNG.
pub fn draw_vibe(
    summary: &VibeSummary,
    curves: &VibeCurves,
    path: &Path,
) -> Result<(), ReportError> {
    draw(path, |p| vibe(p, summary, curves))
}

fn vibe(path: &Path, summary: &VibeSummary, c: &VibeCurves) -> PlotResult {
    let root = BitMapBackend::new(path, (1000, 750)).into_drawing_area();
    let area = titled(
        &root,
        &format!(
            "Vibration survey: Welch PSD of {} at {:.1} Hz ({} segments of {} samples)",
            summary.topic, summary.rate_hz, summary.segments, summary.nperseg
        ),
    )?;
    // Gyro in the left column, accelerometer in the right.
    let cells = area.split_evenly((3, 2));
    let x = (0.0, summary.rate_hz / 2.0);
    for (a, name) in IMU_AXES.iter().enumerate() {
        let (row, col) = (a % 3, a / 3);
        let Some(cell) = cells.get(row * 2 + col) else {
            continue;
        };
        let Some(axis) = c.axes.get(a) else { continue };
        let threshold: Vec<f64> = axis
            .floor_db
            .iter()
            .map(|f| f + crate::vibe::PROMINENCE_DB)
            .collect();
        let mut lines = vec![Line::new(&c.freq_hz, &axis.psd_db, ESTIMATE, Some("raw"))];
        if let Some(filtered) = &axis.filtered_db {
            lines.push(Line::new(&c.freq_hz, filtered, THIRD, Some("filtered")));
        }
        lines.push(Line::new(
            &c.freq_hz,
            &threshold,
            RGBColor(90, 90, 90),
            Some("floor + 10 dB"),
        ));
        let mut yr = y_range(&lines[..], (-100.0, 0.0));
        yr.0 = yr.0.max(yr.1 - 110.0);
        let unit = if col == 0 {
            "dB (rad/s)²/Hz"
        } else {
            "dB (m/s²)²/Hz"
        };
        let x_desc = if row == 2 { "frequency (Hz)" } else { "" };
        let mut chart = ChartBuilder::on(cell)
            .caption(*name, (FONT, 14))
            .margin(6)
            .x_label_area_size(if x_desc.is_empty() { 22 } else { 34 })
            .y_label_area_size(56)
            .build_cartesian_2d(x.0..x.1, yr.0..yr.1)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(unit)
            .label_style((FONT, 11))
            .axis_desc_style((FONT, 12))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let marks: Vec<(f64, f64, bool)> = summary
            .peaks
            .iter()
            .filter_map(|p| {
                p.axes
                    .iter()
                    .find(|on| on.axis == *name)
                    .map(|on| (on.frequency_hz, on.level_db, p.recommended))
            })
            .collect();
        draw_lines(&mut chart, lines)?;
        chart.draw_series(marks.iter().map(|&(f, l, rec)| {
            let color = if rec { REFERENCE } else { GUIDE };
            let label = if rec {
                format!("{f:.2} Hz")
            } else {
                String::new()
            };
            EmptyElement::at((f, l))
                + Circle::new((0, 0), 5, color.stroke_width(2))
                + Text::new(label, (8, -4), (FONT, 11).into_font().color(&color))
        }))?;
    }
    root.present()?;
    Ok(())
}
