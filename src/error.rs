//! One error type for the whole crate. Every failure a user can cause (a bad file, a bad
//! parameter, a degenerate geometry) is a variant here, never a panic.

use std::path::PathBuf;

pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot decode image {path}: {reason}")]
    ImageDecode { path: PathBuf, reason: String },
    #[error("cannot write image {path}: {reason}")]
    ImageEncode { path: PathBuf, reason: String },
    #[error("malformed JSON in {path}: {reason}")]
    Json { path: PathBuf, reason: String },
    #[error(
        "image size mismatch: expected {expected_width}x{expected_height}, got {width}x{height}"
    )]
    SizeMismatch {
        expected_width: u32,
        expected_height: u32,
        width: u32,
        height: u32,
    },
    #[error("invalid image size {width}x{height}: {reason}")]
    InvalidSize {
        width: u32,
        height: u32,
        reason: &'static str,
    },
    /// A parameter that is out of range or inconsistent (names the parameter).
    #[error("invalid {name}: {reason}")]
    InvalidParameter { name: &'static str, reason: String },
    /// A matrix that cannot be used: singular, or holding NaN or infinity.
    #[error("invalid matrix {name}: {reason}")]
    InvalidMatrix { name: &'static str, reason: String },
    /// A malformed line of a text input (IMU CSV, timestamps, JSON Lines): names the file, the
    /// line (1-based) and what is wrong, column included.
    #[error("{path}, line {line}: {reason}")]
    InputLine {
        path: PathBuf,
        line: usize,
        reason: String,
        #[source]
        source: Option<Box<dyn std::error::Error + Send + Sync>>,
    },
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    #[error(transparent)]
    Gpu(#[from] crate::gpu::GpuError),
    #[error(transparent)]
    Calib(#[from] crate::calib::CalibError),
}

impl Error {
    pub fn param(name: &'static str, reason: impl Into<String>) -> Self {
        Error::InvalidParameter {
            name,
            reason: reason.into(),
        }
    }
    pub fn matrix(name: &'static str, reason: impl Into<String>) -> Self {
        Error::InvalidMatrix {
            name,
            reason: reason.into(),
        }
    }
    /// A bad line `line` (1-based) of the text file `path`.
    pub fn input_line(path: impl Into<PathBuf>, line: usize, reason: impl Into<String>) -> Self {
        Error::InputLine {
            path: path.into(),
            line,
            reason: reason.into(),
            source: None,
        }
    }
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}
