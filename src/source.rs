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
                    Ok(None) => self.video = None,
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

/// Raw RGBA frames from `ffmpeg`, one at a time.
#[derive(Debug)]
struct VideoReader {
    path: PathBuf,
    child: Child,
    stdout: ChildStdout,
    width: u32,
    height: u32,
    frames_read: u64,
}

impl VideoReader {
    fn open(path: &Path) -> Result<Self> {
        let (width, height) = probe_size(path)?;
        let mut child = Command::new("ffmpeg")
            .args(["-v", "error", "-nostdin", "-i"])
            .arg(path)
            .args(["-f", "rawvideo", "-pix_fmt", "rgba", "-"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .map_err(|e| video_error(path, format!("cannot start ffmpeg: {e}")))?;
        let stdout = child
            .stdout
            .take()
            .ok_or_else(|| video_error(path, "ffmpeg gave no output pipe".into()))?;
        Ok(Self {
            path: path.to_path_buf(),
            child,
            stdout,
            width,
            height,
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
}

impl Drop for VideoReader {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn video_error(path: &Path, reason: String) -> Error {
    Error::ImageDecode {
        path: path.to_path_buf(),
        reason,
    }
}

fn probe_size(path: &Path) -> Result<(u32, u32)> {
    let out = Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-select_streams",
            "v:0",
            "-show_entries",
            "stream=width,height",
            "-of",
            "csv=p=0:s=x",
        ])
        .arg(path)
        .output()
        .map_err(|e| video_error(path, format!("cannot start ffprobe (install ffmpeg): {e}")))?;
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().next().unwrap_or("").trim();
    let (w, h) = line
        .split_once('x')
        .ok_or_else(|| video_error(path, format!("no video stream ({line:?})")))?;
    let w: u32 = w
        .parse()
        .map_err(|_| video_error(path, format!("bad width {w:?}")))?;
    let h: u32 = h
        .parse()
        .map_err(|_| video_error(path, format!("bad height {h:?}")))?;
    check_size(w, h)?;
    Ok((w, h))
}
