//! CPU twin of the lane-feature stage: per row, prefix sums of the two paint channels give every
//! window sum in O(1); then the same integer tests and run-centre rule as the shader.

use super::{paint, LaneFeatureConfig, PaintThreshold};
use crate::error::Result;
use crate::frame::{Gray8, Rgba8};

/// The feature mask of an RGBA bird's-eye frame (255 = lane-marking feature).
pub fn lane_features(img: &Rgba8, config: &LaneFeatureConfig) -> Result<Gray8> {
    config.check()?;
    let width = img.width as usize;
    let mut out = Gray8::new(img.width, img.height)?;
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
    Ok(out)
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
