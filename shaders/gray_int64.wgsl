// gray_int64: the flat kernel (`aligned` of gray.wgsl, widths that are whole vec4s) with 64-bit
// loads and stores, for devices with 64-bit integers (wgpu's SHADER_INT64); appended to
// gray.wgsl, whose parameters and helpers it shares. The same output, word for word.
// Why: lavapipe (Mesa 25) reads and writes a storage buffer lane by lane, one scalar access
// with a bounds test and a branch per component whatever the component's size, so four pixels
// as two u64 components instead of four u32 halve the loads of a kernel that does little else,
// and four output words as two u64 halve its stores (callgrind, the kernel's own code on a
// 1280x720 frame: 13.1 -> 9.8 million instructions with the loads, 9.2 with the stores too).
// A real GPU coalesces either: a vec2<u64> is the same 16 bytes a lane as a vec4<u32>.

// The source (binding 1 of gray.wgsl) and the output (binding 3) as pairs of 64-bit words.
@group(0) @binding(4) var<storage, read> src_pairs: array<vec2<u64>>;
@group(0) @binding(5) var<storage, read_write> dst_pairs: array<vec2<u64>>;

// Four RGBA pixels from two 64-bit words, the first in the low half of the first.
fn pixels(pair: vec2<u64>) -> vec4<u32> {
    return vec4<u32>(u32(pair.x), u32(pair.x >> 32u), u32(pair.y), u32(pair.y >> 32u));
}

@compute @workgroup_size(64, 1, 1)
fn aligned_pairs(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let first = flat_first_vector(lid, wid, groups);
    let vectors = flat_vectors();
    for (var k = 0u; k < ALIGNED_VECS; k = k + 1u) {
        let v = first + k * 64u;
        if (v < vectors) {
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
    }
}
