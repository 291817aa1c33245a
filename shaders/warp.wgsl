// warp: perspective warp with bilinear interpolation, lens distortion optionally fused in.
// Output pixel p -> q = H^-1 p (undistorted source) -> distortion model -> recorded pixel.
// warp_gray: one invocation per output word (4 gray pixels); warp_rgba: one per pixel.
// The positions mirror src/stages/warp/cpu.rs step by step (f32, same order); the blend is
// OpenCV's fixed point (1/32-px positions, integer weights summing to 1024), integer from the
// quantization on, so it matches the CPU twin bit for bit wherever the positions round alike.

struct Params {
    inverse: array<vec4<f32>, 3>,
    intrinsics: vec4<f32>,   // fx, fy, cx, cy
    distortion_a: vec4<f32>, // skew, k1, k2, p1
    distortion_b: vec4<f32>, // p2, k3, -, -
    src_width: u32,
    src_height: u32,
    dst_width: u32,
    dst_height: u32,
    src_stride: u32,
    dst_stride: u32,
    border_mode: u32,  // 0 constant, 1 replicate
    border_value: u32, // RGBA packed, low byte R
    use_lens: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> src: array<u32>;
@group(0) @binding(2) var<storage, read_write> dst: array<u32>;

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
    let ny = (sy - cy) / fy;
    let nx = (sx - cx - skew * ny) / fx;
    let r2 = nx * nx + ny * ny;
    let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    let xd = nx * radial + 2.0 * p1 * nx * ny + p2 * (r2 + 2.0 * nx * nx);
    let yd = ny * radial + p1 * (r2 + 2.0 * ny * ny) + 2.0 * p2 * nx * ny;
    return vec3<f32>(fx * xd + skew * yd + cx, fy * yd + cy, 1.0);
}

// 1/32-px fixed point of a position, rounded half to even (OpenCV's INTER_BITS = 5); beyond
// +-65536 px it is pinned there, far outside any image. Same as `quantize_position` on the CPU.
fn quantize_position(v: f32) -> i32 {
    return i32(round(clamp(v * 32.0, -2097152.0, 2097152.0)));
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

// Source texel position after the border rule (per tap, as OpenCV); x = -1 for "use the
// border value". Kept as (x, y), not a flat index: splitting an index back into x and y takes
// an integer division, which lavapipe runs as a scalar loop over its SIMD lanes.
fn texel_at(x: i32, y: i32) -> vec2<i32> {
    let w = i32(params.src_width);
    let h = i32(params.src_height);
    if (x >= 0 && x < w && y >= 0 && y < h) {
        return vec2<i32>(x, y);
    }
    if (params.border_mode == 1u) {
        return vec2<i32>(clamp(x, 0, w - 1), clamp(y, 0, h - 1));
    }
    return vec2<i32>(-1, 0);
}

// The two horizontal taps (x, y) and (x + 1, y), with one load for both when they share a
// word (three times in four): on lavapipe a load from a buffer costs a scalar loop over the
// SIMD lanes, and the second one is skipped by the lanes that do not need it.
fn gray_pair(x: i32, y: i32) -> vec2<u32> {
    let a = texel_at(x, y);
    let b = texel_at(x + 1, y);
    let a_in = a.x >= 0;
    let b_in = b.x >= 0;
    let wa = u32(a.y) * params.src_stride + (u32(a.x) >> 2u);
    let wb = u32(b.y) * params.src_stride + (u32(b.x) >> 2u);
    var first = 0u;
    if (a_in) {
        first = src[wa];
    }
    var second = first;
    if (b_in && (!a_in || wb != wa)) {
        second = src[wb];
    }
    let border = params.border_value & 0xffu;
    return vec2<u32>(
        select(border, (first >> (8u * (u32(a.x) & 3u))) & 0xffu, a_in),
        select(border, (second >> (8u * (u32(b.x) & 3u))) & 0xffu, b_in),
    );
}

fn bytes_of(word: u32) -> vec4<u32> {
    return vec4<u32>(word & 0xffu, (word >> 8u) & 0xffu, (word >> 16u) & 0xffu, word >> 24u);
}

fn rgba_texel(x: i32, y: i32) -> vec4<u32> {
    let t = texel_at(x, y);
    if (t.x < 0) {
        return bytes_of(params.border_value);
    }
    return bytes_of(src[u32(t.y) * params.src_width + u32(t.x)]);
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

@compute @workgroup_size(64, 4, 1)
fn warp_gray(@builtin(global_invocation_id) id: vec3<u32>) {
    gray_word(id, false);
}

@compute @workgroup_size(64, 4, 1)
fn warp_gray_lens(@builtin(global_invocation_id) id: vec3<u32>) {
    gray_word(id, true);
}

fn gray_word(id: vec3<u32>, lens: bool) {
    let word_x = id.x;
    let y = id.y;
    if (word_x >= params.dst_stride || y >= params.dst_height) {
        return;
    }
    var packed = 0u;
    for (var k = 0u; k < 4u; k = k + 1u) {
        let x = word_x * 4u + k;
        if (x >= params.dst_width) {
            break;
        }
        let s = source_position(x, y, lens);
        var value = outside_gray();
        if (s.z > 0.0) {
            let t = taps_of(s);
            let top = gray_pair(t.x0, t.y0);
            let bottom = gray_pair(t.x0, t.y0 + 1);
            value = blend_gray(top.x, top.y, bottom.x, bottom.y, t.ax, t.ay);
        }
        packed = packed | (value << (8u * k));
    }
    dst[y * params.dst_stride + word_x] = packed;
}

@compute @workgroup_size(16, 16, 1)
fn warp_rgba(@builtin(global_invocation_id) id: vec3<u32>) {
    rgba_pixel(id, false);
}

@compute @workgroup_size(16, 16, 1)
fn warp_rgba_lens(@builtin(global_invocation_id) id: vec3<u32>) {
    rgba_pixel(id, true);
}

fn rgba_pixel(id: vec3<u32>, lens: bool) {
    let x = id.x;
    let y = id.y;
    if (x >= params.dst_width || y >= params.dst_height) {
        return;
    }
    let s = source_position(x, y, lens);
    var out = params.border_value;
    if (params.border_mode == 1u) {
        out = 0xff000000u;
    }
    if (s.z > 0.0) {
        let t = taps_of(s);
        let v = blend(
            rgba_texel(t.x0, t.y0),
            rgba_texel(t.x0 + 1, t.y0),
            rgba_texel(t.x0, t.y0 + 1),
            rgba_texel(t.x0 + 1, t.y0 + 1),
            t.ax,
            t.ay,
        );
        out = v.x | (v.y << 8u) | (v.z << 16u) | (v.w << 24u);
    }
    dst[y * params.dst_stride + x] = out;
}
