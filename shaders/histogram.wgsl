// histogram: per-column count of pixels above a threshold over rows [y0, y1) of a packed gray
// image. One invocation a column walks its rows, so no atomics and an exact count.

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

@compute @workgroup_size(64, 1, 1)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let x = id.x;
    if (x >= params.width) {
        return;
    }
    let word_x = x / 4u;
    let shift = 8u * (x % 4u);
    var n = 0u;
    for (var y = params.y0; y < params.y1; y = y + 1u) {
        let v = (src[y * params.stride + word_x] >> shift) & 0xffu;
        if (v > params.threshold) {
            n = n + 1u;
        }
    }
    counts[x] = n;
}
