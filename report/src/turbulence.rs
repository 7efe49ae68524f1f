//! Turbulence: the moving standard deviation of `δW = W − W0` (Eqs. 1–2; the paper's Fig. 16),
//! of the estimate and of the reference, in body axes (`C_I^B δW`, the paper's choice), in NED
//! and in wind axes (along W0, across it to the right, vertical) as wind-stats publishes them.
//!
//! `W0` is each signal's own trailing 60 s horizontal mean (its vertical part is zero, so the
//! vertical δW is W_D); both are rotated into body axes with the estimate's attitude. δW is
//! formed on the analysis grid and its moving σ is the exact time σ over the trailing 60 s
//! window ([`Series::moments`]), counted once the window is at least half covered; the
//! statistics use the points where δW had a full W0 window behind it.

use crate::accuracy::MIN_FILL;
use crate::frames::{dcm_ned_to_body, rotate};
use crate::series::{Grid, Series};
use crate::summary::{TurbulenceAxis, TurbulenceSummary};

/// Window of W0 and of the moving σ, s.
pub const WINDOW_S: f64 = 60.0;

/// MIL-F-8785C low-altitude vertical σ class boundaries (between 0, 0.77, 1.54, 2.31 m/s), m/s.
pub const INTENSITY_BOUNDARIES_MPS: [f64; 3] = [0.385, 1.155, 1.925];

/// The frames, with their axis names.
pub const FRAMES: [(&str, [&str; 3]); 3] = [
    ("body", ["x", "y", "z"]),
    ("ned", ["north", "east", "down"]),
    ("wind", ["along", "across", "vertical"]),
];

/// Moving σ over time, per frame (same order as [`FRAMES`]).
#[derive(Debug, Clone, Default)]
pub struct TurbulenceCurves {
    /// Instants, s.
    pub t_s: Vec<f64>,
    /// The estimate's σ per frame and axis, m/s (NaN where not evaluated).
    pub estimate: Vec<[Vec<f64>; 3]>,
    /// The reference's σ per frame and axis, m/s.
    pub reference: Option<Vec<[Vec<f64>; 3]>>,
}

/// The intensity class of a vertical σ: 0 none, 1 light, 2 moderate, 3 severe.
pub fn intensity(vertical_sigma_mps: f64) -> u32 {
    INTENSITY_BOUNDARIES_MPS
        .iter()
        .filter(|b| vertical_sigma_mps >= **b)
        .count() as u32
}

/// δW of one signal on the grid in the three frames; `None` where the signal or its full W0
/// window (or the attitude) is missing.
fn perturbations(
    grid: &Grid,
    source: &Series<3>,
    on_grid: &[Option<[f64; 3]>],
    attitude: &[Option<[f64; 3]>],
) -> [Vec<Option<[f64; 3]>>; 3] {
    let first = source.info().first_s;
    let mut out: [Vec<Option<[f64; 3]>>; 3] = Default::default();
    for (k, t) in grid.times().enumerate() {
        let w = on_grid.get(k).copied().flatten();
        let w0 = if t >= first + WINDOW_S {
            source.trailing_mean(t, WINDOW_S, MIN_FILL).map(|m| m.0)
        } else {
            None
        };
        let att = attitude.get(k).copied().flatten();
        let (Some(w), Some(w0)) = (w, w0) else {
            out.iter_mut().for_each(|o| o.push(None));
            continue;
        };
        let d = [w[0] - w0[0], w[1] - w0[1], w[2]];
        out[0].push(att.map(|a| rotate(&dcm_ned_to_body(a), d)));
        out[1].push(Some(d));
        let speed = w0[0].hypot(w0[1]);
        let u = if speed > 1e-3 {
            [w0[0] / speed, w0[1] / speed]
        } else {
            [1.0, 0.0]
        };
        // Across: the along unit turned 90° clockwise seen from above (to the right).
        out[2].push(Some([
            d[0] * u[0] + d[1] * u[1],
            -d[0] * u[1] + d[1] * u[0],
            d[2],
        ]));
    }
    out
}

fn moving_sigma_of(grid: &Grid, d: &[Option<[f64; 3]>]) -> Vec<Option<[f64; 3]>> {
    let series = Series::new(grid.times().zip(d).filter_map(|(t, v)| v.map(|v| (t, v))));
    grid.times()
        .map(|t| {
            let m = series.moments(t - WINDOW_S, t);
            (m.covered_s >= MIN_FILL * WINDOW_S)
                .then(|| m.std())
                .flatten()
        })
        .collect()
}

/// The moving σ of estimate and reference.
pub fn moving_sigma(
    grid: &Grid,
    est: &Series<3>,
    est_grid: &[Option<[f64; 3]>],
    reference: Option<&Series<3>>,
    ref_grid: Option<&[Option<[f64; 3]>]>,
    attitude: &[Option<[f64; 3]>],
) -> (TurbulenceSummary, Option<TurbulenceCurves>) {
    let est_d = perturbations(grid, est, est_grid, attitude);
    let ref_d = match (reference, ref_grid) {
        (Some(r), Some(g)) => Some(perturbations(grid, r, g, attitude)),
        _ => None,
    };
    let est_s: Vec<Vec<Option<[f64; 3]>>> =
        est_d.iter().map(|d| moving_sigma_of(grid, d)).collect();
    let ref_s: Option<Vec<Vec<Option<[f64; 3]>>>> = ref_d
        .as_ref()
        .map(|rd| rd.iter().map(|d| moving_sigma_of(grid, d)).collect());
    let from_s = est.info().first_s + WINDOW_S + MIN_FILL * WINDOW_S;
    let mut summary = TurbulenceSummary {
        evaluated: false,
        note: None,
        window_s: WINDOW_S,
        from_s,
        points: 0,
        axes: Vec::new(),
        estimate_intensity: None,
        reference_intensity: None,
    };
    let nan = |v: Option<[f64; 3]>, i: usize| v.map_or(f64::NAN, |v| v[i]);
    let curves = TurbulenceCurves {
        t_s: grid.times().collect(),
        estimate: est_s
            .iter()
            .map(|s| std::array::from_fn(|i| s.iter().map(|v| nan(*v, i)).collect()))
            .collect(),
        reference: ref_s.as_ref().map(|rs| {
            rs.iter()
                .map(|s| std::array::from_fn(|i| s.iter().map(|v| nan(*v, i)).collect()))
                .collect()
        }),
    };
    let mut points = 0;
    for (f, (frame, names)) in FRAMES.iter().enumerate() {
        for (i, name) in names.iter().enumerate() {
            let (mut se, mut sr, mut sd2, mut n) = (0.0, 0.0, 0.0, 0usize);
            let mut last_e = None;
            let mut last_r = None;
            for k in 0..grid.n {
                let Some(e) = est_s[f][k] else { continue };
                let r = ref_s.as_ref().map(|rs| rs[f][k]);
                match r {
                    Some(None) => continue,
                    Some(Some(r)) => {
                        sr += r[i];
                        sd2 += (e[i] - r[i]).powi(2);
                        last_r = Some(r[i]);
                    }
                    None => {}
                }
                se += e[i];
                n += 1;
                last_e = Some(e[i]);
            }
            if n == 0 {
                continue;
            }
            points = points.max(n);
            let nf = n as f64;
            let has_ref = ref_s.is_some();
            summary.axes.push(TurbulenceAxis {
                frame: (*frame).to_owned(),
                axis: (*name).to_owned(),
                estimate_mean_sigma_mps: se / nf,
                reference_mean_sigma_mps: has_ref.then_some(sr / nf),
                sigma_ratio: (has_ref && sr > 0.0).then_some(se / sr),
                rms_difference_mps: has_ref.then_some((sd2 / nf).sqrt()),
                estimate_final_sigma_mps: last_e.unwrap_or(f64::NAN),
                reference_final_sigma_mps: last_r,
            });
            if *frame == "wind" && i == 2 {
                summary.estimate_intensity = last_e.map(intensity);
                summary.reference_intensity = last_r.map(intensity);
            }
        }
    }
    summary.points = points;
    summary.evaluated = !summary.axes.is_empty();
    if !summary.evaluated {
        summary.note = Some(format!(
            "not evaluated: the moving σ needs the {WINDOW_S:.0} s mean W0 and then half a window of δW \
             ({:.0} s of overlapping estimate{}); the log has {:.1} s",
            WINDOW_S * (1.0 + MIN_FILL),
            if reference.is_some() {
                " and reference"
            } else {
                ""
            },
            est.info().last_s - est.info().first_s
        ));
        return (summary, None);
    }
    (summary, Some(curves))
}
