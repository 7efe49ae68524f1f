//! Every file name `heliwind report` and `heliwind vibe` write, in one place.

/// Every number.
pub const SUMMARY_JSON: &str = "summary.json";
/// The report in words.
pub const REPORT_MD: &str = "report.md";
/// The spectra behind the frequency plots.
pub const SPECTRA_JSON: &str = "spectra.json";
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
/// The vibration survey's spectra.
pub const VIBE_PNG: &str = "vibe_spectra.png";
/// The notch configuration the survey recommends.
pub const NOTCH_TOML: &str = "notch.toml";
/// The survey's JSON summary.
pub const VIBE_JSON: &str = "vibe.json";

/// Every file the report may write into its folder (the command refuses a folder where one of
/// them is its input).
pub const REPORT: [&str; 10] = [
    SUMMARY_JSON,
    REPORT_MD,
    SPECTRA_JSON,
    WIND_TIME_PNG,
    SPECTRA_NED_PNG,
    SPECTRA_BODY_PNG,
    SUSTAINED_PNG,
    TURBULENCE_PNG,
    FILTER_PNG,
    DIAL_PNG,
];

/// Every file the survey may write into its folder.
pub const VIBE: [&str; 3] = [VIBE_PNG, NOTCH_TOML, VIBE_JSON];
