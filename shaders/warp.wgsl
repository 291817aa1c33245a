// warp: perspective warp with bilinear interpolation, lens distortion optionally fused in.
// Output pixel p -> q = H^-1 p (undistorted source) -> distortion model -> recorded pixel.
// warp_gray: one invocation per output word (4 gray pixels); warp_rgba: one per pixel.
// The arithmetic mirrors src/stages/warp/cpu.rs step by step (f32, same order).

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
fn source_position(x: u32, y: u32) -> vec3<f32> {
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
    if (params.use_lens == 0u) {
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

// Replicate mode clamps the position into the image (same result as replicating edge
// pixels outward); constant mode keeps it and reports whether any tap touches the image.
fn clamp_position(s: vec3<f32>) -> vec3<f32> {
    if (params.border_mode == 1u) {
        let w = f32(params.src_width);
        let h = f32(params.src_height);
        return vec3<f32>(clamp(s.x, 0.0, w - 1.0), clamp(s.y, 0.0, h - 1.0), s.z);
    }
    return s;
}

fn inside_taps(s: vec3<f32>) -> bool {
    let w = f32(params.src_width);
    let h = f32(params.src_height);
    return s.z > 0.0 && s.x > -1.0 && s.x < w && s.y > -1.0 && s.y < h;
}

// Bilinear taps of a position: top-left corner and fractions.
struct Taps {
    x0: i32,
    y0: i32,
    ax: f32,
    ay: f32,
}

fn taps_of(s: vec3<f32>) -> Taps {
    let x0f = floor(s.x);
    let y0f = floor(s.y);
    return Taps(i32(x0f), i32(y0f), s.x - x0f, s.y - y0f);
}

// Source texel index after the border rule; -1 for "use the border value".
fn texel_index(x: i32, y: i32) -> i32 {
    let w = i32(params.src_width);
    let h = i32(params.src_height);
    if (x >= 0 && x < w && y >= 0 && y < h) {
        return y * w + x;
    }
    if (params.border_mode == 1u) {
        return clamp(y, 0, h - 1) * w + clamp(x, 0, w - 1);
    }
    return -1;
}

fn gray_texel(x: i32, y: i32) -> f32 {
    let i = texel_index(x, y);
    if (i < 0) {
        return f32(params.border_value & 0xffu);
    }
    let xs = u32(i) % params.src_width;
    let ys = u32(i) / params.src_width;
    return f32((src[ys * params.src_stride + xs / 4u] >> (8u * (xs % 4u))) & 0xffu);
}

// Exact byte values (unpack4x8unorm's v / 255 * 255 need not give back v exactly).
fn bytes_of(word: u32) -> vec4<f32> {
    return vec4<f32>(
        f32(word & 0xffu),
        f32((word >> 8u) & 0xffu),
        f32((word >> 16u) & 0xffu),
        f32(word >> 24u),
    );
}

fn rgba_texel(x: i32, y: i32) -> vec4<f32> {
    let i = texel_index(x, y);
    if (i < 0) {
        return bytes_of(params.border_value);
    }
    return bytes_of(src[u32(i)]);
}

fn quantize(v: f32) -> u32 {
    return u32(round(clamp(v, 0.0, 255.0)));
}

fn outside_gray() -> u32 {
    if (params.border_mode == 1u) {
        return 0u;
    }
    return params.border_value & 0xffu;
}

@compute @workgroup_size(64, 4, 1)
fn warp_gray(@builtin(global_invocation_id) id: vec3<u32>) {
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
        let s = clamp_position(source_position(x, y));
        var value = outside_gray();
        if (inside_taps(s)) {
            let t = taps_of(s);
            let top = gray_texel(t.x0, t.y0) * (1.0 - t.ax) + gray_texel(t.x0 + 1, t.y0) * t.ax;
            let bottom = gray_texel(t.x0, t.y0 + 1) * (1.0 - t.ax) + gray_texel(t.x0 + 1, t.y0 + 1) * t.ax;
            value = quantize(top * (1.0 - t.ay) + bottom * t.ay);
        }
        packed = packed | (value << (8u * k));
    }
    dst[y * params.dst_stride + word_x] = packed;
}

@compute @workgroup_size(16, 16, 1)
fn warp_rgba(@builtin(global_invocation_id) id: vec3<u32>) {
    let x = id.x;
    let y = id.y;
    if (x >= params.dst_width || y >= params.dst_height) {
        return;
    }
    let s = clamp_position(source_position(x, y));
    var out = params.border_value;
    if (params.border_mode == 1u) {
        out = 0xff000000u;
    }
    if (inside_taps(s)) {
        let t = taps_of(s);
        let top = rgba_texel(t.x0, t.y0) * (1.0 - t.ax) + rgba_texel(t.x0 + 1, t.y0) * t.ax;
        let bottom = rgba_texel(t.x0, t.y0 + 1) * (1.0 - t.ax) + rgba_texel(t.x0 + 1, t.y0 + 1) * t.ax;
        let v = top * (1.0 - t.ay) + bottom * t.ay;
        out = quantize(v.x) | (quantize(v.y) << 8u) | (quantize(v.z) << 16u) | (quantize(v.w) << 24u);
    }
    dst[y * params.dst_stride + x] = out;
}
