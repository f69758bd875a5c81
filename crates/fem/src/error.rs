//! The one error type of the `fem` crate. Every variant names the input (file, line or
//! key) and what was expected, so that a user can fix the input without reading code.

use std::path::PathBuf;

/// Everything that can go wrong in `fem`, from reading inputs to solving.
#[derive(Debug, thiserror::Error)]
pub enum FemError {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A text input (mesh, matrix) is malformed at a known line.
    #[error("{path}:{line}: {message}")]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
    /// A model or section value is missing, out of range or inconsistent.
    #[error("{context}: {message}")]
    Input { context: String, message: String },
    /// A named node or element set does not exist.
    #[error("{context}: unknown {kind} set \"{name}\" (known: {known})")]
    UnknownSet {
        context: String,
        kind: &'static str,
        name: String,
        known: String,
    },
    /// The shifted stiffness K - sigma*M is singular or indefinite where it must be
    /// positive definite (a mechanism left in the model, or a shift above the lowest mode).
    #[error("{0}")]
    NotPositiveDefinite(String),
    /// The eigen solver did not converge within its iteration budget.
    #[error("eigen solver: {0}")]
    NoConvergence(String),
    /// A sparse or dense kernel failed (out of memory, bad structure).
    #[error("linear algebra: {0}")]
    Numeric(String),
}

impl FemError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
    pub(crate) fn input(context: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Input {
            context: context.into(),
            message: message.into(),
        }
    }
}

/// Result alias of the `fem` crate.
pub type Result<T, E = FemError> = std::result::Result<T, E>;
