//! The quasi-nonlinear helicopter model the wind filter runs on: the identified linear model
//! (Eq. 13) turned into aerodynamic force and moment (Eqs. 15–18, 22, 24), fed to the nonlinear
//! rigid-body equations (Eqs. 7–12), with the linear flapping dynamics (Eq. 19) and a constant
//! wind (Eqs. 38–40); its RK4 discretisation (Eq. 45) and the observation function (Eqs. 41–44).
//!
//! # State, controls, measurement
//! - Augmented state (n = [`N`] = 16), SI: `Xa = [U V W P Q R Φ Θ Ψ β1c β1s κ1c κ1s W_N W_E W_D]`
//!   (m/s body FRD, rad/s body FRD, rad, rad, rad, m/s NED).
//! - Controls (4): `[δped δlat δlon δcol]`, total values in the units of the vehicle's `B`,
//!   already delayed by the caller (Eq. 45).
//! - Measurement (13, the paper's order, Eq. 41): `Z = [P Q R a_x a_y a_z Θ Φ Ψ V_i V_N V_E V_D]`.
//!
//! # Conventions
//! - Frames: NED navigation frame, FRD body frame, Euler angles 3-2-1; `C = C_I^B` (Eq. 7)
//!   takes NED components to body components, `Cᵀ` the other way. Pitch up (nose up) is
//!   Θ > 0, roll right is Φ > 0, yaw clockwise seen from above is Ψ > 0 (0 = north).
//! - Wind `W = [W_N W_E W_D]` is the velocity of the air mass over the ground (where the air
//!   moves *to*, Eq. 4). `V_wind = C W` and the air-relative velocity is `V_rel = V_B − V_wind`
//!   (Eq. 24); a helicopter hovering in a wind from the north (W_N < 0) sees V_rel,x > 0.
//! - Specific forces are per unit of *current* mass, m/s²; gravity `F̄g` (Eq. 9) points down
//!   (`+g` along body z when level); the aerodynamic specific force `F̄a` is what an
//!   accelerometer at the CG reads (level hover: `[0, 0, −g]`).
//! - g = [`G_MPS2`] (standard gravity, the value the default vehicle's gravity entries use).
//!
//! # Force and moment reconstruction (method.md §1 step 5)
//! `x6 = [V_rel − V0 ; ω − ω0]`, `xH = [β1c β1s κ1c κ1s] − xH0`, `u = U_d − U0` (Eq. 22), then
//! `[ΔFa ; ΔMa] = diag(m·I₃, I)·(A66ᵃ x6 + A6H xH + B6 u)` (Eq. 15). The identified A contains,
//! besides aerodynamics, the linearised inertial terms of the rigid-body equations; since the
//! model adds those back in their nonlinear form, `A66ᵃ = A66 − K` with
//! `K = ∂[−ω×V ; −I⁻¹(ω×(Iω))]/∂x6` at the trim (computed here from the trim; K = 0 at a
//! hover trim). Gravity lives in A's Φ, Θ columns, which the model never uses: it comes from
//! Eq. 9. The trim force and moment of the base vehicle are `F̄a0 = ω0×V0 − F̄g(Φ0, Θ0)` and
//! `Ma0 = ω0×(Iω0)`, which make the trim an equilibrium of the nonlinear equations.
//! - [`MassForm::Physical`] (default): `F̄a = (m·F̄a0 + ΔFa)/m_c`, `Ma = Ma0 + ΔMa`. A heavier
//!   helicopter needs more collective to hover; the measured controls carry that, and the
//!   linear model turns it into the extra force.
//! - [`MassForm::Paper`] (Eq. 18 as printed): `F̄a = ΔFa/m_c − F̄g0`, `Ma = Ma0 + ΔMa`, with the
//!   vehicle's `[trim_current]` as X0, U0 when it has one (the paper's advice for a large mass
//!   change). With the base trim and m_c ≠ m this sees a spurious `(1 − m/m_c)·g` along the
//!   trim gravity direction at the base trim controls.
//!
//! The inertia tensor is the base one for both forms (the file has no current inertia).
//! No air-density correction is applied to the derivatives.
//!
//! # Rigid body (Eqs. 8–12), flapping (Eq. 19), wind (Eq. 40)
//! `V̇_B = −ω×V_B + F̄g(Φ, Θ) + F̄a`, `ω̇ = I⁻¹(Ma − ω×(Iω))`, Euler rates by Eq. 12,
//! `ẋH = A_H6 x6 + A_HH xH + B_H u`, `Ẇ = 0`. The rigid-body terms use the inertial velocity
//! V_B, the aerodynamics the air-relative one. At |Θ| → 90° Eq. 12 is singular; `cos Θ` is
//! kept at least [`MIN_COS_THETA`] in magnitude so a wild sigma point cannot produce an
//! infinity.
//!
//! # Observation (Eqs. 41–44)
//! Accelerometer: the specific force at the IMU location `r_a`,
//! `a = F̄a + ω̇×r_a + ω×(ω×r_a)` with `ω̇` from the rigid-body equations. The paper's Eq. 43 is
//! this without the centripetal term; the full form is what the sensor measures. Pitot:
//! `V_i = U − U_w`, the x component of V_rel (Eq. 44; signed here, the filter handles the
//! sensor's floor at 0). Inertial velocity `V_NED = Cᵀ V_B` (Eq. 6).
//!
//! # The dynamic gust model (method.md §7, Eqs. 46–53), with a `[gust]` table
//! Four more states `x_g = [u_g v_g q_g r_g]` ([`GustState`], after the paper's 16) follow
//! the body wind `V_wind = C W`: `u̇_g = (−u_g − U_w)/τ_ug`, `v̇_g = (−v_g − V_w)/τ_vg`,
//! `q̇_g = (−q_g − k_qg^ug u̇_g)/τ_qg`, `ṙ_g = (−r_g − k_rg^vg v̇_g)/τ_rg` (Eq. 49's lower block
//! solved), and the force, moment and flapping rows gain `A_q q_g + A_r r_g − M_g ẋ_g`
//! (Eq. 48's top rows). How the paper's dimensions are read: Eq. 49's `I₁₃` is right and Eq. 53
//! lost `w` (the state is the 13 of Eq. 13 plus the gust states, here after the wind); M_g of
//! Eq. 63 has 6 rows, read as the force and moment rows `u v w p q r`; `A_q`, `A_r` are the q
//! and r columns of A's aerodynamic rows (A66ᵃ, i.e. without the kinematic part, and A_H6),
//! not of the attitude rows, which are kinematics (Eq. 12) and see only the body rates. The
//! gust matrix stays `G = −A[:, u v w]` (the relative velocity of Eq. 24). In a sustained wind
//! the gust states settle at `[−U_w −V_w 0 0]` and change nothing; the Pitot (Eq. 44) does not
//! see them.
//!
//! Everything after construction is allocation-free, fixed-size and cannot fail.

use heliwind_shared::frames::EulerTrig;
use heliwind_shared::vehicle::{GUST_STATES, Gust, Trim, Vehicle};
use nalgebra::{Matrix3, SMatrix, SVector, Vector2, Vector3, Vector4};
use thiserror::Error;

/// Number of augmented states `[U V W P Q R Φ Θ Ψ β1c β1s κ1c κ1s W_N W_E W_D]`.
pub const N: usize = 16;
/// Number of states of the vehicle (without the wind).
pub const NX: usize = 13;
/// Number of controls `[δped δlat δlon δcol]`.
pub const NU: usize = 4;
/// Number of measurement rows `[P Q R a_x a_y a_z Θ Φ Ψ V_i V_N V_E V_D]`.
pub const NZ: usize = 13;
/// Standard gravity, m/s².
pub const G_MPS2: f64 = 9.80665;
/// Smallest |cos Θ| used in the Euler-rate equation (Eq. 12), which is singular at ±90°.
pub const MIN_COS_THETA: f64 = 1e-6;

/// Number of gust-model states `[u_g v_g q_g r_g]` (method.md §7), when the vehicle has them.
pub const NG: usize = GUST_STATES;
/// Number of states of the paper's filter with the gust model: the 16, then `u_g v_g q_g r_g`.
pub const N_GUST: usize = N + NG;

/// The augmented state vector.
pub type State = SVector<f64, N>;
/// The augmented state with the gust model, `[Xa u_g v_g q_g r_g]`.
pub type GustState = SVector<f64, N_GUST>;
/// The control vector.
pub type Control = SVector<f64, NU>;
/// The measurement vector.
pub type Observation = SVector<f64, NZ>;

/// Indices of the augmented state.
pub mod idx {
    /// Body velocity U (first of U V W), m/s.
    pub const U: usize = 0;
    /// Roll rate P (first of P Q R), rad/s.
    pub const P: usize = 3;
    /// Roll angle Φ, rad.
    pub const PHI: usize = 6;
    /// Pitch angle Θ, rad.
    pub const THETA: usize = 7;
    /// Yaw angle Ψ, rad.
    pub const PSI: usize = 8;
    /// First flapping state β1c (of β1c β1s κ1c κ1s), rad.
    pub const FLAP: usize = 9;
    /// North wind W_N (first of W_N W_E W_D), m/s.
    pub const WIND: usize = 13;
    /// First gust-model state u_g (of u_g v_g q_g r_g: m/s, m/s, rad/s, rad/s), when the
    /// vehicle has a `[gust]` table.
    pub const GUST: usize = 16;
}

/// Indices of the measurement vector.
pub mod zidx {
    /// Gyro P Q R (3 rows), rad/s.
    pub const RATES: usize = 0;
    /// Accelerometer a_x a_y a_z (3 rows), m/s².
    pub const ACCEL: usize = 3;
    /// Pitch Θ, rad.
    pub const THETA: usize = 6;
    /// Roll Φ, rad.
    pub const PHI: usize = 7;
    /// Yaw Ψ, rad.
    pub const PSI: usize = 8;
    /// Pitot airspeed V_i, m/s.
    pub const PITOT: usize = 9;
    /// Inertial velocity V_N V_E V_D (3 rows), m/s.
    pub const VEL: usize = 10;
}

/// How the total aerodynamic force is formed when the current mass differs from the base mass
/// (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MassForm {
    /// `F̄a = (m·F̄a0 + ΔFa)/m_c` with the base trim.
    #[default]
    Physical,
    /// Eq. 18 as printed, `F̄a = ΔFa/m_c − F̄g0`, with `[trim_current]` when the file has one.
    Paper,
}

/// Why a vehicle cannot be turned into a model.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    /// The inertia tensor (Eq. 11) has no usable inverse.
    #[error("the inertia tensor is not invertible (determinant {determinant})")]
    SingularInertia {
        /// Its determinant, kg³·m⁶.
        determinant: f64,
    },
    /// A mass is zero, negative or not finite.
    #[error("mass `{key}` must be positive and finite (got {value} kg)")]
    BadMass {
        /// Which mass.
        key: &'static str,
        /// Its value, kg.
        value: f64,
    },
    /// A number of the vehicle is not finite.
    #[error("vehicle `{key}` contains a non-finite number")]
    NonFinite {
        /// Which part of the vehicle.
        key: &'static str,
    },
}

/// The aerodynamic quantities of a state, for the estimator's output message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AeroOutputs {
    /// Specific aerodynamic force F̄a, body FRD, m/s².
    pub force_mps2: Vector3<f64>,
    /// Total aerodynamic moment Ma, body FRD, N·m.
    pub moment_nm: Vector3<f64>,
    /// Wind in body axes V_wind = C W, body FRD, m/s.
    pub wind_body_mps: Vector3<f64>,
    /// Air-relative velocity V_rel = V_B − V_wind, body FRD, m/s.
    pub air_velocity_body_mps: Vector3<f64>,
}

/// Everything one evaluation of the model produces.
#[derive(Debug, Clone, Copy)]
struct Eval {
    xdot: State,
    force: Vector3<f64>,
    moment: Vector3<f64>,
    omega_dot: Vector3<f64>,
    wind_body: Vector3<f64>,
    v_rel: Vector3<f64>,
    /// `C_I^B` of the state's attitude.
    dcm: Matrix3<f64>,
}

/// The gust model of the vehicle's `[gust]` table, in the form the model evaluates.
#[derive(Debug, Clone, PartialEq)]
struct GustTerms {
    /// 1/τ of `[u_g v_g q_g r_g]`, 1/s.
    inv_tau: Vector4<f64>,
    k_qg_ug: f64,
    k_rg_vg: f64,
    /// M_g, rows `[u v w p q r]`, columns `[u̇_g v̇_g q̇_g ṙ_g]`.
    m_g: SMatrix<f64, 6, 4>,
    /// A_q, A_r of the force and moment rows: the q and r columns of A66ᵃ.
    a6_qr: SMatrix<f64, 6, 2>,
    /// A_q, A_r of the flapping rows: the q and r columns of A_H6.
    ah_qr: SMatrix<f64, 4, 2>,
}

impl GustTerms {
    fn new(gust: &Gust, a66a: &SMatrix<f64, 6, 6>, ah6: &SMatrix<f64, 4, 6>) -> GustTerms {
        GustTerms {
            inv_tau: Vector4::from_fn(|i, _| 1.0 / gust.tau_s[i]),
            k_qg_ug: gust.k_qg_ug,
            k_rg_vg: gust.k_rg_vg,
            m_g: SMatrix::from_fn(|i, j| gust.m_g[i][j]),
            a6_qr: a66a.fixed_columns::<2>(4).into_owned(),
            ah_qr: ah6.fixed_columns::<2>(4).into_owned(),
        }
    }

    /// `ẋ_g` of Eqs. 46–47 with M's lower block (Eq. 49) solved: the gust states follow the
    /// body wind `V_wind`.
    fn rates(&self, g: &Vector4<f64>, wind_body: &Vector3<f64>) -> Vector4<f64> {
        let ug_dot = (-g[0] - wind_body.x) * self.inv_tau[0];
        let vg_dot = (-g[1] - wind_body.y) * self.inv_tau[1];
        let qg_dot = (-g[2] - self.k_qg_ug * ug_dot) * self.inv_tau[2];
        let rg_dot = (-g[3] - self.k_rg_vg * vg_dot) * self.inv_tau[3];
        Vector4::new(ug_dot, vg_dot, qg_dot, rg_dot)
    }
}

/// `B6·Δu` and `Bh·Δu` of one control vector.
struct ControlTerms {
    b6_du: SVector<f64, 6>,
    bh_du: SVector<f64, 4>,
}

/// The quasi-nonlinear process and observation model of one vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    form: MassForm,
    mass_base_kg: f64,
    mass_current_kg: f64,
    inertia: Matrix3<f64>,
    inertia_inv: Matrix3<f64>,
    imu_offset_m: Vector3<f64>,
    /// X0 used by the perturbations (Eq. 22).
    x0: SVector<f64, NX>,
    /// U0 used by the perturbations (Eq. 22).
    u0: Control,
    /// A66 with the kinematic part K removed.
    a66a: SMatrix<f64, 6, 6>,
    a6h: SMatrix<f64, 6, 4>,
    b6: SMatrix<f64, 6, 4>,
    ah6: SMatrix<f64, 4, 6>,
    ahh: SMatrix<f64, 4, 4>,
    bh: SMatrix<f64, 4, 4>,
    k: SMatrix<f64, 6, 6>,
    /// The gust model (method.md §7), when the vehicle has a `[gust]` table.
    gust: Option<GustTerms>,
    /// Constant part of F̄a: the trim force as the mass form writes it, m/s².
    force_trim: Vector3<f64>,
    /// Scale of the linear part of the force, m/m_c (Eq. 15 uses m, Eq. 18 divides by m_c).
    force_scale: f64,
    moment_trim: Vector3<f64>,
}

/// The direction cosine matrix `C_I^B` (Eq. 7): NED components to body FRD components.
pub fn dcm_inertial_to_body(phi: f64, theta: f64, psi: f64) -> Matrix3<f64> {
    dcm_of(&EulerTrig::of([phi, theta, psi]))
}

fn dcm_of(trig: &EulerTrig) -> Matrix3<f64> {
    let c = trig.dcm_ned_to_body();
    Matrix3::from_fn(|i, j| c[i][j])
}

/// Specific gravity in body axes (Eq. 9), m/s².
pub fn gravity_body(phi: f64, theta: f64) -> Vector3<f64> {
    gravity_of(&EulerTrig::of([phi, theta, 0.0]))
}

fn gravity_of(trig: &EulerTrig) -> Vector3<f64> {
    let [sf, st, _] = trig.sin;
    let [cf, ct, _] = trig.cos;
    Vector3::new(-G_MPS2 * st, G_MPS2 * sf * ct, G_MPS2 * cf * ct)
}

/// Euler-angle rates `[Φ̇ Θ̇ Ψ̇]` from body rates (Eq. 12), rad/s; `cos Θ` is kept at least
/// [`MIN_COS_THETA`] in magnitude.
pub fn euler_rates(phi: f64, theta: f64, omega: &Vector3<f64>) -> Vector3<f64> {
    euler_rates_of(&EulerTrig::of([phi, theta, 0.0]), omega)
}

fn euler_rates_of(trig: &EulerTrig, omega: &Vector3<f64>) -> Vector3<f64> {
    let [sf, st, _] = trig.sin;
    let [cf, ct, _] = trig.cos;
    let ct = if ct.abs() < MIN_COS_THETA {
        MIN_COS_THETA.copysign(ct)
    } else {
        ct
    };
    let (p, q, r) = (omega.x, omega.y, omega.z);
    let qr = q * sf + r * cf;
    Vector3::new(p + qr * st / ct, q * cf - r * sf, qr / ct)
}

pub use heliwind_shared::frames::wrap_pi;

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The Jacobian K of the rigid-body inertial terms `[−ω×V ; −I⁻¹(ω×(Iω))]` with respect to
/// `[V ; ω]` at `(v0, w0)`: the part of an identified A66 that is kinematics, not aerodynamics.
pub fn kinematic_jacobian(
    inertia: &Matrix3<f64>,
    inertia_inv: &Matrix3<f64>,
    v0: &Vector3<f64>,
    w0: &Vector3<f64>,
) -> SMatrix<f64, 6, 6> {
    let mut k = SMatrix::<f64, 6, 6>::zeros();
    // −ω×V = V×ω: ∂/∂V = −[ω]×, ∂/∂ω = [V]×.
    k.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(w0)));
    k.fixed_view_mut::<3, 3>(0, 3).copy_from(&skew(v0));
    // ∂(ω×(Iω))/∂ω = [ω]× I − [Iω]×.
    let d = skew(w0) * inertia - skew(&(inertia * w0));
    k.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(-(inertia_inv * d)));
    k
}

fn require_finite(key: &'static str, values: &[f64]) -> Result<(), ModelError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(ModelError::NonFinite { key })
    }
}

impl Model {
    /// Builds the model of `vehicle` with the given mass form; validates what the model needs.
    pub fn new(vehicle: &Vehicle, form: MassForm) -> Result<Model, ModelError> {
        let m = vehicle.mass.base_kg;
        let mc = vehicle.mass.current_kg;
        for (key, value) in [("mass.base_kg", m), ("mass.current_kg", mc)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(ModelError::BadMass { key, value });
            }
        }
        let inertia = Matrix3::from_row_slice(&vehicle.inertia.tensor().concat());
        require_finite("inertia", inertia.as_slice())?;
        let determinant = inertia.determinant();
        // Relative to the size of the entries, so a tiny but well-conditioned tensor passes.
        let scale = inertia.amax().powi(3);
        let inertia_inv = match inertia.try_inverse() {
            Some(inv) if determinant.abs() > 1e-12 * scale && inv.iter().all(|v| v.is_finite()) => {
                inv
            }
            _ => return Err(ModelError::SingularInertia { determinant }),
        };
        require_finite("imu.offset_m", &vehicle.imu_offset_m)?;
        require_finite("linear.a", &vehicle.a.concat())?;
        require_finite("linear.b", &vehicle.b.concat())?;
        let trim: &Trim = match (form, &vehicle.trim_current) {
            (MassForm::Paper, Some(current)) => current,
            _ => &vehicle.trim,
        };
        require_finite("trim.state", &trim.state)?;
        require_finite("trim.controls", &trim.controls)?;

        let a = SMatrix::<f64, NX, NX>::from_fn(|i, j| vehicle.a[i][j]);
        let b = SMatrix::<f64, NX, NU>::from_fn(|i, j| vehicle.b[i][j]);
        let x0 = SVector::<f64, NX>::from_column_slice(&trim.state);
        let u0 = Control::from_column_slice(&trim.controls);
        let v0 = Vector3::new(x0[0], x0[1], x0[2]);
        let w0 = Vector3::new(x0[3], x0[4], x0[5]);
        let k = kinematic_jacobian(&inertia, &inertia_inv, &v0, &w0);
        let a66a = a.fixed_view::<6, 6>(0, 0) - k;

        let fg0 = gravity_body(x0[idx::PHI], x0[idx::THETA]);
        let (force_trim, force_scale) = match form {
            MassForm::Physical => {
                let fa0 = w0.cross(&v0) - fg0;
                (fa0 * (m / mc), m / mc)
            }
            MassForm::Paper => (-fg0, m / mc),
        };
        let moment_trim = w0.cross(&(inertia * w0));
        let ah6 = a.fixed_view::<4, 6>(9, 0).into_owned();
        let gust = match &vehicle.gust {
            Some(g) => {
                require_finite("gust", &[&g.tau_s[..], &[g.k_qg_ug, g.k_rg_vg]].concat())?;
                require_finite("gust.m_g", &g.m_g.concat())?;
                Some(GustTerms::new(g, &a66a, &ah6))
            }
            None => None,
        };

        Ok(Model {
            form,
            mass_base_kg: m,
            mass_current_kg: mc,
            inertia,
            inertia_inv,
            imu_offset_m: Vector3::from_column_slice(&vehicle.imu_offset_m),
            x0,
            u0,
            a66a,
            a6h: a.fixed_view::<6, 4>(0, 9).into_owned(),
            b6: b.fixed_view::<6, 4>(0, 0).into_owned(),
            ah6,
            ahh: a.fixed_view::<4, 4>(9, 9).into_owned(),
            bh: b.fixed_view::<4, 4>(9, 0).into_owned(),
            k,
            gust,
            force_trim,
            force_scale,
            moment_trim,
        })
    }

    /// The mass form in use.
    pub fn mass_form(&self) -> MassForm {
        self.form
    }

    /// Base mass m, kg.
    pub fn mass_base_kg(&self) -> f64 {
        self.mass_base_kg
    }

    /// Current mass m_c, kg.
    pub fn mass_current_kg(&self) -> f64 {
        self.mass_current_kg
    }

    /// The inertia tensor (Eq. 11), kg·m².
    pub fn inertia(&self) -> &Matrix3<f64> {
        &self.inertia
    }

    /// The IMU position relative to the CG, body FRD, m.
    pub fn imu_offset_m(&self) -> &Vector3<f64> {
        &self.imu_offset_m
    }

    /// Number of gust-model states: [`NG`] when the vehicle has a `[gust]` table, else 0.
    pub fn gust_states(&self) -> usize {
        if self.gust.is_some() { NG } else { 0 }
    }

    /// The kinematic part K removed from A66 (computed from the trim).
    pub fn kinematic_part(&self) -> &SMatrix<f64, 6, 6> {
        &self.k
    }

    /// The trim state X0 the perturbations are taken from, augmented with zero wind.
    pub fn trim_state(&self) -> State {
        let mut x = State::zeros();
        x.fixed_rows_mut::<NX>(0).copy_from(&self.x0);
        x
    }

    /// The trim controls U0 the perturbations are taken from.
    pub fn trim_controls(&self) -> Control {
        self.u0
    }

    /// The controls' part of the linear model, `[B6·Δu ; Bh·Δu]`: constant over an RK4 step.
    fn control_terms(&self, u: &Control) -> ControlTerms {
        let du = u - self.u0;
        ControlTerms {
            b6_du: self.b6 * du,
            bh_du: self.bh * du,
        }
    }

    fn eval(&self, x: &State, u: &Control) -> Eval {
        self.eval_with(x, &self.control_terms(u))
    }

    fn eval_with(&self, x: &State, terms: &ControlTerms) -> Eval {
        self.eval_full(x, None, terms).0
    }

    /// The model with the gust states `gust` when the vehicle has the gust model (and `gust`
    /// is given), else the paper's; also returns `ẋ_g` (zero without the gust model).
    fn eval_full(
        &self,
        x: &State,
        gust: Option<&Vector4<f64>>,
        terms: &ControlTerms,
    ) -> (Eval, Vector4<f64>) {
        // One sine and cosine per angle for the DCM, gravity and the Euler-angle rates.
        let trig = EulerTrig::of([x[idx::PHI], x[idx::THETA], x[idx::PSI]]);
        let c = dcm_of(&trig);
        let v_b = Vector3::new(x[0], x[1], x[2]);
        let omega = Vector3::new(x[3], x[4], x[5]);
        let wind_ned = Vector3::new(x[idx::WIND], x[idx::WIND + 1], x[idx::WIND + 2]);
        let wind_body = c * wind_ned;
        let v_rel = v_b - wind_body;

        let mut x6 = SVector::<f64, 6>::zeros();
        for i in 0..3 {
            x6[i] = v_rel[i] - self.x0[i];
            x6[i + 3] = omega[i] - self.x0[i + 3];
        }
        let xh = x.fixed_rows::<4>(idx::FLAP) - self.x0.fixed_rows::<4>(idx::FLAP);

        // Accelerations of the linear model (aerodynamic part), per unit mass/inertia.
        let mut acc6 = self.a66a * x6 + self.a6h * xh + terms.b6_du;
        let mut xh_dot = self.ah6 * x6 + self.ahh * xh + terms.bh_du;
        let mut g_dot = Vector4::zeros();
        if let (Some(model), Some(g)) = (&self.gust, gust) {
            // Eqs. 48–50, top rows: `ẋ + M_g ẋ_g = A x + A_q q_g + A_r r_g + …`.
            g_dot = model.rates(g, &wind_body);
            let qr = Vector2::new(g[2], g[3]);
            acc6 += model.a6_qr * qr - model.m_g * g_dot;
            xh_dot += model.ah_qr * qr;
        }
        let force = self.force_trim + self.force_scale * Vector3::new(acc6[0], acc6[1], acc6[2]);
        let moment = self.moment_trim + self.inertia * Vector3::new(acc6[3], acc6[4], acc6[5]);

        let v_dot = -omega.cross(&v_b) + gravity_of(&trig) + force;
        let omega_dot = self.inertia_inv * (moment - omega.cross(&(self.inertia * omega)));
        let att_dot = euler_rates_of(&trig, &omega);

        let mut xdot = State::zeros();
        xdot.fixed_rows_mut::<3>(0).copy_from(&v_dot);
        xdot.fixed_rows_mut::<3>(3).copy_from(&omega_dot);
        xdot.fixed_rows_mut::<3>(idx::PHI).copy_from(&att_dot);
        xdot.fixed_rows_mut::<4>(idx::FLAP).copy_from(&xh_dot);
        let eval = Eval {
            xdot,
            force,
            moment,
            omega_dot,
            wind_body,
            v_rel,
            dcm: c,
        };
        (eval, g_dot)
    }

    /// The continuous process function `Ẋa = F(Xa, U_d)` (Eqs. 39–40).
    pub fn derivative(&self, x: &State, u: &Control) -> State {
        self.eval(x, u).xdot
    }

    /// One classical Runge–Kutta 4 step of `dt_s` seconds with the controls held (the discrete
    /// process Φ of Eq. 45); Ψ of the result is wrapped to (−π, π].
    pub fn step(&self, x: &State, u: &Control, dt_s: f64) -> State {
        let terms = self.control_terms(u);
        let mut next = rk4(x, dt_s, |x| self.eval_with(x, &terms).xdot);
        next[idx::PSI] = wrap_pi(next[idx::PSI]);
        next
    }

    /// The continuous process function with the gust model, `[Ẋa ; ẋ_g]` (Eqs. 46–50); a
    /// model without a `[gust]` table gives the paper's `Ẋa` and `ẋ_g = 0`.
    pub fn derivative_gust(&self, x: &GustState, u: &Control) -> GustState {
        self.gust_derivative_with(x, &self.control_terms(u))
    }

    fn gust_derivative_with(&self, x: &GustState, terms: &ControlTerms) -> GustState {
        let (head, g) = split_gust(x);
        let (e, g_dot) = self.eval_full(&head, Some(&g), terms);
        let mut out = GustState::zeros();
        out.fixed_rows_mut::<N>(0).copy_from(&e.xdot);
        out.fixed_rows_mut::<NG>(N).copy_from(&g_dot);
        out
    }

    /// [`Model::step`] with the gust model: one RK4 step of `[Xa u_g v_g q_g r_g]`.
    pub fn step_gust(&self, x: &GustState, u: &Control, dt_s: f64) -> GustState {
        let terms = self.control_terms(u);
        let mut next = rk4(x, dt_s, |x| self.gust_derivative_with(x, &terms));
        next[idx::PSI] = wrap_pi(next[idx::PSI]);
        next
    }

    /// The observation function `Z = H(Xa, U_d)` (Eqs. 41–44), order
    /// `[P Q R a_x a_y a_z Θ Φ Ψ V_i V_N V_E V_D]`.
    pub fn observe(&self, x: &State, u: &Control) -> Observation {
        self.observation_of(x, &self.eval(x, u))
    }

    /// [`Model::observe`] with the gust model: the accelerometer sees the gust states' force.
    pub fn observe_gust(&self, x: &GustState, u: &Control) -> Observation {
        let (head, g) = split_gust(x);
        let (e, _) = self.eval_full(&head, Some(&g), &self.control_terms(u));
        self.observation_of(&head, &e)
    }

    fn observation_of(&self, x: &State, e: &Eval) -> Observation {
        let omega = Vector3::new(x[3], x[4], x[5]);
        let r = &self.imu_offset_m;
        let accel = e.force + e.omega_dot.cross(r) + omega.cross(&omega.cross(r));
        let v_ned = e.dcm.transpose() * Vector3::new(x[0], x[1], x[2]);
        let mut z = Observation::zeros();
        z.fixed_rows_mut::<3>(zidx::RATES).copy_from(&omega);
        z.fixed_rows_mut::<3>(zidx::ACCEL).copy_from(&accel);
        z[zidx::THETA] = x[idx::THETA];
        z[zidx::PHI] = x[idx::PHI];
        z[zidx::PSI] = x[idx::PSI];
        z[zidx::PITOT] = e.v_rel.x;
        z.fixed_rows_mut::<3>(zidx::VEL).copy_from(&v_ned);
        z
    }

    /// The aerodynamic force and moment, body wind and air-relative velocity of a state.
    pub fn outputs(&self, x: &State, u: &Control) -> AeroOutputs {
        outputs_of(&self.eval(x, u))
    }

    /// [`Model::outputs`] with the gust model.
    pub fn outputs_gust(&self, x: &GustState, u: &Control) -> AeroOutputs {
        let (head, g) = split_gust(x);
        outputs_of(&self.eval_full(&head, Some(&g), &self.control_terms(u)).0)
    }
}

fn outputs_of(e: &Eval) -> AeroOutputs {
    AeroOutputs {
        force_mps2: e.force,
        moment_nm: e.moment,
        wind_body_mps: e.wind_body,
        air_velocity_body_mps: e.v_rel,
    }
}

/// The paper's 16 states and the gust states of a gust-model state.
fn split_gust(x: &GustState) -> (State, Vector4<f64>) {
    (
        x.fixed_rows::<N>(0).into_owned(),
        x.fixed_rows::<NG>(N).into_owned(),
    )
}

/// One classical Runge–Kutta 4 step of `dt_s` of `ẋ = f(x)`.
fn rk4<const K: usize>(
    x: &SVector<f64, K>,
    dt_s: f64,
    f: impl Fn(&SVector<f64, K>) -> SVector<f64, K>,
) -> SVector<f64, K> {
    let k1 = f(x);
    let k2 = f(&(x + k1 * (0.5 * dt_s)));
    let k3 = f(&(x + k2 * (0.5 * dt_s)));
    let k4 = f(&(x + k3 * dt_s));
    x + (k1 + (k2 + k3) * 2.0 + k4) * (dt_s / 6.0)
}
