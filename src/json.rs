//! JSON file helpers that name the file in every error, and atomic writes: every file another
//! command reads back is written to a temporary name in the same folder and renamed, so a
//! reader (or a run cut short) sees the old file or the new one, never half of one.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Largest JSON or YAML file read: calibration, homography and line files are a few kB; a
/// bigger one is refused before it is read, so a wrong path cannot take the memory.
pub const MAX_TEXT_FILE_BYTES: u64 = 64 << 20;

/// Reads a text file of at most [`MAX_TEXT_FILE_BYTES`].
pub fn read_text(path: &Path) -> Result<String> {
    use std::io::Read as _;
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut text = String::new();
    file.take(MAX_TEXT_FILE_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| Error::io(path, e))?;
    if text.len() as u64 > MAX_TEXT_FILE_BYTES {
        return Err(Error::file(
            path,
            "(whole file)",
            format!("larger than {MAX_TEXT_FILE_BYTES} bytes"),
        ));
    }
    Ok(text)
}

pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = read_text(path)?;
    serde_json::from_str(&text).map_err(|e| Error::json(path, e))
}

/// Writes pretty JSON atomically (see [`write_atomic`]).
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|e| Error::json(path, e))?;
    write_atomic(path, (text + "\n").as_bytes())
}

/// The temporary name `write_atomic` uses: hidden, in the same folder (so the rename stays on
/// one file system), unique per process.
fn temporary_name(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    path.with_file_name(format!(".{name}.tmp{}", std::process::id()))
}

/// Writes `bytes` to a temporary file beside `path`, flushes it to disk and renames it over
/// `path`. On any failure the temporary file is removed and `path` is left as it was.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = temporary_name(path);
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::write(path, e)
    })
}
