// gray: RGBA8 (one pixel per word) to 8-bit luma (four pixels per word), bit-exact with
// OpenCV's cvtColor(COLOR_BGR2GRAY): Y = (R*9798 + G*19235 + B*3735 + 2^14) >> 15.
// Shape: one invocation writes several output words (ALIGNED_VECS vec4s or WORDS words), and
// reads each word's four pixels as one vec4 load. On lavapipe (Mesa 25) all of it matters:
// starting an invocation costs about what its loads do (against 16 words an invocation, one
// word with scalar loads was 4x slower, four words 1.3x; 64 words took 0.94x the time of 16),
// and each store is a loop over the SIMD lanes, so `aligned` stores four words as one vec4
// (callgrind, the bench's gray row: 174 -> 165 million instructions). A 1280x720 frame is then
// 57 workgroups, fewer than a large GPU has cores, but there a kernel this small is a few
// microseconds either way, its launch as much as its work.
// Both buffers are padded to whole vec4s (`GpuImage`).
// `aligned` (width % 4 == 0, so output word i is source vec4 i): the frame as one flat run, no
// row arithmetic; its output vector v is words 4v ..= 4v + 3. `main` (any width): rows whose
// first pixel is not on a vec4 boundary take their four pixels from two vec4s. The driver
// picks by the width, a test every lane agrees on (a test on the pixel index would be
// divergent, and lavapipe runs both sides of it). `aligned` converts each output vector with
// `convert_vector`, which the file appended to this one defines: gray_words.wgsl (a vec4<u32>
// load a word, a vec4<u32> store) or, on devices with 64-bit integers, gray_int64.wgsl (a
// vec2<u64> load a word, a vec2<u64> store).

struct Params {
    width: u32,
    height: u32,
    out_stride: u32, // words per output row
    _pad: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> src: array<vec4<u32>>;
@group(0) @binding(2) var<storage, read_write> dst: array<u32>;

// Output vec4s (`aligned`) and words (`main`) per invocation: the driver's dispatch divides by
// them.
const ALIGNED_VECS: u32 = 16u;
const WORDS: u32 = 4u;

fn luma(rgba: vec4<u32>) -> vec4<u32> {
    let r = rgba & vec4<u32>(0xffu);
    let g = (rgba >> vec4<u32>(8u)) & vec4<u32>(0xffu);
    let b = (rgba >> vec4<u32>(16u)) & vec4<u32>(0xffu);
    return (r * 9798u + g * 19235u + b * 3735u + vec4<u32>(16384u)) >> vec4<u32>(15u);
}

// Four pixels' luma in one word, the first in the low byte.
fn pack_luma(rgba: vec4<u32>) -> u32 {
    let b = luma(rgba) << vec4<u32>(0u, 8u, 16u, 24u);
    return b.x | b.y | b.z | b.w;
}

// Pixels i ..= i + 3 of the frame (flat index i).
fn four_pixels(i: u32) -> vec4<u32> {
    let q = i >> 2u;
    let shift = i & 3u;
    let p = src[q];
    if (shift == 0u) {
        return p;
    }
    let n = src[min(q + 1u, arrayLength(&src) - 1u)];
    let s1 = vec4<u32>(p.yzw, n.x);
    let s2 = vec4<u32>(p.zw, n.xy);
    let s3 = vec4<u32>(p.w, n.xyz);
    return select(select(s1, s2, shift == 2u), s3, shift == 3u);
}

// The flat kernel's (`aligned`) layout: a workgroup converts a block of 64 * ALIGNED_VECS
// output vec4s (four words, 16 pixels each), its invocations side by side at every step
// (adjacent lanes, adjacent vectors: coalesced on a GPU). Big frames spread the blocks over a
// 2D grid of workgroups (65535 a dimension at most).
// Output vector v is words 4v ..= 4v + 3, from source vectors of the same numbers.
fn flat_first_vector(lid: vec3<u32>, wid: vec3<u32>, groups: vec3<u32>) -> u32 {
    let block = wid.y * groups.x + wid.x;
    return block * 64u * ALIGNED_VECS + lid.x;
}

// Output vectors in the frame (the last one may hold padding words).
fn flat_vectors() -> u32 {
    return (params.out_stride * params.height + 3u) >> 2u;
}

// The numbers of output vector v's four words.
fn flat_words(v: u32) -> vec4<u32> {
    return vec4<u32>(4u * v) + vec4<u32>(0u, 1u, 2u, 3u);
}

// Where vector v's words load from: each word's own source vector, clamped to the frame's last.
fn flat_loads(v: u32) -> vec4<u32> {
    return min(flat_words(v), vec4<u32>(params.out_stride * params.height - 1u));
}

// Vector v's words as stored: those past the frame's last (the buffer's padding to a whole
// vector) are 0.
fn flat_padded(v: u32, words: vec4<u32>) -> vec4<u32> {
    let last = params.out_stride * params.height - 1u;
    return select(vec4<u32>(0u), words, flat_words(v) <= vec4<u32>(last));
}

@compute @workgroup_size(64, 1, 1)
fn aligned(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let first = flat_first_vector(lid, wid, groups);
    let vectors = flat_vectors();
    for (var k = 0u; k < ALIGNED_VECS; k = k + 1u) {
        let v = first + k * 64u;
        if (v < vectors) {
            convert_vector(v);
        }
    }
}

@compute @workgroup_size(16, 16, 1)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let y = id.y;
    let first_word = id.x * WORDS;
    if (first_word >= params.out_stride || y >= params.height) {
        return;
    }
    let row = y * params.width;
    for (var k = 0u; k < WORDS; k = k + 1u) {
        let word_x = first_word + k;
        if (word_x < params.out_stride) {
            let x = word_x * 4u;
            // Pixels past the row's end (the next row's, or padding) stay 0.
            let inside = vec4<u32>(x) + vec4<u32>(0u, 1u, 2u, 3u) < vec4<u32>(params.width);
            let b = select(vec4<u32>(0u), luma(four_pixels(row + x)), inside)
                << vec4<u32>(0u, 8u, 16u, 24u);
            dst[y * params.out_stride + word_x] = b.x | b.y | b.z | b.w;
        }
    }
}
