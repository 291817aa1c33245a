// blur_words: how the fused kernel's tiles inside the row (blur.wgsl, `fused_tile` without
// `edge`) read and write a row, one word a load and a store; appended to blur.wgsl. Devices with
// 64-bit integers take blur_int64.wgsl instead.

// Words w0 - 1 ..= w0 + TILE_WORDS of the row starting at word `row`.
fn interior_row(row: u32, w0: u32) -> array<u32, ROW_WORDS> {
    var words: array<u32, ROW_WORDS>;
    for (var i = 0u; i < ROW_WORDS; i = i + 1u) {
        words[i] = src[row + w0 + i - 1u];
    }
    return words;
}

// Stores a tile row's words from word `at` of the output.
fn store_interior_row(at: u32, out: array<u32, TILE_WORDS>) {
    for (var q = 0u; q < TILE_WORDS; q = q + 1u) {
        dst[at + q] = out[q];
    }
}
