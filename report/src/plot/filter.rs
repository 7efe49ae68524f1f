//! The filter's own view: its uncertainty, NIS and status bits over the flight.

use super::*;

pub(super) fn filter(path: &Path, c: &Curves) -> PlotResult {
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
