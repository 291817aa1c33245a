//! CPU twin of the warp. Positions in f32 exactly as the shader computes them, then OpenCV's
//! fixed point (see the module notes): per row tile, the positions (vectorized), their 1/32-px
//! quantization (vectorized), then for runs of 8 or 16 pixels whose taps are all inside the
//! image an AVX2 kernel (gathers and 16-bit multiply-adds), and the scalar integer formula
//! for the rest. Every path computes the same integers, so the result is the same on every CPU.

use super::{WarpConfig, WarpUniform, INTER_BITS, INTER_TAB_SIZE};
use crate::error::{Error, Result};
use crate::frame::{Gray8, Rgba8};
use crate::stages::bands::{
    for_each_band_pair, for_each_band_split, Threads, WARP_BANDS_PER_THREAD,
};

/// Output pixels per tile: the tile's positions live on the stack.
const TILE: usize = 256;

/// Source position of output pixel (x, y): the same f32 arithmetic, in the same order, as
/// `source_position` in shaders/warp.wgsl. `None` on the line the homography sends to
/// infinity (w = 0).
#[inline(always)]
pub fn source_position(u: &WarpUniform, x: u32, y: u32) -> Option<(f32, f32)> {
    let (mut sx, mut sy) = ([0.0f32], [0.0f32]);
    row_positions(u, x, y, &mut sx, &mut sy);
    (!sx[0].is_nan()).then_some((sx[0], sy[0]))
}

/// Source positions of output pixels x0.., y for a whole run at once: a branch-free loop the
/// compiler vectorizes. Positions on the line at infinity come out as NaN. Inlined into the
/// callers' AVX2 builds, where the division and the lens model run eight lanes wide.
#[inline(always)]
pub fn row_positions(u: &WarpUniform, x0: u32, y: u32, xs: &mut [f32], ys: &mut [f32]) {
    let m = &u.inverse;
    let yf = y as f32;
    let (wy, ny0, ny1) = (
        m[2][1] * yf + m[2][2],
        m[0][1] * yf + m[0][2],
        m[1][1] * yf + m[1][2],
    );
    for (i, (sx, sy)) in xs.iter_mut().zip(ys.iter_mut()).enumerate() {
        let xf = (x0 + i as u32) as i32 as f32;
        let w = m[2][0] * xf + wy;
        let inv_w = if w == 0.0 { f32::NAN } else { 1.0 / w };
        *sx = (m[0][0] * xf + ny0) * inv_w;
        *sy = (m[1][0] * xf + ny1) * inv_w;
    }
    if u.use_lens == 0 {
        return;
    }
    let [fx, fy, cx, cy] = u.intrinsics;
    let [skew, k1, k2, p1] = u.distortion_a;
    let [p2, k3, inv_fx, inv_fy] = u.distortion_b;
    for (sx, sy) in xs.iter_mut().zip(ys.iter_mut()) {
        let ny = (*sy - cy) * inv_fy;
        let nx = (*sx - cx - skew * ny) * inv_fx;
        let r2 = nx * nx + ny * ny;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let xd = nx * radial + 2.0 * p1 * nx * ny + p2 * (r2 + 2.0 * nx * nx);
        let yd = ny * radial + p1 * (r2 + 2.0 * ny * ny) + 2.0 * p2 * nx * ny;
        *sx = fx * xd + skew * yd + cx;
        *sy = fy * yd + cy;
    }
}

/// Fixed-point position: `round_half_even(32 * s)`, with positions beyond +-65536 px (and the
/// NaN of the line at infinity) pinned there, far outside any image. The same expression as
/// `quantize_position` in shaders/warp.wgsl.
#[inline(always)]
#[allow(clippy::manual_clamp)] // `clamp` keeps NaN; this must pin it to -LIMIT
pub fn quantize_position(s: f32) -> i32 {
    const LIMIT: f32 = (65536 * INTER_TAB_SIZE) as f32;
    // `max` first: it maps NaN to -LIMIT. 1.5 * 2^23 rounds |v| <= 2^22 to an integer
    // (half to even, the default mode) whose bits sit in the low mantissa.
    let v = (s * INTER_TAB_SIZE as f32).max(-LIMIT).min(LIMIT);
    const MAGIC: f32 = crate::stages::ROUNDING_MAGIC;
    ((v + MAGIC).to_bits() as i32) - MAGIC.to_bits() as i32
}

/// OpenCV's bilinear blend in fixed point: taps weighted `(32 - ax)(32 - ay)`, `ax (32 - ay)`,
/// `(32 - ax) ay`, `ax ay` (sum 1024), rounded half up. Exact integers, so any order of the
/// sums gives the same byte.
#[inline(always)]
pub fn blend(p00: u32, p01: u32, p10: u32, p11: u32, ax: u32, ay: u32) -> u8 {
    let top = p00 * (32 - ax) + p01 * ax;
    let bottom = p10 * (32 - ax) + p11 * ax;
    ((top * (32 - ay) + bottom * ay + 512) >> 10) as u8
}

/// Top-left tap and fractions (in 1/32) of a quantized position.
#[inline(always)]
fn split(qx: i32, qy: i32) -> (i32, i32, u32, u32) {
    let mask = INTER_TAB_SIZE - 1;
    (
        qx >> INTER_BITS,
        qy >> INTER_BITS,
        (qx & mask) as u32,
        (qy & mask) as u32,
    )
}

/// The quantized x of a position on the line at infinity (w = 0), which takes the border value:
/// no finite position quantizes to it (they are pinned to +-2^21).
const AT_INFINITY: i32 = i32::MIN;

/// Quantized positions of output pixels x0.., y ([`AT_INFINITY`] in `qx` on the line at
/// infinity).
#[inline(always)]
fn tile_positions(
    u: &WarpUniform,
    x0: usize,
    y: usize,
    xs: &mut [f32],
    ys: &mut [f32],
    qx: &mut [i32],
    qy: &mut [i32],
) {
    row_positions(u, x0 as u32, y as u32, xs, ys);
    for (q, &s) in qx.iter_mut().zip(xs.iter()) {
        *q = if s.is_nan() {
            AT_INFINITY
        } else {
            quantize_position(s)
        };
    }
    for (q, &s) in qy.iter_mut().zip(ys.iter()) {
        *q = quantize_position(s);
    }
}

fn check_destination(
    u: &WarpUniform,
    width: u32,
    height: u32,
    len: usize,
    channels: usize,
) -> Result<()> {
    if (width, height) != (u.dst_width, u.dst_height)
        || len != channels * width as usize * height as usize
    {
        return Err(Error::param(
            "warp destination",
            format!(
                "{width}x{height} for a {}x{} output",
                u.dst_width, u.dst_height
            ),
        ));
    }
    Ok(())
}

/// Gray warp of `src` by `spec`.
pub fn warp_gray(src: &Gray8, spec: &WarpConfig) -> Result<Gray8> {
    let u = spec.uniform(src.width, src.height, false)?;
    Ok(warp_gray_with(src, &u))
}

/// Gray warp by a prepared uniform (from [`WarpConfig::uniform`] for this source size).
///
/// # Panics
/// If `u` was built for another source size ([`warp_gray_into`] checks and returns an error).
pub fn warp_gray_with(src: &Gray8, u: &WarpUniform) -> Gray8 {
    let mut data = vec![0u8; u.dst_width as usize * u.dst_height as usize];
    warp_gray_rows(src, u, &mut data, Threads::One);
    Gray8 {
        width: u.dst_width,
        height: u.dst_height,
        data,
    }
}

/// Gray warp into `dst` (the uniform's output size; no allocation), in row bands on `threads`.
pub fn warp_gray_into(
    src: &Gray8,
    u: &WarpUniform,
    dst: &mut Gray8,
    threads: Threads,
) -> Result<()> {
    check_source(u, src.width, src.height, src.data.len(), 1)?;
    check_destination(u, dst.width, dst.height, dst.data.len(), 1)?;
    warp_gray_rows(src, u, &mut dst.data, threads);
    Ok(())
}

fn check_source(
    u: &WarpUniform,
    width: u32,
    height: u32,
    len: usize,
    channels: usize,
) -> Result<()> {
    if (width, height) != (u.src_width, u.src_height)
        || len != channels * width as usize * height as usize
    {
        return Err(Error::param(
            "warp source",
            format!(
                "{width}x{height} for a uniform built for {}x{}",
                u.src_width, u.src_height
            ),
        ));
    }
    Ok(())
}

fn warp_gray_rows(src: &Gray8, u: &WarpUniform, out: &mut [u8], threads: Threads) {
    for_each_band_split(
        out,
        u.dst_width as usize,
        threads,
        WARP_BANDS_PER_THREAD,
        |first_row, band| warp_gray_band(src, u, first_row, band),
    );
}

crate::simd::avx2_dispatch! {
fn warp_gray_band(src: &Gray8, u: &WarpUniform, first_row: usize, band: &mut [u8]) {
    let n = u.dst_width as usize;
    let mut tile = Tile::new();
    for (dy, row) in band.chunks_exact_mut(n).enumerate() {
        for x0 in (0..n).step_by(TILE) {
            let len = (n - x0).min(TILE);
            tile.positions(u, x0, first_row + dy, len);
            let (qx, qy) = tile.quantized();
            gray_run(src, u, qx, qy, &mut row[x0..x0 + len], tile.simd);
        }
    }
}
}

/// One tile's source positions, f32 and quantized.
struct Tile {
    xs: [f32; TILE],
    ys: [f32; TILE],
    qx: [i32; TILE],
    qy: [i32; TILE],
    len: usize,
    simd: bool,
}

impl Tile {
    fn new() -> Self {
        Self {
            xs: [0.0; TILE],
            ys: [0.0; TILE],
            qx: [0; TILE],
            qy: [0; TILE],
            len: 0,
            simd: simd_gather::available(),
        }
    }

    #[inline(always)]
    fn positions(&mut self, u: &WarpUniform, x0: usize, y: usize, len: usize) {
        self.len = len;
        tile_positions(
            u,
            x0,
            y,
            &mut self.xs[..len],
            &mut self.ys[..len],
            &mut self.qx[..len],
            &mut self.qy[..len],
        );
    }

    fn quantized(&self) -> (&[i32], &[i32]) {
        (&self.qx[..self.len], &self.qy[..self.len])
    }
}

/// The gray pixels of a run of quantized positions: the AVX2 kernel (with `simd`) for runs of
/// 16 whose taps are inside, the scalar formula for the rest.
#[inline(always)]
fn gray_run(src: &Gray8, u: &WarpUniform, qx: &[i32], qy: &[i32], out: &mut [u8], simd: bool) {
    let (sw, sh) = (u.src_width as i32, u.src_height as i32);
    let replicate = u.border_mode == 1;
    let border = u.border_value & 0xff;
    // No nearest edge exists for a position at infinity: replicate mode gives black there.
    let outside = if replicate { 0 } else { border as u8 };
    let texels = &src.data;
    let pixel = |x: i32, y: i32| -> u32 {
        if x >= 0 && x < sw && y >= 0 && y < sh {
            texels[(y * sw + x) as usize] as u32
        } else if replicate {
            texels[(y.clamp(0, sh - 1) * sw + x.clamp(0, sw - 1)) as usize] as u32
        } else {
            border
        }
    };
    let len = qx.len();
    let scalar = |k: usize, out: &mut [u8]| {
        if qx[k] == AT_INFINITY {
            out[k] = outside;
            return;
        }
        let (tx, ty, ax, ay) = split(qx[k], qy[k]);
        out[k] = if tx >= 0 && ty >= 0 && tx < sw - 1 && ty < sh - 1 {
            let (c, s) = ((ty * sw + tx) as usize, sw as usize);
            blend(
                texels[c] as u32,
                texels[c + 1] as u32,
                texels[c + s] as u32,
                texels[c + s + 1] as u32,
                ax,
                ay,
            )
        } else {
            blend(
                pixel(tx, ty),
                pixel(tx + 1, ty),
                pixel(tx, ty + 1),
                pixel(tx + 1, ty + 1),
                ax,
                ay,
            )
        };
    };
    let mut i = 0;
    while i + 16 <= len {
        // SAFETY: AVX2 is present (`simd`); the kernel gathers only after checking that every
        // tap of the run lies inside `texels`.
        let (qx16, qy16) = (&qx[i..i + 16], &qy[i..i + 16]);
        let done = simd
            && unsafe {
                simd_gather::gray16_window(texels, sw, sh, qx16, qy16, &mut out[i..i + 16])
                    || simd_gather::gray16(texels, sw, sh, qx16, qy16, &mut out[i..i + 16])
            };
        if !done {
            (i..i + 16).for_each(|k| scalar(k, out));
        }
        i += 16;
    }
    (i..len).for_each(|k| scalar(k, out));
}

/// RGBA warp of `src` by `spec` (each channel interpolated alike).
pub fn warp_rgba(src: &Rgba8, spec: &WarpConfig) -> Result<Rgba8> {
    let u = spec.uniform(src.width, src.height, true)?;
    Ok(warp_rgba_with(src, &u))
}

/// RGBA warp by a prepared uniform (from [`WarpConfig::uniform`] for this source size).
///
/// # Panics
/// If `u` was built for another source size ([`warp_rgba_into`] checks and returns an error).
pub fn warp_rgba_with(src: &Rgba8, u: &WarpUniform) -> Rgba8 {
    let mut data = vec![0u8; 4 * u.dst_width as usize * u.dst_height as usize];
    warp_rgba_rows(src, u, &mut data, Threads::One);
    Rgba8 {
        width: u.dst_width,
        height: u.dst_height,
        data,
    }
}

/// RGBA warp into `dst` (the uniform's output size; no allocation), in row bands on `threads`.
pub fn warp_rgba_into(
    src: &Rgba8,
    u: &WarpUniform,
    dst: &mut Rgba8,
    threads: Threads,
) -> Result<()> {
    check_source(u, src.width, src.height, src.data.len(), 4)?;
    check_destination(u, dst.width, dst.height, dst.data.len(), 4)?;
    warp_rgba_rows(src, u, &mut dst.data, threads);
    Ok(())
}

fn warp_rgba_rows(src: &Rgba8, u: &WarpUniform, out: &mut [u8], threads: Threads) {
    for_each_band_split(
        out,
        4 * u.dst_width as usize,
        threads,
        WARP_BANDS_PER_THREAD,
        |first_row, band| warp_rgba_band(src, u, first_row, band),
    );
}

crate::simd::avx2_dispatch! {
fn warp_rgba_band(src: &Rgba8, u: &WarpUniform, first_row: usize, band: &mut [u8]) {
    let n = u.dst_width as usize;
    let mut tile = Tile::new();
    for (dy, row) in band.chunks_exact_mut(4 * n).enumerate() {
        for x0 in (0..n).step_by(TILE) {
            let len = (n - x0).min(TILE);
            tile.positions(u, x0, first_row + dy, len);
            let (qx, qy) = tile.quantized();
            rgba_run(src, u, qx, qy, &mut row[4 * x0..4 * (x0 + len)], tile.simd);
        }
    }
}
}

/// The RGBA pixels of a run of quantized positions: the AVX2 kernel (with `simd`) for runs of
/// 8 whose taps are inside, the scalar formula for the rest.
#[inline(always)]
fn rgba_run(src: &Rgba8, u: &WarpUniform, qx: &[i32], qy: &[i32], out: &mut [u8], simd: bool) {
    let (sw, sh) = (u.src_width as i32, u.src_height as i32);
    let replicate = u.border_mode == 1;
    let border = u.border_value.to_le_bytes();
    let outside = if replicate { [0, 0, 0, 255] } else { border };
    let texels = &src.data;
    let pixel = |x: i32, y: i32| -> [u8; 4] {
        let i = if x >= 0 && x < sw && y >= 0 && y < sh {
            (y * sw + x) as usize
        } else if replicate {
            (y.clamp(0, sh - 1) * sw + x.clamp(0, sw - 1)) as usize
        } else {
            return border;
        };
        [
            texels[4 * i],
            texels[4 * i + 1],
            texels[4 * i + 2],
            texels[4 * i + 3],
        ]
    };
    let len = qx.len();
    let scalar = |k: usize, out: &mut [u8]| {
        let o = &mut out[4 * k..4 * k + 4];
        if qx[k] == AT_INFINITY {
            o.copy_from_slice(&outside);
            return;
        }
        let (tx, ty, ax, ay) = split(qx[k], qy[k]);
        let taps = [
            pixel(tx, ty),
            pixel(tx + 1, ty),
            pixel(tx, ty + 1),
            pixel(tx + 1, ty + 1),
        ];
        for (c, v) in o.iter_mut().enumerate() {
            *v = blend(
                taps[0][c] as u32,
                taps[1][c] as u32,
                taps[2][c] as u32,
                taps[3][c] as u32,
                ax,
                ay,
            );
        }
    };
    let mut i = 0;
    while i + 8 <= len {
        // SAFETY: AVX2 is present (`simd`); the kernel gathers only after checking that every
        // tap of the run lies inside `texels`.
        let done = simd
            && unsafe {
                simd_gather::rgba8(
                    texels,
                    sw,
                    sh,
                    &qx[i..i + 8],
                    &qy[i..i + 8],
                    &mut out[4 * i..4 * (i + 8)],
                )
            };
        if !done {
            (i..i + 8).for_each(|k| scalar(k, out));
        }
        i += 8;
    }
    (i..len).for_each(|k| scalar(k, out));
}

/// The quantized source position of every output pixel for one uniform, computed once and
/// reused while the homography and the lens stay the same (a fixed camera), as OpenCV's remap
/// maps are: warping by it skips the position arithmetic (with a lens, most of the warp's work)
/// and gives the same bytes. 8 bytes an output pixel.
#[derive(Clone, Debug)]
pub struct WarpMap {
    uniform: WarpUniform,
    qx: Vec<i32>,
    qy: Vec<i32>,
}

/// The fields a warp's positions and border depend on (not the GPU's row strides).
fn positions_key(u: &WarpUniform) -> WarpUniform {
    WarpUniform {
        src_stride: 0,
        dst_stride: 0,
        ..*u
    }
}

impl WarpMap {
    pub fn new(u: &WarpUniform) -> Self {
        let n = u.dst_width as usize * u.dst_height as usize;
        let (mut qx, mut qy) = (vec![0; n], vec![0; n]);
        let w = u.dst_width as usize;
        map_rows(u, w, &mut qx, &mut qy);
        Self {
            uniform: positions_key(u),
            qx,
            qy,
        }
    }

    /// Whether this map holds the positions of warps by `u` (gray or RGBA alike).
    pub fn matches(&self, u: &WarpUniform) -> bool {
        self.uniform == positions_key(u)
    }

    fn rows(&self, first_row: usize, rows: usize) -> (&[i32], &[i32]) {
        let w = self.uniform.dst_width as usize;
        let range = first_row * w..(first_row + rows) * w;
        (&self.qx[range.clone()], &self.qy[range])
    }
}

crate::simd::avx2_dispatch! {
fn map_rows(u: &WarpUniform, w: usize, qx: &mut [i32], qy: &mut [i32]) {
    let mut tile = Tile::new();
    for (y, (row_x, row_y)) in qx.chunks_exact_mut(w).zip(qy.chunks_exact_mut(w)).enumerate() {
        for x0 in (0..w).step_by(TILE) {
            let len = (w - x0).min(TILE);
            tile.positions(u, x0, y, len);
            let (tx, ty) = tile.quantized();
            row_x[x0..x0 + len].copy_from_slice(tx);
            row_y[x0..x0 + len].copy_from_slice(ty);
        }
    }
}
}

/// [`warp_gray_into`] by a [`WarpMap`] of the same uniform.
pub fn warp_gray_mapped_into(
    src: &Gray8,
    map: &WarpMap,
    dst: &mut Gray8,
    threads: Threads,
) -> Result<()> {
    let u = &map.uniform;
    check_source(u, src.width, src.height, src.data.len(), 1)?;
    check_destination(u, dst.width, dst.height, dst.data.len(), 1)?;
    let n = u.dst_width as usize;
    for_each_band_split(
        &mut dst.data,
        n,
        threads,
        WARP_BANDS_PER_THREAD,
        |first_row, band| {
            let (qx, qy) = map.rows(first_row, band.len() / n);
            mapped_gray_band(src, u, qx, qy, band)
        },
    );
    Ok(())
}

crate::simd::avx2_dispatch! {
fn mapped_gray_band(src: &Gray8, u: &WarpUniform, qx: &[i32], qy: &[i32], band: &mut [u8]) {
    let simd = simd_gather::available();
    for ((out, qx), qy) in band.chunks_mut(TILE).zip(qx.chunks(TILE)).zip(qy.chunks(TILE)) {
        gray_run(src, u, qx, qy, out, simd);
    }
}
}

/// [`warp_gray_and_rgba_into`] by a [`WarpMap`] of the same uniform.
pub fn warp_gray_and_rgba_mapped_into(
    gray: &Gray8,
    rgba: &Rgba8,
    map: &WarpMap,
    gray_dst: &mut Gray8,
    rgba_dst: &mut Rgba8,
    threads: Threads,
) -> Result<()> {
    let u = &map.uniform;
    let n = u.dst_width as usize;
    let frames = (gray, rgba, gray_dst, rgba_dst);
    warp_pair_into(frames, u, threads, |first_row, gray_band, rgba_band| {
        let (qx, qy) = map.rows(first_row, gray_band.len() / n);
        mapped_pair_band(gray, rgba, u, (qx, qy), gray_band, rgba_band)
    })
}

/// The checks and the row bands of the pair warps: `band(first_row, gray_band, rgba_band)`
/// fills both bands of the destinations in `frames` (gray source, RGBA source, gray and RGBA
/// destination).
fn warp_pair_into(
    (gray, rgba, gray_dst, rgba_dst): (&Gray8, &Rgba8, &mut Gray8, &mut Rgba8),
    u: &WarpUniform,
    threads: Threads,
    band: impl Fn(usize, &mut [u8], &mut [u8]) + Send + Sync,
) -> Result<()> {
    check_source(u, gray.width, gray.height, gray.data.len(), 1)?;
    check_source(u, rgba.width, rgba.height, rgba.data.len(), 4)?;
    check_destination(u, gray_dst.width, gray_dst.height, gray_dst.data.len(), 1)?;
    check_destination(u, rgba_dst.width, rgba_dst.height, rgba_dst.data.len(), 4)?;
    let n = u.dst_width as usize;
    for_each_band_pair(
        (&mut gray_dst.data, n),
        (&mut rgba_dst.data, 4 * n),
        threads,
        WARP_BANDS_PER_THREAD,
        band,
    );
    Ok(())
}

crate::simd::avx2_dispatch! {
fn mapped_pair_band(
    gray: &Gray8,
    rgba: &Rgba8,
    u: &WarpUniform,
    positions: (&[i32], &[i32]),
    gray_band: &mut [u8],
    rgba_band: &mut [u8],
) {
    let simd = simd_gather::available();
    let (qx, qy) = positions;
    for (((g, c), qx), qy) in gray_band
        .chunks_mut(TILE)
        .zip(rgba_band.chunks_mut(4 * TILE))
        .zip(qx.chunks(TILE))
        .zip(qy.chunks(TILE))
    {
        gray_run(gray, u, qx, qy, g, simd);
        rgba_run(rgba, u, qx, qy, c, simd);
    }
}
}

/// The gray and the RGBA warp of one frame by one uniform (the gray frame is the RGBA one's
/// gray stage output, both the same size): each tile's positions are computed once and used
/// by both blends, so the pair costs one position pass. The same bytes as
/// [`warp_gray_into`] and [`warp_rgba_into`] with that uniform.
pub fn warp_gray_and_rgba_into(
    gray: &Gray8,
    rgba: &Rgba8,
    u: &WarpUniform,
    gray_dst: &mut Gray8,
    rgba_dst: &mut Rgba8,
    threads: Threads,
) -> Result<()> {
    let frames = (gray, rgba, gray_dst, rgba_dst);
    warp_pair_into(frames, u, threads, |first_row, gray_band, rgba_band| {
        warp_gray_and_rgba_band(gray, rgba, u, first_row, gray_band, rgba_band)
    })
}

crate::simd::avx2_dispatch! {
fn warp_gray_and_rgba_band(
    gray: &Gray8,
    rgba: &Rgba8,
    u: &WarpUniform,
    first_row: usize,
    gray_band: &mut [u8],
    rgba_band: &mut [u8],
) {
    let n = u.dst_width as usize;
    let mut tile = Tile::new();
    for (dy, (gray_row, rgba_row)) in gray_band
        .chunks_exact_mut(n)
        .zip(rgba_band.chunks_exact_mut(4 * n))
        .enumerate()
    {
        for x0 in (0..n).step_by(TILE) {
            let len = (n - x0).min(TILE);
            tile.positions(u, x0, first_row + dy, len);
            let (qx, qy) = tile.quantized();
            gray_run(gray, u, qx, qy, &mut gray_row[x0..x0 + len], tile.simd);
            rgba_run(rgba, u, qx, qy, &mut rgba_row[4 * x0..4 * (x0 + len)], tile.simd);
        }
    }
}
}

/// The AVX2 gather kernels: OpenCV's fixed-point bilinear blend for runs of pixels whose four
/// taps are all inside the source. They return `false` (and write nothing) when some tap is
/// not, and the caller blends those pixels one by one.
mod simd_gather {
    #[cfg(target_arch = "x86_64")]
    use std::arch::x86_64::*;

    pub fn available() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            std::is_x86_feature_detected!("avx2")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    /// Lanes whose taps (x0, y0) .. (x0 + 1, y0 + 1) are inside a `sw x sh` image, and whose
    /// 4-byte gathers at (x0, y0 + 1) stay inside it when `gray` (x0 + 3 < sw, or a row below).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn inside(x0: __m256i, y0: __m256i, sw: i32, sh: i32, gray: bool) -> bool {
        // Unsigned compares through the sign flip: v in [0, limit) <=> (v ^ MIN) < (limit ^ MIN).
        let flip = _mm256_set1_epi32(i32::MIN);
        let below = |v: __m256i, limit: i32| {
            let limit = limit.max(0) ^ i32::MIN;
            _mm256_cmpgt_epi32(_mm256_set1_epi32(limit), _mm256_xor_si256(v, flip))
        };
        let mut ok = _mm256_and_si256(below(x0, sw - 1), below(y0, sh - 1));
        if gray {
            let safe_x = below(x0, sw - 3);
            let safe_y = below(y0, sh - 2);
            ok = _mm256_and_si256(ok, _mm256_or_si256(safe_x, safe_y));
        }
        _mm256_movemask_epi8(ok) == -1
    }

    /// Eight unaligned 32-bit loads at `base + SCALE * idx[k]`, as scalar loads: on CPUs with
    /// the Gather Data Sampling mitigation `vpgatherdd` is several times slower than this.
    ///
    /// # Safety
    /// Every lane's 4 bytes must be readable.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn gather<const SCALE: usize>(base: *const i32, idx: __m256i) -> __m256i {
        let mut lanes = [0i32; 8];
        // SAFETY: 8 lanes fit the array.
        unsafe { _mm256_storeu_si256(lanes.as_mut_ptr() as *mut __m256i, idx) };
        let base = base as *const u8;
        // SAFETY: the caller guarantees each load is inside the image.
        let v: [i32; 8] = std::array::from_fn(|k| unsafe {
            std::ptr::read_unaligned(base.add(SCALE * lanes[k] as usize) as *const i32)
        });
        // SAFETY: 8 lanes fit the array.
        unsafe { _mm256_loadu_si256(v.as_ptr() as *const __m256i) }
    }

    /// 16 gray pixels from quantized positions `qx`, `qy`.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub unsafe fn gray16(
        texels: &[u8],
        sw: i32,
        sh: i32,
        qx: &[i32],
        qy: &[i32],
        out: &mut [u8],
    ) -> bool {
        assert!(qx.len() >= 16 && qy.len() >= 16 && out.len() >= 16);
        assert_eq!(texels.len(), sw as usize * sh as usize);
        let mask5 = _mm256_set1_epi32(31);
        let thirty_two = _mm256_set1_epi32(32);
        let stride = _mm256_set1_epi32(sw);
        let mut halves = [_mm256_setzero_si256(); 2];
        for (h, half) in halves.iter_mut().enumerate() {
            // SAFETY: 8 lanes from offset 8h < 16 <= len (asserted).
            let qxv = unsafe { _mm256_loadu_si256(qx.as_ptr().add(8 * h) as *const __m256i) };
            let qyv = unsafe { _mm256_loadu_si256(qy.as_ptr().add(8 * h) as *const __m256i) };
            let (x0, y0) = (_mm256_srai_epi32::<5>(qxv), _mm256_srai_epi32::<5>(qyv));
            if !inside(x0, y0, sw, sh, true) {
                return false;
            }
            let (ax, ay) = (_mm256_and_si256(qxv, mask5), _mm256_and_si256(qyv, mask5));
            let idx = _mm256_add_epi32(_mm256_mullo_epi32(y0, stride), x0);
            let base = texels.as_ptr() as *const i32;
            // SAFETY: every lane's 4 bytes at idx and idx + sw are inside `texels` (`inside`).
            let (top, bottom) = unsafe {
                (
                    gather::<1>(base, idx),
                    gather::<1>(base, _mm256_add_epi32(idx, stride)),
                )
            };
            // Bytes 0 and 1 of each word as the 16-bit pair [left, right].
            let pair = |v: __m256i| {
                _mm256_or_si256(
                    _mm256_and_si256(v, _mm256_set1_epi32(0xff)),
                    _mm256_slli_epi32::<8>(_mm256_and_si256(v, _mm256_set1_epi32(0xff00))),
                )
            };
            let wx = _mm256_or_si256(
                _mm256_sub_epi32(thirty_two, ax),
                _mm256_slli_epi32::<16>(ax),
            );
            let wy = _mm256_or_si256(
                _mm256_sub_epi32(thirty_two, ay),
                _mm256_slli_epi32::<16>(ay),
            );
            let t = _mm256_madd_epi16(pair(top), wx);
            let b = _mm256_madd_epi16(pair(bottom), wx);
            let s = _mm256_madd_epi16(_mm256_or_si256(t, _mm256_slli_epi32::<16>(b)), wy);
            *half = _mm256_srli_epi32::<10>(_mm256_add_epi32(s, _mm256_set1_epi32(512)));
        }
        // i32 -> u16 (lanes interleave by 128-bit half) -> put halves in order -> u8.
        let words =
            _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_packs_epi32(halves[0], halves[1]));
        let bytes = _mm_packus_epi16(
            _mm256_castsi256_si128(words),
            _mm256_extracti128_si256::<1>(words),
        );
        // SAFETY: 16 bytes fit (asserted).
        unsafe { _mm_storeu_si128(out.as_mut_ptr() as *mut __m128i, bytes) };
        true
    }

    /// 16 gray pixels whose taps all lie on one pair of source rows, within 16 bytes of each
    /// other (a magnified part of the view, such as the far road of a bird's-eye view): both
    /// rows' 16 bytes loaded once, the taps picked out by byte shuffles, `maddubs` for the
    /// horizontal blend and `madd` for the vertical one. No per-pixel load at all; `false`
    /// (nothing written) when the run does not fit, and the gathering kernel takes it.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub unsafe fn gray16_window(
        texels: &[u8],
        sw: i32,
        sh: i32,
        qx: &[i32],
        qy: &[i32],
        out: &mut [u8],
    ) -> bool {
        assert!(qx.len() >= 16 && qy.len() >= 16 && out.len() >= 16);
        assert_eq!(texels.len(), sw as usize * sh as usize);
        // SAFETY: 16 lanes of each (asserted).
        let (qx0, qx1, qy0, qy1) = unsafe {
            (
                _mm256_loadu_si256(qx.as_ptr() as *const __m256i),
                _mm256_loadu_si256(qx.as_ptr().add(8) as *const __m256i),
                _mm256_loadu_si256(qy.as_ptr() as *const __m256i),
                _mm256_loadu_si256(qy.as_ptr().add(8) as *const __m256i),
            )
        };
        let ty = qy[0] >> 5;
        let tyv = _mm256_set1_epi32(ty);
        let same_row = _mm256_and_si256(
            _mm256_cmpeq_epi32(_mm256_srai_epi32::<5>(qy0), tyv),
            _mm256_cmpeq_epi32(_mm256_srai_epi32::<5>(qy1), tyv),
        );
        if _mm256_movemask_epi8(same_row) != -1 {
            return false;
        }
        let (x0a, x0b) = (_mm256_srai_epi32::<5>(qx0), _mm256_srai_epi32::<5>(qx1));
        // The smallest and largest tap column over the 16 lanes: halves, pairs, neighbours.
        let lowest = |v: __m256i| {
            let v = _mm256_min_epi32(v, _mm256_permute2x128_si256::<0x01>(v, v));
            let v = _mm256_min_epi32(v, _mm256_shuffle_epi32::<0x4e>(v));
            _mm256_cvtsi256_si32(_mm256_min_epi32(v, _mm256_shuffle_epi32::<0xb1>(v)))
        };
        let highest = |v: __m256i| {
            let v = _mm256_max_epi32(v, _mm256_permute2x128_si256::<0x01>(v, v));
            let v = _mm256_max_epi32(v, _mm256_shuffle_epi32::<0x4e>(v));
            _mm256_cvtsi256_si32(_mm256_max_epi32(v, _mm256_shuffle_epi32::<0xb1>(v)))
        };
        let (x_min, x_max) = (
            lowest(_mm256_min_epi32(x0a, x0b)),
            highest(_mm256_max_epi32(x0a, x0b)),
        );
        // Both taps of every pixel inside the 16 bytes from x_min, on rows ty and ty + 1, all
        // inside the image (the line at infinity's sentinel is far outside: never taken here).
        if ty < 0 || ty + 1 >= sh || x_min < 0 || x_min + 16 > sw || x_max - x_min > 14 {
            return false;
        }
        let at = ty as usize * sw as usize + x_min as usize;
        // SAFETY: bytes at..at + 16 of rows ty and ty + 1 are inside `texels` (checked above).
        let (top, bottom) = unsafe {
            (
                _mm_loadu_si128(texels.as_ptr().add(at) as *const __m128i),
                _mm_loadu_si128(texels.as_ptr().add(at + sw as usize) as *const __m128i),
            )
        };
        // 16 i32 lanes (two registers) to 16 bytes in pixel order (values 0..=32).
        let to_bytes = |a: __m256i, b: __m256i| {
            let words = _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_packs_epi32(a, b));
            _mm_packus_epi16(
                _mm256_castsi256_si128(words),
                _mm256_extracti128_si256::<1>(words),
            )
        };
        let x_min_v = _mm256_set1_epi32(x_min);
        let offsets = to_bytes(
            _mm256_sub_epi32(x0a, x_min_v),
            _mm256_sub_epi32(x0b, x_min_v),
        );
        let mask5 = _mm256_set1_epi32(31);
        let ax = to_bytes(_mm256_and_si256(qx0, mask5), _mm256_and_si256(qx1, mask5));
        // Per pixel the byte pair [left tap, right tap], and its weights [32 - ax, ax].
        let right = _mm_add_epi8(offsets, _mm_set1_epi8(1));
        let (pick_lo, pick_hi) = (
            _mm_unpacklo_epi8(offsets, right),
            _mm_unpackhi_epi8(offsets, right),
        );
        let left_weight = _mm_sub_epi8(_mm_set1_epi8(32), ax);
        let (w_lo, w_hi) = (
            _mm_unpacklo_epi8(left_weight, ax),
            _mm_unpackhi_epi8(left_weight, ax),
        );
        let horizontal = |row: __m128i, pick: __m128i, w: __m128i| {
            _mm_maddubs_epi16(_mm_shuffle_epi8(row, pick), w)
        };
        let (t_lo, t_hi) = (
            horizontal(top, pick_lo, w_lo),
            horizontal(top, pick_hi, w_hi),
        );
        let (b_lo, b_hi) = (
            horizontal(bottom, pick_lo, w_lo),
            horizontal(bottom, pick_hi, w_hi),
        );
        let thirty_two = _mm256_set1_epi32(32);
        let wy = |q: __m256i| {
            let ay = _mm256_and_si256(q, mask5);
            _mm256_or_si256(
                _mm256_sub_epi32(thirty_two, ay),
                _mm256_slli_epi32::<16>(ay),
            )
        };
        // Each pixel's [top, bottom] pair times [32 - ay, ay], pixels in order.
        let vertical = |t: __m128i, b: __m128i, w: __m256i| {
            let pairs = _mm256_set_m128i(_mm_unpackhi_epi16(t, b), _mm_unpacklo_epi16(t, b));
            let sum = _mm256_add_epi32(_mm256_madd_epi16(pairs, w), _mm256_set1_epi32(512));
            _mm256_srli_epi32::<10>(sum)
        };
        let (h0, h1) = (vertical(t_lo, b_lo, wy(qy0)), vertical(t_hi, b_hi, wy(qy1)));
        let words = _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_packs_epi32(h0, h1));
        let bytes = _mm_packus_epi16(
            _mm256_castsi256_si128(words),
            _mm256_extracti128_si256::<1>(words),
        );
        // SAFETY: 16 bytes fit (asserted).
        unsafe { _mm_storeu_si128(out.as_mut_ptr() as *mut __m128i, bytes) };
        true
    }

    /// 8 RGBA pixels from quantized positions `qx`, `qy`: per pixel two 8-byte loads (the
    /// left and right taps of its top row, and of its bottom row), a byte shuffle that pairs
    /// each channel's left and right values, `maddubs` for the horizontal blend and `madd` for
    /// the vertical one. Half the loads of four 4-byte gathers, and no per-channel masking.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    pub unsafe fn rgba8(
        texels: &[u8],
        sw: i32,
        sh: i32,
        qx: &[i32],
        qy: &[i32],
        out: &mut [u8],
    ) -> bool {
        assert!(qx.len() >= 8 && qy.len() >= 8 && out.len() >= 32);
        assert_eq!(texels.len(), 4 * sw as usize * sh as usize);
        // SAFETY: 8 lanes fit (asserted).
        let qxv = unsafe { _mm256_loadu_si256(qx.as_ptr() as *const __m256i) };
        let qyv = unsafe { _mm256_loadu_si256(qy.as_ptr() as *const __m256i) };
        let (x0, y0) = (_mm256_srai_epi32::<5>(qxv), _mm256_srai_epi32::<5>(qyv));
        if !inside(x0, y0, sw, sh, false) {
            return false;
        }
        let mask5 = _mm256_set1_epi32(31);
        let (ax, ay) = (_mm256_and_si256(qxv, mask5), _mm256_and_si256(qyv, mask5));
        let idx = _mm256_add_epi32(_mm256_mullo_epi32(y0, _mm256_set1_epi32(sw)), x0);
        let mut lanes = [0i32; 8];
        // SAFETY: 8 lanes fit the array.
        unsafe { _mm256_storeu_si256(lanes.as_mut_ptr() as *mut __m256i, idx) };
        let (base, row) = (texels.as_ptr(), 4 * sw as usize);
        // SAFETY (both): the four taps of every lane are whole pixels inside `texels`
        // (`inside`): the 8 bytes at the top-left tap, and at the bottom-left one.
        let top = |k: usize| unsafe {
            std::ptr::read_unaligned(base.add(4 * lanes[k] as usize) as *const i64)
        };
        let bottom = |k: usize| unsafe {
            std::ptr::read_unaligned(base.add(4 * lanes[k] as usize + row) as *const i64)
        };
        // Pixels (0, 1 | 4, 5) and (2, 3 | 6, 7) per register: the order in which the
        // weights' 32-bit unpacks below come out, so no permute is needed at the end.
        let top_a = _mm256_set_epi64x(top(5), top(4), top(1), top(0));
        let top_b = _mm256_set_epi64x(top(7), top(6), top(3), top(2));
        let bottom_a = _mm256_set_epi64x(bottom(5), bottom(4), bottom(1), bottom(0));
        let bottom_b = _mm256_set_epi64x(bottom(7), bottom(6), bottom(3), bottom(2));
        // [r0 g0 b0 a0 r1 g1 b1 a1] -> [r0 r1 g0 g1 b0 b1 a0 a1] in each 8-byte lane.
        let pair_channels = _mm256_setr_epi8(
            0, 4, 1, 5, 2, 6, 3, 7, 8, 12, 9, 13, 10, 14, 11, 15, 0, 4, 1, 5, 2, 6, 3, 7, 8, 12, 9,
            13, 10, 14, 11, 15,
        );
        // Per pixel the bytes [32 - ax, ax] once per channel; the weights are at most 32, so
        // `maddubs` (u8 x i8) sums at most 32 * 255 and never saturates.
        let thirty_two = _mm256_set1_epi32(32);
        let wx_pair = _mm256_or_si256(_mm256_sub_epi32(thirty_two, ax), _mm256_slli_epi32::<8>(ax));
        let wx = _mm256_or_si256(wx_pair, _mm256_slli_epi32::<16>(wx_pair));
        let (wx_a, wx_b) = (_mm256_unpacklo_epi32(wx, wx), _mm256_unpackhi_epi32(wx, wx));
        let horizontal = |taps: __m256i, w: __m256i| {
            _mm256_maddubs_epi16(_mm256_shuffle_epi8(taps, pair_channels), w)
        };
        let (t_a, t_b) = (horizontal(top_a, wx_a), horizontal(top_b, wx_b));
        let (b_a, b_b) = (horizontal(bottom_a, wx_a), horizontal(bottom_b, wx_b));
        // Vertical: each channel's [top, bottom] pair times [32 - ay, ay] of its pixel.
        let wy = _mm256_or_si256(
            _mm256_sub_epi32(thirty_two, ay),
            _mm256_slli_epi32::<16>(ay),
        );
        let round = _mm256_set1_epi32(512);
        let vertical = |pairs: __m256i, w: __m256i| {
            _mm256_srli_epi32::<10>(_mm256_add_epi32(_mm256_madd_epi16(pairs, w), round))
        };
        // The low 8 bytes of each half hold pixels 0 | 4 (a) or 2 | 6 (b), the high ones
        // 1 | 5 or 3 | 7: one pixel's four channels per 128-bit half after the unpacks.
        let a_lo = vertical(
            _mm256_unpacklo_epi16(t_a, b_a),
            _mm256_shuffle_epi32::<0x00>(wy),
        );
        let a_hi = vertical(
            _mm256_unpackhi_epi16(t_a, b_a),
            _mm256_shuffle_epi32::<0x55>(wy),
        );
        let b_lo = vertical(
            _mm256_unpacklo_epi16(t_b, b_b),
            _mm256_shuffle_epi32::<0xaa>(wy),
        );
        let b_hi = vertical(
            _mm256_unpackhi_epi16(t_b, b_b),
            _mm256_shuffle_epi32::<0xff>(wy),
        );
        // Halves [0 1 | 4 5] and [2 3 | 6 7] pack to [0 1 2 3 | 4 5 6 7].
        let pixels = _mm256_packus_epi16(
            _mm256_packs_epi32(a_lo, a_hi),
            _mm256_packs_epi32(b_lo, b_hi),
        );
        // SAFETY: 32 bytes fit (asserted).
        unsafe { _mm256_storeu_si256(out.as_mut_ptr() as *mut __m256i, pixels) };
        true
    }

    #[cfg(not(target_arch = "x86_64"))]
    pub unsafe fn gray16(_: &[u8], _: i32, _: i32, _: &[i32], _: &[i32], _: &mut [u8]) -> bool {
        false
    }

    #[cfg(not(target_arch = "x86_64"))]
    pub unsafe fn gray16_window(
        _: &[u8],
        _: i32,
        _: i32,
        _: &[i32],
        _: &[i32],
        _: &mut [u8],
    ) -> bool {
        false
    }

    #[cfg(not(target_arch = "x86_64"))]
    pub unsafe fn rgba8(_: &[u8], _: i32, _: i32, _: &[i32], _: &[i32], _: &mut [u8]) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::super::Border;
    use super::*;
    use crate::camera::{Distortion, Lens};

    fn noise_frame(width: u32, height: u32) -> Rgba8 {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let data = (0..4 * width as usize * height as usize)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 24) as u8
            })
            .collect();
        Rgba8::from_vec(width, height, data).unwrap()
    }

    /// Warps whose output has pixels inside, across the border, outside, and (the last
    /// homography) on both sides of the line it sends to infinity.
    fn configs(width: u32, height: u32) -> Vec<WarpConfig> {
        let lens = Lens::new(
            [[300.0, 0.0, 80.0], [0.0, 310.0, 50.0], [0.0, 0.0, 1.0]],
            Distortion {
                k1: -0.25,
                k2: 0.05,
                p1: 0.001,
                p2: -0.0005,
                k3: 0.0,
            },
        )
        .unwrap();
        let homographies = [
            [[0.9, 0.1, 8.0], [-0.05, 1.1, -6.0], [0.0004, 0.0002, 1.0]],
            [[1.3, 0.0, -30.0], [0.0, 1.3, -20.0], [0.0, 0.004, 1.0]],
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.02, 1.0]],
        ];
        let mut out = Vec::new();
        for homography in homographies {
            for border in [Border::Constant([9, 20, 30, 40]), Border::Replicate] {
                for lens in [None, Some(lens)] {
                    out.push(WarpConfig {
                        homography,
                        out_width: width + 13,
                        out_height: height - 7,
                        border,
                        lens,
                    });
                }
            }
        }
        out
    }

    /// The warp pixel by pixel through the scalar formula: no tiles, no SIMD kernel.
    fn reference_gray(src: &Gray8, u: &WarpUniform) -> Gray8 {
        let (sw, sh) = (u.src_width as i32, u.src_height as i32);
        let replicate = u.border_mode == 1;
        let tap = |x: i32, y: i32| -> u32 {
            if x >= 0 && x < sw && y >= 0 && y < sh {
                src.data[(y * sw + x) as usize] as u32
            } else if replicate {
                src.data[(y.clamp(0, sh - 1) * sw + x.clamp(0, sw - 1)) as usize] as u32
            } else {
                u.border_value & 0xff
            }
        };
        let mut out = Gray8::new(u.dst_width, u.dst_height).unwrap();
        for y in 0..u.dst_height {
            for x in 0..u.dst_width {
                let v = match source_position(u, x, y) {
                    None if replicate => 0,
                    None => (u.border_value & 0xff) as u8,
                    Some((sx, sy)) => {
                        let (tx, ty, ax, ay) = split(quantize_position(sx), quantize_position(sy));
                        blend(
                            tap(tx, ty),
                            tap(tx + 1, ty),
                            tap(tx, ty + 1),
                            tap(tx + 1, ty + 1),
                            ax,
                            ay,
                        )
                    }
                };
                out.data[(y * u.dst_width + x) as usize] = v;
            }
        }
        out
    }

    #[test]
    fn the_simd_kernels_equal_the_scalar_formula() {
        let rgba = noise_frame(161, 97);
        let gray = crate::stages::gray::cpu::gray(&rgba);
        // A magnifying view (the kernels' shuffle path) and the test views.
        let zoom = WarpConfig {
            homography: [[4.0, 0.0, -40.0], [0.0, 4.0, -30.0], [0.0, 0.0, 1.0]],
            out_width: 200,
            out_height: 90,
            border: Border::Constant([7, 0, 0, 0]),
            lens: None,
        };
        for config in std::iter::once(zoom).chain(configs(rgba.width, rgba.height)) {
            let u = config.uniform(rgba.width, rgba.height, false).unwrap();
            assert_eq!(
                warp_gray(&gray, &config).unwrap(),
                reference_gray(&gray, &u),
                "{config:?}"
            );
        }
    }

    #[test]
    fn shared_and_mapped_positions_give_the_same_bytes() {
        let rgba = noise_frame(161, 97);
        let gray = crate::stages::gray::cpu::gray(&rgba);
        for config in configs(rgba.width, rgba.height) {
            let u = config.uniform(rgba.width, rgba.height, false).unwrap();
            let want_gray = warp_gray(&gray, &config).unwrap();
            let want_rgba = warp_rgba(&rgba, &config).unwrap();
            let map = WarpMap::new(&u);
            assert!(map.matches(&config.uniform(rgba.width, rgba.height, true).unwrap()));
            for threads in [Threads::One, Threads::Pool] {
                let mut g = Gray8::new(u.dst_width, u.dst_height).unwrap();
                let mut c = Rgba8::new(u.dst_width, u.dst_height).unwrap();
                warp_gray_and_rgba_into(&gray, &rgba, &u, &mut g, &mut c, threads).unwrap();
                assert_eq!((&g, &c), (&want_gray, &want_rgba), "{config:?}");
                g.data.fill(0);
                c.data.fill(0);
                warp_gray_and_rgba_mapped_into(&gray, &rgba, &map, &mut g, &mut c, threads)
                    .unwrap();
                assert_eq!((&g, &c), (&want_gray, &want_rgba), "{config:?}");
                g.data.fill(0);
                warp_gray_mapped_into(&gray, &map, &mut g, threads).unwrap();
                assert_eq!(g, want_gray, "{config:?}");
            }
        }
    }

    #[test]
    fn a_map_matches_only_its_own_warp() {
        let all = configs(161, 97);
        let u = |c: &WarpConfig| c.uniform(161, 97, false).unwrap();
        let map = WarpMap::new(&u(&all[0]));
        assert!(map.matches(&u(&all[0])));
        assert!(all[1..].iter().all(|c| !map.matches(&u(c))));
        let mut gray = Gray8::new(10, 10).unwrap();
        let src = Gray8::new(161, 97).unwrap();
        assert!(warp_gray_mapped_into(&src, &map, &mut gray, Threads::One).is_err());
    }
}
