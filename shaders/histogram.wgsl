// histogram: per-column count of pixels above a threshold over rows [y0, y1) of a packed gray
// image. One invocation a word column (four pixel columns) walks its rows, so no atomics and an
// exact count, and each source word is loaded once (an invocation a pixel column loaded each
// word four times; on lavapipe the loads are the cost). Groups of 16 spread the 320 word columns
// of a 1280-wide frame over 20 workgroups, enough for every core.

struct Params {
    width: u32,
    stride: u32,
    y0: u32,
    y1: u32,
    threshold: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> src: array<u32>;
@group(0) @binding(2) var<storage, read_write> counts: array<u32>;

@compute @workgroup_size(16, 1, 1)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let word_x = id.x;
    if (word_x >= params.stride) {
        return;
    }
    var n = vec4<u32>(0u);
    let t = vec4<u32>(params.threshold);
    for (var y = params.y0; y < params.y1; y = y + 1u) {
        let w = src[y * params.stride + word_x];
        let v = (vec4<u32>(w) >> vec4<u32>(0u, 8u, 16u, 24u)) & vec4<u32>(0xffu);
        n = n + select(vec4<u32>(0u), vec4<u32>(1u), v > t);
    }
    for (var k = 0u; k < 4u; k = k + 1u) {
        let x = 4u * word_x + k;
        if (x < params.width) {
            counts[x] = n[k];
        }
    }
}
