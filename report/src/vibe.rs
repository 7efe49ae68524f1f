//! The vibration survey (`heliwind vibe`): the practical note of the paper — "a vibration test
//! is required, and where peaks are observed, appropriate notch filters should be applied" —
//! as a tool. It reads the raw IMU of a capture, finds the vibration lines and writes a
//! notch-filter configuration for them (`method.md` §5).
//!
//! # Method
//!
//! 1. The samples of `/sensors/imu` in time order; the rate is the median interval's. A pause
//!    (an interval outside 0.5–1.5 median intervals), a non-finite sample or one outside the
//!    physical ranges (`heliwind_shared::limits`: a broken sensor, not vibration) breaks the record,
//!    and no Welch segment spans a break.
//! 2. Welch PSD of each axis (gyro x y z, accelerometer x y z; Hann, 50 % overlap) with bins of
//!    at most 0.1 Hz where the capture gives at least eight segments.
//! 3. A *line* on an axis is a bin that is the largest within ±2 bins and stands at least 10 dB
//!    above the noise floor, the floor being the PSD in dB median-filtered over 3 Hz (a line
//!    occupies a few bins, so the median ignores it). Within ±6 bins only the strongest
//!    candidate is kept (a strong line's window skirt is not a line of its own). The centre is
//!    refined by a parabola through the bin and its neighbours (in dB).
//! 4. Lines of all axes are merged when their centres are within 3 bins (or 1 %); the merged
//!    line takes the centre of its most prominent axis.
//! 5. A notch is recommended for each line at or above 5 Hz (below that is the band of the
//!    rigid-body and flapping modes the estimator uses) and below 90 % of the Nyquist
//!    frequency, at most six, the most prominent first. Width: Q = 4 like the shipped
//!    configuration (the band below a third of the notch moves by at most 0.05 dB), widened for
//!    a line broader than its window (a wandering rotor speed).
//! 6. The configuration is written by the caller's [`NotchWriter`] — the notch filter's own
//!    writer, given by `heliwind vibe`, which checks that it loads — fixed notches
//!    (`source = "config"`) designed for the measured IMU rate, under a comment that says where
//!    each line came from: report depends on no service.
//!
//! When the capture also holds `/filtered/imu` (a log), its spectra are drawn too and the drop
//! of each line through the deployed filter is reported.

use std::fmt::Write as _;
use std::path::Path;

use heliwind_shared::capture::Capture;
use heliwind_shared::limits;
use heliwind_shared::messages::Imu;
use heliwind_shared::topics;
use serde::{Deserialize, Serialize};

use crate::error::{AnalysisError, ReportError};
use crate::files::{NOTCH_TOML, VIBE_JSON, VIBE_PNG};
use crate::series::median_interval;
use crate::spectral::{self, Welch};

/// The raw IMU topic the survey reads.
pub const TOPIC: &str = topics::SENSORS_IMU.name();
/// The notch-filter's output, compared when present.
pub const FILTERED_TOPIC: &str = topics::FILTERED_IMU.name();
/// Axis names, in the order of the notch filter's channels.
pub const AXES: [&str; 6] = [
    "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z",
];

/// Bin spacing aimed at, Hz.
pub const TARGET_RESOLUTION_HZ: f64 = 0.1;
/// Segments wanted before the segment is shortened.
pub const MIN_SEGMENTS: usize = 8;
/// Shortest segment, samples.
pub const MIN_NPERSEG: usize = 256;
/// How far a line must stand above the floor, dB.
pub const PROMINENCE_DB: f64 = 10.0;
/// Width of the median filter that gives the floor, Hz.
pub const FLOOR_WIDTH_HZ: f64 = 3.0;
/// Lines below this are not listed, Hz.
pub const MIN_PEAK_HZ: f64 = 0.5;
/// Notches are recommended only at or above this, Hz.
pub const MIN_NOTCH_HZ: f64 = 5.0;
/// Most notches recommended.
pub const MAX_NOTCHES: usize = 6;
/// Quality factor of a recommended notch.
pub const NOTCH_Q: f64 = 4.0;

/// A line as seen on one axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PeakOnAxis {
    /// Axis name.
    pub axis: String,
    /// Refined centre, Hz.
    pub frequency_hz: f64,
    /// PSD at the centre, dB (unit²/Hz).
    pub level_db: f64,
    /// Noise floor there, dB.
    pub floor_db: f64,
    /// Level above the floor, dB.
    pub prominence_db: f64,
    /// −3 dB width of the line, Hz.
    pub width_hz: f64,
}

/// A vibration line, merged across axes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VibePeak {
    /// Centre, Hz (of the most prominent axis).
    pub frequency_hz: f64,
    /// Largest prominence over the axes, dB.
    pub prominence_db: f64,
    /// The axes it stands out on, most prominent first.
    pub axes: Vec<PeakOnAxis>,
    /// The multiple of the lowest recommended line it is, if any (2 for a 2/rev).
    pub harmonic: Option<u32>,
    /// Whether a notch is recommended for it.
    pub recommended: bool,
    /// Why (not).
    pub reason: String,
    /// When the capture has `/filtered/imu`: the mean drop of the line through the deployed
    /// filter, over its axes, dB.
    pub filtered_drop_db: Option<f64>,
}

/// A recommended notch.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NotchSuggestion {
    /// Centre, Hz.
    pub centre_hz: f64,
    /// Quality factor (centre / −3 dB bandwidth).
    pub q: f64,
}

/// What the survey found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VibeSummary {
    /// The capture (set by [`run_vibe`]).
    pub file: Option<String>,
    /// The topic surveyed.
    pub topic: String,
    /// Samples used.
    pub samples: usize,
    /// Non-finite samples skipped.
    pub non_finite_skipped: usize,
    /// Samples outside the physical ranges ([`heliwind_shared::limits`]) skipped.
    #[serde(default)]
    pub out_of_range_skipped: usize,
    /// Breaks in the record (pauses).
    pub breaks: usize,
    /// Span, s.
    pub duration_s: f64,
    /// Measured IMU rate, Hz.
    pub rate_hz: f64,
    /// Welch segment length, samples.
    pub nperseg: usize,
    /// Segments averaged.
    pub segments: usize,
    /// Bin spacing, Hz.
    pub resolution_hz: f64,
    /// The prominence threshold, dB.
    pub prominence_threshold_db: f64,
    /// The lowest frequency a notch is recommended at, Hz.
    pub min_notch_hz: f64,
    /// Lines found, by frequency.
    pub peaks: Vec<VibePeak>,
    /// Notches recommended, by frequency.
    pub notches: Vec<NotchSuggestion>,
    /// The notch configuration (TOML), when any notch is recommended.
    pub notch_toml: Option<String>,
    /// Whether `/filtered/imu` was compared.
    pub filtered_compared: bool,
    /// Things a reader should know.
    pub notes: Vec<String>,
    /// Files written (set by [`run_vibe`]).
    pub files: Vec<String>,
}

impl VibeSummary {
    /// Two to four lines for a terminal.
    pub fn headline(&self) -> Vec<String> {
        let mut lines = vec![format!(
            "vibration survey of {} at {:.1} Hz over {:.1} s: {} line(s) at least {:.0} dB above the floor",
            self.topic,
            self.rate_hz,
            self.duration_s,
            self.peaks.len(),
            self.prominence_threshold_db
        )];
        if !self.peaks.is_empty() {
            let list: Vec<String> = self
                .peaks
                .iter()
                .take(6)
                .map(|p| {
                    let h = p.harmonic.map_or_else(String::new, |h| format!(", {h}×"));
                    format!("{:.2} Hz (+{:.0} dB{h})", p.frequency_hz, p.prominence_db)
                })
                .collect();
            lines.push(format!("lines: {}", list.join(", ")));
        }
        if self.notches.is_empty() {
            lines.push("no notch recommended".to_owned());
        } else {
            let list: Vec<String> = self
                .notches
                .iter()
                .map(|n| format!("{:.2} Hz", n.centre_hz))
                .collect();
            lines.push(format!(
                "recommended notches (Q {:.0}): {} -> {NOTCH_TOML}",
                self.notches.first().map_or(NOTCH_Q, |n| n.q),
                list.join(", ")
            ));
        }
        lines
    }
}

/// The spectra of one axis, for the plot.
#[derive(Debug, Clone, Default)]
pub struct AxisPsd {
    /// PSD, dB.
    pub psd_db: Vec<f64>,
    /// Median-filtered floor, dB.
    pub floor_db: Vec<f64>,
    /// PSD of `/filtered/imu`, dB.
    pub filtered_db: Option<Vec<f64>>,
}

/// The survey's spectra.
#[derive(Debug, Clone, Default)]
pub struct VibeCurves {
    /// Bin frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// Per axis, in [`AXES`] order.
    pub axes: Vec<AxisPsd>,
}

/// IMU samples as uniform channels with a validity mask (breaks inserted as invalid samples).
struct Channels {
    x: [Vec<f64>; 6],
    valid: Vec<bool>,
    rate_hz: f64,
    samples: usize,
    non_finite: usize,
    out_of_range: usize,
    breaks: usize,
    duration_s: f64,
}

fn channels(imu: &[Imu], topic: &'static str) -> Result<Channels, AnalysisError> {
    if imu.is_empty() {
        return Err(AnalysisError::NoImu { topic });
    }
    let mut sorted: Vec<&Imu> = imu.iter().collect();
    sorted.sort_by_key(|m| m.t_ns);
    sorted.dedup_by_key(|m| m.t_ns);
    let t: Vec<f64> = sorted.iter().map(|m| m.t_ns as f64 * 1e-9).collect();
    let dt = median_interval(&t);
    if dt.is_nan() || dt <= 0.0 {
        return Err(AnalysisError::BadImu {
            topic,
            reason: format!("{} samples give no sample rate", sorted.len()),
        });
    }
    let mut out = Channels {
        x: Default::default(),
        valid: Vec::with_capacity(sorted.len()),
        rate_hz: 1.0 / dt,
        samples: 0,
        non_finite: 0,
        out_of_range: 0,
        breaks: 0,
        duration_s: t.last().copied().unwrap_or(0.0) - t.first().copied().unwrap_or(0.0),
    };
    for (i, m) in sorted.iter().enumerate() {
        if i > 0 {
            let h = t[i] - t[i - 1];
            if !(0.5 * dt..=1.5 * dt).contains(&h) {
                out.breaks += 1;
                out.valid.push(false);
                out.x.iter_mut().for_each(|c| c.push(0.0));
            }
        }
        let v = [
            m.gyro_radps[0],
            m.gyro_radps[1],
            m.gyro_radps[2],
            m.accel_mps2[0],
            m.accel_mps2[1],
            m.accel_mps2[2],
        ];
        let finite = v.iter().all(|x| x.is_finite());
        let in_range = m.gyro_radps.iter().all(|g| g.abs() <= limits::GYRO_RADPS)
            && m.accel_mps2.iter().all(|a| a.abs() <= limits::ACCEL_MPS2);
        let ok = finite && in_range;
        out.valid.push(ok);
        if ok {
            out.samples += 1;
        } else if !finite {
            out.non_finite += 1;
        } else {
            out.out_of_range += 1;
        }
        for (c, x) in out.x.iter_mut().zip(v) {
            c.push(if ok { x } else { 0.0 });
        }
    }
    if out.samples == 0 {
        return Err(AnalysisError::BadImu {
            topic,
            reason: format!(
                "none of its {} samples is finite and within the physical ranges (gyro ±{} rad/s, accelerometer ±{} m/s²)",
                sorted.len(),
                limits::GYRO_RADPS,
                limits::ACCEL_MPS2
            ),
        });
    }
    Ok(out)
}

fn median_filter(v: &[f64], width: usize) -> Vec<f64> {
    let half = width / 2;
    let mut buf = Vec::with_capacity(width);
    (0..v.len())
        .map(|k| {
            let lo = k.saturating_sub(half);
            let hi = (k + half + 1).min(v.len());
            buf.clear();
            buf.extend_from_slice(&v[lo..hi]);
            let mid = buf.len() / 2;
            let (_, m, _) = buf.select_nth_unstable_by(mid, f64::total_cmp);
            *m
        })
        .collect()
}

/// The −3 dB width of a line around bin `k`, Hz (linear interpolation on each side).
fn width_hz(l: &[f64], k: usize, peak_db: f64, df: f64) -> f64 {
    let target = peak_db - 3.0;
    let mut left = k as f64;
    for j in (0..k).rev() {
        if l[j] < target {
            let f = (l[j + 1] - target) / (l[j + 1] - l[j]);
            left = (j + 1) as f64 - f;
            break;
        }
    }
    let mut right = k as f64;
    for j in k + 1..l.len() {
        if l[j] < target {
            let f = (l[j - 1] - target) / (l[j - 1] - l[j]);
            right = (j - 1) as f64 + f;
            break;
        }
    }
    (right - left) * df
}

/// Lines of one axis.
fn axis_peaks(
    axis: &str,
    l: &[f64],
    floor: &[f64],
    df: f64,
    nyquist_bin: usize,
) -> Vec<PeakOnAxis> {
    let k_lo = ((MIN_PEAK_HZ / df).ceil() as usize).max(2);
    let k_hi = nyquist_bin.saturating_sub(2).min(l.len().saturating_sub(3));
    let mut candidates: Vec<usize> = Vec::new();
    for k in k_lo..=k_hi {
        let is_max = (k - 2..=k + 2).all(|j| j == k || l[k] > l[j]);
        if is_max && l[k] - floor[k] >= PROMINENCE_DB {
            candidates.push(k);
        }
    }
    // A strong line's window skirt is not a line: keep the strongest within ±6 bins.
    let kept: Vec<usize> = candidates
        .iter()
        .copied()
        .filter(|&k| {
            !candidates
                .iter()
                .any(|&j| j != k && j.abs_diff(k) <= 6 && l[j] > l[k])
        })
        .collect();
    kept.into_iter()
        .map(|k| {
            let (a, b, c) = (l[k - 1], l[k], l[k + 1]);
            let denom = a - 2.0 * b + c;
            let delta = if denom < 0.0 {
                (0.5 * (a - c) / denom).clamp(-0.5, 0.5)
            } else {
                0.0
            };
            let level = b - 0.25 * (a - c) * delta;
            PeakOnAxis {
                axis: axis.to_owned(),
                frequency_hz: (k as f64 + delta) * df,
                level_db: level,
                floor_db: floor[k],
                prominence_db: level - floor[k],
                width_hz: width_hz(l, k, b, df),
            }
        })
        .collect()
}

fn merge(mut all: Vec<PeakOnAxis>, df: f64) -> Vec<VibePeak> {
    all.sort_by(|a, b| b.prominence_db.total_cmp(&a.prominence_db));
    let mut peaks: Vec<VibePeak> = Vec::new();
    for p in all {
        let tol = |f: f64| (3.0 * df).max(0.01 * f);
        match peaks
            .iter_mut()
            .find(|m| (m.frequency_hz - p.frequency_hz).abs() <= tol(m.frequency_hz))
        {
            Some(m) if !m.axes.iter().any(|a| a.axis == p.axis) => m.axes.push(p),
            Some(_) => {}
            None => peaks.push(VibePeak {
                frequency_hz: p.frequency_hz,
                prominence_db: p.prominence_db,
                axes: vec![p],
                harmonic: None,
                recommended: false,
                reason: String::new(),
                filtered_drop_db: None,
            }),
        }
    }
    peaks.sort_by(|a, b| a.frequency_hz.total_cmp(&b.frequency_hz));
    peaks
}

fn recommend(peaks: &mut [VibePeak], rate_hz: f64, df: f64) -> Vec<NotchSuggestion> {
    let nyquist = rate_hz / 2.0;
    let mut eligible: Vec<usize> = Vec::new();
    for (i, p) in peaks.iter_mut().enumerate() {
        if p.frequency_hz < MIN_NOTCH_HZ {
            p.reason = format!(
                "no notch: below {MIN_NOTCH_HZ} Hz, in the band of the rigid-body and flapping modes the estimator uses"
            );
        } else if p.frequency_hz >= 0.9 * nyquist {
            p.reason = format!("no notch: too close to the Nyquist frequency ({nyquist:.1} Hz)");
        } else {
            eligible.push(i);
        }
    }
    eligible.sort_by(|&a, &b| peaks[b].prominence_db.total_cmp(&peaks[a].prominence_db));
    for (rank, &i) in eligible.iter().enumerate() {
        if rank < MAX_NOTCHES {
            peaks[i].recommended = true;
            peaks[i].reason = "notch".to_owned();
        } else {
            peaks[i].reason =
                format!("no notch: only the {MAX_NOTCHES} most prominent lines get one");
        }
    }
    let fundamental = peaks
        .iter()
        .filter(|p| p.recommended)
        .map(|p| p.frequency_hz)
        .min_by(f64::total_cmp);
    let mut out = Vec::new();
    for p in peaks.iter_mut() {
        if let Some(f1) = fundamental {
            let n = (p.frequency_hz / f1).round();
            if n >= 2.0 && (p.frequency_hz - n * f1).abs() <= (2.0 * df).max(0.01 * p.frequency_hz)
            {
                p.harmonic = Some(n as u32);
            }
        }
        if !p.recommended {
            continue;
        }
        // A line wider than a third of the notch (a wandering rotor speed) widens the notch.
        let width = p.axes.first().map_or(0.0, |a| a.width_hz);
        let mut q = NOTCH_Q;
        if width > 0.0 {
            q = q.min(p.frequency_hz / (3.0 * width));
        }
        let q = q.max(2.2 * p.frequency_hz / rate_hz).max(0.5);
        out.push(NotchSuggestion {
            centre_hz: p.frequency_hz,
            q: (q * 100.0).round() / 100.0,
        });
    }
    out
}

/// The measured rate as written into the configuration: an integer when within 0.5 % of one.
fn nominal_rate(rate_hz: f64) -> f64 {
    let r = rate_hz.round();
    if (rate_hz - r).abs() <= 0.005 * r {
        r
    } else {
        (rate_hz * 1000.0).round() / 1000.0
    }
}

fn notch_toml(
    summary: &VibeSummary,
    source_name: &str,
    write: NotchWriter<'_>,
) -> Result<String, AnalysisError> {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# heliwind notch-filter configuration recommended by the vibration survey (`heliwind vibe`)"
    );
    let _ = writeln!(
        t,
        "# of {source_name}: {} at {:.3} Hz over {:.1} s; Welch PSD, {}-sample Hann segments",
        summary.topic, summary.rate_hz, summary.duration_s, summary.nperseg
    );
    let _ = writeln!(
        t,
        "# ({:.3} Hz bins), {} segments. A line is a local maximum at least {:.0} dB above the",
        summary.resolution_hz, summary.segments, summary.prominence_threshold_db
    );
    let _ = writeln!(
        t,
        "# median-filtered noise floor on some IMU axis; notches only at or above {MIN_NOTCH_HZ} Hz."
    );
    t.push_str("#\n");
    for p in &summary.peaks {
        let axes: Vec<&str> = p.axes.iter().map(|a| a.axis.as_str()).collect();
        let h = p
            .harmonic
            .map_or_else(String::new, |h| format!(" ({h} x fundamental)"));
        let _ = writeln!(
            t,
            "#   {:8.3} Hz  +{:5.1} dB on {}{h}: {}",
            p.frequency_hz,
            p.prominence_db,
            axes.join(" "),
            p.reason
        );
    }
    t.push('\n');
    let notches: Vec<(f64, f64)> = summary
        .notches
        .iter()
        .map(|n| ((n.centre_hz * 1000.0).round() / 1000.0, n.q))
        .collect();
    t.push_str(&write(nominal_rate(summary.rate_hz), &notches).map_err(AnalysisError::Notch)?);
    Ok(t)
}

/// Surveys raw IMU samples; see the module doc.
///
/// # Errors
/// [`AnalysisError::NoImu`] without samples, [`AnalysisError::BadImu`] when they are too few or
/// too broken for one spectrum segment.
pub fn survey(imu: &[Imu], write: NotchWriter<'_>) -> Result<VibeSummary, AnalysisError> {
    survey_with_curves(imu, None, "the capture", write).map(|(s, _)| s)
}

/// [`survey`], with `/filtered/imu` compared when given and the spectra kept for the plot;
/// `source_name` names the capture in the notch configuration's comment.
///
/// # Errors
/// As [`survey`].
pub fn survey_with_curves(
    imu: &[Imu],
    filtered: Option<&[Imu]>,
    source_name: &str,
    write: NotchWriter<'_>,
) -> Result<(VibeSummary, VibeCurves), AnalysisError> {
    let ch = channels(imu, TOPIC)?;
    let target = (ch.rate_hz / TARGET_RESOLUTION_HZ).ceil() as usize;
    let target = target.next_power_of_two().max(MIN_NPERSEG);
    let nperseg = spectral::pick_nperseg(&ch.valid, target, MIN_NPERSEG, MIN_SEGMENTS).ok_or_else(|| {
        AnalysisError::BadImu {
            topic: TOPIC,
            reason: format!(
                "no stretch of {MIN_NPERSEG} consecutive regular samples ({:.2} s at {:.1} Hz); {} samples, {} breaks",
                MIN_NPERSEG as f64 / ch.rate_hz,
                ch.rate_hz,
                ch.samples,
                ch.breaks
            ),
        }
    })?;
    let welch = Welch::new(ch.rate_hz, nperseg).ok_or_else(|| AnalysisError::BadImu {
        topic: TOPIC,
        reason: format!("no spectrum at {:.3} Hz", ch.rate_hz),
    })?;
    let df = welch.resolution_hz();
    let floor_width = (((FLOOR_WIDTH_HZ / df).round() as usize) | 1).max(15);
    let freq_hz = welch.frequencies_hz();
    let nyquist_bin = freq_hz.len().saturating_sub(1);
    let mut curves = VibeCurves {
        freq_hz: freq_hz.clone(),
        axes: Vec::new(),
    };
    let mut all = Vec::new();
    let mut segments = 0;
    for (a, name) in AXES.iter().enumerate() {
        let s = welch.psd(&ch.x[a], &ch.valid);
        segments = s.segments;
        let l: Vec<f64> = s.psd.iter().map(|p| spectral::to_db(*p)).collect();
        let floor = median_filter(&l, floor_width);
        all.extend(axis_peaks(name, &l, &floor, df, nyquist_bin));
        curves.axes.push(AxisPsd {
            psd_db: l,
            floor_db: floor,
            filtered_db: None,
        });
    }
    let mut peaks = merge(all, df);
    let notches = recommend(&mut peaks, ch.rate_hz, df);
    let mut notes = Vec::new();
    if ch.non_finite > 0 {
        notes.push(format!(
            "{} samples with a non-finite value were skipped",
            ch.non_finite
        ));
    }
    if ch.out_of_range > 0 {
        notes.push(format!(
            "{} samples outside the physical ranges (gyro ±{} rad/s, accelerometer ±{} m/s²) were skipped like a pause",
            ch.out_of_range,
            limits::GYRO_RADPS,
            limits::ACCEL_MPS2
        ));
    }
    if ch.breaks > 0 {
        notes.push(format!(
            "the record breaks {} time(s) (an interval outside 0.5–1.5 sampling intervals); no segment spans a break",
            ch.breaks
        ));
    }
    if segments < MIN_SEGMENTS {
        notes.push(format!(
            "only {segments} Welch segment(s) of {nperseg} samples: the spectrum is coarse; record longer"
        ));
    }
    if peaks.is_empty() {
        notes.push(format!(
            "no line stands {PROMINENCE_DB:.0} dB above the noise floor: no notch is needed"
        ));
    }
    let mut filtered_compared = false;
    if let Some(f) = filtered
        && let Ok(fc) = channels(f, FILTERED_TOPIC)
        && (fc.rate_hz - ch.rate_hz).abs() <= 0.01 * ch.rate_hz
        && let Some(fw) = Welch::new(ch.rate_hz, nperseg)
    {
        for (a, axis) in curves.axes.iter_mut().enumerate() {
            let s = fw.psd(&fc.x[a], &fc.valid);
            if s.segments > 0 {
                axis.filtered_db = Some(s.psd.iter().map(|p| spectral::to_db(*p)).collect());
                filtered_compared = true;
            }
        }
        for p in &mut peaks {
            let drops: Vec<f64> = p
                .axes
                .iter()
                .filter_map(|on| {
                    let a = AXES.iter().position(|n| *n == on.axis)?;
                    let raw =
                        spectral::interpolate(&freq_hz, &curves.axes[a].psd_db, on.frequency_hz)?;
                    let filt = spectral::interpolate(
                        &freq_hz,
                        curves.axes[a].filtered_db.as_deref()?,
                        on.frequency_hz,
                    )?;
                    Some(raw - filt)
                })
                .collect();
            if !drops.is_empty() {
                p.filtered_drop_db = Some(drops.iter().sum::<f64>() / drops.len() as f64);
            }
        }
    }
    let mut summary = VibeSummary {
        file: None,
        topic: TOPIC.to_owned(),
        samples: ch.samples,
        non_finite_skipped: ch.non_finite,
        out_of_range_skipped: ch.out_of_range,
        breaks: ch.breaks,
        duration_s: ch.duration_s,
        rate_hz: ch.rate_hz,
        nperseg,
        segments,
        resolution_hz: df,
        prominence_threshold_db: PROMINENCE_DB,
        min_notch_hz: MIN_NOTCH_HZ,
        peaks,
        notches,
        notch_toml: None,
        filtered_compared,
        notes,
        files: Vec::new(),
    };
    if !summary.notches.is_empty() {
        summary.notch_toml = Some(notch_toml(&summary, source_name, write)?);
    }
    Ok((summary, curves))
}

/// Surveys a capture in memory (`/sensors/imu`, and `/filtered/imu` when present).
///
/// # Errors
/// As [`survey`].
pub fn survey_capture(
    capture: &Capture,
    source_name: &str,
    write: NotchWriter<'_>,
) -> Result<(VibeSummary, VibeCurves), AnalysisError> {
    let raw: Vec<Imu> = capture.messages(TOPIC);
    let filtered: Vec<Imu> = capture.messages(FILTERED_TOPIC);
    survey_with_curves(
        &raw,
        (!filtered.is_empty()).then_some(filtered.as_slice()),
        source_name,
        write,
    )
}

/// Writes the notch filter's configuration of fixed notches `(centre Hz, Q)` designed for a
/// rate (Hz), checked to load, or says why it cannot: the notch filter's own writer
/// (`NotchConfig::recommended_toml`), which `heliwind vibe` passes in — report depends on no
/// service.
pub type NotchWriter<'a> = &'a dyn Fn(f64, &[(f64, f64)]) -> Result<String, String>;

/// Reads `capture`, surveys its raw IMU and writes `vibe_spectra.png` (or `.svg`, by `format`),
/// `vibe.json` and — when a notch is recommended — `notch.toml` into `out_dir` (created if
/// needed).
///
/// # Errors
/// [`ReportError::Capture`] for an unreadable capture, [`ReportError::Analysis`] without
/// usable IMU samples, [`ReportError::Write`] / [`ReportError::Plot`] for outputs; every error
/// names its file.
pub fn run_vibe(
    capture: &Path,
    out_dir: &Path,
    write_notch: NotchWriter<'_>,
    format: crate::files::PlotFormat,
) -> Result<VibeSummary, ReportError> {
    let cap = heliwind_shared::capture::read_topics(capture, &[TOPIC, FILTERED_TOPIC])?;
    let name = capture.file_name().map_or_else(
        || capture.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let (mut summary, curves) =
        survey_capture(&cap, &name, write_notch).map_err(|source| ReportError::Analysis {
            file: capture.display().to_string(),
            source,
        })?;
    summary.file = Some(capture.display().to_string());
    crate::create_dir(out_dir)?;
    let plot = format.name(VIBE_PNG);
    crate::plot::draw_vibe(&summary, &curves, &out_dir.join(&plot))?;
    summary.files.push(plot);
    if let Some(toml) = &summary.notch_toml {
        crate::write_file(&out_dir.join(NOTCH_TOML), toml.as_bytes())?;
        summary.files.push(NOTCH_TOML.to_owned());
    }
    summary.files.push(VIBE_JSON.to_owned());
    crate::write_json(&out_dir.join(VIBE_JSON), &summary)?;
    tracing::info!(capture = %capture.display(), out = %out_dir.display(), "vibration survey written");
    Ok(summary)
}
