// canny: cv2.Canny (aperture 3) on packed 8-bit gray, on 32x32-pixel tiles held as bit planes
// (one word a tile row: bit i is pixel 32 tx + i):
//   detect     one invocation a tile: Sobel (BORDER_REPLICATE), magnitude, OpenCV's sector
//              test and thresholds, row after row down the tile from three source rows kept
//              in registers; writes the tile's candidate plane (weak or strong), strong plane,
//              edge columns and whether it has weak pixels
//   hysteresis one invocation a listed tile: the tile's hysteresis with the strong pixels of
//              the eight tiles around it; a tile that promotes something lists those of its
//              neighbours whose halo it grew and that still have weak pixels for the next
//              dispatch. Dispatched
//              indirectly, again and again, until a dispatch lists no tile (a fixed point
//              equals OpenCV's stack-based result: every candidate 8-connected to a strong one)
//   hysteresis_start, hysteresis_resume, hysteresis_control  one invocation each, around
//              the hysteresis dispatches: start lists every tile with weak pixels; control
//              sizes the next dispatch to the tiles listed for it (none once a dispatch listed
//              nothing), so the whole loop is recorded up front and runs without a host round
//              trip; `control` tells the host whether it settled
//   finalize   strong plane -> 255, else 0, into a packed gray edge image
// Shape (lavapipe runs 8 invocations in SIMD lanes; every load from a buffer is a scalar loop
// over the lanes, stores and arithmetic are cheap): each source word is loaded about once
// (the old per-word Sobel and NMS kernels loaded 27 words per 4 pixels), the gradients and
// the state never go through memory, and hysteresis works on 32 pixels a bit operation.

struct Params {
    width: u32,
    height: u32,
    stride: u32, // words a gray row
    low: i32,
    high: i32,
    l2: u32,
    tiles_x: u32, // 32-pixel tiles a row (words a plane row)
    tiles_y: u32, // 32-row tiles a column
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> src: array<u32>;
// Candidate plane (weak or strong), (32 tiles_y) x tiles_x words, written once by detect.
@group(0) @binding(2) var<storage, read_write> cand: array<u32>;
// Strong plane, same layout; read by the neighbouring tiles while a dispatch runs.
@group(0) @binding(3) var<storage, read_write> strong: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> dst: array<u32>;
// control[0]: tiles changed so far; [1]: dispatches that ran; [2]: 1 once a dispatch listed
// no tile for the next (the fixed point).
@group(0) @binding(5) var<storage, read_write> control: array<atomic<u32>>;
// Indirect dispatch arguments of the hysteresis kernel (x, y, z workgroups).
@group(0) @binding(6) var<storage, read_write> hysteresis_args: array<u32>;
// Per tile: its strong pixels of column 0 (word 2 t, bit r for row r) and of column 31
// (word 2 t + 1), so a neighbour reads one word instead of 32.
@group(0) @binding(7) var<storage, read_write> edge_cols: array<atomic<u32>>;

// Tile lists, by dispatch parity p: work[p] tiles listed, then for tiles t < N (N = tiles_x
// tiles_y) the lists (entries ty << 16 | tx), the "listed" marks, and whether a tile still
// has weak pixels (list_base, mark_base, open_base).
@group(0) @binding(8) var<storage, read_write> work: array<atomic<u32>>;

const TG22: i32 = 13573;
const TILE: u32 = 32u;

fn unpack(w: u32) -> vec4<i32> {
    return vec4<i32>((vec4<u32>(w) >> vec4<u32>(0u, 8u, 16u, 24u)) & vec4<u32>(0xffu));
}

// Source pixels of the ten words 8 tx - 1 ..= 8 tx + 8 of row y (BORDER_REPLICATE: pixels
// outside the frame take the first or last pixel of the row), four a vector.
fn source_row(tx: u32, y: u32) -> array<vec4<i32>, 10> {
    let row = y * params.stride;
    let w0 = tx * 8u;
    var words: array<u32, 10>;
    for (var k = 0u; k < 10u; k = k + 1u) {
        words[k] = src[row + u32(clamp(i32(w0 + k) - 1, 0, i32(params.stride) - 1))];
    }
    let last = params.width - 1u;
    let rel = i32(last >> 2u) - i32(w0) + 1;
    var pick = words[0];
    for (var k = 1; k < 10; k = k + 1) {
        pick = select(pick, words[k], rel == k);
    }
    let px_last = vec4<i32>(i32((pick >> (8u * (last & 3u))) & 0xffu));
    // Only tile 0 has pixels left of the frame, and its word 1 is the row's first word.
    let px_first = vec4<i32>(i32(words[1] & 0xffu));
    let x0 = i32(tx * TILE) - 4;
    var p: array<vec4<i32>, 10>;
    for (var k = 0; k < 10; k = k + 1) {
        let x = vec4<i32>(x0 + 4 * k) + vec4<i32>(0, 1, 2, 3);
        let v = select(unpack(words[k]), px_first, x < vec4<i32>(0));
        p[k] = select(v, px_last, x > vec4<i32>(i32(last)));
    }
    return p;
}

// Magnitudes of a row's pixels 32 tx ..= 32 tx + 31 (m), 32 tx - 1 (l) and 32 tx + 32 (r);
// 0 outside the frame (OpenCV's zeroed border).
struct MagRow {
    m: array<vec4<i32>, 8>,
    l: i32,
    r: i32,
}

struct GradRow {
    mag: MagRow,
    dx: array<vec4<i32>, 8>,
    dy: array<vec4<i32>, 8>,
}

fn magnitude(dx: vec4<i32>, dy: vec4<i32>) -> vec4<i32> {
    return select(abs(dx) + abs(dy), dx * dx + dy * dy, params.l2 != 0u);
}

// Sobel of one row from its three source rows a (above), b, c (below).
fn gradients(a: array<vec4<i32>, 10>, b: array<vec4<i32>, 10>, c: array<vec4<i32>, 10>, tx: u32, inside: bool) -> GradRow {
    var vs: array<vec4<i32>, 10>;
    var vd: array<vec4<i32>, 10>;
    for (var k = 0u; k < 10u; k = k + 1u) {
        vs[k] = a[k] + 2 * b[k] + c[k];
        vd[k] = c[k] - a[k];
    }
    var out: GradRow;
    let x0 = i32(tx * TILE);
    let width = vec4<i32>(i32(params.width));
    for (var k = 1u; k < 9u; k = k + 1u) {
        let s = vs[k];
        let d = vd[k];
        let dx = vec4<i32>(s.yzw, vs[k + 1u].x) - vec4<i32>(vs[k - 1u].w, s.xyz);
        let dy = vec4<i32>(vd[k - 1u].w, d.xyz) + 2 * d + vec4<i32>(d.yzw, vd[k + 1u].x);
        let x = vec4<i32>(x0 + 4 * i32(k - 1u)) + vec4<i32>(0, 1, 2, 3);
        out.mag.m[k - 1u] = select(vec4<i32>(0), magnitude(dx, dy), vec4<bool>(inside) & (x < width));
        out.dx[k - 1u] = dx;
        out.dy[k - 1u] = dy;
    }
    // Pixel 32 tx - 1 (word 0, byte 3) and 32 tx + 32 (word 9, byte 0).
    let ends = magnitude(
        vec4<i32>(vs[1].x - vs[0].z, vs[9].y - vs[8].w, 0, 0),
        vec4<i32>(vd[0].z + 2 * vd[0].w + vd[1].x, vd[8].w + 2 * vd[9].x + vd[9].y, 0, 0),
    );
    out.mag.l = select(0, ends.x, inside && tx > 0u);
    out.mag.r = select(0, ends.y, inside && x0 + 32 < i32(params.width));
    return out;
}

struct Bits {
    cand: u32,
    strong: u32,
}

fn nibble(b: vec4<bool>) -> u32 {
    let v = select(vec4<u32>(0u), vec4<u32>(1u, 2u, 4u, 8u), b);
    return v.x | v.y | v.z | v.w;
}

// OpenCV's sector test and thresholds on four pixels: magnitudes m (with the pixel left of
// the first, ml, and right of the last, mr), the rows above (u) and below (d) likewise, and
// the pixels' gradients. Returns the candidate and the strong bits.
fn suppress_word(m: vec4<i32>, ml: i32, mr: i32, u: vec4<i32>, ul: i32, ur: i32, d: vec4<i32>, dl: i32, dr: i32, xs: vec4<i32>, ys: vec4<i32>) -> vec2<u32> {
    let left = vec4<i32>(ml, m.xyz);
    let right = vec4<i32>(m.yzw, mr);
    let ax = abs(xs);
    let ay = abs(ys) << vec4<u32>(15u);
    let tg22x = ax * TG22;
    let horizontal = (m > left) & (m >= right);
    let vertical = (m > u) & (m >= d);
    let same_sign = (xs ^ ys) >= vec4<i32>(0);
    // s = 1: (x - 1, y - 1) and (x + 1, y + 1); s = -1: (x + 1, y - 1) and (x - 1, y + 1).
    let diag_a = select(vec4<i32>(u.yzw, ur), vec4<i32>(ul, u.xyz), same_sign);
    let diag_b = select(vec4<i32>(dl, d.xyz), vec4<i32>(d.yzw, dr), same_sign);
    let diagonal = (m > diag_a) & (m > diag_b);
    let keep = select(select(diagonal, vertical, ay > tg22x + (ax << vec4<u32>(16u))), horizontal, ay < tg22x);
    let is_cand = keep & (m > vec4<i32>(params.low));
    return vec2<u32>(nibble(is_cand), nibble(is_cand & (m > vec4<i32>(params.high))));
}

// Whether a pixel of the row's 32 has a magnitude above `low`.
fn above_low(row: MagRow) -> bool {
    var m = max(row.m[0], row.m[1]);
    for (var k = 2u; k < 8u; k = k + 1u) {
        m = max(m, row.m[k]);
    }
    return any(m > vec4<i32>(params.low));
}

// Word k of a row: its four pixels with their neighbours.
fn suppress_at(k: u32, up: MagRow, here: GradRow, down: MagRow) -> vec2<u32> {
    let kl = max(k, 1u) - 1u;
    let kr = min(k + 1u, 7u);
    let first = k == 0u;
    let last = k == 7u;
    return suppress_word(
        here.mag.m[k],
        select(here.mag.m[kl].w, here.mag.l, first),
        select(here.mag.m[kr].x, here.mag.r, last),
        up.m[k],
        select(up.m[kl].w, up.l, first),
        select(up.m[kr].x, up.r, last),
        down.m[k],
        select(down.m[kl].w, down.l, first),
        select(down.m[kr].x, down.r, last),
        here.dx[k],
        here.dy[k],
    ) << vec2<u32>(4u * k);
}

// The 32 pixels of a row (rows above, here, below), written out word by word: a loop over
// the words would be left rolled by the compiler, and its array indexing would be slow.
fn suppress(up: MagRow, here: GradRow, down: MagRow) -> Bits {
    let v = suppress_at(0u, up, here, down) | suppress_at(1u, up, here, down)
        | suppress_at(2u, up, here, down) | suppress_at(3u, up, here, down);
    let w = suppress_at(4u, up, here, down) | suppress_at(5u, up, here, down)
        | suppress_at(6u, up, here, down) | suppress_at(7u, up, here, down);
    let b = v | w;
    return Bits(b.x, b.y);
}

// Seeds `g` (inside `p`) grown along the runs of `p` towards the high bits, then the low
// bits (Kogge-Stone fills: five steps for 32 bits).
fn fill_runs(g0: u32, p0: u32) -> u32 {
    var g = g0;
    var p = p0;
    g = g | (p & (g << 1u));
    p = p & (p << 1u);
    g = g | (p & (g << 2u));
    p = p & (p << 2u);
    g = g | (p & (g << 4u));
    p = p & (p << 4u);
    g = g | (p & (g << 8u));
    p = p & (p << 8u);
    g = g | (p & (g << 16u));
    p = p0;
    g = g | (p & (g >> 1u));
    p = p & (p >> 1u);
    g = g | (p & (g >> 2u));
    p = p & (p >> 2u);
    g = g | (p & (g >> 4u));
    p = p & (p >> 4u);
    g = g | (p & (g >> 8u));
    p = p & (p >> 8u);
    g = g | (p & (g >> 16u));
    return g;
}

fn dilate(s: u32) -> u32 {
    return s | (s << 1u) | (s >> 1u);
}

// Strong pixels around the tile: the rows above and below (their strong bits, dilated, with
// the corner pixels of the diagonal tiles), and for each row r, bit r of `left` / `right`:
// a strong pixel among rows r - 1 ..= r + 1 of the column just outside the tile.
struct Halo {
    above: u32,
    below: u32,
    left: u32,
    right: u32,
}

// Hysteresis inside a tile against a fixed halo: sweeps down and up, each row promoting the
// candidates next to a strong pixel and filling along its runs, until a pair of sweeps
// promotes nothing. Returns whether anything was promoted.
fn settle(c: ptr<function, array<u32, 32>>, s: ptr<function, array<u32, 32>>, halo: Halo) -> bool {
    var any = false;
    for (var sweep = 0u; sweep < 1025u; sweep = sweep + 1u) {
        var changed = false;
        var above = halo.above;
        for (var r = 0u; r < 32u; r = r + 1u) {
            let below = select(dilate((*s)[min(r + 1u, 31u)]), halo.below, r == 31u);
            let here = (*s)[r];
            let nb = above | below | (here << 1u) | (here >> 1u)
                | ((halo.left >> r) & 1u) | (((halo.right >> r) & 1u) << 31u);
            let grown = fill_runs(here | ((*c)[r] & nb), (*c)[r]);
            changed = changed || grown != here;
            (*s)[r] = grown;
            above = dilate(grown);
        }
        var below = halo.below;
        for (var i = 0u; i < 32u; i = i + 1u) {
            let r = 31u - i;
            let above2 = select(dilate((*s)[max(r, 1u) - 1u]), halo.above, r == 0u);
            let here = (*s)[r];
            let nb = above2 | below | (here << 1u) | (here >> 1u)
                | ((halo.left >> r) & 1u) | (((halo.right >> r) & 1u) << 31u);
            let grown = fill_runs(here | ((*c)[r] & nb), (*c)[r]);
            changed = changed || grown != here;
            (*s)[r] = grown;
            below = dilate(grown);
        }
        any = any || changed;
        if (!changed) {
            break;
        }
    }
    return any;
}

fn plane_index(y: u32, tx: u32) -> u32 {
    return y * params.tiles_x + tx;
}

// The tile's strong words and its two edge columns; returns the columns (column 0, column 31).
fn publish(tx: u32, ty: u32, s: ptr<function, array<u32, 32>>) -> vec2<u32> {
    var col0 = 0u;
    var col31 = 0u;
    for (var r = 0u; r < 32u; r = r + 1u) {
        let v = (*s)[r];
        atomicStore(&strong[plane_index(ty * TILE + r, tx)], v);
        col0 = col0 | ((v & 1u) << r);
        col31 = col31 | ((v >> 31u) << r);
    }
    let t = ty * params.tiles_x + tx;
    atomicStore(&edge_cols[2u * t], col0);
    atomicStore(&edge_cols[2u * t + 1u], col31);
    return vec2<u32>(col0, col31);
}

@compute @workgroup_size(8, 4, 1)
fn detect(@builtin(global_invocation_id) id: vec3<u32>) {
    let tx = id.x;
    let ty = id.y;
    if (tx >= params.tiles_x || ty >= params.tiles_y) {
        return;
    }
    let y0 = i32(ty * TILE);
    let h = i32(params.height);
    // Source rows y - 1, y, y + 1 of the gradient row y, which runs from y0 - 1 to y0 + 32.
    var pa = source_row(tx, u32(clamp(y0 - 2, 0, h - 1)));
    var pb = source_row(tx, u32(clamp(y0 - 1, 0, h - 1)));
    var pc = source_row(tx, u32(clamp(y0, 0, h - 1)));
    let first = gradients(pa, pb, pc, tx, y0 >= 1);
    var up = first.mag;
    pa = pb;
    pb = pc;
    pc = source_row(tx, u32(clamp(y0 + 1, 0, h - 1)));
    var here = gradients(pa, pb, pc, tx, y0 < h);
    var col0 = 0u;
    var col31 = 0u;
    var open = 0u;
    for (var r = 0u; r < 32u; r = r + 1u) {
        let y = y0 + i32(r);
        pa = pb;
        pb = pc;
        pc = source_row(tx, u32(clamp(y + 2, 0, h - 1)));
        let down = gradients(pa, pb, pc, tx, y + 1 < h);
        // A candidate needs a magnitude above `low`: the sector test is skipped where no pixel
        // of the row has one in the whole group (about half the rows of a road frame), by the
        // vote (shaders/vote.wgsl); its bits there are zero anyway.
        var bits = Bits(0u, 0u);
        if (!subgroup_all(!above_low(here.mag))) {
            bits = suppress(up, here, down.mag);
        }
        let at = plane_index(ty * TILE + r, tx);
        cand[at] = bits.cand;
        atomicStore(&strong[at], bits.strong);
        open = open | (bits.cand & ~bits.strong);
        col0 = col0 | ((bits.strong & 1u) << r);
        col31 = col31 | ((bits.strong >> 31u) << r);
        up = here.mag;
        here = down;
    }
    let t = ty * params.tiles_x + tx;
    atomicStore(&edge_cols[2u * t], col0);
    atomicStore(&edge_cols[2u * t + 1u], col31);
    atomicStore(&work[open_base() + t], u32(open != 0u));
    atomicStore(&work[mark_base(0u) + t], 0u);
    atomicStore(&work[mark_base(1u) + t], 0u);
}

fn strong_at(y: i32, tx: i32) -> u32 {
    if (y < 0 || y >= i32(params.tiles_y * TILE) || tx < 0 || tx >= i32(params.tiles_x)) {
        return 0u;
    }
    return atomicLoad(&strong[plane_index(u32(y), u32(tx))]);
}

fn edge_col(tx: i32, ty: i32, which: u32) -> u32 {
    if (tx < 0 || tx >= i32(params.tiles_x)) {
        return 0u;
    }
    return atomicLoad(&edge_cols[2u * (u32(ty) * params.tiles_x + u32(tx)) + which]);
}

fn read_halo(tx: u32, ty: u32) -> Halo {
    let x = i32(tx);
    let y0 = i32(ty * TILE);
    let top_l = strong_at(y0 - 1, x - 1);
    let top_r = strong_at(y0 - 1, x + 1);
    let bot_l = strong_at(y0 + 32, x - 1);
    let bot_r = strong_at(y0 + 32, x + 1);
    let left = edge_col(x - 1, i32(ty), 1u);
    let right = edge_col(x + 1, i32(ty), 0u);
    return Halo(
        dilate(strong_at(y0 - 1, x)) | (top_l >> 31u) | (top_r << 31u),
        dilate(strong_at(y0 + 32, x)) | (bot_l >> 31u) | (bot_r << 31u),
        dilate(left) | (top_l >> 31u) | ((bot_l >> 31u) << 31u),
        dilate(right) | (top_r & 1u) | ((bot_r & 1u) << 31u),
    );
}

fn tile_count() -> u32 {
    return params.tiles_x * params.tiles_y;
}

fn list_base(p: u32) -> u32 {
    return 2u + p * tile_count();
}

fn mark_base(p: u32) -> u32 {
    return 2u + (2u + p) * tile_count();
}

fn open_base() -> u32 {
    return 2u + 4u * tile_count();
}

// Lists tile (tx, ty) for the dispatch of parity p, once.
fn list_tile(p: u32, tx: i32, ty: i32) {
    if (tx < 0 || ty < 0 || tx >= i32(params.tiles_x) || ty >= i32(params.tiles_y)) {
        return;
    }
    let t = u32(ty) * params.tiles_x + u32(tx);
    if (atomicLoad(&work[open_base() + t]) == 0u) {
        return;
    }
    if (atomicExchange(&work[mark_base(p) + t], 1u) == 0u) {
        let at = atomicAdd(&work[p], 1u);
        atomicStore(&work[list_base(p) + at], (u32(ty) << 16u) | u32(tx));
    }
}

@compute @workgroup_size(8, 1, 1)
fn hysteresis(@builtin(global_invocation_id) id: vec3<u32>) {
    let p = atomicLoad(&control[1]) & 1u;
    if (id.x >= atomicLoad(&work[p])) {
        return;
    }
    let entry = atomicLoad(&work[list_base(p) + id.x]);
    let tx = entry & 0xffffu;
    let ty = entry >> 16u;
    let t = ty * params.tiles_x + tx;
    atomicStore(&work[mark_base(p) + t], 0u);
    var c: array<u32, 32>;
    var s: array<u32, 32>;
    for (var r = 0u; r < 32u; r = r + 1u) {
        c[r] = cand[plane_index(ty * TILE + r, tx)];
        s[r] = atomicLoad(&strong[plane_index(ty * TILE + r, tx)]);
    }
    // What the neighbours read of this tile (`read_halo`): its first and last rows and its
    // two edge columns, before the tile settles.
    let top = s[0];
    let bottom = s[31];
    let cols = vec2<u32>(atomicLoad(&edge_cols[2u * t]), atomicLoad(&edge_cols[2u * t + 1u]));
    if (settle(&c, &s, read_halo(tx, ty))) {
        let grown_cols = publish(tx, ty, &s) ^ cols;
        var open = 0u;
        for (var r = 0u; r < 32u; r = r + 1u) {
            open = open | (c[r] & ~s[r]);
        }
        if (open == 0u) {
            atomicStore(&work[open_base() + t], 0u);
        }
        // Lists only the neighbours whose halo grew: the one above reads the first row, the
        // diagonal ones above its end bits, and so on (promotions inside the tile change no
        // neighbour's halo, so they list none). On a road frame this cuts the tiles the
        // hysteresis dispatches run, each a full settle, without changing the fixed point.
        let q = 1u - p;
        let x = i32(tx);
        let y = i32(ty);
        let grown_top = s[0] ^ top;
        let grown_bottom = s[31] ^ bottom;
        if ((grown_top & 1u) != 0u) {
            list_tile(q, x - 1, y - 1);
        }
        if (grown_top != 0u) {
            list_tile(q, x, y - 1);
        }
        if ((grown_top >> 31u) != 0u) {
            list_tile(q, x + 1, y - 1);
        }
        if (grown_cols.x != 0u) {
            list_tile(q, x - 1, y);
        }
        if (grown_cols.y != 0u) {
            list_tile(q, x + 1, y);
        }
        if ((grown_bottom & 1u) != 0u) {
            list_tile(q, x - 1, y + 1);
        }
        if (grown_bottom != 0u) {
            list_tile(q, x, y + 1);
        }
        if ((grown_bottom >> 31u) != 0u) {
            list_tile(q, x + 1, y + 1);
        }
        atomicAdd(&control[0], 1u);
    }
}

// One invocation a plane word (a tile row): its 32 bits become eight gray words. Workgroups of
// 8 x 8, not 64 x 1: a 1280-pixel frame has 40 tiles a row, and lanes past the last tile (24
// of 64) still ran the kernel on lavapipe.
@compute @workgroup_size(8, 8, 1)
fn finalize(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= params.tiles_x || id.y >= params.height) {
        return;
    }
    write_edges(id.x, id.y);
}

// The eight gray words of plane word (tx, y); returns its bits (bit b: pixel 32 tx + b).
// `store_edge_words` comes from the file appended to this one: canny_words.wgsl (a word a
// store) or, on devices with 64-bit integers, canny_int64.wgsl (two words a store).
fn write_edges(tx: u32, y: u32) -> u32 {
    let bits = atomicLoad(&strong[plane_index(y, tx)]);
    var words: array<u32, 8>;
    for (var k = 0u; k < 8u; k = k + 1u) {
        let n = bits >> (4u * k);
        words[k] = ((n & 1u) * 0xffu) | (((n >> 1u) & 1u) * 0xff00u)
            | (((n >> 2u) & 1u) * 0xff0000u) | (((n >> 3u) & 1u) * 0xff000000u);
    }
    store_edge_words(y * params.stride, tx * 8u, words);
    return bits;
}

// The edge list's uniform and buffers (edge_list.wgsl's bindings 0, 2, 3 and 4), for
// `finalize_list`: the frame pipeline lists the edges where they are written, from the bits in
// hand, instead of a pass that loads every word of the edge map again (on lavapipe a load a
// lane and word: edge_list took 9 million instructions a 1280x720 frame).
struct ListParams {
    width: u32,
    height: u32,
    stride: u32,
    capacity: u32,
    n_rects: u32,
    has_mask: u32,
    _pad0: u32,
    _pad1: u32,
    rects: array<vec4<u32>, 64>,
}

@group(0) @binding(10) var<uniform> list_params: ListParams;
@group(0) @binding(11) var<storage, read> list_mask: array<u32>;
@group(0) @binding(12) var<storage, read_write> list_count: array<atomic<u32>>;
@group(0) @binding(13) var<storage, read_write> list_points: array<u32>;

// edge_list.wgsl's region test: inside the row, the mask's pixel set (if there is a mask) and
// inside a rectangle (if there are any).
fn list_keeps(x: u32, y: u32) -> bool {
    if (x >= list_params.width) {
        return false;
    }
    if (list_params.has_mask != 0u) {
        let m = list_mask[y * list_params.stride + (x >> 2u)];
        if (((m >> (8u * (x & 3u))) & 0xffu) == 0u) {
            return false;
        }
    }
    if (list_params.n_rects == 0u) {
        return true;
    }
    for (var i = 0u; i < list_params.n_rects; i = i + 1u) {
        let r = list_params.rects[i];
        if (x >= r.x && x < r.z && y >= r.y && y < r.w) {
            return true;
        }
    }
    return false;
}

// `finalize`, then the word's edges inside the region appended to the list, as edge_list does
// (every edge counted, the first `capacity` stored, `x | y << 16`, in any order).
@compute @workgroup_size(8, 8, 1)
fn finalize_list(@builtin(global_invocation_id) id: vec3<u32>) {
    var bits = 0u;
    if (id.x < params.tiles_x && id.y < params.height) {
        bits = write_edges(id.x, id.y);
    }
    // Most plane words have no edge: a SIMD group none of whose words has one is done.
    if (subgroup_all(bits == 0u)) {
        return;
    }
    var kept = 0u;
    var rest = bits;
    loop {
        if (rest == 0u) {
            break;
        }
        let b = countTrailingZeros(rest);
        rest = rest & (rest - 1u);
        if (list_keeps(id.x * 32u + b, id.y)) {
            kept = kept | (1u << b);
        }
    }
    if (kept == 0u) {
        return;
    }
    let base = atomicAdd(&list_count[0], countOneBits(kept));
    var j = 0u;
    rest = kept;
    loop {
        if (rest == 0u) {
            break;
        }
        let b = countTrailingZeros(rest);
        rest = rest & (rest - 1u);
        if (base + j < list_params.capacity) {
            list_points[base + j] = (id.x * 32u + b) | (id.y << 16u);
        }
        j = j + 1u;
    }
}

const GROUP: u32 = 8u; // invocations of a hysteresis workgroup

// Sizes the hysteresis dispatch to the tiles listed for it; none once the list is empty.
fn size_dispatch(listed: u32) {
    hysteresis_args[0] = (listed + GROUP - 1u) / GROUP;
    hysteresis_args[1] = 1u;
    hysteresis_args[2] = 1u;
    atomicStore(&control[2], u32(listed == 0u));
}

// Lists every tile with weak pixels for the first dispatch.
@compute @workgroup_size(1, 1, 1)
fn hysteresis_start() {
    var n = 0u;
    var t = 0u;
    for (var ty = 0u; ty < params.tiles_y; ty = ty + 1u) {
        for (var tx = 0u; tx < params.tiles_x; tx = tx + 1u) {
            if (atomicLoad(&work[open_base() + t]) != 0u) {
                atomicStore(&work[list_base(0u) + n], (ty << 16u) | tx);
                atomicStore(&work[mark_base(0u) + t], 1u);
                n = n + 1u;
            }
            t = t + 1u;
        }
    }
    atomicStore(&work[0], n);
    atomicStore(&work[1], 0u);
    atomicStore(&control[0], 0u);
    atomicStore(&control[1], 0u);
    size_dispatch(n);
}

// Continues a loop that did not settle: the list of the next dispatch is already there.
@compute @workgroup_size(1, 1, 1)
fn hysteresis_resume() {
    size_dispatch(atomicLoad(&work[atomicLoad(&control[1]) & 1u]));
}

// After each hysteresis dispatch: the next one runs over the tiles this one listed.
@compute @workgroup_size(1, 1, 1)
fn hysteresis_control() {
    if (hysteresis_args[0] == 0u) {
        return;
    }
    let p = atomicAdd(&control[1], 1u) & 1u;
    // The list just run over takes the next dispatch's additions.
    atomicStore(&work[p], 0u);
    size_dispatch(atomicLoad(&work[1u - p]));
}
