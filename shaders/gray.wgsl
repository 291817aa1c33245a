// gray: RGBA8 (one pixel per word) to 8-bit luma (four pixels per word), bit-exact with
// OpenCV's cvtColor(COLOR_BGR2GRAY): Y = (R*9798 + G*19235 + B*3735 + 2^14) >> 15.

struct Params {
    width: u32,
    height: u32,
    out_stride: u32, // words per output row
    _pad: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> src: array<u32>;
@group(0) @binding(2) var<storage, read_write> dst: array<u32>;

fn luma(rgba: u32) -> u32 {
    let r = rgba & 0xffu;
    let g = (rgba >> 8u) & 0xffu;
    let b = (rgba >> 16u) & 0xffu;
    return (r * 9798u + g * 19235u + b * 3735u + 16384u) >> 15u;
}

@compute @workgroup_size(64, 4, 1)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let word_x = id.x;
    let y = id.y;
    if (word_x >= params.out_stride || y >= params.height) {
        return;
    }
    var packed = 0u;
    for (var k = 0u; k < 4u; k = k + 1u) {
        let x = word_x * 4u + k;
        if (x < params.width) {
            packed = packed | (luma(src[y * params.width + x]) << (8u * k));
        }
    }
    dst[y * params.out_stride + word_x] = packed;
}
