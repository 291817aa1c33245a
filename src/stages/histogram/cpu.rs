use super::HistogramConfig;
use crate::error::Result;
use crate::frame::Gray8;

/// Per-column count of pixels above the threshold in rows `[y0, y1)`.
pub fn column_histogram(img: &Gray8, params: &HistogramConfig) -> Result<Vec<u32>> {
    params.check(img.height)?;
    let mut counts = vec![0u32; img.width as usize];
    for y in params.y0..params.y1 {
        for (c, &v) in counts.iter_mut().zip(img.row(y)) {
            *c += (v > params.threshold) as u32;
        }
    }
    Ok(counts)
}
