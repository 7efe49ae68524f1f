//! The frequency-domain comparison of the paper's Figs. 5 and 6 (13 and 14 with the wind model):
//! PSDs of estimate and reference per axis, in NED and in body axes, their magnitude ratio, the
//! coherence and the tracking bandwidth ([`crate::spectral`] has the definitions).
//!
//! Both signals are first put on the common uniform analysis grid (cell means, see
//! [`crate::series`]); for the body axes both are rotated with the *estimate's* attitude through
//! the DCM of Eq. 7, as the paper does (the wind in body axes is what the model feels). Segments
//! are 51.2 s long where the log allows at least eight of them (a bin spacing of 0.12 rad/s),
//! shorter otherwise, and never below 64 samples. The PSDs are plotted as estimated; the
//! magnitude ratio, coherence and phase (plotted, reported and used for the bandwidth) come from
//! the spectra smoothed over 1/6-octave bands.

use crate::frames::{dcm_ned_to_body, rotate};
use crate::series::Grid;
use crate::spectral::{self, Welch};
use crate::summary::{AxisSpectrum, ResponsePoint, SpectraSummary};

/// Target segment duration, s.
pub const SEGMENT_S: f64 = 51.2;

/// Fewest samples in a segment.
pub const MIN_SEGMENT: usize = 64;

/// Segments wanted before the segment is shortened.
pub const MIN_SEGMENTS: usize = 8;

/// Band of the smoothing applied before the ratio, coherence and bandwidth are read, octaves.
pub const SMOOTHING_OCTAVES: f64 = 1.0 / 6.0;

/// Frequencies at which the response is reported, rad/s.
pub const RESPONSE_AT_RADPS: [f64; 6] = [0.5, 1.0, 2.0, 5.0, 10.0, 20.0];

/// Axis names per frame.
pub const NED_AXES: [&str; 3] = ["north", "east", "down"];
/// Axis names of the body frame.
pub const BODY_AXES: [&str; 3] = ["x", "y", "z"];

/// The spectra of one axis, for the plots and `spectra.json`.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct AxisCurves {
    /// Axis name.
    pub axis: String,
    /// PSD of the estimate, (m/s)²/Hz.
    pub estimate_psd: Vec<f64>,
    /// PSD of the reference, (m/s)²/Hz.
    pub reference_psd: Option<Vec<f64>>,
    /// Magnitude ratio (1/6-octave smoothed), dB.
    pub ratio_db: Option<Vec<f64>>,
    /// Coherence (1/6-octave smoothed).
    pub coherence: Option<Vec<f64>>,
    /// Phase of H1 (1/6-octave smoothed), degrees.
    pub phase_deg: Option<Vec<f64>>,
    /// Tracking bandwidth, rad/s.
    pub bandwidth_radps: Option<f64>,
}

/// The spectra of one frame.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct FrameSpectra {
    /// `ned` or `body`.
    pub frame: String,
    /// Bin frequencies, rad/s.
    pub freq_radps: Vec<f64>,
    /// Per axis.
    pub axes: Vec<AxisCurves>,
}

fn not_evaluated(note: String) -> SpectraSummary {
    SpectraSummary {
        evaluated: false,
        note: Some(note),
        rate_hz: 0.0,
        nperseg: 0,
        segments: 0,
        resolution_radps: 0.0,
        nyquist_radps: 0.0,
        criterion: criterion(),
        axes: Vec::new(),
    }
}

fn criterion() -> String {
    format!(
        "highest frequency up to which coherence >= {} and 10*log10(Pyy/Pxx) stays within +-{} dB",
        spectral::MIN_COHERENCE,
        spectral::MAX_RATIO_DB
    )
}

/// One frame's signals on the grid: estimate and reference per axis and where both are valid.
struct FrameSignals {
    frame: &'static str,
    axes: [&'static str; 3],
    estimate: [Vec<f64>; 3],
    reference: [Vec<f64>; 3],
    valid: Vec<bool>,
}

fn std_of(x: &[f64], valid: &[bool]) -> f64 {
    let v: Vec<f64> = x
        .iter()
        .zip(valid)
        .filter(|(_, ok)| **ok)
        .map(|(x, _)| *x)
        .collect();
    if v.is_empty() {
        return f64::NAN;
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
}

/// Spectra of the estimate (and the reference) on `grid`.
pub fn compare(
    grid: &Grid,
    est: &[Option<[f64; 3]>],
    reference: Option<&[Option<[f64; 3]>]>,
    attitude: &[Option<[f64; 3]>],
) -> (SpectraSummary, Vec<FrameSpectra>) {
    let n = grid.n;
    let fs = grid.rate_hz();
    let mut frames: Vec<FrameSignals> = Vec::new();
    let ned_valid: Vec<bool> = (0..n)
        .map(|k| {
            est.get(k).is_some_and(Option::is_some)
                && reference.is_none_or(|r| r.get(k).is_some_and(Option::is_some))
        })
        .collect();
    let pick = |s: Option<&[Option<[f64; 3]>]>, k: usize, i: usize| {
        s.and_then(|s| s.get(k).copied().flatten())
            .map_or(0.0, |v| v[i])
    };
    frames.push(FrameSignals {
        frame: "ned",
        axes: NED_AXES,
        estimate: std::array::from_fn(|i| (0..n).map(|k| pick(Some(est), k, i)).collect()),
        reference: std::array::from_fn(|i| (0..n).map(|k| pick(reference, k, i)).collect()),
        valid: ned_valid.clone(),
    });
    let mut body_est: [Vec<f64>; 3] = Default::default();
    let mut body_ref: [Vec<f64>; 3] = Default::default();
    let mut body_valid = Vec::with_capacity(n);
    for (k, ned_ok) in ned_valid.iter().enumerate() {
        let att = attitude.get(k).copied().flatten();
        let ok = *ned_ok && att.is_some();
        let c = dcm_ned_to_body(att.unwrap_or([0.0; 3]));
        let e = rotate(
            &c,
            [
                pick(Some(est), k, 0),
                pick(Some(est), k, 1),
                pick(Some(est), k, 2),
            ],
        );
        let r = rotate(
            &c,
            [
                pick(reference, k, 0),
                pick(reference, k, 1),
                pick(reference, k, 2),
            ],
        );
        for i in 0..3 {
            body_est[i].push(e[i]);
            body_ref[i].push(r[i]);
        }
        body_valid.push(ok);
    }
    frames.push(FrameSignals {
        frame: "body",
        axes: BODY_AXES,
        estimate: body_est,
        reference: body_ref,
        valid: body_valid,
    });

    let target = (SEGMENT_S * fs).round().max(MIN_SEGMENT as f64) as usize;
    let Some(nperseg) = spectral::pick_nperseg(&ned_valid, target, MIN_SEGMENT, MIN_SEGMENTS)
    else {
        let valid_s = ned_valid.iter().filter(|v| **v).count() as f64 / fs;
        return (
            not_evaluated(format!(
                "not evaluated: no stretch of {MIN_SEGMENT} consecutive valid samples at {fs:.0} Hz \
                 ({:.1} s){}; {valid_s:.1} s valid in all",
                MIN_SEGMENT as f64 / fs,
                if reference.is_some() {
                    " with both estimate and reference"
                } else {
                    ""
                }
            )),
            Vec::new(),
        );
    };
    let Some(welch) = Welch::new(fs, nperseg) else {
        return (
            not_evaluated(format!("not evaluated: bad analysis grid ({fs} Hz)")),
            Vec::new(),
        );
    };
    let freq_radps: Vec<f64> = welch
        .frequencies_hz()
        .iter()
        .map(|f| f * std::f64::consts::TAU)
        .collect();
    let nyquist = freq_radps.last().copied().unwrap_or(0.0);
    let mut axes = Vec::new();
    let mut curves = Vec::new();
    let mut segments = 0;
    for FrameSignals {
        frame,
        axes: names,
        estimate: e,
        reference: r,
        valid,
    } in &frames
    {
        let mut fc = FrameSpectra {
            frame: (*frame).to_owned(),
            freq_radps: freq_radps.clone(),
            axes: Vec::new(),
        };
        for i in 0..3 {
            let mut summary = AxisSpectrum {
                frame: (*frame).to_owned(),
                axis: names[i].to_owned(),
                estimate_std_mps: std_of(&e[i], valid),
                reference_std_mps: None,
                bandwidth_radps: None,
                limited_by: None,
                response: Vec::new(),
            };
            let mut ac = AxisCurves {
                axis: names[i].to_owned(),
                ..AxisCurves::default()
            };
            if reference.is_some() {
                let c = welch.cross(&r[i], &e[i], valid);
                segments = segments.max(c.segments);
                let smooth = c.smoothed(SMOOTHING_OCTAVES);
                let ratio = smooth.ratio_db();
                let coh = smooth.coherence();
                let phase = smooth.phase_deg();
                let bw = spectral::tracking_bandwidth(&freq_radps, &ratio, &coh);
                summary.reference_std_mps = Some(std_of(&r[i], valid));
                summary.set_bandwidth(bw);
                summary.response = RESPONSE_AT_RADPS
                    .iter()
                    .filter(|w| **w <= nyquist)
                    .filter_map(|&w| {
                        Some(ResponsePoint {
                            radps: w,
                            ratio_db: spectral::interpolate(&freq_radps, &ratio, w)?,
                            coherence: spectral::interpolate(&freq_radps, &coh, w)?,
                            phase_deg: spectral::interpolate(&freq_radps, &phase, w)?,
                        })
                    })
                    .collect();
                ac.estimate_psd = c.pyy;
                ac.reference_psd = Some(c.pxx);
                ac.ratio_db = Some(ratio);
                ac.coherence = Some(coh);
                ac.phase_deg = Some(phase);
                ac.bandwidth_radps = bw.radps;
            } else {
                let s = welch.psd(&e[i], valid);
                segments = segments.max(s.segments);
                ac.estimate_psd = s.psd;
            }
            axes.push(summary);
            fc.axes.push(ac);
        }
        curves.push(fc);
    }
    let note = (segments < MIN_SEGMENTS).then(|| {
        format!(
            "only {segments} Welch segment(s) of {:.1} s: spectra and coherence are coarse",
            nperseg as f64 / fs
        )
    });
    (
        SpectraSummary {
            evaluated: true,
            note,
            rate_hz: fs,
            nperseg,
            segments,
            resolution_radps: welch.resolution_hz() * std::f64::consts::TAU,
            nyquist_radps: nyquist,
            criterion: criterion(),
            axes,
        },
        curves,
    )
}
