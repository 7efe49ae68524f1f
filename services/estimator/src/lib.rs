//! heliwind estimator: the paper's Unscented Kalman filter on the quasi-nonlinear helicopter
//! model, as a library, and the isolated real-time service that runs it.
//!
//! - [`model`]: the quasi-nonlinear process model (method.md §1, the paper's Eqs. 4–24) and the
//!   observation function (§2, Eqs. 41–44), built from the vehicle file;
//! - [`ukf`]: a generic, allocation-free unscented Kalman filter (§3, Eqs. 25–37);
//! - [`filter`]: the wind filter: the UKF on the model, with gating, re-initialisation and status;
//! - [`config`]: the filter's TOML configuration (`estimator.toml`);
//! - [`stage`]: messages in, estimate and state out — no IPC, no clock;
//! - [`inbox`]: puts the input topics back into one time order (the determinism of a replay);
//! - [`ports`]: the service's ports and one pass of its loop;
//! - [`realtime`]: memory locking, real-time priority and CPU affinity for the service.

pub mod config;
pub mod filter;
pub mod inbox;
pub mod model;
pub mod ports;
pub mod realtime;
pub mod stage;
pub mod ukf;
