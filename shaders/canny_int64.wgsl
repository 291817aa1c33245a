// canny_int64: how `write_edges` (canny.wgsl: the finalize kernels) stores a plane word's
// eight gray words on devices with 64-bit integers (wgpu's SHADER_INT64): two words a store;
// appended to canny.wgsl in place of canny_words.wgsl. The same words.
// Why: lavapipe (Mesa 25) stores to a storage buffer lane by lane, one scalar access with a
// bounds test and a branch per component whatever the component's size, and the eight stores
// were most of the finalize kernel (callgrind, its own code on the 1280x720 frame: 5.0 -> 3.9
// million instructions).
// Where the row's stride is odd, its rows do not start on a pair, and the words go one by one
// (a test on the uniform, which every lane takes alike).

// The edge map (binding 4 of canny.wgsl) as 64-bit pairs of words, word 2i in the low half of
// pair i.
@group(0) @binding(9) var<storage, read_write> dst_pairs: array<u64>;

// Stores words w0 ..= w0 + 7 of the row starting at word `row`, those inside the row. With an
// even stride the row starts on a pair, w0 (8 tx) is even, and a pair is inside the row where
// its first word is.
fn store_edge_words(row: u32, w0: u32, words: array<u32, 8>) {
    if (params.stride % 2u == 1u) {
        for (var k = 0u; k < 8u; k = k + 1u) {
            if (w0 + k < params.stride) {
                dst[row + w0 + k] = words[k];
            }
        }
        return;
    }
    let p = (row + w0) / 2u;
    for (var j = 0u; j < 4u; j = j + 1u) {
        if (w0 + 2u * j < params.stride) {
            dst_pairs[p + j] = u64(words[2u * j]) | (u64(words[2u * j + 1u]) << 32u);
        }
    }
}
