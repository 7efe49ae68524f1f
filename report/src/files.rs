//! Every file name `heliwind report` and `heliwind vibe` write, in one place.

/// Every number.
pub const SUMMARY_JSON: &str = "summary.json";
/// The report in words.
pub const REPORT_MD: &str = "report.md";
/// The spectra behind the frequency plots.
pub const SPECTRA_JSON: &str = "spectra.json";
/// Two logs side by side (`heliwind report LOG --compare OTHER`).
pub const COMPARISON_JSON: &str = "comparison.json";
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
/// `heliwind identify --plots`: the responses to U_w, V_w and W_w, flight against the
/// identified model (Figs. 8–10).
pub const GUST_RESPONSES_PNG: [&str; 3] = [
    "gust_responses_u.png",
    "gust_responses_v.png",
    "gust_responses_w.png",
];
/// The vibration survey's spectra.
pub const VIBE_PNG: &str = "vibe_spectra.png";
/// The notch configuration the survey recommends.
pub const NOTCH_TOML: &str = "notch.toml";
/// The survey's JSON summary.
pub const VIBE_JSON: &str = "vibe.json";

/// The image format of the plots. The names above are the PNG ones; an SVG plot has the same
/// name with `.svg`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlotFormat {
    /// Raster, 1000×750 at most (the default).
    #[default]
    Png,
    /// Vector: scales to any size, text stays text.
    Svg,
}

impl PlotFormat {
    /// `png` or `svg`.
    ///
    /// # Errors
    /// Any other word, in a message that names the choices.
    pub fn parse(word: &str) -> Result<Self, String> {
        match word {
            "png" => Ok(PlotFormat::Png),
            "svg" => Ok(PlotFormat::Svg),
            other => Err(format!("--format {other}: the plots are `png` or `svg`")),
        }
    }

    /// The name of the plot `png_name` (one of the `*_PNG` names) in this format.
    pub fn name(self, png_name: &str) -> String {
        match self {
            PlotFormat::Png => png_name.to_owned(),
            PlotFormat::Svg => {
                let stem = png_name.strip_suffix(".png").unwrap_or(png_name);
                format!("{stem}.svg")
            }
        }
    }
}

/// The report's plots (PNG names).
const REPORT_PLOTS: [&str; 7] = [
    WIND_TIME_PNG,
    SPECTRA_NED_PNG,
    SPECTRA_BODY_PNG,
    SUSTAINED_PNG,
    TURBULENCE_PNG,
    FILTER_PNG,
    DIAL_PNG,
];

/// Every file the report may write into its folder with plots in `format` (the command refuses
/// a folder where one of them is its input).
pub fn report(format: PlotFormat) -> Vec<String> {
    [SUMMARY_JSON, REPORT_MD, SPECTRA_JSON, COMPARISON_JSON]
        .map(str::to_owned)
        .into_iter()
        .chain(REPORT_PLOTS.map(|p| format.name(p)))
        .collect()
}

/// Every file the survey may write into its folder with its plot in `format`.
pub fn vibe(format: PlotFormat) -> Vec<String> {
    vec![
        format.name(VIBE_PNG),
        NOTCH_TOML.to_owned(),
        VIBE_JSON.to_owned(),
    ]
}
