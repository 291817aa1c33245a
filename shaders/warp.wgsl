// warp: perspective warp with bilinear interpolation, lens distortion optionally fused in.
// Output pixel p -> q = H^-1 p (undistorted source) -> distortion model -> recorded pixel.
// A run is four output pixels of a row (warp_gray: one output word); an invocation warps RUNS
// of them. On Mesa 22.3's lavapipe every load from a buffer is a scalar loop over the SIMD
// lanes (a vec4 load costs as much as four scalar ones), so the loads set the time. Where a run's
// taps share one source row pair and a few columns (about 93% of the bird's-eye runs), one
// window of loads serves all sixteen taps: 4 loads for a gray run (two words a row) instead of
// 8 to 16, 6 to 12 for an RGBA run instead of 16. The other runs (borders, the line at
// infinity, steep or stretched spots) go tap by tap in a second loop, which a SIMD group
// skips when none of its runs is left (the vote of shaders/vote.wgsl: of the Udacity
// bird's-eye view's groups of eight runs, 95% gray and 98% RGBA without the lens, 87% with it).
// The positions mirror src/stages/warp/cpu.rs step by step (f32, same order); the blend is
// OpenCV's fixed point (1/32-px positions, integer weights summing to 1024), integer from the
// quantization on, so it matches the CPU twin bit for bit wherever the positions round alike.

struct Params {
    inverse: array<vec4<f32>, 3>,
    intrinsics: vec4<f32>,   // fx, fy, cx, cy
    distortion_a: vec4<f32>, // skew, k1, k2, p1
    distortion_b: vec4<f32>, // p2, k3, 1 / fx, 1 / fy
    src_width: u32,
    src_height: u32,
    dst_width: u32,
    dst_height: u32,
    src_stride: u32,
    dst_stride: u32,
    border_mode: u32,  // 0 constant, 1 replicate
    border_value: u32, // RGBA packed, low byte R
    use_lens: u32,
    magic_bits: u32, // 1.5 * 2^23 as f32 bits (see quantize_position)
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> uniforms: Params;
// The uniform copied once an invocation, by each entry point's first statement: lavapipe loads
// a uniform's field again, bounds-checked, at each use after a store or a branch, and the lens
// arithmetic uses many (callgrind: the undistorting gray warp executed 986 -> 803 million
// instructions, the frame's warp of both views 112 -> 97 million a frame). The same copy in the
// other kernels changed nothing or cost more (the Hough vote 26% more instructions).
var<private> params: Params;
// The gray warp's images (four pixels a word, rows of src_stride / dst_stride words) and the RGBA
// warp's (a pixel a word, rows of src_width / dst_width words). Each entry point uses the pair it
// warps; warp_both reads the RGBA frame and writes both views: the frame pipeline's gray and
// colour bird's-eye views of one frame, from the same source positions and the same loads, the
// gray taps the luma of the RGBA ones (gray.wgsl's formula, so the bytes are those of warping
// the gray frame).
@group(0) @binding(1) var<storage, read> gray_src: array<u32>;
@group(0) @binding(2) var<storage, read_write> gray_dst: array<u32>;
@group(0) @binding(3) var<storage, read> rgba_src: array<u32>;
@group(0) @binding(4) var<storage, read_write> rgba_dst: array<u32>;
// warp_paint's colour output: the paint channels (white, yellow; shaders/paint.wgsl) of each gray
// word's four pixels, which is all the frame pipeline's lane features read of the colour view.
@group(0) @binding(5) var<storage, read_write> paint_dst: array<vec2<u32>>;

// xy: source position; z: 1 when valid (w != 0; the sign of w is free, as in OpenCV).
// `lens` is a constant at every call: the entry points without the lens leave its arithmetic
// out (lavapipe runs both sides of a branch, so a uniform test alone would not skip it).
fn source_position(x: u32, y: u32, lens: bool) -> vec3<f32> {
    let xf = f32(x);
    let yf = f32(y);
    let m0 = params.inverse[0];
    let m1 = params.inverse[1];
    let m2 = params.inverse[2];
    // Same association as the CPU twin's row loop: the y terms first.
    let w = m2.x * xf + (m2.y * yf + m2.z);
    if (w == 0.0) {
        return vec3<f32>(0.0, 0.0, 0.0);
    }
    let inv_w = 1.0 / w;
    let sx = (m0.x * xf + (m0.y * yf + m0.z)) * inv_w;
    let sy = (m1.x * xf + (m1.y * yf + m1.z)) * inv_w;
    if (!lens || params.use_lens == 0u) {
        return vec3<f32>(sx, sy, 1.0);
    }
    let fx = params.intrinsics.x;
    let fy = params.intrinsics.y;
    let cx = params.intrinsics.z;
    let cy = params.intrinsics.w;
    let skew = params.distortion_a.x;
    let k1 = params.distortion_a.y;
    let k2 = params.distortion_a.z;
    let p1 = params.distortion_a.w;
    let p2 = params.distortion_b.x;
    let k3 = params.distortion_b.y;
    let ny = (sy - cy) * params.distortion_b.w;
    let nx = (sx - cx - skew * ny) * params.distortion_b.z;
    let r2 = nx * nx + ny * ny;
    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    let xd = nx * radial + 2.0 * p1 * nx * ny + p2 * (r2 + 2.0 * nx * nx);
    let yd = ny * radial + p1 * (r2 + 2.0 * ny * ny) + 2.0 * p2 * nx * ny;
    return vec3<f32>(fx * xd + skew * yd + cx, fy * yd + cy, 1.0);
}

// 1/32-px fixed point of a position, rounded half to even (OpenCV's INTER_BITS = 5); beyond
// +-65536 px it is pinned there (NaN too: `max` first), far outside any image. The same
// expression as `quantize_position` on the CPU: adding 1.5 * 2^23 rounds |v| <= 2^22 to an
// integer (half to even) whose bits sit in the low mantissa (stages::ROUNDING_MAGIC, taken
// from the uniform so that the compiler cannot reassociate the addition). Not i32(round(v)):
// lavapipe converts f32 to i32 lane by lane (LLVM 15 scalarizes the saturating conversion),
// about ten instructions a lane; this was a fifth of the gray warp's instructions.
fn quantize_position(v: f32) -> i32 {
    let q = min(max(v * 32.0, -2097152.0), 2097152.0);
    return bitcast<i32>(q + bitcast<f32>(params.magic_bits)) - i32(params.magic_bits);
}

// Top-left tap and fractions (0..31) of a position.
struct Taps {
    x0: i32,
    y0: i32,
    ax: u32,
    ay: u32,
}

fn taps_of(s: vec3<f32>) -> Taps {
    let qx = quantize_position(s.x);
    let qy = quantize_position(s.y);
    return Taps(qx >> 5u, qy >> 5u, u32(qx & 31), u32(qy & 31));
}

// Four consecutive output pixels of a row (past the row's end, the last one again: their
// results are not stored), their taps and the span of those taps.
struct Run {
    t0: Taps,
    t1: Taps,
    t2: Taps,
    t3: Taps,
    valid: vec4<bool>, // w != 0
    lo: i32,           // leftmost tap column
    hi: i32,           // rightmost tap column (lo..hi: every x0 and x0 + 1)
    // Whether all four share the top tap row t0.y0 and the whole window (lo..hi, that row and
    // the next) lies inside the source.
    windowed: bool,
}

fn run_of(x: u32, y: u32, lens: bool) -> Run {
    let last = params.dst_width - 1u;
    let s0 = source_position(x, y, lens);
    let s1 = source_position(min(x + 1u, last), y, lens);
    let s2 = source_position(min(x + 2u, last), y, lens);
    let s3 = source_position(min(x + 3u, last), y, lens);
    let t0 = taps_of(s0);
    let t1 = taps_of(s1);
    let t2 = taps_of(s2);
    let t3 = taps_of(s3);
    let valid = vec4<f32>(s0.z, s1.z, s2.z, s3.z) > vec4<f32>(0.0);
    let lo = min(min(t0.x0, t1.x0), min(t2.x0, t3.x0));
    let hi = max(max(t0.x0, t1.x0), max(t2.x0, t3.x0)) + 1;
    let ty = t0.y0;
    let windowed = all(valid) && t1.y0 == ty && t2.y0 == ty && t3.y0 == ty && lo >= 0
        && hi < i32(params.src_width) && ty >= 0 && ty + 1 < i32(params.src_height);
    return Run(t0, t1, t2, t3, valid, lo, hi, windowed);
}

// Pixel k of a run (selects: a private array indexed at run time is slow on lavapipe).
fn pick_i32(v: vec4<i32>, k: u32) -> i32 {
    return select(select(v.x, v.y, k == 1u), select(v.z, v.w, k == 3u), k >= 2u);
}

fn pick_u32(v: vec4<u32>, k: u32) -> u32 {
    return select(select(v.x, v.y, k == 1u), select(v.z, v.w, k == 3u), k >= 2u);
}

fn run_taps(r: Run, k: u32) -> Taps {
    return Taps(
        pick_i32(vec4<i32>(r.t0.x0, r.t1.x0, r.t2.x0, r.t3.x0), k),
        pick_i32(vec4<i32>(r.t0.y0, r.t1.y0, r.t2.y0, r.t3.y0), k),
        pick_u32(vec4<u32>(r.t0.ax, r.t1.ax, r.t2.ax, r.t3.ax), k),
        pick_u32(vec4<u32>(r.t0.ay, r.t1.ay, r.t2.ay, r.t3.ay), k),
    );
}

fn run_valid(r: Run, k: u32) -> bool {
    return pick_u32(select(vec4<u32>(0u), vec4<u32>(1u), r.valid), k) != 0u;
}

// A tap's texel clamped into the source (the nearest edge pixel: the replicate border) and
// whether the tap takes the border value instead (outside, constant border). Loading the
// clamped texel unconditionally costs less on lavapipe than a branch around the load.
struct Tap {
    x: u32,
    y: u32,
    border: bool,
}

fn tap_at(x: i32, y: i32) -> Tap {
    let w = i32(params.src_width);
    let h = i32(params.src_height);
    let inside = x >= 0 && x < w && y >= 0 && y < h;
    return Tap(u32(clamp(x, 0, w - 1)), u32(clamp(y, 0, h - 1)), !inside && params.border_mode != 1u);
}

fn gray_tap(x: i32, y: i32) -> u32 {
    let t = tap_at(x, y);
    let v = (gray_src[t.y * params.src_stride + (t.x >> 2u)] >> (8u * (t.x & 3u))) & 0xffu;
    return select(v, params.border_value & 0xffu, t.border);
}

fn bytes_of(word: u32) -> vec4<u32> {
    return vec4<u32>(word & 0xffu, (word >> 8u) & 0xffu, (word >> 16u) & 0xffu, word >> 24u);
}

// OpenCV's fixed-point bilinear blend (exact integers; at most 1024 * 255).
fn blend(p00: vec4<u32>, p01: vec4<u32>, p10: vec4<u32>, p11: vec4<u32>, ax: u32, ay: u32) -> vec4<u32> {
    let top = p00 * (32u - ax) + p01 * ax;
    let bottom = p10 * (32u - ax) + p11 * ax;
    return (top * (32u - ay) + bottom * ay + vec4<u32>(512u)) >> vec4<u32>(10u);
}

fn blend_gray(p00: u32, p01: u32, p10: u32, p11: u32, ax: u32, ay: u32) -> u32 {
    let top = p00 * (32u - ax) + p01 * ax;
    let bottom = p10 * (32u - ax) + p11 * ax;
    return (top * (32u - ay) + bottom * ay + 512u) >> 10u;
}

fn outside_gray() -> u32 {
    if (params.border_mode == 1u) {
        return 0u;
    }
    return params.border_value & 0xffu;
}

// Runs an invocation warps, and the workgroup's shape: a workgroup covers GROUP_X * RUNS runs
// of GROUP_Y rows, its lanes on adjacent runs at every step. On lavapipe (Mesa 25) starting an
// invocation costs about 10 ns, a quarter of a gray run's work: one run an invocation was
// 1.1x slower.
const RUNS: u32 = 4u;
const GROUP_X: u32 = 16u;
const GROUP_Y: u32 = 16u;

// Run k (0..RUNS) of an invocation, counted in runs of four pixels from the row's start.
fn run_index(lid: vec3<u32>, wid: vec3<u32>, k: u32) -> u32 {
    return wid.x * GROUP_X * RUNS + k * GROUP_X + lid.x;
}

// The output row of an invocation's runs.
fn run_row(lid: vec3<u32>, wid: vec3<u32>) -> u32 {
    return wid.y * GROUP_Y + lid.y;
}

@compute @workgroup_size(GROUP_X, GROUP_Y, 1)
fn warp_gray(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    params = uniforms;
    gray_runs(lid, wid, false);
}

@compute @workgroup_size(GROUP_X, GROUP_Y, 1)
fn warp_gray_lens(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    params = uniforms;
    gray_runs(lid, wid, true);
}

// An invocation's runs: the windowed ones first, then the others tap by tap, their positions
// computed again. The second loop is skipped where the group's vote says no run of it is left
// (shaders/vote.wgsl): lavapipe otherwise runs it, its lanes masked, for every SIMD group. One
// vote an invocation, not one a run: on lavapipe a vote costs hundreds of instructions.
fn gray_runs(lid: vec3<u32>, wid: vec3<u32>, lens: bool) {
    let y = run_row(lid, wid);
    var slow = 0u; // bit k: run k is left for the tap-by-tap loop
    for (var k = 0u; k < RUNS; k = k + 1u) {
        let run = run_index(lid, wid, k);
        if (4u * run < params.dst_width && y < params.dst_height) {
            let r = run_of(4u * run, y, lens);
            if (gray_windowed(r)) {
                store_gray(gray_window_word(r), run, y);
            } else {
                slow = slow | (1u << k);
            }
        }
    }
    if (!subgroup_all(slow == 0u)) {
        for (var k = 0u; k < RUNS; k = k + 1u) {
            if ((slow & (1u << k)) != 0u) {
                let run = run_index(lid, wid, k);
                store_gray(gray_tap_word(run_of(4u * run, y, lens)), run, y);
            }
        }
    }
}

// Whether a run's taps lie in one window of two words of its top tap row and of the next.
fn gray_windowed(r: Run) -> bool {
    return r.windowed && r.hi - ((r.lo >> 2) << 2) < 8;
}

// A windowed run's output word: four loads for its sixteen taps.
fn gray_window_word(r: Run) -> u32 {
    let wx = r.lo >> 2u;
    let origin = wx << 2u;
    let base = u32(r.t0.y0) * params.src_stride + u32(wx);
    let top = vec2<u32>(gray_src[base], gray_src[base + 1u]);
    let bottom = vec2<u32>(gray_src[base + params.src_stride], gray_src[base + params.src_stride + 1u]);
    return window_gray(top, bottom, r.t0, origin)
        | (window_gray(top, bottom, r.t1, origin) << 8u)
        | (window_gray(top, bottom, r.t2, origin) << 16u)
        | (window_gray(top, bottom, r.t3, origin) << 24u);
}

// Any run's output word, tap by tap (borders, the line at infinity, steep or stretched spots).
fn gray_tap_word(r: Run) -> u32 {
    var packed = 0u;
    for (var k = 0u; k < 4u; k = k + 1u) {
        let t = run_taps(r, k);
        let v = blend_gray(gray_tap(t.x0, t.y0), gray_tap(t.x0 + 1, t.y0),
            gray_tap(t.x0, t.y0 + 1), gray_tap(t.x0 + 1, t.y0 + 1), t.ax, t.ay);
        packed = packed | (select(outside_gray(), v, run_valid(r, k)) << (8u * k));
    }
    return packed;
}

// Byte i (0..7) of two consecutive words.
fn window_byte(w: vec2<u32>, i: u32) -> u32 {
    return (select(w.x, w.y, i >= 4u) >> (8u * (i & 3u))) & 0xffu;
}

fn window_gray(top: vec2<u32>, bottom: vec2<u32>, t: Taps, origin: i32) -> u32 {
    let i = u32(t.x0 - origin);
    return blend_gray(window_byte(top, i), window_byte(top, i + 1u), window_byte(bottom, i),
        window_byte(bottom, i + 1u), t.ax, t.ay);
}

@compute @workgroup_size(GROUP_X, GROUP_Y, 1)
fn warp_rgba(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    params = uniforms;
    rgba_runs(lid, wid, false);
}

@compute @workgroup_size(GROUP_X, GROUP_Y, 1)
fn warp_rgba_lens(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    params = uniforms;
    rgba_runs(lid, wid, true);
}

// As gray_runs.
fn rgba_runs(lid: vec3<u32>, wid: vec3<u32>, lens: bool) {
    let y = run_row(lid, wid);
    var slow = 0u;
    for (var k = 0u; k < RUNS; k = k + 1u) {
        let run = run_index(lid, wid, k);
        if (4u * run < params.dst_width && y < params.dst_height) {
            let r = run_of(4u * run, y, lens);
            if (rgba_windowed(r)) {
                store_rgba(rgba_window_run(r, false).rgba, run, y);
            } else {
                slow = slow | (1u << k);
            }
        }
    }
    if (!subgroup_all(slow == 0u)) {
        for (var k = 0u; k < RUNS; k = k + 1u) {
            if ((slow & (1u << k)) != 0u) {
                let run = run_index(lid, wid, k);
                store_rgba(rgba_tap_run(run_of(4u * run, y, lens), false).rgba, run, y);
            }
        }
    }
}

// Both views of a frame: each run's source positions computed and its RGBA taps loaded once,
// for the RGBA blend and the gray one of their luma (as the CPU twin's frame shares positions
// tile by tile).
@compute @workgroup_size(GROUP_X, GROUP_Y, 1)
fn warp_both(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    params = uniforms;
    both_runs(lid, wid, false);
}

@compute @workgroup_size(GROUP_X, GROUP_Y, 1)
fn warp_both_lens(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    params = uniforms;
    both_runs(lid, wid, true);
}

// As gray_runs.
fn both_runs(lid: vec3<u32>, wid: vec3<u32>, lens: bool) {
    let y = run_row(lid, wid);
    var slow = 0u;
    for (var k = 0u; k < RUNS; k = k + 1u) {
        let run = run_index(lid, wid, k);
        if (4u * run < params.dst_width && y < params.dst_height) {
            let r = run_of(4u * run, y, lens);
            if (rgba_windowed(r)) {
                store_both(rgba_window_run(r, true), run, y);
            } else {
                slow = slow | (1u << k);
            }
        }
    }
    both_slow_runs(lid, wid, slow, lens);
}

// A run's RGBA words and its gray word.
fn store_both(out: RunOut, run: u32, y: u32) {
    store_rgba(out.rgba, run, y);
    store_gray(out.gray, run, y);
}

// The runs an invocation left for the tap-by-tap loop (bit k of `slow`: run k), in the SIMD
// groups that have any (the vote; as gray_runs), stored as both views.
fn both_slow_runs(lid: vec3<u32>, wid: vec3<u32>, slow: u32, lens: bool) {
    if (!subgroup_all(slow == 0u)) {
        let y = run_row(lid, wid);
        for (var k = 0u; k < RUNS; k = k + 1u) {
            if ((slow & (1u << k)) != 0u) {
                let run = run_index(lid, wid, k);
                store_both(rgba_tap_run(run_of(4u * run, y, lens), true), run, y);
            }
        }
    }
}

// The gray view and the paint channels of the RGBA one (warp_both's blends, the RGBA words
// turned into paint instead of stored): the frame pipeline's kernel where the colour view is
// not read back. Three stores a run instead of five; the lane features then load two words a
// paint word instead of four.
@compute @workgroup_size(GROUP_X, GROUP_Y, 1)
fn warp_paint(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    params = uniforms;
    paint_runs(lid, wid, false);
}

@compute @workgroup_size(GROUP_X, GROUP_Y, 1)
fn warp_paint_lens(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    params = uniforms;
    paint_runs(lid, wid, true);
}

// As both_runs.
fn paint_runs(lid: vec3<u32>, wid: vec3<u32>, lens: bool) {
    let y = run_row(lid, wid);
    var slow = 0u;
    for (var k = 0u; k < RUNS; k = k + 1u) {
        let run = run_index(lid, wid, k);
        if (4u * run < params.dst_width && y < params.dst_height) {
            let r = run_of(4u * run, y, lens);
            if (rgba_windowed(r)) {
                store_paint_views(rgba_window_run(r, true), run, y);
            } else {
                slow = slow | (1u << k);
            }
        }
    }
    paint_slow_runs(lid, wid, slow, lens);
}

// A run's paint channels and its gray word.
fn store_paint_views(out: RunOut, run: u32, y: u32) {
    store_paint(out.rgba, run, y);
    store_gray(out.gray, run, y);
}

// As both_slow_runs, stored as the gray view and the paint.
fn paint_slow_runs(lid: vec3<u32>, wid: vec3<u32>, slow: u32, lens: bool) {
    if (!subgroup_all(slow == 0u)) {
        let y = run_row(lid, wid);
        for (var k = 0u; k < RUNS; k = k + 1u) {
            if ((slow & (1u << k)) != 0u) {
                let run = run_index(lid, wid, k);
                store_paint_views(rgba_tap_run(run_of(4u * run, y, lens), true), run, y);
            }
        }
    }
}

// A run's paint channels; the bytes of pixels past the row's end are zero (as the lane features'
// RGBA path takes them).
fn store_paint(p: vec4<u32>, run: u32, y: u32) {
    let n = min(params.dst_width - 4u * run, 4u);
    let keep = select(0xffffffffu, (1u << (8u * n)) - 1u, n < 4u);
    paint_dst[y * params.dst_stride + run] = paint_of(p) & vec2<u32>(keep);
}

// gray.wgsl's luma (OpenCV's BGR2GRAY) of RGBA words.
fn luma4(p: vec4<u32>) -> vec4<u32> {
    let r = p & vec4<u32>(0xffu);
    let g = (p >> vec4<u32>(8u)) & vec4<u32>(0xffu);
    let b = (p >> vec4<u32>(16u)) & vec4<u32>(0xffu);
    return (r * 9798u + g * 19235u + b * 3735u + vec4<u32>(16384u)) >> vec4<u32>(15u);
}

fn luma(p: u32) -> u32 {
    return luma4(vec4<u32>(p)).x;
}

// A tap of the RGBA frame: its texel word (the border value outside, constant border), and its
// gray value as the gray frame's tap would give it.
struct Texel {
    word: u32,
    gray: u32,
}

fn rgba_texel(x: i32, y: i32) -> Texel {
    let t = tap_at(x, y);
    let word = rgba_src[t.y * params.src_width + t.x];
    return Texel(select(word, params.border_value, t.border),
        select(luma(word), params.border_value & 0xffu, t.border));
}

// Word i (0..5) of a row's window (a: words 0..2, b: words 3..5).
fn window_word(a: vec3<u32>, b: vec3<u32>, i: u32) -> u32 {
    let low = select(select(a.x, a.y, i >= 1u), a.z, i >= 2u);
    let high = select(select(b.x, b.y, i >= 4u), b.z, i >= 5u);
    return select(low, high, i >= 3u);
}

// A pixel's four tap words (top left, top right, bottom left, bottom right) from the RGBA window
// (a: words 0..2 of a row, b: words 3..5).
fn window_taps(ta: vec3<u32>, tb: vec3<u32>, ba: vec3<u32>, bb: vec3<u32>, t: Taps, origin: i32) -> vec4<u32> {
    let i = u32(t.x0 - origin);
    return vec4<u32>(window_word(ta, tb, i), window_word(ta, tb, i + 1u), window_word(ba, bb, i),
        window_word(ba, bb, i + 1u));
}

// OpenCV's fixed-point blend of a pixel's four RGBA tap words, packed into one word.
fn blend_rgba(w: vec4<u32>, ax: u32, ay: u32) -> u32 {
    let v = blend(bytes_of(w.x), bytes_of(w.y), bytes_of(w.z), bytes_of(w.w), ax, ay);
    return v.x | (v.y << 8u) | (v.z << 16u) | (v.w << 24u);
}

// As blend_rgba(window_taps(..)), written out: that form executed 1.4% more instructions in
// the RGBA warp on lavapipe (callgrind), the same arithmetic scheduled otherwise.
fn window_rgba(ta: vec3<u32>, tb: vec3<u32>, ba: vec3<u32>, bb: vec3<u32>, t: Taps, origin: i32) -> u32 {
    let i = u32(t.x0 - origin);
    let v = blend(
        bytes_of(window_word(ta, tb, i)),
        bytes_of(window_word(ta, tb, i + 1u)),
        bytes_of(window_word(ba, bb, i)),
        bytes_of(window_word(ba, bb, i + 1u)),
        t.ax,
        t.ay,
    );
    return v.x | (v.y << 8u) | (v.z << 16u) | (v.w << 24u);
}

// A pixel's RGBA blend (x) and gray blend (y) from the RGBA window: the tap words picked once,
// the gray taps their luma.
fn window_both(ta: vec3<u32>, tb: vec3<u32>, ba: vec3<u32>, bb: vec3<u32>, t: Taps, origin: i32) -> vec2<u32> {
    let w = window_taps(ta, tb, ba, bb, t, origin);
    let g = luma4(w);
    return vec2<u32>(blend_rgba(w, t.ax, t.ay), blend_gray(g.x, g.y, g.z, g.w, t.ax, t.ay));
}

// A run's four RGBA output pixels and, where asked, its gray view's word.
struct RunOut {
    rgba: vec4<u32>,
    gray: u32,
}

// Whether a run's taps lie in one window of six pixels of its top tap row and of the next.
fn rgba_windowed(r: Run) -> bool {
    return r.windowed && r.hi - r.lo < 6;
}

// A windowed run's four RGBA output pixels and, with `with_gray` (a constant at each call), its
// gray view's word. The callers store them (an entry point's bindings are the globals it
// reaches, so the RGBA warp must not reach gray_dst).
fn rgba_window_run(r: Run, with_gray: bool) -> RunOut {
    // The window: up to six pixels of the top tap row and of the next, from lo; the last
    // three only as far as the span needs them (lanes that skip a load pay a fraction of it).
    let span = r.hi - r.lo;
    let base = u32(r.t0.y0) * params.src_width + u32(r.lo);
    let below = base + params.src_width;
    let ta = vec3<u32>(rgba_src[base], rgba_src[base + 1u], rgba_src[base + 2u]);
    let ba = vec3<u32>(rgba_src[below], rgba_src[below + 1u], rgba_src[below + 2u]);
    var tb = vec3<u32>(0u);
    var bb = vec3<u32>(0u);
    if (span >= 3) {
        tb.x = rgba_src[base + 3u];
        bb.x = rgba_src[below + 3u];
    }
    if (span >= 4) {
        tb.y = rgba_src[base + 4u];
        bb.y = rgba_src[below + 4u];
    }
    if (span >= 5) {
        tb.z = rgba_src[base + 5u];
        bb.z = rgba_src[below + 5u];
    }
    if (with_gray) {
        // Each pixel's four tap words picked once, for its RGBA blend and its gray one.
        let b0 = window_both(ta, tb, ba, bb, r.t0, r.lo);
        let b1 = window_both(ta, tb, ba, bb, r.t1, r.lo);
        let b2 = window_both(ta, tb, ba, bb, r.t2, r.lo);
        let b3 = window_both(ta, tb, ba, bb, r.t3, r.lo);
        return RunOut(vec4<u32>(b0.x, b1.x, b2.x, b3.x), b0.y | (b1.y << 8u) | (b2.y << 16u) | (b3.y << 24u));
    }
    let p = vec4<u32>(
        window_rgba(ta, tb, ba, bb, r.t0, r.lo),
        window_rgba(ta, tb, ba, bb, r.t1, r.lo),
        window_rgba(ta, tb, ba, bb, r.t2, r.lo),
        window_rgba(ta, tb, ba, bb, r.t3, r.lo),
    );
    return RunOut(p, 0u);
}

// Any run's output, tap by tap (borders, the line at infinity, steep or stretched spots).
fn rgba_tap_run(r: Run, with_gray: bool) -> RunOut {
    let outside = select(params.border_value, 0xff000000u, params.border_mode == 1u);
    var p = vec4<u32>(0u);
    var gray = 0u;
    for (var k = 0u; k < 4u; k = k + 1u) {
        let t = run_taps(r, k);
        let p00 = rgba_texel(t.x0, t.y0);
        let p01 = rgba_texel(t.x0 + 1, t.y0);
        let p10 = rgba_texel(t.x0, t.y0 + 1);
        let p11 = rgba_texel(t.x0 + 1, t.y0 + 1);
        let v = blend_rgba(vec4<u32>(p00.word, p01.word, p10.word, p11.word), t.ax, t.ay);
        let valid = run_valid(r, k);
        let word = select(outside, v, valid);
        p = select(p, vec4<u32>(word), vec4<u32>(k) == vec4<u32>(0u, 1u, 2u, 3u));
        if (with_gray) {
            let g = blend_gray(p00.gray, p01.gray, p10.gray, p11.gray, t.ax, t.ay);
            gray = gray | (select(outside_gray(), g, valid) << (8u * k));
        }
    }
    return RunOut(p, gray);
}

fn store_gray(gray: u32, run: u32, y: u32) {
    let n = min(params.dst_width - 4u * run, 4u);
    let keep = select(0xffffffffu, (1u << (8u * n)) - 1u, n < 4u);
    gray_dst[y * params.dst_stride + run] = gray & keep;
}

fn store_rgba(p: vec4<u32>, run: u32, y: u32) {
    let x = run * 4u;
    let at = y * params.dst_width + x;
    rgba_dst[at] = p.x;
    if (x + 1u < params.dst_width) {
        rgba_dst[at + 1u] = p.y;
    }
    if (x + 2u < params.dst_width) {
        rgba_dst[at + 2u] = p.z;
    }
    if (x + 3u < params.dst_width) {
        rgba_dst[at + 3u] = p.w;
    }
}

// The run map: each windowed run's taps, computed once (warp_run_map, warp_run_map_lens) while
// the homography and the lens stay the same (a fixed camera, as the CPU twin's WarpMap is),
// then read by the mapped kernels in place of the source positions: three loads a run instead
// of four positions' projective and lens arithmetic. Three planes of `runs` words (runs =
// dst_stride * dst_height, run y * dst_stride + r the run r of row y), for a GPU's coalescing:
//   plane 0: lo | ty << 16 (the window's left column and top row), SLOW_RUN where the run is not
//            windowed (the mapped kernels compute its taps again, tap by tap);
//   plane 1: byte k = (x0 - lo) | ax << 3 of pixel k (x0 - lo is 0..4 in a window of six);
//   plane 2: byte k = ay of pixel k.
@group(0) @binding(6) var<storage, read_write> run_map_dst: array<u32>;
@group(0) @binding(7) var<storage, read> run_map: array<u32>;

// Sources are at most 16384 pixels a side, so no windowed run's head is all ones.
const SLOW_RUN: u32 = 0xffffffffu;

@compute @workgroup_size(GROUP_X, GROUP_Y, 1)
fn warp_run_map(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    params = uniforms;
    map_runs(lid, wid, false);
}

@compute @workgroup_size(GROUP_X, GROUP_Y, 1)
fn warp_run_map_lens(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    params = uniforms;
    map_runs(lid, wid, true);
}

fn map_runs(lid: vec3<u32>, wid: vec3<u32>, lens: bool) {
    let y = run_row(lid, wid);
    let runs = params.dst_stride * params.dst_height;
    for (var k = 0u; k < RUNS; k = k + 1u) {
        let run = run_index(lid, wid, k);
        if (4u * run < params.dst_width && y < params.dst_height) {
            let r = run_of(4u * run, y, lens);
            let i = y * params.dst_stride + run;
            var head = SLOW_RUN;
            var xs = 0u;
            var ys = 0u;
            if (rgba_windowed(r)) {
                head = u32(r.lo) | (u32(r.t0.y0) << 16u);
                xs = window_tap(r.t0, r.lo) | (window_tap(r.t1, r.lo) << 8u)
                    | (window_tap(r.t2, r.lo) << 16u) | (window_tap(r.t3, r.lo) << 24u);
                ys = r.t0.ay | (r.t1.ay << 8u) | (r.t2.ay << 16u) | (r.t3.ay << 24u);
            }
            run_map_dst[i] = head;
            run_map_dst[runs + i] = xs;
            run_map_dst[2u * runs + i] = ys;
        }
    }
}

// A pixel's byte of plane 1.
fn window_tap(t: Taps, lo: i32) -> u32 {
    return u32(t.x0 - lo) | (t.ax << 3u);
}

// The windowed run i of the map (its head already loaded), as run_of gave it.
fn mapped_run(i: u32, head: u32) -> Run {
    let runs = params.dst_stride * params.dst_height;
    let xs = vec4<u32>(run_map[runs + i]) >> vec4<u32>(0u, 8u, 16u, 24u);
    let ay = (vec4<u32>(run_map[2u * runs + i]) >> vec4<u32>(0u, 8u, 16u, 24u)) & vec4<u32>(31u);
    let lo = i32(head & 0xffffu);
    let ty = i32(head >> 16u);
    let x0 = vec4<i32>(lo) + vec4<i32>(xs & vec4<u32>(7u));
    let ax = (xs >> vec4<u32>(3u)) & vec4<u32>(31u);
    let hi = max(max(x0.x, x0.y), max(x0.z, x0.w)) + 1;
    return Run(Taps(x0.x, ty, ax.x, ay.x), Taps(x0.y, ty, ax.y, ay.y), Taps(x0.z, ty, ax.z, ay.z),
        Taps(x0.w, ty, ax.w, ay.w), vec4<bool>(true), lo, hi, true);
}

// warp_paint and warp_both by the run map (any lens: the runs left out of the map compute
// their taps with the uniform's).
@compute @workgroup_size(GROUP_X, GROUP_Y, 1)
fn warp_paint_mapped(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    params = uniforms;
    let y = run_row(lid, wid);
    var slow = 0u;
    for (var k = 0u; k < RUNS; k = k + 1u) {
        let run = run_index(lid, wid, k);
        if (4u * run < params.dst_width && y < params.dst_height) {
            let i = y * params.dst_stride + run;
            let head = run_map[i];
            if (head != SLOW_RUN) {
                store_paint_views(rgba_window_run(mapped_run(i, head), true), run, y);
            } else {
                slow = slow | (1u << k);
            }
        }
    }
    paint_slow_runs(lid, wid, slow, true);
}

@compute @workgroup_size(GROUP_X, GROUP_Y, 1)
fn warp_both_mapped(@builtin(local_invocation_id) lid: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    params = uniforms;
    let y = run_row(lid, wid);
    var slow = 0u;
    for (var k = 0u; k < RUNS; k = k + 1u) {
        let run = run_index(lid, wid, k);
        if (4u * run < params.dst_width && y < params.dst_height) {
            let i = y * params.dst_stride + run;
            let head = run_map[i];
            if (head != SLOW_RUN) {
                store_both(rgba_window_run(mapped_run(i, head), true), run, y);
            } else {
                slow = slow | (1u << k);
            }
        }
    }
    both_slow_runs(lid, wid, slow, true);
}
