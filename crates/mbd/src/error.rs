//! The one error type of the `mbd` crate.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum MbdError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A scene value is missing, unknown or inconsistent.
    #[error("{context}: {message}")]
    Input { context: String, message: String },
    /// The integration failed.
    #[error("integration: {0}")]
    Integration(String),
}

pub type Result<T, E = MbdError> = std::result::Result<T, E>;
