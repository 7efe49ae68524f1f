//! The notch-filter configuration: the TOML schema, its validation, and the
//! shipped default (`notch.toml` next to this crate's manifest).
//!
//! Loading goes raw → validated: serde reads the file into `Raw*` structs that
//! mirror the TOML (unknown keys rejected), then `validate` checks every value
//! and builds a [`NotchConfig`] whose invariants the filter relies on. Every
//! rejection names the file (the `origin`), the key and the reason; nothing is
//! clamped silently.
//!
//! # Schema
//!
//! ```toml
//! nominal_rate_hz = 200.0   # required: IMU rate the coefficients are designed for (Hz)
//! rate_tolerance = 0.05     # optional (0.05): relative rate deviation absorbed without redesign
//! rate_window = 16          # optional (16): IMU intervals in the median rate estimate, 3..=64
//! source = "vehicle"        # optional ("config"): "vehicle" adds the lines of [vehicle]
//!                           # (the tracker's when the vehicle has no [rotor]); "tracker": the
//!                           # tracker's lines only (plus [[notch]])
//!
//! [[notch]]                 # optional, repeated: a notch at a fixed frequency
//! centre_hz = 50.0          # centre (Hz), 0 < centre_hz < nominal_rate_hz / 2
//! q = 4.0                   # centre / (-3 dB bandwidth); or instead:
//! # bandwidth_hz = 12.5     # -3 dB bandwidth (Hz), 0 < bandwidth_hz < nominal_rate_hz / 2
//! depth_db = -40.0          # optional: gain at the centre (dB, < 0); omitted = infinitely deep
//!
//! [lowpass]                 # optional: 2nd-order Butterworth low-pass
//! cutoff_hz = 40.0          # -3 dB cut-off (Hz), 0 < cutoff_hz < nominal_rate_hz / 2
//!
//! [vehicle]                 # required when source = "vehicle", forbidden otherwise
//! harmonics = [1, 2]        # multiples of the main-rotor 1/rev (rpm / 60) to notch
//! tail_harmonics = [1]      # optional ([]): multiples of the tail-rotor 1/rev (1/rev × ratio)
//! q = 4.0                   # width of every derived notch (or bandwidth_hz = ...)
//! depth_db = -40.0          # optional, as in [[notch]]
//!
//! [vehicle.follow]          # optional: derived notches follow the measured rotor speed
//! range = 0.15              # relative rpm band around the vehicle's main_rpm, 0 < range < 1
//! max_slew_rpm_per_s = 200.0  # rate limit of the retuning (rpm/s), > 0
//!
//! [tracker]                 # optional (every key has a default): the vibration-line tracker
//! enabled = true            # false: no tracker (source = "vehicle" then needs [rotor])
//! min_hz = 5.0              # lowest line it looks for (Hz), > 0
//! max_rate_fraction = 0.45  # highest line, as a fraction of the sample rate, < 0.5
//! count = 4                 # most notches it places, 1..=8
//! q = 4.0                   # width of its notches (or bandwidth_hz = ...)
//! # depth_db = -40.0        # optional, as in [[notch]]
//! margin_db = 10.0          # a line stands this far above the spectrum's median floor (dB), > 0
//! tonality_db = 10.0        # ... and this far above the spectrum 3–4 bins to either side (dB),
//!                           # > 0: a tone, not the broad hump of the aircraft's own motion
//! fft_size = 256            # samples per spectrum, a power of two in 64..=4096
//! hop = 16                  # samples between spectra, 7..=fft_size
//! confirm = 3               # spectra a line must be seen in before it gets a notch, >= 1
//! release_s = 3.0           # a notch whose line has not been seen for this long is removed (s)
//! search_s = 10.0           # no line within this time of the first sample: nothing to notch (s)
//! cross_check_tolerance = 0.05 # a measured line farther than this (relative) from every
//!                           # notch is a mismatch (warned), 0 < x < 0.5
//! ```
//!
//! Each key is documented on the raw struct field that reads it.

use std::path::Path;

use serde::Deserialize;

/// The shipped default configuration (for the default vehicle, the Yamaha R-50).
pub const DEFAULT_CONFIG_TOML: &str = include_str!("../notch.toml");

/// Name used as the origin of [`DEFAULT_CONFIG_TOML`] in error messages.
pub const DEFAULT_CONFIG_ORIGIN: &str = "built-in notch.toml";

/// Most IMU intervals the rate estimate may use (`rate_window`).
pub const MAX_RATE_WINDOW: usize = 64;

/// Fewest IMU intervals the rate estimate may use: a median needs a majority.
pub const MIN_RATE_WINDOW: usize = 3;

const DEFAULT_RATE_TOLERANCE: f64 = 0.05;
const DEFAULT_RATE_WINDOW: usize = 16;

/// Why a configuration was rejected: heliwind's common config error, which names
/// the file, the key (a dotted TOML path such as `notch[1].centre_hz`) and the reason.
pub use heliwind_shared::config::ConfigError;

// ---------------------------------------------------------------- raw (TOML) --

/// The file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    /// IMU sample rate (Hz) the coefficients are designed for; finite, > 0.
    nominal_rate_hz: f64,
    /// Relative deviation of the measured rate from the design rate that is
    /// absorbed without redesign; finite, 0 < x < 0.5. Default 0.05.
    #[serde(default = "default_rate_tolerance")]
    rate_tolerance: f64,
    /// Number of IMU intervals whose median is the measured rate; 3..=64.
    /// Default 16 (80 ms at 200 Hz).
    #[serde(default = "default_rate_window")]
    rate_window: usize,
    /// Where the rotor lines come from: `"config"` (only `[[notch]]`) or
    /// `"vehicle"` (`[[notch]]` plus the lines of `[vehicle]`). Default `"config"`.
    #[serde(default)]
    source: RawSource,
    /// Fixed-frequency notches, in cascade order.
    #[serde(default)]
    notch: Vec<RawNotch>,
    /// Optional low-pass section.
    lowpass: Option<RawLowpass>,
    /// Notches derived from the vehicle's `[rotor]` table.
    vehicle: Option<RawVehicle>,
    /// The vibration-line tracker (defaults when absent).
    #[serde(default)]
    tracker: RawTracker,
}

fn default_rate_tolerance() -> f64 {
    DEFAULT_RATE_TOLERANCE
}

fn default_rate_window() -> usize {
    DEFAULT_RATE_WINDOW
}

#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
enum RawSource {
    #[default]
    Config,
    Vehicle,
    Tracker,
}

/// One `[[notch]]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawNotch {
    /// Centre frequency (Hz); 0 < x < nominal_rate_hz / 2.
    centre_hz: f64,
    /// Quality factor: centre_hz / (-3 dB bandwidth); > 0. Exclusive with `bandwidth_hz`.
    q: Option<f64>,
    /// -3 dB bandwidth (Hz); 0 < x < nominal_rate_hz / 2. Exclusive with `q`.
    bandwidth_hz: Option<f64>,
    /// Gain at the centre (dB); finite, < 0. Omitted: an infinitely deep notch.
    depth_db: Option<f64>,
}

/// The `[lowpass]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLowpass {
    /// -3 dB cut-off of the 2nd-order Butterworth (Hz); 0 < x < nominal_rate_hz / 2.
    cutoff_hz: f64,
}

/// The `[vehicle]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVehicle {
    /// Multiples of the main-rotor 1/rev (main_rpm / 60) to notch, each ≥ 1,
    /// no repeats. For an N-bladed rotor N/rev is the blade-passage line.
    harmonics: Vec<u32>,
    /// Multiples of the tail-rotor 1/rev (main 1/rev × tail_gear_ratio), each ≥ 1,
    /// no repeats. Default: none.
    #[serde(default)]
    tail_harmonics: Vec<u32>,
    /// Quality factor of every derived notch; > 0. Exclusive with `bandwidth_hz`.
    q: Option<f64>,
    /// -3 dB bandwidth of every derived notch (Hz); > 0. Exclusive with `q`.
    bandwidth_hz: Option<f64>,
    /// Gain at the centre of every derived notch (dB); finite, < 0. Omitted: infinitely deep.
    depth_db: Option<f64>,
    /// Optional rotor-speed following.
    follow: Option<RawFollow>,
}

/// The `[vehicle.follow]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFollow {
    /// Half-width of the accepted rpm band, relative to the vehicle's main_rpm:
    /// a measured rpm is clamped into main_rpm × [1 − range, 1 + range]; 0 < x < 1.
    range: f64,
    /// Largest rate of change of the rpm the notches are tuned to (rpm/s); > 0.
    max_slew_rpm_per_s: f64,
}

/// The `[tracker]` table; every key has a default (the shipped values).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawTracker {
    /// Whether the tracker runs at all. Default true.
    enabled: bool,
    /// Lowest line frequency looked for (Hz); finite, > 0. Default 5.
    min_hz: f64,
    /// Highest line frequency looked for, as a fraction of the sample rate; 0 < x < 0.5.
    /// Default 0.45.
    max_rate_fraction: f64,
    /// Most notches the tracker places; 1..=8. Default 4.
    count: usize,
    /// Quality factor of its notches; > 0. Exclusive with `bandwidth_hz`. Default 4.
    q: Option<f64>,
    /// -3 dB bandwidth of its notches (Hz); > 0. Exclusive with `q`.
    bandwidth_hz: Option<f64>,
    /// Gain at the centre of its notches (dB); finite, < 0. Omitted: infinitely deep.
    depth_db: Option<f64>,
    /// How far above the median floor of the spectrum a line must stand (dB); > 0. Default 10.
    margin_db: f64,
    /// How far a line must stand above the spectrum 3 and 4 bins to either side of it (dB):
    /// the main lobe of a tone under the Hann window is 2 bins wide and its side lobes are
    /// 31 dB down, while the broad low-frequency hump of the aircraft's own motion (or
    /// turbulence) is within a few dB over that span. > 0. Default 10.
    tonality_db: f64,
    /// Samples per spectrum; a power of two in 64..=4096. Default 256.
    fft_size: usize,
    /// Samples between two spectra; 7..=fft_size. Default 16.
    hop: usize,
    /// Consecutive spectra a line must be seen in before it gets a notch; >= 1. Default 3.
    confirm: u32,
    /// Time after which a notch whose line is no longer seen is removed (s); > 0. Default 3.
    release_s: f64,
    /// Time from the first sample after which a search that found nothing ends (s); > 0.
    /// Default 10.
    search_s: f64,
    /// Relative distance beyond which a measured line counts as far from a notch;
    /// 0 < x < 0.5. Default 0.05.
    cross_check_tolerance: f64,
}

impl Default for RawTracker {
    fn default() -> Self {
        Self {
            enabled: true,
            min_hz: 5.0,
            max_rate_fraction: 0.45,
            count: 4,
            q: None,
            bandwidth_hz: None,
            depth_db: None,
            margin_db: 10.0,
            tonality_db: 10.0,
            fft_size: 256,
            hop: 16,
            confirm: 3,
            release_s: 3.0,
            search_s: 10.0,
            cross_check_tolerance: 0.05,
        }
    }
}

/// Default quality factor of the tracker's notches (as the shipped rotor notches).
const DEFAULT_TRACKER_Q: f64 = 4.0;

/// Most notches the tracker may place (the lines a `NotchStatus` reports).
pub const MAX_TRACKED_LINES: usize = heliwind_shared::messages::NOTCH_STATUS_LINES;

// ------------------------------------------------------------------ validated --

/// Width of a notch: what the -3 dB bandwidth is tied to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Width {
    /// Constant quality factor: bandwidth = centre / Q (the band scales with the centre).
    Q(f64),
    /// Constant -3 dB bandwidth (Hz).
    BandwidthHz(f64),
}

impl Width {
    /// The -3 dB bandwidth (Hz) of a notch centred at `centre_hz`.
    pub fn bandwidth_hz(self, centre_hz: f64) -> f64 {
        match self {
            Self::Q(q) => centre_hz / q,
            Self::BandwidthHz(bw) => bw,
        }
    }
}

/// A fixed-frequency notch (`[[notch]]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NotchSpec {
    /// Centre frequency (Hz).
    pub centre_hz: f64,
    /// Width.
    pub width: Width,
    /// Gain at the centre (dB); `None` = infinitely deep.
    pub depth_db: Option<f64>,
}

/// The low-pass section (`[lowpass]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowpassSpec {
    /// -3 dB cut-off (Hz).
    pub cutoff_hz: f64,
}

/// Rotor-speed following (`[vehicle.follow]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowSpec {
    /// Half-width of the accepted rpm band relative to the vehicle's main_rpm.
    pub range: f64,
    /// Rate limit of the retuning (rpm/s).
    pub max_slew_rpm_per_s: f64,
}

/// Notches derived from the vehicle's rotor (`[vehicle]`).
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleSpec {
    /// Multiples of the main-rotor 1/rev.
    pub harmonics: Vec<u32>,
    /// Multiples of the tail-rotor 1/rev.
    pub tail_harmonics: Vec<u32>,
    /// Width of every derived notch.
    pub width: Width,
    /// Gain at the centre (dB); `None` = infinitely deep.
    pub depth_db: Option<f64>,
    /// Rotor-speed following, if enabled.
    pub follow: Option<FollowSpec>,
}

/// The vibration-line tracker (`[tracker]`), see [`crate::tracker`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerSpec {
    /// Lowest line frequency looked for (Hz).
    pub min_hz: f64,
    /// Highest line frequency looked for, as a fraction of the sample rate.
    pub max_rate_fraction: f64,
    /// Most notches placed.
    pub count: usize,
    /// Width of its notches.
    pub width: Width,
    /// Gain at the centre (dB); `None` = infinitely deep.
    pub depth_db: Option<f64>,
    /// Margin of a line above the median floor of the spectrum (dB).
    pub margin_db: f64,
    /// Margin of a line above the spectrum 3–4 bins to either side (dB).
    pub tonality_db: f64,
    /// Samples per spectrum (a power of two).
    pub fft_size: usize,
    /// Samples between two spectra.
    pub hop: usize,
    /// Consecutive spectra before a line gets a notch.
    pub confirm: u32,
    /// A notch whose line is not seen for this long is removed (s).
    pub release_s: f64,
    /// A search that found nothing ends this long after the first sample (s).
    pub search_s: f64,
    /// Relative distance beyond which a measured line is far from a notch.
    pub cross_check_tolerance: f64,
}

/// Where the notches of the rotor lines come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// Only `[[notch]]` (and `[lowpass]`).
    Config,
    /// `[vehicle]`: the lines of the vehicle's `[rotor]`, or the tracker's without one.
    Vehicle,
    /// The tracker's lines (plus `[[notch]]`).
    Tracker,
}

/// A validated notch-filter configuration.
///
/// The fields are private so that every value has passed validation: build one
/// with [`from_toml_str`], [`NotchConfig::load`] or [`NotchConfig::shipped_default`].
#[derive(Debug, Clone, PartialEq)]
pub struct NotchConfig {
    origin: String,
    nominal_rate_hz: f64,
    rate_tolerance: f64,
    rate_window: usize,
    notches: Vec<NotchSpec>,
    lowpass: Option<LowpassSpec>,
    vehicle: Option<VehicleSpec>,
    source: Source,
    tracker: Option<TrackerSpec>,
}

impl NotchConfig {
    /// Parses and validates TOML text; `origin` names it in error messages.
    ///
    /// # Errors
    /// [`ConfigError::Parse`] for text that is not the schema (including unknown
    /// keys), [`ConfigError::Invalid`] for a value out of range.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        from_toml_str(text, origin)
    }

    /// Reads, parses and validates a file.
    ///
    /// # Errors
    /// As [`NotchConfig::from_toml_str`], plus [`ConfigError::Io`].
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let raw: RawConfig = heliwind_shared::config::load_toml(path)?;
        validate(raw, &path.display().to_string())
    }

    /// The shipped default ([`DEFAULT_CONFIG_TOML`]).
    ///
    /// # Errors
    /// Only if the shipped file were broken (a test makes sure it is not).
    pub fn shipped_default() -> Result<Self, ConfigError> {
        from_toml_str(DEFAULT_CONFIG_TOML, DEFAULT_CONFIG_ORIGIN)
    }

    /// The configuration of fixed notches `(centre Hz, Q)` designed for `nominal_rate_hz`, as
    /// TOML text (`source = "config"`, the default rate tolerance and window), checked to load:
    /// what `heliwind vibe` recommends. The text is the notch filter's own format, written here
    /// so that the file and its loader cannot drift apart.
    ///
    /// # Errors
    /// As [`NotchConfig::from_toml_str`]: a centre at or above Nyquist, a Q that is not positive.
    pub fn recommended_toml(
        nominal_rate_hz: f64,
        notches: &[(f64, f64)],
    ) -> Result<String, ConfigError> {
        use std::fmt::Write as _;
        let mut t = format!(
            "nominal_rate_hz = {nominal_rate_hz:?}\nrate_tolerance = {DEFAULT_RATE_TOLERANCE:?}\n\
             rate_window = {DEFAULT_RATE_WINDOW}\nsource = \"config\"\n"
        );
        for (centre_hz, q) in notches {
            let _ = write!(t, "\n[[notch]]\ncentre_hz = {centre_hz:?}\nq = {q:?}\n");
        }
        from_toml_str(&t, "the recommended notch configuration")?;
        Ok(t)
    }

    /// The file's configuration, or the shipped default without one.
    ///
    /// # Errors
    /// As [`NotchConfig::load`].
    pub fn load_or_default(path: Option<&Path>) -> Result<Self, ConfigError> {
        path.map_or_else(Self::shipped_default, Self::load)
    }

    /// Where the config came from (file name), for messages.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// IMU rate (Hz) the coefficients are designed for at start.
    pub fn nominal_rate_hz(&self) -> f64 {
        self.nominal_rate_hz
    }

    /// Relative rate deviation absorbed without redesign.
    pub fn rate_tolerance(&self) -> f64 {
        self.rate_tolerance
    }

    /// IMU intervals in the median rate estimate.
    pub fn rate_window(&self) -> usize {
        self.rate_window
    }

    /// Fixed-frequency notches, in cascade order.
    pub fn notches(&self) -> &[NotchSpec] {
        &self.notches
    }

    /// The low-pass section, if any.
    pub fn lowpass(&self) -> Option<&LowpassSpec> {
        self.lowpass.as_ref()
    }

    /// The vehicle-derived notches, present exactly when `source = "vehicle"`.
    pub fn vehicle(&self) -> Option<&VehicleSpec> {
        self.vehicle.as_ref()
    }

    /// Where the rotor-line notches come from.
    pub fn source(&self) -> Source {
        self.source
    }

    /// The line tracker, unless `[tracker] enabled = false`.
    pub fn tracker(&self) -> Option<&TrackerSpec> {
        self.tracker.as_ref()
    }
}

/// Parses and validates TOML text; `origin` names it in error messages.
///
/// # Errors
/// [`ConfigError::Parse`] for text that is not the schema (including unknown
/// keys), [`ConfigError::Invalid`] for a value out of range.
pub fn from_toml_str(text: &str, origin: &str) -> Result<NotchConfig, ConfigError> {
    let raw: RawConfig = heliwind_shared::config::parse_toml(text, origin)?;
    validate(raw, origin)
}

/// Checks that `value` is a finite number greater than zero.
fn positive(origin: &str, key: &str, value: f64) -> Result<f64, ConfigError> {
    if !value.is_finite() {
        return Err(ConfigError::invalid(
            origin,
            key,
            format!("must be a finite number, got {value}"),
        ));
    }
    if value <= 0.0 {
        return Err(ConfigError::invalid(
            origin,
            key,
            format!("must be > 0, got {value}"),
        ));
    }
    Ok(value)
}

/// Checks a frequency against the Nyquist frequency of the nominal rate.
fn below_nyquist(
    origin: &str,
    key: &str,
    value_hz: f64,
    nyquist_hz: f64,
) -> Result<f64, ConfigError> {
    let value_hz = positive(origin, key, value_hz)?;
    if value_hz >= nyquist_hz {
        return Err(ConfigError::invalid(
            origin,
            key,
            format!(
                "{value_hz} Hz is at or above the Nyquist frequency {nyquist_hz} Hz \
                 (half of nominal_rate_hz)"
            ),
        ));
    }
    Ok(value_hz)
}

/// Exactly one of `q` / `bandwidth_hz`, each positive and finite.
fn width(
    origin: &str,
    prefix: &str,
    q: Option<f64>,
    bandwidth_hz: Option<f64>,
) -> Result<Width, ConfigError> {
    match (q, bandwidth_hz) {
        (Some(q), None) => Ok(Width::Q(positive(origin, &format!("{prefix}.q"), q)?)),
        (None, Some(bw)) => Ok(Width::BandwidthHz(positive(
            origin,
            &format!("{prefix}.bandwidth_hz"),
            bw,
        )?)),
        (Some(_), Some(_)) => Err(ConfigError::invalid(
            origin,
            format!("{prefix}.bandwidth_hz"),
            "give either q or bandwidth_hz, not both",
        )),
        (None, None) => Err(ConfigError::invalid(
            origin,
            format!("{prefix}.q"),
            "missing: give q or bandwidth_hz",
        )),
    }
}

/// A notch depth: finite and below 0 dB.
fn depth(origin: &str, key: &str, depth_db: Option<f64>) -> Result<Option<f64>, ConfigError> {
    let Some(db) = depth_db else {
        return Ok(None);
    };
    if !db.is_finite() {
        return Err(ConfigError::invalid(
            origin,
            key,
            format!("must be a finite number, got {db} (omit it for an infinitely deep notch)"),
        ));
    }
    if db >= 0.0 {
        return Err(ConfigError::invalid(
            origin,
            key,
            format!("must be < 0 dB (a gain below 1 at the centre), got {db}"),
        ));
    }
    Ok(Some(db))
}

/// A list of harmonics: each ≥ 1, no repeats.
fn harmonics(origin: &str, key: &str, list: &[u32]) -> Result<Vec<u32>, ConfigError> {
    for (i, &h) in list.iter().enumerate() {
        if h == 0 {
            return Err(ConfigError::invalid(
                origin,
                key,
                "harmonic 0 is DC, not a rotor line",
            ));
        }
        if list.iter().take(i).any(|&other| other == h) {
            return Err(ConfigError::invalid(
                origin,
                key,
                format!("harmonic {h} is listed twice"),
            ));
        }
    }
    Ok(list.to_vec())
}

fn validate(raw: RawConfig, origin: &str) -> Result<NotchConfig, ConfigError> {
    let nominal_rate_hz = positive(origin, "nominal_rate_hz", raw.nominal_rate_hz)?;
    let nyquist_hz = nominal_rate_hz / 2.0;

    let rate_tolerance = raw.rate_tolerance;
    if !(rate_tolerance.is_finite() && rate_tolerance > 0.0 && rate_tolerance < 0.5) {
        return Err(ConfigError::invalid(
            origin,
            "rate_tolerance",
            format!("must be a finite number with 0 < rate_tolerance < 0.5, got {rate_tolerance}"),
        ));
    }
    if !(MIN_RATE_WINDOW..=MAX_RATE_WINDOW).contains(&raw.rate_window) {
        return Err(ConfigError::invalid(
            origin,
            "rate_window",
            format!(
                "must be in {MIN_RATE_WINDOW}..={MAX_RATE_WINDOW} intervals, got {}",
                raw.rate_window
            ),
        ));
    }

    let mut notches = Vec::with_capacity(raw.notch.len());
    for (i, n) in raw.notch.iter().enumerate() {
        let prefix = format!("notch[{i}]");
        let centre_hz = below_nyquist(
            origin,
            &format!("{prefix}.centre_hz"),
            n.centre_hz,
            nyquist_hz,
        )?;
        let width = width(origin, &prefix, n.q, n.bandwidth_hz)?;
        let width_key = match width {
            Width::Q(_) => format!("{prefix}.q"),
            Width::BandwidthHz(_) => format!("{prefix}.bandwidth_hz"),
        };
        let bandwidth_hz = width.bandwidth_hz(centre_hz);
        if bandwidth_hz >= nyquist_hz {
            return Err(ConfigError::invalid(
                origin,
                width_key,
                format!(
                    "the -3 dB bandwidth {bandwidth_hz} Hz must be below the Nyquist \
                     frequency {nyquist_hz} Hz"
                ),
            ));
        }
        let depth_db = depth(origin, &format!("{prefix}.depth_db"), n.depth_db)?;
        notches.push(NotchSpec {
            centre_hz,
            width,
            depth_db,
        });
    }

    let lowpass = match &raw.lowpass {
        Some(lp) => Some(LowpassSpec {
            cutoff_hz: below_nyquist(origin, "lowpass.cutoff_hz", lp.cutoff_hz, nyquist_hz)?,
        }),
        None => None,
    };

    let tracker = validate_tracker(&raw.tracker, origin, nominal_rate_hz)?;
    let vehicle = match (raw.source, &raw.vehicle) {
        (RawSource::Vehicle, Some(v)) => Some(validate_vehicle(v, origin)?),
        (RawSource::Vehicle, None) => {
            return Err(ConfigError::invalid(
                origin,
                "vehicle",
                "missing: source = \"vehicle\" needs a [vehicle] table",
            ));
        }
        (RawSource::Config | RawSource::Tracker, Some(_)) => {
            return Err(ConfigError::invalid(
                origin,
                "source",
                "a [vehicle] table is present but source is not \"vehicle\": \
                 set source = \"vehicle\" or remove [vehicle]",
            ));
        }
        (RawSource::Config | RawSource::Tracker, None) => None,
    };
    let source = match raw.source {
        RawSource::Config => Source::Config,
        RawSource::Vehicle => Source::Vehicle,
        RawSource::Tracker => Source::Tracker,
    };
    if source == Source::Tracker && tracker.is_none() {
        return Err(ConfigError::invalid(
            origin,
            "tracker.enabled",
            "source = \"tracker\" needs the tracker: remove enabled = false",
        ));
    }

    if notches.is_empty() && lowpass.is_none() && vehicle.is_none() && source != Source::Tracker {
        return Err(ConfigError::invalid(
            origin,
            "notch",
            "the config defines no section: give [[notch]], [lowpass], source = \"vehicle\" \
             or source = \"tracker\"",
        ));
    }

    Ok(NotchConfig {
        origin: origin.to_owned(),
        nominal_rate_hz,
        rate_tolerance,
        rate_window: raw.rate_window,
        notches,
        lowpass,
        vehicle,
        source,
        tracker,
    })
}

fn validate_tracker(
    t: &RawTracker,
    origin: &str,
    nominal_rate_hz: f64,
) -> Result<Option<TrackerSpec>, ConfigError> {
    if !t.enabled {
        return Ok(None);
    }
    let min_hz = positive(origin, "tracker.min_hz", t.min_hz)?;
    let fraction = t.max_rate_fraction;
    if !(fraction.is_finite() && fraction > 0.0 && fraction < 0.5) {
        return Err(ConfigError::invalid(
            origin,
            "tracker.max_rate_fraction",
            format!("must be a finite number with 0 < x < 0.5 (Nyquist), got {fraction}"),
        ));
    }
    if !(1..=MAX_TRACKED_LINES).contains(&t.count) {
        return Err(ConfigError::invalid(
            origin,
            "tracker.count",
            format!("must be in 1..={MAX_TRACKED_LINES}, got {}", t.count),
        ));
    }
    if min_hz >= fraction * nominal_rate_hz {
        return Err(ConfigError::invalid(
            origin,
            "tracker.min_hz",
            format!(
                "{min_hz} Hz is not below the top of the band, max_rate_fraction x \
                 nominal_rate_hz = {} Hz",
                fraction * nominal_rate_hz
            ),
        ));
    }
    let width = match (t.q, t.bandwidth_hz) {
        (None, None) => Width::Q(DEFAULT_TRACKER_Q),
        (q, bw) => width(origin, "tracker", q, bw)?,
    };
    let depth_db = depth(origin, "tracker.depth_db", t.depth_db)?;
    let margin_db = positive(origin, "tracker.margin_db", t.margin_db)?;
    if !(t.fft_size.is_power_of_two() && (64..=4096).contains(&t.fft_size)) {
        return Err(ConfigError::invalid(
            origin,
            "tracker.fft_size",
            format!("must be a power of two in 64..=4096, got {}", t.fft_size),
        ));
    }
    if !(7..=t.fft_size).contains(&t.hop) {
        return Err(ConfigError::invalid(
            origin,
            "tracker.hop",
            format!(
                "must be in 7..=fft_size ({}) samples (one channel's spectrum per sample), got {}",
                t.fft_size, t.hop
            ),
        ));
    }
    if t.confirm == 0 {
        return Err(ConfigError::invalid(
            origin,
            "tracker.confirm",
            "must be >= 1 spectrum",
        ));
    }
    let tolerance = t.cross_check_tolerance;
    if !(tolerance.is_finite() && tolerance > 0.0 && tolerance < 0.5) {
        return Err(ConfigError::invalid(
            origin,
            "tracker.cross_check_tolerance",
            format!("must be a finite number with 0 < x < 0.5, got {tolerance}"),
        ));
    }
    Ok(Some(TrackerSpec {
        min_hz,
        max_rate_fraction: fraction,
        count: t.count,
        width,
        depth_db,
        margin_db,
        tonality_db: positive(origin, "tracker.tonality_db", t.tonality_db)?,
        fft_size: t.fft_size,
        hop: t.hop,
        confirm: t.confirm,
        release_s: positive(origin, "tracker.release_s", t.release_s)?,
        search_s: positive(origin, "tracker.search_s", t.search_s)?,
        cross_check_tolerance: tolerance,
    }))
}

fn validate_vehicle(v: &RawVehicle, origin: &str) -> Result<VehicleSpec, ConfigError> {
    let harmonics_main = harmonics(origin, "vehicle.harmonics", &v.harmonics)?;
    let tail_harmonics = harmonics(origin, "vehicle.tail_harmonics", &v.tail_harmonics)?;
    if harmonics_main.is_empty() && tail_harmonics.is_empty() {
        return Err(ConfigError::invalid(
            origin,
            "vehicle.harmonics",
            "no line selected: list at least one harmonic",
        ));
    }
    let width = width(origin, "vehicle", v.q, v.bandwidth_hz)?;
    let depth_db = depth(origin, "vehicle.depth_db", v.depth_db)?;
    let follow = match &v.follow {
        Some(f) => {
            if !(f.range.is_finite() && f.range > 0.0 && f.range < 1.0) {
                return Err(ConfigError::invalid(
                    origin,
                    "vehicle.follow.range",
                    format!(
                        "must be a finite number with 0 < range < 1, got {}",
                        f.range
                    ),
                ));
            }
            Some(FollowSpec {
                range: f.range,
                max_slew_rpm_per_s: positive(
                    origin,
                    "vehicle.follow.max_slew_rpm_per_s",
                    f.max_slew_rpm_per_s,
                )?,
            })
        }
        None => None,
    };
    Ok(VehicleSpec {
        harmonics: harmonics_main,
        tail_harmonics,
        width,
        depth_db,
        follow,
    })
}
