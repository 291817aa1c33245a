// edge_list: packed gray edge map (non-zero = edge) to a list of pixels `x | y << 16` with an
// atomic counter. One invocation a word: it counts its edges first and reserves them with a
// single atomicAdd. Optional region of interest: a packed gray mask (non-zero = inside) and/or
// up to 64 half-open rectangles [x0, x1) x [y0, y1); a pixel must pass both that are present.

struct Params {
    width: u32,
    height: u32,
    stride: u32,
    capacity: u32,
    n_rects: u32,
    has_mask: u32,
    _pad0: u32,
    _pad1: u32,
    rects: array<vec4<u32>, 64>,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> edges: array<u32>;
@group(0) @binding(2) var<storage, read> mask: array<u32>;
@group(0) @binding(3) var<storage, read_write> count: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> points: array<u32>;

fn in_rects(x: u32, y: u32) -> bool {
    if (params.n_rects == 0u) {
        return true;
    }
    for (var i = 0u; i < params.n_rects; i = i + 1u) {
        let r = params.rects[i];
        if (x >= r.x && x < r.z && y >= r.y && y < r.w) {
            return true;
        }
    }
    return false;
}

@compute @workgroup_size(64, 4, 1)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= params.stride || id.y >= params.height) {
        return;
    }
    let i = id.y * params.stride + id.x;
    let e = edges[i];
    if (e == 0u) {
        return;
    }
    var m = 0xffffffffu;
    if (params.has_mask != 0u) {
        m = mask[i];
    }
    var found = array<u32, 4>(0u, 0u, 0u, 0u);
    var n = 0u;
    for (var k = 0u; k < 4u; k = k + 1u) {
        let x = id.x * 4u + k;
        let shift = 8u * k;
        if (x < params.width && ((e >> shift) & 0xffu) != 0u && ((m >> shift) & 0xffu) != 0u
            && in_rects(x, id.y)) {
            found[n] = x | (id.y << 16u);
            n = n + 1u;
        }
    }
    if (n == 0u) {
        return;
    }
    let base = atomicAdd(&count[0], n);
    for (var k = 0u; k < n; k = k + 1u) {
        if (base + k < params.capacity) {
            points[base + k] = found[k];
        }
    }
}
