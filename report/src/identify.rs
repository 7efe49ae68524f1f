//! `heliwind identify`: the paper's gust-model identification (method.md §7, Eqs. 54–62),
//! open, from one flight with a wind reference.
//!
//! 1. **Signals** on a 50 Hz grid: the outputs `y = [a_x a_y a_z p q r]` (accelerometer and
//!    gyro, the notch-filtered IMU when the file has it), the controls `u` each delayed by its
//!    `delay_s`, and the body wind `V_wind = C W` (rotated with the INS attitude) from
//!    `/truth/wind`, or else from `/reference/anemometer` advanced by its lag (below). Each
//!    channel's mean is removed.
//!
//!    **The anemometer's lag.** A ground anemometer upwind sees each eddy before the helicopter
//!    does, `distance / wind speed` earlier. The lag is found against the one sensor on board
//!    that reads the wind at the helicopter without a model, the Pitot: the body-x wind
//!    `U_w = u − V_i` (INS velocity in body axes minus the Pitot's airspeed, where the Pitot
//!    reads above [`PITOT_MIN_MPS`]) against the anemometer's wind projected on the same body
//!    x axis, `x_C(t) · W(t − τ)`, both without the anemometer's mean wind (its projection on
//!    a turning body x would correlate them whatever the turbulence), by the normalised
//!    cross-correlation for `|τ| ≤` [`LAG_SEARCH_S`]: whole grid intervals, then tenths of one
//!    around the best, the peak refined by a parabola. The air reaches the helicopter `τ`
//!    after it passed the anemometer at the helicopter's mean position, later by `Δξ/V` where
//!    it is `Δξ` further downwind (INS position, the anemometer's mean wind `V`: Taylor's
//!    frozen field); the search and the wind used for the responses both take that into
//!    account. A correlation below [`MIN_LAG_CORRELATION`] is refused: the lag is not known.
//!    (`heliwind report` finds the lag against the estimate; a capture has none.)
//! 2. **The control contribution removed** (Eq. 54) in the frequency domain, segment by
//!    segment: `y_w(ω) = y(ω) − H_uy(ω) u(ω)` with `H_uy` the vehicle's linear model
//!    (Eq. 13), `x = (jωI − A)⁻¹ B u`, `a = ẋ_{u v w} − (gravity)`, `[p q r] = x_{p q r}`.
//! 3. **Frequency responses** of `y_w` to the three body-wind components from the averaged
//!    cross spectra (Welch, Hann, 20.48 s segments, 50 % overlap; averaged over 1/6 octave
//!    around 40 log-spaced frequencies in the band): `Ĥ = (S_ww⁻¹ S_wy)ᵀ`, three inputs at once
//!    (the components are correlated), with the partial coherence of each input–output pair.
//!    The paper had only power spectra and filled the phase from its model (Eqs. 60–62); with
//!    a time-domain reference the cross spectra give the phase and the coherence directly.
//! 4. **The fit** of the parametric model (Eqs. 48–53 without controls, Eq. 59) to every
//!    response that has at least [`MIN_POINTS`] frequencies with partial coherence
//!    ≥ [`MIN_COHERENCE`], by Levenberg–Marquardt (`rmpfit`) on Tischler's cost, per response
//!    `J = 20/n_ω Σ W_γ [(20 log|Ĥ| − 20 log|H|)² + 0.01745 (∠Ĥ − ∠H)²]`,
//!    `W_γ = [1.58 (1 − e^{−γ²})]²` (phase in degrees). The parameters: τ_ug τ_vg τ_qg τ_rg,
//!    k_qg^ug, k_rg^vg and the 24 entries of M_g, from several starts (the best kept). Then a
//!    stepwise reduction: the M_g entry with the largest relative Cramér–Rao bound is fixed
//!    at 0 and the fit repeated, kept so while the cost stays within 5 % of the full model's.
//!    Every parameter whose bound exceeds 20 % of its value is reported as not identified.
//!
//! The model is the estimator's (method.md §7 as `services/estimator/src/model.rs` reads it):
//! in the force rows the linear model is scaled by m/m_c as the physical mass form does; A_q,
//! A_r are A's q, r columns in the force, moment and flapping rows. A hover trim is assumed
//! (the paper's condition; A then has no kinematic part).

// Index loops over rows and columns read as the matrix equations they implement.
#![allow(clippy::needless_range_loop)]

use std::f64::consts::{LN_10, TAU};
use std::path::Path;

use heliwind_shared::capture;
use heliwind_shared::frames::{dcm_ned_to_body, rotate};
use heliwind_shared::messages::{Air, Anemometer, Controls, Imu, Ins, TruthWind};
use heliwind_shared::topics;
use heliwind_shared::vehicle::limits::GUST_TAU_S;
use heliwind_shared::vehicle::{CONTROLS, GUST_COUPLING_ROWS, GUST_STATES, Gust, STATES, Vehicle};
use nalgebra::{Complex, SMatrix, SVector};
use rmpfit::{MPConfig, MPFitter, MPPar, MPResult};
use rustfft::FftPlanner;

use crate::spectral;

/// Outputs of the responses (the paper's Eq. 57 without the body accelerations and w, which
/// are not measured directly).
pub const OUTPUTS: [&str; 6] = ["a_x", "a_y", "a_z", "p", "q", "r"];
/// Inputs of the responses: the body wind.
pub const INPUTS: [&str; 3] = ["U_w", "V_w", "W_w"];
/// Analysis grid, Hz.
pub const GRID_HZ: f64 = 50.0;
/// Segment length, samples (20.48 s).
pub const NPERSEG: usize = 1024;
/// Band of the fit, rad/s.
pub const BAND_RADPS: [f64; 2] = [0.5, 30.0];
/// Analysis frequencies (log-spaced over the band).
pub const FREQUENCIES: usize = 40;
/// Least partial coherence of a frequency used in the fit (Tischler's guideline).
pub const MIN_COHERENCE: f64 = 0.6;
/// Fewest usable frequencies of a response used in the fit.
pub const MIN_POINTS: usize = 5;
/// Largest Cramér–Rao bound of an identified parameter, fraction of its value.
pub const MAX_CRAMER_RAO: f64 = 0.2;
/// Shortest time constant the fit tries, s.
pub const MIN_TAU_S: f64 = 0.01;
/// How much the cost may rise when an M_g entry is fixed at 0 (ratio to the full model's).
pub const MAX_COST_RISE: f64 = 1.05;
/// Lags of the anemometer searched: ±this, s.
pub const LAG_SEARCH_S: f64 = 15.0;
/// Least correlation of the anemometer's body-x wind with the Pitot's for its lag to be used.
/// Turbulence stays correlated for seconds, so over a minute chance alone gives ~0.6 at the best
/// of 1500 lags (another flight's anemometer against this flight's Pitot: 0.59); the same
/// flight's reads 0.97–0.98 (tests).
pub const MIN_LAG_CORRELATION: f64 = 0.8;
/// Least Pitot reading used for the lag, m/s (below, a Pitot reads nothing useful).
pub const PITOT_MIN_MPS: f64 = 1.5;
/// Parameters of the fit: 4 time constants, 2 gains, M_g's 24 entries.
pub const PARAMS: usize = GUST_STATES + 2 + GUST_COUPLING_ROWS * GUST_STATES;

/// The names of the parameters, in the fit's order.
pub fn parameter_names() -> Vec<String> {
    let mut names: Vec<String> = ["tau_ug", "tau_vg", "tau_qg", "tau_rg", "k_qg_ug", "k_rg_vg"]
        .iter()
        .map(|s| (*s).to_owned())
        .collect();
    for row in ["u", "v", "w", "p", "q", "r"] {
        for col in ["ug", "vg", "qg", "rg"] {
            names.push(format!("m_g[{row}][{col}]"));
        }
    }
    names
}

type C = Complex<f64>;
/// A response per output `[a_x a_y a_z p q r]` and input `[U_w V_w W_w]`.
type Responses = [[C; 3]; 6];
/// A coherence per output and input.
type Coherences = [[f64; 3]; 6];

/// Why an identification cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    /// The file cannot be read.
    #[error(transparent)]
    Capture(#[from] capture::CaptureError),
    /// The file lacks what the identification needs.
    #[error("{file}: {reason}")]
    Data {
        /// The capture or log.
        file: String,
        /// What is missing.
        reason: String,
    },
    /// The optimiser failed.
    #[error("the fit failed: {0}")]
    Fit(String),
}

/// One response of the fit: its cost (the paper's Table 2) and its curves (Figs. 8–10).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Response {
    /// Output, one of [`OUTPUTS`].
    pub output: &'static str,
    /// Input, one of [`INPUTS`].
    pub input: &'static str,
    /// Tischler's cost of the identified model.
    pub cost: f64,
    /// Frequencies used, rad/s.
    pub freq_radps: Vec<f64>,
    /// Test magnitude, dB, at those frequencies.
    pub test_db: Vec<f64>,
    /// Test phase, degrees.
    pub test_deg: Vec<f64>,
    /// Identified model's magnitude, dB.
    pub model_db: Vec<f64>,
    /// Identified model's phase, degrees.
    pub model_deg: Vec<f64>,
    /// Partial coherence.
    pub coherence: Vec<f64>,
}

/// One identified parameter.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Parameter {
    /// Name ([`parameter_names`]).
    pub name: String,
    /// Value, SI.
    pub value: f64,
    /// Cramér–Rao bound (1σ), SI; `None` when fixed.
    pub cramer_rao: Option<f64>,
    /// Whether the data identify it (bound within [`MAX_CRAMER_RAO`] of the value, and not
    /// held at a bound of the fit).
    pub identified: bool,
    /// Held at a bound of the fit (a time constant at 0.01 s or at the 10 s limit).
    pub at_bound: bool,
    /// Fixed at 0 because the data could not tell it from zero.
    pub fixed_at_zero: bool,
}

/// Where the identification's wind came from.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "topic", rename_all = "snake_case")]
pub enum WindReference {
    /// `/truth/wind`, the wind at the CG.
    Truth,
    /// `/reference/anemometer`, used `lag_s` later (its lag behind the Pitot's body-x wind).
    Anemometer {
        /// The lag applied, s (> 0: the anemometer sees the wind first).
        lag_s: f64,
        /// The normalised cross-correlation at that lag.
        correlation: f64,
    },
}

/// The result of an identification.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Identification {
    /// The identified gust model.
    pub gust: Gust,
    /// The wind reference the responses were measured against.
    pub reference: WindReference,
    /// The responses in the fit.
    pub responses: Vec<Response>,
    /// The mean of their costs.
    pub average_cost: f64,
    /// Every parameter.
    pub parameters: Vec<Parameter>,
    /// Welch segments averaged.
    pub segments: usize,
    /// Seconds of data used.
    pub duration_s: f64,
}

/// The linear model's parts the responses need, in the physical mass form.
struct Plant {
    a: SMatrix<f64, STATES, STATES>,
    b: SMatrix<f64, STATES, CONTROLS>,
    /// m/m_c, the scale of the force rows.
    force_scale: f64,
}

impl Plant {
    fn of(vehicle: &Vehicle) -> Plant {
        let force_scale = vehicle.mass.base_kg / vehicle.mass.current_kg;
        let mut a = SMatrix::<f64, STATES, STATES>::from_fn(|i, j| vehicle.a[i][j]);
        let mut b = SMatrix::<f64, STATES, CONTROLS>::from_fn(|i, j| vehicle.b[i][j]);
        for i in 0..3 {
            for j in 0..STATES {
                // Gravity (the Φ, Θ, Ψ columns) is kinematics, not the rotor's force.
                if !(6..9).contains(&j) {
                    a[(i, j)] *= force_scale;
                }
            }
            for j in 0..CONTROLS {
                b[(i, j)] *= force_scale;
            }
        }
        Plant { a, b, force_scale }
    }

    /// `(jωI − A)` factorised, for the responses at `w`.
    fn resolvent(
        &self,
        w: f64,
    ) -> nalgebra::LU<C, nalgebra::Const<STATES>, nalgebra::Const<STATES>> {
        let m = SMatrix::<C, STATES, STATES>::from_fn(|i, j| {
            let d = if i == j {
                C::new(0.0, w)
            } else {
                C::new(0.0, 0.0)
            };
            d - C::new(self.a[(i, j)], 0.0)
        });
        m.lu()
    }

    /// The outputs `[a_x a_y a_z p q r]` of a state response `x` at `w` (`ẋ = jωx`).
    fn outputs(&self, x: &SVector<C, STATES>, w: f64) -> [C; 6] {
        let jw = C::new(0.0, w);
        let mut y = [C::new(0.0, 0.0); 6];
        for i in 0..3 {
            let gravity: C = (6..9).map(|j| x[j] * self.a[(i, j)]).sum();
            y[i] = jw * x[i] - gravity;
            y[3 + i] = x[3 + i];
        }
        y
    }
}

/// The gust model's frequency response at one analysis frequency.
struct ModelAt {
    w: f64,
    lu: nalgebra::LU<C, nalgebra::Const<STATES>, nalgebra::Const<STATES>>,
}

/// The parametric model's response `H(ω)` (6 outputs × 3 inputs) for parameters `p`.
fn model_response(plant: &Plant, at: &ModelAt, p: &[f64]) -> [[C; 3]; 6] {
    let w = at.w;
    let jw = C::new(0.0, w);
    let one = C::new(1.0, 0.0);
    let (tau, kq, kr) = ([p[0], p[1], p[2], p[3]], p[4], p[5]);
    let m_g = |i: usize, k: usize| p[6 + i * GUST_STATES + k];
    let mut out = [[C::new(0.0, 0.0); 3]; 6];
    for j in 0..3 {
        // Eqs. 46–47 for a unit body wind along j.
        let ug = if j == 0 {
            -one / (one + jw * tau[0])
        } else {
            C::new(0.0, 0.0)
        };
        let vg = if j == 1 {
            -one / (one + jw * tau[1])
        } else {
            C::new(0.0, 0.0)
        };
        let (ug_dot, vg_dot) = (jw * ug, jw * vg);
        let qg = -(ug_dot * kq) / (one + jw * tau[2]);
        let rg = -(vg_dot * kr) / (one + jw * tau[3]);
        let g_dot = [ug_dot, vg_dot, jw * qg, jw * rg];
        let mut rhs = SVector::<C, STATES>::zeros();
        for i in 0..STATES {
            // G = −A[:, u v w] (the relative velocity, Eq. 24).
            rhs[i] = C::new(-plant.a[(i, j)], 0.0);
            if !(6..9).contains(&i) {
                rhs[i] += qg * plant.a[(i, 4)] + rg * plant.a[(i, 5)];
            }
            if i < GUST_COUPLING_ROWS {
                let scale = if i < 3 { plant.force_scale } else { 1.0 };
                let coupled: C = (0..GUST_STATES).map(|k| g_dot[k] * m_g(i, k)).sum();
                rhs[i] -= coupled * scale;
            }
        }
        // `identify_from` refuses a model whose resolvent is singular at an analysis frequency.
        let x = at.lu.solve(&rhs).unwrap_or_else(SVector::zeros);
        let y = plant.outputs(&x, w);
        for (i, yi) in y.iter().enumerate() {
            out[i][j] = *yi;
        }
    }
    out
}

/// The measured signals on the grid.
struct Signals {
    y: [Vec<f64>; 6],
    u: [Vec<f64>; CONTROLS],
    w: [Vec<f64>; 3],
    valid: Vec<bool>,
    reference: WindReference,
}

/// Linear interpolation in a time-sorted series at increasing times.
struct Cursor<'a, const K: usize> {
    samples: &'a [(f64, [f64; K])],
    at: usize,
}

impl<'a, const K: usize> Cursor<'a, K> {
    fn new(samples: &'a [(f64, [f64; K])]) -> Self {
        Cursor { samples, at: 0 }
    }

    fn advance(&mut self, t: f64) -> Option<usize> {
        while self.at + 1 < self.samples.len() && self.samples[self.at + 1].0 <= t {
            self.at += 1;
        }
        (self.samples.get(self.at)?.0 <= t).then_some(self.at)
    }

    /// The latest sample at or before `t` (a hold), if it is at most `max_age_s` old.
    fn hold(&mut self, t: f64, max_age_s: f64) -> Option<[f64; K]> {
        let i = self.advance(t)?;
        let (ts, v) = self.samples[i];
        (t - ts <= max_age_s).then_some(v)
    }

    /// The value at `t` between the samples around it, if they are at most `max_gap_s` apart.
    fn interpolate(&mut self, t: f64, max_gap_s: f64) -> Option<[f64; K]> {
        let i = self.advance(t)?;
        let (t0, v0) = self.samples[i];
        let (t1, v1) = *self.samples.get(i + 1)?;
        if t1 - t0 > max_gap_s || t1 <= t0 {
            return None;
        }
        let f = (t - t0) / (t1 - t0);
        Some(std::array::from_fn(|k| v0[k] + f * (v1[k] - v0[k])))
    }
}

fn series<T, const K: usize>(
    msgs: &[T],
    f: impl Fn(&T) -> (u64, [f64; K]),
) -> Vec<(f64, [f64; K])> {
    let mut out: Vec<(f64, [f64; K])> = msgs
        .iter()
        .map(|m| {
            let (t, v) = f(m);
            (t as f64 * 1e-9, v)
        })
        .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

/// The first and last instants of a time-sorted, non-empty series.
fn span<const K: usize>(samples: &[(f64, [f64; K])]) -> (f64, f64) {
    (samples[0].0, samples[samples.len() - 1].0)
}

/// The span the series' spans `(first, last)` share: its start and how many intervals of the
/// analysis grid it holds.
fn common_grid(spans: &[(f64, f64)]) -> (f64, usize) {
    let first = spans.iter().map(|s| s.0).fold(f64::MIN, f64::max);
    let last = spans.iter().map(|s| s.1).fold(f64::MAX, f64::min);
    let n = if last > first {
        ((last - first) / (1.0 / GRID_HZ)) as usize
    } else {
        0
    };
    (first, n)
}

/// How the air the anemometer measured reaches the helicopter (module doc): `lag_s` later at
/// the helicopter's mean position, and later still by its downwind displacement over the
/// advection speed (Taylor's frozen field).
#[derive(Debug, Clone, Copy)]
struct Advection {
    lag_s: f64,
    correlation: f64,
    /// Mean horizontal wind speed at the anemometer, m/s.
    speed_mps: f64,
    /// Unit vector the mean wind blows towards, north and east.
    downwind: [f64; 2],
    /// The helicopter's mean horizontal position, NED, m.
    mean_position_m: [f64; 2],
}

impl Advection {
    /// When the air at the helicopter at `t` (at `position_m`) passed the anemometer.
    fn passed_anemometer_at(&self, t: f64, position_m: [f64; 3]) -> f64 {
        t - self.lag_s - self.downwind_s(position_m)
    }

    /// The extra travel time to `position_m` beyond the mean position, s.
    fn downwind_s(&self, position_m: [f64; 3]) -> f64 {
        ((position_m[0] - self.mean_position_m[0]) * self.downwind[0]
            + (position_m[1] - self.mean_position_m[1]) * self.downwind[1])
            / self.speed_mps
    }
}

/// The linear interpolation of the time-sorted `samples` at `t`, if the samples around it are
/// at most `max_gap_s` apart.
fn interpolate_at<const K: usize>(
    samples: &[(f64, [f64; K])],
    t: f64,
    max_gap_s: f64,
) -> Option<[f64; K]> {
    let i = samples.partition_point(|(ts, _)| *ts <= t);
    let ((t0, v0), (t1, v1)) = (*samples.get(i.checked_sub(1)?)?, *samples.get(i)?);
    if t1 - t0 > max_gap_s || t1 <= t0 {
        return None;
    }
    let f = (t - t0) / (t1 - t0);
    Some(std::array::from_fn(|k| v0[k] + f * (v1[k] - v0[k])))
}

/// Least mean wind at the anemometer for its eddies to be carried to the helicopter, m/s.
const MIN_ADVECTION_MPS: f64 = 1.0;

/// The anemometer's lag behind the Pitot's body-x wind (module doc); `Err` says why it cannot
/// be found.
fn anemometer_lag(
    anemometer: &[(f64, [f64; 3])],
    air: &[(f64, [f64; 1])],
    attitude: &[(f64, [f64; 3])],
    velocity: &[(f64, [f64; 3])],
    position: &[(f64, [f64; 3])],
) -> Result<Advection, String> {
    let mean_of = |samples: &[(f64, [f64; 3])]| -> [f64; 2] {
        let finite: Vec<&[f64; 3]> = samples
            .iter()
            .map(|(_, v)| v)
            .filter(|v| v[0].is_finite() && v[1].is_finite())
            .collect();
        let n = finite.len().max(1) as f64;
        [0, 1].map(|k| finite.iter().map(|v| v[k]).sum::<f64>() / n)
    };
    let mean_wind = mean_of(anemometer);
    let down: Vec<f64> = anemometer
        .iter()
        .map(|(_, w)| w[2])
        .filter(|v| v.is_finite())
        .collect();
    let sustained = [
        mean_wind[0],
        mean_wind[1],
        down.iter().sum::<f64>() / down.len().max(1) as f64,
    ];
    let speed_mps = mean_wind[0].hypot(mean_wind[1]);
    if speed_mps.is_nan() || speed_mps < MIN_ADVECTION_MPS {
        return Err(format!(
            "the mean wind at the anemometer is {speed_mps:.2} m/s: below {MIN_ADVECTION_MPS} m/s it does not carry its eddies to the helicopter, so its lag is not defined"
        ));
    }
    let mut advection = Advection {
        lag_s: 0.0,
        correlation: 0.0,
        speed_mps,
        downwind: mean_wind.map(|w| w / speed_mps),
        mean_position_m: mean_of(position),
    };
    let dt = 1.0 / GRID_HZ;
    let (first, n) = common_grid(&[span(anemometer), span(air), span(attitude), span(velocity)]);
    let max_shift = (LAG_SEARCH_S / dt) as usize;
    // On the grid: the Pitot's body-x wind, body x in NED and the extra travel time to the
    // helicopter (where the Pitot reads); the anemometer's wind.
    let (mut ca, mut cp, mut cn, mut cv, mut cx) = (
        Cursor::new(anemometer),
        Cursor::new(air),
        Cursor::new(attitude),
        Cursor::new(velocity),
        Cursor::new(position),
    );
    let along = |x: &[f64; 3], w: &[f64; 3]| x[0] * w[0] + x[1] * w[1] + x[2] * w[2];
    let turbulence = |w: [f64; 3]| -> [f64; 3] { std::array::from_fn(|k| w[k] - sustained[k]) };
    let mut pitot_wind: Vec<Option<(f64, [f64; 3], f64)>> = Vec::with_capacity(n);
    let mut wind: Vec<Option<[f64; 3]>> = Vec::with_capacity(n);
    for k in 0..n {
        let t = first + k as f64 * dt;
        let w = ca.interpolate(t, 0.1);
        wind.push(
            w.filter(|w| w.iter().all(|v| v.is_finite()))
                .map(turbulence),
        );
        let held = (
            cp.hold(t, 0.05),
            cn.hold(t, 0.1),
            cv.hold(t, 0.1),
            cx.hold(t, 0.1),
        );
        let sample = match held {
            (Some([v_i]), Some(att), Some(v_ned), Some(pos)) if v_i >= PITOT_MIN_MPS => {
                let c = dcm_ned_to_body(att);
                let u = rotate(&c, v_ned)[0];
                let x_axis = [c[0][0], c[0][1], c[0][2]];
                let extra_s = advection.downwind_s(pos);
                // Both sides without the sustained wind: its projection on a turning body x
                // would correlate them whatever the turbulence.
                let gust = u - v_i - along(&x_axis, &sustained);
                (gust.is_finite() && extra_s.is_finite()).then_some((gust, x_axis, extra_s))
            }
            _ => None,
        };
        pitot_wind.push(sample);
    }
    let correlation_of = |pairs: &mut dyn Iterator<Item = (f64, f64)>| -> Option<f64> {
        let (mut count, mut sa, mut sb, mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for (a, b) in pairs {
            count += 1.0;
            sa += a;
            sb += b;
            saa += a * a;
            sbb += b * b;
            sab += a * b;
        }
        if count < NPERSEG as f64 {
            return None;
        }
        let (va, vb) = (saa - sa * sa / count, sbb - sb * sb / count);
        (va > 0.0 && vb > 0.0).then(|| (sab - sa * sb / count) / (va * vb).sqrt())
    };
    // Whole grid intervals first: the anemometer's sample on the grid nearest to the instant.
    let coarse = |shift: isize| -> Option<f64> {
        correlation_of(&mut (0..n).filter_map(|i: usize| {
            let (a, x, extra_s) = pitot_wind[i]?;
            let j = i.checked_add_signed(-shift - (extra_s / dt).round() as isize)?;
            Some((a, along(&x, &(*wind.get(j)?)?)))
        }))
    };
    let best = (-(max_shift as isize)..=max_shift as isize)
        .filter_map(|shift| coarse(shift).map(|r| (shift, r)))
        .max_by(|a, b| a.1.total_cmp(&b.1));
    let Some((shift, _)) = best else {
        return Err(format!(
            "the Pitot (reading ≥ {PITOT_MIN_MPS} m/s) and the anemometer overlap for less than {:.1} s: the anemometer's lag cannot be found",
            NPERSEG as f64 * dt
        ));
    };
    // Then a tenth of an interval around it, the anemometer interpolated at each instant.
    let fine_step = dt / 10.0;
    let fine = |lag_s: f64| -> Option<f64> {
        correlation_of(&mut (0..n).filter_map(|i: usize| {
            let (a, x, extra_s) = pitot_wind[i]?;
            let t = first + i as f64 * dt - lag_s - extra_s;
            Some((
                a,
                along(&x, &turbulence(interpolate_at(anemometer, t, 0.1)?)),
            ))
        }))
    };
    let lags: Vec<f64> = (-15..=15)
        .map(|m| shift as f64 * dt + f64::from(m) * fine_step)
        .collect();
    let r: Vec<Option<f64>> = lags.iter().map(|&l| fine(l)).collect();
    let Some((i, peak)) = r
        .iter()
        .enumerate()
        .filter_map(|(i, v)| v.map(|v| (i, v)))
        .max_by(|a, b| a.1.total_cmp(&b.1))
    else {
        return Err("the anemometer's lag cannot be refined: too little overlap".into());
    };
    if peak < MIN_LAG_CORRELATION {
        return Err(format!(
            "the anemometer's wind correlates with the Pitot's body-x wind at most {peak:.2} (at a lag of {:.2} s; at least {MIN_LAG_CORRELATION} needed): its lag is not known, so it cannot stand for the wind at the helicopter",
            lags[i]
        ));
    }
    // A parabola through the peak and its neighbours.
    let neighbours = (
        i.checked_sub(1).and_then(|k| r[k]),
        r.get(i + 1).copied().flatten(),
    );
    let offset = match neighbours {
        (Some(a), Some(c)) if a - 2.0 * peak + c < 0.0 => 0.5 * (a - c) / (a - 2.0 * peak + c),
        _ => 0.0,
    };
    advection.lag_s = lags[i] + offset * fine_step;
    advection.correlation = peak;
    Ok(advection)
}

fn signals(path: &Path, vehicle: &Vehicle) -> Result<Signals, IdentifyError> {
    let file = path.display().to_string();
    let missing = |topic: &str| IdentifyError::Data {
        file: file.clone(),
        reason: format!("no `{topic}` samples: the identification needs it"),
    };
    let names = [
        topics::SENSORS_IMU.name(),
        topics::FILTERED_IMU.name(),
        topics::SENSORS_INS.name(),
        topics::FCS_CONTROLS.name(),
        topics::TRUTH_WIND.name(),
        topics::REFERENCE_ANEMOMETER.name(),
        topics::SENSORS_AIR.name(),
    ];
    let cap = capture::read_topics(path, &names)?;
    let mut imu: Vec<Imu> = cap.messages(topics::FILTERED_IMU.name());
    if imu.is_empty() {
        imu = cap.messages(topics::SENSORS_IMU.name());
    }
    let ins: Vec<Ins> = cap.messages(topics::SENSORS_INS.name());
    let controls: Vec<Controls> = cap.messages(topics::FCS_CONTROLS.name());
    let truth: Vec<TruthWind> = cap.messages(topics::TRUTH_WIND.name());
    if imu.is_empty() {
        return Err(missing(topics::SENSORS_IMU.name()));
    }
    for (topic, n) in [
        (topics::SENSORS_INS.name(), ins.len()),
        (topics::FCS_CONTROLS.name(), controls.len()),
    ] {
        if n == 0 {
            return Err(missing(topic));
        }
    }
    let imu = series(&imu, |m| {
        let mut v = [0.0; 6];
        v[..3].copy_from_slice(&m.accel_mps2);
        v[3..].copy_from_slice(&m.gyro_radps);
        (m.t_ns, v)
    });
    let velocity = series(&ins, |m| (m.t_ns, m.vel_ned_mps));
    let position = series(&ins, |m| (m.t_ns, m.pos_ned_m));
    let ins = series(&ins, |m| (m.t_ns, m.euler_rad));
    let controls = series(&controls, |m| (m.t_ns, m.controls));
    let (wind, reference) = if truth.is_empty() {
        let anemometer: Vec<Anemometer> = cap.messages(topics::REFERENCE_ANEMOMETER.name());
        if anemometer.is_empty() {
            return Err(IdentifyError::Data {
                file,
                reason: format!(
                    "no `{}` and no `{}` samples: the identification needs a wind reference",
                    topics::TRUTH_WIND.name(),
                    topics::REFERENCE_ANEMOMETER.name()
                ),
            });
        }
        let air: Vec<Air> = cap.messages(topics::SENSORS_AIR.name());
        if air.is_empty() {
            return Err(IdentifyError::Data {
                file,
                reason: format!(
                    "no `{}` samples: the anemometer's lag is found against the Pitot, and without `{}` there is no other wind reference",
                    topics::SENSORS_AIR.name(),
                    topics::TRUTH_WIND.name()
                ),
            });
        }
        let anemometer = series(&anemometer, |m| (m.t_ns, m.wind_ned_mps));
        let air = series(&air, |m| (m.t_ns, [m.airspeed_mps]));
        let advection =
            anemometer_lag(&anemometer, &air, &ins, &velocity, &position).map_err(|reason| {
                IdentifyError::Data {
                    file: file.clone(),
                    reason,
                }
            })?;
        // The wind at the helicopter on a 100 Hz series: the anemometer's at the instant the
        // air passed it.
        let mut cx = Cursor::new(&position);
        let (from, to) = (
            anemometer[0].0 + advection.lag_s,
            anemometer[anemometer.len() - 1].0 + advection.lag_s,
        );
        let wind = (0..((to - from) * 100.0).max(0.0) as usize)
            .map(|k| from + k as f64 * 0.01)
            .filter_map(|t| {
                let pos = cx.hold(t, 0.1)?;
                let w = interpolate_at(&anemometer, advection.passed_anemometer_at(t, pos), 0.1)?;
                Some((t, w))
            })
            .collect();
        let reference = WindReference::Anemometer {
            lag_s: advection.lag_s,
            correlation: advection.correlation,
        };
        (wind, reference)
    } else {
        (
            series(&truth, |m| (m.t_ns, m.wind_ned_mps)),
            WindReference::Truth,
        )
    };
    let max_delay = vehicle.delay_s.iter().copied().fold(0.0, f64::max);
    let (controls_first, controls_last) = span(&controls);
    let (first, n) = common_grid(&[
        span(&imu),
        span(&ins),
        (controls_first + max_delay, controls_last),
        span(&wind),
    ]);
    let dt = 1.0 / GRID_HZ;
    if n < NPERSEG {
        return Err(IdentifyError::Data {
            file,
            reason: format!(
                "{:.1} s of IMU, INS, controls and wind together: the identification needs at least {:.1} s",
                n as f64 * dt,
                NPERSEG as f64 * dt
            ),
        });
    }
    let (mut ci, mut cn, mut cw) = (Cursor::new(&imu), Cursor::new(&ins), Cursor::new(&wind));
    let mut cu: Vec<Cursor<'_, CONTROLS>> = (0..CONTROLS).map(|_| Cursor::new(&controls)).collect();
    let mut s = Signals {
        y: Default::default(),
        u: Default::default(),
        w: Default::default(),
        valid: Vec::with_capacity(n),
        reference,
    };
    for k in 0..n {
        let t = first + k as f64 * dt;
        let y = ci.interpolate(t, 0.05);
        let att = cn.hold(t, 0.1);
        let wn = cw.interpolate(t, 0.1);
        let u: Vec<Option<f64>> = (0..CONTROLS)
            .map(|c| cu[c].hold(t - vehicle.delay_s[c], 0.1).map(|v| v[c]))
            .collect();
        let wb = match (att, wn) {
            (Some(att), Some(wn)) => Some(rotate(&dcm_ned_to_body(att), wn)),
            _ => None,
        };
        let ok = y.is_some()
            && wb.is_some()
            && u.iter().all(Option::is_some)
            && y.iter()
                .flatten()
                .chain(wb.iter().flatten())
                .all(|v| v.is_finite())
            && u.iter().flatten().all(|v| v.is_finite());
        s.valid.push(ok);
        for i in 0..6 {
            s.y[i].push(if ok { y.map_or(0.0, |y| y[i]) } else { 0.0 });
        }
        for (c, uc) in u.iter().enumerate() {
            s.u[c].push(if ok { uc.unwrap_or(0.0) } else { 0.0 });
        }
        for i in 0..3 {
            s.w[i].push(if ok { wb.map_or(0.0, |w| w[i]) } else { 0.0 });
        }
    }
    // Each channel's mean over the valid samples removed.
    let count = s.valid.iter().filter(|v| **v).count().max(1) as f64;
    let valid = s.valid.clone();
    let centre = |x: &mut Vec<f64>| {
        let mean = x
            .iter()
            .zip(&valid)
            .filter(|(_, ok)| **ok)
            .map(|(v, _)| v)
            .sum::<f64>()
            / count;
        for (v, ok) in x.iter_mut().zip(&valid) {
            *v = if *ok { *v - mean } else { 0.0 };
        }
    };
    s.y.iter_mut().for_each(centre);
    s.u.iter_mut().for_each(centre);
    s.w.iter_mut().for_each(centre);
    Ok(s)
}

/// The averaged spectra of one analysis frequency: `S_ww` (3×3), `S_wy` (3×6), `S_yy` (6),
/// with `S_ab = E[conj(a) b]`.
#[derive(Clone)]
struct Spectra {
    ww: SMatrix<C, 3, 3>,
    wy: SMatrix<C, 3, 6>,
    yy: [f64; 6],
}

impl Spectra {
    fn zero() -> Spectra {
        Spectra {
            ww: SMatrix::zeros(),
            wy: SMatrix::zeros(),
            yy: [0.0; 6],
        }
    }

    fn add(&mut self, other: &Spectra) {
        self.ww += other.ww;
        self.wy += other.wy;
        for i in 0..6 {
            self.yy[i] += other.yy[i];
        }
    }

    /// `Ĥ` (6×3) and the partial coherence of each pair; `None` when `S_ww` is singular.
    fn response(&self) -> Option<(Responses, Coherences)> {
        let inv = self.ww.try_inverse()?;
        let ht = inv * self.wy;
        let mut h = [[C::new(0.0, 0.0); 3]; 6];
        let mut coh = [[0.0; 3]; 6];
        for i in 0..6 {
            let mut s = SMatrix::<C, 4, 4>::zeros();
            s.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.ww);
            for j in 0..3 {
                s[(j, 3)] = self.wy[(j, i)];
                s[(3, j)] = self.wy[(j, i)].conj();
            }
            s[(3, 3)] = C::new(self.yy[i], 0.0);
            let p = s.try_inverse()?;
            for j in 0..3 {
                h[i][j] = ht[(j, i)];
                let d = p[(j, j)].re * p[(3, 3)].re;
                coh[i][j] = if d > 0.0 {
                    (p[(j, 3)].norm_sqr() / d).clamp(0.0, 1.0)
                } else {
                    0.0
                };
            }
        }
        Some((h, coh))
    }
}

/// The test responses at the analysis frequencies.
struct Test {
    freq: Vec<f64>,
    h: Vec<[[C; 3]; 6]>,
    coherence: Vec<[[f64; 3]; 6]>,
    segments: usize,
}

/// The test responses, or why there are none.
fn test_responses(s: &Signals, plant: &Plant) -> Result<Test, String> {
    let hop = NPERSEG / 2;
    let starts = spectral::segment_starts(&s.valid, NPERSEG, hop);
    if starts.is_empty() {
        return Err(format!(
            "no stretch of {:.1} s without a gap in IMU, INS, controls and wind",
            NPERSEG as f64 / GRID_HZ
        ));
    }
    let window = spectral::hann(NPERSEG);
    let fft = FftPlanner::<f64>::new().plan_fft_forward(NPERSEG);
    let df = TAU * GRID_HZ / NPERSEG as f64;
    let half = 2f64.powf(1.0 / 12.0);
    let lo_bin = ((BAND_RADPS[0] / half / df).floor() as usize).max(1);
    let hi_bin = ((BAND_RADPS[1] * half / df).ceil() as usize).min(NPERSEG / 2);
    // H_uy at every bin of the band (Eq. 54's control contribution).
    let h_uy: Vec<[[C; CONTROLS]; 6]> = (lo_bin..=hi_bin)
        .map(|k| {
            let w = k as f64 * df;
            let lu = plant.resolvent(w);
            let mut h = [[C::new(0.0, 0.0); CONTROLS]; 6];
            for c in 0..CONTROLS {
                let rhs = SVector::<C, STATES>::from_fn(|i, _| C::new(plant.b[(i, c)], 0.0));
                let x = lu.solve(&rhs).ok_or_else(|| pole_at(w))?;
                for (i, y) in plant.outputs(&x, w).iter().enumerate() {
                    h[i][c] = *y;
                }
            }
            Ok(h)
        })
        .collect::<Result<_, String>>()?;
    let mut bins = vec![Spectra::zero(); hi_bin - lo_bin + 1];
    let transform = |x: &[f64]| -> Vec<C> {
        let mut buf: Vec<C> = x
            .iter()
            .zip(&window)
            .map(|(v, w)| C::new(v * w, 0.0))
            .collect();
        fft.process(&mut buf);
        buf
    };
    for &start in &starts {
        let seg = |x: &Vec<f64>| transform(&x[start..start + NPERSEG]);
        let y: Vec<Vec<C>> = s.y.iter().map(seg).collect();
        let u: Vec<Vec<C>> = s.u.iter().map(seg).collect();
        let w: Vec<Vec<C>> = s.w.iter().map(seg).collect();
        for (b, k) in (lo_bin..=hi_bin).enumerate() {
            let mut yw = [C::new(0.0, 0.0); 6];
            for i in 0..6 {
                yw[i] = y[i][k] - (0..CONTROLS).map(|c| h_uy[b][i][c] * u[c][k]).sum::<C>();
            }
            let sp = &mut bins[b];
            for a in 0..3 {
                for c in 0..3 {
                    sp.ww[(a, c)] += w[a][k].conj() * w[c][k];
                }
                for i in 0..6 {
                    sp.wy[(a, i)] += w[a][k].conj() * yw[i];
                }
            }
            for i in 0..6 {
                sp.yy[i] += yw[i].norm_sqr();
            }
        }
    }
    let ratio = (BAND_RADPS[1] / BAND_RADPS[0]).ln();
    let mut test = Test {
        freq: Vec::new(),
        h: Vec::new(),
        coherence: Vec::new(),
        segments: starts.len(),
    };
    for f in 0..FREQUENCIES {
        let w = BAND_RADPS[0] * (ratio * f as f64 / (FREQUENCIES - 1) as f64).exp();
        let lo = ((w / half / df).ceil() as usize).max(lo_bin);
        let hi = ((w * half / df).floor() as usize).min(hi_bin);
        let (lo, hi) = if lo > hi {
            let nearest = ((w / df).round() as usize).clamp(lo_bin, hi_bin);
            (nearest, nearest)
        } else {
            (lo, hi)
        };
        let mut sum = Spectra::zero();
        for k in lo..=hi {
            sum.add(&bins[k - lo_bin]);
        }
        if let Some((h, coh)) = sum.response() {
            // The centre of the averaged bins is the frequency the average stands for.
            test.freq.push(0.5 * (lo + hi) as f64 * df);
            test.h.push(h);
            test.coherence.push(coh);
        }
    }
    Ok(test)
}

/// Why the linear model has no frequency response at `w`.
fn pole_at(w: f64) -> String {
    format!(
        "the vehicle's linear model has a pole at jω = {w:.3} rad/s: its frequency response is \
         not defined there"
    )
}

fn db(h: C) -> f64 {
    20.0 * h.norm().max(1e-300).ln() / LN_10
}

fn wrap_deg(d: f64) -> f64 {
    (d + 180.0).rem_euclid(360.0) - 180.0
}

/// Frequencies of a response used in the fit.
struct Used {
    output: usize,
    input: usize,
    /// (analysis index, weight W_γ)
    points: Vec<(usize, f64)>,
}

struct Fit<'a> {
    plant: &'a Plant,
    test: &'a Test,
    at: Vec<ModelAt>,
    used: Vec<Used>,
    pars: Vec<MPPar>,
    config: MPConfig,
    residuals: usize,
}

impl Fit<'_> {
    fn residuals_of(&self, p: &[f64], out: &mut [f64]) {
        let responses: Vec<[[C; 3]; 6]> = self
            .at
            .iter()
            .map(|at| model_response(self.plant, at, p))
            .collect();
        let mut r = 0;
        for u in &self.used {
            let n = u.points.len() as f64;
            for &(f, weight) in &u.points {
                let t = self.test.h[f][u.output][u.input];
                let m = responses[f][u.output][u.input];
                let scale = (20.0 / n * weight).sqrt();
                out[r] = scale * (db(t) - db(m));
                out[r + 1] = scale * 0.01745f64.sqrt() * wrap_deg((t / m).arg().to_degrees());
                r += 2;
            }
        }
    }

    fn cost(&self, p: &[f64], u: &Used) -> f64 {
        let n = u.points.len() as f64;
        u.points
            .iter()
            .map(|&(f, weight)| {
                let t = self.test.h[f][u.output][u.input];
                let m = model_response(self.plant, &self.at[f], p)[u.output][u.input];
                let mag = db(t) - db(m);
                let phase = wrap_deg((t / m).arg().to_degrees());
                20.0 / n * weight * (mag * mag + 0.01745 * phase * phase)
            })
            .sum()
    }
}

impl Fit<'_> {
    /// One Levenberg–Marquardt fit from `x` (updated) with `fixed` held; the final cost
    /// (Σ residual²) and each free parameter's Cramér–Rao bound (1σ, scaled by the residual).
    fn run(
        &mut self,
        x: &mut [f64; PARAMS],
        fixed: &[bool; PARAMS],
    ) -> Result<(f64, [Option<f64>; PARAMS]), IdentifyError> {
        self.pars = parameters(fixed);
        let status = self
            .mpfit(x)
            .map_err(|e| IdentifyError::Fit(e.to_string()))?;
        let dof = (self.residuals as f64 - status.n_free as f64).max(1.0);
        let sigma = (status.best_norm / dof).sqrt();
        let bounds = std::array::from_fn(|i| (!fixed[i]).then(|| status.xerror[i] * sigma));
        Ok((status.best_norm, bounds))
    }
}

/// The fit's parameter vector of a gust model.
fn vector_of(g: &Gust) -> [f64; PARAMS] {
    let mut x = [0.0; PARAMS];
    x[..GUST_STATES].copy_from_slice(&g.tau_s);
    x[4] = g.k_qg_ug;
    x[5] = g.k_rg_vg;
    for i in 0..GUST_COUPLING_ROWS {
        for k in 0..GUST_STATES {
            x[6 + i * GUST_STATES + k] = g.m_g[i][k];
        }
    }
    x
}

impl MPFitter for Fit<'_> {
    fn eval(&mut self, params: &[f64], deviates: &mut [f64]) -> MPResult<()> {
        self.residuals_of(params, deviates);
        Ok(())
    }

    fn number_of_points(&self) -> usize {
        self.residuals
    }

    fn config(&self) -> &MPConfig {
        &self.config
    }

    fn parameters(&self) -> &[MPPar] {
        &self.pars
    }
}

fn parameters(fixed_zero: &[bool; PARAMS]) -> Vec<MPPar> {
    (0..PARAMS)
        .map(|i| {
            let mut p = MPPar::new();
            if i < GUST_STATES {
                p.limited_low = true;
                p.limit_low = MIN_TAU_S;
                p.limited_up = true;
                p.limit_up = GUST_TAU_S;
            }
            p.fixed = fixed_zero[i];
            p
        })
        .collect()
}

/// Identifies the gust model of `vehicle` from the capture or log at `path`.
pub fn identify(path: &Path, vehicle: &Vehicle) -> Result<Identification, IdentifyError> {
    identify_from(path, vehicle, &START)
}

/// Where the fit starts: time constants of a rotor's inflow, small gains, no coupling.
pub const START: Gust = Gust {
    tau_s: [0.3; GUST_STATES],
    k_qg_ug: 0.05,
    k_rg_vg: 0.05,
    m_g: [[0.0; GUST_STATES]; GUST_COUPLING_ROWS],
};

/// [`identify`] with the fit started at `start`.
pub fn identify_from(
    path: &Path,
    vehicle: &Vehicle,
    start: &Gust,
) -> Result<Identification, IdentifyError> {
    let file = path.display().to_string();
    let plant = Plant::of(vehicle);
    let s = signals(path, vehicle)?;
    let duration_s = s.valid.iter().filter(|v| **v).count() as f64 / GRID_HZ;
    let test = test_responses(&s, &plant).map_err(|reason| IdentifyError::Data {
        file: file.clone(),
        reason,
    })?;
    let mut used = Vec::new();
    for output in 0..6 {
        for input in 0..3 {
            let points: Vec<(usize, f64)> = (0..test.freq.len())
                .filter_map(|f| {
                    let g = test.coherence[f][output][input];
                    let h = test.h[f][output][input];
                    (g >= MIN_COHERENCE && h.norm() > 0.0 && h.norm().is_finite())
                        .then(|| (f, (1.58 * (1.0 - (-g).exp())).powi(2)))
                })
                .collect();
            if points.len() >= MIN_POINTS {
                used.push(Used {
                    output,
                    input,
                    points,
                });
            }
        }
    }
    if used.is_empty() {
        return Err(IdentifyError::Data {
            file,
            reason: format!(
                "no response of {OUTPUTS:?} to the body wind has {MIN_POINTS} frequencies with coherence ≥ {MIN_COHERENCE} in {}–{} rad/s",
                BAND_RADPS[0], BAND_RADPS[1]
            ),
        });
    }
    let residuals = 2 * used.iter().map(|u| u.points.len()).sum::<usize>();
    let at: Vec<ModelAt> = test
        .freq
        .iter()
        .map(|&w| ModelAt {
            w,
            lu: plant.resolvent(w),
        })
        .collect();
    if let Some(pole) = at.iter().find(|a| !a.lu.is_invertible()) {
        return Err(IdentifyError::Data {
            file,
            reason: pole_at(pole.w),
        });
    }
    let mut config = MPConfig::new();
    config.max_iter = 500;
    let mut fit = Fit {
        plant: &plant,
        test: &test,
        at,
        used,
        pars: parameters(&[false; PARAMS]),
        config,
        residuals,
    };
    // Levenberg–Marquardt finds the minimum nearest its start: start from `start` and from a
    // grid of time constants and gain signs, keep the best.
    let mut starts = vec![vector_of(start)];
    for tau in [0.1, 0.3, 1.0] {
        for kq in [0.1, -0.1] {
            for kr in [0.1, -0.1] {
                let mut g = START;
                g.tau_s = [tau; GUST_STATES];
                g.k_qg_ug = kq;
                g.k_rg_vg = kr;
                starts.push(vector_of(&g));
            }
        }
    }
    let mut best: Option<(f64, [f64; PARAMS], [Option<f64>; PARAMS])> = None;
    for mut x in starts {
        let (norm, bounds) = fit.run(&mut x, &[false; PARAMS])?;
        if best.as_ref().is_none_or(|(b, _, _)| norm < *b) {
            best = Some((norm, x, bounds));
        }
    }
    let Some((norm, mut x, mut bounds)) = best else {
        return Err(IdentifyError::Fit("no start converged".into()));
    };
    // Stepwise reduction (Tischler's practice): the free M_g entry with the largest relative
    // Cramér–Rao bound is fixed at 0 and the fit repeated; kept fixed if the cost stays within
    // [`MAX_COST_RISE`] of the full model's, freed again otherwise. Until every free entry is
    // identified or has been tried.
    let full_norm = norm;
    let mut fixed_zero = [false; PARAMS];
    let mut tried = [false; PARAMS];
    loop {
        let relative = |i: usize| bounds[i].map_or(0.0, |b| b / x[i].abs().max(1e-12));
        let candidate = (GUST_STATES + 2..PARAMS)
            .filter(|&i| !fixed_zero[i] && !tried[i] && relative(i) > MAX_CRAMER_RAO)
            .max_by(|&a, &b| relative(a).total_cmp(&relative(b)));
        let Some(i) = candidate else { break };
        tried[i] = true;
        let mut trial_fixed = fixed_zero;
        trial_fixed[i] = true;
        let mut trial = x;
        trial[i] = 0.0;
        let (trial_norm, trial_bounds) = fit.run(&mut trial, &trial_fixed)?;
        if trial_norm <= MAX_COST_RISE * full_norm {
            fixed_zero = trial_fixed;
            x = trial;
            bounds = trial_bounds;
        }
    }
    let gust = Gust {
        tau_s: [x[0], x[1], x[2], x[3]],
        k_qg_ug: x[4],
        k_rg_vg: x[5],
        m_g: std::array::from_fn(|i| std::array::from_fn(|k| x[6 + i * GUST_STATES + k])),
    };
    let responses: Vec<Response> = fit
        .used
        .iter()
        .map(|u| {
            let model: Vec<C> = u
                .points
                .iter()
                .map(|&(f, _)| model_response(&plant, &fit.at[f], &x)[u.output][u.input])
                .collect();
            Response {
                output: OUTPUTS[u.output],
                input: INPUTS[u.input],
                cost: fit.cost(&x, u),
                freq_radps: u.points.iter().map(|&(f, _)| test.freq[f]).collect(),
                test_db: u
                    .points
                    .iter()
                    .map(|&(f, _)| db(test.h[f][u.output][u.input]))
                    .collect(),
                test_deg: u
                    .points
                    .iter()
                    .map(|&(f, _)| test.h[f][u.output][u.input].arg().to_degrees())
                    .collect(),
                model_db: model.iter().map(|h| db(*h)).collect(),
                model_deg: model.iter().map(|h| h.arg().to_degrees()).collect(),
                coherence: u
                    .points
                    .iter()
                    .map(|&(f, _)| test.coherence[f][u.output][u.input])
                    .collect(),
            }
        })
        .collect();
    let average_cost = responses.iter().map(|r| r.cost).sum::<f64>() / responses.len() as f64;
    let parameters = parameter_names()
        .into_iter()
        .enumerate()
        .map(|(i, name)| {
            let at_bound =
                i < GUST_STATES && (x[i] <= MIN_TAU_S * 1.001 || x[i] >= 0.999 * GUST_TAU_S);
            Parameter {
                name,
                value: x[i],
                cramer_rao: bounds[i],
                identified: !at_bound
                    && bounds[i].is_some_and(|b| b <= MAX_CRAMER_RAO * x[i].abs()),
                at_bound,
                fixed_at_zero: fixed_zero[i],
            }
        })
        .collect();
    Ok(Identification {
        gust,
        reference: s.reference,
        responses,
        average_cost,
        parameters,
        segments: test.segments,
        duration_s,
    })
}

/// `text` (a vehicle file) with its `[gust]` table, if any, replaced by `gust`'s.
pub fn with_gust_table(text: &str, gust: &Gust) -> String {
    heliwind_shared::vehicle::with_table(text, "gust", &gust.to_toml())
}

impl Identification {
    /// The lines for people: the parameters (the paper's Table 3) and the costs (Table 2).
    pub fn lines(&self) -> Vec<String> {
        let mut lines = vec![format!(
            "identified from {:.0} s ({} segments of {:.2} s), {} responses in {}–{} rad/s",
            self.duration_s,
            self.segments,
            NPERSEG as f64 / GRID_HZ,
            self.responses.len(),
            BAND_RADPS[0],
            BAND_RADPS[1]
        )];
        lines.push(match self.reference {
            WindReference::Truth => format!("wind reference: {}", topics::TRUTH_WIND.name()),
            WindReference::Anemometer { lag_s, correlation } => format!(
                "wind reference: {}, used {lag_s:.2} s later (its lag behind the Pitot's body-x wind; correlation {correlation:.2})",
                topics::REFERENCE_ANEMOMETER.name()
            ),
        });
        lines.push("parameter          value      Cramér–Rao  identified".into());
        for p in &self.parameters {
            let bound = match p.cramer_rao {
                Some(b) => format!("{b:10.4}"),
                None => "     fixed".into(),
            };
            let verdict = if p.fixed_at_zero {
                "no: fixed at 0 (not distinguishable from 0)"
            } else if p.at_bound {
                "no: at a bound of the fit (the data do not show it)"
            } else if p.identified {
                "yes"
            } else {
                "no: bound above 20 % of the value"
            };
            lines.push(format!(
                "{:<16} {:10.4} {bound}  {verdict}",
                p.name, p.value
            ));
        }
        lines.push("response      cost (Tischler)".into());
        for r in &self.responses {
            lines.push(format!("{:>3}/{:<6} {:10.1}", r.output, r.input, r.cost));
        }
        lines.push(format!("average       {:10.1}", self.average_cost));
        lines
    }
}
