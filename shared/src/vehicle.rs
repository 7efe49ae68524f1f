//! The vehicle-model file of the contract: the identified linear model (the paper's Eq. 13) with
//! its trim point, masses, inertia tensor (Eq. 11), IMU offset and control delays.
//!
//! The estimator builds its quasi-nonlinear process model from this file and the simulator its
//! truth vehicle. Loading is strict: a missing key, a wrong row or column count, a non-finite
//! number, a non-positive mass or inertia, an inertia tensor that is not positive definite, a
//! negative delay and any unknown key are rejected with the file, the key and the reason.
//!
//! The model never uses the entries of A's Φ, Θ, Ψ columns beyond gravity (gravity comes from the
//! nonlinear Eq. 9, the attitude kinematics from Eq. 12): [`Vehicle::warnings`] lists any such
//! entry that is nonzero, since it is dropped.

use std::path::Path;

use serde::Deserialize;

use crate::config::{self, ConfigError};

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
#[derive(Debug, Clone, Copy, PartialEq)]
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

    /// The vehicle file at `path`, or the built-in default when `path` is `None`.
    pub fn load_or_default(path: Option<&Path>) -> Result<Vehicle, ConfigError> {
        match path {
            Some(path) => Vehicle::load(path),
            None => Vehicle::default_r50(),
        }
    }

    fn validate(raw: RawVehicle, file: &str) -> Result<Vehicle, ConfigError> {
        let mass = Mass {
            base_kg: positive(file, "mass.base_kg", raw.mass.base_kg)?,
            current_kg: positive(file, "mass.current_kg", raw.mass.current_kg)?,
        };
        let inertia = Inertia {
            ix: positive(file, "inertia.ix", raw.inertia.ix)?,
            iy: positive(file, "inertia.iy", raw.inertia.iy)?,
            iz: positive(file, "inertia.iz", raw.inertia.iz)?,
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
        let air_density_kgpm3 = positive(file, "air.density_kgpm3", raw.air.density_kgpm3)?;
        let trim = trim_of(file, "trim", &raw.trim)?;
        let trim_current = raw
            .trim_current
            .as_ref()
            .map(|t| trim_of(file, "trim_current", t))
            .transpose()?;
        let rotor = match raw.rotor {
            None => None,
            Some(r) => {
                if r.blades == 0 {
                    return Err(ConfigError::invalid(
                        file,
                        "rotor.blades",
                        "must be at least 1",
                    ));
                }
                Some(Rotor {
                    main_rpm: positive(file, "rotor.main_rpm", r.main_rpm)?,
                    blades: r.blades,
                    tail_gear_ratio: positive(file, "rotor.tail_gear_ratio", r.tail_gear_ratio)?,
                })
            }
        };
        let a = matrix::<STATES>(file, "linear.a", &raw.linear.a)?;
        let b = matrix::<CONTROLS>(file, "linear.b", &raw.linear.b)?;
        let delay_s = fixed::<CONTROLS>(file, "linear.delay_s", &raw.linear.delay_s)?;
        if let Some(i) = delay_s.iter().position(|d| *d < 0.0) {
            return Err(ConfigError::invalid(
                file,
                format!("linear.delay_s[{i}]"),
                format!("a delay cannot be negative (got {} s)", delay_s[i]),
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

fn matrix<const C: usize>(
    file: &str,
    key: &str,
    rows: &[Vec<f64>],
) -> Result<[[f64; C]; STATES], ConfigError> {
    if rows.len() != STATES {
        return Err(ConfigError::invalid(
            file,
            key,
            format!("needs {STATES} rows, got {}", rows.len()),
        ));
    }
    let mut out = [[0.0; C]; STATES];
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
        out[i].copy_from_slice(row);
    }
    Ok(out)
}

fn trim_of(file: &str, key: &str, raw: &RawTrim) -> Result<Trim, ConfigError> {
    Ok(Trim {
        state: fixed::<STATES>(file, &format!("{key}.state"), &raw.state)?,
        controls: fixed::<CONTROLS>(file, &format!("{key}.controls"), &raw.controls)?,
    })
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
}
