//! Rotor-vibration notch filter: cascaded second-order sections on the six IMU
//! channels (gyro x y z, accelerometer x y z), with the design rate following
//! the IMU timestamps and optional rotor-speed following.
//!
//! The paper (practical notes; `method.md` §5) filters the IMU with notches at
//! the rotor lines found by a vibration survey before the UKF sees it; it gives
//! no equations for them. The ones used here:
//!
//! **Notch** (one section). The analog prototype, with Ω0 the centre and `g`
//! the gain at the centre (`g = 0`: infinitely deep; `g = 10^(depth_db/20)`),
//!
//! ```text
//!          s² + g (Ω0/Qa) s + Ω0²
//! H(s) =  ------------------------
//!          s² +   (Ω0/Qa) s + Ω0²
//! ```
//!
//! is mapped to z by the bilinear transform `s = (1 − z⁻¹)/(1 + z⁻¹)`, with the
//! centre *and* both −3 dB edges of the infinitely deep notch prewarped
//! (`Ω = tan(π f / fs)`). With `ω0 = 2π f0/fs`, `Δω = 2π BW/fs` (BW the −3 dB
//! bandwidth in Hz) and `β = tan(Δω/2)`:
//!
//! ```text
//! b0 = (1 + gβ)/(1 + β)   b1 = −2 cos ω0/(1 + β)   b2 = (1 − gβ)/(1 + β)
//!                         a1 = −2 cos ω0/(1 + β)   a2 = (1 − β)/(1 + β)
//! ```
//!
//! (Orfanidis, *Introduction to Signal Processing*, Eqs. 11.3.4–11.3.7; for
//! `g = 0` it is scipy's `iirnotch(f0, f0/BW, fs)` term for term). The analog
//! quality factor this corresponds to is `Qa = Ω0 (1 + Ω0²)⁻¹ / β`, which tends to
//! `Q = f0/BW` for `f0 ≪ fs`; the digital filter's −3 dB edges are exactly BW
//! apart. The denominator does not depend on `g`, so a finite-depth notch has the
//! poles of the infinitely deep one of the same width. DC and Nyquist gain are 1.
//!
//! **Low-pass**: 2nd-order Butterworth `H(s) = Ωc²/(s² + √2 Ωc s + Ωc²)` by the
//! bilinear transform prewarped at the cut-off (scipy's `butter(2, fc, fs=fs)`).
//!
//! **Form**: each section runs the transposed direct form II
//! `y = b0 x + s1; s1 ← b1 x − a1 y + s2; s2 ← b2 x − a2 y`, one state pair per
//! section and channel; the coefficients are shared by the six channels.
//!
//! **Sample rate**: the coefficients are designed for the configured nominal
//! rate. Every sample's `t_ns` adds an interval to a window of `rate_window`
//! intervals; once the window is full, its median is the measured rate. When
//! that differs from the design rate by more than `rate_tolerance` (relative),
//! every section is redesigned at the measured rate (same frequencies in Hz),
//! the window restarts, the channels are re-initialised (below) and
//! [`Counters::rate_changes`] counts it. A single late or dropped sample, or
//! jitter within the tolerance, changes nothing. A sample whose `t_ns` is not
//! after the previous one adds no interval and is counted in
//! [`Counters::timestamp_faults`]. A section that the measured rate cannot
//! represent (frequency or bandwidth at or above the new Nyquist frequency) is
//! bypassed (unity gain) until a later rate allows it again.
//!
//! **Non-finite samples**: a NaN or ±Inf input on a channel (or a finite input
//! whose output overflows) is not fed to the sections. That channel outputs its
//! *last good output* (0.0 if it never had one), the event is counted in
//! [`Counters::nan_resets`], and its state is reset: the next finite input `x`
//! re-initialises every section of that channel to its DC steady state at `x`
//! (as scipy's `lfilter_zi`·x), so the output restarts at `x` without a
//! start-up transient and the notches settle within a few time constants. The
//! very first sample initialises the same way. The other channels go on.
//!
//! **Rotor following**: sections derived from the vehicle's rotor with
//! `[vehicle.follow]` configured retune to a measured main-rotor speed given by
//! [`NotchFilter::set_rotor_rpm`]; see there.
//!
//! **Line tracking** ([`crate::tracker`]): the raw input also feeds a running spectrum.
//! Where nobody said where the lines are (`source = "vehicle"` with a vehicle without
//! `[rotor]`, or `source = "tracker"`), the filter has `count` *tracked* sections, bypassed
//! until the tracker confirms a line; each confirmed line (not already covered by a
//! `[[notch]]`) gets one, which follows the line as it drifts and is bypassed again when the
//! line is released. Until the first line is confirmed the filter is *searching*
//! ([`VibrationStatus`]); a search that finds nothing within `search_s` ends ("none found").
//! Where the lines are known, the tracker only cross-checks: a confirmed line farther than
//! `cross_check_tolerance` (relative, at least one FFT bin) from every notch in use is a
//! *mismatch*. Retuning moves the state's steady-state part as rotor following does.
//!
//! After [`NotchFilter::new`] nothing here allocates, fails or panics.

use heliwind_shared::messages::{NOTCH_STATUS_LINES, notch_status};
use heliwind_shared::vehicle::Rotor;

use crate::config::{
    ConfigError, FollowSpec, MAX_RATE_WINDOW, MAX_TRACKED_LINES, NotchConfig, Source, Width,
};
use crate::tracker::{Line, Tracker};

/// Channels per sample: gyro x y z (rad/s), then accelerometer x y z (m/s²).
pub const CHANNELS: usize = 6;

/// Why a section could not be designed at a given sample rate.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// The sample rate is not a positive finite number.
    #[error("sample rate {sample_rate_hz} Hz is not a positive finite number")]
    SampleRate {
        /// The rate (Hz).
        sample_rate_hz: f64,
    },
    /// A centre or cut-off frequency outside (0, Nyquist).
    #[error(
        "frequency {frequency_hz} Hz is not inside (0, {nyquist_hz} Hz), the band below Nyquist"
    )]
    OutsideNyquist {
        /// The frequency (Hz).
        frequency_hz: f64,
        /// Half the sample rate (Hz).
        nyquist_hz: f64,
    },
    /// A −3 dB bandwidth outside (0, Nyquist).
    #[error("-3 dB bandwidth {bandwidth_hz} Hz is not inside (0, {nyquist_hz} Hz)")]
    Bandwidth {
        /// The bandwidth (Hz).
        bandwidth_hz: f64,
        /// Half the sample rate (Hz).
        nyquist_hz: f64,
    },
    /// A centre gain outside [0, 1).
    #[error("gain at the centre {depth_gain} is not in [0, 1)")]
    Depth {
        /// The linear gain.
        depth_gain: f64,
    },
}

/// Coefficients of one section, normalised so that `a0 = 1`:
/// `H(z) = (b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficients {
    /// Numerator, z⁰.
    pub b0: f64,
    /// Numerator, z⁻¹.
    pub b1: f64,
    /// Numerator, z⁻².
    pub b2: f64,
    /// Denominator, z⁻¹.
    pub a1: f64,
    /// Denominator, z⁻².
    pub a2: f64,
}

/// A complex frequency response value `H(e^{jω})`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Response {
    /// Real part.
    pub re: f64,
    /// Imaginary part.
    pub im: f64,
}

impl Response {
    /// |H|.
    pub fn magnitude(self) -> f64 {
        self.re.hypot(self.im)
    }

    /// 20 log10 |H| (dB).
    pub fn magnitude_db(self) -> f64 {
        20.0 * self.magnitude().log10()
    }

    /// arg H (rad, in (−π, π]); negative is a lag.
    pub fn phase_rad(self) -> f64 {
        self.im.atan2(self.re)
    }

    fn mul(self, o: Self) -> Self {
        Self {
            re: self.re * o.re - self.im * o.im,
            im: self.re * o.im + self.im * o.re,
        }
    }

    fn div(self, o: Self) -> Self {
        let d = o.re * o.re + o.im * o.im;
        Self {
            re: (self.re * o.re + self.im * o.im) / d,
            im: (self.im * o.re - self.re * o.im) / d,
        }
    }
}

fn nyquist_checked(sample_rate_hz: f64) -> Result<f64, DesignError> {
    if sample_rate_hz.is_finite() && sample_rate_hz > 0.0 {
        Ok(sample_rate_hz / 2.0)
    } else {
        Err(DesignError::SampleRate { sample_rate_hz })
    }
}

fn inside_nyquist(frequency_hz: f64, nyquist_hz: f64) -> Result<(), DesignError> {
    if frequency_hz.is_finite() && frequency_hz > 0.0 && frequency_hz < nyquist_hz {
        Ok(())
    } else {
        Err(DesignError::OutsideNyquist {
            frequency_hz,
            nyquist_hz,
        })
    }
}

impl Coefficients {
    /// The pass-through section.
    pub const IDENTITY: Self = Self {
        b0: 1.0,
        b1: 0.0,
        b2: 0.0,
        a1: 0.0,
        a2: 0.0,
    };

    /// A notch at `centre_hz` with −3 dB bandwidth `bandwidth_hz` and gain
    /// `depth_gain` at the centre (0 = infinitely deep), at `sample_rate_hz`
    /// (see the module doc for the formulas).
    ///
    /// # Errors
    /// A non-positive or non-finite rate, a centre or bandwidth outside
    /// (0, Nyquist), a gain outside [0, 1).
    pub fn notch(
        sample_rate_hz: f64,
        centre_hz: f64,
        bandwidth_hz: f64,
        depth_gain: f64,
    ) -> Result<Self, DesignError> {
        let nyquist_hz = nyquist_checked(sample_rate_hz)?;
        inside_nyquist(centre_hz, nyquist_hz)?;
        if !(bandwidth_hz.is_finite() && bandwidth_hz > 0.0 && bandwidth_hz < nyquist_hz) {
            return Err(DesignError::Bandwidth {
                bandwidth_hz,
                nyquist_hz,
            });
        }
        if !(depth_gain.is_finite() && (0.0..1.0).contains(&depth_gain)) {
            return Err(DesignError::Depth { depth_gain });
        }
        let w0 = std::f64::consts::TAU * centre_hz / sample_rate_hz;
        let beta = (std::f64::consts::PI * bandwidth_hz / sample_rate_hz).tan();
        let gain = 1.0 / (1.0 + beta);
        let b1 = -2.0 * w0.cos() * gain;
        Ok(Self {
            b0: (1.0 + depth_gain * beta) * gain,
            b1,
            b2: (1.0 - depth_gain * beta) * gain,
            a1: b1,
            a2: 2.0 * gain - 1.0,
        })
    }

    /// A 2nd-order Butterworth low-pass with −3 dB cut-off `cutoff_hz`, bilinear
    /// transform prewarped at the cut-off.
    ///
    /// # Errors
    /// A non-positive or non-finite rate, a cut-off outside (0, Nyquist).
    pub fn lowpass_butterworth(sample_rate_hz: f64, cutoff_hz: f64) -> Result<Self, DesignError> {
        let nyquist_hz = nyquist_checked(sample_rate_hz)?;
        inside_nyquist(cutoff_hz, nyquist_hz)?;
        let k = (std::f64::consts::PI * cutoff_hz / sample_rate_hz).tan();
        let k2 = k * k;
        let norm = 1.0 / (1.0 + std::f64::consts::SQRT_2 * k + k2);
        let b0 = k2 * norm;
        Ok(Self {
            b0,
            b1: 2.0 * b0,
            b2: b0,
            a1: 2.0 * (k2 - 1.0) * norm,
            a2: (1.0 - std::f64::consts::SQRT_2 * k + k2) * norm,
        })
    }

    /// `H(e^{jω})` at `frequency_hz` for a filter run at `sample_rate_hz`.
    pub fn response(&self, frequency_hz: f64, sample_rate_hz: f64) -> Response {
        let w = std::f64::consts::TAU * frequency_hz / sample_rate_hz;
        let (s1, c1) = (-w).sin_cos();
        let (s2, c2) = (-2.0 * w).sin_cos();
        let num = Response {
            re: self.b0 + self.b1 * c1 + self.b2 * c2,
            im: self.b1 * s1 + self.b2 * s2,
        };
        let den = Response {
            re: 1.0 + self.a1 * c1 + self.a2 * c2,
            im: self.a1 * s1 + self.a2 * s2,
        };
        num.div(den)
    }

    /// The state `(s1, s2)` in which a constant input `x` gives the output `x`
    /// (these sections all have DC gain 1); scipy's `lfilter_zi(b, a) * x`.
    pub fn steady_state(&self, x: f64) -> State {
        State {
            s1: (1.0 - self.b0) * x,
            s2: (self.b2 - self.a2) * x,
        }
    }
}

/// The two delay elements of a transposed-direct-form-II section.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct State {
    /// First delay element.
    pub s1: f64,
    /// Second delay element.
    pub s2: f64,
}

impl State {
    /// One transposed-direct-form-II step.
    #[inline]
    fn step(&mut self, c: &Coefficients, x: f64) -> f64 {
        let y = c.b0 * x + self.s1;
        self.s1 = c.b1 * x - c.a1 * y + self.s2;
        self.s2 = c.b2 * x - c.a2 * y;
        y
    }
}

/// One section on one signal: coefficients and state, for use outside the
/// six-channel [`NotchFilter`] (and to check the form against references).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    coefficients: Coefficients,
    state: State,
}

impl Biquad {
    /// A section with zero state.
    pub fn new(coefficients: Coefficients) -> Self {
        Self {
            coefficients,
            state: State::default(),
        }
    }

    /// The coefficients.
    pub fn coefficients(&self) -> Coefficients {
        self.coefficients
    }

    /// One sample in, one out (transposed direct form II).
    pub fn process(&mut self, x: f64) -> f64 {
        self.state.step(&self.coefficients, x)
    }

    /// Sets the state to the DC steady state at `x`.
    pub fn reset_to(&mut self, x: f64) {
        self.state = self.coefficients.steady_state(x);
    }

    /// Sets the state to zero.
    pub fn reset(&mut self) {
        self.state = State::default();
    }
}

/// What a section does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SectionKind {
    /// A notch from `[[notch]]`, at a fixed frequency.
    Notch,
    /// A notch at a multiple of the main-rotor 1/rev (`[vehicle] harmonics`).
    MainRotor {
        /// The multiple of 1/rev.
        harmonic: u32,
    },
    /// A notch at a multiple of the tail-rotor 1/rev (`[vehicle] tail_harmonics`).
    TailRotor {
        /// The multiple of the tail 1/rev.
        harmonic: u32,
    },
    /// A notch the line tracker places on a line it measured.
    Tracked {
        /// Index among the tracked sections.
        slot: usize,
    },
    /// The Butterworth low-pass.
    Lowpass,
}

impl std::fmt::Display for SectionKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Notch => write!(f, "notch"),
            Self::MainRotor { harmonic } => write!(f, "main-rotor {harmonic}/rev notch"),
            Self::TailRotor { harmonic } => write!(f, "tail-rotor {harmonic}/rev notch"),
            Self::Tracked { slot } => write!(f, "tracked-line notch {slot}"),
            Self::Lowpass => write!(f, "low-pass"),
        }
    }
}

/// A snapshot of one section, for inspection (tests, reports, logs at start).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionInfo {
    /// What the section is.
    pub kind: SectionKind,
    /// Centre (notch) or cut-off (low-pass) frequency it is tuned to now (Hz).
    pub frequency_hz: f64,
    /// −3 dB bandwidth of a notch (Hz); `None` for the low-pass.
    pub bandwidth_hz: Option<f64>,
    /// Gain at the centre of a notch (linear, 0 = infinitely deep); `None` for the low-pass.
    pub depth_gain: Option<f64>,
    /// The coefficients in use (identity while bypassed).
    pub coefficients: Coefficients,
    /// Whether the section is bypassed: the current rate cannot represent it, or it is a
    /// tracked section without a line.
    pub bypassed: bool,
}

/// How a section is designed (in Hz, independent of the sample rate).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Design {
    Notch {
        centre_hz: f64,
        width: Width,
        depth_gain: f64,
        /// Centre = lines_per_rev × main rpm / 60 when the rotor is followed.
        lines_per_rev: Option<f64>,
    },
    Lowpass {
        cutoff_hz: f64,
    },
}

#[derive(Debug, Clone)]
struct Section {
    kind: SectionKind,
    design: Design,
    coefficients: Coefficients,
    bypassed: bool,
    /// False for a tracked section without a line (it passes the signal unchanged).
    enabled: bool,
    state: [State; CHANNELS],
}

impl Section {
    fn new(kind: SectionKind, design: Design) -> Self {
        Self {
            kind,
            design,
            coefficients: Coefficients::IDENTITY,
            bypassed: true,
            enabled: true,
            state: [State::default(); CHANNELS],
        }
    }

    /// A notch section in use (not a low-pass, not bypassed): its centre, Hz.
    fn notch_centre_hz(&self) -> Option<f64> {
        match self.design {
            Design::Notch { centre_hz, .. } if self.enabled && !self.bypassed => Some(centre_hz),
            _ => None,
        }
    }

    /// Retunes a rotor-derived notch to `main_rpm` (no effect on other sections).
    fn set_rotor_rpm(&mut self, main_rpm: f64) {
        if let Design::Notch {
            centre_hz,
            lines_per_rev: Some(lines),
            ..
        } = &mut self.design
        {
            *centre_hz = *lines * main_rpm / 60.0;
        }
    }

    fn coefficients_at(&self, sample_rate_hz: f64) -> Result<Coefficients, DesignError> {
        match self.design {
            Design::Notch {
                centre_hz,
                width,
                depth_gain,
                ..
            } => Coefficients::notch(
                sample_rate_hz,
                centre_hz,
                width.bandwidth_hz(centre_hz),
                depth_gain,
            ),
            Design::Lowpass { cutoff_hz } => {
                Coefficients::lowpass_butterworth(sample_rate_hz, cutoff_hz)
            }
        }
    }

    /// Designs at `sample_rate_hz`, bypassing when the rate cannot represent it (or the
    /// section is a tracked one without a line).
    fn redesign(&mut self, sample_rate_hz: f64) {
        if !self.enabled {
            self.coefficients = Coefficients::IDENTITY;
            self.bypassed = true;
            return;
        }
        match self.coefficients_at(sample_rate_hz) {
            Ok(c) => {
                self.coefficients = c;
                self.bypassed = false;
            }
            Err(_) => {
                self.coefficients = Coefficients::IDENTITY;
                self.bypassed = true;
            }
        }
    }

    fn info(&self) -> SectionInfo {
        let (frequency_hz, bandwidth_hz, depth_gain) = match self.design {
            Design::Notch {
                centre_hz,
                width,
                depth_gain,
                ..
            } => (
                centre_hz,
                Some(width.bandwidth_hz(centre_hz)),
                Some(depth_gain),
            ),
            Design::Lowpass { cutoff_hz } => (cutoff_hz, None, None),
        };
        SectionInfo {
            kind: self.kind,
            frequency_hz,
            bandwidth_hz,
            depth_gain,
            coefficients: self.coefficients,
            bypassed: self.bypassed,
        }
    }
}

/// Counts of what the filter absorbed, for the health topic.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Samples processed.
    pub samples: u64,
    /// Channel-samples that were not finite on input (or overflowed on output)
    /// and reset their channel; one sample with NaN on all six channels counts 6.
    pub nan_resets: u64,
    /// Redesigns for a sustained change of the measured sample rate.
    pub rate_changes: u64,
    /// Samples whose `t_ns` was not after the previous sample's.
    pub timestamp_faults: u64,
    /// Rotor speeds given to [`NotchFilter::set_rotor_rpm`] that were ignored
    /// (not finite or not positive).
    pub rotor_rejected: u64,
    /// Rotor speeds that were outside the configured band and clamped into it.
    pub rotor_clamped: u64,
    /// Spectra the line tracker analysed.
    pub spectra: u64,
}

/// Where the search for the vibration lines stands (only when the tracker places notches).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Search {
    /// No line confirmed yet.
    Searching,
    /// A line was confirmed (it may since have been released).
    Located,
    /// `search_s` passed without a line above the margin.
    NoneFound,
}

/// What the filter knows of the vibration lines, for `/filtered/imu/status`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VibrationStatus {
    /// [`notch_status`] flags: searching, rotor lines, tracker lines, mismatch, none found.
    pub flags: u32,
    /// Used entries of `line_hz`.
    pub lines: usize,
    /// Confirmed lines the tracker measures now, in slot order, Hz; unused 0.
    pub line_hz: [f64; NOTCH_STATUS_LINES],
    /// Centres of the notches in use, in cascade order, Hz; unused 0.
    pub notch_hz: [f64; NOTCH_STATUS_LINES],
}

/// Median of the last `window` sample intervals.
#[derive(Debug, Clone)]
struct RateEstimator {
    window: usize,
    intervals_ns: [u64; MAX_RATE_WINDOW],
    filled: usize,
    next: usize,
    last_t_ns: Option<u64>,
}

impl RateEstimator {
    fn new(window: usize) -> Self {
        Self {
            window: window.clamp(1, MAX_RATE_WINDOW),
            intervals_ns: [0; MAX_RATE_WINDOW],
            filled: 0,
            next: 0,
            last_t_ns: None,
        }
    }

    /// Adds the interval ending at `t_ns`; returns the measured rate (Hz) once
    /// the window is full, or `None`. A `t_ns` not after the previous one adds
    /// nothing and sets `*fault`.
    fn push(&mut self, t_ns: u64, fault: &mut bool) -> Option<f64> {
        let last = self.last_t_ns.replace(t_ns)?;
        if t_ns <= last {
            *fault = true;
            return None;
        }
        if let Some(slot) = self.intervals_ns.get_mut(self.next) {
            *slot = t_ns - last;
        }
        self.next += 1;
        if self.next >= self.window {
            self.next = 0;
        }
        if self.filled < self.window {
            self.filled += 1;
        }
        if self.filled < self.window {
            return None;
        }
        let mut scratch = self.intervals_ns;
        let used = scratch.get_mut(..self.window)?;
        let (_, median_ns, _) = used.select_nth_unstable(self.window / 2);
        // Intervals are ≥ 1 ns, so the rate is finite and ≤ 1 GHz.
        Some(1e9 / *median_ns as f64)
    }

    /// Starts a new window (the last timestamp is kept).
    fn restart(&mut self) {
        self.filled = 0;
        self.next = 0;
    }
}

/// The rotor speed the rotor-derived notches are tuned to.
#[derive(Debug, Clone, Copy)]
struct RotorFollower {
    min_rpm: f64,
    max_rpm: f64,
    max_slew_rpm_per_s: f64,
    target_rpm: f64,
    applied_rpm: f64,
}

#[derive(Debug, Clone, Copy)]
struct Channel {
    last_output: f64,
    needs_init: bool,
}

/// The six-channel notch filter (see the module doc).
#[derive(Debug, Clone)]
pub struct NotchFilter {
    sections: Vec<Section>,
    channels: [Channel; CHANNELS],
    rate: RateEstimator,
    nominal_rate_hz: f64,
    design_rate_hz: f64,
    rate_tolerance: f64,
    follower: Option<RotorFollower>,
    counters: Counters,
    tracker: Option<Tracker>,
    /// The tracker places notches (nobody said where the lines are).
    placing: bool,
    /// Whether rotor-derived sections exist.
    rotor_lines: bool,
    /// The tracked section each tracker line slot has, if any.
    line_section: [Option<usize>; MAX_TRACKED_LINES],
    search: Search,
    first_t_ns: Option<u64>,
    mismatch: bool,
    /// Counts changes of the status flags or of the set of tracked notches.
    status_changes: u64,
}

/// Checks the vehicle's rotor data that the derived notches need.
fn check_rotor(origin: &str, rotor: &Rotor, needs_tail: bool) -> Result<(), ConfigError> {
    if !(rotor.main_rpm.is_finite() && rotor.main_rpm > 0.0) {
        return Err(ConfigError::invalid(
            origin,
            "rotor.main_rpm",
            format!(
                "the vehicle's main_rpm must be finite and > 0, got {}",
                rotor.main_rpm
            ),
        ));
    }
    if needs_tail && !(rotor.tail_gear_ratio.is_finite() && rotor.tail_gear_ratio > 0.0) {
        return Err(ConfigError::invalid(
            origin,
            "rotor.tail_gear_ratio",
            format!(
                "the vehicle's tail_gear_ratio must be finite and > 0, got {}",
                rotor.tail_gear_ratio
            ),
        ));
    }
    Ok(())
}

impl NotchFilter {
    /// Builds the filter from a validated config; `rotor` is the vehicle's
    /// `[rotor]` table, needed when the config has `source = "vehicle"`.
    /// Sections in cascade order: `[[notch]]`, main-rotor harmonics, tail-rotor
    /// harmonics, low-pass.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] when `source = "vehicle"` and the rotor data is
    /// missing or unusable, or a derived line (at the nominal rpm, or anywhere in
    /// the followed rpm band) is at or above the Nyquist frequency of the nominal
    /// rate (the key named is the one that selected it).
    pub fn new(config: &NotchConfig, rotor: Option<&Rotor>) -> Result<Self, ConfigError> {
        let origin = config.origin();
        let fs = config.nominal_rate_hz();
        let mut sections = Vec::new();

        for n in config.notches() {
            sections.push(Section::new(
                SectionKind::Notch,
                Design::Notch {
                    centre_hz: n.centre_hz,
                    width: n.width,
                    depth_gain: depth_gain(n.depth_db),
                    lines_per_rev: None,
                },
            ));
        }

        let mut follower = None;
        let tracker_spec = config.tracker();
        let vehicle_rotor = match (config.vehicle(), rotor) {
            (Some(v), Some(rotor)) => Some((v, rotor)),
            (Some(_), None) if tracker_spec.is_none() => {
                return Err(ConfigError::invalid(
                    origin,
                    "source",
                    "source = \"vehicle\" but the vehicle file has no [rotor] table and the \
                     tracker is disabled ([tracker] enabled = false): enable it to find the lines",
                ));
            }
            _ => None,
        };
        // Without a rotor table the lines are the tracker's to find.
        let placing = config.source() == Source::Tracker
            || (config.source() == Source::Vehicle && vehicle_rotor.is_none());
        let rotor_lines = vehicle_rotor.is_some();
        if let Some((v, rotor)) = vehicle_rotor {
            check_rotor(origin, rotor, !v.tail_harmonics.is_empty())?;
            let gain = depth_gain(v.depth_db);
            let main = v.harmonics.iter().map(|&h| {
                (
                    SectionKind::MainRotor { harmonic: h },
                    f64::from(h),
                    "vehicle.harmonics",
                )
            });
            let tail = v.tail_harmonics.iter().map(|&h| {
                (
                    SectionKind::TailRotor { harmonic: h },
                    f64::from(h) * rotor.tail_gear_ratio,
                    "vehicle.tail_harmonics",
                )
            });
            for (kind, lines, key) in main.chain(tail) {
                let section = Section::new(
                    kind,
                    Design::Notch {
                        centre_hz: lines * rotor.main_rpm / 60.0,
                        width: v.width,
                        depth_gain: gain,
                        lines_per_rev: v.follow.map(|_| lines),
                    },
                );
                let check = |rpm: f64, what: &str, key: &str| {
                    let centre_hz = lines * rpm / 60.0;
                    Coefficients::notch(fs, centre_hz, v.width.bandwidth_hz(centre_hz), gain)
                        .map(|_| ())
                        .map_err(|e| {
                            ConfigError::invalid(
                                origin,
                                key,
                                format!("the {kind} at {rpm} rpm ({what}) cannot be designed: {e}"),
                            )
                        })
                };
                check(rotor.main_rpm, "the vehicle's main_rpm", key)?;
                if let Some(f) = v.follow {
                    let (lo, hi) = follow_band(rotor.main_rpm, &f);
                    check(hi, "top of the followed band", "vehicle.follow.range")?;
                    check(lo, "bottom of the followed band", "vehicle.follow.range")?;
                }
                sections.push(section);
            }
            if let Some(f) = v.follow {
                let (min_rpm, max_rpm) = follow_band(rotor.main_rpm, &f);
                follower = Some(RotorFollower {
                    min_rpm,
                    max_rpm,
                    max_slew_rpm_per_s: f.max_slew_rpm_per_s,
                    target_rpm: rotor.main_rpm,
                    applied_rpm: rotor.main_rpm,
                });
            }
        }

        if let (true, Some(t)) = (placing, tracker_spec) {
            for slot in 0..t.count {
                let mut section = Section::new(
                    SectionKind::Tracked { slot },
                    Design::Notch {
                        centre_hz: t.min_hz,
                        width: t.width,
                        depth_gain: depth_gain(t.depth_db),
                        lines_per_rev: None,
                    },
                );
                section.enabled = false;
                sections.push(section);
            }
        }

        if let Some(lp) = config.lowpass() {
            sections.push(Section::new(
                SectionKind::Lowpass,
                Design::Lowpass {
                    cutoff_hz: lp.cutoff_hz,
                },
            ));
        }

        for (i, s) in sections.iter_mut().enumerate() {
            if !s.enabled {
                continue;
            }
            s.coefficients = s
                .coefficients_at(fs)
                .map_err(|e| ConfigError::invalid(origin, format!("section {i}"), e.to_string()))?;
            s.bypassed = false;
        }

        Ok(Self {
            sections,
            channels: [Channel {
                last_output: 0.0,
                needs_init: true,
            }; CHANNELS],
            rate: RateEstimator::new(config.rate_window()),
            nominal_rate_hz: fs,
            design_rate_hz: fs,
            rate_tolerance: config.rate_tolerance(),
            follower,
            counters: Counters::default(),
            tracker: tracker_spec.map(Tracker::new),
            placing,
            rotor_lines,
            line_section: [None; MAX_TRACKED_LINES],
            search: Search::Searching,
            first_t_ns: None,
            mismatch: false,
            status_changes: 0,
        })
    }

    /// Filters one sample: `x` = gyro x y z (rad/s), accel x y z (m/s²) at
    /// `t_ns` (vehicle clock, ns). Never fails, allocates or panics; a non-finite
    /// channel outputs its last good output (module doc).
    pub fn process(&mut self, t_ns: u64, x: [f64; CHANNELS]) -> [f64; CHANNELS] {
        self.counters.samples += 1;
        self.track_rate(t_ns);
        self.track_rotor();
        self.track_lines(t_ns, &x);

        let mut values = x;
        let mut active = [false; CHANNELS];
        for (i, ((v, ch), act)) in values
            .iter_mut()
            .zip(self.channels.iter_mut())
            .zip(&mut active)
            .enumerate()
        {
            if !v.is_finite() {
                self.counters.nan_resets += 1;
                ch.needs_init = true;
                *v = ch.last_output;
                continue;
            }
            *act = true;
            if ch.needs_init {
                ch.needs_init = false;
                for s in &mut self.sections {
                    let steady = s.coefficients.steady_state(*v);
                    if let Some(st) = s.state.get_mut(i) {
                        *st = steady;
                    }
                }
            }
        }

        for s in &mut self.sections {
            let c = s.coefficients;
            for ((v, st), act) in values.iter_mut().zip(&mut s.state).zip(&active) {
                if *act {
                    *v = st.step(&c, *v);
                }
            }
        }

        for ((v, ch), act) in values.iter_mut().zip(self.channels.iter_mut()).zip(&active) {
            if !*act {
                continue;
            }
            if v.is_finite() {
                ch.last_output = *v;
            } else {
                // A finite input overflowed inside the cascade.
                self.counters.nan_resets += 1;
                ch.needs_init = true;
                *v = ch.last_output;
            }
        }
        values
    }

    /// Retunes the rotor-derived notches to a measured main-rotor speed (rpm),
    /// e.g. from the `/sensors/rotor` topic. Only has an effect when the config
    /// has `[vehicle.follow]`.
    ///
    /// - **Bounded**: the speed is clamped into `main_rpm × [1 − range, 1 + range]`
    ///   (counted in [`Counters::rotor_clamped`]); the constructor has checked
    ///   that every derived line stays below Nyquist in that band. A speed that is
    ///   not finite or not positive is ignored ([`Counters::rotor_rejected`]).
    /// - **Rate-limited**: this only sets the target; each later
    ///   [`NotchFilter::process`] moves the tuned speed towards it by at most
    ///   `max_slew_rpm_per_s / design rate` and redesigns the derived sections
    ///   (each line keeps its multiple of 1/rev; a `q` width scales with it).
    ///   The state is kept, with its steady-state part at the channel's last
    ///   output moved to the new coefficients, so retuning adds no step to a
    ///   constant signal (gravity) and only a small transient to the vibration.
    /// - **No allocation**, no failure. Without new calls the last target holds.
    pub fn set_rotor_rpm(&mut self, rpm: f64) {
        let Some(f) = &mut self.follower else {
            return;
        };
        if !(rpm.is_finite() && rpm > 0.0) {
            self.counters.rotor_rejected += 1;
            return;
        }
        let clamped = rpm.max(f.min_rpm).min(f.max_rpm);
        if clamped != rpm {
            self.counters.rotor_clamped += 1;
        }
        f.target_rpm = clamped;
    }

    /// The main-rotor speed (rpm) the derived notches are tuned to now, when
    /// rotor following is configured.
    pub fn rotor_rpm(&self) -> Option<f64> {
        self.follower.map(|f| f.applied_rpm)
    }

    /// The counters.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The sample rate (Hz) the coefficients are designed for now.
    pub fn design_rate_hz(&self) -> f64 {
        self.design_rate_hz
    }

    /// The configured nominal rate (Hz).
    pub fn nominal_rate_hz(&self) -> f64 {
        self.nominal_rate_hz
    }

    /// The sections in cascade order.
    pub fn sections(&self) -> impl ExactSizeIterator<Item = SectionInfo> + '_ {
        self.sections.iter().map(Section::info)
    }

    /// The cascade's `H(e^{jω})` at `frequency_hz` with the current coefficients.
    pub fn response(&self, frequency_hz: f64) -> Response {
        self.sections
            .iter()
            .fold(Response { re: 1.0, im: 0.0 }, |h, s| {
                h.mul(s.coefficients.response(frequency_hz, self.design_rate_hz))
            })
    }

    fn track_rate(&mut self, t_ns: u64) {
        let mut fault = false;
        let measured = self.rate.push(t_ns, &mut fault);
        if fault {
            self.counters.timestamp_faults += 1;
        }
        let Some(measured_hz) = measured else {
            return;
        };
        if (measured_hz / self.design_rate_hz - 1.0).abs() <= self.rate_tolerance {
            return;
        }
        self.design_rate_hz = measured_hz;
        for s in &mut self.sections {
            s.redesign(measured_hz);
        }
        // Old state belongs to other coefficients: restart every channel from
        // its next input rather than ring.
        for ch in &mut self.channels {
            ch.needs_init = true;
        }
        self.rate.restart();
        if let Some(t) = &mut self.tracker {
            t.restart_window();
        }
        self.counters.rate_changes += 1;
    }

    fn track_rotor(&mut self) {
        let Some(f) = &mut self.follower else {
            return;
        };
        if f.applied_rpm == f.target_rpm {
            return;
        }
        let max_step = f.max_slew_rpm_per_s / self.design_rate_hz;
        let error = f.target_rpm - f.applied_rpm;
        f.applied_rpm = if error.abs() <= max_step {
            f.target_rpm
        } else {
            f.applied_rpm + max_step.copysign(error)
        };
        let rpm = f.applied_rpm;
        for s in &mut self.sections {
            if !matches!(
                s.design,
                Design::Notch {
                    lines_per_rev: Some(_),
                    ..
                }
            ) {
                continue;
            }
            s.set_rotor_rpm(rpm);
            retune(s, &self.channels, self.design_rate_hz);
        }
    }

    /// Feeds the tracker; after each spectrum places, moves or removes the tracked notches
    /// and updates the cross-check and the search.
    fn track_lines(&mut self, t_ns: u64, x: &[f64; CHANNELS]) {
        let Some(tracker) = &mut self.tracker else {
            return;
        };
        let first = *self.first_t_ns.get_or_insert(t_ns);
        let analysed = tracker.push(x, self.design_rate_hz);
        let before = self.flags();
        if analysed {
            self.counters.spectra += 1;
            if self.placing {
                self.place_notches();
            }
            self.mismatch = self.measure_mismatch();
        }
        if self.search == Search::Searching
            && self.placing
            && let Some(t) = &self.tracker
            && t_ns.saturating_sub(first) as f64 * 1e-9 >= t.spec().search_s
        {
            self.search = Search::NoneFound;
        }
        if self.flags() != before {
            self.status_changes += 1;
        }
    }

    /// Gives each confirmed line not covered by a `[[notch]]` a tracked section, retunes the
    /// ones that have one, and frees the sections of lines that are gone.
    fn place_notches(&mut self) {
        let Some(tracker) = &self.tracker else {
            return;
        };
        let spec = *tracker.spec();
        let (lo_hz, hi_hz) = tracker.band_hz(self.design_rate_hz);
        let lines = *tracker.lines();
        let bin_hz = self.design_rate_hz / spec.fft_size as f64;
        let mut changed = false;
        for (i, line) in lines.iter().enumerate() {
            let covered = || {
                self.sections.iter().any(|s| {
                    s.kind == SectionKind::Notch
                        && s.notch_centre_hz().is_some_and(|c| {
                            (c - line.frequency_hz).abs()
                                <= (spec.cross_check_tolerance * c).max(bin_hz)
                        })
                })
            };
            let want = line.used && line.confirmed && !covered();
            let current = self.line_section.get(i).copied().flatten();
            let target = match (want, current) {
                (true, Some(s)) => Some(s),
                (true, None) => {
                    let taken = self.line_section;
                    let free = self
                        .sections
                        .iter()
                        .enumerate()
                        .find(|(k, s)| {
                            matches!(s.kind, SectionKind::Tracked { .. })
                                && !taken.contains(&Some(*k))
                        })
                        .map(|(k, _)| k);
                    if free.is_some() {
                        changed = true;
                    }
                    free
                }
                (false, Some(s)) => {
                    if let Some(section) = self.sections.get_mut(s) {
                        section.enabled = false;
                        retune(section, &self.channels, self.design_rate_hz);
                    }
                    changed = true;
                    None
                }
                (false, None) => None,
            };
            if let Some(slot) = self.line_section.get_mut(i) {
                *slot = target;
            }
            if let Some(section) = target.and_then(|s| self.sections.get_mut(s)) {
                if let Design::Notch { centre_hz, .. } = &mut section.design {
                    *centre_hz = line.frequency_hz.clamp(lo_hz, hi_hz);
                }
                section.enabled = true;
                retune(section, &self.channels, self.design_rate_hz);
            }
        }
        if changed {
            self.status_changes += 1;
        }
        let located = lines.iter().any(|l| l.used && l.confirmed);
        if located {
            self.search = Search::Located;
        }
    }

    /// A confirmed line farther than the tolerance (and one FFT bin) from every notch in use, and
    /// at least as strong as the weakest line that does sit on a notch (any far line when none
    /// does). A wrong rotor speed moves every line off its notch; a weak line of the flight
    /// itself beside correctly placed notches is not a mismatch of the vehicle's `[rotor]`.
    fn measure_mismatch(&self) -> bool {
        let Some(tracker) = &self.tracker else {
            return false;
        };
        let spec = tracker.spec();
        let bin_hz = self.design_rate_hz / spec.fft_size as f64;
        let on_a_notch = |l: &Line| {
            let tolerance = (spec.cross_check_tolerance * l.frequency_hz).max(bin_hz);
            self.sections
                .iter()
                .filter_map(Section::notch_centre_hz)
                .any(|c| (c - l.frequency_hz).abs() <= tolerance)
        };
        let confirmed = || tracker.lines().iter().filter(|l| l.used && l.confirmed);
        let weakest_on_a_notch = confirmed()
            .filter(|l| on_a_notch(l))
            .map(|l| l.strength)
            .fold(f64::INFINITY, f64::min);
        confirmed().any(|l| {
            !on_a_notch(l) && (weakest_on_a_notch.is_infinite() || l.strength >= weakest_on_a_notch)
        })
    }

    fn flags(&self) -> u32 {
        let mut flags = 0;
        if self.rotor_lines {
            flags |= notch_status::ROTOR_LINES;
        }
        if self.placing {
            flags |= notch_status::TRACKER_LINES;
            match self.search {
                Search::Searching => flags |= notch_status::SEARCHING,
                Search::NoneFound => flags |= notch_status::NONE_FOUND,
                Search::Located => {}
            }
        }
        if self.mismatch {
            flags |= notch_status::MISMATCH;
        }
        flags
    }

    /// What the filter knows of the vibration lines now.
    pub fn vibration_status(&self) -> VibrationStatus {
        let mut status = VibrationStatus {
            flags: self.flags(),
            ..VibrationStatus::default()
        };
        if let Some(t) = &self.tracker {
            let confirmed = t.lines().iter().filter(|l| l.used && l.confirmed);
            for (slot, l) in status.line_hz.iter_mut().zip(confirmed) {
                *slot = l.frequency_hz;
                status.lines += 1;
            }
        }
        let centres = self.sections.iter().filter_map(Section::notch_centre_hz);
        for (slot, c) in status.notch_hz.iter_mut().zip(centres) {
            *slot = c;
        }
        status
    }

    /// Whether the filter is still searching for the vibration lines (the tracker places the
    /// notches and has not confirmed a line yet).
    pub fn searching(&self) -> bool {
        self.placing && self.search == Search::Searching
    }

    /// Counts changes of [`NotchFilter::vibration_status`]'s flags and of the set of tracked
    /// notches (not their retuning): a publisher sends the status when this moves.
    pub fn status_changes(&self) -> u64 {
        self.status_changes
    }

    /// The line tracker, if enabled.
    pub fn tracker(&self) -> Option<&Tracker> {
        self.tracker.as_ref()
    }
}

/// Redesigns a section whose design (or `enabled`) changed. The state holds the steady state
/// of the slowly varying signal level for the old coefficients; moving that part to the new
/// coefficients keeps a retune from kicking the output (gravity on the accelerometer would
/// otherwise leak through as a small transient on every step).
fn retune(s: &mut Section, channels: &[Channel; CHANNELS], sample_rate_hz: f64) {
    let old = s.coefficients;
    s.redesign(sample_rate_hz);
    let new = s.coefficients;
    for (st, ch) in s.state.iter_mut().zip(channels) {
        if !ch.needs_init {
            let from = old.steady_state(ch.last_output);
            let to = new.steady_state(ch.last_output);
            st.s1 += to.s1 - from.s1;
            st.s2 += to.s2 - from.s2;
        }
    }
}

fn depth_gain(depth_db: Option<f64>) -> f64 {
    depth_db.map_or(0.0, |db| 10f64.powf(db / 20.0))
}

fn follow_band(main_rpm: f64, f: &FollowSpec) -> (f64, f64) {
    (main_rpm * (1.0 - f.range), main_rpm * (1.0 + f.range))
}
