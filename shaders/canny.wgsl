// canny: cv2.Canny (aperture 3) on packed 8-bit gray, in four entry points:
//   sobel      one invocation a word (4 pixels): dx, dy (BORDER_REPLICATE) packed as two i16
//   nms        one invocation a word (4 pixels): magnitude, OpenCV's sector test, thresholds;
//              writes the state map (0 none, 1 weak, 2 strong, one byte a pixel)
//   hysteresis a word column an invocation, 64x64 pixels a workgroup: promotes weak pixels
//              next to strong ones inside the tile until nothing changes, then publishes it;
//              it is dispatched indirectly, again and again, until a dispatch changes nothing
//              (a fixed point equals OpenCV's stack-based result: every weak pixel
//              8-connected to a strong one)
//   hysteresis_start, hysteresis_control  one invocation each, between the hysteresis
//              dispatches: the control kernel turns the next dispatches into empty ones once a
//              dispatch changed nothing, so the whole loop is recorded up front and runs
//              without a host round trip; `control` tells the host whether it settled
//   finalize   state 2 -> 255, else 0, into a packed gray edge image

struct Params {
    width: u32,
    height: u32,
    stride: u32, // words a row
    low: i32,
    high: i32,
    l2: u32,
    tiles_x: u32, // hysteresis workgroups a row
    tiles_y: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> src: array<u32>;
@group(0) @binding(2) var<storage, read_write> grad: array<u32>;
@group(0) @binding(3) var<storage, read_write> state: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> dst: array<u32>;
// control[0]: words changed by the running dispatch; [1]: dispatches that ran; [2]: 1 once a
// dispatch changed nothing (the fixed point).
@group(0) @binding(5) var<storage, read_write> control: array<atomic<u32>>;
// Indirect dispatch arguments of the hysteresis kernel (x, y, z workgroups).
@group(0) @binding(6) var<storage, read_write> hysteresis_args: array<u32>;

const TG22: i32 = 13573;
const WEAK: u32 = 1u;
const STRONG: u32 = 2u;

// The six pixels 4 wx - 1 ..= 4 wx + 4 of row y (BORDER_REPLICATE), from the three words
// wx - 1 ..= wx + 1 (a clamped position never leaves them).
fn row_pixels(wx: u32, y: u32) -> array<i32, 6> {
    let row = y * params.stride;
    let w0 = src[row + max(wx, 1u) - 1u];
    let w1 = src[row + wx];
    let w2 = src[row + min(wx + 1u, params.stride - 1u)];
    var p = array<i32, 6>(0, 0, 0, 0, 0, 0);
    for (var c = 0u; c < 6u; c = c + 1u) {
        let x = u32(clamp(i32(wx * 4u + c) - 1, 0, i32(params.width) - 1));
        let q = x / 4u;
        var word = w1;
        if (q + 1u == wx) {
            word = w0;
        } else if (q == wx + 1u) {
            word = w2;
        }
        p[c] = i32((word >> (8u * (x % 4u))) & 0xffu);
    }
    return p;
}

// One invocation a word: the gradients of its four pixels, dx and dy as two i16 in a word.
@compute @workgroup_size(64, 4, 1)
fn sobel(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= params.stride || id.y >= params.height) {
        return;
    }
    let y = id.y;
    let a = row_pixels(id.x, max(y, 1u) - 1u);
    let b = row_pixels(id.x, y);
    let c = row_pixels(id.x, min(y + 1u, params.height - 1u));
    for (var k = 0u; k < 4u; k = k + 1u) {
        let x = id.x * 4u + k;
        if (x < params.width) {
            let dx = (a[k + 2u] - a[k]) + 2 * (b[k + 2u] - b[k]) + (c[k + 2u] - c[k]);
            let dy = (c[k] + 2 * c[k + 1u] + c[k + 2u]) - (a[k] + 2 * a[k + 1u] + a[k + 2u]);
            grad[y * params.width + x] = (u32(dx) & 0xffffu) | (u32(dy) << 16u);
        }
    }
}

fn gx(g: u32) -> i32 {
    return (i32(g << 16u)) >> 16u;
}

fn gy(g: u32) -> i32 {
    return i32(g) >> 16u;
}

fn magnitude(g: u32) -> i32 {
    let dx = gx(g);
    let dy = gy(g);
    if (params.l2 != 0u) {
        return dx * dx + dy * dy;
    }
    return abs(dx) + abs(dy);
}

// Gradient words of pixels 4 wx - 1 ..= 4 wx + 4 of row y; 0 (magnitude 0, as OpenCV's zeroed
// border) outside the frame.
fn grad_row(wx: u32, y: i32) -> array<u32, 6> {
    var g = array<u32, 6>(0u, 0u, 0u, 0u, 0u, 0u);
    if (y < 0 || y >= i32(params.height)) {
        return g;
    }
    let row = u32(y) * params.width;
    for (var c = 0u; c < 6u; c = c + 1u) {
        let x = i32(wx * 4u + c) - 1;
        if (x >= 0 && x < i32(params.width)) {
            g[c] = grad[row + u32(x)];
        }
    }
    return g;
}

// One invocation a word: OpenCV's sector test on the four pixels, from the 18 magnitudes
// around them computed once (each pixel used to recompute up to three of its neighbours').
@compute @workgroup_size(64, 4, 1)
fn nms(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= params.stride || id.y >= params.height) {
        return;
    }
    let y = i32(id.y);
    let above = grad_row(id.x, y - 1);
    let here = grad_row(id.x, y);
    let below = grad_row(id.x, y + 1);
    var ma = array<i32, 6>(0, 0, 0, 0, 0, 0);
    var mh = array<i32, 6>(0, 0, 0, 0, 0, 0);
    var mb = array<i32, 6>(0, 0, 0, 0, 0, 0);
    for (var c = 0u; c < 6u; c = c + 1u) {
        ma[c] = magnitude(above[c]);
        mh[c] = magnitude(here[c]);
        mb[c] = magnitude(below[c]);
    }
    var word = 0u;
    for (var k = 0u; k < 4u; k = k + 1u) {
        let c = k + 1u;
        let m = mh[c];
        let xs = gx(here[c]);
        let ys = gy(here[c]);
        let ax = abs(xs);
        let ay = abs(ys) << 15u;
        let tg22x = ax * TG22;
        let horizontal = m > mh[c - 1u] && m >= mh[c + 1u];
        let vertical = m > ma[c] && m >= mb[c];
        let same_sign = (xs ^ ys) >= 0;
        // s = 1: (x - 1, y - 1) and (x + 1, y + 1); s = -1: (x + 1, y - 1) and (x - 1, y + 1).
        let diag_a = select(ma[c + 1u], ma[c - 1u], same_sign);
        let diag_b = select(mb[c - 1u], mb[c + 1u], same_sign);
        let diagonal = m > diag_a && m > diag_b;
        var keep = diagonal;
        if (ay < tg22x) {
            keep = horizontal;
        } else if (ay > tg22x + (ax << 16u)) {
            keep = vertical;
        }
        var st = 0u;
        if (m > params.low && keep && id.x * 4u + k < params.width) {
            st = select(WEAK, STRONG, m > params.high);
        }
        word = word | (st << (8u * k));
    }
    atomicStore(&state[id.y * params.stride + id.x], word);
}

// Hysteresis tile: 16 words (64 pixels) x 64 rows plus a one-word halo on every side, owned
// by 16 invocations. A state byte is 0, 1 (weak) or 2 (strong), so `word & 0x02020202` is the
// strong mask and `(word & 0x01010101) << 1` the weak one at the same bits. A word is
// promoted with bit operations (its weak bytes next to a strong byte of the 3x3 words around
// it become strong, carried along the word), and a round sweeps the tile four ways in place:
// each invocation down then up its word column, then along its four rows right then left, so
// a chain in any direction grows across the tile in one round instead of one pixel a round.
// Promotions only turn weak into strong where a strong neighbour exists, so the order of the
// in-place updates changes how fast, never where, the tile settles: a round that promotes
// nothing means every weak pixel was checked against a stable tile.
const TW: u32 = 16u;
const TH: u32 = 64u;
const HW: u32 = 18u;
const HH: u32 = 66u;
const STRONG_BITS: u32 = 0x02020202u;
const WEAK_BITS: u32 = 0x01010101u;
var<workgroup> tile: array<atomic<u32>, 1188>;
var<workgroup> tile_changes: atomic<u32>;
var<workgroup> tile_again: u32;

fn tile_word(wx: u32, py: u32) -> u32 {
    return atomicLoad(&tile[py * HW + wx]);
}

// Strong bits of a row's word dilated one pixel left and right (l, c, r: the words at wx - 1,
// wx, wx + 1, already masked to strong bits).
fn dilate(l: u32, c: u32, r: u32) -> u32 {
    return c | (c << 8u) | (l >> 24u) | (c >> 8u) | (r << 24u);
}

// Promotes the word at halo column wx, halo row py in place; returns whether it changed.
fn promote(wx: u32, py: u32) -> bool {
    let word = tile_word(wx, py);
    let weak = (word & WEAK_BITS) << 1u;
    if (weak == 0u) {
        return false;
    }
    let around = dilate(
        tile_word(wx - 1u, py - 1u) & STRONG_BITS,
        tile_word(wx, py - 1u) & STRONG_BITS,
        tile_word(wx + 1u, py - 1u) & STRONG_BITS,
    ) | dilate(
        tile_word(wx - 1u, py + 1u) & STRONG_BITS,
        tile_word(wx, py + 1u) & STRONG_BITS,
        tile_word(wx + 1u, py + 1u) & STRONG_BITS,
    );
    let left = tile_word(wx - 1u, py) & STRONG_BITS;
    let right = tile_word(wx + 1u, py) & STRONG_BITS;
    var strong = word & STRONG_BITS;
    // Three more steps carry a promotion across the word's four pixels.
    for (var i = 0u; i < 4u; i = i + 1u) {
        strong = strong | (weak & (around | dilate(left, strong, right)));
    }
    let promoted = strong & weak;
    if (promoted == 0u) {
        return false;
    }
    atomicStore(&tile[py * HW + wx], (word & ~(promoted >> 1u)) | promoted);
    return true;
}

@compute @workgroup_size(16, 1, 1)
fn hysteresis(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_id) lid: vec3<u32>,
) {
    let x0 = i32(wid.x * TW) - 1; // halo origin, in words
    let y0 = i32(wid.y * TH) - 1;
    let li = lid.x;
    var weak = false;
    for (var i = li; i < HW * HH; i = i + TW) {
        let wx = x0 + i32(i % HW);
        let wy = y0 + i32(i / HW);
        var v = 0u;
        if (wx >= 0 && wy >= 0 && wx < i32(params.stride) && wy < i32(params.height)) {
            v = atomicLoad(&state[u32(wy) * params.stride + u32(wx)]);
        }
        atomicStore(&tile[i], v);
        let hx = i % HW;
        let hy = i / HW;
        // Weak pixels inside the tile (outside the frame every byte is 0).
        if (hx >= 1u && hx <= TW && hy >= 1u && hy <= TH) {
            weak = weak || (v & WEAK_BITS) != 0u;
        }
    }
    // Tiles without a weak pixel (most of a frame) have nothing to promote: leave at once.
    if (weak) {
        atomicAdd(&tile_changes, 1u);
    }
    workgroupBarrier();
    if (li == 0u) {
        tile_again = atomicExchange(&tile_changes, 0u);
    }
    if (workgroupUniformLoad(&tile_again) == 0u) {
        return;
    }
    let col = li + 1u;
    // Each round that goes on promotes a pixel, and a tile holds 4096.
    for (var round = 0u; round < 4096u; round = round + 1u) {
        var changed = 0u;
        for (var py = 1u; py <= TH; py = py + 1u) {
            changed = changed + u32(promote(col, py));
        }
        for (var py = TH; py >= 1u; py = py - 1u) {
            changed = changed + u32(promote(col, py));
        }
        workgroupBarrier();
        for (var j = 0u; j < 4u; j = j + 1u) {
            let py = li * 4u + j + 1u;
            for (var wx = 1u; wx <= TW; wx = wx + 1u) {
                changed = changed + u32(promote(wx, py));
            }
            for (var wx = TW; wx >= 1u; wx = wx - 1u) {
                changed = changed + u32(promote(wx, py));
            }
        }
        if (changed != 0u) {
            atomicAdd(&tile_changes, changed);
        }
        workgroupBarrier();
        if (li == 0u) {
            tile_again = atomicExchange(&tile_changes, 0u);
        }
        if (workgroupUniformLoad(&tile_again) == 0u) {
            break;
        }
    }
    let gwx = wid.x * TW + li;
    if (gwx < params.stride) {
        for (var ty = 0u; ty < TH; ty = ty + 1u) {
            let gy = wid.y * TH + ty;
            if (gy < params.height) {
                let at = gy * params.stride + gwx;
                let final_word = tile_word(col, ty + 1u);
                // Only this invocation ever writes this word after nms, so a store is safe.
                if (final_word != atomicLoad(&state[at])) {
                    atomicStore(&state[at], final_word);
                    atomicAdd(&control[0], 1u);
                }
            }
        }
    }
}

@compute @workgroup_size(64, 4, 1)
fn finalize(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= params.stride || id.y >= params.height) {
        return;
    }
    let i = id.y * params.stride + id.x;
    let s = atomicLoad(&state[i]);
    var word = 0u;
    for (var k = 0u; k < 4u; k = k + 1u) {
        if (((s >> (8u * k)) & 0xffu) == STRONG) {
            word = word | (0xffu << (8u * k));
        }
    }
    dst[i] = word;
}

// Arms the hysteresis loop: the first dispatch runs over every tile. `resume` keeps the count
// of dispatches that already ran (the host continues a loop that did not settle).
fn arm(resume: bool) {
    hysteresis_args[0] = params.tiles_x;
    hysteresis_args[1] = params.tiles_y;
    hysteresis_args[2] = 1u;
    atomicStore(&control[0], 0u);
    if (!resume) {
        atomicStore(&control[1], 0u);
    }
    atomicStore(&control[2], 0u);
}

@compute @workgroup_size(1, 1, 1)
fn hysteresis_start() {
    arm(false);
}

@compute @workgroup_size(1, 1, 1)
fn hysteresis_resume() {
    arm(true);
}

// After each hysteresis dispatch: once one changed nothing, the rest become empty dispatches.
@compute @workgroup_size(1, 1, 1)
fn hysteresis_control() {
    if (hysteresis_args[0] == 0u) {
        return;
    }
    atomicAdd(&control[1], 1u);
    if (atomicExchange(&control[0], 0u) == 0u) {
        hysteresis_args[0] = 0u;
        hysteresis_args[1] = 0u;
        atomicStore(&control[2], 1u);
    }
}
