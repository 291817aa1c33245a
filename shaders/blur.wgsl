// blur: separable Gaussian in OpenCV's 8-bit fixed point (taps sum to 256), REFLECT_101 border.
// horizontal: gray (4 pixels/word) -> exact 16-bit sums (2 per word);
// vertical: 16-bit sums -> gray, out = (sum_j k_j * h_j + 2^15) >> 16.
// One invocation handles one word of 4 output pixels, so no two invocations write one word.
// Shape (lavapipe runs 8 invocations in SIMD lanes, where an integer division or a per-lane
// buffer index costs a scalar loop): interior words read whole neighbour words once and take
// every tap from registers; only the few words whose taps cross the frame's edge take the
// per-pixel path with the reflection. Both paths compute the same integer sums.
// `fused` (radius <= 2, the pipeline's 5x5) does both passes in one: an invocation walks down
// a tile of 64 rows and 16 pixels with the horizontal sums of the last five rows in registers
// (two 16-bit sums a word), so each source word is loaded 1.5 times (the tile's four words and a
// word on each side) and the 16-bit sums never go through memory. Its tiles inside the row
// read and write their rows through `interior_row` and `store_interior_row`, which the file
// appended to this one defines: blur_words.wgsl (a word a load and a store) or, on devices with
// 64-bit integers, blur_int64.wgsl (two words a load and a store). `fused_factored` is `fused`
// for taps that are all multiples of 16 (OpenCV's sigma-0 3x3 and 5x5), from the taps over 16:
// its vertical sums fit 16 bits and run two pixels a word, as the horizontal ones do.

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

// A fused tile: TILE rows of TILE_WORDS words (4 * TILE_WORDS pixels); its invocation keeps the
// horizontal sums of five rows of it live. `FUSED_TILE` and `FUSED_WORDS` in the driver. On
// lavapipe a per-lane load costs about ten instructions and a spilled SIMD register two, so the
// tile is as wide as the spills allow: with the sums two to a word (packed_sums), four words
// keep 40 values live (the same as two words of four sums a vector did) for 1.5 loads a word
// instead of 2. Device time, the bench's blur row, four alternating rounds (2026-12-22): 32
// rows of two words of vector sums 0.85 ms; of packed sums 0.77; four words 0.69; 64 rows of
// four words 0.63 (callgrind: 230 -> 184 million instructions); 32 rows of eight words 1.3-2.1.
const TILE: u32 = 64u;
const TILE_WORDS: u32 = 4u;
const ROW_WORDS: u32 = TILE_WORDS + 2u; // with one word of halo on each side

fn unpack(w: u32) -> vec4<u32> {
    return (vec4<u32>(w) >> vec4<u32>(0u, 8u, 16u, 24u)) & vec4<u32>(0xffu);
}

// Where the reflected positions -2, -1, len, len + 1 (the only ones a radius of 2 reaches)
// take their value from.
fn reflected(len: i32) -> vec4<i32> {
    return vec4<i32>(
        i32(reflect_101(-2, len)),
        i32(reflect_101(-1, len)),
        i32(reflect_101(len, len)),
        i32(reflect_101(len + 1, len)),
    );
}

// Pixel x of the row words w (words TILE_WORDS tx - 1 ..= TILE_WORDS (tx + 1)), for x inside them.
fn pick_pixel(w: array<u32, ROW_WORDS>, x0: i32, x: i32) -> u32 {
    let rel = (x - x0) >> 2u;
    var word = w[0];
    for (var k = 1; k < i32(ROW_WORDS); k = k + 1) {
        word = select(word, w[k], rel == k);
    }
    return (word >> (8u * u32(x & 3))) & 0xffu;
}

// Pixels d and d + 2 of a word's window, one a 16-bit half (pairs(c): pixels 0 and 2).
fn pairs(w: u32) -> u32 {
    return w & 0x00ff00ffu;
}

// The 16-bit horizontal sums of word c's four pixels (its left and right neighbour words l and
// n), two to a word as SWAR: x holds pixels 0 and 2, y pixels 1 and 3, in its low and high
// halves. No half overflows: the taps are nonnegative and sum to 256, so every partial sum is
// at most 255 * 256. Half the registers of four sums a vector, which on lavapipe is half the
// live SIMD registers a tile row keeps (and spills).
fn packed_sums(l: u32, c: u32, n: u32, k: vec3<u32>) -> vec2<u32> {
    let m2 = pairs((l >> 16u) | (c << 16u));
    let m1 = pairs((l >> 24u) | (c << 8u));
    let z = pairs(c);
    let p1 = pairs((c >> 8u) | (n << 24u));
    let p2 = pairs((c >> 16u) | (n << 16u));
    let p3 = pairs((c >> 24u) | (n << 8u));
    return vec2<u32>(
        k.x * (m2 + p2) + k.y * (m1 + p1) + k.z * z,
        k.x * (m1 + p3) + k.y * (z + p2) + k.z * p1,
    );
}

// The horizontal sums of the tile's words TILE_WORDS tx .. of source row y (packed_sums).
// `edge` (a constant at each call) says whether a tap may fall outside the row; without it the
// reflection and the clamped loads are left out.
fn horizontal_sums(tx: u32, y: u32, hx: vec4<i32>, k: vec3<u32>, edge: bool) -> array<vec2<u32>, TILE_WORDS> {
    let row = y * params.stride;
    let w0 = tx * TILE_WORDS;
    var words: array<u32, ROW_WORDS>;
    if (edge) {
        var loaded: array<u32, ROW_WORDS>;
        for (var i = 0u; i < ROW_WORDS; i = i + 1u) {
            loaded[i] = src[row + u32(clamp(i32(w0 + i) - 1, 0, i32(params.stride) - 1))];
        }
        // The tile's pixels and 4 on each side; those outside the frame that a tap reaches
        // reflected.
        let x0 = i32(w0 * 4u) - 4;
        let w = i32(params.width);
        let r = vec4<u32>(pick_pixel(loaded, x0, hx.x), pick_pixel(loaded, x0, hx.y), pick_pixel(loaded, x0, hx.z), pick_pixel(loaded, x0, hx.w));
        for (var i = 0; i < i32(ROW_WORDS); i = i + 1) {
            let x = vec4<i32>(x0 + 4 * i) + vec4<i32>(0, 1, 2, 3);
            var v = unpack(loaded[i]);
            v = select(v, vec4<u32>(r.x), x == vec4<i32>(-2));
            v = select(v, vec4<u32>(r.y), x == vec4<i32>(-1));
            v = select(v, vec4<u32>(r.z), x == vec4<i32>(w));
            v = select(v, vec4<u32>(r.w), x == vec4<i32>(w + 1));
            words[i] = v.x | (v.y << 8u) | (v.z << 16u) | (v.w << 24u);
        }
    } else {
        words = interior_row(row, w0);
    }
    var sums: array<vec2<u32>, TILE_WORDS>;
    for (var i = 1u; i <= TILE_WORDS; i = i + 1u) {
        sums[i - 1u] = packed_sums(words[i - 1u], words[i], words[i + 1u], k);
    }
    return sums;
}

// A word's four horizontal sums (packed_sums) in pixel order.
fn spread(s: vec2<u32>) -> vec4<u32> {
    return vec4<u32>(s.x & 0xffffu, s.y & 0xffffu, s.x >> 16u, s.y >> 16u);
}

const FUSED_GROUP_X: u32 = 8u; // tiles a workgroup is wide

@compute @workgroup_size(FUSED_GROUP_X, 4, 1)
fn fused(@builtin(global_invocation_id) id: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    fused_group(id, wid, false);
}

// `fused` for kernels whose taps are all multiples of 16 (3x3 and 5x5 with OpenCV's sigma 0:
// 64 128 64 and 16 64 96 64 16), the uniform holding the taps over 16 (c_i = k_i / 16, summing
// to 16). The sums then shrink by 16 a pass: the horizontal ones to at most 255 * 16 and the
// vertical ones to V' = V / 256 <= 255 * 256 = 65280, so the vertical pass too runs on two
// pixels a word in 16-bit halves (packed_sums' layout), never carrying from one half into the
// other (every partial sum is at most the whole, and the taps are nonnegative). Its output is
// the same byte: (V + 2^15) >> 16 = (256 V' + 2^15) >> 16 = (V' + 128) >> 8. A word's vertical
// sums are then seven operations on two words instead of some thirty on four lanes (callgrind,
// the kernel's own code on the bench's 1280x720 frame: 11.2 -> 9.9 million instructions; about
// half of what is left is lavapipe's lane-by-lane loads and stores).
@compute @workgroup_size(FUSED_GROUP_X, 4, 1)
fn fused_factored(@builtin(global_invocation_id) id: vec3<u32>, @builtin(workgroup_id) wid: vec3<u32>) {
    fused_group(id, wid, true);
}

// A fused kernel's invocation (`factored`, a constant at each call: `fused_factored`). A
// workgroup whose tiles' taps all lie inside the row skips the reflection and the clamped
// loads: a test on the workgroup's position is the same in every lane, so lavapipe branches
// instead of running both sides (callgrind: 391 -> 376 million instructions for the bench's
// blur row; the rest is the scalarized loads and stores, and spilled sums).
fn fused_group(id: vec3<u32>, wid: vec3<u32>, factored: bool) {
    let group_words = FUSED_GROUP_X * TILE_WORDS;
    let inside = wid.x >= 1u && (wid.x + 1u) * group_words * 4u + 2u <= params.width;
    if (inside) {
        fused_tile(id.x, id.y, false, factored);
    } else {
        fused_tile(id.x, id.y, true, factored);
    }
}

// The bytes of output word wx that lie in the row (pixels past the width stay 0).
fn inside_bytes(wx: u32) -> u32 {
    let x = vec4<u32>(wx * 4u) + vec4<u32>(0u, 1u, 2u, 3u);
    let b = select(vec4<u32>(0u), vec4<u32>(0xffu) << vec4<u32>(0u, 8u, 16u, 24u), x < vec4<u32>(params.width));
    return b.x | b.y | b.z | b.w;
}

// One fused tile (`edge`: whether a tap may fall outside the row; `factored`: the taps are the
// kernel's over 16, `fused_factored`; both constants at each call).
fn fused_tile(tx: u32, ty: u32, edge: bool, factored: bool) {
    if (tx * TILE_WORDS >= params.stride || ty * TILE >= params.height) {
        return;
    }
    // Taps k0 (outer) .. k2 (centre) of a kernel of radius <= 2, padded with zeros.
    let r = params.radius;
    let k = vec3<u32>(
        select(0u, tap(max(r, 2u) - 2u), r == 2u),
        select(0u, tap(max(r, 1u) - 1u), r >= 1u),
        tap(r),
    );
    let h = i32(params.height);
    let hx = reflected(i32(params.width));
    let vy = reflected(h);
    let y0 = i32(ty * TILE);
    var s0 = horizontal_sums(tx, source_row(y0 - 2, h, vy), hx, k, edge);
    var s1 = horizontal_sums(tx, source_row(y0 - 1, h, vy), hx, k, edge);
    var s2 = horizontal_sums(tx, source_row(y0, h, vy), hx, k, edge);
    var s3 = horizontal_sums(tx, source_row(y0 + 1, h, vy), hx, k, edge);
    for (var i = 0u; i < TILE; i = i + 1u) {
        let y = y0 + i32(i);
        if (y >= h) {
            break;
        }
        let s4 = horizontal_sums(tx, source_row(y + 2, h, vy), hx, k, edge);
        let row = u32(y) * params.stride;
        var out: array<u32, TILE_WORDS>;
        for (var q = 0u; q < TILE_WORDS; q = q + 1u) {
            if (factored) {
                out[q] = factored_word(s0[q], s1[q], s2[q], s3[q], s4[q], k);
            } else {
                out[q] = exact_word(s0[q], s1[q], s2[q], s3[q], s4[q], k);
            }
            if (edge) {
                // Pixels past the width in the last word stay 0 (inside the row every pixel
                // of the tile is in the frame).
                out[q] = out[q] & inside_bytes(tx * TILE_WORDS + q);
            }
        }
        if (edge) {
            for (var q = 0u; q < TILE_WORDS; q = q + 1u) {
                let wx = tx * TILE_WORDS + q;
                if (wx < params.stride) {
                    dst[row + wx] = out[q];
                }
            }
        } else {
            // Inside the row: every word of the tile is in it.
            store_interior_row(row + tx * TILE_WORDS, out);
        }
        s0 = s1;
        s1 = s2;
        s2 = s3;
        s3 = s4;
    }
}

// An output word from the horizontal sums (packed_sums) of its five source rows, top to
// bottom, and the taps k (outer .. centre).
fn exact_word(s0: vec2<u32>, s1: vec2<u32>, s2: vec2<u32>, s3: vec2<u32>, s4: vec2<u32>, k: vec3<u32>) -> u32 {
    let v = k.x * (spread(s0) + spread(s4)) + k.y * (spread(s1) + spread(s3)) + k.z * spread(s2)
        + vec4<u32>(32768u);
    // At most 255: the taps are nonnegative and sum to 256, so v <= 255 * 2^16 + 2^15.
    let b = (v >> vec4<u32>(16u)) << vec4<u32>(0u, 8u, 16u, 24u);
    return b.x | b.y | b.z | b.w;
}

// `exact_word` for the taps over 16 (`fused_factored`), in 16-bit halves: each half of v.x
// (pixels 0 and 2) and v.y (1 and 3) is V' + 128 <= 65408.
fn factored_word(s0: vec2<u32>, s1: vec2<u32>, s2: vec2<u32>, s3: vec2<u32>, s4: vec2<u32>, k: vec3<u32>) -> u32 {
    let v = k.x * (s0 + s4) + k.y * (s1 + s3) + k.z * s2 + vec2<u32>(0x00800080u);
    let b = (v >> vec2<u32>(8u)) & vec2<u32>(0x00ff00ffu);
    return b.x | (b.y << 8u);
}

// Source row of output-row offset y: reflected (REFLECT_101) at the frame's top and bottom.
fn source_row(y: i32, h: i32, vy: vec4<i32>) -> u32 {
    var r = clamp(y, 0, h - 1);
    r = select(r, vy.x, y == -2);
    r = select(r, vy.y, y == -1);
    r = select(r, vy.z, y == h);
    r = select(r, vy.w, y == h + 1);
    return u32(r);
}
