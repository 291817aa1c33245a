// blur: separable Gaussian in OpenCV's 8-bit fixed point (taps sum to 256), REFLECT_101 border.
// horizontal: gray (4 pixels/word) -> exact 16-bit sums (2 per word);
// vertical: 16-bit sums -> gray, out = (sum_j k_j * h_j + 2^15) >> 16.
// One invocation handles one word of 4 output pixels, so no two invocations write one word.
// Shape (lavapipe runs 8 invocations in SIMD lanes, where an integer division or a per-lane
// buffer index costs a scalar loop): interior words read whole neighbour words once and take
// every tap from registers; only the few words whose taps cross the frame's edge take the
// per-pixel path with the reflection. Both paths compute the same integer sums.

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

// REFLECT_101; positions inside the frame return at once (the modulo, a scalar loop per SIMD
// lane on lavapipe, is left to the border words).
fn reflect_101(i: i32, len: i32) -> u32 {
    if (i >= 0 && i < len) {
        return u32(i);
    }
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

fn byte_of(w: u32, k: u32) -> u32 {
    return (w >> (8u * k)) & 0xffu;
}

// The 16-bit sums of the four pixels of word `word_x`, from the 12 pixels of words
// word_x - 1 ..= word_x + 1 (radius <= 4 reaches no further).
fn horizontal_interior(row: u32, word_x: u32) -> array<u32, 4> {
    let w0 = src[row + word_x - 1u];
    let w1 = src[row + word_x];
    let w2 = src[row + word_x + 1u];
    var p = array<u32, 12>(
        byte_of(w0, 0u), byte_of(w0, 1u), byte_of(w0, 2u), byte_of(w0, 3u),
        byte_of(w1, 0u), byte_of(w1, 1u), byte_of(w1, 2u), byte_of(w1, 3u),
        byte_of(w2, 0u), byte_of(w2, 1u), byte_of(w2, 2u), byte_of(w2, 3u),
    );
    var sums = array<u32, 4>(0u, 0u, 0u, 0u);
    if (params.radius == 2u) {
        // The 5x5 kernel is symmetric: k0 (p-2 + p+2) + k1 (p-1 + p+1) + k2 p.
        let k0 = tap(0u);
        let k1 = tap(1u);
        let k2 = tap(2u);
        sums[0] = k0 * (p[2] + p[6]) + k1 * (p[3] + p[5]) + k2 * p[4];
        sums[1] = k0 * (p[3] + p[7]) + k1 * (p[4] + p[6]) + k2 * p[5];
        sums[2] = k0 * (p[4] + p[8]) + k1 * (p[5] + p[7]) + k2 * p[6];
        sums[3] = k0 * (p[5] + p[9]) + k1 * (p[6] + p[8]) + k2 * p[7];
        return sums;
    }
    let r = params.radius;
    for (var j = 0u; j <= 2u * r; j = j + 1u) {
        let t = tap(j);
        let o = 4u + j - r;
        sums[0] = sums[0] + t * p[o];
        sums[1] = sums[1] + t * p[o + 1u];
        sums[2] = sums[2] + t * p[o + 2u];
        sums[3] = sums[3] + t * p[o + 3u];
    }
    return sums;
}

@compute @workgroup_size(64, 4, 1)
fn horizontal(@builtin(global_invocation_id) id: vec3<u32>) {
    let word_x = id.x;
    let y = id.y;
    if (word_x >= params.stride || y >= params.height) {
        return;
    }
    let r = i32(params.radius);
    var sums = array<u32, 4>(0u, 0u, 0u, 0u);
    if (params.radius <= 4u && word_x >= 1u && word_x * 4u + 8u <= params.width) {
        sums = horizontal_interior(y * params.stride, word_x);
    } else {
        let n = 2u * params.radius + 1u;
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
    let r = params.radius;
    let n = 2u * r + 1u;
    let row_words = 2u * params.stride;
    // Four sums, two words of the 16-bit rows, per tap row.
    var s = vec4<u32>(32768u);
    if (y >= r && y + r < params.height) {
        var at = (y - r) * row_words + 2u * word_x;
        for (var j = 0u; j < n; j = j + 1u) {
            let a = mid[at];
            let b = mid[at + 1u];
            let v = vec4<u32>(a & 0xffffu, a >> 16u, b & 0xffffu, b >> 16u);
            s = s + tap(j) * v;
            at = at + row_words;
        }
    } else {
        for (var j = 0u; j < n; j = j + 1u) {
            let sy = reflect_101(i32(y) + i32(j) - i32(r), i32(params.height));
            let at = sy * row_words + 2u * word_x;
            let a = mid[at];
            let b = mid[at + 1u];
            let v = vec4<u32>(a & 0xffffu, a >> 16u, b & 0xffffu, b >> 16u);
            s = s + tap(j) * v;
        }
    }
    let o = min(s >> vec4<u32>(16u), vec4<u32>(255u));
    // Pixels past the width in the last word stay 0, as the per-pixel loop left them.
    var packed = o.x | (o.y << 8u) | (o.z << 16u) | (o.w << 24u);
    let valid = params.width - min(word_x * 4u, params.width);
    if (valid < 4u) {
        packed = packed & ((1u << (8u * valid)) - 1u);
    }
    dst[y * params.stride + word_x] = packed;
}
