//! The turbulence intensity of the estimate and the reference, per window.

use super::*;

pub(super) fn turbulence(
    path: &Path,
    t: &crate::turbulence::TurbulenceCurves,
    reference: Option<&str>,
) -> PlotResult {
    let root = Backend::create(path, (1000, 750)).into_drawing_area();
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
                lines.push(Line::reference(&t.t_s, &r[i], reference));
            }
            lines.push(Line::new(&t.t_s, &est[i], ESTIMATE, Some("estimate")));
            let y = y_range(&lines, (0.0, 1.0));
            let y = (y.0.max(0.0), y.1);
            let x_desc = if i == 2 { "time (s)" } else { "" };
            if let Some(cell) = cells.get(i * 2 + col) {
                panel(
                    cell,
                    Scale::Linear,
                    &format!("{frame} {}", names[i]),
                    (x_desc, "σ (m/s)"),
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
