// paint: the lane-marking paint channels of RGBA pixels, appended to lane_features.wgsl (which
// classifies them) and to warp.wgsl (whose `warp_paint` writes them for the frame pipeline's
// lane features instead of the RGBA bird's-eye view: three stores a run of four pixels instead
// of five, and two loads a paint word in the lane features instead of four).
// White W = min(r, g, b), yellow Y = max(min(r, g) - b, 0); the CPU twin is
// src/stages/lane_features/cpu.rs.

// (W, Y) of four RGBA pixels, pixel m in byte m of each word.
fn paint_of(p: vec4<u32>) -> vec2<u32> {
    let r = p & vec4<u32>(0xffu);
    let g = (p >> vec4<u32>(8u)) & vec4<u32>(0xffu);
    let b = (p >> vec4<u32>(16u)) & vec4<u32>(0xffu);
    let rg = min(r, g);
    let white = min(rg, b);
    let yellow = select(vec4<u32>(0u), rg - b, rg > b);
    let bytes = vec4<u32>(0u, 8u, 16u, 24u);
    let w = white << bytes;
    let y = yellow << bytes;
    return vec2<u32>(w.x | w.y | w.z | w.w, y.x | y.y | y.z | y.w);
}
