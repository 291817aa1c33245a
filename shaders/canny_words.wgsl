// canny_words: how `write_edges` (canny.wgsl: the finalize kernels) stores a plane word's
// eight gray words, one word a store; appended to canny.wgsl. Devices with 64-bit integers take
// canny_int64.wgsl instead.

// Stores words w0 ..= w0 + 7 of the row starting at word `row`, those inside the row.
fn store_edge_words(row: u32, w0: u32, words: array<u32, 8>) {
    for (var k = 0u; k < 8u; k = k + 1u) {
        if (w0 + k < params.stride) {
            dst[row + w0 + k] = words[k];
        }
    }
}
