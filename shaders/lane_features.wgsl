// lane_features: RGBA bird's-eye frame (one pixel per word) to a gray mask of lane-marking
// features (four pixels per word, 255 = feature). All integer, so the CPU twin agrees bit for bit.
//
// Per pixel two paint channels: white W = min(r, g, b) and yellow Y = max(min(r, g) - b, 0).
// A pixel is a feature in a channel C when C >= min and C exceeds the mean of a window of `win`
// pixels on each side by `margin`, the windows starting `gap` pixels away (paint is a stripe at
// most `gap` wide; concrete, asphalt and shadows are wide). Compared as sums: C*win >= S + margin*win.
// A pixel needs both windows inside the row. With `thin`, only the centre of each horizontal run
// of features is kept (the middle pixel, both middle pixels of an even run), and runs longer than
// gap on either side are dropped.

struct Params {
    width: u32,
    height: u32,
    out_stride: u32, // words per output row
    gap: u32,
    win: u32,
    white_min: u32,
    white_margin: u32,
    yellow_min: u32,
    yellow_margin: u32,
    thin: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> src: array<u32>;
@group(0) @binding(2) var<storage, read_write> dst: array<u32>;

// (W, Y) of pixel x of row y; zero outside the row (the sums stay exact once inside).
fn paint(x: i32, y: u32) -> vec2<u32> {
    if (x < 0 || x >= i32(params.width)) {
        return vec2<u32>(0u, 0u);
    }
    let p = src[y * params.width + u32(x)];
    let r = p & 0xffu;
    let g = (p >> 8u) & 0xffu;
    let b = (p >> 16u) & 0xffu;
    let rg = min(r, g);
    var yellow = 0u;
    if (rg > b) {
        yellow = rg - b;
    }
    return vec2<u32>(min(rg, b), yellow);
}

fn passes(c: u32, left: u32, right: u32, minimum: u32, margin: u32) -> bool {
    let scaled = c * params.win;
    let need = margin * params.win;
    return c >= minimum && scaled >= left + need && scaled >= right + need;
}

// Feature bits of pixels [x_first, x_first + 160) by sliding window sums, at most `count`.
var<private> bits: array<u32, 5>;

fn evaluate(x_first: i32, count: i32, y: u32) {
    let gap = i32(params.gap);
    let win = i32(params.win);
    // Left window of x: [x - gap - win + 1, x - gap]; right window: [x + gap, x + gap + win - 1].
    var left = vec2<u32>(0u, 0u);
    var right = vec2<u32>(0u, 0u);
    for (var i = 0; i < win; i = i + 1) {
        left = left + paint(x_first - gap - win + 1 + i, y);
        right = right + paint(x_first + gap + i, y);
    }
    let lo = gap + win - 1;
    let hi = i32(params.width) - gap - win;
    for (var k = 0; k < 5; k = k + 1) {
        bits[k] = 0u;
    }
    for (var k = 0; k < count; k = k + 1) {
        let x = x_first + k;
        if (k > 0) {
            left = left + paint(x - gap, y) - paint(x - gap - win, y);
            right = right + paint(x + gap + win - 1, y) - paint(x + gap - 1, y);
        }
        if (x >= lo && x <= hi) {
            let c = paint(x, y);
            if (passes(c.x, left.x, right.x, params.white_min, params.white_margin)
                || passes(c.y, left.y, right.y, params.yellow_min, params.yellow_margin)) {
                bits[k >> 5u] = bits[k >> 5u] | (1u << (u32(k) & 31u));
            }
        }
    }
}

fn bit(k: i32) -> bool {
    return ((bits[k >> 5u] >> (u32(k) & 31u)) & 1u) != 0u;
}

@compute @workgroup_size(64, 4, 1)
fn main(@builtin(global_invocation_id) id: vec3<u32>) {
    let word_x = id.x;
    let y = id.y;
    if (word_x >= params.out_stride || y >= params.height) {
        return;
    }
    let x0 = i32(word_x * 4u);
    let gap = i32(params.gap);
    var packed = 0u;
    if (params.thin == 0u) {
        evaluate(x0, 4, y);
        for (var k = 0; k < 4; k = k + 1) {
            if (bit(k)) {
                packed = packed | (255u << (8u * u32(k)));
            }
        }
    } else {
        // Pixels x0 - gap - 1 .. x0 + 3 + gap + 1: the runs a kept pixel may belong to.
        let first = x0 - gap - 1;
        evaluate(first, 4 + 2 * (gap + 1), y);
        for (var k = 0; k < 4; k = k + 1) {
            let c = k + gap + 1; // index of pixel x0 + k
            if (bit(c)) {
                var l = 0;
                while (l <= gap && bit(c - 1 - l)) {
                    l = l + 1;
                }
                var r = 0;
                while (r <= gap && bit(c + 1 + r)) {
                    r = r + 1;
                }
                if (l <= gap && r <= gap && abs(r - l) <= 1) {
                    packed = packed | (255u << (8u * u32(k)));
                }
            }
        }
    }
    // Padding bytes past the row's end stay zero: no pixel there passes (x <= width - gap - win).
    dst[y * params.out_stride + word_x] = packed;
}
