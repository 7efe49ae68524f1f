//! The simulator's error type.

use heliwind_shared::capture::CaptureError;

use crate::linalg::LinalgError;

/// Why a simulation could not be set up or its capture not written.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A scenario parameter is out of range.
    #[error("scenario `{scenario}`: `{field}` {reason}")]
    InvalidScenario {
        /// The scenario's name.
        scenario: String,
        /// The parameter.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The vehicle file cannot be flown by the simulator.
    #[error("vehicle `{vehicle}`: {reason}")]
    Vehicle {
        /// The vehicle's name.
        vehicle: String,
        /// What is wrong.
        reason: String,
    },
    /// The hover controller could not be designed on the vehicle's linear model.
    #[error("hover controller design failed: {0}")]
    Design(String),
    /// A set-up computation failed numerically.
    #[error(transparent)]
    Linalg(#[from] LinalgError),
    /// The capture could not be written.
    #[error(transparent)]
    Capture(#[from] CaptureError),
}
