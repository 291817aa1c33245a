//! Frames resident on the GPU.
//!
//! wgpu offers no 8-bit storage textures, so 8-bit images live in storage buffers of `u32`
//! words: gray packs four pixels per word (pixel x in byte x % 4, little-endian), each row
//! padded to a whole word so a row starts on a word and one invocation owns one word (no
//! atomics, no races); RGBA is one word per pixel. Every stage shader sees the same layout.

use std::borrow::Cow;

use wgpu::util::DeviceExt;

use super::{GpuContext, GpuError, Readback};
use crate::frame::{Gray8, Rgba8};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelFormat {
    /// One byte a pixel, four pixels a word.
    Gray8,
    /// Four bytes a pixel (R, G, B, A from the low byte up), one word a pixel.
    Rgba8,
}

impl PixelFormat {
    /// Words per row for a given width.
    pub fn stride_words(self, width: u32) -> u32 {
        match self {
            PixelFormat::Gray8 => width.div_ceil(4),
            PixelFormat::Rgba8 => width,
        }
    }
}

/// An image in a GPU storage buffer.
#[derive(Debug)]
pub struct GpuImage {
    pub buffer: wgpu::Buffer,
    pub width: u32,
    pub height: u32,
    pub format: PixelFormat,
}

/// Image buffers are whole multiples of this (one `vec4<u32>`).
const VECTOR_BYTES: u64 = 16;

pub const STORAGE_USAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE
    .union(wgpu::BufferUsages::COPY_SRC)
    .union(wgpu::BufferUsages::COPY_DST);

impl GpuImage {
    pub fn stride_words(&self) -> u32 {
        self.format.stride_words(self.width)
    }

    pub fn byte_len(format: PixelFormat, width: u32, height: u32) -> u64 {
        format.stride_words(width) as u64 * height as u64 * 4
    }

    /// Bytes a device buffer of the image takes: its data rounded up to whole 16-byte vectors,
    /// so that a shader may read it as `array<vec4<u32>>` (gray.wgsl does) up to its last pixel.
    pub fn buffer_len(format: PixelFormat, width: u32, height: u32) -> u64 {
        Self::byte_len(format, width, height).next_multiple_of(VECTOR_BYTES)
    }

    /// An uninitialised (zeroed) image on the device.
    pub fn new(
        ctx: &GpuContext,
        label: &str,
        format: PixelFormat,
        width: u32,
        height: u32,
    ) -> Result<Self, GpuError> {
        Self::new_with(
            ctx,
            label,
            format,
            width,
            height,
            wgpu::BufferUsages::empty(),
        )
    }

    /// [`Self::new`] with `extra` usages of its buffer (`UploadImage`'s map for writing).
    pub fn new_with(
        ctx: &GpuContext,
        label: &str,
        format: PixelFormat,
        width: u32,
        height: u32,
        extra: wgpu::BufferUsages,
    ) -> Result<Self, GpuError> {
        let size = Self::buffer_len(format, width, height);
        ctx.check_buffer_size("image buffer", size)?;
        let buffer = storage_buffer_with(ctx, label, size, extra);
        Ok(Self {
            buffer,
            width,
            height,
            format,
        })
    }

    pub fn same_shape(&self, other: &GpuImage) -> bool {
        self.width == other.width && self.height == other.height && self.format == other.format
    }

    pub fn upload_gray(ctx: &GpuContext, label: &str, img: &Gray8) -> Result<Self, GpuError> {
        let mut bytes = pack_gray(img);
        bytes.resize(
            Self::buffer_len(PixelFormat::Gray8, img.width, img.height) as usize,
            0,
        );
        ctx.check_buffer_size("image buffer", bytes.len() as u64)?;
        let buffer = ctx
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: &bytes,
                usage: STORAGE_USAGE,
            });
        Ok(Self {
            buffer,
            width: img.width,
            height: img.height,
            format: PixelFormat::Gray8,
        })
    }

    pub fn upload_rgba(ctx: &GpuContext, label: &str, img: &Rgba8) -> Result<Self, GpuError> {
        let size = Self::buffer_len(PixelFormat::Rgba8, img.width, img.height);
        ctx.check_buffer_size("image buffer", size)?;
        // A copy only where the pixels are not whole vectors (width x height not a multiple of 4).
        let contents = if img.data.len() as u64 == size {
            Cow::Borrowed(&img.data[..])
        } else {
            let mut bytes = img.data.clone();
            bytes.resize(size as usize, 0);
            Cow::Owned(bytes)
        };
        let buffer = ctx
            .device
            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some(label),
                contents: &contents,
                usage: STORAGE_USAGE,
            });
        Ok(Self {
            buffer,
            width: img.width,
            height: img.height,
            format: PixelFormat::Rgba8,
        })
    }

    /// Refuses a host image whose format or size differs from this buffer's.
    fn check_host(&self, format: PixelFormat, width: u32, height: u32) -> crate::Result<()> {
        if self.format != format || width != self.width || height != self.height {
            return Err(crate::Error::param(
                "GPU image",
                format!(
                    "a {format:?} {width}x{height} image does not fit a {:?} {}x{} buffer",
                    self.format, self.width, self.height
                ),
            ));
        }
        Ok(())
    }

    /// Overwrites an existing image of the same size (the per-frame upload in batch mode).
    /// Rows that are already whole words go up as they are, without a packed copy.
    pub fn write_gray(&self, ctx: &GpuContext, img: &Gray8) -> crate::Result<()> {
        self.check_host(PixelFormat::Gray8, img.width, img.height)?;
        if img.width.is_multiple_of(4) {
            ctx.queue.write_buffer(&self.buffer, 0, &img.data);
        } else {
            ctx.queue.write_buffer(&self.buffer, 0, &pack_gray(img));
        }
        Ok(())
    }

    pub fn write_rgba(&self, ctx: &GpuContext, img: &Rgba8) -> crate::Result<()> {
        self.check_host(PixelFormat::Rgba8, img.width, img.height)?;
        ctx.queue.write_buffer(&self.buffer, 0, &img.data);
        Ok(())
    }

    pub fn download_gray(&self, ctx: &GpuContext) -> crate::Result<Gray8> {
        self.check_host(PixelFormat::Gray8, self.width, self.height)?;
        let words = read_buffer(ctx, &self.buffer, 0, self.byte_size())?;
        Ok(unpack_gray(&words, self.width, self.height))
    }

    pub fn download_rgba(&self, ctx: &GpuContext) -> crate::Result<Rgba8> {
        self.check_host(PixelFormat::Rgba8, self.width, self.height)?;
        let data = read_buffer(ctx, &self.buffer, 0, self.byte_size())?;
        Ok(Rgba8 {
            width: self.width,
            height: self.height,
            data,
        })
    }

    /// Bytes of the device buffer.
    pub fn byte_size(&self) -> u64 {
        Self::byte_len(self.format, self.width, self.height)
    }
}

/// Gray pixels laid out as the shaders expect: rows padded to whole words.
pub fn pack_gray(img: &Gray8) -> Vec<u8> {
    let w = img.width as usize;
    let stride = PixelFormat::Gray8.stride_words(img.width) as usize * 4;
    if stride == w {
        return img.data.clone();
    }
    let mut out = vec![0u8; stride * img.height as usize];
    for (dst, src) in out.chunks_exact_mut(stride).zip(img.data.chunks_exact(w)) {
        dst[..w].copy_from_slice(src);
    }
    out
}

pub fn unpack_gray(bytes: &[u8], width: u32, height: u32) -> Gray8 {
    let w = width as usize;
    let stride = PixelFormat::Gray8.stride_words(width) as usize * 4;
    let data = if stride == w {
        bytes[..w * height as usize].to_vec()
    } else {
        bytes
            .chunks_exact(stride)
            .take(height as usize)
            .flat_map(|row| row[..w].iter().copied())
            .collect()
    };
    Gray8 {
        width,
        height,
        data,
    }
}

/// Copies `len` bytes from `offset` of a device buffer back to the host, blocking: for one-shot
/// operations and tests. Per-frame work uses a persistent [`Readback`] instead.
pub fn read_buffer(
    ctx: &GpuContext,
    buffer: &wgpu::Buffer,
    offset: u64,
    len: u64,
) -> Result<Vec<u8>, GpuError> {
    let mut readback = Readback::new(ctx, "readback", len);
    let mut encoder = ctx.encoder("readback");
    readback.copy(&mut encoder, buffer, offset, 0, len);
    let submission = ctx.queue.submit([encoder.finish()]);
    readback.request(submission);
    readback.read(ctx, |bytes| bytes.to_vec())
}

/// A storage buffer of `size` bytes (at least one word: wgpu refuses empty bindings), zeroed.
pub fn storage_buffer(ctx: &GpuContext, label: &str, size: u64) -> wgpu::Buffer {
    storage_buffer_with(ctx, label, size, wgpu::BufferUsages::empty())
}

/// [`storage_buffer`] with `extra` usages as well (a uniform binding of it, a map for writing).
pub fn storage_buffer_with(
    ctx: &GpuContext,
    label: &str,
    size: u64,
    extra: wgpu::BufferUsages,
) -> wgpu::Buffer {
    ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(4),
        usage: STORAGE_USAGE | extra,
        mapped_at_creation: false,
    })
}

/// A uniform buffer initialised from a plain-old-data value.
pub fn uniform_buffer<T: bytemuck::Pod>(ctx: &GpuContext, label: &str, value: &T) -> wgpu::Buffer {
    ctx.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: bytemuck::bytes_of(value),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        })
}

/// A bind-group entry for a whole buffer.
pub fn entry(binding: u32, buffer: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry {
        binding,
        resource: buffer.as_entire_binding(),
    }
}

/// The bind group of group 0 of `pipeline` (automatic layout) with whole-buffer entries.
pub fn bind_group(
    ctx: &GpuContext,
    label: &str,
    pipeline: &wgpu::ComputePipeline,
    entries: &[wgpu::BindGroupEntry<'_>],
) -> wgpu::BindGroup {
    ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(label),
        layout: &pipeline.get_bind_group_layout(0),
        entries,
    })
}
