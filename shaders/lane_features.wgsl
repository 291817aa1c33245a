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
//
// Shape: one workgroup per row segment of `segment` pixels, in three steps separated by barriers.
// 1. Each source pixel of the segment and its halo is loaded once and turned into its two paint
//    channels in workgroup memory, one byte a pixel. (Each pixel is read by 2 * win + 5 window
//    tests; from storage memory that was 400 ms a frame on lavapipe.)
//    Each paint word with a pixel at or above a channel's minimum sets its bit in `candidates`.
// 2. Each invocation slides the two windows along 32 consecutive pixels, four at a time, and
//    writes one word of feature bits. Each stream it reads (the pixel, and the pixels entering
//    and leaving each window) takes one word a channel per four pixels. lavapipe pays per load
//    and lane (a vec4 load is four), so packing four pixels a word is what halves the loads.
//    Still, those ten loads per four pixels were most of the kernel, so a SIMD group none of
//    whose stretches holds a candidate skips the step (the vote of shaders/vote.wgsl; most of
//    a road is darker than paint): callgrind, the Udacity bird's-eye view, 99 -> 55 million
//    instructions a frame.
// 3. Each invocation packs output words from the bits (and, with `thin`, the runs around them,
//    counted a word at a time), and appends the word's features to the point list if one is bound
//    (the frame pipeline's: no separate pass over the mask to list them).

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
    segment: u32, // pixels per workgroup: a multiple of 32, at most MAX_SEGMENT
    capacity: u32, // points the list stores; 0: no list
    write_mask: u32, // 0: only the list (dst is a stand-in)
}

@group(0) @binding(0) var<uniform> params: Params;
// One RGBA pixel a word, four to a vector (image buffers are padded to 16 bytes).
@group(0) @binding(1) var<storage, read> src: array<vec4<u32>>;
@group(0) @binding(2) var<storage, read_write> dst: array<u32>;
// The feature pixels as a list (what edge_list makes of the mask, in any order): every feature
// is counted, the first `capacity` are stored, `x | y << 16`.
@group(0) @binding(3) var<storage, read_write> count: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> points: array<u32>;
// The entry point `from_paint`'s source instead of `src`: the warp's paint channels (white, yellow)
// of each word of the bird's-eye view, a row of out_stride of them.
@group(0) @binding(5) var<storage, read> paint: array<vec2<u32>>;

const THREADS: u32 = 64u;
// Feature bits are needed gap + 1 <= 65 pixels beyond the segment (the runs of `thin`); rounded
// up to whole words.
const FEATURE_HALO: i32 = 96;
// Paint is needed gap + win <= 128 pixels beyond the feature bits (the side windows).
const WINDOW_HALO: i32 = 128;
// A segment whose feature bits fill one word per invocation: (1856 + 2 * 96) / 32 = 64.
const MAX_SEGMENT: u32 = 1856u;
const PAINT_WORDS: u32 = 576u; // (MAX_SEGMENT + 2 * (FEATURE_HALO + WINDOW_HALO)) / 4

// The two paint channels, pixel i in byte i % 4 of word i / 4.
var<workgroup> white: array<u32, PAINT_WORDS>;
var<workgroup> yellow: array<u32, PAINT_WORDS>;
var<workgroup> features: array<u32, THREADS>;
// Bit j: paint word j has a pixel at or above a channel's minimum (`white_min`, `yellow_min`),
// without which no pixel is a feature. Zero at the workgroup's start (WGSL's rule).
var<workgroup> candidates: array<atomic<u32>, CANDIDATE_WORDS>;
const CANDIDATE_WORDS: u32 = 18u; // PAINT_WORDS / 32

// paint_of: shaders/paint.wgsl, appended.

// Pixel i of the frame (row-major, one word a pixel).
fn pixel(i: u32) -> u32 {
    return src[i >> 2u][i & 3u];
}

fn passes(c: u32, left: u32, right: u32, minimum: u32, margin: u32) -> bool {
    let scaled = c * params.win;
    let need = margin * params.win;
    return (c >= minimum) & (scaled >= left + need) & (scaled >= right + need);
}

fn byte_sum(v: u32) -> u32 {
    let pairs = (v & 0x00ff00ffu) + ((v >> 8u) & 0x00ff00ffu);
    return (pairs & 0xffffu) + (pairs >> 16u);
}

// Sums of both channels over pixels [i, i + n), n >= 1: whole words, the first and the last one
// masked to the pixels inside.
fn window_sum(i: i32, n: i32) -> vec2<u32> {
    let first = i / 4;
    let last = (i + n - 1) / 4;
    var sum = vec2<u32>(0u);
    for (var j = first; j <= last; j = j + 1) {
        var keep = 0xffffffffu;
        if (j == first) {
            keep = keep << (8u * u32(i % 4));
        }
        if (j == last) {
            // Bytes 0 ..= (i + n - 1) % 4.
            keep = keep & (0xffffffffu >> (8u * (3u - u32((i + n - 1) % 4))));
        }
        sum = sum + vec2<u32>(byte_sum(white[j] & keep), byte_sum(yellow[j] & keep));
    }
    return sum;
}

// Pixels i .. i + 3 of one channel from the words `low` (holding pixel i) and `high` after it;
// `shift` is 8 * (i % 4), the same for every invocation (p0 is a multiple of 4).
fn bytes_at(low: u32, high: u32, shift: u32) -> u32 {
    return select((low >> shift) | (high << (32u - shift)), low, shift == 0u);
}

// One channel's window moved on by one pixel: the pixel in byte `m` enters, the one in `out` leaves.
fn moved(sum: u32, into: u32, out: u32, m: u32) -> u32 {
    return sum + ((into >> (8u * m)) & 0xffu) - ((out >> (8u * m)) & 0xffu);
}

// How many feature bits are set in a row at c - 1, c - 2, ..., at most `cap` (bit 0 of
// `features` is pixel segment_start - FEATURE_HALO). A word at a time: the bits at and below
// the next one to test, turned to the top, and their leading ones counted. The bits tested stay
// inside `features`: c >= FEATURE_HALO and cap <= gap + 1 < FEATURE_HALO.
fn ones_below(c: i32, cap: i32) -> i32 {
    var n = 0;
    var b = c - 1;
    loop {
        if (n >= cap) {
            break;
        }
        let pos = u32(b) & 31u;
        // Bits pos..0 at 31..31 - pos; zeros below them end the count of ones.
        let ones = i32(countLeadingZeros(~(features[u32(b) >> 5u] << (31u - pos))));
        n = n + ones;
        if (ones <= i32(pos)) {
            break;
        }
        b = b - ones;
    }
    return min(n, cap);
}

// How many feature bits are set in a row at c + 1, c + 2, ..., at most `cap`; the bits tested
// stay inside `features` (c + cap < segment + 2 * FEATURE_HALO).
fn ones_above(c: i32, cap: i32) -> i32 {
    var n = 0;
    var b = c + 1;
    loop {
        if (n >= cap) {
            break;
        }
        let pos = u32(b) & 31u;
        // Bits pos..31 at 0..31 - pos; zeros above them end the count of ones.
        let ones = i32(countTrailingZeros(~(features[u32(b) >> 5u] >> pos)));
        n = n + ones;
        if (ones < 32 - i32(pos)) {
            break;
        }
        b = b + ones;
    }
    return min(n, cap);
}

// Pixel 0 of the paint words of the workgroup's segment.
fn paint_base_of(group: vec3<u32>) -> i32 {
    return i32(group.x * params.segment) - FEATURE_HALO - WINDOW_HALO;
}

fn paint_word_count() -> u32 {
    return (params.segment + u32(2 * (FEATURE_HALO + WINDOW_HALO))) / 4u;
}

// Step 1's bookkeeping of paint word j: its two channels into workgroup memory, and its
// candidate bit where a pixel reaches a channel's minimum.
fn keep_paint(j: u32, p: vec2<u32>) {
    white[j] = p.x;
    yellow[j] = p.y;
    let bytes = vec4<u32>(0u, 8u, 16u, 24u);
    let w = (vec4<u32>(p.x) >> bytes) & vec4<u32>(0xffu);
    let yl = (vec4<u32>(p.y) >> bytes) & vec4<u32>(0xffu);
    if (any(w >= vec4<u32>(params.white_min)) || any(yl >= vec4<u32>(params.yellow_min))) {
        atomicOr(&candidates[j >> 5u], 1u << (j & 31u));
    }
}

// From the RGBA bird's-eye view.
@compute @workgroup_size(64, 1, 1)
fn main(
    @builtin(workgroup_id) group: vec3<u32>,
    @builtin(local_invocation_index) t: u32,
) {
    let y = group.y;
    let width = i32(params.width);
    let paint_base = paint_base_of(group);
    let row = y * params.width;

    // 1. Paint of the segment and its halo, four pixels a word; zero outside the row. Where the
    // width is a multiple of 4, each word's pixels are one vector of the frame, all inside the
    // row or all outside (x is a multiple of 4); the branch is the same for every invocation.
    let paint_words = paint_word_count();
    let aligned = params.width % 4u == 0u;
    for (var j = t; j < paint_words; j = j + THREADS) {
        let x = paint_base + i32(4u * j);
        // Pixels outside the row stay zero, and so does their paint.
        var four = vec4<u32>(0u);
        if (aligned) {
            if (x >= 0 && x < width) {
                four = src[(row + u32(x)) >> 2u];
            }
        } else {
            for (var m = 0; m < 4; m = m + 1) {
                if (x + m >= 0 && x + m < width) {
                    four[m] = pixel(row + u32(x + m));
                }
            }
        }
        keep_paint(j, paint_of(four));
    }
    workgroupBarrier();
    features_and_output(group, t);
}

// From the paint channels the warp wrote (warp.wgsl's `warp_paint`): for gray word i of the
// bird's-eye view (out_stride words a row), its white word and its yellow one, zero past the
// row's end. Two loads a paint word instead of the RGBA view's four.
@compute @workgroup_size(64, 1, 1)
fn from_paint(
    @builtin(workgroup_id) group: vec3<u32>,
    @builtin(local_invocation_index) t: u32,
) {
    let y = group.y;
    let width = i32(params.width);
    let paint_base = paint_base_of(group);
    // 1. As in `main`. x is a multiple of 4 (paint_base is of 32), so a paint word is one word
    // of the view's row.
    let paint_words = paint_word_count();
    for (var j = t; j < paint_words; j = j + THREADS) {
        let x = paint_base + i32(4u * j);
        var p = vec2<u32>(0u);
        if (x >= 0 && x < width) {
            p = paint[y * params.out_stride + u32(x) / 4u];
        }
        keep_paint(j, p);
    }
    workgroupBarrier();
    features_and_output(group, t);
}

// Steps 2 and 3, once step 1 has filled `white`, `yellow` and `candidates`.
fn features_and_output(group: vec3<u32>, t: u32) {
    let y = group.y;
    let width = i32(params.width);
    let gap = i32(params.gap);
    let win = i32(params.win);
    let start = i32(group.x * params.segment);
    let paint_base = start - FEATURE_HALO - WINDOW_HALO; // pixel 0 of the paint words

    // 2. Feature bits of pixels [x_first, x_first + 32). A pixel needs both windows in the row:
    // lo <= x <= hi. Left window of x: [x - gap - win + 1, x - gap]; right: [x + gap, x + gap + win - 1].
    let x_first = start - FEATURE_HALO + i32(t) * 32;
    let lo = gap + win - 1;
    let hi = width - gap - win;
    var word = 0u;
    let words = (params.segment + u32(2 * FEATURE_HALO)) / 32u;
    let p0 = x_first - paint_base; // a multiple of 32
    // The candidate bits of the invocation's eight centre words (one byte of one word: p0 / 4
    // is a multiple of 8). Most of a road is no candidate; a SIMD group none of whose
    // invocations has one skips the windows' loads (the vote of shaders/vote.wgsl).
    let centre_words = u32(p0) / 4u;
    let any_candidate = ((atomicLoad(&candidates[centre_words >> 5u]) >> (centre_words & 31u)) & 0xffu) != 0u;
    let tests = t < words && x_first + 31 >= lo && x_first <= hi && any_candidate;
    if (!subgroup_all(!tests) && tests) {
        // Sums of the windows of pixel x_first - 1; each step moves them on by four pixels.
        let left0 = window_sum(p0 - gap - win, win);
        let right0 = window_sum(p0 - 1 + gap, win);
        var left_w = left0.x;
        var left_y = left0.y;
        var right_w = right0.x;
        var right_y = right0.y;
        // The four streams: pixels entering and leaving the left and the right window.
        let streams = vec4<i32>(p0 - gap, p0 - gap - win, p0 + gap + win - 1, p0 + gap - 1);
        let shifts = 8u * vec4<u32>(streams % vec4<i32>(4));
        var word_index = streams / vec4<i32>(4);
        var low_w = vec4<u32>(white[word_index.x], white[word_index.y], white[word_index.z], white[word_index.w]);
        var low_y = vec4<u32>(yellow[word_index.x], yellow[word_index.y], yellow[word_index.z], yellow[word_index.w]);
        for (var k = 0; k < 32; k = k + 4) {
            word_index = word_index + vec4<i32>(1);
            let high_w = vec4<u32>(white[word_index.x], white[word_index.y], white[word_index.z], white[word_index.w]);
            let high_y = vec4<u32>(yellow[word_index.x], yellow[word_index.y], yellow[word_index.z], yellow[word_index.w]);
            let in_left_w = bytes_at(low_w.x, high_w.x, shifts.x);
            let out_left_w = bytes_at(low_w.y, high_w.y, shifts.y);
            let in_right_w = bytes_at(low_w.z, high_w.z, shifts.z);
            let out_right_w = bytes_at(low_w.w, high_w.w, shifts.w);
            let in_left_y = bytes_at(low_y.x, high_y.x, shifts.x);
            let out_left_y = bytes_at(low_y.y, high_y.y, shifts.y);
            let in_right_y = bytes_at(low_y.z, high_y.z, shifts.z);
            let out_right_y = bytes_at(low_y.w, high_y.w, shifts.w);
            low_w = high_w;
            low_y = high_y;
            let centre_w = white[(p0 + k) / 4];
            let centre_y = yellow[(p0 + k) / 4];
            for (var m = 0u; m < 4u; m = m + 1u) {
                left_w = moved(left_w, in_left_w, out_left_w, m);
                right_w = moved(right_w, in_right_w, out_right_w, m);
                left_y = moved(left_y, in_left_y, out_left_y, m);
                right_y = moved(right_y, in_right_y, out_right_y, m);
                let x = x_first + k + i32(m);
                let cw = (centre_w >> (8u * m)) & 0xffu;
                let cy = (centre_y >> (8u * m)) & 0xffu;
                let white_passes = passes(cw, left_w, right_w, params.white_min, params.white_margin);
                let yellow_passes = passes(cy, left_y, right_y, params.yellow_min, params.yellow_margin);
                let feature = (x >= lo) & (x <= hi) & (white_passes | yellow_passes);
                word = word | (select(0u, 1u, feature) << u32(k + i32(m)));
            }
        }
    }
    features[t] = word;
    workgroupBarrier();

    // 3. Output words of the segment. Padding bytes past the row's end stay zero: no pixel there
    // passes (x <= width - gap - win).
    let out_first = u32(start) / 4u;
    let out_end = min(out_first + params.segment / 4u, params.out_stride);
    for (var w = out_first + t; w < out_end; w = w + THREADS) {
        let b0 = i32(w * 4u) - (start - FEATURE_HALO); // feature bit of the word's first pixel
        // The word's four bits share one word of `features` (b0 is a multiple of 4); most are
        // all clear and cost that one load.
        let four = (features[u32(b0) >> 5u] >> (u32(b0) & 31u)) & 0xfu;
        var packed = 0u;
        if (four != 0u) {
            for (var k = 0; k < 4; k = k + 1) {
                let c = b0 + k;
                if (((four >> u32(k)) & 1u) != 0u) {
                    var keep = true;
                    if (params.thin != 0u) {
                        // The run's length on each side of c, up to gap + 1 (longer: dropped).
                        let l = ones_below(c, gap + 1);
                        let r = ones_above(c, gap + 1);
                        keep = l <= gap && r <= gap && abs(r - l) <= 1;
                    }
                    if (keep) {
                        packed = packed | (255u << (8u * u32(k)));
                    }
                }
            }
        }
        if (params.write_mask != 0u) {
            dst[y * params.out_stride + w] = packed;
        }
        // Thin features are a few a row: one atomic a word that has any.
        if (params.capacity != 0u && packed != 0u) {
            let base = atomicAdd(&count[0], countOneBits(packed) / 8u);
            var n = 0u;
            for (var k = 0u; k < 4u; k = k + 1u) {
                if (((packed >> (8u * k)) & 0xffu) != 0u) {
                    if (base + n < params.capacity) {
                        points[base + n] = (4u * w + k) | (y << 16u);
                    }
                    n = n + 1u;
                }
            }
        }
    }
}
