//! `heliwind calibrate`: the scale of a vehicle file's air-velocity derivatives from a heading
//! sweep in a steady wind (docs/estimator-v2.md, "Calibration of the wind-to-force gains").
//!
//! A scale error of the derivatives through which the air velocity reaches the force and the
//! moment reads the wind's magnitude wrong along every body axis the Pitot does not see: with
//! the model's sensitivity `g` times too small the estimator needs `g` times the true wind to
//! explain the same attitude and controls. Along the nose the Pitot corrects it (while it
//! reads), across the nose and from behind nothing does. While the heading turns in a steady
//! wind the error therefore makes the estimated wind in earth axes change with the heading;
//! with the right gains it stays put. The calibration finds the gains `g_u g_v` that multiply
//! the u and v columns of A's force and moment rows so that the estimate is steadiest over the
//! sweep: Levenberg–Marquardt (`rmpfit`) on the deviations of 20 s means of the estimated
//! horizontal wind from the wind reference's means over the same windows
//! (`/reference/anemometer`) or, without one, from their flight mean, the estimator re-run
//! over the whole flight for each evaluation. Without a reference this is the constant-wind
//! calibration of flight testing ("wind box"), with the helicopter's own model in place of a
//! flow angle.
//!
//! What the data cannot give, it refuses: a heading that does not turn (the gains trade one to
//! one with the wind), a wind too light to load the derivatives. The vertical column is left
//! as it is: a heading turn does not rotate the body z axis, so it cannot be told from a
//! vertical wind.

use heliwind_estimator::config::EstimatorConfig;
use heliwind_estimator::stage::Stage;
use heliwind_notch_filter::{NotchConfig, NotchStage};
use heliwind_shared::capture::AnyMessage;
use heliwind_shared::topics;
use heliwind_shared::vehicle::Vehicle;
use rmpfit::{MPConfig, MPFitter, MPPar, MPResult};

/// The gains: columns u and v of the air velocity.
pub const GAINS: usize = 2;
/// Rows of A that the gains scale: the force and moment rows `u̇ … ṙ`.
pub const SCALED_ROWS: std::ops::Range<usize> = 0..6;
/// Length of the windows whose mean wind is compared, s.
pub const WINDOW_S: f64 = 20.0;
/// Time from the first estimate before windows count (the filter's convergence), s.
pub const SETTLE_S: f64 = 60.0;
/// Least heading coverage after the settling time, degrees of 360 (in 10° sectors).
pub const MIN_HEADING_COVERAGE_DEG: f64 = 270.0;
/// Least mean wind over the flight, m/s (5 kt): below it the derivatives are hardly loaded.
pub const MIN_WIND_MPS: f64 = 2.5;
/// A deviation left after the calibration (fraction of the mean wind) above which
/// [`Calibration::warning`] speaks, when the gains removed less than a fifth of it.
pub const UNEXPLAINED_DEVIATION: f64 = 0.05;
/// Bounds of a gain: a derivative off by more than a factor 2 is a wrong model, not a scale.
pub const GAIN_BOUNDS: [f64; 2] = [0.5, 2.0];

/// What went wrong.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    /// The estimator does not accept the vehicle or the configuration.
    #[error("the estimator refuses the vehicle or its configuration: {0}")]
    Stage(String),
    /// The flight cannot calibrate the gains; `reason` says why and what would.
    #[error("{file}: cannot calibrate from this flight: {reason}")]
    Data {
        /// The capture.
        file: String,
        /// Why, and what flight would do.
        reason: String,
    },
    /// The optimiser failed.
    #[error("the Levenberg–Marquardt fit failed: {0}")]
    Fit(String),
}

/// The result of a calibration.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Calibration {
    /// `g_u g_v`: the factors applied to the u and v columns of A's force and moment rows.
    pub gains: [f64; GAINS],
    /// Their 1σ from the fit's covariance, scaled by the residual (the windows' turbulence is
    /// correlated, so read it as an order of magnitude).
    pub gains_std: [f64; GAINS],
    /// RMS deviation of the windows' mean wind from the flight mean (per component), as a
    /// fraction of the mean wind's magnitude, with the file's derivatives and calibrated.
    pub deviation_rms: [f64; 2],
    /// The flight's mean estimated wind (N, E) with the calibrated gains, m/s.
    pub mean_wind_ned_mps: [f64; 2],
    /// Heading coverage after the settling time, degrees (10° sectors).
    pub heading_coverage_deg: f64,
    /// Windows compared.
    pub windows: usize,
    /// Whether they were compared with a wind reference (`/reference/anemometer`) rather than
    /// with their own mean.
    pub reference: bool,
    /// Runs of the estimator over the flight.
    pub runs: usize,
}

/// `vehicle` with the u and v columns of its force and moment rows multiplied by `gains`.
pub fn scaled(vehicle: &Vehicle, gains: [f64; GAINS]) -> Vehicle {
    let mut v = vehicle.clone();
    for row in &mut v.a[SCALED_ROWS] {
        for (entry, g) in row.iter_mut().zip(gains) {
            *entry *= g;
        }
    }
    v
}

/// One estimate as the calibration keeps it.
#[derive(Debug, Clone, Copy)]
struct Point {
    t_s: f64,
    wind_ne_mps: [f64; 2],
    heading_rad: f64,
}

/// The flight and how the estimator runs on it.
struct Flight<'a> {
    samples: &'a [AnyMessage],
    vehicle: &'a Vehicle,
    notch: &'a NotchConfig,
    estimator: &'a EstimatorConfig,
    file: &'a str,
}

impl Flight<'_> {
    /// The estimates of the pipeline's stages (notch filter, when the estimator reads its
    /// output, and estimator) over the flight, with `gains` applied.
    fn estimates(&self, gains: [f64; GAINS]) -> Result<Vec<Point>, CalibrateError> {
        let vehicle = scaled(self.vehicle, gains);
        let mut stage = Stage::new(&vehicle, self.estimator)
            .map_err(|e| CalibrateError::Stage(e.to_string()))?;
        let mut notch = NotchStage::new(self.notch, &vehicle)
            .map_err(|e| CalibrateError::Stage(e.to_string()))?;
        let filtered = self.estimator.inputs.imu.name() == topics::FILTERED_IMU.name();
        let mut points = Vec::new();
        for message in self.samples {
            match message {
                AnyMessage::Imu(imu) => {
                    let imu = if filtered { notch.process(imu) } else { *imu };
                    if let Some(e) = stage.on_imu(&imu).estimate {
                        points.push(Point {
                            t_s: e.t_ns as f64 * 1e-9,
                            wind_ne_mps: [e.wind_ned_mps[0], e.wind_ned_mps[1]],
                            heading_rad: e.euler_rad[2],
                        });
                    }
                }
                AnyMessage::Ins(m) => stage.on_ins(m),
                AnyMessage::Air(m) => stage.on_air(m),
                AnyMessage::Controls(m) => stage.on_controls(m),
                AnyMessage::RotorSpeed(m) => notch.on_rotor(m),
                _ => {}
            }
        }
        if points
            .iter()
            .any(|p| !p.wind_ne_mps.iter().all(|w| w.is_finite()))
        {
            return Err(CalibrateError::Stage(format!(
                "a non-finite wind estimate with gains {gains:?}"
            )));
        }
        Ok(points)
    }
}

/// The windows the means are taken over: full windows of [`WINDOW_S`] from [`SETTLE_S`] after
/// the first estimate to the last (the estimates' times do not depend on the gains).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Windows {
    start_s: f64,
    count: usize,
}

impl Windows {
    fn of(points: &[Point]) -> Windows {
        match (points.first(), points.last()) {
            (Some(a), Some(b)) => {
                let start_s = a.t_s + SETTLE_S;
                let count = ((b.t_s - start_s) / WINDOW_S).max(0.0) as usize;
                Windows { start_s, count }
            }
            _ => Windows {
                start_s: 0.0,
                count: 0,
            },
        }
    }

    /// The mean of `samples` (time, N, E) in each window; `None` for a window without one.
    fn means(&self, samples: impl Iterator<Item = (f64, [f64; 2])>) -> Vec<Option<[f64; 2]>> {
        let mut sums = vec![([0.0; 2], 0usize); self.count];
        for (t_s, w) in samples {
            if t_s < self.start_s {
                continue;
            }
            let Some((sum, n)) = sums.get_mut(((t_s - self.start_s) / WINDOW_S) as usize) else {
                continue;
            };
            sum[0] += w[0];
            sum[1] += w[1];
            *n += 1;
        }
        sums.into_iter()
            .map(|(sum, n)| (n > 0).then(|| sum.map(|s| s / n as f64)))
            .collect()
    }
}

/// The windows' mean estimates.
fn estimated_means(windows: &Windows, points: &[Point]) -> Vec<[f64; 2]> {
    windows
        .means(points.iter().map(|p| (p.t_s, p.wind_ne_mps)))
        .into_iter()
        .flatten()
        .collect()
}

/// What the windows' mean estimates are compared with.
#[derive(Debug, Clone, PartialEq)]
enum Against {
    /// Their own mean: the wind held steady while the heading turned.
    SteadyWind,
    /// A wind reference's mean per window (`/reference/anemometer`).
    Reference(Vec<[f64; 2]>),
}

/// The deviations `[n0 e0 n1 e1 …]` of the windows' means from what they are compared with,
/// relative to the mean wind's magnitude, and the mean estimated wind. Relative, because
/// larger gains shrink every estimated wind, its turbulence with it: absolute deviations from
/// their own mean would favour the gains that read the smallest wind.
fn deviations(means: &[[f64; 2]], against: &Against) -> (Vec<f64>, [f64; 2]) {
    let average = |m: &[[f64; 2]]| {
        let k = m.len().max(1) as f64;
        [0, 1].map(|c| m.iter().map(|w| w[c]).sum::<f64>() / k)
    };
    let mean = average(means);
    let (speed, dev) = match against {
        Against::SteadyWind => (
            mean[0].hypot(mean[1]),
            means
                .iter()
                .flat_map(|m| [m[0] - mean[0], m[1] - mean[1]])
                .collect::<Vec<_>>(),
        ),
        Against::Reference(reference) => {
            let r = average(reference);
            (
                r[0].hypot(r[1]),
                means
                    .iter()
                    .zip(reference)
                    .flat_map(|(m, r)| [m[0] - r[0], m[1] - r[1]])
                    .collect(),
            )
        }
    };
    let speed = speed.max(f64::MIN_POSITIVE);
    (dev.into_iter().map(|d| d / speed).collect(), mean)
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

/// How much of the circle the heading covers after the settling time, in 10° sectors, degrees.
fn heading_coverage_deg(points: &[Point]) -> f64 {
    let Some(first) = points.first() else {
        return 0.0;
    };
    let mut sectors = [false; 36];
    for p in points.iter().filter(|p| p.t_s >= first.t_s + SETTLE_S) {
        let deg = p.heading_rad.to_degrees().rem_euclid(360.0);
        sectors[((deg / 10.0) as usize).min(35)] = true;
    }
    10.0 * sectors.iter().filter(|s| **s).count() as f64
}

/// The wind reference's samples (time, N, E), if the flight has one.
fn reference(samples: &[AnyMessage]) -> Option<Vec<(f64, [f64; 2])>> {
    let r: Vec<_> = samples
        .iter()
        .filter_map(|m| match m {
            AnyMessage::Anemometer(a) if a.wind_ned_mps[..2].iter().all(|w| w.is_finite()) => {
                Some((a.t_ns as f64 * 1e-9, [a.wind_ned_mps[0], a.wind_ned_mps[1]]))
            }
            _ => None,
        })
        .collect();
    (!r.is_empty()).then_some(r)
}

struct Fit<'a> {
    flight: &'a Flight<'a>,
    windows: Windows,
    against: Against,
    pars: Vec<MPPar>,
    config: MPConfig,
    runs: usize,
    failure: Option<CalibrateError>,
}

impl MPFitter for Fit<'_> {
    fn eval(&mut self, params: &[f64], deviates: &mut [f64]) -> MPResult<()> {
        self.runs += 1;
        let gains = [params[0], params[1]];
        let points = match self.flight.estimates(gains) {
            Ok(points) => points,
            Err(e) => {
                self.failure = Some(e);
                return Err(rmpfit::MPError::Eval);
            }
        };
        let means = estimated_means(&self.windows, &points);
        if means.len() != self.windows.count {
            self.failure = Some(CalibrateError::Stage(format!(
                "estimates in {} windows with gains {gains:?}, in {} with the file's",
                means.len(),
                self.windows.count
            )));
            return Err(rmpfit::MPError::Eval);
        }
        let (dev, _) = deviations(&means, &self.against);
        deviates.copy_from_slice(&dev);
        Ok(())
    }

    fn number_of_points(&self) -> usize {
        2 * self.windows.count
    }

    fn config(&self) -> &MPConfig {
        &self.config
    }

    fn parameters(&self) -> &[MPPar] {
        &self.pars
    }
}

/// Calibrates the gains of `vehicle` on the flight `samples` (every input topic, in time
/// order, as the bridge publishes them); `file` names the flight in errors.
pub fn calibrate(
    samples: &[AnyMessage],
    vehicle: &Vehicle,
    notch: &NotchConfig,
    estimator: &EstimatorConfig,
    file: &str,
) -> Result<Calibration, CalibrateError> {
    let flight = Flight {
        samples,
        vehicle,
        notch,
        estimator,
        file,
    };
    let data = |reason: String| CalibrateError::Data {
        file: flight.file.to_owned(),
        reason,
    };
    let before = flight.estimates([1.0; GAINS])?;
    let duration_s = match (before.first(), before.last()) {
        (Some(a), Some(b)) => b.t_s - a.t_s,
        _ => {
            return Err(data(
                "no estimate (no IMU sample the estimator accepted)".into(),
            ));
        }
    };
    let coverage = heading_coverage_deg(&before);
    if coverage < MIN_HEADING_COVERAGE_DEG {
        return Err(data(format!(
            "the heading covers {coverage:.0}° of 360° after the first {SETTLE_S:.0} s; the gains \
             separate from the wind only while the heading turns: fly a turn through at least \
             {MIN_HEADING_COVERAGE_DEG:.0}° (at most 3°/s) in a steady wind"
        )));
    }
    let windows = Windows::of(&before);
    let means = estimated_means(&windows, &before);
    if means.len() < 6 || means.len() != windows.count {
        return Err(data(format!(
            "{duration_s:.0} s of estimates give {} windows of {WINDOW_S:.0} s after the first \
             {SETTLE_S:.0} s (estimates in {}); at least 6 full ones are needed",
            windows.count,
            means.len()
        )));
    }
    let against = match reference(samples) {
        None => Against::SteadyWind,
        Some(reference) => {
            let means: Vec<_> = windows.means(reference.into_iter()).into_iter().collect();
            match means.iter().position(Option::is_none) {
                Some(k) => {
                    return Err(data(format!(
                        "the wind reference ({}) has no sample in the window {k} ({:.0}–{:.0} s \
                         after the first estimate)",
                        topics::REFERENCE_ANEMOMETER.name(),
                        SETTLE_S + k as f64 * WINDOW_S,
                        SETTLE_S + (k + 1) as f64 * WINDOW_S
                    )));
                }
                None => Against::Reference(means.into_iter().flatten().collect()),
            }
        }
    };
    let (dev_before, mean_before) = deviations(&means, &against);
    let speed = mean_before[0].hypot(mean_before[1]);
    if speed < MIN_WIND_MPS {
        return Err(data(format!(
            "the mean wind is {speed:.1} m/s; at least {MIN_WIND_MPS} m/s (5 kt) loads the \
             derivatives enough to calibrate them"
        )));
    }
    let pars = (0..GAINS)
        .map(|_| {
            let mut p = MPPar::new();
            p.limited_low = true;
            p.limit_low = GAIN_BOUNDS[0];
            p.limited_up = true;
            p.limit_up = GAIN_BOUNDS[1];
            // The estimate is a smooth function of the gains at this scale; smaller steps
            // difference the filter's rounding.
            p.step = 0.01;
            p
        })
        .collect();
    let mut config = MPConfig::new();
    config.max_iter = 30;
    config.ftol = 1e-6;
    config.xtol = 1e-4;
    let mut fit = Fit {
        flight: &flight,
        windows,
        against,
        pars,
        config,
        runs: 1,
        failure: None,
    };
    let mut x = [1.0; GAINS];
    let status = fit.mpfit(&mut x);
    if let Some(e) = fit.failure.take() {
        return Err(e);
    }
    let status = status.map_err(|e| CalibrateError::Fit(e.to_string()))?;
    if let Some((name, g)) = ["g_u", "g_v"]
        .into_iter()
        .zip(x)
        .find(|(_, g)| GAIN_BOUNDS.iter().any(|b| (g - b).abs() < 1e-3))
    {
        return Err(data(format!(
            "{name} ran into its bound ({g:.3}; bounds {GAIN_BOUNDS:?}): the file's derivatives \
             are off by more than a scale, which the calibration does not fix; identify the \
             model again"
        )));
    }
    let dof = (2 * fit.windows.count - GAINS) as f64;
    let sigma = (status.best_norm / dof).sqrt();
    let gains_std = [status.xerror[0] * sigma, status.xerror[1] * sigma];
    let after = flight.estimates(x)?;
    let (dev_after, mean_after) = deviations(&estimated_means(&fit.windows, &after), &fit.against);
    Ok(Calibration {
        gains: x,
        gains_std,
        deviation_rms: [rms(&dev_before), rms(&dev_after)],
        mean_wind_ned_mps: mean_after,
        heading_coverage_deg: coverage,
        windows: fit.windows.count,
        reference: matches!(fit.against, Against::Reference(_)),
        runs: fit.runs + 1,
    })
}

impl Calibration {
    /// The lines for people.
    pub fn lines(&self) -> Vec<String> {
        let [n, e] = self.mean_wind_ned_mps;
        vec![
            format!(
                "gains of the air-velocity derivatives (A's u and v columns, rows u̇…ṙ): \
                 g_u = {:.3} ± {:.3}, g_v = {:.3} ± {:.3}",
                self.gains[0], self.gains_std[0], self.gains[1], self.gains_std[1]
            ),
            format!(
                "the {} windows of {WINDOW_S:.0} s deviate from {} by {:.1} % of the mean wind \
                 (RMS) with the file's derivatives, {:.1} % calibrated",
                self.windows,
                if self.reference {
                    "the wind reference"
                } else {
                    "the flight's mean wind"
                },
                100.0 * self.deviation_rms[0],
                100.0 * self.deviation_rms[1]
            ),
            format!(
                "mean wind {:.1} kt (N {n:+.2} E {e:+.2} m/s), heading coverage {:.0}°, {} runs \
                 of the estimator",
                n.hypot(e) / 0.514_444,
                self.heading_coverage_deg,
                self.runs
            ),
        ]
    }

    /// A warning when the gains explain little of the windows' deviation: the model's error
    /// is then mostly elsewhere, and the calibrated file changes the estimate little.
    pub fn warning(&self) -> Option<String> {
        let [before, after] = self.deviation_rms;
        (after > UNEXPLAINED_DEVIATION && after > 0.8 * before).then(|| {
            format!(
                "the gains explain little of the windows' deviation ({:.1} % → {:.1} % of the \
                 mean wind): the model's error is mostly in what they do not scale (other \
                 derivatives, the rotor, the yaw moment, the installation)",
                100.0 * before,
                100.0 * after
            )
        })
    }

    /// The comment lines the calibrated `[linear]` table carries.
    pub fn note(&self, capture: &str) -> Vec<String> {
        vec![format!(
            "heliwind calibrate: the u and v columns of rows U_dot..R_dot multiplied by g_u = {:?}, \
             g_v = {:?} (a heading sweep, {capture})",
            self.gains[0], self.gains[1]
        )]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points(heading_deg: impl Fn(f64) -> f64, wind: impl Fn(f64) -> [f64; 2]) -> Vec<Point> {
        (0..4000)
            .map(|k| {
                let t_s = k as f64 * 0.1;
                Point {
                    t_s,
                    wind_ne_mps: wind(t_s),
                    heading_rad: heading_deg(t_s).to_radians(),
                }
            })
            .collect()
    }

    #[test]
    fn windows_are_full_20_s_means_after_the_settling_time() {
        let p = points(|t| t, |t| [t, 0.0]);
        let windows = Windows::of(&p);
        // 399.9 s − 60 s: 16 full windows.
        assert_eq!(windows.count, 16);
        let means = estimated_means(&windows, &p);
        assert_eq!(means.len(), 16);
        assert!((means[0][0] - 69.95).abs() < 1e-9, "{:?}", means[0]);
        let (dev, mean) = deviations(&means, &Against::SteadyWind);
        assert_eq!(dev.len(), 32);
        assert!(dev.iter().skip(1).step_by(2).all(|d| *d == 0.0));
        assert!((mean[0] - 219.95).abs() < 1e-9, "{mean:?}");
        // Relative to the mean's magnitude.
        assert!(
            (dev[0] - (69.95 - 219.95) / 219.95).abs() < 1e-12,
            "{}",
            dev[0]
        );
        // Against a reference: the difference, over the reference's mean magnitude.
        let reference = Against::Reference(vec![[10.0, 0.0]; 16]);
        let (dev, _) = deviations(&means, &reference);
        assert!((dev[0] - (69.95 - 10.0) / 10.0).abs() < 1e-12, "{}", dev[0]);
        // A window without a sample is `None`.
        let sparse = windows.means([(61.0, [1.0, 2.0])].into_iter());
        assert_eq!(sparse[0], Some([1.0, 2.0]));
        assert!(sparse[1..].iter().all(Option::is_none));
    }

    #[test]
    fn a_calibration_that_explains_little_says_so() {
        let cal = |before, after| Calibration {
            gains: [1.05, 0.99],
            gains_std: [0.05, 0.03],
            deviation_rms: [before, after],
            mean_wind_ned_mps: [3.0, -3.0],
            heading_coverage_deg: 310.0,
            windows: 14,
            reference: true,
            runs: 12,
        };
        let w = cal(0.094, 0.093).warning().unwrap();
        assert!(w.contains("9.4 % → 9.3 %"), "{w}");
        assert_eq!(cal(0.086, 0.030).warning(), None);
        // Small deviations are turbulence, not a model error.
        assert_eq!(cal(0.045, 0.044).warning(), None);
    }

    #[test]
    fn the_heading_coverage_counts_the_sectors_visited() {
        // Headings clear of the sectors' edges: 65°–404.9° visits 35 sectors.
        assert_eq!(
            heading_coverage_deg(&points(|t| t + 5.0, |_| [0.0; 2])),
            350.0
        );
        assert_eq!(heading_coverage_deg(&points(|_| 45.0, |_| [0.0; 2])), 10.0);
        assert_eq!(
            heading_coverage_deg(&points(|t| (5.0 + t * 2.0).min(205.0), |_| [0.0; 2])),
            90.0
        );
    }

    #[test]
    fn scaling_touches_only_the_u_and_v_columns_of_the_force_and_moment_rows() {
        let v = Vehicle::default_r50().unwrap();
        let s = scaled(&v, [1.5, 0.5]);
        for i in 0..13 {
            for j in 0..13 {
                let want = match (i, j) {
                    (0..6, 0) => v.a[i][j] * 1.5,
                    (0..6, 1) => v.a[i][j] * 0.5,
                    _ => v.a[i][j],
                };
                assert_eq!(s.a[i][j], want, "A[{i}][{j}]");
            }
        }
        assert_eq!(s.b, v.b);
    }

    /// A model-consistent heading sweep (3°/s, 200 s) whose truth's air-velocity derivatives
    /// are scaled by `gain`, as the pipeline's inputs; the vehicle file it was flown with.
    fn sweep(gain: [f64; 3], turbulence: bool, seed: u64) -> (Vec<AnyMessage>, Vehicle) {
        let mut s = heliwind_sim::Scenario::by_name("heading-sweep")
            .unwrap()
            .model_consistent();
        s.truth.velocity_gain = gain;
        s.flight.heading_rate_degps = 3.0;
        s.wind.turbulence.enabled = turbulence;
        let base = Vehicle::default_r50().unwrap();
        let mut samples = Vec::new();
        heliwind_sim::simulate(&s, &base, seed, 200.0, &mut |m| samples.push(m.message())).unwrap();
        (samples, s.vehicle_as_flown(&base))
    }

    fn run(samples: &[AnyMessage], vehicle: &Vehicle) -> Result<Calibration, CalibrateError> {
        run_with(samples, vehicle, &EstimatorConfig::builtin().unwrap())
    }

    fn run_with(
        samples: &[AnyMessage],
        vehicle: &Vehicle,
        estimator: &EstimatorConfig,
    ) -> Result<Calibration, CalibrateError> {
        calibrate(
            samples,
            vehicle,
            &NotchConfig::shipped_default().unwrap(),
            estimator,
            "test flight",
        )
    }

    /// The horizontal error of the estimated wind's 20 s means against truth's after the
    /// settling time, per window, m/s.
    fn window_errors(
        samples: &[AnyMessage],
        vehicle: &Vehicle,
        estimator: &EstimatorConfig,
    ) -> Vec<f64> {
        let flight = Flight {
            samples,
            vehicle,
            notch: &NotchConfig::shipped_default().unwrap(),
            estimator,
            file: "test flight",
        };
        let points = flight.estimates([1.0; GAINS]).unwrap();
        let windows = Windows::of(&points);
        let truth = windows.means(samples.iter().filter_map(|m| match m {
            AnyMessage::TruthWind(w) => {
                Some((w.t_ns as f64 * 1e-9, [w.wind_ned_mps[0], w.wind_ned_mps[1]]))
            }
            _ => None,
        }));
        let est = estimated_means(&windows, &points);
        est.iter()
            .zip(truth.iter().flatten())
            .map(|(e, t)| (e[0] - t[0]).hypot(e[1] - t[1]))
            .collect()
    }

    /// RMS of [`window_errors`] with the built-in estimator configuration, m/s.
    fn error_rms(samples: &[AnyMessage], vehicle: &Vehicle) -> f64 {
        rms(&window_errors(
            samples,
            vehicle,
            &EstimatorConfig::builtin().unwrap(),
        ))
    }

    #[test]
    fn a_scale_error_of_the_lateral_derivatives_is_calibrated_against_the_reference() {
        let (samples, vehicle) = sweep([1.0, 1.2, 1.0], true, 5);
        let before = error_rms(&samples, &vehicle);
        let cal = run(&samples, &vehicle).unwrap();
        assert!(cal.reference);
        assert!((cal.gains[0] - 1.0).abs() < 0.05, "{cal:?}");
        assert!((cal.gains[1] - 1.2).abs() < 0.05 * 1.2, "{cal:?}");
        let after = error_rms(&samples, &scaled(&vehicle, cal.gains));
        // 20 s means against truth: 0.2 kt is 0.1 m/s.
        assert!(
            after < 0.1 && after < before / 3.0,
            "before {before}, after {after}"
        );
        assert!(cal.deviation_rms[1] < cal.deviation_rms[0] / 3.0, "{cal:?}");
    }

    #[test]
    fn with_accelerometer_biases_and_the_bias_states_the_gains_are_calibrated_and_the_wind_holds() {
        // Issue 12's case: the lateral derivatives × 1.2 and accelerometer biases of 0.05 m/s²
        // (1σ), the estimator with the bias states. The heading turns through 600°: every
        // window after the settling time is "after a turn" of at least 180°.
        let mut s = heliwind_sim::Scenario::by_name("heading-sweep")
            .unwrap()
            .model_consistent();
        s.truth.velocity_gain = [1.0, 1.2, 1.0];
        s.flight.heading_rate_degps = 3.0;
        s.sensors.imu.accel_bias_std_mps2 = 0.05;
        let base = Vehicle::default_r50().unwrap();
        let mut samples = Vec::new();
        heliwind_sim::simulate(&s, &base, 8, 200.0, &mut |m| samples.push(m.message())).unwrap();
        let vehicle = s.vehicle_as_flown(&base);
        let config = EstimatorConfig::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../services/estimator/configs/accel-bias.toml"
        )))
        .unwrap();
        let cal = run_with(&samples, &vehicle, &config).unwrap();
        assert!((cal.gains[0] - 1.0).abs() < 0.05, "{cal:?}");
        assert!((cal.gains[1] - 1.2).abs() < 0.05 * 1.2, "{cal:?}");
        // 0.2 kt is 0.1 m/s: in every window, not only on average.
        let after = window_errors(&samples, &scaled(&vehicle, cal.gains), &config);
        let worst = after.iter().copied().fold(0.0, f64::max);
        assert!(after.len() >= 6 && worst < 0.1, "{after:?}");
    }

    #[test]
    fn without_a_reference_a_steady_wind_calibrates_the_gains_from_the_heading_sweep() {
        let (samples, vehicle) = sweep([1.15, 1.2, 1.0], false, 6);
        let samples: Vec<_> = samples
            .into_iter()
            .filter(|m| !matches!(m, AnyMessage::Anemometer(_)))
            .collect();
        let cal = run(&samples, &vehicle).unwrap();
        assert!(!cal.reference);
        assert!((cal.gains[0] - 1.15).abs() < 0.05 * 1.15, "{cal:?}");
        assert!((cal.gains[1] - 1.2).abs() < 0.05 * 1.2, "{cal:?}");
    }

    #[test]
    fn a_gain_that_runs_into_its_bound_is_refused_not_written() {
        // The truth's lateral derivatives three times the file's: beyond a scale the
        // calibration may fix (bounds 0.5–2).
        let (samples, vehicle) = sweep([1.0, 3.0, 1.0], false, 9);
        let e = run(&samples, &vehicle).unwrap_err().to_string();
        assert!(
            e.contains("g_v ran into its bound") && e.contains("test flight"),
            "{e}"
        );
    }

    #[test]
    fn the_right_file_stays_put() {
        let (samples, vehicle) = sweep([1.0; 3], true, 7);
        let cal = run(&samples, &vehicle).unwrap();
        for (g, sd) in cal.gains.iter().zip(cal.gains_std) {
            assert!(
                (g - 1.0).abs() < 0.03 && (g - 1.0).abs() < 3.0 * sd.max(0.01),
                "{cal:?}"
            );
        }
    }

    #[test]
    fn a_flight_at_a_fixed_heading_is_refused_and_the_error_says_what_flight_would_do() {
        let mut s = heliwind_sim::Scenario::by_name("paper-closed")
            .unwrap()
            .model_consistent();
        s.flight.heading_rate_degps = 0.0;
        let base = Vehicle::default_r50().unwrap();
        let mut samples = Vec::new();
        heliwind_sim::simulate(&s, &base, 1, 150.0, &mut |m| samples.push(m.message())).unwrap();
        let e = run(&samples, &base).unwrap_err().to_string();
        assert!(
            e.contains("test flight") && e.contains("heading covers") && e.contains("turn"),
            "{e}"
        );
    }
}
