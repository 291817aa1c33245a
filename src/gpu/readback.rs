//! Read-back from the device through one persistent staging buffer.
//!
//! The protocol, in one place: copies into the staging buffer are encoded in the same
//! submission as the work that produced the data ([`Readback::copy`]); right after that
//! submission, [`Readback::request`] asks for the map; [`Readback::read`] waits for exactly that
//! submission (not for everything queued after it), hands the mapped bytes to a closure and
//! unmaps. The staging buffer is allocated once and reused for every frame.

use std::sync::mpsc::{channel, Receiver};

use super::{GpuContext, GpuError};

type MapResult = Result<(), wgpu::BufferAsyncError>;

pub struct Readback {
    buffer: wgpu::Buffer,
    pending: Option<(wgpu::SubmissionIndex, Receiver<MapResult>)>,
}

impl std::fmt::Debug for Readback {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Readback")
            .field("size", &self.buffer.size())
            .field("pending", &self.pending.is_some())
            .finish()
    }
}

impl Readback {
    /// A MAP_READ buffer of `size` bytes (at least 4).
    pub fn new(ctx: &GpuContext, label: &str, size: u64) -> Self {
        let buffer = ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: size.max(4).next_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT),
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Self {
            buffer,
            pending: None,
        }
    }

    pub fn size(&self) -> u64 {
        self.buffer.size()
    }

    /// Encodes a copy of `len` bytes of `src` (from `src_offset`) to `dst_offset` of the staging
    /// buffer. Offsets and lengths are multiples of 4.
    pub fn copy(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        src: &wgpu::Buffer,
        src_offset: u64,
        dst_offset: u64,
        len: u64,
    ) {
        encoder.copy_buffer_to_buffer(src, src_offset, &self.buffer, dst_offset, len);
    }

    /// Asks for the map once `submission` (which holds the copies) has run.
    pub fn request(&mut self, submission: wgpu::SubmissionIndex) {
        let (tx, rx) = channel();
        self.buffer
            .slice(..)
            .map_async(wgpu::MapMode::Read, move |r| {
                let _ = tx.send(r);
            });
        self.pending = Some((submission, rx));
    }

    pub fn is_pending(&self) -> bool {
        self.pending.is_some()
    }

    /// Waits for the requested submission, then lets `f` read the mapped bytes. A readback
    /// that was never requested reads as an error rather than stale bytes.
    pub fn read<T>(&mut self, ctx: &GpuContext, f: impl FnOnce(&[u8]) -> T) -> Result<T, GpuError> {
        let (submission, rx) = self.pending.take().ok_or(GpuError::MapAbandoned)?;
        ctx.wait_for(Some(submission))?;
        rx.recv().map_err(|_| GpuError::MapAbandoned)??;
        let value = match self.buffer.slice(..).get_mapped_range() {
            Ok(view) => Ok(f(&view)),
            Err(e) => Err(GpuError::from(e)),
        };
        self.buffer.unmap();
        value
    }
}
