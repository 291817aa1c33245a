//! The manifest: JSON Lines, one drive a line.
//!
//! ```text
//! {"id": "d001", "input": ["video.mp4"], "camera": "camera.json", "homography": "H.json", "imu": "imu.csv", "vehicles": "boxes.jsonl"}
//! {"input": "frames/"}
//! ```
//!
//! Paths are relative to the manifest's folder (absolute ones are kept). Only `input` is
//! required (a path or a list of paths: images, folders of images, videos). Blank lines are
//! skipped; every other line is an entry and takes the next position (0, 1, 2, ...), a bad one
//! included, so fixing a line never moves the others to another shard.
//!
//! `id` names the drive's output folder `OUT/<id>/`: 1 to 100 characters of `A-Z a-z 0-9 . _ -`,
//! starting with a letter or digit (names starting with `.` or `_` are the batch's own). Without
//! one, the id is the first input's file stem (unsafe characters as `_`, at most 48) followed by
//! `-` and 8 hex digits of [`super::stable_hash`] of the input paths as written, so the same
//! manifest line gets the same id on every machine.
//!
//! A line that is not JSON, has an unknown field, a bad or duplicate id, or names a file that
//! does not exist is a [`BadLine`] with its line number; the other lines are unaffected.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Longest id.
pub const MAX_ID_LEN: usize = 100;
/// Longest manifest accepted, bytes (a million drives of ~200 bytes).
pub const MAX_MANIFEST_BYTES: u64 = 256 << 20;

/// One good manifest line.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DriveEntry {
    /// 0-based position among the manifest's entries (what the shard assignment uses).
    pub position: usize,
    /// 1-based line number in the manifest file.
    pub line: usize,
    pub id: String,
    /// Paths resolved against the manifest's folder.
    pub input: Vec<PathBuf>,
    pub camera: Option<PathBuf>,
    pub homography: Option<PathBuf>,
    pub imu: Option<PathBuf>,
    pub vehicles: Option<PathBuf>,
}

impl DriveEntry {
    /// Every path of the drive, in a fixed order, one per line: what the marker's input
    /// fingerprint hashes.
    pub fn paths_text(&self) -> String {
        let mut text = String::new();
        for p in &self.input {
            text.push_str("input=");
            text.push_str(&p.to_string_lossy());
            text.push('\n');
        }
        for (name, p) in [
            ("camera", &self.camera),
            ("homography", &self.homography),
            ("imu", &self.imu),
            ("vehicles", &self.vehicles),
        ] {
            if let Some(p) = p {
                text.push_str(name);
                text.push('=');
                text.push_str(&p.to_string_lossy());
                text.push('\n');
            }
        }
        text
    }
}

/// A manifest line that cannot be used.
#[derive(Debug)]
pub struct BadLine {
    pub position: usize,
    pub line: usize,
    /// The id, when the line parsed far enough to have one.
    pub id: Option<String>,
    /// An [`Error::InputLine`] naming the manifest and the line.
    pub error: Error,
}

#[derive(Debug)]
pub enum Entry {
    Drive(DriveEntry),
    Bad(BadLine),
}

impl Entry {
    pub fn position(&self) -> usize {
        match self {
            Entry::Drive(d) => d.position,
            Entry::Bad(b) => b.position,
        }
    }
    pub fn line(&self) -> usize {
        match self {
            Entry::Drive(d) => d.line,
            Entry::Bad(b) => b.line,
        }
    }
}

#[derive(Debug)]
pub struct Manifest {
    pub path: PathBuf,
    pub entries: Vec<Entry>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Line {
    id: Option<String>,
    input: Inputs,
    camera: Option<String>,
    homography: Option<String>,
    imu: Option<String>,
    vehicles: Option<String>,
}

#[derive(serde::Deserialize)]
#[serde(untagged)]
enum Inputs {
    One(String),
    Many(Vec<String>),
}

impl Manifest {
    /// Reads and checks a manifest. Fails only when the file itself cannot be read; bad lines
    /// are entries of their own.
    pub fn load(path: &Path) -> Result<Self> {
        use std::io::Read as _;
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let mut text = String::new();
        file.take(MAX_MANIFEST_BYTES + 1)
            .read_to_string(&mut text)
            .map_err(|e| Error::io(path, e))?;
        if text.len() as u64 > MAX_MANIFEST_BYTES {
            return Err(Error::file(
                path,
                "(whole file)",
                format!("larger than {MAX_MANIFEST_BYTES} bytes"),
            ));
        }
        let base = path.parent().unwrap_or(Path::new(""));
        Ok(Self::parse(&text, path, base))
    }

    /// Parses manifest text; relative paths are resolved against `base` and checked to exist.
    pub fn parse(text: &str, path: &Path, base: &Path) -> Self {
        let mut entries = Vec::new();
        let mut seen: HashMap<String, usize> = HashMap::new();
        for (k, raw) in text.lines().enumerate() {
            let line = k + 1;
            if raw.trim().is_empty() {
                continue;
            }
            let position = entries.len();
            let entry = match parse_line(raw, path, line, base) {
                Ok(drive) => match seen.get(&drive.id) {
                    Some(&first) => Entry::Bad(BadLine {
                        position,
                        line,
                        id: Some(drive.id.clone()),
                        error: Error::input_line(
                            path,
                            line,
                            format!(
                                "id {:?} is already the id of line {first}: ids must be unique",
                                drive.id
                            ),
                        ),
                    }),
                    None => {
                        seen.insert(drive.id.clone(), line);
                        Entry::Drive(DriveEntry { position, ..drive })
                    }
                },
                Err((id, error)) => Entry::Bad(BadLine {
                    position,
                    line,
                    id,
                    error,
                }),
            };
            entries.push(entry);
        }
        Self {
            path: path.to_path_buf(),
            entries,
        }
    }

    pub fn drives(&self) -> impl Iterator<Item = &DriveEntry> {
        self.entries.iter().filter_map(|e| match e {
            Entry::Drive(d) => Some(d),
            Entry::Bad(_) => None,
        })
    }

    pub fn bad_lines(&self) -> impl Iterator<Item = &BadLine> {
        self.entries.iter().filter_map(|e| match e {
            Entry::Bad(b) => Some(b),
            Entry::Drive(_) => None,
        })
    }
}

type LineError = (Option<String>, Error);

fn parse_line(
    raw: &str,
    path: &Path,
    line: usize,
    base: &Path,
) -> std::result::Result<DriveEntry, LineError> {
    let parsed: Line = serde_json::from_str(raw).map_err(|e| {
        (
            None,
            Error::InputLine {
                path: path.to_path_buf(),
                line,
                reason: format!("not a manifest entry ({e})"),
                source: Some(Box::new(e)),
            },
        )
    })?;
    let inputs = match parsed.input {
        Inputs::One(s) => vec![s],
        Inputs::Many(v) => v,
    };
    if inputs.is_empty() || inputs.iter().any(|s| s.is_empty()) {
        return Err((
            parsed.id,
            Error::input_line(path, line, "field input: needs at least one non-empty path"),
        ));
    }
    let id = match parsed.id {
        Some(id) => {
            check_id(&id).map_err(|reason| {
                (
                    Some(id.clone()),
                    Error::input_line(path, line, format!("field id {id:?}: {reason}")),
                )
            })?;
            id
        }
        None => default_id(&inputs),
    };
    let fail = |field: &str, value: &str, resolved: &Path| {
        (
            Some(id.clone()),
            Error::input_line(
                path,
                line,
                format!(
                    "field {field}: {value:?} does not exist (looked for {})",
                    resolved.display()
                ),
            ),
        )
    };
    let resolve = |field: &str, value: &str| -> std::result::Result<PathBuf, LineError> {
        let resolved = base.join(value);
        if resolved.exists() {
            Ok(resolved)
        } else {
            Err(fail(field, value, &resolved))
        }
    };
    let input = inputs
        .iter()
        .map(|s| resolve("input", s))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let optional = |field: &str, value: &Option<String>| {
        value.as_deref().map(|v| resolve(field, v)).transpose()
    };
    Ok(DriveEntry {
        position: 0,
        line,
        input,
        camera: optional("camera", &parsed.camera)?,
        homography: optional("homography", &parsed.homography)?,
        imu: optional("imu", &parsed.imu)?,
        vehicles: optional("vehicles", &parsed.vehicles)?,
        id,
    })
}

/// Whether `id` can name an output folder: see the module's documentation.
pub fn check_id(id: &str) -> std::result::Result<(), String> {
    if id.is_empty() || id.len() > MAX_ID_LEN {
        return Err(format!("must be 1 to {MAX_ID_LEN} characters"));
    }
    if !id.starts_with(|c: char| c.is_ascii_alphanumeric()) {
        return Err("must start with a letter or a digit".into());
    }
    if let Some(c) = id
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-')))
    {
        return Err(format!(
            "character {c:?} not allowed (only A-Z a-z 0-9 . _ -)"
        ));
    }
    Ok(())
}

/// The id of a line without one: the first input's stem and a hash of the inputs as written.
pub fn default_id(inputs: &[String]) -> String {
    let first = Path::new(&inputs[0]);
    let stem = first
        .file_stem()
        .or_else(|| first.file_name())
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut safe: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                c
            } else {
                '_'
            }
        })
        .take(48)
        .collect();
    if !safe.starts_with(|c: char| c.is_ascii_alphanumeric()) {
        safe.insert(0, 'd');
    }
    let hash = super::stable_hash(inputs.join("\n").as_bytes());
    format!("{safe}-{:08x}", hash >> 32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_ids_are_safe_and_stable() {
        let a = default_id(&["videos/drive 1.mp4".into()]);
        assert!(a.starts_with("drive_1-"), "{a}");
        assert!(check_id(&a).is_ok());
        assert_eq!(a, default_id(&["videos/drive 1.mp4".into()]));
        assert_ne!(a, default_id(&["other/drive 1.mp4".into()]));
        let b = default_id(&[".hidden/".into()]);
        assert!(check_id(&b).is_ok(), "{b}");
    }

    #[test]
    fn ids_that_are_not_folder_names_are_refused() {
        for bad in ["", "../x", ".x", "_tasks", "a/b", "a b", &"x".repeat(101)] {
            assert!(check_id(bad).is_err(), "{bad:?}");
        }
        assert!(check_id("drive-001.a_b").is_ok());
    }
}
