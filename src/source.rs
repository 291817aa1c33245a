//! Frame sources for batch runs: image files, folders of images, and videos (decoded by an
//! `ffmpeg` child process and streamed one frame at a time, so memory stays bounded however
//! long the drive is).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};

use crate::error::{Error, Result};
use crate::frame::{check_size, Rgba8};

const IMAGE_EXTENSIONS: &[&str] = &["png", "jpg", "jpeg", "bmp", "tif", "tiff"];
const VIDEO_EXTENSIONS: &[&str] = &["mp4", "mov", "mkv", "avi", "webm", "m4v", "h264", "hevc"];

/// One decoded frame and where it came from.
#[derive(Debug)]
pub struct SourceFrame {
    pub index: u64,
    pub name: String,
    pub image: Rgba8,
}

/// A frame that could not be read: the batch records it and goes on.
#[derive(Debug)]
pub struct FrameFailure {
    pub index: u64,
    pub name: String,
    pub error: Error,
}

#[derive(Debug)]
enum Item {
    Image(PathBuf),
    Video(PathBuf),
}

/// Streams frames from a list of paths in order.
#[derive(Debug)]
pub struct FrameSource {
    items: std::vec::IntoIter<Item>,
    video: Option<VideoReader>,
    next_index: u64,
}

impl FrameSource {
    /// Expands folders (their image files, sorted by name) and checks every path exists.
    pub fn open(paths: &[PathBuf]) -> Result<Self> {
        let mut items = Vec::new();
        for path in paths {
            if path.is_dir() {
                let mut files: Vec<PathBuf> = std::fs::read_dir(path)
                    .map_err(|e| Error::io(path, e))?
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| has_extension(p, IMAGE_EXTENSIONS))
                    .collect();
                files.sort();
                if files.is_empty() {
                    return Err(Error::param(
                        "input",
                        format!("folder {} holds no images", path.display()),
                    ));
                }
                items.extend(files.into_iter().map(Item::Image));
            } else if !path.exists() {
                return Err(Error::io(
                    path,
                    std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
                ));
            } else if has_extension(path, VIDEO_EXTENSIONS) {
                items.push(Item::Video(path.clone()));
            } else {
                items.push(Item::Image(path.clone()));
            }
        }
        Ok(Self {
            items: items.into_iter(),
            video: None,
            next_index: 0,
        })
    }
}

impl Iterator for FrameSource {
    type Item = std::result::Result<SourceFrame, FrameFailure>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(video) = &mut self.video {
                let index = self.next_index;
                match video.next_frame() {
                    Ok(Some(image)) => {
                        self.next_index += 1;
                        let name = format!("{}#{}", video.path.display(), video.frames_read - 1);
                        return Some(Ok(SourceFrame { index, name, image }));
                    }
                    Ok(None) => {
                        // The stream is over: a short or failed decode is one more failure.
                        let ended = self.video.take().map(VideoReader::finish);
                        if let Some(Err(error)) = ended {
                            self.next_index += 1;
                            return Some(Err(FrameFailure {
                                index,
                                name: error.0,
                                error: error.1,
                            }));
                        }
                    }
                    Err(error) => {
                        let name = video.path.display().to_string();
                        self.video = None;
                        self.next_index += 1;
                        return Some(Err(FrameFailure { index, name, error }));
                    }
                }
            }
            match self.items.next()? {
                Item::Image(path) => {
                    let index = self.next_index;
                    self.next_index += 1;
                    let name = path.display().to_string();
                    return Some(match Rgba8::load(&path) {
                        Ok(image) => Ok(SourceFrame { index, name, image }),
                        Err(error) => Err(FrameFailure { index, name, error }),
                    });
                }
                Item::Video(path) => match VideoReader::open(&path) {
                    Ok(v) => self.video = Some(v),
                    Err(error) => {
                        let index = self.next_index;
                        self.next_index += 1;
                        let name = path.display().to_string();
                        return Some(Err(FrameFailure { index, name, error }));
                    }
                },
            }
        }
    }
}

fn has_extension(path: &Path, list: &[&str]) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| list.iter().any(|x| x.eq_ignore_ascii_case(e)))
}

/// Most of ffmpeg's error output kept for a failure message (the rest is read and dropped,
/// so the pipe never fills and stalls the decoder).
const STDERR_KEPT_BYTES: usize = 4096;

/// Raw RGBA frames from `ffmpeg`, one at a time. ffmpeg's error output is collected on a
/// thread; when the stream ends its exit status, its errors and the frame count the container
/// announced decide whether the video was read whole.
#[derive(Debug)]
struct VideoReader {
    path: PathBuf,
    child: Child,
    stdout: ChildStdout,
    stderr: Option<std::thread::JoinHandle<String>>,
    width: u32,
    height: u32,
    /// Frames the container announces (ffprobe's nb_frames), when it says.
    expected_frames: Option<u64>,
    frames_read: u64,
}

impl VideoReader {
    fn open(path: &Path) -> Result<Self> {
        let probe = probe(path)?;
        let mut child = Command::new("ffmpeg")
            .args(["-v", "error", "-nostdin", "-i"])
            .arg(path)
            .args(["-f", "rawvideo", "-pix_fmt", "rgba", "-"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| video_error(path, format!("cannot start ffmpeg: {e}")))?;
        let stdout = child
            .stdout
            .take()
            .ok_or_else(|| video_error(path, "ffmpeg gave no output pipe".into()))?;
        let stderr = child.stderr.take().map(keep_stderr);
        Ok(Self {
            path: path.to_path_buf(),
            child,
            stdout,
            stderr,
            width: probe.width,
            height: probe.height,
            expected_frames: probe.frames,
            frames_read: 0,
        })
    }

    fn next_frame(&mut self) -> Result<Option<Rgba8>> {
        let len = 4 * self.width as usize * self.height as usize;
        let mut buf = vec![0u8; len];
        let mut filled = 0;
        while filled < len {
            match self.stdout.read(&mut buf[filled..]) {
                Ok(0) => break,
                Ok(n) => filled += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(Error::io(&self.path, e)),
            }
        }
        if filled == 0 {
            return Ok(None);
        }
        if filled < len {
            return Err(video_error(
                &self.path,
                format!(
                    "truncated frame {} ({filled} of {len} bytes)",
                    self.frames_read
                ),
            ));
        }
        self.frames_read += 1;
        Rgba8::from_vec(self.width, self.height, buf).map(Some)
    }

    /// After the last frame: waits for ffmpeg and says whether the stream was read whole. On
    /// failure returns the name of the first missing frame and the reason (ffmpeg's errors,
    /// its exit status, or fewer frames than the container announced).
    fn finish(mut self) -> std::result::Result<(), (String, Error)> {
        let status = self.child.wait();
        let errors = self
            .stderr
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default();
        let mut problems = Vec::new();
        match status {
            Ok(s) if s.success() => {}
            Ok(s) => problems.push(format!("ffmpeg exited with {s}")),
            Err(e) => problems.push(format!("cannot wait for ffmpeg: {e}")),
        }
        if let Some(expected) = self.expected_frames {
            if self.frames_read < expected {
                problems.push(format!(
                    "stream ended after {} of {expected} frames",
                    self.frames_read
                ));
            }
        }
        if !errors.is_empty() {
            problems.push(format!("ffmpeg reported: {errors}"));
        }
        if problems.is_empty() {
            return Ok(());
        }
        let name = format!("{}#{}", self.path.display(), self.frames_read);
        let reason = format!(
            "decoding stopped or failed after frame {}: {}",
            self.frames_read,
            problems.join("; ")
        );
        Err((name, video_error(&self.path, reason)))
    }
}

impl Drop for VideoReader {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        if let Some(t) = self.stderr.take() {
            let _ = t.join();
        }
    }
}

/// Reads an ffmpeg child's stderr on its own thread (so a chatty child never blocks on a full
/// pipe), keeping the first `STDERR_KEPT_BYTES` for the error message.
pub(crate) fn keep_stderr(mut pipe: std::process::ChildStderr) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let mut kept = Vec::new();
        let mut buf = [0u8; 4096];
        loop {
            match pipe.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => {
                    let room = STDERR_KEPT_BYTES.saturating_sub(kept.len());
                    kept.extend_from_slice(&buf[..n.min(room)]);
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(_) => break,
            }
        }
        String::from_utf8_lossy(&kept).trim().to_string()
    })
}

fn video_error(path: &Path, reason: String) -> Error {
    Error::Video {
        path: path.to_path_buf(),
        reason,
    }
}

struct Probe {
    width: u32,
    height: u32,
    frames: Option<u64>,
}

fn probe(path: &Path) -> Result<Probe> {
    let out = Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-select_streams",
            "v:0",
            "-show_entries",
            "stream=width,height,nb_frames",
            "-of",
            "default=noprint_wrappers=1",
        ])
        .arg(path)
        .output()
        .map_err(|e| video_error(path, format!("cannot start ffprobe (install ffmpeg): {e}")))?;
    let text = String::from_utf8_lossy(&out.stdout);
    let field = |key: &str| {
        text.lines()
            .find_map(|l| l.trim().strip_prefix(key)?.strip_prefix('='))
            .map(str::trim)
    };
    let (Some(w), Some(h)) = (field("width"), field("height")) else {
        let err = String::from_utf8_lossy(&out.stderr);
        let err = err.trim();
        return Err(video_error(
            path,
            if err.is_empty() {
                "no video stream".to_string()
            } else {
                format!("no video stream ({err})")
            },
        ));
    };
    let w: u32 = w
        .parse()
        .map_err(|_| video_error(path, format!("bad width {w:?}")))?;
    let h: u32 = h
        .parse()
        .map_err(|_| video_error(path, format!("bad height {h:?}")))?;
    check_size(w, h)?;
    Ok(Probe {
        width: w,
        height: h,
        frames: field("nb_frames").and_then(|n| n.parse().ok()),
    })
}
