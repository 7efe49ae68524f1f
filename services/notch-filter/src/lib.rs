//! heliwind notch-filter: removes the rotor's vibration lines from the IMU
//! (`/sensors/imu` → `/filtered/imu`) before the estimator reads them as
//! turbulence (the paper's practical notes; `method.md` §5).
//!
//! - [`notch`]: the pure filter: notch and Butterworth sections (biquads,
//!   transposed direct form II), six channels, sample rate from the
//!   timestamps, rotor-speed following. Formulas in its module doc.
//! - [`config`]: the TOML schema (`notch.toml`), its validation and the
//!   shipped default.
//! - [`stage`]: `Imu` message in, filtered `Imu` out, plus counters for the
//!   health topic.
//!
//! # Notation
//!
//! `fs` sample rate (Hz), `f0` notch centre (Hz), `BW` −3 dB bandwidth (Hz),
//! `Q = f0/BW`, `g` gain at the centre (0: infinitely deep), `ω = 2π f/fs`.
//!
//! # The shipped configuration
//!
//! `notch.toml`, for the default vehicle (Yamaha R-50, 850 rpm, 2 blades, tail
//! gear ratio 5.5; IMU at 200 Hz): infinitely deep notches with Q = 4 at the
//! main-rotor 1/rev (14.17 Hz) and 2/rev (28.33 Hz) and the tail-rotor 1/rev
//! (77.92 Hz), following `/sensors/rotor` within ±15 %.
//! In the band the estimator uses, below a third of the lowest notch
//! (< 4.72 Hz), the magnitude stays within 0.051 dB of unity. The cascade's
//! phase lag at 2 Hz is **3.83°** (a delay of 5.3 ms); the test
//! `shipped_config_phase_lag_at_2_hz_is_what_the_crate_doc_says` holds this
//! number to ±0.05°.
//!
//! # Example
//!
//! ```
//! use heliwind_notch_filter::{NotchConfig, NotchFilter};
//! use heliwind_shared::vehicle::Vehicle;
//!
//! let config = NotchConfig::shipped_default()?;
//! let vehicle = Vehicle::default_r50()?;
//! let mut filter = NotchFilter::new(&config, vehicle.rotor.as_ref())?;
//! let y = filter.process(0, [0.0, 0.0, 0.0, 0.0, 0.0, -9.81]);
//! assert_eq!(y[5], -9.81); // the first sample initialises at steady state
//! # Ok::<(), heliwind_shared::config::ConfigError>(())
//! ```
//!
//! # Errors and panics
//!
//! Building from a config returns a [`ConfigError`] naming the key; after
//! that [`NotchFilter::process`] and [`NotchStage::process`] cannot fail, do
//! not allocate and do not panic. Non-finite input is held and counted (see
//! [`notch`]).

pub mod config;
pub mod notch;
pub mod stage;
pub mod tracker;

pub use config::{ConfigError, NotchConfig, from_toml_str};
pub use notch::{CHANNELS, Coefficients, Counters, NotchFilter, VibrationStatus};
pub use stage::{NotchStage, TimeMerge, log_status};
