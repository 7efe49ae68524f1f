//! Two logs side by side (`heliwind report LOG --compare OTHER`): the headline numbers of two
//! estimates of the same flight — with and without the gust model, two tunings, two vehicle
//! files — in one table, judged against the same kind of reference.

use serde::Serialize;

use crate::frequency::{BODY_AXES, NED_AXES};
use crate::summary::Summary;

/// One compared quantity.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ComparedRow {
    /// What it is, in words.
    pub what: String,
    /// Its unit.
    pub unit: &'static str,
    /// Its value in the two logs (`None`: not available in that log, e.g. a bandwidth that the
    /// data did not reach or a log without a reference).
    pub values: [Option<f64>; 2],
}

/// Two reports' headline numbers side by side.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// The two logs, as named on the command line.
    pub logs: [String; 2],
    /// The references they were judged against (`None`: that log had none).
    pub references: [Option<String>; 2],
    /// The rows.
    pub rows: Vec<ComparedRow>,
}

impl Comparison {
    /// The comparison of `a` (log `names[0]`) and `b` (log `names[1]`).
    pub fn of(names: [&str; 2], a: &Summary, b: &Summary) -> Comparison {
        let both = |f: &dyn Fn(&Summary) -> Option<f64>| [f(a), f(b)];
        let primary = |s: &Summary| s.primary().cloned();
        let mut rows = vec![
            ComparedRow {
                what: format!("{:.0} s sustained wind: speed RMS", a.primary_window_s),
                unit: "kt",
                values: both(&|s| primary(s)?.speed_error_kt.map(|e| e.rms)),
            },
            ComparedRow {
                what: format!("{:.0} s sustained wind: direction RMS", a.primary_window_s),
                unit: "°",
                values: both(&|s| primary(s)?.direction_error_deg.map(|e| e.rms)),
            },
        ];
        for (frame, axes) in [("body", BODY_AXES), ("ned", NED_AXES)] {
            for axis in axes {
                rows.push(ComparedRow {
                    what: format!("tracking bandwidth, {frame} {axis}"),
                    unit: "rad/s",
                    values: both(&|s| s.bandwidth_radps(frame, axis)),
                });
            }
        }
        rows.push(ComparedRow {
            what: "mean NIS/dof".to_owned(),
            unit: "",
            values: both(&|s| Some(s.filter.nis_per_dof).filter(|v| v.is_finite())),
        });
        Comparison {
            logs: names.map(str::to_owned),
            references: [a, b].map(|s| s.reference.as_ref().map(|r| r.topic.clone())),
            rows,
        }
    }

    /// The table for a terminal.
    pub fn lines(&self) -> Vec<String> {
        let width = self.rows.iter().map(|r| r.what.len()).max().unwrap_or(0);
        let mut lines = vec![format!(
            "side by side: [1] {} — [2] {}",
            self.logs[0], self.logs[1]
        )];
        for r in &self.rows {
            let [x, y] = r.values.map(|v| cell(v, r.unit));
            lines.push(format!("  {:<width$}  [1] {x:<14} [2] {y}", r.what));
        }
        lines
    }

    /// The section of `report.md`.
    pub fn markdown(&self) -> String {
        let mut md = String::from("\n## Side by side\n\n");
        md.push_str(&format!(
            "| | {} | {} |\n|---|---|---|\n",
            self.logs[0], self.logs[1]
        ));
        let refs = self
            .references
            .clone()
            .map(|r| r.unwrap_or_else(|| "none".to_owned()));
        md.push_str(&format!("| reference | {} | {} |\n", refs[0], refs[1]));
        for r in &self.rows {
            let [x, y] = r.values.map(|v| cell(v, r.unit));
            md.push_str(&format!("| {} | {x} | {y} |\n", r.what));
        }
        md
    }
}

fn cell(value: Option<f64>, unit: &str) -> String {
    match value {
        Some(v) if unit.is_empty() => format!("{v:.2}"),
        Some(v) if unit == "°" => format!("{v:.2}°"),
        Some(v) => format!("{v:.2} {unit}"),
        None => "—".to_owned(),
    }
}
