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
    /// An image file that is not a whole PNG or JPEG (bad signature, failed integrity check).
    #[error("cannot decode image {path}: {reason}")]
    ImageDecode { path: PathBuf, reason: String },
    /// The image decoder's own error.
    #[error("cannot decode image {path}: {source}")]
    ImageDecoder {
        path: PathBuf,
        #[source]
        source: Box<image::ImageError>,
    },
    /// A video ffmpeg cannot start on, that fails to decode or ends early, or without timestamps.
    #[error("cannot decode video {path}: {reason}")]
    Video { path: PathBuf, reason: String },
    /// An image whose header declares a size beyond [`crate::frame::MAX_SIDE`] (or zero): refused
    /// before any pixel is decoded, so a decompression bomb costs no memory.
    #[error("image {path} is {width}x{height}: each side must be 1 to {max_side} pixels (refused before decoding)")]
    ImageTooLarge {
        path: PathBuf,
        width: u32,
        height: u32,
        max_side: u32,
    },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A file whose content is readable but wrong: names the file, the field and what is allowed.
    #[error("{path}: field {field}: {reason}")]
    File {
        path: PathBuf,
        field: String,
        reason: String,
    },
    /// Refusing to write a value that no reader would accept (NaN or infinity).
    #[error("refusing to write {path}: {field} is not finite ({value})")]
    NonFinite {
        path: PathBuf,
        field: String,
        value: f64,
    },
    #[error("cannot draw the chart {path}: {source}")]
    Plot {
        path: PathBuf,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    #[error("cannot write image {path}: {reason}")]
    ImageEncode { path: PathBuf, reason: String },
    #[error("malformed JSON in {path}: {source}")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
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
    /// An external program (ffmpeg for `--video-out`) that could not be started.
    #[error(
        "cannot start {program} to write {path} (is {program} installed and on PATH?): {source}"
    )]
    Program {
        program: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The worker threads of the CPU path across frames could not be started.
    #[error("cannot start the worker threads: {source}")]
    Threads {
        #[source]
        source: rayon::ThreadPoolBuildError,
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
    pub fn write(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Write {
            path: path.into(),
            source,
        }
    }
    pub fn file(
        path: &std::path::Path,
        field: impl Into<String>,
        reason: impl Into<String>,
    ) -> Self {
        Error::File {
            path: path.to_path_buf(),
            field: field.into(),
            reason: reason.into(),
        }
    }
    /// JSON that does not parse (or a value that does not serialize) in `path`.
    pub fn json(path: impl Into<PathBuf>, source: serde_json::Error) -> Self {
        Error::Json {
            path: path.into(),
            source,
        }
    }
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}
