//! MIL-F-8785C low-altitude Dryden turbulence: intensities and scale lengths from the height and
//! the wind at 20 ft, the log wind profile, and an exact discretisation of the forming filters
//! along the along-wind distance.
//!
//! The Dryden spectra are spectra in space (spatial frequency Ω, rad/m). A hovering helicopter
//! does not fly through the field; the field blows past it. So the filters run along the frozen
//! field's coordinate `s` (metres of air that have passed), and a fixed point sees
//! `s = V·t` with `V` the advection speed (the mean wind speed with a floor; Taylor's hypothesis
//! with the air, not the aircraft, moving). In time at speed `V` the spectra are the familiar
//!
//! ```text
//! Φu(ω) = σu² (2Lu/πV) / (1 + (Lu ω/V)²)
//! Φv(ω) = σv² (Lv/πV) (1 + 3 (Lv ω/V)²) / (1 + (Lv ω/V)²)²     (w likewise with Lw, σw)
//! ```
//!
//! (one-sided, ω in rad/s, integrating to σ²). Discretisation, exact for any grid step Δs:
//! u is a first-order Gauss–Markov process, `x⁺ = e^{−Δs/L} x + σ √(1 − e^{−2Δs/L}) ν`; v and w
//! are the second-order forming filter `σ √L (1 + √3 L p)/(1 + L p)²` in state-space form, with
//! transition matrix and noise covariance from Van Loan's block exponential. Each filter starts
//! from its stationary distribution, so there is no start-up transient.

use nalgebra::DMatrix;
use rand::Rng;
use rand_distr::StandardNormal;

use crate::linalg::{self, LinalgError};

/// 1 ft in metres.
pub const FOOT_M: f64 = 0.3048;
/// The reference height of W20, 20 ft, m.
pub const W20_HEIGHT_M: f64 = 20.0 * FOOT_M;

/// Intensities and scale lengths of the three turbulence components (along the mean wind,
/// across it, vertical).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrydenParams {
    /// σu, σv, σw, m/s.
    pub sigma_mps: [f64; 3],
    /// Lu, Lv, Lw, m.
    pub scale_m: [f64; 3],
}

impl DrydenParams {
    /// MIL-F-8785C low altitude (below 1000 ft): `Lw = h`, `Lu = Lv = h/(0.177 + 0.000823 h)^1.2`,
    /// `σw = 0.1 W20`, `σu = σv = σw/(0.177 + 0.000823 h)^0.4`, h and L in ft (the SI form used here
    /// has 0.0027001 per metre). The height is clipped to [10 ft, 1000 ft] as JSBSim does.
    pub fn mil_f_8785c_low_altitude(height_m: f64, w20_mps: f64) -> DrydenParams {
        let h = height_m.clamp(10.0 * FOOT_M, 1000.0 * FOOT_M);
        let base = 0.177 + 0.000823 / FOOT_M * h;
        let lu = h / base.powf(1.2);
        let sigma_w = 0.1 * w20_mps.abs();
        let sigma_u = sigma_w / base.powf(0.4);
        DrydenParams {
            sigma_mps: [sigma_u, sigma_u, sigma_w],
            scale_m: [lu, lu, h],
        }
    }

    /// One-sided temporal PSD of component `axis` (0 u, 1 v, 2 w) seen at advection speed
    /// `speed_mps`, at ω rad/s, (m/s)²/(rad/s).
    pub fn psd(&self, axis: usize, omega_radps: f64, speed_mps: f64) -> f64 {
        let (Some(sigma), Some(l)) = (self.sigma_mps.get(axis), self.scale_m.get(axis)) else {
            return 0.0;
        };
        let x = l * omega_radps / speed_mps;
        if axis == 0 {
            sigma * sigma * 2.0 * l / (std::f64::consts::PI * speed_mps) / (1.0 + x * x)
        } else {
            sigma * sigma * l / (std::f64::consts::PI * speed_mps) * (1.0 + 3.0 * x * x)
                / ((1.0 + x * x) * (1.0 + x * x))
        }
    }
}

/// The MIL-F-8785C log wind profile: the ratio of the mean wind at `height_m` to that at
/// `reference_m`, `ln(h/z0)/ln(h_ref/z0)`, with heights clipped below at 3 ft (where the log
/// law stops being meaningful).
pub fn log_profile_ratio(height_m: f64, reference_m: f64, roughness_m: f64) -> f64 {
    let floor = (3.0 * FOOT_M).max(roughness_m * 1.0001);
    let h = height_m.max(floor);
    let h_ref = reference_m.max(floor);
    (h / roughness_m).ln() / (h_ref / roughness_m).ln()
}

/// A second-order Dryden forming filter (v or w) discretised exactly for a step Δs.
#[derive(Debug, Clone, Copy)]
struct SecondOrder {
    phi: [[f64; 2]; 2],
    /// Lower Cholesky factor of the step's noise covariance.
    chol: [[f64; 2]; 2],
    out: [f64; 2],
    x: [f64; 2],
}

impl SecondOrder {
    fn new(sigma: f64, scale_m: f64, ds: f64) -> Result<SecondOrder, LinalgError> {
        // x1'' + 2a x1' + a² x1 = η (unit white noise in s), y = (σ/√a)(a² x1 + √3 a x2):
        // the stationary variance of y is exactly σ² (P∞ = diag(1/4a³, 1/4a)).
        let a = 1.0 / scale_m;
        let f = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -a * a, -2.0 * a]);
        let g = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let (phi, qd) = linalg::discretize_noise(&f, &g, ds)?;
        let l11 = qd[(0, 0)].max(0.0).sqrt();
        let l21 = if l11 > 0.0 { qd[(1, 0)] / l11 } else { 0.0 };
        let l22 = (qd[(1, 1)] - l21 * l21).max(0.0).sqrt();
        let k = sigma / a.sqrt();
        Ok(SecondOrder {
            phi: [[phi[(0, 0)], phi[(0, 1)]], [phi[(1, 0)], phi[(1, 1)]]],
            chol: [[l11, 0.0], [l21, l22]],
            out: [k * a * a, k * 3f64.sqrt() * a],
            x: [0.0, 0.0],
        })
    }

    fn start<R: Rng>(&mut self, scale_m: f64, rng: &mut R) {
        let a = 1.0 / scale_m;
        let n1: f64 = rng.sample(StandardNormal);
        let n2: f64 = rng.sample(StandardNormal);
        self.x = [n1 / (4.0 * a * a * a).sqrt(), n2 / (4.0 * a).sqrt()];
    }

    fn step<R: Rng>(&mut self, rng: &mut R) -> f64 {
        let n1: f64 = rng.sample(StandardNormal);
        let n2: f64 = rng.sample(StandardNormal);
        let x = self.x;
        self.x = [
            self.phi[0][0] * x[0] + self.phi[0][1] * x[1] + self.chol[0][0] * n1,
            self.phi[1][0] * x[0]
                + self.phi[1][1] * x[1]
                + self.chol[1][0] * n1
                + self.chol[1][1] * n2,
        ];
        self.output()
    }

    fn output(&self) -> f64 {
        self.out[0] * self.x[0] + self.out[1] * self.x[1]
    }
}

/// The three Dryden components generated along the frozen field's coordinate, one grid point
/// per call of [`SpatialDryden::step`].
#[derive(Debug, Clone, Copy)]
pub struct SpatialDryden {
    params: DrydenParams,
    u_rho: f64,
    u_gain: f64,
    u: f64,
    v: SecondOrder,
    w: SecondOrder,
}

impl SpatialDryden {
    /// A generator with grid step `ds_m`, started from the stationary distribution.
    pub fn new<R: Rng>(
        params: DrydenParams,
        ds_m: f64,
        rng: &mut R,
    ) -> Result<SpatialDryden, LinalgError> {
        let [su, sv, sw] = params.sigma_mps;
        let [lu, lv, lw] = params.scale_m;
        let u_rho = (-ds_m / lu).exp();
        let mut v = SecondOrder::new(sv, lv, ds_m)?;
        let mut w = SecondOrder::new(sw, lw, ds_m)?;
        let n: f64 = rng.sample(StandardNormal);
        v.start(lv, rng);
        w.start(lw, rng);
        Ok(SpatialDryden {
            params,
            u_rho,
            u_gain: su * (1.0 - u_rho * u_rho).max(0.0).sqrt(),
            u: su * n,
            v,
            w,
        })
    }

    /// The parameters it was built with.
    pub fn params(&self) -> DrydenParams {
        self.params
    }

    /// The current grid point [u, v, w], m/s.
    pub fn current(&self) -> [f64; 3] {
        [self.u, self.v.output(), self.w.output()]
    }

    /// Advances one grid step and returns the new point [u, v, w], m/s.
    pub fn step<R: Rng>(&mut self, rng: &mut R) -> [f64; 3] {
        let n: f64 = rng.sample(StandardNormal);
        self.u = self.u_rho * self.u + self.u_gain * n;
        let v = self.v.step(rng);
        let w = self.w.step(rng);
        [self.u, v, w]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_lengths_and_intensities_match_the_worked_values() {
        // research notes, W20 = 5 m/s: h = 5 m → Lu 36.6 m, σu 0.971 m/s; h = 50 m → 202.3 m.
        let p = DrydenParams::mil_f_8785c_low_altitude(5.0, 5.0);
        assert!((p.scale_m[0] - 36.6).abs() < 0.1, "{p:?}");
        assert!((p.sigma_mps[0] - 0.971).abs() < 0.002, "{p:?}");
        assert!((p.sigma_mps[2] - 0.5).abs() < 1e-12);
        let p = DrydenParams::mil_f_8785c_low_altitude(50.0, 5.0);
        assert!((p.scale_m[0] - 202.3).abs() < 0.2, "{p:?}");
        // Below 10 ft the height is clipped.
        let p = DrydenParams::mil_f_8785c_low_altitude(2.0, 5.0);
        assert!((p.scale_m[2] - 3.048).abs() < 1e-9);
    }

    #[test]
    fn log_profile_ratios_match_the_tabulated_values() {
        let z0 = 0.15 * FOOT_M;
        let r = log_profile_ratio(10.0, W20_HEIGHT_M, z0);
        assert!((r - 1.101).abs() < 0.002, "{r}");
        let r = log_profile_ratio(2.0, W20_HEIGHT_M, z0);
        assert!((r - 0.772).abs() < 0.002, "{r}");
    }

    #[test]
    fn the_v_spectrum_equals_its_dc_level_at_the_corner_and_integrates_to_sigma_squared() {
        let p = DrydenParams {
            sigma_mps: [1.0, 1.0, 1.0],
            scale_m: [10.0, 10.0, 10.0],
        };
        let v = 5.0;
        assert!((p.psd(1, v / 10.0, v) - p.psd(1, 0.0, v)).abs() < 1e-12);
        assert!((p.psd(0, v / 10.0, v) - 0.5 * p.psd(0, 0.0, v)).abs() < 1e-12);
        for axis in 0..3 {
            // ∫0^∞ by substitution ω = tan θ · V/L.
            let n = 20_000;
            let mut sum = 0.0;
            for i in 0..n {
                let th = (i as f64 + 0.5) / n as f64 * std::f64::consts::FRAC_PI_2;
                let w = th.tan() * v / 10.0;
                let dw = v / 10.0 / th.cos().powi(2) * std::f64::consts::FRAC_PI_2 / n as f64;
                sum += p.psd(axis, w, v) * dw;
            }
            assert!((sum - 1.0).abs() < 1e-3, "axis {axis}: {sum}");
        }
    }
}
