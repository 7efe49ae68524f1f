//! `report.md`: the summary in words and tables, with the plots embedded (relative links, so
//! the directory can be moved or attached as a whole).

use std::fmt::Write as _;

use crate::files;
use crate::spectral::BandLimit;
use crate::summary::{
    ErrorStats, PAPER_BANDWIDTH_RADPS, PAPER_MAX_KT_DEG, PAPER_RMS_KT_DEG, Summary, SustainedWind,
};

fn f(v: f64, digits: usize) -> String {
    if v.is_finite() {
        format!("{v:.digits$}")
    } else {
        "–".to_owned()
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "–".to_owned(), |v| f(v, digits))
}

fn stats(s: Option<ErrorStats>, digits: usize) -> [String; 3] {
    match s {
        Some(s) => [f(s.mean, digits), f(s.rms, digits), f(s.max_abs, digits)],
        None => ["–".to_owned(), "–".to_owned(), "–".to_owned()],
    }
}

fn wind(w: Option<SustainedWind>) -> String {
    w.map_or_else(
        || "–".to_owned(),
        |w| format!("{:.1} kt from {:03.0}°", w.speed_kt, w.direction_from_deg),
    )
}

/// The plot `png_name` as drawn (PNG or SVG: the same stem), if it was.
fn image(out: &mut String, s: &Summary, png_name: &str, alt: &str) {
    let stem = |name: &str| std::path::Path::new(name).file_stem().map(|s| s.to_owned());
    if let Some(file) = s.plots.iter().find(|p| stem(p) == stem(png_name)) {
        let _ = writeln!(out, "![{alt}]({file})\n");
    }
}

fn limit_words(l: BandLimit) -> &'static str {
    match l {
        BandLimit::Coherence => "coherence < 0.5",
        BandLimit::RatioLow => "ratio < −3 dB",
        BandLimit::RatioHigh => "ratio > +3 dB",
        BandLimit::Nyquist => "none up to Nyquist",
    }
}

/// The report as Markdown.
pub fn render(s: &Summary) -> String {
    let mut out = String::new();
    let title = s.file.as_deref().unwrap_or("(in memory)");
    let _ = writeln!(out, "# heliwind report: `{title}`\n");
    if let Some(p) = &s.provenance {
        let _ = writeln!(out, "{}.\n", p.line());
        for (what, value) in [
            ("Capture", &p.capture),
            ("Vehicle", &p.vehicle),
            ("Configuration", &p.config),
        ] {
            if let Some(v) = value {
                let _ = writeln!(out, "- {what}: `{v}`");
            }
        }
        let _ = writeln!(out);
    }
    match &s.reference {
        Some(r) => {
            let _ = writeln!(
                out,
                "Reference: **{}** (`{}`, {} samples at {:.1} Hz) — {}.\n",
                r.kind.name(),
                r.topic,
                r.series.samples,
                r.series.rate_hz,
                s.reference_note
            );
            if let Some(l) = &r.lag {
                let _ = writeln!(out, "Lag: {}.\n", l.note);
            }
        }
        None => {
            let _ = writeln!(
                out,
                "**No reference.** This log has neither `/truth/wind` nor `/reference/anemometer`: \
                 the report shows the estimate alone and gives no accuracy figures.\n"
            );
        }
    }
    let _ = writeln!(
        out,
        "Estimate: `/estimate/wind`, {} samples at {:.1} Hz over {:.1} s.\n",
        s.log.estimate.samples, s.log.estimate.rate_hz, s.log.estimate_duration_s
    );
    out.push_str("## Headline\n\n");
    for line in s.headline() {
        let _ = writeln!(out, "- {line}");
    }
    out.push('\n');

    // Sustained wind.
    out.push_str("## Sustained wind (the paper's Fig. 15)\n\n");
    let _ = writeln!(
        out,
        "Trailing moving averages of the horizontal wind, by time, evaluated at 10 Hz after the \
         first full window. Errors are estimate − reference; directions (where the wind comes \
         from) are compared where the reference is at least {:.0} kt.\n",
        crate::accuracy::MIN_SPEED_FOR_DIRECTION_KT
    );
    out.push_str("| window | points | speed error mean / RMS / max (kt) | direction error mean / RMS / max (°) | vector error RMS (kt) | final estimate | final reference |\n");
    out.push_str("|---|---|---|---|---|---|---|\n");
    for a in &s.sustained {
        if !a.evaluated {
            let _ = writeln!(
                out,
                "| {:.0} s | 0 | {} | | | | |",
                a.window_s,
                a.note.clone().unwrap_or_default()
            );
            continue;
        }
        let [sm, sr, sx] = stats(a.speed_error_kt, 2);
        let [dm, dr, dx] = stats(a.direction_error_deg, 1);
        let _ = writeln!(
            out,
            "| {:.0} s | {} | {sm} / {sr} / {sx} | {dm} / {dr} / {dx} | {} | {} | {} |",
            a.window_s,
            a.points,
            opt(a.vector_error_kt.map(|v| v.rms), 2),
            wind(a.estimate_final),
            wind(a.reference_final)
        );
    }
    let _ = writeln!(
        out,
        "| paper, 60 s | | – / {:.1} / {:.1} | – / {:.1} / {:.1} | | 10 kt | |\n",
        PAPER_RMS_KT_DEG.0, PAPER_MAX_KT_DEG.0, PAPER_RMS_KT_DEG.1, PAPER_MAX_KT_DEG.1
    );
    image(
        &mut out,
        s,
        files::SUSTAINED_PNG,
        "sustained wind speed and direction",
    );
    image(
        &mut out,
        s,
        files::DIAL_PNG,
        "final sustained wind, ground-station dial",
    );

    out.push_str("## Time histories (the paper's Figs. 3–4)\n\n");
    image(
        &mut out,
        s,
        files::WIND_TIME_PNG,
        "wind components against time",
    );
    if let Some(i) = &s.instantaneous {
        let _ = writeln!(
            out,
            "Instantaneous errors on the {:.0} Hz analysis grid ({} points):\n",
            i.grid_hz, i.points
        );
        out.push_str("| axis | mean error (m/s) | RMS error (m/s) | mean reported 1σ (m/s) | RMS error / 1σ | body axis | RMS error (m/s) |\n|---|---|---|---|---|---|---|\n");
        for (k, (axis, body)) in ["north", "east", "down"]
            .iter()
            .zip(["x", "y", "z"])
            .enumerate()
        {
            let _ = writeln!(
                out,
                "| {axis} | {} | {} | {} | {} | {body} | {} |",
                f(i.ned_mean_error_mps[k], 3),
                f(i.ned_rms_error_mps[k], 3),
                f(i.ned_mean_std_mps[k], 3),
                f(i.ned_rms_normalised_error[k], 2),
                f(i.body_rms_error_mps[k], 3)
            );
        }
        out.push('\n');
    }

    out.push_str("## Frequency domain (the paper's Figs. 5–6, 13–14)\n\n");
    let sp = &s.spectra;
    if sp.evaluated {
        let _ = writeln!(
            out,
            "Welch PSDs (Hann, 50 % overlap) on a common {:.0} Hz grid: {} segments of {} samples, \
             bins {:.3} rad/s apart, up to {:.1} rad/s. Body axes use the estimate's attitude \
             (Eq. 7).{}\n",
            sp.rate_hz,
            sp.segments,
            sp.nperseg,
            sp.resolution_radps,
            sp.nyquist_radps,
            if s.reference.is_some() {
                format!(" Tracking bandwidth: the {}.", sp.criterion)
            } else {
                String::new()
            }
        );
        if s.reference.is_some() {
            out.push_str("| frame | axis | bandwidth (rad/s) | limited by | σ estimate / reference (m/s) | ratio (dB) @ 1 / 2 / 10 rad/s | coherence @ 1 / 2 / 10 rad/s |\n|---|---|---|---|---|---|---|\n");
            for a in &sp.axes {
                let at = |w: f64| a.response.iter().find(|p| (p.radps - w).abs() < 1e-9);
                let r = |w| at(w).map_or_else(|| "–".to_owned(), |p| f(p.ratio_db, 1));
                let c = |w| at(w).map_or_else(|| "–".to_owned(), |p| f(p.coherence, 2));
                let _ = writeln!(
                    out,
                    "| {} | {} | {} | {} | {} / {} | {} / {} / {} | {} / {} / {} |",
                    a.frame,
                    a.axis,
                    opt(a.bandwidth_radps, 2),
                    a.limited_by.map_or("–", limit_words),
                    f(a.estimate_std_mps, 3),
                    opt(a.reference_std_mps, 3),
                    r(1.0),
                    r(2.0),
                    r(10.0),
                    c(1.0),
                    c(2.0),
                    c(10.0)
                );
            }
            let _ = writeln!(
                out,
                "\nThe paper: vertical wind tracked up to {:.0} rad/s, horizontal up to {:.0} rad/s (Fig. 5).\n",
                PAPER_BANDWIDTH_RADPS.1, PAPER_BANDWIDTH_RADPS.0
            );
        }
    }
    if let Some(n) = &sp.note {
        let _ = writeln!(out, "{n}.\n");
    }
    image(&mut out, s, files::SPECTRA_NED_PNG, "spectra in NED axes");
    image(&mut out, s, files::SPECTRA_BODY_PNG, "spectra in body axes");

    out.push_str("## Turbulence (the paper's Fig. 16)\n\n");
    let t = &s.turbulence;
    if t.evaluated {
        let _ = writeln!(
            out,
            "Moving σ ({:.0} s) of δW = W − W0, from {:.1} s ({} points).\n",
            t.window_s, t.from_s, t.points
        );
        out.push_str("| frame | axis | mean σ estimate (m/s) | mean σ reference (m/s) | ratio | RMS difference (m/s) | final σ estimate / reference (m/s) |\n|---|---|---|---|---|---|---|\n");
        for a in &t.axes {
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} | {} | {} / {} |",
                a.frame,
                a.axis,
                f(a.estimate_mean_sigma_mps, 3),
                opt(a.reference_mean_sigma_mps, 3),
                opt(a.sigma_ratio, 2),
                opt(a.rms_difference_mps, 3),
                f(a.estimate_final_sigma_mps, 3),
                opt(a.reference_final_sigma_mps, 3)
            );
        }
        let class = |c: Option<u32>| match c {
            Some(0) => "none",
            Some(1) => "light",
            Some(2) => "moderate",
            Some(3) => "severe",
            _ => "–",
        };
        let _ = writeln!(
            out,
            "\nIntensity (MIL-F-8785C, final vertical σ): estimate {}, reference {}.\n",
            class(t.estimate_intensity),
            class(t.reference_intensity)
        );
    }
    if let Some(n) = &t.note {
        let _ = writeln!(out, "{n}.\n");
    }
    image(
        &mut out,
        s,
        files::TURBULENCE_PNG,
        "moving sigma of the turbulence",
    );

    out.push_str("## Filter health\n\n");
    let h = &s.filter;
    let _ = writeln!(
        out,
        "{} steps, {} updates. NIS/dof {} (mean NIS {} over {} rows); {} % of the updates above the \
         χ² 95 % quantile (5 % expected). Status: converged {:.1} %, Pitot fused {:.1} %, INS fused \
         {:.1} %, input rejected {:.1} %, control stale {:.1} %; {} (re)initialisations; first \
         converged at {} s.\n",
        h.steps,
        h.updates,
        f(h.nis_per_dof, 2),
        f(h.nis_mean, 2),
        f(h.nis_dof_mean, 1),
        f(100.0 * h.share_above_chi2_95, 1),
        100.0 * h.status.converged,
        100.0 * h.status.pitot_fused,
        100.0 * h.status.ins_fused,
        100.0 * h.status.input_rejected,
        100.0 * h.status.control_stale,
        h.reinitialisations,
        opt(h.first_converged_s, 1)
    );
    image(&mut out, s, files::FILTER_PNG, "NIS and status bits");
    if let Some(c) = &s.wind_report_check {
        let _ = writeln!(
            out,
            "wind-stats' `/wind/report` ({:.0} s, {} full-window reports) against this report's own \
             average of the estimate: at most {:.3} kt and {:.2}° apart.\n",
            c.window_s, c.compared, c.max_speed_difference_kt, c.max_direction_difference_deg
        );
    }
    if !s.notes.is_empty() {
        out.push_str("## Notes\n\n");
        for n in &s.notes {
            let _ = writeln!(out, "- {n}");
        }
        out.push('\n');
    }
    out.push_str(
        "## Method\n\n\
         - Averages are exact time means of the piecewise-linear signals over the covered part of \
         each window; an interval longer than 0.1 s (or 2.5 sampling intervals of a slow topic) \
         is a gap and counts as uncovered; a window less than half covered is skipped.\n\
         - Spectra, turbulence and instantaneous errors use a common uniform grid at the slower \
         topic's rate (at most 20 Hz), each signal's cell means on it.\n\
         - An anemometer reference is shifted by its lag, estimated by cross-correlating the \
         along-wind component (±15 s); the truth is not shifted.\n\
         - Numbers are in `summary.json`, spectra in `spectra.json`.\n",
    );
    out
}
