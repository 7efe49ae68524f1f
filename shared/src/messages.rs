//! The message types of the heliwind contract: one `#[repr(C)]`, `Copy`, fixed-size struct per
//! schema, shared by every process (iceoryx2 payload) and every file (MCAP JSON message).
//!
//! Conventions (the contract's): SI units unless a name says `_kt`/`_deg`; NED navigation frame,
//! FRD body frame; Euler angles 3-2-1 (the paper's Eq. 7); the wind vector `W` is the velocity of
//! the air mass over the ground (where the air moves *to*, Eq. 4). Every message carries `t_ns`
//! (the instant the quantity refers to, on the vehicle clock), `ingest_ns` (host
//! `CLOCK_MONOTONIC` when sensor-bridge published the raw sample it derives from) and `seq` (a
//! per-topic, per-process counter from 0).
//!
//! The JSON form has exactly the contract's field names; `seq` and `ingest_ns` may be absent in a
//! capture (they default to 0), every other field is required. The JSON Schema of each type is
//! generated from the type itself ([`Message::schema_json`]), so the `///` line of a field is its
//! schema `description`: it states unit and frame.
//!
//! The iceoryx2 type name of each payload is fixed by `#[type_name]` and carries a layout
//! version (`.v1`): bump it whenever a field is added, so that old and new binaries refuse to
//! connect instead of misreading each other's bytes.

use iceoryx2::prelude::ZeroCopySend;
use schemars::JsonSchema;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// JSON cannot carry NaN or ±∞. serde's view of a float field: a non-finite value is `null`, and
/// `null` reads back as NaN (as older captures and logs carry it). What goes into a file is
/// [`Message::to_json`]'s form, which [`nonfinite`] makes from this one.
mod nullable {
    use serde::de::Error as _;
    use serde::{Deserialize, Deserializer, Serializer};

    pub trait Floats: Sized {
        fn ser<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error>;
        fn de<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error>;
    }

    fn finite(v: f64) -> Option<f64> {
        v.is_finite().then_some(v)
    }

    impl Floats for f64 {
        fn ser<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            match finite(*self) {
                Some(v) => s.serialize_f64(v),
                None => s.serialize_none(),
            }
        }
        fn de<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
        }
    }

    impl<const N: usize> Floats for [f64; N] {
        fn ser<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            s.collect_seq(self.iter().map(|v| finite(*v)))
        }
        fn de<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            let values = Vec::<Option<f64>>::deserialize(d)?;
            if values.len() != N {
                return Err(D::Error::invalid_length(
                    values.len(),
                    &format!("an array of {N} numbers").as_str(),
                ));
            }
            let mut out = [f64::NAN; N];
            for (o, v) in out.iter_mut().zip(values) {
                *o = v.unwrap_or(f64::NAN);
            }
            Ok(out)
        }
    }

    pub fn serialize<T: Floats, S: Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
        v.ser(s)
    }

    pub fn deserialize<'de, T: Floats, D: Deserializer<'de>>(d: D) -> Result<T, D::Error> {
        T::de(d)
    }
}

/// What every heliwind message type provides: its contract schema name and its common header.
pub trait Message:
    ZeroCopySend
    + Copy
    + Default
    + core::fmt::Debug
    + Serialize
    + DeserializeOwned
    + JsonSchema
    + 'static
{
    /// Schema name of the contract (`heliwind.Imu`, …), also the MCAP schema name.
    const SCHEMA_NAME: &'static str;

    /// The instant the message refers to, vehicle clock, ns.
    fn t_ns(&self) -> u64;
    /// Host `CLOCK_MONOTONIC` when sensor-bridge published the originating raw sample, ns.
    fn ingest_ns(&self) -> u64;
    /// Per-topic, per-publishing-process counter.
    fn seq(&self) -> u64;
    /// Sets the sequence counter (done by the publisher).
    fn set_seq(&mut self, seq: u64);
    /// Sets the ingest stamp (done by sensor-bridge on raw samples).
    fn set_ingest_ns(&mut self, ingest_ns: u64);

    /// The JSON Schema (draft 2020-12) of this type, generated from the type: every float a
    /// `number` (no type unions, which Foxglove's and Lichtblick's schema parser refuse), the
    /// scalar floats not required, and the optional [`NONFINITE`] list.
    fn schema_json() -> serde_json::Value {
        let mut schema =
            serde_json::to_value(schemars::schema_for!(Self)).unwrap_or(serde_json::Value::Null);
        nonfinite::schema(&mut schema);
        if let Some(object) = schema.as_object_mut() {
            object.insert("title".into(), Self::SCHEMA_NAME.into());
        }
        schema
    }

    /// The message as a file holds it (MCAP message encoding `json`). A finite message is
    /// plain JSON; where a float is NaN or ±∞, a scalar field is left out and an array
    /// element written as 0, and the message's [`NONFINITE`] list names each of them.
    ///
    /// # Errors
    /// What `serde_json` says (it cannot fail on these types).
    fn to_json(&self) -> serde_json::Result<Vec<u8>> {
        let mut json = Vec::with_capacity(128);
        self.write_json(&mut json)?;
        Ok(json)
    }

    /// [`Message::to_json`] into `out` (cleared first), so that a writer can keep one buffer
    /// for every message instead of allocating one per message.
    ///
    /// # Errors
    /// What `serde_json` says (it cannot fail on these types).
    fn write_json(&self, out: &mut Vec<u8>) -> serde_json::Result<()> {
        out.clear();
        serde_json::to_writer(&mut *out, self)?;
        if !nonfinite::holds(out, b"null") {
            return Ok(());
        }
        let mut value = serde_json::to_value(self)?;
        nonfinite::mark(&mut value);
        out.clear();
        serde_json::to_writer(&mut *out, &value)
    }

    /// Reads a message as [`Message::to_json`] writes it, or as older files hold it (`null`
    /// for a non-finite float). Every field but `seq` and `ingest_ns` is required, unless the
    /// [`NONFINITE`] list names it; unknown fields are ignored.
    ///
    /// # Errors
    /// A malformed message: the error names the field (or the [`NONFINITE`] entry).
    fn from_json(json: &[u8]) -> serde_json::Result<Self> {
        if !nonfinite::holds(json, NONFINITE.as_bytes()) {
            return serde_json::from_slice(json);
        }
        let mut value: serde_json::Value = serde_json::from_slice(json)?;
        nonfinite::restore(&mut value)?;
        serde_json::from_value(value)
    }
}

/// The field of a message in a file that lists its non-finite floats (a heliwind extension of
/// the contract): `"airspeed_mps"` for a scalar left out, `"gyro_radps[1]"` for an array
/// element written as 0. Both read back as NaN.
pub const NONFINITE: &str = "nonfinite";

/// The file form of non-finite floats, in a way every JSON-Schema reader takes: Foxglove's and
/// Lichtblick's parser accepts a field only with one `type` (`number`, `integer`, `boolean`,
/// `string`, `object`, `array` of one of those) or a `oneOf` of numeric constants, so a float
/// cannot be "`number` or `null`". A scalar left out shows as a gap in a viewer's plot.
mod nonfinite {
    use serde::de::Error as _;
    use serde_json::Value;

    /// Whether `json` holds `needle` (a message has no string field that could hold it).
    pub fn holds(json: &[u8], needle: &[u8]) -> bool {
        json.windows(needle.len()).any(|w| w == needle)
    }

    /// serde's form (`null`) → the file's form.
    pub fn mark(value: &mut Value) {
        let Some(fields) = value.as_object_mut() else {
            return;
        };
        let mut listed: Vec<Value> = Vec::new();
        fields.retain(|name, v| {
            let finite = !v.is_null();
            if !finite {
                listed.push(name.clone().into());
            }
            finite
        });
        for (name, v) in fields.iter_mut() {
            for (i, item) in v.as_array_mut().into_iter().flatten().enumerate() {
                if item.is_null() {
                    *item = 0.into();
                    listed.push(format!("{name}[{i}]").into());
                }
            }
        }
        if !listed.is_empty() {
            fields.insert(super::NONFINITE.into(), listed.into());
        }
    }

    /// The file's form → serde's form; the list removed.
    pub fn restore(value: &mut Value) -> serde_json::Result<()> {
        let Some(fields) = value.as_object_mut() else {
            return Ok(());
        };
        let Some(listed) = fields.remove(super::NONFINITE) else {
            return Ok(());
        };
        let bad =
            |what: &str| serde_json::Error::custom(format!("field `{}`: {what}", super::NONFINITE));
        let Value::Array(listed) = listed else {
            return Err(bad("not an array of field names"));
        };
        for entry in &listed {
            let name = entry
                .as_str()
                .ok_or_else(|| bad("an entry is not a string"))?;
            match name.strip_suffix(']').and_then(|n| n.split_once('[')) {
                Some((array, index)) => {
                    let slot = index
                        .parse::<usize>()
                        .ok()
                        .and_then(|i| fields.get_mut(array)?.as_array_mut()?.get_mut(i))
                        .ok_or_else(|| bad(&format!("`{name}` is no element of an array field")))?;
                    *slot = Value::Null;
                }
                None if fields.get(name).is_some_and(|v| !v.is_null()) => {
                    return Err(bad(&format!("`{name}` is listed but holds a value")));
                }
                None => {
                    fields.insert(name.to_owned(), Value::Null);
                }
            }
        }
        Ok(())
    }

    /// schemars' schema (`"type": ["number", "null"]`) → the file form's: `number`, a scalar
    /// float not required, the list declared.
    pub fn schema(schema: &mut Value) {
        let Some(root) = schema.as_object_mut() else {
            return;
        };
        let mut optional: Vec<String> = Vec::new();
        if let Some(Value::Object(props)) = root.get_mut("properties") {
            for (name, prop) in props.iter_mut() {
                if number_or_null(prop) {
                    optional.push(name.clone());
                }
                if let Some(items) = prop.get_mut("items") {
                    number_or_null(items);
                }
            }
            props.insert(
                super::NONFINITE.into(),
                serde_json::json!({
                    "type": "array",
                    "items": { "type": "string" },
                    "description": "The message's non-finite floats (NaN, ±∞), absent when \
                        there are none: a scalar field named here is left out, an array \
                        element `name[i]` is written as 0; both mean NaN.",
                }),
            );
        }
        if let Some(Value::Array(required)) = root.get_mut("required") {
            required.retain(|r| r.as_str().is_none_or(|r| !optional.iter().any(|o| o == r)));
        }
    }

    /// Makes a `["number", "null"]` type `number`; whether it was one.
    fn number_or_null(prop: &mut Value) -> bool {
        let Some(ty) = prop.get_mut("type") else {
            return false;
        };
        let union = ty.as_array().is_some_and(|t| {
            t.len() == 2 && t.contains(&"number".into()) && t.contains(&"null".into())
        });
        if union {
            *ty = "number".into();
        }
        union
    }
}

macro_rules! message {
    ($ty:ident, $schema:literal, $size:literal) => {
        impl Message for $ty {
            const SCHEMA_NAME: &'static str = $schema;
            fn t_ns(&self) -> u64 {
                self.t_ns
            }
            fn ingest_ns(&self) -> u64 {
                self.ingest_ns
            }
            fn seq(&self) -> u64 {
                self.seq
            }
            fn set_seq(&mut self, seq: u64) {
                self.seq = seq;
            }
            fn set_ingest_ns(&mut self, ingest_ns: u64) {
                self.ingest_ns = ingest_ns;
            }
        }
        // The wire layout is part of the contract between binaries: a change must be deliberate.
        const _: () = assert!(core::mem::size_of::<$ty>() == $size);
    };
}

/// Inertial measurement: body rates and specific force at the IMU (`/sensors/imu`, `/filtered/imu`).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("heliwind.Imu.v1")]
#[repr(C)]
pub struct Imu {
    /// Sequence counter per topic and publishing process (absent in captures: 0).
    #[serde(default)]
    pub seq: u64,
    /// Instant of the sample, vehicle clock, ns.
    pub t_ns: u64,
    /// Host CLOCK_MONOTONIC when sensor-bridge published the raw sample, ns (absent: 0).
    #[serde(default)]
    pub ingest_ns: u64,
    /// Body angular rates P Q R, body FRD, rad/s.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub gyro_radps: [f64; 3],
    /// Specific force at the IMU location, body FRD, m/s² (level and still: about [0, 0, -9.81]).
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub accel_mps2: [f64; 3],
}
message!(Imu, "heliwind.Imu", 72);

/// INS/GPS solution: attitude, CG velocity and position (`/sensors/ins`).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("heliwind.Ins.v1")]
#[repr(C)]
pub struct Ins {
    /// Sequence counter per topic and publishing process (absent in captures: 0).
    #[serde(default)]
    pub seq: u64,
    /// Instant of the solution, vehicle clock, ns.
    pub t_ns: u64,
    /// Host CLOCK_MONOTONIC when sensor-bridge published the raw sample, ns (absent: 0).
    #[serde(default)]
    pub ingest_ns: u64,
    /// Euler angles roll Φ, pitch Θ, yaw Ψ (3-2-1), rad.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub euler_rad: [f64; 3],
    /// Inertial velocity of the CG, V_N V_E V_D, NED, m/s.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub vel_ned_mps: [f64; 3],
    /// Position from the capture origin, NED, m (zeros where unknown).
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub pos_ned_m: [f64; 3],
}
message!(Ins, "heliwind.Ins", 96);

/// Air data from the Pitot tube (`/sensors/air`).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("heliwind.Air.v1")]
#[repr(C)]
pub struct Air {
    /// Sequence counter per topic and publishing process (absent in captures: 0).
    #[serde(default)]
    pub seq: u64,
    /// Instant of the sample, vehicle clock, ns.
    pub t_ns: u64,
    /// Host CLOCK_MONOTONIC when sensor-bridge published the raw sample, ns (absent: 0).
    #[serde(default)]
    pub ingest_ns: u64,
    /// True airspeed along body x from the Pitot (the paper's V_i, Eq. 44), m/s, never below 0.
    #[serde(with = "nullable")]
    #[schemars(with = "Option<f64>")]
    pub airspeed_mps: f64,
    /// Air density, kg/m³ (0 where unknown).
    #[serde(with = "nullable")]
    #[schemars(with = "Option<f64>")]
    pub density_kgpm3: f64,
}
message!(Air, "heliwind.Air", 40);

/// Total control signals as commanded by the flight control system (`/fcs/controls`).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("heliwind.Controls.v1")]
#[repr(C)]
pub struct Controls {
    /// Sequence counter per topic and publishing process (absent in captures: 0).
    #[serde(default)]
    pub seq: u64,
    /// Instant of the command, vehicle clock, ns.
    pub t_ns: u64,
    /// Host CLOCK_MONOTONIC when sensor-bridge published the raw sample, ns (absent: 0).
    #[serde(default)]
    pub ingest_ns: u64,
    /// Total controls [δped δlat δlon δcol], in the units of the vehicle model's B matrix.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 4]")]
    pub controls: [f64; 4],
}
message!(Controls, "heliwind.Controls", 56);

/// Air velocity from a ground anemometer, already rotated into NED (`/reference/anemometer`).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("heliwind.Anemometer.v1")]
#[repr(C)]
pub struct Anemometer {
    /// Sequence counter per topic and publishing process (absent in captures: 0).
    #[serde(default)]
    pub seq: u64,
    /// Instant of the measurement, vehicle clock, ns.
    pub t_ns: u64,
    /// Host CLOCK_MONOTONIC when sensor-bridge published the raw sample, ns (absent: 0).
    #[serde(default)]
    pub ingest_ns: u64,
    /// Air velocity (the direction the air moves to) at the sensor, NED, m/s.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub wind_ned_mps: [f64; 3],
}
message!(Anemometer, "heliwind.Anemometer", 48);

/// Simulator truth: the wind at the vehicle's CG (`/truth/wind`).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("heliwind.TruthWind.v1")]
#[repr(C)]
pub struct TruthWind {
    /// Sequence counter per topic and publishing process (absent in captures: 0).
    #[serde(default)]
    pub seq: u64,
    /// Instant of the sample, vehicle clock, ns.
    pub t_ns: u64,
    /// Host CLOCK_MONOTONIC when sensor-bridge published the raw sample, ns (absent: 0).
    #[serde(default)]
    pub ingest_ns: u64,
    /// Instantaneous wind at the CG (where the air moves to), NED, m/s.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub wind_ned_mps: [f64; 3],
    /// The simulator's generating mean wind (not a moving average), NED, m/s.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub sustained_ned_mps: [f64; 3],
}
message!(TruthWind, "heliwind.TruthWind", 72);

/// Simulator truth: the total vehicle state (`/truth/state`).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("heliwind.TruthState.v1")]
#[repr(C)]
pub struct TruthState {
    /// Sequence counter per topic and publishing process (absent in captures: 0).
    #[serde(default)]
    pub seq: u64,
    /// Instant of the sample, vehicle clock, ns.
    pub t_ns: u64,
    /// Host CLOCK_MONOTONIC when sensor-bridge published the raw sample, ns (absent: 0).
    #[serde(default)]
    pub ingest_ns: u64,
    /// Total state [U V W P Q R Φ Θ Ψ β1c β1s κ1c κ1s]: m/s (body FRD), rad/s, rad, rad.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 13]")]
    pub state: [f64; 13],
    /// Controls [δped δlat δlon δcol] as they act on the vehicle (after delay and actuator lag).
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 4]")]
    pub controls: [f64; 4],
    /// Current mass of the simulated vehicle, kg.
    #[serde(with = "nullable")]
    #[schemars(with = "Option<f64>")]
    pub mass_kg: f64,
}
message!(TruthState, "heliwind.TruthState", 168);

/// The estimator's output, once per filter step (`/estimate/wind`).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("heliwind.WindEstimate.v1")]
#[repr(C)]
pub struct WindEstimate {
    /// Sequence counter per topic and publishing process.
    #[serde(default)]
    pub seq: u64,
    /// Instant of the filter step (the IMU sample it processed), vehicle clock, ns.
    pub t_ns: u64,
    /// ingest_ns of the IMU sample this step processed, host CLOCK_MONOTONIC, ns.
    #[serde(default)]
    pub ingest_ns: u64,
    /// Estimated wind W_N W_E W_D (where the air moves to), NED, m/s.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub wind_ned_mps: [f64; 3],
    /// One standard deviation of the wind estimate from the covariance, NED, m/s.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub wind_ned_std_mps: [f64; 3],
    /// Estimated Euler angles roll Φ, pitch Θ, yaw Ψ (3-2-1), rad.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub euler_rad: [f64; 3],
    /// Wind in body axes V_wind = C_I^B W, body FRD, m/s.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub wind_body_mps: [f64; 3],
    /// Air-relative velocity V_rel = V_B - V_wind (Eq. 24), body FRD, m/s.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub air_velocity_body_mps: [f64; 3],
    /// Specific aerodynamic force F̄a, body FRD, m/s².
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub aero_force_mps2: [f64; 3],
    /// Total aerodynamic moment Ma, body FRD, N·m.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub aero_moment_nm: [f64; 3],
    /// Normalized innovation squared of the step's update (0 when nis_dof is 0), dimensionless.
    #[serde(with = "nullable")]
    #[schemars(with = "Option<f64>")]
    pub nis: f64,
    /// Number of measurement rows the step's update fused.
    pub nis_dof: u32,
    /// Status bits: 1 converged, 2 Pitot fused, 4 INS fused, 8 input rejected, 16 (re)initialised, 32 control stale, 64 vibration not yet located (extension).
    pub status: u32,
}
message!(WindEstimate, "heliwind.WindEstimate", 208);

/// Status bits of [`WindEstimate::status`] (contract).
pub mod status {
    /// Wind σ below the configured bound.
    pub const CONVERGED: u32 = 1;
    /// A Pitot sample was fused this step.
    pub const PITOT_FUSED: u32 = 2;
    /// An INS sample was fused this step.
    pub const INS_FUSED: u32 = 4;
    /// An input was rejected by gating or validation.
    pub const INPUT_REJECTED: u32 = 8;
    /// The filter was (re)initialised this step.
    pub const REINITIALISED: u32 = 16;
    /// The control input was stale (held or missing).
    pub const CONTROL_STALE: u32 = 32;
    /// Vibration not yet located: the notch filter is still searching for the rotor lines
    /// (`/filtered/imu/status`), so the IMU may still carry them; the converged bit is off.
    /// A heliwind extension of the contract.
    pub const VIBRATION_SEARCHING: u32 = 64;
}

/// Capacity of [`EstimatorState`]'s arrays.
pub const ESTIMATOR_STATE_MAX: usize = 24;

/// The estimator's full state and its 1σ (`/estimate/state`).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("heliwind.EstimatorState.v1")]
#[repr(C)]
pub struct EstimatorState {
    /// Sequence counter per topic and publishing process.
    #[serde(default)]
    pub seq: u64,
    /// Instant of the filter step, vehicle clock, ns.
    pub t_ns: u64,
    /// ingest_ns of the IMU sample this step processed, ns.
    #[serde(default)]
    pub ingest_ns: u64,
    /// Number of used entries of x and std.
    pub n: u32,
    /// State: the 13 states [U V W P Q R Φ Θ Ψ β1c β1s κ1c κ1s], then W_N W_E W_D, then gust states; SI; unused 0.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; ESTIMATOR_STATE_MAX]")]
    pub x: [f64; ESTIMATOR_STATE_MAX],
    /// One standard deviation of each state from the covariance, same order and units; unused 0.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; ESTIMATOR_STATE_MAX]")]
    pub std: [f64; ESTIMATOR_STATE_MAX],
}
message!(EstimatorState, "heliwind.EstimatorState", 416);

/// What the operator sees: sustained wind and turbulence over a trailing window (`/wind/report`).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("heliwind.WindReport.v1")]
#[repr(C)]
pub struct WindReport {
    /// Sequence counter per topic and publishing process.
    #[serde(default)]
    pub seq: u64,
    /// Instant of the latest estimate in the window, vehicle clock, ns.
    pub t_ns: u64,
    /// ingest_ns of the latest estimate in the window, ns.
    #[serde(default)]
    pub ingest_ns: u64,
    /// Length of the trailing window, s.
    #[serde(with = "nullable")]
    #[schemars(with = "Option<f64>")]
    pub window_s: f64,
    /// Share of the window's duration covered by estimates (a gap over 0.1 s is uncovered), 0..1.
    #[serde(with = "nullable")]
    #[schemars(with = "Option<f64>")]
    pub fill: f64,
    /// Sustained wind W0 north, east (where the air moves to), NED, m/s.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 2]")]
    pub sustained_ned_mps: [f64; 2],
    /// Sustained (meteorological) wind speed, m/s.
    #[serde(with = "nullable")]
    #[schemars(with = "Option<f64>")]
    pub speed_mps: f64,
    /// Sustained (meteorological) wind speed, kt.
    #[serde(with = "nullable")]
    #[schemars(with = "Option<f64>")]
    pub speed_kt: f64,
    /// Direction the wind comes from, degrees clockwise from north, [0, 360).
    #[serde(with = "nullable")]
    #[schemars(with = "Option<f64>")]
    pub direction_from_deg: f64,
    /// Moving σ of the turbulence C_I^B·δW, body FRD x y z, m/s.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub turbulence_std_body_mps: [f64; 3],
    /// Moving σ of the turbulence in wind axes: along W0, across, vertical, m/s.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; 3]")]
    pub turbulence_std_wind_mps: [f64; 3],
    /// Intensity class from the vertical σ (MIL-F-8785C): 0 none, 1 light, 2 moderate, 3 severe.
    pub intensity: u32,
    /// Report flags (heliwind extension; see the wind-stats documentation).
    #[serde(default)]
    pub flags: u32,
}
message!(WindReport, "heliwind.WindReport", 136);

/// Liveness and counters of one service, 1 Hz (`/health/<service>`).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("heliwind.Health.v1")]
#[repr(C)]
pub struct Health {
    /// Sequence counter per topic and publishing process.
    #[serde(default)]
    pub seq: u64,
    /// Vehicle time of the latest input the service processed (0 before the first), ns.
    pub t_ns: u64,
    /// Host CLOCK_MONOTONIC when this health sample was published, ns.
    #[serde(default)]
    pub ingest_ns: u64,
    /// Samples received since start, all input topics.
    pub received: u64,
    /// Samples published since start, all output topics except health.
    pub published: u64,
    /// Input samples lost before they reached the service (gaps in seq), since start.
    pub dropped: u64,
    /// Input samples rejected as bad input, since start.
    pub rejected: u64,
    /// Restarts of this service seen by its supervisor (0 when unsupervised).
    pub restarts: u64,
    /// Latency of the latest processed sample (now - ingest_ns), ns.
    pub last_latency_ns: u64,
    /// Largest latency since start, ns.
    pub max_latency_ns: u64,
    /// Condition bits of the service ([`health_status`]; 0 = nothing to report). A heliwind
    /// extension of the contract: absent in older logs (read as 0).
    #[serde(default)]
    pub status: u32,
}
message!(Health, "heliwind.Health", 88);

/// Bits of [`Health::status`].
pub mod health_status {
    /// notch-filter: no vibration line located yet (no `[rotor]`, no `/sensors/rotor`; the
    /// tracker is still searching), so `/filtered/imu` may still carry the lines.
    pub const VIBRATION_SEARCHING: u32 = 1;
    /// notch-filter: the search ended without a line above the tracker's margin.
    pub const VIBRATION_NONE_FOUND: u32 = 2;
    /// notch-filter: cross-check failed, a measured vibration line is far from every notch.
    pub const VIBRATION_MISMATCH: u32 = 4;
    /// sensor-bridge (`--mavlink`): no packet from the autopilot for longer than its
    /// `--silence-ms` (500 ms by default).
    pub const LINK_SILENT: u32 = 8;
    /// heliwind-downlink: the latest send to the ground station failed (nobody listening, no
    /// route); the pipeline is not affected.
    pub const DOWNLINK_FAILING: u32 = 16;
}

/// Measured main-rotor speed (`/sensors/rotor`; a heliwind extension of the contract).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("heliwind.RotorSpeed.v1")]
#[repr(C)]
pub struct RotorSpeed {
    /// Sequence counter per topic and publishing process (absent in captures: 0).
    #[serde(default)]
    pub seq: u64,
    /// Instant of the measurement, vehicle clock, ns.
    pub t_ns: u64,
    /// Host CLOCK_MONOTONIC when sensor-bridge published the raw sample, ns (absent: 0).
    #[serde(default)]
    pub ingest_ns: u64,
    /// Main-rotor speed, revolutions per minute.
    #[serde(with = "nullable")]
    #[schemars(with = "Option<f64>")]
    pub main_rpm: f64,
}
message!(RotorSpeed, "heliwind.RotorSpeed", 32);

/// How far a service has got through its inputs (`/pipeline/progress/<service>`; a heliwind
/// extension used to pace a replay by acknowledgement).
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("heliwind.Progress.v1")]
#[repr(C)]
pub struct Progress {
    /// Sequence counter per topic and publishing process.
    #[serde(default)]
    pub seq: u64,
    /// Vehicle time of the latest input the service has completely processed, ns.
    pub t_ns: u64,
    /// ingest_ns of that input, ns.
    #[serde(default)]
    pub ingest_ns: u64,
    /// Number of raw input samples (all topics) the service has completely processed since start.
    pub processed: u64,
}
message!(Progress, "heliwind.Progress", 32);

/// Most vibration lines a [`NotchStatus`] reports.
pub const NOTCH_STATUS_LINES: usize = 8;

/// Flags of [`NotchStatus::flags`].
pub mod notch_status {
    /// Searching: no vibration line located yet, so `/filtered/imu` may still carry the lines
    /// (the estimator sets [`super::status::VIBRATION_SEARCHING`] meanwhile).
    pub const SEARCHING: u32 = 1;
    /// The rotor notches come from the vehicle's `[rotor]` (and `/sensors/rotor`).
    pub const ROTOR_LINES: u32 = 2;
    /// The line tracker places notches on the lines it measures.
    pub const TRACKER_LINES: u32 = 4;
    /// Cross-check: a measured line lies far from every notch.
    pub const MISMATCH: u32 = 8;
    /// The search ended without finding a line above the margin (nothing to notch).
    pub const NONE_FOUND: u32 = 16;
}

/// What the notch filter knows about the vibration lines (`/filtered/imu/status`; a heliwind
/// extension): published when it changes and once per second of vehicle time.
#[derive(
    Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, Serialize, Deserialize, JsonSchema,
)]
#[type_name("heliwind.NotchStatus.v1")]
#[repr(C)]
pub struct NotchStatus {
    /// Sequence counter per topic and publishing process.
    #[serde(default)]
    pub seq: u64,
    /// Instant of the IMU sample from which this status holds, vehicle clock, ns.
    pub t_ns: u64,
    /// ingest_ns of that IMU sample, host CLOCK_MONOTONIC, ns.
    #[serde(default)]
    pub ingest_ns: u64,
    /// Flags: 1 searching, 2 rotor lines, 4 tracker lines, 8 cross-check mismatch, 16 none found.
    pub flags: u32,
    /// Number of used entries of line_hz.
    pub lines: u32,
    /// Vibration lines the tracker measures now, strongest first, Hz; unused 0.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; NOTCH_STATUS_LINES]")]
    pub line_hz: [f64; NOTCH_STATUS_LINES],
    /// Centre frequencies of the notches in use, in cascade order, Hz; unused 0.
    #[serde(with = "nullable")]
    #[schemars(with = "[Option<f64>; NOTCH_STATUS_LINES]")]
    pub notch_hz: [f64; NOTCH_STATUS_LINES],
}
message!(NotchStatus, "heliwind.NotchStatus", 160);
