//! The truth vehicle: the quasi-nonlinear model of the vehicle file (the paper's Eqs. 7–24, in
//! the "physical" mass form of the project's method), written here independently of the
//! estimator, and made to differ from the file the way a real helicopter differs from its
//! identified model.
//!
//! # Model
//!
//! With `C = C_I^B(Φ, Θ, Ψ)` (Eq. 7), the wind *as the aerodynamics feel it* `V_wind,a` (below),
//! `x6 = [V_B − V_wind,a − X0_V ; ω − X0_ω]`, `xH = [β1c β1s κ1c κ1s] − X0_H`, `u = U_act − U0`:
//!
//! ```text
//! [ΔFa/m ; I⁻¹ΔMa] = A66ᵃ x6 + A6H xH + B6 u                       (Eq. 15)
//! F̄a = (m F̄a0 + ΔFa)/m_c,  Ma = Ma0 + ΔMa                          (physical form of Eq. 18)
//! V̇_B = −ω × V_B + F̄g(Φ, Θ) + F̄a                                  (Eqs. 8, 9)
//! ω̇ = I⁻¹ (Ma − ω × Iω)                                            (Eqs. 10, 11)
//! [Φ̇ Θ̇ Ψ̇] from Eq. 12,  ẋH = A_H6 x6 + A_HH xH + B_H u             (Eq. 19)
//! ṙ_NED = Cᵀ V_B
//! ```
//!
//! `F̄a0 = ω0 × V0 − F̄g(Φ0, Θ0)`, `Ma0 = ω0 × Iω0` (the base vehicle's trim), and
//! `A66ᵃ = A66 − K`, K the Jacobian of the inertial terms `[−ω×V ; −I⁻¹(ω×Iω)]` at the trim
//! (zero at hover). A's attitude columns are not used: gravity comes from Eq. 9.
//!
//! # How the truth differs from the file (each switchable, see [`Mismatch`])
//!
//! - **Mass**: `m_c ≠ m`. The rotor's force at a given control setting does not depend on the
//!   mass, so a heavier helicopter hovers at a larger collective, and its specific forces are
//!   `(m F̄a0 + ΔFa)/m_c`.
//! - **Derivatives**: every nonzero aerodynamic entry (A rows u…r except the attitude columns,
//!   the flap/bar block A_HH, and all of B) is multiplied by a seeded factor from
//!   `[1 − spread, 1 + spread]`. The rate-coupling entries of the flap rows (A_H6) are kinematics
//!   and stay.
//! - **Actuator lag**: a first-order lag per channel between the (delayed) command and the
//!   control that acts.
//! - **Gust response**: the turbulence `δW` reaches the aerodynamics through a first-order lag
//!   (the rotor disc and inflow do not respond instantly) and scaled per body axis:
//!   `V_wind,a = C·W0 + diag(k)·C·lag(δW)`. The *sustained* wind enters exactly like airspeed
//!   (hovering in a steady 10 kt wind is flying at 10 kt), so the mean response stays that of
//!   the model; only the gust response differs.
//! - **Dynamic gust model** (method.md §7, the paper's Eqs. 46–50): the truth has gust states
//!   `[u_g v_g q_g r_g]` that follow the wind the aerodynamics feel, `τ_ug u̇_g = −u_g − U_w,a`,
//!   `τ_vg v̇_g = −v_g − V_w,a`, `τ_qg q̇_g = −q_g − k_qg^ug u̇_g`, `τ_rg ṙ_g = −r_g − k_rg^vg v̇_g`,
//!   and add `A_q q_g + A_r r_g − M_g ẋ_g` to the force, moment (A_q, A_r: the q and r columns
//!   of the truth's A66ᵃ) and flapping rows (of A_H6). In a sustained wind they settle at
//!   `[−U_w −V_w 0 0]` and change nothing; the response to a gust is no longer the response
//!   to airspeed. The paper's values ([`Gust::PAPER_TABLE_3`]) are one setting.
//!
//! With every mismatch off the truth is the model of the file exactly.

use heliwind_shared::vehicle::{CONTROLS, GUST_STATES, Gust, STATES, Vehicle};
use nalgebra::{Matrix3, SMatrix, SVector};
use rand::Rng;

use crate::error::SimError;
use crate::rng::{self, Stream};

/// Standard gravity, m/s² (the value in the default vehicle's gravity entries).
pub const GRAVITY_MPS2: f64 = 9.80665;

/// Length of the integrated truth state: the 13 model states, NED position (3), acting controls
/// (4, the actuator-lag states), the lagged turbulence seen by the rotor (3, NED) and the
/// gust-model states `[u_g v_g q_g r_g]` (4; zero without the gust model).
pub const N: usize = 27;
/// Index of the NED position in the truth state.
pub const POS: usize = 13;
/// Index of the acting controls in the truth state.
pub const ACT: usize = 16;
/// Index of the rotor-lagged turbulence in the truth state.
pub const GUST: usize = 20;
/// Index of the gust-model states `[u_g v_g q_g r_g]` in the truth state.
pub const GUST_MODEL: usize = 23;

/// How the truth vehicle differs from its vehicle file.
#[derive(serde::Serialize, Debug, Clone, Copy, PartialEq)]
pub struct Mismatch {
    /// Truth mass as a multiple of the file's base mass; `None`: the file's `current_kg`.
    pub mass_ratio: Option<f64>,
    /// Half-width of the uniform factor on each aerodynamic derivative (0.15 → ×[0.85, 1.15]).
    pub derivative_spread: f64,
    /// First-order actuator time constant per channel `[ped lat lon col]`, s (0: none).
    pub actuator_lag_s: [f64; CONTROLS],
    /// Gain of the turbulence in the aerodynamics, body x y z (1: as airspeed).
    pub gust_gain: [f64; 3],
    /// Time constant of the rotor-disc lag of the turbulence, s (0: none).
    pub gust_lag_s: f64,
    /// The truth's dynamic gust model (method.md §7), `None`: none.
    pub gust_model: Option<Gust>,
    /// Gain of the air-velocity derivatives per body axis `[u v w]`: the u, v, w columns of the
    /// force and moment rows are multiplied by it (after the random factors). A scale error of
    /// the wind-to-force path, as `heliwind calibrate` estimates it (1: none).
    pub velocity_gain: [f64; 3],
    /// The seed of the derivative factors — which helicopter flies; `None`: the flight's seed.
    /// Two flights with the same airframe seed and other seeds fly the same helicopter through
    /// different noise, turbulence and faults.
    pub airframe_seed: Option<u64>,
}

impl Mismatch {
    /// No mismatch: the truth is the vehicle file.
    pub const NONE: Mismatch = Mismatch {
        mass_ratio: None,
        derivative_spread: 0.0,
        actuator_lag_s: [0.0; CONTROLS],
        gust_gain: [1.0; 3],
        gust_lag_s: 0.0,
        gust_model: None,
        velocity_gain: [1.0; 3],
        airframe_seed: None,
    };
}

/// What one evaluation of the truth model gives besides the state derivative.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Derivative {
    /// Time derivative of the truth state.
    pub dx: [f64; N],
    /// Specific aerodynamic force F̄a, body FRD, m/s².
    pub aero_force_mps2: [f64; 3],
    /// Total aerodynamic moment Ma, body FRD, N·m.
    pub aero_moment_nm: [f64; 3],
    /// Angular acceleration ω̇, body FRD, rad/s².
    pub omega_dot_radps2: [f64; 3],
}

type M6x6 = [[f64; 6]; 6];
type M6x4 = [[f64; 4]; 6];
type M4x6 = [[f64; 6]; 4];
type M4x4 = [[f64; 4]; 4];

/// The truth vehicle.
#[derive(Debug, Clone)]
pub struct TruthModel {
    a66: M6x6,
    a6h: M6x4,
    b6: M6x4,
    ah6: M4x6,
    ahh: M4x4,
    bh: M4x4,
    x0: [f64; STATES],
    u0: [f64; CONTROLS],
    fa0_mps2: [f64; 3],
    ma0_nm: [f64; 3],
    mass_base_kg: f64,
    mass_kg: f64,
    inertia: Matrix3<f64>,
    inertia_inv: Matrix3<f64>,
    mismatch: Mismatch,
    /// RMS of (factor − 1) over the perturbed derivatives.
    derivative_factors_rms: f64,
}

/// DCM from NED to body, Eq. 7.
pub fn dcm(phi: f64, theta: f64, psi: f64) -> [[f64; 3]; 3] {
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = psi.sin_cos();
    [
        [cp * ct, sp * ct, -st],
        [cp * st * sf - sp * cf, sp * st * sf + cp * cf, ct * sf],
        [cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf],
    ]
}

/// `C · v`.
pub fn rotate(c: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    [
        c[0][0] * v[0] + c[0][1] * v[1] + c[0][2] * v[2],
        c[1][0] * v[0] + c[1][1] * v[1] + c[1][2] * v[2],
        c[2][0] * v[0] + c[2][1] * v[1] + c[2][2] * v[2],
    ]
}

/// `Cᵀ · v`.
pub fn rotate_back(c: &[[f64; 3]; 3], v: &[f64; 3]) -> [f64; 3] {
    [
        c[0][0] * v[0] + c[1][0] * v[1] + c[2][0] * v[2],
        c[0][1] * v[0] + c[1][1] * v[1] + c[2][1] * v[2],
        c[0][2] * v[0] + c[1][2] * v[1] + c[2][2] * v[2],
    ]
}

/// `a × b`.
pub fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// An angle wrapped to (−π, π], rad.
pub fn wrap_pi(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if w <= -std::f64::consts::PI {
        w + std::f64::consts::TAU
    } else {
        w
    }
}

/// Specific gravity in body axes, Eq. 9.
pub fn gravity_body(phi: f64, theta: f64) -> [f64; 3] {
    [
        -GRAVITY_MPS2 * theta.sin(),
        GRAVITY_MPS2 * phi.sin() * theta.cos(),
        GRAVITY_MPS2 * phi.cos() * theta.cos(),
    ]
}

fn dot<const K: usize>(a: &[f64; K], b: &[f64; K]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn mat3(t: [[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::new(
        t[0][0], t[0][1], t[0][2], t[1][0], t[1][1], t[1][2], t[2][0], t[2][1], t[2][2],
    )
}

fn vec3(v: SVector<f64, 3>) -> [f64; 3] {
    [v[0], v[1], v[2]]
}

impl TruthModel {
    /// The truth vehicle of `vehicle` with `mismatch`; the derivative factors are drawn from
    /// `seed`'s derivative stream.
    pub fn new(vehicle: &Vehicle, mismatch: &Mismatch, seed: u64) -> Result<TruthModel, SimError> {
        let bad = |reason: String| SimError::Vehicle {
            vehicle: vehicle.name.clone(),
            reason,
        };
        let inertia = mat3(vehicle.inertia.tensor());
        let inertia_inv = inertia
            .try_inverse()
            .ok_or_else(|| bad("the inertia tensor is singular".into()))?;
        let mass_base_kg = vehicle.mass.base_kg;
        let mass_kg = match mismatch.mass_ratio {
            Some(r) => r * mass_base_kg,
            None => vehicle.mass.current_kg,
        };
        if !(mass_kg.is_finite() && mass_kg > 0.0) {
            return Err(bad(format!("truth mass {mass_kg} kg is not positive")));
        }
        let x0 = vehicle.trim.state;
        let u0 = vehicle.trim.controls;
        let v0 = [x0[0], x0[1], x0[2]];
        let w0 = [x0[3], x0[4], x0[5]];
        let fg0 = gravity_body(x0[6], x0[7]);
        let wv = cross(&w0, &v0);
        let fa0_mps2 = [wv[0] - fg0[0], wv[1] - fg0[1], wv[2] - fg0[2]];
        let iw0 = inertia * SVector::<f64, 3>::from(w0);
        let ma0_nm = cross(&w0, &vec3(iw0));

        // K: Jacobian of [−ω×V ; −I⁻¹(ω×Iω)] with respect to [V ; ω] at the trim.
        let skew =
            |v: &[f64; 3]| Matrix3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0);
        let k_vv = -skew(&w0);
        let k_vw = skew(&v0);
        let k_ww = -(inertia_inv * (skew(&w0) * inertia - skew(&vec3(iw0))));

        let mut rng = rng::stream(mismatch.airframe_seed.unwrap_or(seed), Stream::Derivatives);
        let spread = mismatch.derivative_spread;
        let mut factors_sq = 0.0;
        let mut factors_n = 0usize;
        let mut factor = |value: f64, rng: &mut rand_chacha::ChaCha20Rng| -> f64 {
            // Always draw, so that the sequence does not depend on which entries are zero.
            let f = 1.0 + spread * (2.0 * rng.random::<f64>() - 1.0);
            if value != 0.0 {
                factors_sq += (f - 1.0) * (f - 1.0);
                factors_n += 1;
                value * f
            } else {
                0.0
            }
        };

        let a = &vehicle.a;
        let b = &vehicle.b;
        let mut a66 = [[0.0; 6]; 6];
        let mut a6h = [[0.0; 4]; 6];
        let mut b6 = [[0.0; 4]; 6];
        for i in 0..6 {
            for j in 0..6 {
                let k = if i < 3 && j < 3 {
                    k_vv[(i, j)]
                } else if i < 3 {
                    k_vw[(i, j - 3)]
                } else if j >= 3 {
                    k_ww[(i - 3, j - 3)]
                } else {
                    0.0
                };
                a66[i][j] = factor(a[i][j] - k, &mut rng);
                if j < 3 {
                    a66[i][j] *= mismatch.velocity_gain[j];
                }
            }
            for j in 0..4 {
                a6h[i][j] = factor(a[i][9 + j], &mut rng);
            }
            for j in 0..CONTROLS {
                b6[i][j] = factor(b[i][j], &mut rng);
            }
        }
        let mut ah6 = [[0.0; 6]; 4];
        let mut ahh = [[0.0; 4]; 4];
        let mut bh = [[0.0; 4]; 4];
        for i in 0..4 {
            for j in 0..6 {
                ah6[i][j] = a[9 + i][j];
            }
            for j in 0..4 {
                ahh[i][j] = factor(a[9 + i][9 + j], &mut rng);
            }
            for j in 0..CONTROLS {
                bh[i][j] = factor(b[9 + i][j], &mut rng);
            }
        }
        Ok(TruthModel {
            a66,
            a6h,
            b6,
            ah6,
            ahh,
            bh,
            x0,
            u0,
            fa0_mps2,
            ma0_nm,
            mass_base_kg,
            mass_kg,
            inertia,
            inertia_inv,
            mismatch: *mismatch,
            derivative_factors_rms: if factors_n > 0 {
                (factors_sq / factors_n as f64).sqrt()
            } else {
                0.0
            },
        })
    }

    /// The truth mass m_c, kg.
    pub fn mass_kg(&self) -> f64 {
        self.mass_kg
    }

    /// RMS of (factor − 1) over the perturbed derivatives (0 without perturbation).
    pub fn derivative_error_rms(&self) -> f64 {
        self.derivative_factors_rms
    }

    /// The mismatch it was built with.
    pub fn mismatch(&self) -> &Mismatch {
        &self.mismatch
    }

    /// The controls that act, given the state and the (delayed) command.
    pub fn acting_controls(&self, x: &[f64; N], command: &[f64; CONTROLS]) -> [f64; CONTROLS] {
        let mut out = *command;
        for (i, o) in out.iter_mut().enumerate() {
            if self.mismatch.actuator_lag_s[i] > 0.0 {
                *o = x[ACT + i];
            }
        }
        out
    }

    /// The truth model, Eqs. 7–24 with the mismatches: `x` the truth state, `command` the
    /// delayed control command, `w0_ned` and `turbulence_ned` the sustained wind and the
    /// turbulence at the CG.
    pub fn derivative(
        &self,
        x: &[f64; N],
        command: &[f64; CONTROLS],
        w0_ned: &[f64; 3],
        turbulence_ned: &[f64; 3],
    ) -> Derivative {
        let mut dx = [0.0; N];
        let v_b = [x[0], x[1], x[2]];
        let omega = [x[3], x[4], x[5]];
        let (phi, theta, psi) = (x[6], x[7], x[8]);
        let c = dcm(phi, theta, psi);

        let m = &self.mismatch;
        let gust_seen = if m.gust_lag_s > 0.0 {
            [x[GUST], x[GUST + 1], x[GUST + 2]]
        } else {
            *turbulence_ned
        };
        let w0_b = rotate(&c, w0_ned);
        let g_b = rotate(&c, &gust_seen);
        let acting = self.acting_controls(x, command);

        let mut x6 = [0.0; 6];
        let mut wind_felt = [0.0; 3];
        for i in 0..3 {
            wind_felt[i] = w0_b[i] + m.gust_gain[i] * g_b[i];
            x6[i] = v_b[i] - wind_felt[i] - self.x0[i];
            x6[3 + i] = omega[i] - self.x0[3 + i];
        }
        let mut xh = [0.0; 4];
        for (i, h) in xh.iter_mut().enumerate() {
            *h = x[9 + i] - self.x0[9 + i];
        }
        let mut du = [0.0; CONTROLS];
        for (i, d) in du.iter_mut().enumerate() {
            *d = acting[i] - self.u0[i];
        }

        let mut acc6 = [0.0; 6];
        for (i, acc) in acc6.iter_mut().enumerate() {
            *acc = dot(&self.a66[i], &x6) + dot(&self.a6h[i], &xh) + dot(&self.b6[i], &du);
        }
        let gust = m.gust_model.as_ref().map(|model| {
            let g: [f64; GUST_STATES] = std::array::from_fn(|k| x[GUST_MODEL + k]);
            (g, gust_rates(model, &g, &wind_felt))
        });
        if let (Some(model), Some((g, g_dot))) = (&m.gust_model, &gust) {
            for (i, acc) in acc6.iter_mut().enumerate() {
                *acc += self.a66[i][4] * g[2] + self.a66[i][5] * g[3] - dot(&model.m_g[i], g_dot);
            }
        }
        let ratio = self.mass_base_kg / self.mass_kg;
        let fa = [
            ratio * (self.fa0_mps2[0] + acc6[0]),
            ratio * (self.fa0_mps2[1] + acc6[1]),
            ratio * (self.fa0_mps2[2] + acc6[2]),
        ];
        let d_ma = self.inertia * SVector::<f64, 3>::new(acc6[3], acc6[4], acc6[5]);
        let ma = [
            self.ma0_nm[0] + d_ma[0],
            self.ma0_nm[1] + d_ma[1],
            self.ma0_nm[2] + d_ma[2],
        ];

        let fg = gravity_body(phi, theta);
        let wxv = cross(&omega, &v_b);
        for i in 0..3 {
            dx[i] = -wxv[i] + fg[i] + fa[i];
        }
        let iw = self.inertia * SVector::<f64, 3>::from(omega);
        let wxiw = cross(&omega, &vec3(iw));
        let omega_dot = vec3(
            self.inertia_inv
                * SVector::<f64, 3>::new(ma[0] - wxiw[0], ma[1] - wxiw[1], ma[2] - wxiw[2]),
        );
        dx[3..6].copy_from_slice(&omega_dot);

        // Eq. 12; cos Θ is kept away from zero (a hovering helicopter never gets there).
        let (sf, cf) = phi.sin_cos();
        let ct = {
            let ct = theta.cos();
            if ct.abs() < 1e-6 {
                1e-6f64.copysign(ct)
            } else {
                ct
            }
        };
        let tt = theta.sin() / ct;
        let (p, q, r) = (omega[0], omega[1], omega[2]);
        dx[6] = p + (q * sf + r * cf) * tt;
        dx[7] = q * cf - r * sf;
        dx[8] = (q * sf + r * cf) / ct;

        for (i, d) in dx[9..13].iter_mut().enumerate() {
            *d = dot(&self.ah6[i], &x6) + dot(&self.ahh[i], &xh) + dot(&self.bh[i], &du);
            if let Some((g, _)) = &gust {
                *d += self.ah6[i][4] * g[2] + self.ah6[i][5] * g[3];
            }
        }
        if let Some((_, g_dot)) = &gust {
            dx[GUST_MODEL..GUST_MODEL + GUST_STATES].copy_from_slice(g_dot);
        }

        let v_ned = rotate_back(&c, &v_b);
        dx[POS..POS + 3].copy_from_slice(&v_ned);
        for i in 0..CONTROLS {
            let tau = m.actuator_lag_s[i];
            if tau > 0.0 {
                dx[ACT + i] = (command[i] - x[ACT + i]) / tau;
            }
        }
        if m.gust_lag_s > 0.0 {
            for i in 0..3 {
                dx[GUST + i] = (turbulence_ned[i] - x[GUST + i]) / m.gust_lag_s;
            }
        }
        Derivative {
            dx,
            aero_force_mps2: fa,
            aero_moment_nm: ma,
            omega_dot_radps2: omega_dot,
        }
    }

    /// One classical Runge–Kutta step of `dt_s` from `t_s`, the command held; `wind(t, pos)`
    /// gives `(W0, δW)` at a time and NED position.
    pub fn rk4_step<F>(
        &self,
        x: &mut [f64; N],
        t_s: f64,
        dt_s: f64,
        command: &[f64; CONTROLS],
        wind: &F,
    ) where
        F: Fn(f64, &[f64; 3]) -> ([f64; 3], [f64; 3]),
    {
        let eval = |x: &[f64; N], t: f64| -> [f64; N] {
            let pos = [x[POS], x[POS + 1], x[POS + 2]];
            let (w0, dw) = wind(t, &pos);
            self.derivative(x, command, &w0, &dw).dx
        };
        let add = |x: &[f64; N], k: &[f64; N], h: f64| -> [f64; N] {
            let mut out = *x;
            for (o, k) in out.iter_mut().zip(k) {
                *o += h * k;
            }
            out
        };
        let k1 = eval(x, t_s);
        let k2 = eval(&add(x, &k1, 0.5 * dt_s), t_s + 0.5 * dt_s);
        let k3 = eval(&add(x, &k2, 0.5 * dt_s), t_s + 0.5 * dt_s);
        let k4 = eval(&add(x, &k3, dt_s), t_s + dt_s);
        for i in 0..N {
            x[i] += dt_s / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        // Without a lag the "lag state" is the input itself, so that the state always says what acts.
        for i in 0..CONTROLS {
            if self.mismatch.actuator_lag_s[i] <= 0.0 {
                x[ACT + i] = command[i];
            }
        }
        if self.mismatch.gust_lag_s <= 0.0 {
            let pos = [x[POS], x[POS + 1], x[POS + 2]];
            let (_, dw) = wind(t_s + dt_s, &pos);
            x[GUST..GUST + 3].copy_from_slice(&dw);
        }
    }

    /// Hover trim of the truth vehicle at heading `psi_rad` in the steady wind `w0_ned` (ground
    /// velocity and rates zero): the attitude, flap and bar angles and controls at which the
    /// model is in equilibrium, by Newton's method. `None` when it does not converge.
    pub fn hover_trim(
        &self,
        psi_rad: f64,
        w0_ned: &[f64; 3],
    ) -> Option<([f64; STATES], [f64; CONTROLS])> {
        let build = |z: &SVector<f64, 10>| -> ([f64; N], [f64; CONTROLS]) {
            let mut x = [0.0; N];
            x[6] = z[0];
            x[7] = z[1];
            x[8] = psi_rad;
            for i in 0..4 {
                x[9 + i] = z[2 + i];
            }
            let u = [z[6], z[7], z[8], z[9]];
            x[ACT..ACT + CONTROLS].copy_from_slice(&u);
            let wind_body = rotate(&dcm(z[0], z[1], psi_rad), w0_ned);
            x[GUST_MODEL..GUST_MODEL + GUST_STATES]
                .copy_from_slice(&gust_states_at_rest(&wind_body));
            (x, u)
        };
        let residual = |z: &SVector<f64, 10>| -> SVector<f64, 10> {
            let (x, u) = build(z);
            let d = self.derivative(&x, &u, w0_ned, &[0.0; 3]);
            let mut r = SVector::<f64, 10>::zeros();
            for i in 0..6 {
                r[i] = d.dx[i];
            }
            for i in 0..4 {
                r[6 + i] = d.dx[9 + i];
            }
            r
        };
        let mut z = SVector::<f64, 10>::zeros();
        z[0] = self.x0[6];
        z[1] = self.x0[7];
        for i in 0..4 {
            z[2 + i] = self.x0[9 + i];
            z[6 + i] = self.u0[i];
        }
        for _ in 0..50 {
            let r = residual(&z);
            if r.norm() < 1e-11 {
                let (x, u) = build(&z);
                let mut state = [0.0; STATES];
                state.copy_from_slice(&x[..STATES]);
                return Some((state, u));
            }
            let mut jac = SMatrix::<f64, 10, 10>::zeros();
            for j in 0..10 {
                let h = 1e-7 * z[j].abs().max(1.0);
                let mut zp = z;
                zp[j] += h;
                let mut zm = z;
                zm[j] -= h;
                let col = (residual(&zp) - residual(&zm)) / (2.0 * h);
                jac.set_column(j, &col);
            }
            let step = jac.lu().solve(&r)?;
            z -= step;
            if !z.iter().all(|v| v.is_finite()) {
                return None;
            }
        }
        None
    }
}

/// `ẋ_g` of the gust model (Eqs. 46–47, M's lower block of Eq. 49 solved) for the body wind
/// the aerodynamics feel.
fn gust_rates(model: &Gust, g: &[f64; GUST_STATES], wind_body: &[f64; 3]) -> [f64; GUST_STATES] {
    let tau = &model.tau_s;
    let ug_dot = (-g[0] - wind_body[0]) / tau[0];
    let vg_dot = (-g[1] - wind_body[1]) / tau[1];
    [
        ug_dot,
        vg_dot,
        (-g[2] - model.k_qg_ug * ug_dot) / tau[2],
        (-g[3] - model.k_rg_vg * vg_dot) / tau[3],
    ]
}

/// The gust-model states at rest in the body wind `wind_body` (`[−U_w −V_w 0 0]`).
pub fn gust_states_at_rest(wind_body: &[f64; 3]) -> [f64; GUST_STATES] {
    [-wind_body[0], -wind_body[1], 0.0, 0.0]
}

/// Specific force at an IMU at `offset_m` from the CG: `a = F̄a + ω̇ × r + ω × (ω × r)`.
pub fn imu_specific_force(x: &[f64; N], d: &Derivative, offset_m: &[f64; 3]) -> [f64; 3] {
    let omega = [x[3], x[4], x[5]];
    let t = cross(&d.omega_dot_radps2, offset_m);
    let c = cross(&omega, &cross(&omega, offset_m));
    [
        d.aero_force_mps2[0] + t[0] + c[0],
        d.aero_force_mps2[1] + t[1] + c[1],
        d.aero_force_mps2[2] + t[2] + c[2],
    ]
}
