// gray_words: how the flat kernel (gray.wgsl, `aligned`) moves an output vector's words, a
// vec4<u32> load a word and one vec4<u32> store; appended to gray.wgsl. Devices with 64-bit
// integers take gray_int64.wgsl instead.

@group(0) @binding(3) var<storage, read_write> dst_vectors: array<vec4<u32>>;

// Output vector v (words 4v ..= 4v + 3) from source vectors of the same numbers.
fn convert_vector(v: u32) {
    let q = flat_loads(v);
    dst_vectors[v] = flat_padded(v, vec4<u32>(
        pack_luma(src[q.x]),
        pack_luma(src[q.y]),
        pack_luma(src[q.z]),
        pack_luma(src[q.w]),
    ));
}
