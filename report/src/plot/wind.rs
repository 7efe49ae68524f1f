//! The wind against time, the sustained wind, and the dial of the last report.

use super::*;

pub(super) fn wind_time(path: &Path, c: &Curves) -> PlotResult {
    let root = Backend::create(path, (1000, 750)).into_drawing_area();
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
            lines.push(Line::reference(&c.t_s, &r[i], c.reference_name.as_deref()));
        }
        lines.push(Line::new(
            &c.t_s,
            &c.estimate_ned[i],
            ESTIMATE,
            Some("estimate"),
        ));
        let y = y_range(&lines, (-1.0, 1.0));
        let x_desc = if i == 2 { "time (s)" } else { "" };
        panel(row, Scale::Linear, name, (x_desc, "m/s"), x, y, lines)?;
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

pub(super) fn sustained(
    path: &Path,
    s: &crate::accuracy::SustainedCurve,
    reference: Option<&str>,
) -> PlotResult {
    let root = Backend::create(path, (1000, 600)).into_drawing_area();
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
        speed.push(Line::reference(&s.t_s, r, reference));
    }
    speed.push(Line::new(&s.t_s, &s.estimate_speed_kt, ESTIMATE, Some("estimate")).width(2));
    let y = y_range(&speed, (0.0, 10.0));
    if let Some(row) = rows.first() {
        panel(row, Scale::Linear, "speed", ("", "kt"), x, y, speed)?;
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
        dir.push(Line::reference(&s.t_s, &rd, reference));
    }
    dir.push(Line::new(&s.t_s, &est_dir, ESTIMATE, Some("estimate")).width(2));
    let y = y_range(&dir, (0.0, 360.0));
    if let Some(row) = rows.get(1) {
        panel(
            row,
            Scale::Linear,
            "direction (from)",
            ("time (s)", "deg"),
            x,
            y,
            dir,
        )?;
    }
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

pub(super) fn dial(
    path: &Path,
    est: SustainedWind,
    reference: Option<(SustainedWind, &str)>,
    window_s: f64,
) -> PlotResult {
    let root = Backend::create(path, (600, 640)).into_drawing_area();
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
