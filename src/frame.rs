//! Host-side images: 8-bit single channel and RGBA, tightly packed rows, plus file I/O.
//!
//! Channel order is RGBA in memory whatever the file held; the gray stage applies OpenCV's
//! BT.601 weights to the named channels, so results equal `cvtColor(BGR2GRAY)` of the same file.

use std::path::Path;

use crate::error::{Error, Result};

/// Largest side accepted for any image or output size (the GPU's usual 2D texture limit).
pub const MAX_SIDE: u32 = 16384;

/// Checks a width/height pair for use as an image or output size.
pub fn check_size(width: u32, height: u32) -> Result<()> {
    if width == 0 || height == 0 {
        return Err(Error::InvalidSize {
            width,
            height,
            reason: "zero-size image",
        });
    }
    if width > MAX_SIDE || height > MAX_SIDE {
        return Err(Error::InvalidSize {
            width,
            height,
            reason: "a side exceeds 16384 pixels",
        });
    }
    Ok(())
}

/// 8-bit single-channel image, row-major, `width` bytes per row.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Gray8 {
    pub width: u32,
    pub height: u32,
    pub data: Vec<u8>,
}

/// 8-bit RGBA image, row-major, `4 * width` bytes per row.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Rgba8 {
    pub width: u32,
    pub height: u32,
    pub data: Vec<u8>,
}

impl Gray8 {
    /// A valid size and `width * height` bytes: what [`Gray8::from_vec`] checks, and what every
    /// library entry point checks again on an image whose public fields were set by hand, so a
    /// bad image is an error, never a panic.
    pub fn check(&self) -> Result<()> {
        check_size(self.width, self.height)?;
        let expected = self.width as usize * self.height as usize;
        if self.data.len() != expected {
            return Err(Error::param(
                "image data",
                format!(
                    "{} bytes for a {}x{} gray image (expected {expected})",
                    self.data.len(),
                    self.width,
                    self.height
                ),
            ));
        }
        Ok(())
    }

    pub fn new(width: u32, height: u32) -> Result<Self> {
        check_size(width, height)?;
        Ok(Self {
            width,
            height,
            data: vec![0; width as usize * height as usize],
        })
    }

    pub fn from_vec(width: u32, height: u32, data: Vec<u8>) -> Result<Self> {
        let img = Self {
            width,
            height,
            data,
        };
        img.check()?;
        Ok(img)
    }

    #[inline]
    pub fn get(&self, x: u32, y: u32) -> u8 {
        self.data[y as usize * self.width as usize + x as usize]
    }

    pub fn row(&self, y: u32) -> &[u8] {
        let w = self.width as usize;
        &self.data[y as usize * w..(y as usize + 1) * w]
    }

    /// Loads any supported file and converts it to gray with OpenCV's weights
    /// (a single-channel file is taken as it is).
    pub fn load(path: &Path) -> Result<Self> {
        let decoded = decode(path)?;
        match decoded {
            image::DynamicImage::ImageLuma8(g) => {
                let (w, h) = g.dimensions();
                Gray8::from_vec(w, h, g.into_raw())
            }
            other => {
                let rgba = rgba_from_dynamic(other)?;
                let data = rgba
                    .data
                    .chunks_exact(4)
                    .map(|p| crate::luma::luma(p[0], p[1], p[2]))
                    .collect();
                Gray8::from_vec(rgba.width, rgba.height, data)
            }
        }
    }

    /// Encodes by the file's extension (PNG or JPEG) and writes atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        save_image(
            path,
            &self.data,
            self.width,
            self.height,
            image::ExtendedColorType::L8,
        )
    }
}

impl Rgba8 {
    /// A valid size and `4 * width * height` bytes (see [`Gray8::check`]).
    pub fn check(&self) -> Result<()> {
        check_size(self.width, self.height)?;
        let expected = 4 * self.width as usize * self.height as usize;
        if self.data.len() != expected {
            return Err(Error::param(
                "image data",
                format!(
                    "{} bytes for a {}x{} RGBA image (expected {expected})",
                    self.data.len(),
                    self.width,
                    self.height
                ),
            ));
        }
        Ok(())
    }

    /// A transparent black image.
    pub fn new(width: u32, height: u32) -> Result<Self> {
        check_size(width, height)?;
        Ok(Self {
            width,
            height,
            data: vec![0; 4 * width as usize * height as usize],
        })
    }

    pub fn from_vec(width: u32, height: u32, data: Vec<u8>) -> Result<Self> {
        let img = Self {
            width,
            height,
            data,
        };
        img.check()?;
        Ok(img)
    }

    pub fn load(path: &Path) -> Result<Self> {
        rgba_from_dynamic(decode(path)?)
    }

    /// Encodes by the file's extension and writes atomically (JPEG cannot hold alpha: use
    /// [`save_rgb`](Self::save_rgb)).
    pub fn save(&self, path: &Path) -> Result<()> {
        save_image(
            path,
            &self.data,
            self.width,
            self.height,
            image::ExtendedColorType::Rgba8,
        )
    }

    /// Saves as RGB (drops alpha), the usual form for photos and overlays.
    pub fn save_rgb(&self, path: &Path) -> Result<()> {
        let rgb: Vec<u8> = self
            .data
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect();
        save_image(
            path,
            &rgb,
            self.width,
            self.height,
            image::ExtendedColorType::Rgb8,
        )
    }

    /// Gray image expanded to RGBA (for drawing overlays on it).
    pub fn from_gray(gray: &Gray8) -> Self {
        let data = gray.data.iter().flat_map(|&v| [v, v, v, 255]).collect();
        Self {
            width: gray.width,
            height: gray.height,
            data,
        }
    }
}

/// Encodes `data` in the format the extension names and writes it with
/// [`crate::json::write_atomic`], so a reader never sees half an image.
fn save_image(
    path: &Path,
    data: &[u8],
    width: u32,
    height: u32,
    color: image::ExtendedColorType,
) -> Result<()> {
    let encode_error = |reason: String| Error::ImageEncode {
        path: path.to_path_buf(),
        reason,
    };
    let expected = color.bits_per_pixel() as usize / 8 * width as usize * height as usize;
    if data.len() != expected {
        return Err(Error::param(
            "image data",
            format!(
                "{} bytes for a {width}x{height} image (expected {expected})",
                data.len()
            ),
        ));
    }
    let format = image::ImageFormat::from_path(path).map_err(|e| encode_error(e.to_string()))?;
    let mut encoded = std::io::Cursor::new(Vec::new());
    image::write_buffer_with_format(&mut encoded, data, width, height, color, format)
        .map_err(|e| encode_error(e.to_string()))?;
    crate::json::write_atomic(path, encoded.get_ref())
}

/// Largest image file read: a frame of [`MAX_SIDE`]² RGBA pixels stored uncompressed, plus
/// headroom for container overhead. Anything larger cannot be a valid frame.
pub const MAX_FILE_BYTES: u64 = 4 * (MAX_SIDE as u64) * (MAX_SIDE as u64) + (64 << 20);

/// Decoder limits sized to the largest allowed frame: the decoder refuses (rather than
/// allocates) anything beyond [`MAX_SIDE`] a side or one RGBA frame of that size.
pub fn decoder_limits() -> image::Limits {
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_SIDE);
    limits.max_image_height = Some(MAX_SIDE);
    limits.max_alloc = Some(4 * (MAX_SIDE as u64) * (MAX_SIDE as u64));
    limits
}

fn decode(path: &Path) -> Result<image::DynamicImage> {
    use std::io::Read;
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let len = file.metadata().map_err(|e| Error::io(path, e))?.len();
    if len > MAX_FILE_BYTES {
        return Err(decode_error(
            path,
            format!("{len} bytes: larger than any frame of at most {MAX_SIDE}x{MAX_SIDE} pixels"),
        ));
    }
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    decode_bytes(&bytes, path)
}

/// Decodes an encoded PNG or JPEG held in memory (`path` names it in errors). The size is read
/// from the header and refused before any pixel is allocated; the stream must be complete
/// (PNG: every chunk's CRC and the IEND chunk; JPEG: an end-of-image marker after the last
/// scan), so a truncated or corrupt file is an error, never a partly gray image.
pub fn decode_bytes(bytes: &[u8], path: &Path) -> Result<image::DynamicImage> {
    let format = image::guess_format(bytes)
        .map_err(|_| decode_error(path, "not a PNG or JPEG file (unknown signature)".into()))?;
    fn reader(b: &[u8], f: image::ImageFormat) -> image::ImageReader<std::io::Cursor<&[u8]>> {
        image::ImageReader::with_format(std::io::Cursor::new(b), f)
    }
    let (width, height) =
        reader(bytes, format)
            .into_dimensions()
            .map_err(|source| Error::ImageDecoder {
                path: path.to_path_buf(),
                source: Box::new(source),
            })?;
    check_header_size(path, width, height)?;
    match format {
        image::ImageFormat::Png => check_png_stream(bytes, path, width, height)?,
        image::ImageFormat::Jpeg => check_jpeg_stream(bytes, path, width, height)?,
        other => {
            return Err(decode_error(
                path,
                format!("{other:?} images are not supported (PNG or JPEG only)"),
            ))
        }
    }
    let mut r = reader(bytes, format);
    r.limits(decoder_limits());
    let img = r.decode().map_err(|source| Error::ImageDecoder {
        path: path.to_path_buf(),
        source: Box::new(source),
    })?;
    if (img.width(), img.height()) != (width, height) {
        return Err(decode_error(
            path,
            format!(
                "decoded {}x{} but the header says {width}x{height}",
                img.width(),
                img.height()
            ),
        ));
    }
    Ok(img)
}

fn check_header_size(path: &Path, width: u32, height: u32) -> Result<()> {
    if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
        return Err(Error::ImageTooLarge {
            path: path.to_path_buf(),
            width,
            height,
            max_side: MAX_SIDE,
        });
    }
    Ok(())
}

fn decode_error(path: &Path, reason: String) -> Error {
    Error::ImageDecode {
        path: path.to_path_buf(),
        reason,
    }
}

/// CRC-32 (ISO-HDLC, PNG's), one table lookup per byte.
fn crc32(chunks: &[&[u8]]) -> u32 {
    static TABLE: std::sync::OnceLock<[u32; 256]> = std::sync::OnceLock::new();
    let table = TABLE.get_or_init(|| {
        let mut t = [0u32; 256];
        for (n, e) in t.iter_mut().enumerate() {
            let mut c = n as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xEDB8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
            *e = c;
        }
        t
    });
    let mut c = !0u32;
    for bytes in chunks {
        for &b in *bytes {
            c = table[((c ^ b as u32) & 0xFF) as usize] ^ (c >> 8);
        }
    }
    !c
}

/// Deflate's largest expansion: a 258-byte copy coded in two bits.
const DEFLATE_MAX_RATIO: u64 = 1032;

/// Walks the PNG chunks: each must fit in the file and carry a correct CRC, the stream must
/// end with IEND (a file cut short loses it), and the image data must be large enough to
/// inflate to the declared size (deflate expands at most 1032 times), so a header claiming
/// more pixels than the data could hold is refused before the decoder allocates them.
fn check_png_stream(bytes: &[u8], path: &Path, width: u32, height: u32) -> Result<()> {
    const SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";
    if !bytes.starts_with(SIGNATURE) {
        return Err(decode_error(path, "missing PNG signature".into()));
    }
    let mut at = SIGNATURE.len();
    let mut idat_bytes = 0u64;
    loop {
        let Some(head) = bytes.get(at..at + 8) else {
            return Err(decode_error(
                path,
                format!("PNG stream ends at byte {at} without an IEND chunk (file truncated?)"),
            ));
        };
        let len = u32::from_be_bytes([head[0], head[1], head[2], head[3]]) as usize;
        let kind = &head[4..8];
        let name = String::from_utf8_lossy(kind).into_owned();
        let data_end = at.checked_add(8 + len).filter(|&e| e <= bytes.len());
        let Some(crc_bytes) = data_end.and_then(|e| bytes.get(e..e + 4)) else {
            return Err(decode_error(
                path,
                format!("PNG chunk {name:?} at byte {at} runs past the end of the file (file truncated?)"),
            ));
        };
        let data = &bytes[at + 8..at + 8 + len];
        let stored = u32::from_be_bytes([crc_bytes[0], crc_bytes[1], crc_bytes[2], crc_bytes[3]]);
        if crc32(&[kind, data]) != stored {
            return Err(decode_error(
                path,
                format!("PNG chunk {name:?} at byte {at} has a wrong CRC (file corrupt)"),
            ));
        }
        if kind == b"IDAT" {
            idat_bytes += len as u64;
        }
        if kind == b"IEND" {
            // At least one byte a row (the filter byte) and a pixel a byte.
            let least = height as u64 * (1 + width as u64);
            if idat_bytes.saturating_mul(DEFLATE_MAX_RATIO) + DEFLATE_MAX_RATIO < least {
                return Err(decode_error(
                    path,
                    format!(
                        "{idat_bytes} bytes of image data cannot hold {width}x{height} pixels (truncated, or a corrupt header)"
                    ),
                ));
            }
            return Ok(());
        }
        at += 12 + len;
    }
}

/// A JPEG's entropy-coded data cannot hold a marker (0xFF is stuffed), so the last
/// start-of-scan marker belongs to the main image's last scan; a complete file has an
/// end-of-image marker after it. Huffman coding spends at least one bit on each 8x8 luma
/// block's DC term, so a file holds at least width x height / 512 bytes; a header claiming
/// more pixels is refused before the decoder allocates them.
fn check_jpeg_stream(bytes: &[u8], path: &Path, width: u32, height: u32) -> Result<()> {
    let pixels = width as u64 * height as u64;
    if pixels > 512 * bytes.len() as u64 {
        return Err(decode_error(
            path,
            format!(
                "{} bytes cannot hold {width}x{height} pixels (truncated, or a corrupt header)",
                bytes.len()
            ),
        ));
    }
    let last_scan = bytes.windows(2).rposition(|w| w == [0xFF, 0xDA]);
    let Some(sos) = last_scan else {
        return Err(decode_error(path, "JPEG stream holds no scan".into()));
    };
    if !bytes[sos..].windows(2).any(|w| w == [0xFF, 0xD9]) {
        return Err(decode_error(
            path,
            "JPEG stream has no end-of-image marker after its last scan (file truncated?)".into(),
        ));
    }
    Ok(())
}

fn rgba_from_dynamic(img: image::DynamicImage) -> Result<Rgba8> {
    let rgba = img.to_rgba8();
    let (w, h) = rgba.dimensions();
    Rgba8::from_vec(w, h, rgba.into_raw())
}
