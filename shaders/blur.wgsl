// blur: separable Gaussian in OpenCV's 8-bit fixed point (taps sum to 256), REFLECT_101 border.
// horizontal: gray (4 pixels/word) -> exact 16-bit sums (2 per word);
// vertical: 16-bit sums -> gray, out = (sum_j k_j * h_j + 2^15) >> 16.
// One invocation handles one word of 4 output pixels, so no two invocations write one word.

struct Params {
    width: u32,
    height: u32,
    stride: u32, // words per gray row; the 16-bit rows hold 2 * stride words
    radius: u32,
    taps: array<vec4<u32>, 4>,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> src: array<u32>;
@group(0) @binding(2) var<storage, read_write> mid: array<u32>;
@group(0) @binding(3) var<storage, read_write> dst: array<u32>;

fn tap(j: u32) -> u32 {
    return params.taps[j / 4u][j % 4u];
}

fn reflect_101(i: i32, len: i32) -> u32 {
    if (len == 1) {
        return 0u;
    }
    let period = 2 * (len - 1);
    var m = i % period;
    if (m < 0) {
        m = m + period;
    }
    if (m >= len) {
        m = period - m;
    }
    return u32(m);
}

fn src_pixel(x: u32, y: u32) -> u32 {
    return (src[y * params.stride + x / 4u] >> (8u * (x % 4u))) & 0xffu;
}

fn mid_value(x: u32, y: u32) -> u32 {
    return (mid[y * 2u * params.stride + x / 2u] >> (16u * (x % 2u))) & 0xffffu;
}

@compute @workgroup_size(64, 4, 1)
fn horizontal(@builtin(global_invocation_id) id: vec3<u32>) {
    let word_x = id.x;
    let y = id.y;
    if (word_x >= params.stride || y >= params.height) {
        return;
    }
    let r = i32(params.radius);
    let n = 2u * params.radius + 1u;
    var sums = array<u32, 4>(0u, 0u, 0u, 0u);
    for (var k = 0u; k < 4u; k = k + 1u) {
        let x = word_x * 4u + k;
        if (x < params.width) {
            var s = 0u;
            for (var j = 0u; j < n; j = j + 1u) {
                let sx = reflect_101(i32(x) + i32(j) - r, i32(params.width));
                s = s + tap(j) * src_pixel(sx, y);
            }
            sums[k] = s;
        }
    }
    let base = y * 2u * params.stride + word_x * 2u;
    mid[base] = sums[0] | (sums[1] << 16u);
    mid[base + 1u] = sums[2] | (sums[3] << 16u);
}

@compute @workgroup_size(64, 4, 1)
fn vertical(@builtin(global_invocation_id) id: vec3<u32>) {
    let word_x = id.x;
    let y = id.y;
    if (word_x >= params.stride || y >= params.height) {
        return;
    }
    let r = i32(params.radius);
    let n = 2u * params.radius + 1u;
    var packed = 0u;
    for (var k = 0u; k < 4u; k = k + 1u) {
        let x = word_x * 4u + k;
        if (x < params.width) {
            var s = 32768u;
            for (var j = 0u; j < n; j = j + 1u) {
                let sy = reflect_101(i32(y) + i32(j) - r, i32(params.height));
                s = s + tap(j) * mid_value(x, sy);
            }
            packed = packed | (min(s >> 16u, 255u) << (8u * k));
        }
    }
    dst[y * params.stride + word_x] = packed;
}
