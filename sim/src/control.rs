//! Who flies the truth vehicle: a hover/position-hold autopilot designed by LQR on the vehicle
//! file's linear model (A, B), or a loose "pilot" (the same structure with a much lower gain and
//! small random stick inputs, for the paper's open-loop test).
//!
//! The design model augments the 13 states of Eq. 13 with the position error in the frame of
//! the commanded heading (`ė ≈ [u v w]` at small attitude), its integral and the integral of the
//! heading error, so the loop holds position and heading without steady error while the wind
//! needs a non-trim attitude. It is discretised exactly (zero-order hold) at the controls rate,
//! and the discrete algebraic Riccati equation is solved by the doubling algorithm (the R-50's
//! open-loop hover phugoid is unstable; the design checks that the closed loop is stable).
//!
//! The controller sees the **true** state, including the flap and stabilizer-bar angles that a
//! real autopilot cannot measure: the simulator needs a helicopter that hovers where the
//! scenario says, not a study of estimator-in-the-loop control. Sensors and estimator never see
//! the controller's internals; they see its commands on `/fcs/controls`.

use heliwind_shared::vehicle::{CONTROLS, STATES, Vehicle};
use nalgebra::{DMatrix, SMatrix};
use rand::Rng;
use rand_chacha::ChaCha20Rng;
use rand_distr::StandardNormal;

use crate::error::SimError;
use crate::linalg;
use crate::truth::{N, wrap_pi};

/// Number of states of the design model: 13 + position error (3) + its integral (3) + the
/// integral of the heading error (1).
pub const DESIGN_STATES: usize = 20;

/// Who flies.
#[derive(serde::Serialize, Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlightMode {
    /// The LQR autopilot, tightly closed (the paper's closed-loop test).
    Autopilot,
    /// A loose, slow pilot loop with random stick inputs (the paper's open-loop test).
    Pilot,
}

/// Bryson-style weights of the LQR design: the largest acceptable value of each quantity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqrWeights {
    /// Largest acceptable value per design state (13 states in contract order, then position
    /// error x y z, its integrals, the heading-error integral), SI.
    pub state_max: [f64; DESIGN_STATES],
    /// Largest acceptable control deviation per channel, control units.
    pub control_max: [f64; CONTROLS],
}

impl LqrWeights {
    /// The autopilot's weights.
    pub const AUTOPILOT: LqrWeights = LqrWeights {
        state_max: [
            1.0, 1.0, 0.5, // u v w
            0.5, 0.5, 0.2, // p q r
            0.15, 0.15, 0.01, // Φ Θ Ψ
            1.0, 1.0, 1.0, 1.0, // flap and bar (free)
            0.3, 0.3, 0.2, // position error
            1.0, 1.0, 0.5, // its integral
            0.1, // heading-error integral
        ],
        control_max: [0.1, 0.05, 0.05, 0.05],
    };

    /// The pilot's weights: loose position and heading, expensive stick.
    pub const PILOT: LqrWeights = LqrWeights {
        state_max: [
            2.0, 2.0, 1.0, // u v w
            1.0, 1.0, 0.6, // p q r
            0.3, 0.3, 0.1, // Φ Θ Ψ
            1.0, 1.0, 1.0, 1.0, // flap and bar
            1.5, 1.5, 0.8, // position error
            8.0, 8.0, 4.0, // its integral
            1.0, // heading-error integral
        ],
        control_max: [0.03, 0.03, 0.03, 0.03],
    };
}

/// What the loop should hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// Hover point, NED, m.
    pub pos_ned_m: [f64; 3],
    /// Commanded heading, rad.
    pub heading_rad: f64,
    /// Commanded yaw rate, rad/s.
    pub yaw_rate_radps: f64,
}

/// Random stick inputs of the pilot: a first-order Gauss–Markov process per channel.
#[derive(Debug, Clone)]
pub struct Stick {
    /// Stationary σ per channel, control units.
    pub std: f64,
    rho: f64,
    state: [f64; CONTROLS],
    rng: ChaCha20Rng,
}

impl Stick {
    /// Stick noise of σ `std` and correlation time `tau_s`, stepped every `dt_s`.
    pub fn new(std: f64, tau_s: f64, dt_s: f64, rng: ChaCha20Rng) -> Stick {
        let rho = if tau_s > 0.0 {
            (-dt_s / tau_s).exp()
        } else {
            0.0
        };
        Stick {
            std,
            rho,
            state: [0.0; CONTROLS],
            rng,
        }
    }

    fn step(&mut self) -> [f64; CONTROLS] {
        let gain = self.std * (1.0 - self.rho * self.rho).max(0.0).sqrt();
        for s in &mut self.state {
            let n: f64 = self.rng.sample(StandardNormal);
            *s = self.rho * *s + gain * n;
        }
        self.state
    }
}

/// Position and heading hold by state feedback, stepped at the controls rate.
#[derive(Debug, Clone)]
pub struct HoverController {
    gain: SMatrix<f64, CONTROLS, DESIGN_STATES>,
    dt_s: f64,
    x0: [f64; STATES],
    u0: [f64; CONTROLS],
    u_offset: [f64; CONTROLS],
    integral: [f64; 4],
    limit: f64,
    stick: Option<Stick>,
    closed_loop_radius: f64,
}

/// The LQR gain `K` (`u = −K e`) of the augmented hover model of `vehicle` for a loop period
/// `dt_s`, and the spectral radius of the discrete closed loop.
pub fn design_lqr(
    vehicle: &Vehicle,
    dt_s: f64,
    weights: &LqrWeights,
) -> Result<(SMatrix<f64, CONTROLS, DESIGN_STATES>, f64), SimError> {
    let n = DESIGN_STATES;
    let mut a = DMatrix::<f64>::zeros(n, n);
    let mut b = DMatrix::<f64>::zeros(n, CONTROLS);
    for i in 0..STATES {
        for j in 0..STATES {
            a[(i, j)] = vehicle.a[i][j];
        }
        for j in 0..CONTROLS {
            b[(i, j)] = vehicle.b[i][j];
        }
    }
    for i in 0..3 {
        a[(13 + i, i)] = 1.0;
        a[(16 + i, 13 + i)] = 1.0;
    }
    a[(19, 8)] = 1.0;
    let (ad, bd) = linalg::discretize_zoh(&a, &b, dt_s)?;
    let mut q = DMatrix::<f64>::zeros(n, n);
    for (i, m) in weights.state_max.iter().enumerate() {
        q[(i, i)] = 1.0 / (m * m);
    }
    let mut r = DMatrix::<f64>::zeros(CONTROLS, CONTROLS);
    for (i, m) in weights.control_max.iter().enumerate() {
        r[(i, i)] = 1.0 / (m * m);
    }
    // The cost is per second of flight: scale the discrete weights by the period.
    let q = q * dt_s;
    let r = r * dt_s;
    let p = linalg::dare(&ad, &bd, &q, &r)?;
    let btp = bd.transpose() * &p;
    let k = (&r + &btp * &bd)
        .try_inverse()
        .ok_or_else(|| SimError::Design("R + BᵀPB is singular".into()))?
        * btp
        * &ad;
    let radius = linalg::spectral_radius(&(&ad - &bd * &k))?;
    if !radius.is_finite() || radius >= 1.0 {
        return Err(SimError::Design(format!(
            "the closed loop is not stable on the linear model (spectral radius {radius})"
        )));
    }
    let mut gain = SMatrix::<f64, CONTROLS, DESIGN_STATES>::zeros();
    for i in 0..CONTROLS {
        for j in 0..n {
            gain[(i, j)] = k[(i, j)];
        }
    }
    Ok((gain, radius))
}

impl HoverController {
    /// A controller of period `dt_s` with `weights`; `stick` adds the pilot's random inputs.
    pub fn new(
        vehicle: &Vehicle,
        dt_s: f64,
        weights: &LqrWeights,
        stick: Option<Stick>,
    ) -> Result<HoverController, SimError> {
        let (gain, closed_loop_radius) = design_lqr(vehicle, dt_s, weights)?;
        Ok(HoverController {
            gain,
            dt_s,
            x0: vehicle.trim.state,
            u0: vehicle.trim.controls,
            u_offset: [0.0; CONTROLS],
            integral: [0.0; 4],
            limit: 1.0,
            stick,
            closed_loop_radius,
        })
    }

    /// Spectral radius of the designed discrete closed loop on the linear model.
    pub fn closed_loop_radius(&self) -> f64 {
        self.closed_loop_radius
    }

    fn error(&self, x: &[f64; N], reference: &Reference) -> SMatrix<f64, DESIGN_STATES, 1> {
        let mut e = SMatrix::<f64, DESIGN_STATES, 1>::zeros();
        for i in 0..STATES {
            e[i] = x[i] - self.x0[i];
        }
        e[5] = x[5] - reference.yaw_rate_radps;
        e[8] = wrap_pi(x[8] - reference.heading_rad);
        let (s, c) = reference.heading_rad.sin_cos();
        let dn = x[13] - reference.pos_ned_m[0];
        let de = x[14] - reference.pos_ned_m[1];
        e[13] = c * dn + s * de;
        e[14] = -s * dn + c * de;
        e[15] = x[15] - reference.pos_ned_m[2];
        for i in 0..4 {
            e[16 + i] = self.integral[i];
        }
        e
    }

    /// Sets the feed-forward so that the controller commands `u_trim` in state `x` (the hover
    /// trim at the reference): the flight starts without a transient.
    pub fn start_at(&mut self, x: &[f64; N], reference: &Reference, u_trim: &[f64; CONTROLS]) {
        self.integral = [0.0; 4];
        let ke = self.gain * self.error(x, reference);
        for i in 0..CONTROLS {
            self.u_offset[i] = u_trim[i] - self.u0[i] + ke[i];
        }
    }

    /// The command for state `x` (one loop period).
    pub fn command(&mut self, x: &[f64; N], reference: &Reference) -> [f64; CONTROLS] {
        let e = self.error(x, reference);
        let ke = self.gain * e;
        let stick = self.stick.as_mut().map(Stick::step).unwrap_or([0.0; 4]);
        let mut u = [0.0; CONTROLS];
        let mut saturated = false;
        for i in 0..CONTROLS {
            let raw = self.u0[i] + self.u_offset[i] - ke[i] + stick[i];
            let lo = self.u0[i] - self.limit;
            let hi = self.u0[i] + self.limit;
            saturated |= !(lo..=hi).contains(&raw);
            u[i] = raw.clamp(lo, hi);
        }
        // Conditional integration: no wind-up while a channel is saturated.
        if !saturated {
            for i in 0..3 {
                self.integral[i] = (self.integral[i] + e[13 + i] * self.dt_s).clamp(-50.0, 50.0);
            }
            self.integral[3] = (self.integral[3] + e[8] * self.dt_s).clamp(-10.0, 10.0);
        }
        u
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lqr_stabilises_the_unstable_r50_hover_phugoid() {
        let v = Vehicle::default_r50().unwrap();
        let (_, radius) = design_lqr(&v, 0.01, &LqrWeights::AUTOPILOT).unwrap();
        assert!(radius < 1.0);
        let (_, radius) = design_lqr(&v, 0.01, &LqrWeights::PILOT).unwrap();
        assert!(radius < 1.0);
    }

    #[test]
    fn wrap_keeps_angles_in_minus_pi_to_pi() {
        assert!((wrap_pi(3.5 * std::f64::consts::PI) + 0.5 * std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_pi(-std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    }
}
