//! The crate's one error type.

use std::path::PathBuf;

/// Everything that can go wrong in fisheye-stereo. Each variant names the file,
/// key or view it is about.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not valid JSON: {message}")]
    Json { path: String, message: String },
    #[error("{path}: key `{key}`: {message}")]
    Field { path: String, key: String, message: String },
    #[error("{path}: cannot read image: {message}")]
    Image { path: String, message: String },
    #[error("{path}: {message}")]
    Pfm { path: String, message: String },
    #[error("{path}: {message}")]
    Format { path: String, message: String },
    #[error("{path} exists already (option `overwrite` replaces it)")]
    WouldOverwrite { path: PathBuf },
    /// An output that cannot be written, found before any work ([`crate::io::outputs`]).
    #[error("`{flag} {}`: {message}", path.display())]
    Output { flag: String, path: PathBuf, message: String },
    #[error("invalid argument `{name}`: {message}")]
    InvalidArgument { name: String, message: String },
    #[error("the virtual camera cannot be built: {0}")]
    Rectification(String),
    #[error("calibration: {0}")]
    Calibration(String),
    #[error("no GPU adapter: {0}")]
    NoAdapter(String),
    #[error("GPU error: {0}")]
    Gpu(String),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub(crate) fn field(path: &str, key: &str, message: impl Into<String>) -> Self {
        Error::Field { path: path.to_string(), key: key.to_string(), message: message.into() }
    }

    pub(crate) fn arg(name: &str, message: impl Into<String>) -> Self {
        Error::InvalidArgument { name: name.to_string(), message: message.into() }
    }
}
