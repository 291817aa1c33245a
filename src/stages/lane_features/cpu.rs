//! CPU twin of the lane-feature stage, row by row: the two paint channels in 16-bit lanes, their
//! running sums (wrapping u16: a window's sum is at most 64 * 255, so the difference of two
//! wrapped running sums is exact), the window tests over whole rows (vectorized), then the
//! centre of each run of features found by skipping empty stretches eight pixels at a time.
//! The same integer tests and run-centre rule as the shader; the module's tests hold it to a
//! plain per-pixel implementation.

use super::{paint, LaneFeatureConfig, PaintThreshold};
use crate::error::{Error, Result};
use crate::frame::{Gray8, Rgba8};
use crate::stages::bands::{band_rows, Threads};
use crate::stages::edge_list::pack;
use rayon::prelude::*;

/// The feature mask of an RGBA bird's-eye frame (255 = lane-marking feature).
pub fn lane_features(img: &Rgba8, config: &LaneFeatureConfig) -> Result<Gray8> {
    let mut out = Gray8::new(img.width, img.height)?;
    lane_features_into(img, config, &mut out, &mut LaneFeatureScratch::default())?;
    Ok(out)
}

/// The working memory of the lane-feature twin, kept between frames so a frame allocates
/// nothing.
#[derive(Debug, Default)]
pub struct LaneFeatureScratch {
    white: Vec<u16>,
    yellow: Vec<u16>,
    white_sum: Vec<u16>,
    yellow_sum: Vec<u16>,
    feature: Vec<u8>,
    /// Row bands on the pool ([`lane_feature_points_in_bands_into`]): each band's working
    /// memory and its points, made at the first frame and kept.
    bands: Vec<PointBand>,
}

#[derive(Debug, Default)]
struct PointBand {
    rows: LaneFeatureScratch,
    points: Vec<u32>,
}

/// [`lane_features`] into `dst` (the frame's size), reusing `scratch`.
pub fn lane_features_into(
    img: &Rgba8,
    config: &LaneFeatureConfig,
    dst: &mut Gray8,
    scratch: &mut LaneFeatureScratch,
) -> Result<()> {
    config.check()?;
    if (dst.width, dst.height) != (img.width, img.height) {
        return Err(Error::param(
            "lane feature destination",
            format!(
                "{}x{} for a {}x{} frame",
                dst.width, dst.height, img.width, img.height
            ),
        ));
    }
    let width = img.width as usize;
    dst.data.fill(0);
    for (src, row) in img
        .data
        .chunks_exact(4 * width)
        .zip(dst.data.chunks_exact_mut(width))
    {
        feature_row(src, config, scratch);
        if config.thin {
            for_each_run_centre(&scratch.feature, config.stripe_max_px as usize, |x| {
                row[x] = 255
            });
        } else {
            for (d, &f) in row.iter_mut().zip(&scratch.feature) {
                *d = 0u8.wrapping_sub(f);
            }
        }
    }
    Ok(())
}

/// The feature pixels of [`lane_features`], packed `x | y << 16` in raster order (what
/// `edge_list` gives for the mask), without the mask: `points` is cleared first.
pub fn lane_feature_points_into(
    img: &Rgba8,
    config: &LaneFeatureConfig,
    points: &mut Vec<u32>,
    scratch: &mut LaneFeatureScratch,
) -> Result<()> {
    config.check()?;
    points.clear();
    append_points(&img.data, img.width as usize, 0, config, scratch, points);
    Ok(())
}

/// Appends the feature pixels of the RGBA rows `src` (`width` pixels each, the first of them
/// row `first_row` of the frame) to `points`, in raster order.
fn append_points(
    src: &[u8],
    width: usize,
    first_row: usize,
    config: &LaneFeatureConfig,
    scratch: &mut LaneFeatureScratch,
    points: &mut Vec<u32>,
) {
    for (k, row) in src.chunks_exact(4 * width).enumerate() {
        feature_row(row, config, scratch);
        let y = (first_row + k) as u32;
        if config.thin {
            for_each_run_centre(&scratch.feature, config.stripe_max_px as usize, |x| {
                points.push(pack(x as u32, y))
            });
        } else {
            for_each_set(&scratch.feature, |x| points.push(pack(x as u32, y)));
        }
    }
}

/// [`lane_feature_points_into`] with the rows cut into bands on `threads` (every row's features
/// depend on that row alone): each band lists its points, and the lists are joined in band
/// order, so the points are the same, in the same raster order, on one thread or many.
pub fn lane_feature_points_in_bands_into(
    img: &Rgba8,
    config: &LaneFeatureConfig,
    points: &mut Vec<u32>,
    scratch: &mut LaneFeatureScratch,
    threads: Threads,
) -> Result<()> {
    if threads == Threads::One {
        return lane_feature_points_into(img, config, points, scratch);
    }
    config.check()?;
    let width = img.width as usize;
    let height = img.height as usize;
    if width == 0 || height == 0 {
        points.clear();
        return Ok(());
    }
    let rows = band_rows(height);
    let count = height.div_ceil(rows);
    if scratch.bands.len() < count {
        scratch.bands.resize_with(count, PointBand::default);
    }
    img.data
        .par_chunks(4 * width * rows)
        .zip(scratch.bands[..count].par_iter_mut())
        .with_max_len(1)
        .enumerate()
        .for_each(|(i, (src, band))| {
            band.points.clear();
            append_points(
                src,
                width,
                i * rows,
                config,
                &mut band.rows,
                &mut band.points,
            );
        });
    points.clear();
    for band in &scratch.bands[..count] {
        points.extend_from_slice(&band.points);
    }
    Ok(())
}

/// `feature[x]` = 1 where the pixel passes the white or the yellow test, else 0.
fn feature_row(src: &[u8], config: &LaneFeatureConfig, s: &mut LaneFeatureScratch) {
    let width = src.len() / 4;
    for v in [
        &mut s.white,
        &mut s.yellow,
        &mut s.white_sum,
        &mut s.yellow_sum,
    ] {
        v.resize(width + 1, 0);
    }
    s.feature.clear();
    s.feature.resize(width, 0);
    paint_row(src, &mut s.white[..width], &mut s.yellow[..width]);
    running_sums(&s.white[..width], &mut s.white_sum);
    running_sums(&s.yellow[..width], &mut s.yellow_sum);
    let gap = config.stripe_max_px as usize;
    let win = config.side_window_px as usize;
    // Left window [x - gap - win + 1, x - gap], right window [x + gap, x + gap + win - 1].
    let lo = gap + win - 1;
    let Some(hi) = width.checked_sub(gap + win) else {
        return;
    };
    if hi < lo {
        return;
    }
    window_tests(s, lo, hi - lo + 1, gap, win, config);
}

crate::simd::avx2_dispatch! {
fn paint_row(src: &[u8], white: &mut [u16], yellow: &mut [u16]) {
    for ((p, w), y) in src.chunks_exact(4).zip(white.iter_mut()).zip(yellow.iter_mut()) {
        let (wv, yv) = paint(p[0], p[1], p[2]);
        *w = wv as u16;
        *y = yv as u16;
    }
}
}

crate::simd::avx2_dispatch! {
fn window_tests(
    s: &mut LaneFeatureScratch,
    lo: usize,
    n: usize,
    gap: usize,
    win: usize,
    config: &LaneFeatureConfig,
) {
    let w = win as u16;
    let test = |t: PaintThreshold| (t.min as u16, t.margin as u16 * w);
    let ((w_min, w_need), (y_min, y_need)) = (test(config.white), test(config.yellow));
    // Sums: at most 64 * 255 each, so c * win, and a window sum plus margin * win, fit u16.
    fn window(sum: &[u16], at: usize, n: usize) -> &[u16] {
        &sum[at..at + n]
    }
    let (wl_hi, wl_lo) = (window(&s.white_sum, lo + 1 - gap, n), window(&s.white_sum, lo + 1 - gap - win, n));
    let (wr_hi, wr_lo) = (window(&s.white_sum, lo + gap + win, n), window(&s.white_sum, lo + gap, n));
    let (yl_hi, yl_lo) = (window(&s.yellow_sum, lo + 1 - gap, n), window(&s.yellow_sum, lo + 1 - gap - win, n));
    let (yr_hi, yr_lo) = (window(&s.yellow_sum, lo + gap + win, n), window(&s.yellow_sum, lo + gap, n));
    let (white, yellow) = (&s.white[lo..lo + n], &s.yellow[lo..lo + n]);
    let passes = |c: u16, left: u16, right: u16, min: u16, need: u16| {
        let scaled = c * w;
        c >= min && scaled >= left + need && scaled >= right + need
    };
    for (i, f) in s.feature[lo..lo + n].iter_mut().enumerate() {
        let white_pass = passes(
            white[i],
            wl_hi[i].wrapping_sub(wl_lo[i]),
            wr_hi[i].wrapping_sub(wr_lo[i]),
            w_min,
            w_need,
        );
        let yellow_pass = passes(
            yellow[i],
            yl_hi[i].wrapping_sub(yl_lo[i]),
            yr_hi[i].wrapping_sub(yr_lo[i]),
            y_min,
            y_need,
        );
        *f = (white_pass | yellow_pass) as u8;
    }
}
}

/// `sums[0] = 0`, `sums[x + 1] = values[0] + .. + values[x]`, wrapping.
fn running_sums(values: &[u16], sums: &mut [u16]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the running CPU has AVX2 (checked just above).
        unsafe { running_sums_avx2(values, sums) };
        return;
    }
    running_sums_scalar(values, sums, 0, 0);
}

fn running_sums_scalar(values: &[u16], sums: &mut [u16], from: usize, mut acc: u16) {
    sums[from] = acc;
    for (s, &v) in sums[from + 1..].iter_mut().zip(&values[from..]) {
        acc = acc.wrapping_add(v);
        *s = acc;
    }
}

/// Sixteen sums at a time: a prefix within each 128-bit half by three shifted adds, the low
/// half's total carried into the high half, then the total of everything before.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn running_sums_avx2(values: &[u16], sums: &mut [u16]) {
    use std::arch::x86_64::*;
    assert_eq!(sums.len(), values.len() + 1);
    sums[0] = 0;
    // Byte pairs 14, 15 (word 7 of each half) into every word of that half.
    let word7 = _mm256_setr_epi8(
        14, 15, 14, 15, 14, 15, 14, 15, 14, 15, 14, 15, 14, 15, 14, 15, 14, 15, 14, 15, 14, 15, 14,
        15, 14, 15, 14, 15, 14, 15, 14, 15,
    );
    let mut carry = _mm256_setzero_si256();
    let mut i = 0;
    while i + 16 <= values.len() {
        // SAFETY: 16 values from i (loop condition); 16 sums from i + 1 < sums.len().
        let mut x = unsafe { _mm256_loadu_si256(values.as_ptr().add(i) as *const __m256i) };
        x = _mm256_add_epi16(x, _mm256_slli_si256::<2>(x));
        x = _mm256_add_epi16(x, _mm256_slli_si256::<4>(x));
        x = _mm256_add_epi16(x, _mm256_slli_si256::<8>(x));
        // Low half's words to the high half (the low half zero), then its word 7 everywhere.
        let low_total = _mm256_shuffle_epi8(_mm256_permute2x128_si256::<0x08>(x, x), word7);
        x = _mm256_add_epi16(_mm256_add_epi16(x, low_total), carry);
        unsafe { _mm256_storeu_si256(sums.as_mut_ptr().add(i + 1) as *mut __m256i, x) };
        carry = _mm256_set1_epi16(_mm256_extract_epi16::<15>(x) as i16);
        i += 16;
    }
    let acc = sums[i];
    running_sums_scalar(values, sums, i, acc);
}

/// Calls `f(x)` for each pixel kept by the run-centre rule, left to right: the middle pixel of
/// an odd run, both middle pixels of an even one, and nothing for a run longer than
/// `2 * gap + 1` (whose half-lengths exceed `gap`).
fn for_each_run_centre(feature: &[u8], gap: usize, mut f: impl FnMut(usize)) {
    let mut emit = |start: usize, end: usize| {
        let n = end - start;
        if n / 2 <= gap {
            if n.is_multiple_of(2) {
                f(start + n / 2 - 1);
            }
            f(start + n / 2);
        }
    };
    let mut run_start = None;
    let mut x = 0;
    while x < feature.len() {
        // Eight pixels that continue the current state (all off outside a run, all on inside
        // one) change nothing.
        if x + 8 <= feature.len() {
            let word = u64::from_le_bytes(feature[x..x + 8].try_into().unwrap_or([1; 8]));
            let same = if run_start.is_some() {
                0x0101_0101_0101_0101
            } else {
                0
            };
            if word == same {
                x += 8;
                continue;
            }
        }
        match (feature[x] != 0, run_start) {
            (true, None) => run_start = Some(x),
            (false, Some(s)) => {
                emit(s, x);
                run_start = None;
            }
            _ => {}
        }
        x += 1;
    }
    if let Some(s) = run_start {
        emit(s, feature.len());
    }
}

/// Calls `f(x)` for each non-zero byte, left to right.
fn for_each_set(feature: &[u8], mut f: impl FnMut(usize)) {
    for (i, chunk) in feature.chunks(8).enumerate() {
        if chunk.iter().any(|&v| v != 0) {
            for (k, &v) in chunk.iter().enumerate() {
                if v != 0 {
                    f(8 * i + k);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The plain per-pixel implementation the fast one must equal.
    fn reference(img: &Rgba8, config: &LaneFeatureConfig) -> Gray8 {
        let width = img.width as usize;
        let mut out = Gray8::new(img.width, img.height).unwrap();
        let mut row = RowScratch::new(width);
        for (src, dst) in img
            .data
            .chunks_exact(4 * width)
            .zip(out.data.chunks_exact_mut(width))
        {
            row.features(src, config);
            if config.thin {
                row.keep_run_centres(config.stripe_max_px as usize, dst);
            } else {
                for (d, &f) in dst.iter_mut().zip(&row.feature) {
                    *d = if f { 255 } else { 0 };
                }
            }
        }
        out
    }

    /// Stripes of paint (white and yellow, 1 to 80 pixels wide) on noisy road of random shades.
    fn random_road(width: u32, height: u32, seed: u64) -> Rgba8 {
        let mut state = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut img = Rgba8::new(width, height).unwrap();
        for row in img.data.chunks_exact_mut(4 * width as usize) {
            let base = (next() % 200) as u8;
            let mut x = 0usize;
            while x < width as usize {
                let run = 1 + (next() % 80) as usize;
                let kind = next() % 4;
                for p in row.chunks_exact_mut(4).skip(x).take(run) {
                    let noise = (next() % 24) as u8;
                    let rgb = match kind {
                        0 => [230, 230, 235],
                        1 => [220, 180, 60],
                        _ => [base, base, base.saturating_add(8)],
                    };
                    for (c, v) in p.iter_mut().zip(rgb) {
                        *c = v.saturating_add(noise);
                    }
                    p[3] = 255;
                }
                x += run;
            }
        }
        img
    }

    #[test]
    fn equals_the_per_pixel_implementation() {
        let d = LaneFeatureConfig::default();
        let configs = [
            d,
            LaneFeatureConfig { thin: false, ..d },
            LaneFeatureConfig::new(1, 1, d.white, d.yellow, true).unwrap(),
            LaneFeatureConfig::new(64, 64, d.white, d.yellow, true).unwrap(),
            LaneFeatureConfig::new(7, 3, d.white, d.yellow, false).unwrap(),
        ];
        // Widths around the 16-lane blocks and narrower than the windows.
        for (seed, (w, h)) in [(1280, 12), (17, 5), (15, 3), (200, 9), (129, 7), (1, 2)]
            .into_iter()
            .enumerate()
        {
            let img = random_road(w, h, seed as u64 + 1);
            for config in &configs {
                let want = reference(&img, config);
                assert_eq!(
                    lane_features(&img, config).unwrap(),
                    want,
                    "{w}x{h} {config:?}"
                );
                let mut points = Vec::new();
                let mut scratch = LaneFeatureScratch::default();
                lane_feature_points_into(&img, config, &mut points, &mut scratch).unwrap();
                let listed = crate::stages::edge_list::cpu::edge_points(&want, None).unwrap();
                assert_eq!(points, listed, "{w}x{h} {config:?}");
            }
        }
    }

    #[test]
    fn points_in_row_bands_equal_one_thread_in_raster_order() {
        // Heights of one band, of several with a short last one, and of more bands than the
        // scratch held before (it grows, and a smaller frame after it uses the first bands).
        let d = LaneFeatureConfig::default();
        let mut scratch = LaneFeatureScratch::default();
        for (seed, (w, h)) in [(300, 7), (640, 181), (256, 700), (200, 33)]
            .into_iter()
            .enumerate()
        {
            let img = random_road(w, h, seed as u64 + 11);
            for config in [d, LaneFeatureConfig { thin: false, ..d }] {
                let mut one = Vec::new();
                lane_feature_points_into(
                    &img,
                    &config,
                    &mut one,
                    &mut LaneFeatureScratch::default(),
                )
                .unwrap();
                assert!(one.len() >= h as usize, "{w}x{h}: {} points", one.len());
                let mut banded = vec![7u32; 3];
                lane_feature_points_in_bands_into(
                    &img,
                    &config,
                    &mut banded,
                    &mut scratch,
                    Threads::Pool,
                )
                .unwrap();
                assert_eq!(banded, one, "{w}x{h} {config:?}");
            }
        }
        let bad = LaneFeatureConfig {
            side_window_px: 0,
            ..d
        };
        let img = random_road(64, 64, 3);
        assert!(lane_feature_points_in_bands_into(
            &img,
            &bad,
            &mut Vec::new(),
            &mut scratch,
            Threads::Pool
        )
        .is_err());
    }

    #[test]
    fn running_sums_wrap_like_the_scalar_loop() {
        let values: Vec<u16> = (0..1000u32)
            .map(|i| ((i * 7919) % 256) as u16 * 60)
            .collect();
        let mut fast = vec![0u16; values.len() + 1];
        running_sums(&values, &mut fast);
        let mut plain = vec![0u16; values.len() + 1];
        running_sums_scalar(&values, &mut plain, 0, 0);
        assert_eq!(fast, plain);
    }

    struct RowScratch {
        white: Vec<u32>,
        yellow: Vec<u32>,
        white_sum: Vec<u32>,
        yellow_sum: Vec<u32>,
        feature: Vec<bool>,
        left_run: Vec<usize>,
    }

    #[inline]
    fn passes(c: u32, left: u32, right: u32, win: u32, t: PaintThreshold) -> bool {
        let scaled = c * win;
        let need = t.margin as u32 * win;
        c >= t.min as u32 && scaled >= left + need && scaled >= right + need
    }

    impl RowScratch {
        fn new(width: usize) -> Self {
            Self {
                white: vec![0; width],
                yellow: vec![0; width],
                white_sum: vec![0; width + 1],
                yellow_sum: vec![0; width + 1],
                feature: vec![false; width],
                left_run: vec![0; width],
            }
        }

        fn features(&mut self, src: &[u8], config: &LaneFeatureConfig) {
            let width = self.white.len();
            for (x, p) in src.chunks_exact(4).enumerate() {
                let (w, y) = paint(p[0], p[1], p[2]);
                self.white[x] = w;
                self.yellow[x] = y;
                self.white_sum[x + 1] = self.white_sum[x] + w;
                self.yellow_sum[x + 1] = self.yellow_sum[x] + y;
            }
            self.feature.fill(false);
            let gap = config.stripe_max_px as usize;
            let win = config.side_window_px as usize;
            // Left window [x - gap - win + 1, x - gap], right window [x + gap, x + gap + win - 1].
            let lo = gap + win - 1;
            let Some(hi) = width.checked_sub(gap + win) else {
                return;
            };
            for x in lo..=hi {
                let window = |sum: &[u32]| {
                    (
                        sum[x - gap + 1] - sum[x + 1 - gap - win],
                        sum[x + gap + win] - sum[x + gap],
                    )
                };
                let (wl, wr) = window(&self.white_sum);
                let (yl, yr) = window(&self.yellow_sum);
                self.feature[x] = passes(self.white[x], wl, wr, win as u32, config.white)
                    || passes(self.yellow[x], yl, yr, win as u32, config.yellow);
            }
        }

        /// Keeps the centre of each run of features (the middle pixel, or both middle pixels of an
        /// even run, so that the mean is the run's centre) whose half-lengths are at most `gap`;
        /// `dst` gets 255 there and 0 elsewhere.
        fn keep_run_centres(&mut self, gap: usize, dst: &mut [u8]) {
            let mut run = 0;
            for (left, &f) in self.left_run.iter_mut().zip(&self.feature) {
                *left = run;
                run = if f { run + 1 } else { 0 };
            }
            let mut right = 0;
            for ((d, &f), &l) in dst.iter_mut().zip(&self.feature).zip(&self.left_run).rev() {
                let centre = l <= gap && right <= gap && l.abs_diff(right) <= 1;
                *d = if f && centre { 255 } else { 0 };
                right = if f { right + 1 } else { 0 };
            }
        }
    }
}
