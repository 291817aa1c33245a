// blur_int64: how the fused kernel's tiles inside the row (blur.wgsl, `fused_tile` without
// `edge`) read and write a row on devices with 64-bit integers (wgpu's SHADER_INT64): two words
// a load and a store; appended to blur.wgsl in place of blur_words.wgsl. The same words.
// Why: lavapipe (Mesa 25) loads and stores a storage buffer lane by lane, one scalar access with
// a bounds test and a branch per component whatever the component's size: a tile row's six
// word loads and four word stores become four and two (callgrind, the kernel's own code on a
// 1280x720 frame: 13.7 -> 11.8 million instructions; 14.3 before the stores went through
// `store_interior_row`).
// Where the row's stride is odd, its rows do not start on a pair, and the words go one by one
// (a test on the uniform, which every lane takes alike).

// The source (binding 1 of blur.wgsl) and the output (binding 3) as 64-bit pairs of words,
// word 2i in the low half of pair i.
@group(0) @binding(4) var<storage, read> src_pairs: array<u64>;
@group(0) @binding(5) var<storage, read_write> dst_pairs: array<u64>;

// Words w0 - 1 ..= w0 + TILE_WORDS (TILE_WORDS = 4) of the row starting at word `row`: with an
// even stride, from pairs w0 - 2 ..= w0 + 5 (w0 = TILE_WORDS tx is even). The last pair lies
// in the image: word w0 + 4 does (the tile is inside the row), and the image's word count is
// even.
fn interior_row(row: u32, w0: u32) -> array<u32, ROW_WORDS> {
    var words: array<u32, ROW_WORDS>;
    if (params.stride % 2u == 1u) {
        for (var i = 0u; i < ROW_WORDS; i = i + 1u) {
            words[i] = src[row + w0 + i - 1u];
        }
        return words;
    }
    let p = (row + w0) / 2u - 1u;
    let a = src_pairs[p];
    let b = src_pairs[p + 1u];
    let c = src_pairs[p + 2u];
    let d = src_pairs[p + 3u];
    words = array<u32, ROW_WORDS>(u32(a >> 32u), u32(b), u32(b >> 32u), u32(c), u32(c >> 32u), u32(d));
    return words;
}

// Stores a tile row's four words from word `at` of the output (even with an even stride).
fn store_interior_row(at: u32, out: array<u32, TILE_WORDS>) {
    if (params.stride % 2u == 1u) {
        for (var q = 0u; q < TILE_WORDS; q = q + 1u) {
            dst[at + q] = out[q];
        }
        return;
    }
    let p = at / 2u;
    dst_pairs[p] = u64(out[0]) | (u64(out[1]) << 32u);
    dst_pairs[p + 1u] = u64(out[2]) | (u64(out[3]) << 32u);
}
