//! A frame's way onto the device. Where the device shares the host's memory (a CPU adapter such
//! as lavapipe, or an integrated GPU) and offers wgpu's `MAPPABLE_PRIMARY_BUFFERS`, the frame is
//! written into the storage buffer the kernels read, mapped between frames: one copy of the
//! frame instead of two (`Queue::write_buffer` copies it into a staging buffer, and the device
//! copies that into the storage buffer). On lavapipe that was about 0.3 ms of the 1280x720
//! frame's 17 (alternating runs, 2026-12-22). Elsewhere (a discrete GPU, where a mappable
//! buffer would live in host memory the kernels read slowly) the queue's staging is used.

use std::sync::mpsc::channel;

use super::{GpuContext, GpuError, GpuImage, PixelFormat};

/// An image the host writes every frame (the frame pipeline's input).
#[derive(Debug)]
pub struct UploadImage {
    image: GpuImage,
    /// Whether the buffer itself is mapped for each write (see the module's doc).
    direct: bool,
}

impl UploadImage {
    pub fn new(
        ctx: &GpuContext,
        label: &str,
        format: PixelFormat,
        width: u32,
        height: u32,
    ) -> Result<Self, GpuError> {
        let direct = ctx.maps_storage;
        let extra = if direct {
            wgpu::BufferUsages::MAP_WRITE
        } else {
            wgpu::BufferUsages::empty()
        };
        let image = GpuImage::new_with(ctx, label, format, width, height, extra)?;
        Ok(Self { image, direct })
    }

    pub fn image(&self) -> &GpuImage {
        &self.image
    }

    /// Whether writes go straight into the storage buffer.
    pub fn is_direct(&self) -> bool {
        self.direct
    }

    /// Writes `bytes` (at most the image's bytes, a multiple of 4 long) from the buffer's start,
    /// for the next submission. The caller has waited for every submission that read the
    /// buffer (a frame pipeline slot collects its last frame first): the map is then granted
    /// on the next poll, without a wait.
    pub fn write(&self, ctx: &GpuContext, bytes: &[u8]) -> Result<(), GpuError> {
        let len = bytes.len() as u64;
        debug_assert!(
            len <= self.image.buffer.size() && len.is_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT)
        );
        if !self.direct {
            ctx.queue.write_buffer(&self.image.buffer, 0, bytes);
            return Ok(());
        }
        let slice = self.image.buffer.slice(..len);
        let (tx, rx) = channel();
        slice.map_async(wgpu::MapMode::Write, move |r| {
            let _ = tx.send(r);
        });
        ctx.device.poll(wgpu::PollType::Poll)?;
        let mapped = match rx.try_recv() {
            Ok(r) => r,
            // Not granted yet (some submission still reads the buffer): wait for the device.
            Err(_) => {
                ctx.wait()?;
                rx.recv().map_err(|_| GpuError::MapAbandoned)?
            }
        };
        mapped?;
        let written = match slice.get_mapped_range_mut() {
            Ok(mut view) => {
                view.copy_from_slice(bytes);
                Ok(())
            }
            Err(e) => Err(GpuError::from(e)),
        };
        self.image.buffer.unmap();
        written
    }
}
