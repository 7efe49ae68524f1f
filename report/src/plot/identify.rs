//! The identification's responses, measured in flight against the identified model (the
//! paper's Figs. 8–10): magnitude and phase per output, one figure per wind component.

use super::*;
use crate::identify::Response;

pub(super) fn responses(path: &Path, input: &str, rs: &[&Response]) -> PlotResult {
    let root = Backend::create(path, (1000, 750)).into_drawing_area();
    let area = titled(
        &root,
        &format!("Responses to the body wind {input}: flight against the identified model"),
    )?;
    let cells = area.split_evenly((rs.len().max(1), 2));
    for (i, r) in rs.iter().enumerate() {
        let x_desc = if i + 1 == rs.len() {
            "frequency (rad/s)"
        } else {
            ""
        };
        let f = &r.freq_radps;
        let x = (
            f.first().copied().unwrap_or(0.5),
            f.last().copied().unwrap_or(30.0),
        );
        let magnitude = vec![
            Line::reference(f, &r.test_db, Some("flight")),
            Line::new(f, &r.model_db, ESTIMATE, Some("identified")).width(2),
        ];
        let y = y_range(&magnitude, (-40.0, 0.0));
        if let Some(cell) = cells.get(2 * i) {
            panel(
                cell,
                Scale::Log,
                &format!("|{} / {}|, cost {:.1}", r.output, r.input, r.cost),
                (x_desc, "dB"),
                x,
                y,
                magnitude,
            )?;
        }
        let phase = vec![
            Line::reference(f, &r.test_deg, None),
            Line::new(f, &r.model_deg, ESTIMATE, None).width(2),
        ];
        if let Some(cell) = cells.get(2 * i + 1) {
            panel(
                cell,
                Scale::Log,
                &format!("phase {} / {}", r.output, r.input),
                (x_desc, "deg"),
                x,
                (-180.0, 180.0),
                phase,
            )?;
        }
    }
    root.present()?;
    Ok(())
}
