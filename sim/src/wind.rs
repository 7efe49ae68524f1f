//! The wind field: a sustained wind `W0(t, h)` (speed, direction *from*, optional slow sinusoidal
//! drift of both, MIL-F-8785C log profile in height) plus frozen Dryden turbulence `δW`, so that
//! `W = W0 + δW` (the paper's Eq. 1) at any point and time.
//!
//! # Frozen turbulence in hover
//!
//! Taylor's frozen-field hypothesis turns the spatial Dryden spectra into temporal ones through
//! the speed of the aircraft relative to the air. In hover the aircraft is still and the air moves,
//! so the field is frozen in the *air mass* and advected past the ground at the mean wind speed
//! `V` (floored at [`TurbulenceParams::advection_floor_mps`], since at `V → 0` the temporal spectra
//! degenerate). The field is a function of one coordinate, `s = V·t − ξ`, where ξ is the
//! along-wind position of the point (downwind positive) relative to the hover point: every point
//! on a line along the wind sees the same eddies, the upwind one `Δξ/V` seconds earlier. That is
//! what the paper's flight test relies on (an anemometer 5 m upwind sees each eddy ≈1 s before
//! the rotor). Simplifications, on purpose: the advection speed is the nominal mean wind (the
//! drift changes `W0`, not the eddies' speed); the field is perfectly coherent across the wind
//! and in height, with scale lengths and intensities for the hover height; the turbulence axes
//! (u along, v across, w vertical) follow the current mean wind direction.
//!
//! The grid of `s` is generated ahead of the simulation time (see [`WindField::prepare`]) and kept
//! in a ring buffer that reaches [`BACK_MARGIN_M`] downwind of the hover point; a point further
//! downwind sees the oldest grid value. Between grid points the field is interpolated linearly.

use rand_chacha::ChaCha20Rng;

use crate::dryden::{self, DrydenParams, SpatialDryden};
use crate::linalg::LinalgError;
use crate::rng::{self, Stream};

/// How far downwind of the hover point the turbulence is kept, m.
pub const BACK_MARGIN_M: f64 = 50.0;

/// Dryden turbulence options.
#[derive(serde::Serialize, Debug, Clone, Copy, PartialEq)]
pub struct TurbulenceParams {
    /// Turbulence on (false: `δW = 0`).
    pub enabled: bool,
    /// Wind speed at 20 ft that sets the intensity (MIL-F-8785C: light 7.7, moderate 15.4,
    /// severe 23.2 m/s), m/s; `None`: the sustained wind at 20 ft of this scenario.
    pub w20_mps: Option<f64>,
    /// Lowest advection speed of the frozen field, m/s.
    pub advection_floor_mps: f64,
}

/// Sustained wind and turbulence of a scenario.
#[derive(serde::Serialize, Debug, Clone, Copy, PartialEq)]
pub struct WindParams {
    /// Sustained wind speed at `reference_height_m`, m/s.
    pub speed_mps: f64,
    /// Height above ground at which `speed_mps` holds, m.
    pub reference_height_m: f64,
    /// Direction the sustained wind comes from, degrees clockwise from north.
    pub direction_from_deg: f64,
    /// Amplitude of the sinusoidal drift of the speed, fraction of `speed_mps` (0: none).
    pub speed_drift_fraction: f64,
    /// Period of the speed drift, s.
    pub speed_drift_period_s: f64,
    /// Amplitude of the sinusoidal drift of the direction, degrees (0: none).
    pub direction_drift_deg: f64,
    /// Period of the direction drift, s.
    pub direction_drift_period_s: f64,
    /// MIL-F-8785C log profile in height on (false: the same sustained wind at every height).
    pub log_profile: bool,
    /// Surface roughness length z0 of the profile, m (MIL-F-8785C: 0.15 ft for category C).
    pub roughness_m: f64,
    /// Turbulence.
    pub turbulence: TurbulenceParams,
}

impl WindParams {
    /// The sustained speed at `height_m` without drift, m/s.
    pub fn speed_at_height(&self, height_m: f64) -> f64 {
        if self.log_profile {
            self.speed_mps
                * dryden::log_profile_ratio(height_m, self.reference_height_m, self.roughness_m)
        } else {
            self.speed_mps
        }
    }

    /// The W20 that sets the turbulence intensity, m/s.
    pub fn w20_mps(&self) -> f64 {
        self.turbulence
            .w20_mps
            .unwrap_or_else(|| self.speed_at_height(dryden::W20_HEIGHT_M))
    }
}

/// The frozen turbulence grid along `s`.
#[derive(Debug, Clone)]
struct Frozen {
    generator: SpatialDryden,
    rng: ChaCha20Rng,
    ds_m: f64,
    /// s of grid index 0, m.
    s0_m: f64,
    /// How far upwind of the hover point the field must be ready, m.
    front_m: f64,
    buffer: Vec<[f64; 3]>,
    /// Index of the next grid point to generate.
    next: i64,
}

impl Frozen {
    fn value(&self, k: i64) -> [f64; 3] {
        let n = self.buffer.len() as i64;
        let k = k.clamp(self.next - n, self.next - 1);
        let i = k.rem_euclid(n) as usize;
        self.buffer.get(i).copied().unwrap_or([0.0; 3])
    }

    fn at(&self, s_m: f64) -> [f64; 3] {
        let x = (s_m - self.s0_m) / self.ds_m;
        if !x.is_finite() {
            return [0.0; 3];
        }
        let k = x.floor();
        let f = x - k;
        let k = k as i64;
        let a = self.value(k);
        let b = self.value(k + 1);
        [
            a[0] + f * (b[0] - a[0]),
            a[1] + f * (b[1] - a[1]),
            a[2] + f * (b[2] - a[2]),
        ]
    }

    fn generate_to(&mut self, s_m: f64) {
        let n = self.buffer.len() as i64;
        while self.s0_m + (self.next - 1) as f64 * self.ds_m < s_m {
            let value = self.generator.step(&mut self.rng);
            if let Some(slot) = self.buffer.get_mut(self.next.rem_euclid(n) as usize) {
                *slot = value;
            }
            self.next += 1;
        }
    }
}

/// The wind at every point and time of a simulation.
#[derive(Debug, Clone)]
pub struct WindField {
    params: WindParams,
    origin_ned_m: [f64; 3],
    drift_phase_rad: [f64; 2],
    advection_mps: f64,
    dryden: Option<DrydenParams>,
    frozen: Option<Frozen>,
}

impl WindField {
    /// The field of `params` around the hover point `origin_ned_m` (origin on the ground, so its
    /// height is `−origin_ned_m[2]`); `upwind_reach_m` is the farthest upwind distance of any point
    /// that will be queried (the anemometer's).
    pub fn new(
        params: &WindParams,
        origin_ned_m: [f64; 3],
        upwind_reach_m: f64,
        seed: u64,
    ) -> Result<WindField, LinalgError> {
        use rand::Rng;
        let mut drift_rng = rng::stream(seed, Stream::WindDrift);
        let drift_phase_rad = [
            drift_rng.random::<f64>() * std::f64::consts::TAU,
            drift_rng.random::<f64>() * std::f64::consts::TAU,
        ];
        let height = -origin_ned_m[2];
        let advection_mps = params
            .speed_at_height(height)
            .abs()
            .max(params.turbulence.advection_floor_mps)
            .max(1e-3);
        let (dryden, frozen) = if params.turbulence.enabled && params.w20_mps() > 0.0 {
            let p = DrydenParams::mil_f_8785c_low_altitude(height, params.w20_mps());
            let min_scale = p.scale_m.iter().copied().fold(f64::INFINITY, f64::min);
            let ds_m = (min_scale / 100.0).min(0.05);
            let mut rng = rng::stream(seed, Stream::Turbulence);
            let generator = SpatialDryden::new(p, ds_m, &mut rng)?;
            let front_m = upwind_reach_m.max(0.0) + 2.0;
            let len = ((front_m + BACK_MARGIN_M) / ds_m).ceil() as usize + 64;
            let mut frozen = Frozen {
                generator,
                rng,
                ds_m,
                s0_m: -BACK_MARGIN_M,
                front_m,
                buffer: vec![[0.0; 3]; len],
                next: 1,
            };
            if let Some(first) = frozen.buffer.first_mut() {
                *first = generator.current();
            }
            frozen.generate_to(front_m);
            (Some(p), Some(frozen))
        } else {
            (None, None)
        };
        Ok(WindField {
            params: *params,
            origin_ned_m,
            drift_phase_rad,
            advection_mps,
            dryden,
            frozen,
        })
    }

    /// The Dryden parameters in use (`None` without turbulence).
    pub fn dryden(&self) -> Option<DrydenParams> {
        self.dryden
    }

    /// The speed at which the frozen field blows past the ground, m/s.
    pub fn advection_mps(&self) -> f64 {
        self.advection_mps
    }

    /// Makes the field ready for every query up to time `t_s`: call before integrating to `t_s`.
    pub fn prepare(&mut self, t_s: f64) {
        let v = self.advection_mps;
        if let Some(frozen) = &mut self.frozen {
            let front = frozen.front_m;
            frozen.generate_to(v * t_s + front);
        }
    }

    /// Direction the sustained wind comes from at `t_s`, rad.
    pub fn direction_from_rad(&self, t_s: f64) -> f64 {
        let p = &self.params;
        let drift = if p.direction_drift_deg != 0.0 && p.direction_drift_period_s > 0.0 {
            p.direction_drift_deg
                * (std::f64::consts::TAU * t_s / p.direction_drift_period_s
                    + self.drift_phase_rad[1])
                    .sin()
        } else {
            0.0
        };
        (p.direction_from_deg + drift).to_radians()
    }

    /// Unit vector (north, east) of the direction the air moves to at `t_s`.
    fn downwind(&self, t_s: f64) -> [f64; 2] {
        let chi = self.direction_from_rad(t_s);
        [-chi.cos(), -chi.sin()]
    }

    /// The sustained wind `W0` at `t_s` and `pos_ned_m` (the direction the air moves to), NED, m/s.
    pub fn sustained(&self, t_s: f64, pos_ned_m: &[f64; 3]) -> [f64; 3] {
        let p = &self.params;
        let drift = if p.speed_drift_fraction != 0.0 && p.speed_drift_period_s > 0.0 {
            1.0 + p.speed_drift_fraction
                * (std::f64::consts::TAU * t_s / p.speed_drift_period_s + self.drift_phase_rad[0])
                    .sin()
        } else {
            1.0
        };
        let speed = p.speed_at_height(-pos_ned_m[2]) * drift;
        let d = self.downwind(t_s);
        [speed * d[0], speed * d[1], 0.0]
    }

    /// The turbulence `δW` at `t_s` and `pos_ned_m`, NED, m/s.
    pub fn turbulence(&self, t_s: f64, pos_ned_m: &[f64; 3]) -> [f64; 3] {
        let Some(frozen) = &self.frozen else {
            return [0.0; 3];
        };
        let d = self.downwind(t_s);
        let xi = (pos_ned_m[0] - self.origin_ned_m[0]) * d[0]
            + (pos_ned_m[1] - self.origin_ned_m[1]) * d[1];
        let [u, v, w] = frozen.at(self.advection_mps * t_s - xi);
        // u along the wind, v to its right (seen looking downwind), w down.
        [u * d[0] - v * d[1], u * d[1] + v * d[0], w]
    }

    /// `(W0, δW)` at `t_s` and `pos_ned_m`, NED, m/s.
    pub fn at(&self, t_s: f64, pos_ned_m: &[f64; 3]) -> ([f64; 3], [f64; 3]) {
        (
            self.sustained(t_s, pos_ned_m),
            self.turbulence(t_s, pos_ned_m),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> WindParams {
        WindParams {
            speed_mps: 5.0,
            reference_height_m: 4.5,
            direction_from_deg: 90.0,
            speed_drift_fraction: 0.0,
            speed_drift_period_s: 0.0,
            direction_drift_deg: 0.0,
            direction_drift_period_s: 0.0,
            log_profile: true,
            roughness_m: 0.15 * dryden::FOOT_M,
            turbulence: TurbulenceParams {
                enabled: true,
                w20_mps: None,
                advection_floor_mps: 1.0,
            },
        }
    }

    #[test]
    fn a_wind_from_the_east_blows_to_the_west() {
        let field = WindField::new(&params(), [0.0, 0.0, -4.5], 5.0, 1).unwrap();
        let w0 = field.sustained(0.0, &[0.0, 0.0, -4.5]);
        assert!(w0[0].abs() < 1e-12 && (w0[1] + 5.0).abs() < 1e-12, "{w0:?}");
    }

    #[test]
    fn an_upwind_point_sees_the_eddy_earlier_by_distance_over_speed() {
        let mut field = WindField::new(&params(), [0.0, 0.0, -4.5], 5.0, 7).unwrap();
        field.prepare(20.0);
        let upwind = [0.0, 5.0, -4.5];
        let lag = 5.0 / field.advection_mps();
        for i in 0..50 {
            let t = 5.0 + i as f64 * 0.1;
            let a = field.turbulence(t, &upwind);
            let b = field.turbulence(t + lag, &[0.0, 0.0, -4.5]);
            for k in 0..3 {
                assert!((a[k] - b[k]).abs() < 1e-9, "{a:?} {b:?}");
            }
        }
    }
}
