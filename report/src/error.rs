//! Errors. [`AnalysisError`] is about the data (no file involved: the pure analyses return it);
//! [`ReportError`] is what the file-level entry points return, naming the file.

use heliwind_shared::capture::CaptureError;

/// Why data could not be analysed.
#[derive(Debug, thiserror::Error)]
pub enum AnalysisError {
    /// The capture has no usable wind estimate.
    #[error(
        "no usable `{topic}` messages (at least two with a finite wind): the report judges the wind estimate"
    )]
    NoEstimate {
        /// The estimate's topic.
        topic: &'static str,
    },
    /// A reference was asked for by name and is absent.
    #[error("the reference `{topic}` was asked for, but the log has no such messages")]
    MissingReference {
        /// The reference's topic.
        topic: &'static str,
    },
    /// The vibration survey found no IMU samples.
    #[error("no `{topic}` messages: the vibration survey reads the raw IMU")]
    NoImu {
        /// The IMU topic.
        topic: &'static str,
    },
    /// The IMU samples are too few or too irregular for a spectrum.
    #[error("`{topic}`: {reason}")]
    BadImu {
        /// The IMU topic.
        topic: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// The notch filter refused the recommended configuration (a bug; never expected).
    #[error("the recommended notch configuration does not load: {0}")]
    Notch(String),
}

/// Why a report or survey could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The capture could not be read (the error names the file).
    #[error(transparent)]
    Capture(#[from] CaptureError),
    /// The capture's content could not be analysed.
    #[error("{file}: {source}")]
    Analysis {
        /// The capture.
        file: String,
        /// Why.
        #[source]
        source: AnalysisError,
    },
    /// An output file or directory could not be written.
    #[error("{file}: cannot write: {source}")]
    Write {
        /// The output file or directory.
        file: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A plot could not be drawn.
    #[error("{file}: cannot draw the plot: {reason}")]
    Plot {
        /// The PNG file.
        file: String,
        /// What plotters said.
        reason: String,
    },
    /// A JSON summary could not be encoded.
    #[error("{file}: cannot encode: {source}")]
    Json {
        /// The JSON file.
        file: String,
        /// Why.
        #[source]
        source: serde_json::Error,
    },
}
