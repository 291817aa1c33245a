//! `--video-out`: overlay frames encoded to a video by an `ffmpeg` child process. Raw RGBA
//! frames go to its stdin; its error output is collected on a thread (so the pipe never fills
//! and stalls the encoder), and its exit status and errors decide whether the file is whole.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, Stdio};

use crate::error::{Error, Result};
use crate::frame::Rgba8;

/// An ffmpeg encoder fed one frame at a time: H.264 (yuv420p, odd sizes padded to even) in the
/// container the file's extension names.
#[derive(Debug)]
pub struct VideoWriter {
    path: PathBuf,
    child: Child,
    stdin: Option<ChildStdin>,
    stderr: Option<std::thread::JoinHandle<String>>,
    width: u32,
    height: u32,
    frames: u64,
}

impl VideoWriter {
    /// Starts ffmpeg writing `path` from `width`x`height` frames at `fps`. A missing ffmpeg is
    /// an [`Error::Program`] naming it.
    pub fn create(path: &Path, width: u32, height: u32, fps: f64) -> Result<Self> {
        Self::with_program("ffmpeg", path, width, height, fps)
    }

    /// [`create`](Self::create) with another ffmpeg binary (a path, or a name on `PATH`).
    pub fn with_program(
        program: &'static str,
        path: &Path,
        width: u32,
        height: u32,
        fps: f64,
    ) -> Result<Self> {
        crate::frame::check_size(width, height)?;
        if !(fps.is_finite() && fps > 0.0 && fps <= 1000.0) {
            return Err(Error::param(
                "video frame rate",
                format!("{fps} (must be in (0, 1000])"),
            ));
        }
        let mut child = Command::new(program)
            .args(["-v", "error", "-nostdin", "-y", "-f", "rawvideo"])
            .args(["-pix_fmt", "rgba", "-s", &format!("{width}x{height}")])
            .args(["-r", &format!("{fps}"), "-i", "-"])
            .args(["-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2"])
            .args(["-c:v", "libx264", "-pix_fmt", "yuv420p"])
            .arg(path)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|source| Error::Program {
                program,
                path: path.to_path_buf(),
                source,
            })?;
        let stdin = child.stdin.take();
        let stderr = child.stderr.take().map(crate::source::keep_stderr);
        Ok(Self {
            path: path.to_path_buf(),
            child,
            stdin,
            stderr,
            width,
            height,
            frames: 0,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Frames written so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Encodes one frame (it must have the size the writer was created with). When ffmpeg has
    /// stopped, the error carries its exit status and what it reported.
    pub fn write(&mut self, frame: &Rgba8) -> Result<()> {
        if (frame.width, frame.height) != (self.width, self.height) {
            return Err(Error::SizeMismatch {
                expected_width: self.width,
                expected_height: self.height,
                width: frame.width,
                height: frame.height,
            });
        }
        let Some(stdin) = self.stdin.as_mut() else {
            return Err(self.failure("the encoder's input is closed".into()));
        };
        if let Err(e) = stdin.write_all(&frame.data) {
            // A broken pipe means ffmpeg quit: its own words say why.
            self.stdin = None;
            let status = self.child.wait().ok();
            let errors = self.take_errors();
            return Err(self.failure(format!(
                "ffmpeg stopped taking frames after {} ({e}){}{}",
                self.frames,
                status.map_or(String::new(), |s| format!("; it exited with {s}")),
                if errors.is_empty() {
                    String::new()
                } else {
                    format!("; it reported: {errors}")
                }
            )));
        }
        self.frames += 1;
        Ok(())
    }

    /// Closes the stream and waits for ffmpeg: the frame count when the file is whole, else an
    /// error with ffmpeg's exit status and errors.
    pub fn finish(mut self) -> Result<u64> {
        drop(self.stdin.take());
        let status = self.child.wait();
        let errors = self.take_errors();
        match status {
            Ok(s) if s.success() && errors.is_empty() => Ok(self.frames),
            Ok(s) => Err(self.failure(format!(
                "ffmpeg exited with {s}{}",
                if errors.is_empty() {
                    String::new()
                } else {
                    format!(": {errors}")
                }
            ))),
            Err(e) => Err(Error::write(&self.path, e)),
        }
    }

    fn take_errors(&mut self) -> String {
        self.stderr
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default()
    }

    fn failure(&self, reason: String) -> Error {
        Error::ImageEncode {
            path: self.path.clone(),
            reason,
        }
    }
}

impl Drop for VideoWriter {
    fn drop(&mut self) {
        // Finished writers have been waited for; an abandoned one must not linger.
        drop(self.stdin.take());
        if self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        if let Some(t) = self.stderr.take() {
            let _ = t.join();
        }
    }
}
