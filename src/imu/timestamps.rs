//! Frame timestamps, seconds, in frame order: from a video's presentation times (ffprobe), from
//! a frame rate, or from a text file with one time per line. They are returned as given; the
//! [`ImuTimeline`](super::ImuTimeline) applies the policy for times that go backwards.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::Command;

use crate::error::{Error, Result};

/// The time of frame `index` at `fps` frames per second, starting at 0.
pub fn fps_time(fps: f64, index: u64) -> Result<f64> {
    check_fps(fps)?;
    Ok(index as f64 / fps)
}

/// The times of `frames` frames at `fps` frames per second, starting at 0.
pub fn from_fps(fps: f64, frames: usize) -> Result<Vec<f64>> {
    check_fps(fps)?;
    Ok((0..frames).map(|k| k as f64 / fps).collect())
}

fn check_fps(fps: f64) -> Result<()> {
    if fps.is_finite() && fps > 0.0 {
        Ok(())
    } else {
        Err(Error::param(
            "fps",
            format!("{fps}: must be a positive number"),
        ))
    }
}

/// Reads a timestamps file: one time in seconds a line (blank lines and `#` comments skipped);
/// a line that is not a finite number names its line.
pub fn read_file(path: &Path) -> Result<Vec<f64>> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let times = parse_lines(BufReader::new(file), path)?;
    if times.is_empty() {
        return Err(Error::param(
            "timestamps file",
            format!("{} holds no times", path.display()),
        ));
    }
    Ok(times)
}

fn parse_lines(reader: impl BufRead, path: &Path) -> Result<Vec<f64>> {
    let mut out = Vec::new();
    for (k, line) in reader.lines().enumerate() {
        let line = line.map_err(|e| Error::io(path, e))?;
        let text = line.trim();
        if text.is_empty() || text.starts_with('#') {
            continue;
        }
        let t: f64 = text.parse().map_err(|e| Error::InputLine {
            path: path.to_path_buf(),
            line: k + 1,
            reason: format!("{text:?} is not a time in seconds"),
            source: Some(Box::new(e)),
        })?;
        if !t.is_finite() {
            return Err(Error::input_line(
                path,
                k + 1,
                format!("{text} is not finite"),
            ));
        }
        out.push(t);
    }
    Ok(out)
}

/// The presentation time of every frame of a video's first video stream, in decoding output
/// order, through `ffprobe -select_streams v:0 -show_entries frame=best_effort_timestamp_time`
/// (the frame's pts, or ffmpeg's best guess when a frame has none).
pub fn from_video(path: &Path) -> Result<Vec<f64>> {
    std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    let out = Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-select_streams",
            "v:0",
            "-show_entries",
            "frame=best_effort_timestamp_time",
            "-of",
            "csv=p=0",
        ])
        .arg(path)
        .output()
        .map_err(|_| Error::Video {
            path: path.to_path_buf(),
            reason: "cannot start ffprobe (install ffmpeg)".into(),
        })?;
    if !out.status.success() {
        let why = String::from_utf8_lossy(&out.stderr);
        return Err(Error::Video {
            path: path.to_path_buf(),
            reason: format!("ffprobe failed: {}", why.trim()),
        });
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let mut times = Vec::new();
    // One frame a line; ffprobe may add a trailing comma or empty lines for side data.
    for line in text.lines() {
        let field = line.split(',').next().unwrap_or("").trim();
        if field.is_empty() {
            continue;
        }
        let t: f64 = field.parse().map_err(|_| Error::Video {
            path: path.to_path_buf(),
            reason: format!("frame {} has no timestamp ({field:?})", times.len()),
        })?;
        times.push(t);
    }
    if times.is_empty() {
        return Err(Error::Video {
            path: path.to_path_buf(),
            reason: "no video frames".into(),
        });
    }
    Ok(times)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_line_names_the_file_and_line() {
        let text = "0.0\n# comment\n\n0.04\nabc\n";
        let e = parse_lines(text.as_bytes(), Path::new("ts.txt")).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("ts.txt, line 5") && msg.contains("abc"),
            "{msg}"
        );
        let ok = parse_lines("0.0\n# c\n0.04\n".as_bytes(), Path::new("ts.txt")).unwrap();
        assert_eq!(ok, vec![0.0, 0.04]);
    }

    #[test]
    fn fps_times() {
        assert_eq!(from_fps(25.0, 3).unwrap(), vec![0.0, 0.04, 0.08]);
        assert!(from_fps(0.0, 3).is_err() && fps_time(f64::NAN, 1).is_err());
    }
}
