//! The vibration survey's IMU spectra with the lines and the notches.

use super::*;

pub(super) fn vibe(path: &Path, summary: &VibeSummary, c: &VibeCurves) -> PlotResult {
    let root = Backend::create(path, (1000, 750)).into_drawing_area();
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
