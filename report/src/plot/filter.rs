//! The filter's own view: its uncertainty, NIS and status bits over the flight.

use super::*;

pub(super) fn filter(path: &Path, c: &Curves) -> PlotResult {
    let root = Backend::create(path, (1000, 600)).into_drawing_area();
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
        Scale::Linear,
        "NIS / dof (1 = consistent)",
        ("", ""),
        x,
        (0.0, (1.2 * p99).max(2.0)),
        nis,
    )?;
    // One strip per bit, a cell per bin, shaded by the share of the bin's steps that set it:
    // white never, full colour on every step, grey where the bin has no step.
    let rows = f.status.len();
    let mut chart = ChartBuilder::on(&bottom)
        .caption(
            "status bits: share of the steps of each 1 s bin that set the bit (white never, dark always)",
            (FONT, 15),
        )
        .margin(6)
        .x_label_area_size(34)
        .y_label_area_size(150)
        .build_cartesian_2d(x.0..x.1, -0.5..(rows as f64 - 0.5))?;
    let overall: Vec<f64> = f
        .status
        .iter()
        .map(|series| {
            let set: Vec<f64> = series.iter().copied().filter(|v| v.is_finite()).collect();
            set.iter().sum::<f64>() / set.len().max(1) as f64
        })
        .collect();
    let label = |y: &f64| {
        // A label sits at each integer row; round to find it.
        let i = y.round();
        match (STATUS_NAMES.get(i as usize), overall.get(i as usize)) {
            (Some(name), Some(share)) if (y - i).abs() < 1e-6 && i >= 0.0 => {
                format!("{name} {:.0} %", 100.0 * share)
            }
            _ => String::new(),
        }
    };
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_labels(rows)
        .y_label_formatter(&label)
        .label_style((FONT, 11))
        .axis_desc_style((FONT, 12))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()?;
    let shade = |share: f64| -> RGBColor {
        if !share.is_finite() {
            return RGBColor(225, 225, 225);
        }
        // The share is a fraction of steps; the colour scale stops at its ends.
        let v = share.clamp(0.0, 1.0);
        let blend = |c: u8| (255.0 - (255.0 - f64::from(c)) * v).round() as u8;
        RGBColor(blend(ESTIMATE.0), blend(ESTIMATE.1), blend(ESTIMATE.2))
    };
    let bin = f
        .t_s
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    let bin = if bin.is_finite() && bin > 0.0 {
        bin
    } else {
        1.0
    };
    for (i, series) in f.status.iter().enumerate() {
        let row = i as f64;
        chart.draw_series(f.t_s.iter().zip(series).map(|(&t, &share)| {
            Rectangle::new(
                [(t - bin / 2.0, row - 0.4), (t + bin / 2.0, row + 0.4)],
                shade(share).filled(),
            )
        }))?;
        // The strip's outline, so that a bit never set still shows its row.
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x.0, row - 0.4), (x.1, row + 0.4)],
            RGBColor(190, 190, 190).stroke_width(1),
        )))?;
    }
    root.present()?;
    Ok(())
}
