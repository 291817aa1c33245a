// canny: cv2.Canny (aperture 3) on packed 8-bit gray, in four entry points:
//   sobel      one invocation a pixel: dx, dy (BORDER_REPLICATE) packed as two i16 in a word
//   nms        one invocation a word (4 pixels): magnitude, OpenCV's sector test, thresholds;
//              writes the state map (0 none, 1 weak, 2 strong, one byte a pixel)
//   hysteresis four words an invocation, 64x64 pixels a workgroup: promotes weak pixels next to
//              strong ones inside the tile until nothing changes, then publishes the tile;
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

fn pixel(x: i32, y: i32) -> i32 {
    let cx = u32(clamp(x, 0, i32(params.width) - 1));
    let cy = u32(clamp(y, 0, i32(params.height) - 1));
    let word = src[cy * params.stride + cx / 4u];
    return i32((word >> (8u * (cx % 4u))) & 0xffu);
}

@compute @workgroup_size(64, 4, 1)
fn sobel(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= params.width || id.y >= params.height) {
        return;
    }
    let x = i32(id.x);
    let y = i32(id.y);
    let a = pixel(x - 1, y - 1);
    let b = pixel(x, y - 1);
    let c = pixel(x + 1, y - 1);
    let d = pixel(x - 1, y);
    let f = pixel(x + 1, y);
    let g = pixel(x - 1, y + 1);
    let h = pixel(x, y + 1);
    let k = pixel(x + 1, y + 1);
    let dx = (c - a) + 2 * (f - d) + (k - g);
    let dy = (g + 2 * h + k) - (a + 2 * b + c);
    grad[id.y * params.width + id.x] = (u32(dx) & 0xffffu) | (u32(dy) << 16u);
}

fn gx(g: u32) -> i32 {
    return (i32(g << 16u)) >> 16u;
}

fn gy(g: u32) -> i32 {
    return i32(g) >> 16u;
}

// Magnitude at (x, y); 0 outside the frame, as OpenCV's zeroed border rows and columns.
fn mag(x: i32, y: i32) -> i32 {
    if (x < 0 || y < 0 || x >= i32(params.width) || y >= i32(params.height)) {
        return 0;
    }
    let g = grad[u32(y) * params.width + u32(x)];
    let dx = gx(g);
    let dy = gy(g);
    if (params.l2 != 0u) {
        return dx * dx + dy * dy;
    }
    return abs(dx) + abs(dy);
}

fn nms_state(x: i32, y: i32) -> u32 {
    let m = mag(x, y);
    if (m <= params.low) {
        return 0u;
    }
    let g = grad[u32(y) * params.width + u32(x)];
    let xs = gx(g);
    let ys = gy(g);
    let ax = abs(xs);
    let ay = abs(ys) << 15u;
    let tg22x = ax * TG22;
    var keep = false;
    if (ay < tg22x) {
        keep = m > mag(x - 1, y) && m >= mag(x + 1, y);
    } else if (ay > tg22x + (ax << 16u)) {
        keep = m > mag(x, y - 1) && m >= mag(x, y + 1);
    } else {
        var s = 1;
        if ((xs ^ ys) < 0) {
            s = -1;
        }
        keep = m > mag(x - s, y - 1) && m > mag(x + s, y + 1);
    }
    if (!keep) {
        return 0u;
    }
    if (m > params.high) {
        return STRONG;
    }
    return WEAK;
}

@compute @workgroup_size(64, 4, 1)
fn nms(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= params.stride || id.y >= params.height) {
        return;
    }
    var word = 0u;
    for (var k = 0u; k < 4u; k = k + 1u) {
        let x = id.x * 4u + k;
        if (x < params.width) {
            word = word | (nms_state(i32(x), i32(id.y)) << (8u * k));
        }
    }
    atomicStore(&state[id.y * params.stride + id.x], word);
}

// Tile of 16 words (64 pixels) x 64 rows plus a one-word halo on every side; each of the
// 16x16 invocations owns four words of the tile (rows lid.y + 16 j).
const TW: u32 = 16u;
const TH: u32 = 64u;
const HW: u32 = 18u;
const HH: u32 = 66u;
const ROWS_EACH: u32 = 4u;
var<workgroup> tile: array<u32, 1188>;
var<workgroup> tile_changes: atomic<u32>;
var<workgroup> tile_again: u32;

fn tile_state(px: i32, py: i32) -> u32 {
    // px, py: pixel position relative to the halo's top-left corner (in pixels / rows).
    let word = tile[u32(py) * HW + u32(px) / 4u];
    return (word >> (8u * (u32(px) % 4u))) & 0xffu;
}

// The word at tile row `py` (halo coordinates) and word column `wx` after promoting its weak
// pixels that touch a strong one (left to right, so a promotion carries within the word).
fn grow(start: u32, wx: u32, py: i32) -> u32 {
    var word = start;
    for (var k = 0u; k < 4u; k = k + 1u) {
        if (((word >> (8u * k)) & 0xffu) == WEAK) {
            let px = i32(wx * 4u + k);
            var strong = false;
            for (var dy = -1; dy <= 1; dy = dy + 1) {
                for (var dx = -1; dx <= 1; dx = dx + 1) {
                    var s = 0u;
                    if (dy == 0 && dx != 0 && (px + dx) / 4 == px / 4) {
                        // Same word: see promotions made earlier in this loop.
                        s = (word >> ((8u * u32(px + dx)) % 32u)) & 0xffu;
                    } else {
                        s = tile_state(px + dx, py + dy);
                    }
                    strong = strong || s == STRONG;
                }
            }
            if (strong) {
                word = (word & ~(0xffu << (8u * k))) | (STRONG << (8u * k));
            }
        }
    }
    return word;
}

@compute @workgroup_size(16, 16, 1)
fn hysteresis(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(local_invocation_id) lid: vec3<u32>,
) {
    let x0 = i32(wid.x * TW) - 1; // halo origin, in words
    let y0 = i32(wid.y * TH) - 1;
    let li = lid.y * TW + lid.x;
    for (var i = li; i < HW * HH; i = i + TW * TW) {
        let wx = x0 + i32(i % HW);
        let wy = y0 + i32(i / HW);
        var v = 0u;
        if (wx >= 0 && wy >= 0 && wx < i32(params.stride) && wy < i32(params.height)) {
            v = atomicLoad(&state[u32(wy) * params.stride + u32(wx)]);
        }
        tile[i] = v;
    }
    let gwx = wid.x * TW + lid.x;
    workgroupBarrier();
    var original = array<u32, 4>(0u, 0u, 0u, 0u);
    var inside = array<bool, 4>(false, false, false, false);
    var weak = false;
    for (var j = 0u; j < ROWS_EACH; j = j + 1u) {
        let ty = lid.y + TW * j;
        original[j] = tile[(ty + 1u) * HW + lid.x + 1u];
        inside[j] = gwx < params.stride && wid.y * TH + ty < params.height;
        weak = weak || (inside[j] && (original[j] & 0x01010101u) != 0u);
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
    // A tile holds 4096 pixels, so 4096 rounds always reach its fixed point.
    for (var round = 0u; round < 4096u; round = round + 1u) {
        var next = array<u32, 4>(0u, 0u, 0u, 0u);
        var grew = array<bool, 4>(false, false, false, false);
        for (var j = 0u; j < ROWS_EACH; j = j + 1u) {
            let ty = lid.y + TW * j;
            let cur = tile[(ty + 1u) * HW + lid.x + 1u];
            next[j] = cur;
            if (inside[j] && (cur & 0x01010101u) != 0u) {
                next[j] = grow(cur, lid.x + 1u, i32(ty + 1u));
                grew[j] = next[j] != cur;
            }
        }
        workgroupBarrier();
        for (var j = 0u; j < ROWS_EACH; j = j + 1u) {
            if (grew[j]) {
                tile[(lid.y + TW * j + 1u) * HW + lid.x + 1u] = next[j];
                atomicAdd(&tile_changes, 1u);
            }
        }
        workgroupBarrier();
        if (li == 0u) {
            tile_again = atomicExchange(&tile_changes, 0u);
        }
        if (workgroupUniformLoad(&tile_again) == 0u) {
            break;
        }
    }
    for (var j = 0u; j < ROWS_EACH; j = j + 1u) {
        let ty = lid.y + TW * j;
        let final_word = tile[(ty + 1u) * HW + lid.x + 1u];
        if (inside[j] && final_word != original[j]) {
            // Only this invocation ever writes this word after nms, so a store is safe.
            atomicStore(&state[(wid.y * TH + ty) * params.stride + gwx], final_word);
            atomicAdd(&control[0], 1u);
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
