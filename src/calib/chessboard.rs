//! Chessboard inner-corner detection, ordered like OpenCV's `findChessboardCorners` and refined
//! like `cornerSubPix`.
//!
//! 1. X-junction response (the ChESS detector: a 16-sample ring of radius 5) on a 2x2-averaged
//!    image (full resolution for small images, or when the half-size search finds nothing).
//! 2. Local maxima become candidates (subpixel by a quadratic fit of the response).
//! 3. A grid grows from a 2x2 seed by extrapolating whole rows/columns (quadratic along the
//!    grid, so perspective and barrel distortion are followed) and accepting a side only when
//!    every corner of it is found. Growth stops at the board's outer squares, whose corners are
//!    L- and T-junctions with no X response, so a board cut by the image edge yields a smaller
//!    grid and is rejected with the size found.
//! 4. A grid of the pattern's size must also show alternating dark and bright squares and
//!    convex, consistently oriented cells; otherwise it is never returned.
//! 5. Ordering as OpenCV's: rows of `cols` corners; the grid runs clockwise in the image
//!    (first row, then down), and the square inside the first corner's cell is dark (which
//!    fixes the half-turn when cols + rows is odd, e.g. 9x6); else the first corner is the
//!    upper-left one.

use std::fmt;

use super::subpix::{corner_subpix, SubPixConfig};
use super::Pattern;
use crate::frame::Gray8;

/// Why an image yields no corners.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Rejection {
    NoBoard,
    /// A smaller grid than the pattern: part of the board is outside the image or hidden.
    Partial {
        cols: usize,
        rows: usize,
    },
    /// All inner corners found but the outer squares run off the image (OpenCV needs them).
    CutOff {
        edge: &'static str,
    },
    /// More inner corners than the pattern has.
    TooLarge {
        cols: usize,
        rows: usize,
    },
    /// A grid of the right size whose squares do not alternate like a chessboard.
    NotChessboard,
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Rejection::NoBoard => write!(f, "no chessboard found"),
            Rejection::Partial { cols, rows } => write!(
                f,
                "only a {cols}x{rows} grid of inner corners found: the whole board is not visible"
            ),
            Rejection::TooLarge { cols, rows } => write!(
                f,
                "the board has more inner corners ({cols}x{rows}) than the pattern"
            ),
            Rejection::CutOff { edge } => write!(
                f,
                "the board's outer squares run off the {edge} edge of the image: the whole board is not visible"
            ),
            Rejection::NotChessboard => {
                write!(f, "a grid was found but its squares do not alternate like a chessboard")
            }
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct ChessboardConfig {
    pub subpix: SubPixConfig,
    /// Candidates whose response is below this fraction of the strongest are dropped.
    pub relative_threshold: f32,
    /// How much of each outer square (in squares, extrapolated) must lie inside the image.
    /// 0.2 rejects what OpenCV rejects on the Udacity set (see `outer_squares_cut`); 0 only
    /// asks that every corner's refinement window fits (enough for a homography).
    pub outer_square_fraction: f64,
}

impl Default for ChessboardConfig {
    fn default() -> Self {
        Self {
            subpix: SubPixConfig::default(),
            relative_threshold: 0.08,
            outer_square_fraction: 0.2,
        }
    }
}

/// Finds the pattern's inner corners, OpenCV-ordered and subpixel-refined.
pub fn find_chessboard(
    img: &Gray8,
    pattern: Pattern,
    params: &ChessboardConfig,
) -> Result<Vec<[f64; 2]>, Rejection> {
    let mut corners = find_chessboard_coarse(img, pattern, params)?;
    // cornerSubPix with a window reaching the next corner converges on the wrong edges (on a
    // rendered board with 13 px squares OpenCV's 11 gives 1.6 px mean error, up to 8 px), so
    // small squares get a window of at most 0.62 times the distance to the nearest grid
    // neighbour (0.22 px mean there). Squares of 18 px and more, as in every Udacity photo,
    // keep OpenCV's window.
    let halves = adaptive_half_windows(&corners, pattern, params.subpix.half_window);
    let mut sizes: Vec<usize> = halves.clone();
    sizes.sort_unstable();
    sizes.dedup();
    for w in sizes {
        let idx: Vec<usize> = (0..corners.len()).filter(|&i| halves[i] == w).collect();
        let mut group: Vec<[f64; 2]> = idx.iter().map(|&i| corners[i]).collect();
        let sp = SubPixConfig {
            half_window: w,
            ..params.subpix
        };
        corner_subpix(img, &mut group, &sp);
        for (k, &i) in idx.iter().enumerate() {
            corners[i] = group[k];
        }
    }
    Ok(corners)
}

fn adaptive_half_windows(c: &[[f64; 2]], pattern: Pattern, max: usize) -> Vec<usize> {
    let (cols, rows) = (pattern.cols, pattern.rows);
    (0..c.len())
        .map(|i| {
            let (r, k) = (i / cols, i % cols);
            let mut s = f64::MAX;
            let mut near = |j: usize| s = s.min(dist(c[i], c[j]));
            if k > 0 {
                near(i - 1);
            }
            if k + 1 < cols {
                near(i + 1);
            }
            if r > 0 {
                near(i - cols);
            }
            if r + 1 < rows {
                near(i + cols);
            }
            ((0.62 * s).floor() as usize).clamp(2, max.max(2))
        })
        .collect()
}

/// As [`find_chessboard`] without the final `cornerSubPix` step (positions to ~1 px).
pub fn find_chessboard_coarse(
    img: &Gray8,
    pattern: Pattern,
    params: &ChessboardConfig,
) -> Result<Vec<[f64; 2]>, Rejection> {
    // (downscale, ring): the half-size search first, then full resolution, then a smaller
    // ring for squares of 7 to 12 px.
    let scales: &[(usize, &Ring)] = if img.width >= 640 && img.height >= 360 {
        &[(2, &RING), (1, &RING), (1, &RING3)]
    } else {
        &[(1, &RING), (1, &RING3)]
    };
    // Corners must keep their refinement window inside the image.
    let margin = params.subpix.half_window as f64 + 1.0;
    let mut worst = Rejection::NoBoard;
    let mut seen_spacing = 0.0f64;
    for &(s, ring) in scales {
        // Squares already seen bigger than the small ring's range: it would find nothing more.
        if ring.1 == 3
            && (seen_spacing > 14.0
                || !matches!(worst, Rejection::NoBoard | Rejection::Partial { .. }))
        {
            break;
        }
        let work = if s == 2 { half(img) } else { img.clone() };
        let cands = candidates(&work, s, ring, params.relative_threshold);
        match find_grid(
            img,
            &cands,
            pattern,
            margin,
            params.outer_square_fraction,
            &mut seen_spacing,
        ) {
            Ok(c) => return Ok(c),
            // The board was seen at this scale: full resolution would not see more of it.
            Err(r @ Rejection::CutOff { .. }) => return Err(r),
            Err(r) => worst = more_informative(worst, r),
        }
    }
    Err(worst)
}

fn more_informative(a: Rejection, b: Rejection) -> Rejection {
    let rank = |r: &Rejection| match r {
        Rejection::NoBoard => (0, 0),
        Rejection::Partial { cols, rows } => (1, cols * rows),
        Rejection::CutOff { .. } => (2, 0),
        Rejection::NotChessboard => (3, 0),
        Rejection::TooLarge { .. } => (4, 0),
    };
    if rank(&b) > rank(&a) {
        b
    } else {
        a
    }
}

/// 2x2 box average (pixel (x, y) covers full-resolution pixels 2x..2x+1).
fn half(img: &Gray8) -> Gray8 {
    let w = (img.width / 2) as usize;
    let h = (img.height / 2) as usize;
    let sw = img.width as usize;
    let mut data = vec![0u8; w * h];
    for y in 0..h {
        let r0 = &img.data[2 * y * sw..];
        let r1 = &img.data[(2 * y + 1) * sw..];
        for x in 0..w {
            let s =
                r0[2 * x] as u32 + r0[2 * x + 1] as u32 + r1[2 * x] as u32 + r1[2 * x + 1] as u32;
            data[y * w + x] = ((s + 2) / 4) as u8;
        }
    }
    Gray8 {
        width: w as u32,
        height: h as u32,
        data,
    }
}

type Ring = ([(isize, isize); 16], usize);

/// Radius 5 (ChESS's ring) and radius 3 (for small squares), with their radius.
const RING: Ring = (RING5, 5);
const RING3: Ring = (
    [
        (3, 0),
        (3, 1),
        (2, 2),
        (1, 3),
        (0, 3),
        (-1, 3),
        (-2, 2),
        (-3, 1),
        (-3, 0),
        (-3, -1),
        (-2, -2),
        (-1, -3),
        (0, -3),
        (1, -3),
        (2, -2),
        (3, -1),
    ],
    3,
);

const RING5: [(isize, isize); 16] = [
    (5, 0),
    (5, 2),
    (4, 4),
    (2, 5),
    (0, 5),
    (-2, 5),
    (-4, 4),
    (-5, 2),
    (-5, 0),
    (-5, -2),
    (-4, -4),
    (-2, -5),
    (0, -5),
    (2, -5),
    (4, -4),
    (5, -2),
];

/// ChESS response: high where four alternating sectors meet (an X-junction), negative on
/// edges, blobs and L/T-junctions.
fn chess_response(img: &Gray8, ring: &Ring) -> Vec<f32> {
    match ring.1 {
        3 => chess_response_r::<3>(img, &ring.0),
        _ => chess_response_r::<5>(img, &ring.0),
    }
}

/// The radius as a constant lets the compiler drop the bounds checks of the inner loop.
fn chess_response_r<const R: usize>(img: &Gray8, ring: &[(isize, isize); 16]) -> Vec<f32> {
    let w = img.width as usize;
    let h = img.height as usize;
    let mut out = vec![0f32; w * h];
    if w <= 2 * R + 2 || h <= 2 * R + 2 {
        return out;
    }
    let offs: [isize; 16] = std::array::from_fn(|k| ring[k].1 * w as isize + ring[k].0);
    let d = &img.data;
    for y in R..h - R {
        for x in R..w - R {
            let c = (y * w + x) as isize;
            let mut s = [0i32; 16];
            for k in 0..16 {
                s[k] = d[(c + offs[k]) as usize] as i32;
            }
            let mut sr = 0;
            for n in 0..4 {
                sr += ((s[n] + s[n + 8]) - (s[n + 4] + s[n + 12])).abs();
            }
            let mut dr = 0;
            for n in 0..8 {
                dr += (s[n] - s[n + 8]).abs();
            }
            let ring_mean: i32 = s.iter().sum();
            let ci = c as usize;
            let local = d[ci] as i32
                + d[ci - 1] as i32
                + d[ci + 1] as i32
                + d[ci - w] as i32
                + d[ci + w] as i32;
            // 16 * |ring mean - local mean| = |ring sum - 16/5 local sum|
            let mr = (ring_mean as f32 - local as f32 * 3.2).abs();
            out[ci] = sr as f32 - dr as f32 - mr;
        }
    }
    out
}

#[derive(Clone, Copy, Debug)]
struct Candidate {
    p: [f64; 2],
    response: f32,
}

/// Local maxima of the response, in full-resolution pixel coordinates, strongest first.
fn candidates(work: &Gray8, scale: usize, ring: &Ring, rel: f32) -> Vec<Candidate> {
    let r = chess_response(work, ring);
    let w = work.width as usize;
    let h = work.height as usize;
    let max = r.iter().copied().fold(0f32, f32::max);
    if max <= 0.0 {
        return Vec::new();
    }
    let thr = (max * rel).max(1.0);
    let mut out = Vec::new();
    const NMS: isize = 3;
    for y in 6..h.saturating_sub(6) {
        for x in 6..w.saturating_sub(6) {
            let v = r[y * w + x];
            if v < thr {
                continue;
            }
            let mut is_max = true;
            'n: for dy in -NMS..=NMS {
                for dx in -NMS..=NMS {
                    if dx == 0 && dy == 0 {
                        continue;
                    }
                    let q = r[(y as isize + dy) as usize * w + (x as isize + dx) as usize];
                    // Ties broken towards the first pixel in raster order.
                    if q > v || (q == v && (dy < 0 || (dy == 0 && dx < 0))) {
                        is_max = false;
                        break 'n;
                    }
                }
            }
            if !is_max {
                continue;
            }
            let at = |dx: isize, dy: isize| {
                r[(y as isize + dy) as usize * w + (x as isize + dx) as usize] as f64
            };
            let peak = |m: f64, c: f64, p: f64| {
                let den = m - 2.0 * c + p;
                if den < 0.0 {
                    (0.5 * (m - p) / den).clamp(-0.5, 0.5)
                } else {
                    0.0
                }
            };
            let ox = peak(at(-1, 0), at(0, 0), at(1, 0));
            let oy = peak(at(0, -1), at(0, 0), at(0, 1));
            let s = scale as f64;
            out.push(Candidate {
                p: [
                    (x as f64 + ox + 0.5) * s - 0.5,
                    (y as f64 + oy + 0.5) * s - 0.5,
                ],
                response: v,
            });
        }
    }
    out.sort_by(|a, b| b.response.total_cmp(&a.response));
    out.truncate(2000);
    out
}

type Grid = Vec<Vec<usize>>;

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

fn transpose(g: &Grid) -> Grid {
    let (r, c) = (g.len(), g[0].len());
    (0..c).map(|j| (0..r).map(|i| g[i][j]).collect()).collect()
}

/// Uniform-bucket index of the candidates for radius queries.
struct Index {
    cell: f64,
    cols: usize,
    rows: usize,
    buckets: Vec<Vec<usize>>,
}

impl Index {
    fn new(pts: &[Candidate], w: u32, h: u32, cell: f64) -> Self {
        let cols = (w as f64 / cell).ceil() as usize + 1;
        let rows = (h as f64 / cell).ceil() as usize + 1;
        let mut buckets = vec![Vec::new(); cols * rows];
        for (i, c) in pts.iter().enumerate() {
            let bx = ((c.p[0] / cell).max(0.0) as usize).min(cols - 1);
            let by = ((c.p[1] / cell).max(0.0) as usize).min(rows - 1);
            buckets[by * cols + bx].push(i);
        }
        Self {
            cell,
            cols,
            rows,
            buckets,
        }
    }

    /// Nearest candidate within `radius` that `ok` accepts.
    fn nearest(
        &self,
        pts: &[Candidate],
        p: [f64; 2],
        radius: f64,
        ok: impl Fn(usize) -> bool,
    ) -> Option<usize> {
        if !p[0].is_finite() || !p[1].is_finite() {
            return None;
        }
        let x0 = ((p[0] - radius) / self.cell).floor().max(0.0) as usize;
        let y0 = ((p[1] - radius) / self.cell).floor().max(0.0) as usize;
        let x1 = (((p[0] + radius) / self.cell).floor().max(0.0) as usize).min(self.cols - 1);
        let y1 = (((p[1] + radius) / self.cell).floor().max(0.0) as usize).min(self.rows - 1);
        let mut best: Option<(usize, f64)> = None;
        for by in y0..=y1 {
            for bx in x0..=x1 {
                for &i in &self.buckets[by * self.cols + bx] {
                    let d = dist(pts[i].p, p);
                    if d <= radius && ok(i) && best.is_none_or(|(_, bd)| d < bd) {
                        best = Some((i, d));
                    }
                }
            }
        }
        best.map(|(i, _)| i)
    }
}

/// Appends a row below the grid when every corner of it is found.
fn extend_bottom(g: &Grid, pts: &[Candidate], index: &Index, used: &[bool]) -> Option<Vec<usize>> {
    let n = g.len();
    let mut row = Vec::with_capacity(g[0].len());
    for k in 0..g[0].len() {
        let a = pts[g[n - 1][k]].p;
        let b = pts[g[n - 2][k]].p;
        let step = dist(a, b);
        let linear = [2.0 * a[0] - b[0], 2.0 * a[1] - b[1]];
        let mut guesses = vec![];
        if n >= 3 {
            let c = pts[g[n - 3][k]].p;
            guesses.push([
                3.0 * a[0] - 3.0 * b[0] + c[0],
                3.0 * a[1] - 3.0 * b[1] + c[1],
            ]);
        }
        guesses.push(linear);
        let radius = 0.3 * step;
        let found = guesses
            .iter()
            .find_map(|&p| index.nearest(pts, p, radius, |i| !used[i] && !row.contains(&i)))?;
        // The new step must look like the last one (no jump across a gap).
        let ratio = dist(pts[found].p, a) / step;
        if !(0.5..=1.6).contains(&ratio) {
            return None;
        }
        row.push(found);
    }
    Some(row)
}

fn grow(mut g: Grid, pts: &[Candidate], index: &Index, used: &mut [bool], limit: usize) -> Grid {
    loop {
        let mut grew = false;
        for side in 0..4 {
            if g.len() > limit || g[0].len() > limit {
                return g;
            }
            // Bring the side to the bottom, extend, put it back.
            let mut t = match side {
                0 => g.clone(),
                1 => g.iter().rev().cloned().collect(),
                2 => transpose(&g),
                _ => transpose(&g).into_iter().rev().collect(),
            };
            if let Some(row) = extend_bottom(&t, pts, index, used) {
                for &i in &row {
                    used[i] = true;
                }
                t.push(row);
                g = match side {
                    0 => t,
                    1 => t.into_iter().rev().collect(),
                    2 => transpose(&t),
                    _ => transpose(&t.into_iter().rev().collect()),
                };
                grew = true;
            }
        }
        if !grew {
            return g;
        }
    }
}

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Every cell a convex quadrilateral, all turning the same way.
fn cells_consistent(p: &[Vec<[f64; 2]>]) -> bool {
    let mut sign = 0.0;
    for r in 0..p.len() - 1 {
        for c in 0..p[0].len() - 1 {
            let q = [p[r][c], p[r][c + 1], p[r + 1][c + 1], p[r + 1][c]];
            for k in 0..4 {
                let z = cross(q[k], q[(k + 1) % 4], q[(k + 2) % 4]);
                if z == 0.0 {
                    return false;
                }
                if sign == 0.0 {
                    sign = z.signum();
                } else if z.signum() != sign {
                    return false;
                }
            }
        }
    }
    true
}

/// At least a fifth of each outer square (extrapolated one step beyond the inner grid) must
/// lie inside the image, and every corner's refinement window too. OpenCV accepts boards
/// whose outer squares are clipped (calibration2 and 3 of the Udacity set keep 0.56 of a
/// square) but not boards whose edge corners touch the image border (calibration4: 0.08).
fn outer_squares_cut(
    p: &[Vec<[f64; 2]>],
    w: u32,
    h: u32,
    margin: f64,
    visible: f64,
) -> Option<&'static str> {
    let (rows, cols) = (p.len(), p[0].len());
    let k = visible;
    let out = |a: [f64; 2], b: [f64; 2]| [a[0] + k * (a[0] - b[0]), a[1] + k * (a[1] - b[1])];
    let mut outer = Vec::new();
    for r in 0..rows {
        outer.push(out(p[r][0], p[r][1]));
        outer.push(out(p[r][cols - 1], p[r][cols - 2]));
    }
    for c in 0..cols {
        outer.push(out(p[0][c], p[1][c]));
        outer.push(out(p[rows - 1][c], p[rows - 2][c]));
    }
    for (r, dr) in [(0, 1), (rows - 1, rows - 2)] {
        for (c, dc) in [(0, 1), (cols - 1, cols - 2)] {
            let a = p[r][c];
            let d = [
                a[0] + k * ((a[0] - p[r][dc][0]) + (a[0] - p[dr][c][0])),
                a[1] + k * ((a[1] - p[r][dc][1]) + (a[1] - p[dr][c][1])),
            ];
            outer.push(d);
        }
    }
    let (wm, hm) = (w as f64 - 1.0, h as f64 - 1.0);
    for row in p {
        for &a in row {
            outer.push(a);
            outer.push([a[0] - margin, a[1] - margin]);
            outer.push([a[0] + margin, a[1] + margin]);
        }
    }
    for q in outer {
        if q[0] < 0.0 {
            return Some("left");
        }
        if q[0] > wm {
            return Some("right");
        }
        if q[1] < 0.0 {
            return Some("top");
        }
        if q[1] > hm {
            return Some("bottom");
        }
    }
    None
}

fn mean_around(img: &Gray8, p: [f64; 2]) -> f64 {
    let (w, h) = (img.width as isize, img.height as isize);
    let (cx, cy) = (p[0].round() as isize, p[1].round() as isize);
    let mut s = 0.0;
    let mut n = 0.0;
    for dy in -1..=1 {
        for dx in -1..=1 {
            let (x, y) = ((cx + dx).clamp(0, w - 1), (cy + dy).clamp(0, h - 1));
            s += img.data[(y * w + x) as usize] as f64;
            n += 1.0;
        }
    }
    s / n
}

/// Mean intensity at each cell centre, `[row][col]`.
fn cell_values(img: &Gray8, p: &[Vec<[f64; 2]>]) -> Vec<Vec<f64>> {
    (0..p.len() - 1)
        .map(|r| {
            (0..p[0].len() - 1)
                .map(|c| {
                    let q = [p[r][c], p[r][c + 1], p[r + 1][c + 1], p[r + 1][c]];
                    let centre = [
                        q.iter().map(|v| v[0]).sum::<f64>() / 4.0,
                        q.iter().map(|v| v[1]).sum::<f64>() / 4.0,
                    ];
                    mean_around(img, centre)
                })
                .collect()
        })
        .collect()
}

/// Neighbouring cells must differ with alternating sign (a chessboard, not any lattice).
fn alternates(v: &[Vec<f64>]) -> bool {
    let mut agree = 0;
    let mut total = 0;
    // Sign of (even cell - odd cell) per pair, majority decides which parity is dark.
    let mut votes = 0i32;
    let mut diffs = Vec::new();
    for r in 0..v.len() {
        for c in 0..v[0].len() {
            for (r2, c2) in [(r + 1, c), (r, c + 1)] {
                if r2 >= v.len() || c2 >= v[0].len() {
                    continue;
                }
                let d = if (r + c) % 2 == 0 {
                    v[r][c] - v[r2][c2]
                } else {
                    v[r2][c2] - v[r][c]
                };
                votes += if d > 0.0 { 1 } else { -1 };
                diffs.push(d);
            }
        }
    }
    let s = if votes >= 0 { 1.0 } else { -1.0 };
    for d in diffs {
        total += 1;
        if d * s > 8.0 {
            agree += 1;
        }
    }
    total > 0 && agree * 10 >= total * 9
}

fn find_grid(
    img: &Gray8,
    pts: &[Candidate],
    pattern: Pattern,
    margin: f64,
    visible: f64,
    seen_spacing: &mut f64,
) -> Result<Vec<[f64; 2]>, Rejection> {
    if pts.len() < 4 {
        return Err(Rejection::NoBoard);
    }
    let index = Index::new(pts, img.width, img.height, 32.0);
    let limit = pattern.cols.max(pattern.rows) + 1;
    let mut worst = Rejection::NoBoard;
    let mut used = vec![false; pts.len()];
    let n_seeds = pts.len().min(60);
    // Corners of a failed grid that held half the pattern or more: seeding there again would
    // regrow the same (partial) board.
    let mut covered = vec![false; pts.len()];
    for seed in 0..n_seeds {
        if covered[seed] {
            continue;
        }
        let c = pts[seed].p;
        // Nearest neighbours of the seed.
        let mut near: Vec<(usize, f64)> = (0..pts.len())
            .filter(|&i| i != seed)
            .map(|i| (i, dist(pts[i].p, c)))
            .filter(|&(_, d)| d > 4.0)
            .collect();
        if near.len() < 3 {
            continue;
        }
        near.sort_by(|a, b| a.1.total_cmp(&b.1));
        near.truncate(8);
        let mut tried = 0;
        'seed: for a in 0..near.len().min(4) {
            for b in a + 1..near.len() {
                let (ia, da) = near[a];
                let (ib, db) = near[b];
                let (pa, pb) = (pts[ia].p, pts[ib].p);
                let ratio = da / db;
                let cosang =
                    ((pa[0] - c[0]) * (pb[0] - c[0]) + (pa[1] - c[1]) * (pb[1] - c[1])) / (da * db);
                if !(0.5..=2.0).contains(&ratio) || cosang.abs() > 0.7 {
                    continue;
                }
                let diag = [pa[0] + pb[0] - c[0], pa[1] + pb[1] - c[1]];
                let Some(id) = index.nearest(pts, diag, 0.3 * da.min(db), |i| {
                    i != seed && i != ia && i != ib
                }) else {
                    continue;
                };
                tried += 1;
                used.iter_mut().for_each(|u| *u = false);
                for i in [seed, ia, ib, id] {
                    used[i] = true;
                }
                let g = grow(
                    vec![vec![seed, ia], vec![ib, id]],
                    pts,
                    &index,
                    &mut used,
                    limit,
                );
                match accept(img, pts, &g, pattern, margin, visible) {
                    Ok(corners) => return Ok(corners),
                    // The whole grid was found: other seeds would find the same board.
                    Err(r @ Rejection::CutOff { .. }) => return Err(r),
                    Err(r) => worst = more_informative(worst, r),
                }
                if 2 * g.len() * g[0].len() >= pattern.count() {
                    g.iter().flatten().for_each(|&i| covered[i] = true);
                    let step = dist(pts[g[0][0]].p, pts[g[0][1]].p)
                        .min(dist(pts[g[0][0]].p, pts[g[1][0]].p));
                    *seen_spacing = seen_spacing.max(step);
                }
                if tried >= 2 {
                    break 'seed;
                }
            }
        }
    }
    Err(worst)
}

fn accept(
    img: &Gray8,
    pts: &[Candidate],
    g: &Grid,
    pattern: Pattern,
    margin: f64,
    visible: f64,
) -> Result<Vec<[f64; 2]>, Rejection> {
    let (gr, gc) = (g.len(), g[0].len());
    let fits = |c: usize, r: usize| c == pattern.cols && r == pattern.rows;
    let grid: Grid = if fits(gc, gr) {
        g.clone()
    } else if fits(gr, gc) {
        transpose(g)
    } else {
        let (c, r) = if gc >= gr { (gc, gr) } else { (gr, gc) };
        let (pc, pr) = if pattern.cols >= pattern.rows {
            (pattern.cols, pattern.rows)
        } else {
            (pattern.rows, pattern.cols)
        };
        // A few stray X-junctions are not a board.
        let board_like = r >= 3 && c * r * 3 >= pattern.count();
        return Err(if c >= pc && r >= pr {
            Rejection::TooLarge { cols: c, rows: r }
        } else if !board_like {
            Rejection::NoBoard
        } else {
            Rejection::Partial {
                cols: gc.max(gr),
                rows: gc.min(gr),
            }
        });
    };
    let p: Vec<Vec<[f64; 2]>> = grid
        .iter()
        .map(|row| row.iter().map(|&i| pts[i].p).collect())
        .collect();
    if !cells_consistent(&p) {
        return Err(Rejection::NotChessboard);
    }
    if let Some(edge) = outer_squares_cut(&p, img.width, img.height, margin, visible) {
        return Err(Rejection::CutOff { edge });
    }
    let values = cell_values(img, &p);
    if !alternates(&values) {
        return Err(Rejection::NotChessboard);
    }
    Ok(order(p, pattern, &values))
}

/// OpenCV's order: rows of `cols` corners, clockwise in the image, dark first cell.
fn order(mut p: Vec<Vec<[f64; 2]>>, pattern: Pattern, values: &[Vec<f64>]) -> Vec<[f64; 2]> {
    let (rows, cols) = (p.len(), p[0].len());
    let mut v: Vec<Vec<f64>> = values.to_vec();
    // Clockwise: going along the first row then down turns right (positive in y-down axes).
    if cross(p[0][0], p[0][1], p[1][0]) < 0.0 {
        p.iter_mut().for_each(|r| r.reverse());
        v.iter_mut().for_each(|r| r.reverse());
    }
    let rotate = |p: &mut Vec<Vec<[f64; 2]>>, v: &mut Vec<Vec<f64>>| {
        p.reverse();
        p.iter_mut().for_each(|r| r.reverse());
        v.reverse();
        v.iter_mut().for_each(|r| r.reverse());
    };
    if (pattern.cols + pattern.rows) % 2 == 1 {
        // The first and last cells differ in colour; the dark one comes first.
        if v[0][0] > v[rows - 2][cols - 2] {
            rotate(&mut p, &mut v);
        }
    } else {
        let (a, b) = (p[0][0], p[rows - 1][cols - 1]);
        if b[0] + b[1] < a[0] + a[1] {
            rotate(&mut p, &mut v);
        }
    }
    p.into_iter().flatten().collect()
}

/// The homography from one photo of a board to another (e.g. a perspective view to a
/// top-down view): the pattern is found in both and its corners matched by index.
pub fn homography_between(
    src: &Gray8,
    dst: &Gray8,
    pattern: Pattern,
    ransac_threshold: Option<f64>,
    params: &ChessboardConfig,
) -> super::Result<super::homography::HomographyFit> {
    let a = find_chessboard(src, pattern, params).map_err(|r| super::CalibError::Board {
        image: "source image".into(),
        reason: r.to_string(),
    })?;
    let b = find_chessboard(dst, pattern, params).map_err(|r| super::CalibError::Board {
        image: "destination image".into(),
        reason: r.to_string(),
    })?;
    super::homography::find_homography(&a, &b, ransac_threshold)
}
