//! The vehicle-model file of the contract: the identified linear model (the paper's Eq. 13) with
//! its trim point, masses, inertia tensor (Eq. 11), IMU offset and control delays.
//!
//! The estimator builds its quasi-nonlinear process model from this file and the simulator its
//! truth vehicle. Loading is strict: a missing key, a wrong row or column count, a non-finite
//! number, a non-positive mass or inertia, an inertia tensor that is not positive definite, a
//! negative delay, any value outside the physical limits of [`limits`] (a file over 1 MiB, a
//! name over 256 characters, a delay over 1 s, an IMU over 5 m from the CG, …) and any unknown
//! key are rejected with the file, the key and the limit.
//!
//! The model never uses the entries of A's Φ, Θ, Ψ columns beyond gravity (gravity comes from the
//! nonlinear Eq. 9, the attitude kinematics from Eq. 12): [`Vehicle::warnings`] lists any such
//! entry that is nonzero, since it is dropped.

use std::path::Path;

use serde::Deserialize;

use crate::config::{self, ConfigError};

pub mod mavlink;

use mavlink::{MavlinkMap, RawMavlink};

/// Number of states of the linear model, `[U V W P Q R Φ Θ Ψ β1c β1s κ1c κ1s]`.
pub const STATES: usize = 13;
/// Number of controls, `[δped δlat δlon δcol]`.
pub const CONTROLS: usize = 4;

/// State names in contract order, for messages and plots.
pub const STATE_NAMES: [&str; STATES] = [
    "U", "V", "W", "P", "Q", "R", "Phi", "Theta", "Psi", "beta1c", "beta1s", "kappa1c", "kappa1s",
];
/// Control names in contract order.
pub const CONTROL_NAMES: [&str; CONTROLS] = ["ped", "lat", "lon", "col"];

/// The default vehicle: the Yamaha R-50 hover model shipped with heliwind.
pub const DEFAULT_VEHICLE_TOML: &str = include_str!("../../vehicles/r50-hover.toml");
/// The name under which errors refer to the built-in default vehicle.
pub const DEFAULT_VEHICLE_ORIGIN: &str = "vehicles/r50-hover.toml (built in)";

/// Physical plausibility limits of a vehicle file. They are wide (every helicopter from a 1 kg
/// model to a heavy-lift machine fits) and exist so that a typo or a unit error (ms for s, mm
/// for m) is refused with the key and the limit instead of reaching the filter or the simulator.
pub mod limits {
    /// Largest mass, kg (above the heaviest helicopters flying, about 56 t).
    pub const MASS_KG: f64 = 60_000.0;
    /// The flight's mass may differ from the model's by this factor either way: further off, the
    /// identified linear model does not describe the vehicle.
    pub const MASS_RATIO: f64 = 2.0;
    /// Largest moment of inertia, kg·m².
    pub const INERTIA_KGM2: f64 = 1.0e6;
    /// Longest control delay, s: a pure delay of a second is no flight control system.
    pub const DELAY_S: f64 = 1.0;
    /// Farthest IMU from the CG, m.
    pub const IMU_OFFSET_M: f64 = 5.0;
    /// Largest magnitude of an entry of A (1/s, or m/s² per rad) or of B (per control unit): a
    /// rate this high is a mode far faster than any IMU samples; the R-50's largest is 166.
    pub const DERIVATIVE: f64 = 1.0e4;
    /// Densest air, kg/m³ (sea level at −60 °C is 1.66).
    pub const DENSITY_KGPM3: f64 = 3.0;
    /// Fastest main rotor, rpm.
    pub const MAIN_RPM: f64 = 10_000.0;
    /// Most main-rotor blades.
    pub const BLADES: u32 = 12;
    /// Largest tail-to-main rotor speed ratio.
    pub const TAIL_GEAR_RATIO: f64 = 20.0;
    /// Longest `name`, characters.
    pub const NAME_CHARS: usize = 256;
    /// Largest trim speed component, m/s.
    pub const TRIM_SPEED_MPS: f64 = 150.0;
    /// Largest trim body rate, rad/s.
    pub const TRIM_RATE_RADPS: f64 = 10.0;
    /// Longest gust-model time constant (`[gust] tau_s`), s.
    pub const GUST_TAU_S: f64 = 10.0;
}

/// Base and current mass (the paper's m and m_c, Eq. 18).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mass {
    /// Mass for which the linear model was identified, kg.
    pub base_kg: f64,
    /// Actual mass in this flight, kg.
    pub current_kg: f64,
}

/// Inertia tensor of the base configuration (Eq. 11), kg·m².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    /// Roll moment of inertia, kg·m².
    pub ix: f64,
    /// Pitch moment of inertia, kg·m².
    pub iy: f64,
    /// Yaw moment of inertia, kg·m².
    pub iz: f64,
    /// Product of inertia, kg·m² (enters Eq. 11 as −Ixz).
    pub ixz: f64,
}

impl Inertia {
    /// The tensor of Eq. 11, row-major.
    pub fn tensor(&self) -> [[f64; 3]; 3] {
        [
            [self.ix, 0.0, -self.ixz],
            [0.0, self.iy, 0.0],
            [-self.ixz, 0.0, self.iz],
        ]
    }
}

/// A trim point: the state and controls at which the linear model holds (Eq. 22).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trim {
    /// X0 in state order, SI.
    pub state: [f64; STATES],
    /// U0 in control order, units of B.
    pub controls: [f64; CONTROLS],
}

/// Where the vibration is: rotor speed and blade count.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Rotor {
    /// Main-rotor speed, rpm.
    pub main_rpm: f64,
    /// Number of main-rotor blades.
    pub blades: u32,
    /// Tail-rotor speed / main-rotor speed.
    pub tail_gear_ratio: f64,
}

impl Rotor {
    /// Main-rotor 1/rev frequency, Hz.
    pub fn main_hz(&self) -> f64 {
        self.main_rpm / 60.0
    }
    /// Tail-rotor 1/rev frequency, Hz.
    pub fn tail_hz(&self) -> f64 {
        self.main_hz() * self.tail_gear_ratio
    }
}

/// Number of gust-model states `[u_g v_g q_g r_g]` (the paper's Eqs. 46–47).
pub const GUST_STATES: usize = 4;
/// Rows of the gust coupling M_g: the force and moment rows `[u v w p q r]` of the model.
pub const GUST_COUPLING_ROWS: usize = 6;

/// The paper's dynamic gust model (method.md §7, Eqs. 46–53), the `[gust]` table: the gust
/// states `[u_g v_g q_g r_g]` follow the body wind `V_wind = [U_w V_w W_w]` through
///
/// ```text
/// τ_ug u̇_g = −u_g − U_w                      τ_vg v̇_g = −v_g − V_w          (Eq. 46)
/// τ_qg q̇_g = −q_g − k_qg^ug u̇_g              τ_rg ṙ_g = −r_g − k_rg^vg v̇_g   (Eqs. 47, 49)
/// ```
///
/// and reach the helicopter's force and moment rows as
/// `ẋ_{u..r} = (the model as without the table) + A_q q_g + A_r r_g − M_g ẋ_g` (Eqs. 48–50).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Gust {
    /// τ_ug τ_vg τ_qg τ_rg, s.
    pub tau_s: [f64; GUST_STATES],
    /// k_qg^ug: how u̇_g drives q_g, rad·s/m.
    pub k_qg_ug: f64,
    /// k_rg^vg: how v̇_g drives r_g, rad·s/m.
    pub k_rg_vg: f64,
    /// M_g (Eq. 63): rows `[u v w p q r]`, columns `[u̇_g v̇_g q̇_g ṙ_g]`, SI.
    pub m_g: [[f64; GUST_STATES]; GUST_COUPLING_ROWS],
}

impl Gust {
    /// The values the paper identified for its BE-50E helicopter (Table 3 and Eq. 63); not the
    /// R-50's, but a setting with a truth for the simulator and the identification.
    pub const PAPER_TABLE_3: Gust = Gust {
        tau_s: [0.189, 0.306, 0.190, 0.175],
        k_qg_ug: 0.029,
        k_rg_vg: -0.313,
        m_g: [
            [0.004, 0.055, 0.0, -0.007],
            [0.0, 0.122, 0.0, -0.47],
            [0.067, 0.0, 0.623, 0.0],
            [0.0, 0.0, 0.0, 0.0],
            [0.023, 0.0, 0.456, -0.325],
            [0.0, 0.0, 0.0, 0.0],
        ],
    };

    /// The `[gust]` table of a vehicle file holding these values (every number in the shortest
    /// form that reads back exactly).
    pub fn to_toml(&self) -> String {
        let list = |values: &[f64]| {
            let items: Vec<String> = values.iter().map(|v| format!("{v:?}")).collect();
            format!("[{}]", items.join(", "))
        };
        let rows: Vec<String> = self
            .m_g
            .iter()
            .zip(["u", "v", "w", "p", "q", "r"])
            .map(|(row, name)| format!("    {},   # {name}\n", list(row)))
            .collect();
        format!(
            "[gust]                       # the dynamic gust model (method.md §7, Eqs. 46–53)\n\
             tau_s = {}   # τ_ug τ_vg τ_qg τ_rg, s\n\
             k_qg_ug = {:?}\n\
             k_rg_vg = {:?}\n\
             m_g = [                      # rows u v w p q r, columns u̇_g v̇_g q̇_g ṙ_g\n{}]\n",
            list(&self.tau_s),
            self.k_qg_ug,
            self.k_rg_vg,
            rows.concat()
        )
    }
}

/// A validated vehicle-model file.
#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    /// Free text.
    pub name: String,
    /// Where the derivatives come from.
    pub source: String,
    /// Base and current mass.
    pub mass: Mass,
    /// Inertia tensor of the base configuration.
    pub inertia: Inertia,
    /// IMU position relative to the CG, body FRD (x_a y_a z_a), m.
    pub imu_offset_m: [f64; 3],
    /// Air density for which the model was identified, kg/m³.
    pub air_density_kgpm3: f64,
    /// The trim the linear model was identified at.
    pub trim: Trim,
    /// The trim of the current mass, if identified (used by the paper's form of Eq. 18).
    pub trim_current: Option<Trim>,
    /// Rotor data, if given.
    pub rotor: Option<Rotor>,
    /// How the autopilot reports the inputs over MAVLink, if given ([`mavlink`]).
    pub mavlink: Option<MavlinkMap>,
    /// The dynamic gust model, if given (method.md §7).
    pub gust: Option<Gust>,
    /// A (13×13), row-major, SI.
    pub a: [[f64; STATES]; STATES],
    /// B (13×4), row-major, SI per control unit.
    pub b: [[f64; CONTROLS]; STATES],
    /// Delay τ per control channel, s.
    pub delay_s: [f64; CONTROLS],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVehicle {
    name: String,
    source: String,
    mass: RawMass,
    inertia: RawInertia,
    imu: RawImu,
    air: RawAir,
    trim: RawTrim,
    trim_current: Option<RawTrim>,
    rotor: Option<RawRotor>,
    mavlink: Option<RawMavlink>,
    gust: Option<RawGust>,
    linear: RawLinear,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMass {
    base_kg: f64,
    current_kg: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInertia {
    ix: f64,
    iy: f64,
    iz: f64,
    ixz: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawImu {
    offset_m: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAir {
    density_kgpm3: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTrim {
    state: Vec<f64>,
    controls: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRotor {
    main_rpm: f64,
    blades: u32,
    tail_gear_ratio: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGust {
    tau_s: Vec<f64>,
    k_qg_ug: f64,
    k_rg_vg: f64,
    m_g: Vec<Vec<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLinear {
    a: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    delay_s: Vec<f64>,
}

impl Vehicle {
    /// Loads and validates a vehicle file.
    pub fn load(path: &Path) -> Result<Vehicle, ConfigError> {
        let raw: RawVehicle = config::load_toml(path)?;
        Vehicle::validate(raw, &path.display().to_string())
    }

    /// Parses and validates vehicle TOML; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Vehicle, ConfigError> {
        let raw: RawVehicle = config::parse_toml(text, origin)?;
        Vehicle::validate(raw, origin)
    }

    /// The built-in default vehicle (Yamaha R-50 hover model, `vehicles/r50-hover.toml`).
    pub fn default_r50() -> Result<Vehicle, ConfigError> {
        Vehicle::from_toml_str(DEFAULT_VEHICLE_TOML, DEFAULT_VEHICLE_ORIGIN)
    }

    /// The `[linear]` table of a vehicle file holding this vehicle's A, B and delays (every
    /// number in the shortest form that reads back exactly), after the comment lines `note`.
    pub fn linear_to_toml(&self, note: &[String]) -> String {
        fn row(values: &[f64]) -> String {
            let items: Vec<String> = values.iter().map(|v| format!("{v:?}")).collect();
            format!("  [{}],\n", items.join(", "))
        }
        let mut t = String::from(
            "[linear]\n\
             # rows: U_dot V_dot W_dot P_dot Q_dot R_dot Phi_dot Theta_dot Psi_dot b1c_dot b1s_dot k1c_dot k1s_dot\n\
             # cols: U V W P Q R Phi Theta Psi b1c b1s k1c k1s\n",
        );
        for line in note {
            t.push_str(&format!("# {line}\n"));
        }
        t.push_str("a = [\n");
        self.a.iter().for_each(|r| t.push_str(&row(r)));
        t.push_str("]\n# cols: ped lat lon col\nb = [\n");
        self.b.iter().for_each(|r| t.push_str(&row(r)));
        t.push_str("]\n");
        let delays: Vec<String> = self.delay_s.iter().map(|v| format!("{v:?}")).collect();
        t.push_str(&format!("delay_s = [{}]\n", delays.join(", ")));
        t
    }

    /// The vehicle file at `path`, or the built-in default when `path` is `None`.
    pub fn load_or_default(path: Option<&Path>) -> Result<Vehicle, ConfigError> {
        match path {
            Some(path) => Vehicle::load(path),
            None => Vehicle::default_r50(),
        }
    }

    fn validate(raw: RawVehicle, file: &str) -> Result<Vehicle, ConfigError> {
        let name_chars = raw.name.chars().count();
        if name_chars > limits::NAME_CHARS {
            return Err(ConfigError::invalid(
                file,
                "name",
                format!(
                    "is {name_chars} characters long; the limit is {}",
                    limits::NAME_CHARS
                ),
            ));
        }
        let mass = Mass {
            base_kg: bounded(
                file,
                "mass.base_kg",
                raw.mass.base_kg,
                limits::MASS_KG,
                "kg",
            )?,
            current_kg: bounded(
                file,
                "mass.current_kg",
                raw.mass.current_kg,
                limits::MASS_KG,
                "kg",
            )?,
        };
        let ratio = mass.current_kg / mass.base_kg;
        if !(1.0 / limits::MASS_RATIO..=limits::MASS_RATIO).contains(&ratio) {
            return Err(ConfigError::invalid(
                file,
                "mass.current_kg",
                format!(
                    "is {ratio:.3} × base_kg; the flight's mass must be within {}× of the model's (the linear model does not describe a vehicle that far off)",
                    limits::MASS_RATIO
                ),
            ));
        }
        let inertia = Inertia {
            ix: bounded(
                file,
                "inertia.ix",
                raw.inertia.ix,
                limits::INERTIA_KGM2,
                "kg·m²",
            )?,
            iy: bounded(
                file,
                "inertia.iy",
                raw.inertia.iy,
                limits::INERTIA_KGM2,
                "kg·m²",
            )?,
            iz: bounded(
                file,
                "inertia.iz",
                raw.inertia.iz,
                limits::INERTIA_KGM2,
                "kg·m²",
            )?,
            ixz: finite(file, "inertia.ixz", raw.inertia.ixz)?,
        };
        // Eq. 11 is positive definite iff its leading minors are: Ix > 0, Iy > 0 and
        // Ix·Iz − Ixz² > 0 (the y axis decouples).
        if inertia.ix * inertia.iz - inertia.ixz * inertia.ixz <= 0.0 {
            return Err(ConfigError::invalid(
                file,
                "inertia",
                format!(
                    "the inertia tensor is not positive definite (ix·iz − ixz² = {} ≤ 0)",
                    inertia.ix * inertia.iz - inertia.ixz * inertia.ixz
                ),
            ));
        }
        let imu_offset_m = fixed::<3>(file, "imu.offset_m", &raw.imu.offset_m)?;
        let distance = imu_offset_m.iter().map(|v| v * v).sum::<f64>().sqrt();
        if distance > limits::IMU_OFFSET_M {
            return Err(ConfigError::invalid(
                file,
                "imu.offset_m",
                format!(
                    "puts the IMU {distance} m from the CG; the limit is {} m",
                    limits::IMU_OFFSET_M
                ),
            ));
        }
        let air_density_kgpm3 = bounded(
            file,
            "air.density_kgpm3",
            raw.air.density_kgpm3,
            limits::DENSITY_KGPM3,
            "kg/m³",
        )?;
        let trim = trim_of(file, "trim", &raw.trim)?;
        let trim_current = raw
            .trim_current
            .as_ref()
            .map(|t| trim_of(file, "trim_current", t))
            .transpose()?;
        let rotor = match raw.rotor {
            None => None,
            Some(r) => {
                if !(1..=limits::BLADES).contains(&r.blades) {
                    return Err(ConfigError::invalid(
                        file,
                        "rotor.blades",
                        format!("must be from 1 to {} (got {})", limits::BLADES, r.blades),
                    ));
                }
                Some(Rotor {
                    main_rpm: bounded(file, "rotor.main_rpm", r.main_rpm, limits::MAIN_RPM, "rpm")?,
                    blades: r.blades,
                    tail_gear_ratio: bounded(
                        file,
                        "rotor.tail_gear_ratio",
                        r.tail_gear_ratio,
                        limits::TAIL_GEAR_RATIO,
                        "",
                    )?,
                })
            }
        };
        let mavlink = raw.mavlink.map(|m| m.validate(file)).transpose()?;
        let gust = raw.gust.as_ref().map(|g| gust_of(file, g)).transpose()?;
        let a = matrix::<STATES, STATES>(file, "linear.a", &raw.linear.a)?;
        let b = matrix::<STATES, CONTROLS>(file, "linear.b", &raw.linear.b)?;
        let delay_s = fixed::<CONTROLS>(file, "linear.delay_s", &raw.linear.delay_s)?;
        if let Some(i) = delay_s.iter().position(|d| *d < 0.0) {
            return Err(ConfigError::invalid(
                file,
                format!("linear.delay_s[{i}]"),
                format!("a delay cannot be negative (got {} s)", delay_s[i]),
            ));
        }
        if let Some(i) = delay_s.iter().position(|d| *d > limits::DELAY_S) {
            return Err(ConfigError::invalid(
                file,
                format!("linear.delay_s[{i}]"),
                format!("is {} s; the limit is {} s", delay_s[i], limits::DELAY_S),
            ));
        }
        Ok(Vehicle {
            name: raw.name,
            source: raw.source,
            mass,
            inertia,
            imu_offset_m,
            air_density_kgpm3,
            trim,
            trim_current,
            rotor,
            mavlink,
            gust,
            a,
            b,
            delay_s,
        })
    }

    /// Entries of the file that the model does not use although they are nonzero: A's Φ, Θ, Ψ
    /// columns outside the gravity entries (u̇/Θ, v̇/Φ, v̇/Θ, ẇ/Φ, ẇ/Θ) and outside the attitude
    /// kinematic rows, which the nonlinear Eqs. 9 and 12 replace.
    pub fn warnings(&self) -> Vec<String> {
        const PHI: usize = 6;
        const PSI: usize = 8;
        let gravity = [(0, 7), (1, 6), (1, 7), (2, 6), (2, 7)];
        let mut out = Vec::new();
        for (row, values) in self.a.iter().enumerate() {
            if (PHI..=PSI).contains(&row) {
                continue;
            }
            for col in PHI..=PSI {
                if values[col] != 0.0 && !gravity.contains(&(row, col)) {
                    out.push(format!(
                        "linear.a[{row}][{col}] = {} (d{}/d{}) is not used: attitude enters only through gravity (Eq. 9)",
                        values[col], STATE_NAMES[row], STATE_NAMES[col]
                    ));
                }
            }
        }
        out
    }
}

fn finite(file: &str, key: &str, value: f64) -> Result<f64, ConfigError> {
    config::require_finite(file, key, &[value])?;
    Ok(value)
}

fn positive(file: &str, key: &str, value: f64) -> Result<f64, ConfigError> {
    finite(file, key, value)?;
    if value <= 0.0 {
        return Err(ConfigError::invalid(
            file,
            key,
            format!("must be positive (got {value})"),
        ));
    }
    Ok(value)
}

/// A positive finite value at most `limit` (`unit` for the message).
fn bounded(file: &str, key: &str, value: f64, limit: f64, unit: &str) -> Result<f64, ConfigError> {
    positive(file, key, value)?;
    if value > limit {
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!(" {unit}")
        };
        return Err(ConfigError::invalid(
            file,
            key,
            format!("is {value}{unit}; the limit is {limit}{unit}"),
        ));
    }
    Ok(value)
}

fn fixed<const N: usize>(file: &str, key: &str, values: &[f64]) -> Result<[f64; N], ConfigError> {
    let out: [f64; N] = values.try_into().map_err(|_| {
        ConfigError::invalid(
            file,
            key,
            format!("needs {N} numbers, got {}", values.len()),
        )
    })?;
    config::require_finite(file, key, &out)?;
    Ok(out)
}

fn matrix<const R: usize, const C: usize>(
    file: &str,
    key: &str,
    rows: &[Vec<f64>],
) -> Result<[[f64; C]; R], ConfigError> {
    if rows.len() != R {
        return Err(ConfigError::invalid(
            file,
            key,
            format!("needs {R} rows, got {}", rows.len()),
        ));
    }
    let mut out = [[0.0; C]; R];
    for (i, row) in rows.iter().enumerate() {
        if row.len() != C {
            return Err(ConfigError::invalid(
                file,
                format!("{key}[{i}]"),
                format!("row {i} needs {C} columns, got {}", row.len()),
            ));
        }
        if let Some(j) = row.iter().position(|v| !v.is_finite()) {
            return Err(ConfigError::invalid(
                file,
                format!("{key}[{i}][{j}]"),
                "must be a finite number",
            ));
        }
        if let Some(j) = row.iter().position(|v| v.abs() > limits::DERIVATIVE) {
            return Err(ConfigError::invalid(
                file,
                format!("{key}[{i}][{j}]"),
                format!(
                    "is {}; a derivative may be at most {:e} in magnitude",
                    row[j],
                    limits::DERIVATIVE
                ),
            ));
        }
        out[i].copy_from_slice(row);
    }
    Ok(out)
}

fn gust_of(file: &str, raw: &RawGust) -> Result<Gust, ConfigError> {
    let tau_s = fixed::<GUST_STATES>(file, "gust.tau_s", &raw.tau_s)?;
    for (i, tau) in tau_s.iter().enumerate() {
        bounded(
            file,
            &format!("gust.tau_s[{i}]"),
            *tau,
            limits::GUST_TAU_S,
            "s",
        )?;
    }
    Ok(Gust {
        tau_s,
        k_qg_ug: finite(file, "gust.k_qg_ug", raw.k_qg_ug)?,
        k_rg_vg: finite(file, "gust.k_rg_vg", raw.k_rg_vg)?,
        m_g: matrix::<GUST_COUPLING_ROWS, GUST_STATES>(file, "gust.m_g", &raw.m_g)?,
    })
}

fn trim_of(file: &str, key: &str, raw: &RawTrim) -> Result<Trim, ConfigError> {
    let state = fixed::<STATES>(file, &format!("{key}.state"), &raw.state)?;
    // [U V W] m/s, [P Q R] rad/s, [Φ Θ] within ±90°, Ψ within ±360°, flap and bar angles
    // within ±90°.
    let half_pi = core::f64::consts::FRAC_PI_2;
    let limit_of = |i: usize| match i {
        0..=2 => (limits::TRIM_SPEED_MPS, "m/s"),
        3..=5 => (limits::TRIM_RATE_RADPS, "rad/s"),
        8 => (2.0 * core::f64::consts::PI, "rad"),
        _ => (half_pi, "rad"),
    };
    if let Some(i) = (0..STATES).find(|&i| state[i].abs() > limit_of(i).0) {
        let (limit, unit) = limit_of(i);
        return Err(ConfigError::invalid(
            file,
            format!("{key}.state[{i}]"),
            format!(
                "{} = {} {unit}; the limit is ±{limit} {unit}",
                STATE_NAMES[i], state[i]
            ),
        ));
    }
    Ok(Trim {
        state,
        controls: fixed::<CONTROLS>(file, &format!("{key}.controls"), &raw.controls)?,
    })
}

/// `text` (a vehicle file) with its table `[name]`, if any, removed and `table` (the whole
/// table, header included) appended; every other line kept as it was.
pub fn with_table(text: &str, name: &str, table: &str) -> String {
    let wanted = format!("[{name}]");
    let mut out = String::with_capacity(text.len() + table.len() + 1);
    let mut skipping = false;
    for line in text.lines() {
        let header =
            line.starts_with('[') && line[1..].starts_with(|c: char| c.is_ascii_alphabetic());
        if header {
            skipping = line
                .trim_end()
                .split('#')
                .next()
                .is_some_and(|h| h.trim() == wanted);
        }
        if !skipping {
            out.push_str(line);
            out.push('\n');
        }
    }
    if !out.ends_with("\n\n") {
        out.push('\n');
    }
    out.push_str(table);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_vehicle_loads_without_warnings() {
        let v = Vehicle::default_r50().unwrap();
        assert_eq!(v.mass.base_kg, 50.0);
        assert!(v.warnings().is_empty(), "{:?}", v.warnings());
        let rotor = v.rotor.unwrap();
        assert!((rotor.main_hz() - 14.1667).abs() < 1e-3);
    }

    /// The default file with the first `from` replaced by `to`; the edit must take.
    fn edited(from: &str, to: &str) -> Result<Vehicle, ConfigError> {
        assert!(
            DEFAULT_VEHICLE_TOML.contains(from),
            "no `{from}` in the file"
        );
        Vehicle::from_toml_str(&DEFAULT_VEHICLE_TOML.replacen(from, to, 1), "v.toml")
    }

    #[test]
    fn implausible_values_are_refused_naming_the_key_and_the_limit() {
        let long_name = format!("name = \"{}\"", "x".repeat(257));
        let cases: [(&str, &str, &str, &str); 13] = [
            (
                "delay_s = [0.0, 0.0, 0.0, 0.0]",
                "delay_s = [0.0, 1e9, 0.0, 0.0]",
                "linear.delay_s[1]",
                "limit is 1 s",
            ),
            (
                "base_kg = 50.0",
                "base_kg = 5e6",
                "mass.base_kg",
                "limit is 60000 kg",
            ),
            (
                "current_kg = 50.0",
                "current_kg = 150.0",
                "mass.current_kg",
                "within 2×",
            ),
            (
                "ix = 3.7",
                "ix = 1e9",
                "inertia.ix",
                "limit is 1000000 kg·m²",
            ),
            (
                "offset_m = [0.0, 0.0, 0.0]",
                "offset_m = [4.0, 4.0, 0.0]",
                "imu.offset_m",
                "limit is 5 m",
            ),
            (
                "density_kgpm3 = 1.225",
                "density_kgpm3 = 1225",
                "air.density_kgpm3",
                "limit is 3 kg/m³",
            ),
            (
                "main_rpm = 850.0",
                "main_rpm = 85000.0",
                "rotor.main_rpm",
                "limit is 10000 rpm",
            ),
            ("blades = 2", "blades = 200", "rotor.blades", "from 1 to 12"),
            (
                "tail_gear_ratio = 5.5",
                "tail_gear_ratio = 55",
                "rotor.tail_gear_ratio",
                "limit is 20",
            ),
            (
                "[-0.05046, 0, 0, 0, 0, 0, 0, -9.80665,",
                "[-0.05046, 0, 0, 0, 0, 0, 0, -9.80665e9,",
                "linear.a[0][7]",
                "at most 1e4",
            ),
            (
                "[33.07, 0, 0, -3.329]",
                "[33.07e4, 0, 0, -3.329]",
                "linear.b[5][0]",
                "at most 1e4",
            ),
            (
                "state = [0, 0, 0, 0, 0, 0, 0, 0, 0,",
                "state = [0, 0, 0, 0, 0, 0, 0, 3.5, 0,",
                "trim.state[7]",
                "±1.57",
            ),
            (
                "name = \"Yamaha R-50 hover (Mettler, Tischler & Kanade identified model)\"",
                &long_name,
                "name",
                "limit is 256",
            ),
        ];
        for (from, to, key, limit) in cases {
            let err = edited(from, to).expect_err(to);
            assert_eq!(err.key(), Some(key), "{to}: {err}");
            let text = err.to_string();
            assert!(text.starts_with("v.toml: key"), "{text}");
            assert!(
                text.contains(limit),
                "{to}: the message must give the limit `{limit}`: {text}"
            );
        }
    }

    #[test]
    fn a_gust_table_reads_back_exactly_and_is_optional() {
        assert_eq!(Vehicle::default_r50().unwrap().gust, None);
        let text = format!("{DEFAULT_VEHICLE_TOML}\n{}", Gust::PAPER_TABLE_3.to_toml());
        let v = Vehicle::from_toml_str(&text, "v.toml").unwrap();
        assert_eq!(v.gust, Some(Gust::PAPER_TABLE_3));
    }

    #[test]
    fn a_bad_gust_table_is_refused_naming_the_key() {
        let table = Gust::PAPER_TABLE_3.to_toml();
        let cases = [
            (
                "tau_s = [0.189,",
                "tau_s = [-0.189,",
                "gust.tau_s[0]",
                "positive",
            ),
            (
                "tau_s = [0.189,",
                "tau_s = [18.9,",
                "gust.tau_s[0]",
                "limit is 10 s",
            ),
            (
                "tau_s = [0.189, ",
                "tau_s = [",
                "gust.tau_s",
                "needs 4 numbers",
            ),
            (
                "    [0.0, 0.0, 0.0, 0.0],   # r\n",
                "",
                "gust.m_g",
                "needs 6 rows",
            ),
            (
                "k_rg_vg = -0.313",
                "k_rg_vg = nan",
                "gust.k_rg_vg",
                "finite",
            ),
        ];
        for (from, to, key, reason) in cases {
            assert!(table.contains(from), "no `{from}` in {table}");
            let text = format!("{DEFAULT_VEHICLE_TOML}\n{}", table.replacen(from, to, 1));
            let err = Vehicle::from_toml_str(&text, "v.toml").expect_err(to);
            assert_eq!(err.key(), Some(key), "{to}: {err}");
            assert!(err.to_string().contains(reason), "{to}: {err}");
        }
        let missing = format!(
            "{DEFAULT_VEHICLE_TOML}\n{}",
            table.replacen("k_qg_ug = 0.029\n", "", 1)
        );
        let err = Vehicle::from_toml_str(&missing, "v.toml").unwrap_err();
        assert!(err.to_string().contains("k_qg_ug"), "{err}");
    }

    #[test]
    fn values_at_the_limits_are_accepted() {
        edited(
            "delay_s = [0.0, 0.0, 0.0, 0.0]",
            "delay_s = [1.0, 0.5, 0.0, 0.02]",
        )
        .unwrap();
        edited("offset_m = [0.0, 0.0, 0.0]", "offset_m = [3.0, 0.0, -4.0]").unwrap();
        edited("current_kg = 50.0", "current_kg = 100.0").unwrap();
    }
}
