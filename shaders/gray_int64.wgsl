// gray_int64: how the flat kernel (gray.wgsl, `aligned`: widths that are whole vec4s) moves an
// output vector's words on devices with 64-bit integers (wgpu's SHADER_INT64), with 64-bit
// loads and stores; appended to gray.wgsl in place of gray_words.wgsl. The same output, word
// for word.
// Why: lavapipe (Mesa 25) reads and writes a storage buffer lane by lane, one scalar access
// with a bounds test and a branch per component whatever the component's size, so four pixels
// as two u64 components instead of four u32 halve the loads of a kernel that does little else,
// and four output words as two u64 halve its stores (callgrind, the kernel's own code on a
// 1280x720 frame: 13.1 -> 9.8 million instructions with the loads, 9.2 with the stores too).
// A real GPU coalesces either: a vec2<u64> is the same 16 bytes a lane as a vec4<u32>.

// The source (binding 1 of gray.wgsl) and the output (binding 3 of gray_words.wgsl) as pairs
// of 64-bit words.
@group(0) @binding(4) var<storage, read> src_pairs: array<vec2<u64>>;
@group(0) @binding(5) var<storage, read_write> dst_pairs: array<vec2<u64>>;

// Four RGBA pixels from two 64-bit words, the first in the low half of the first.
fn pixels(pair: vec2<u64>) -> vec4<u32> {
    return vec4<u32>(u32(pair.x), u32(pair.x >> 32u), u32(pair.y), u32(pair.y >> 32u));
}

// Output vector v (words 4v ..= 4v + 3) from source pairs of the same numbers.
fn convert_vector(v: u32) {
    let q = flat_loads(v);
    let words = flat_padded(v, vec4<u32>(
        pack_luma(pixels(src_pairs[q.x])),
        pack_luma(pixels(src_pairs[q.y])),
        pack_luma(pixels(src_pairs[q.z])),
        pack_luma(pixels(src_pairs[q.w])),
    ));
    dst_pairs[v] = vec2<u64>(
        u64(words.x) | (u64(words.y) << 32u),
        u64(words.z) | (u64(words.w) << 32u),
    );
}
