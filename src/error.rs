//! Errors that reach the user. Every variant says what was wrong and, for input, which field and
//! which range is accepted.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A field of a scene, suite or data file is missing, malformed or out of range.
    #[error("{file}: field `{field}`: {message}")]
    Input {
        file: String,
        field: String,
        message: String,
    },

    /// The stiffness matrix of the constrained model is singular.
    #[error("the model cannot carry the load: {0}")]
    Singular(String),

    /// A numerical run diverged or produced non-finite values.
    #[error("numerical failure: {0}")]
    Numerical(String),

    /// An external engine (YADE, LIGGGHTS) could not run or its output could not be read.
    #[error("{engine}: {message}{}", run_dir.as_ref().map(|d| format!(" (run directory kept: {})", d.display())).unwrap_or_default())]
    Engine {
        engine: String,
        message: String,
        run_dir: Option<PathBuf>,
    },

    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },

    #[error("{0}")]
    Other(String),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub fn input(
        file: impl Into<String>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Error::Input {
            file: file.into(),
            field: field.into(),
            message: message.into(),
        }
    }

    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// The field an input error names, for tests and for the report.
    pub fn field(&self) -> Option<&str> {
        match self {
            Error::Input { field, .. } => Some(field),
            _ => None,
        }
    }
}
