//! The one error type of the `modes` crate; every message names the file, key or
//! interface and what was expected.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ModesError {
    #[error(transparent)]
    Fem(#[from] fem::FemError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A body file value is missing, unknown or inconsistent.
    #[error("{context}: {message}")]
    Input { context: String, message: String },
    /// A `.modal` file is not a valid modal body file.
    #[error("{path}: {message}")]
    ModalFile { path: PathBuf, message: String },
    /// A numerical step failed (singular condensed stiffness and so on).
    #[error("{0}")]
    Numeric(String),
}

impl From<modal::ModalError> for ModesError {
    fn from(e: modal::ModalError) -> Self {
        match e {
            modal::ModalError::Io { path, source } => Self::Io { path, source },
            modal::ModalError::File { path, message } => Self::ModalFile { path, message },
            modal::ModalError::Encode(m) => Self::Numeric(format!("encoding the modal body: {m}")),
        }
    }
}

impl ModesError {
    pub(crate) fn input(context: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Input {
            context: context.into(),
            message: message.into(),
        }
    }
}

pub type Result<T, E = ModesError> = std::result::Result<T, E>;
