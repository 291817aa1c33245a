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
    pub fn new(width: u32, height: u32) -> Result<Self> {
        check_size(width, height)?;
        Ok(Self {
            width,
            height,
            data: vec![0; width as usize * height as usize],
        })
    }

    pub fn from_vec(width: u32, height: u32, data: Vec<u8>) -> Result<Self> {
        check_size(width, height)?;
        if data.len() != width as usize * height as usize {
            return Err(Error::param(
                "image data",
                format!(
                    "{} bytes for a {width}x{height} gray image (expected {})",
                    data.len(),
                    width as usize * height as usize
                ),
            ));
        }
        Ok(Self {
            width,
            height,
            data,
        })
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
            other => Ok(crate::stages::gray::cpu::gray(&rgba_from_dynamic(other)?)),
        }
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        let img = image::GrayImage::from_raw(self.width, self.height, self.data.clone())
            .ok_or_else(|| Error::param("image data", "buffer smaller than its size"))?;
        img.save(path).map_err(|e| Error::ImageEncode {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })
    }
}

impl Rgba8 {
    pub fn from_vec(width: u32, height: u32, data: Vec<u8>) -> Result<Self> {
        check_size(width, height)?;
        if data.len() != 4 * width as usize * height as usize {
            return Err(Error::param(
                "image data",
                format!(
                    "{} bytes for a {width}x{height} RGBA image (expected {})",
                    data.len(),
                    4 * width as usize * height as usize
                ),
            ));
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    pub fn load(path: &Path) -> Result<Self> {
        rgba_from_dynamic(decode(path)?)
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        let img = image::RgbaImage::from_raw(self.width, self.height, self.data.clone())
            .ok_or_else(|| Error::param("image data", "buffer smaller than its size"))?;
        img.save(path).map_err(|e| Error::ImageEncode {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })
    }

    /// Saves as RGB (drops alpha), the usual form for photos and overlays.
    pub fn save_rgb(&self, path: &Path) -> Result<()> {
        let rgb: Vec<u8> = self
            .data
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect();
        let img = image::RgbImage::from_raw(self.width, self.height, rgb)
            .ok_or_else(|| Error::param("image data", "buffer smaller than its size"))?;
        img.save(path).map_err(|e| Error::ImageEncode {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })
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

fn decode(path: &Path) -> Result<image::DynamicImage> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| Error::io(path, e))?;
    reader.decode().map_err(|e| Error::ImageDecode {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

fn rgba_from_dynamic(img: image::DynamicImage) -> Result<Rgba8> {
    let rgba = img.to_rgba8();
    let (w, h) = rgba.dimensions();
    Rgba8::from_vec(w, h, rgba.into_raw())
}
