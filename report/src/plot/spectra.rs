//! The spectra of the estimate and the reference, their ratio, phase and coherence (NED and body frames).

use super::*;

fn positive_x(freq: &[f64], ys: &[f64]) -> (Vec<f64>, Vec<f64>) {
    freq.iter()
        .zip(ys)
        .skip(1)
        .filter(|(f, _)| **f > 0.0)
        .map(|(f, y)| (*f, *y))
        .unzip()
}

pub(super) fn spectra(
    path: &Path,
    fs: &crate::frequency::FrameSpectra,
    reference: Option<&str>,
) -> PlotResult {
    let root = Backend::create(path, (1000, 750)).into_drawing_area();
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
            lines.push(Line::reference(&fx, &y, reference));
        }
        let (fx, y) = positive_x(f, &db(&axis.estimate_psd));
        lines.push(Line::new(&fx, &y, ESTIMATE, Some("estimate")));
        let mut yr = y_range(&lines, (-60.0, 0.0));
        yr.0 = yr.0.max(yr.1 - 90.0);
        let Some(psd_cell) = cells.get(i * cols) else {
            continue;
        };
        panel(
            psd_cell,
            Scale::Log,
            &format!("PSD {}", axis.axis),
            (x_desc, "dB (m/s)²/Hz"),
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
            guide(x, 3.0, Some("±3 dB")),
            guide(x, -3.0, None),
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
            panel(
                cell,
                Scale::Log,
                &format!("magnitude ratio {}", axis.axis),
                (x_desc, "dB"),
                x,
                (-20.0, 20.0),
                lines,
            )?;
        }
        let (fx, cy) = positive_x(f, coh);
        let mut lines = vec![
            guide(x, 0.5, Some("γ² = 0.5")),
            Line::new(&fx, &cy, THIRD, None).width(2),
        ];
        if let Some(b) = bw {
            lines.push(vertical(b, (0.0, 1.05), REFERENCE, None));
        }
        if let Some(cell) = cells.get(i * cols + 2) {
            panel(
                cell,
                Scale::Log,
                &format!("coherence {}", axis.axis),
                (x_desc, ""),
                x,
                (0.0, 1.05),
                lines,
            )?;
        }
    }
    root.present()?;
    Ok(())
}
