// hough: standard Hough voting and peaks, like cv2.HoughLines, on the edge list.
//   clear     zero the bordered accumulator (numangle + 2 rows of numrho + 2 counters), 16
//             cells an invocation with vec4 stores (on lavapipe the invocations, not the
//             stores, cost the time)
//   prepare   one invocation: the vote dispatch size from the edge count (indirect)
//   vote      one invocation a point: for every angle, r = round(x*cos_n + y*sin_n) + offset,
//             the two products read from a table the CPU built (f32, rounded each), so only
//             one f32 addition (correctly rounded) and round-half-even happen here: the bins
//             are the CPU's and OpenCV's exactly, with no fused multiply-add to change them
//   vote_trig the same votes with the products computed here from the angle's cos and sin in
//             a uniform buffer (for up to TRIG_ANGLES angles): each product is one correctly
//             rounded f32 multiplication, as on the CPU, kept from fusing with the addition
//             (min with +inf); on lavapipe the uniform reads are scalar loads, while the
//             table's were a scalar loop over the SIMD lanes each
//   vote_rows the votes of vote_trig with an invocation an angle, writing its own row with
//             plain loads and stores (no atomics): the driver's choice on a software adapter
//             (all three vote kernels list the cells their votes take past the threshold)
//   prepare_peaks  one invocation: the dispatch sizes of the two peak kernels (indirect): the
//             listed cells, or the whole accumulator when the list overflowed
//   peaks_hot one invocation a listed cell: the peak test below (on lavapipe every load is a
//             scalar loop over the SIMD lanes, and a scan loads every cell: 0.1% of them pass
//             the threshold on a road frame)
//   peaks     one invocation 8 cells along rho: votes > threshold, > left, >= right, > up,
//             >= down
//   rank      one invocation a candidate: its place in (votes desc, index asc) order; the
//             first k are written to the result, which is all the host reads back

struct Params {
    width: u32,
    height: u32,
    numangle: u32,
    numrho: u32,
    stride: u32,
    offset: i32,
    threshold: u32,
    capacity: u32, // candidate slots
    k: u32,        // results kept
    inf_bits: u32, // +inf as f32 bits (a value the compiler cannot fold)
    magic_bits: u32, // 1.5 * 2^23 as f32 bits (round_half_even)
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> table: array<f32>;
@group(0) @binding(2) var<storage, read> points: array<u32>;
@group(0) @binding(3) var<storage, read> count: array<u32>;
@group(0) @binding(4) var<storage, read_write> accum: array<atomic<u32>>;
@group(0) @binding(5) var<storage, read_write> indirect: array<u32>;
@group(0) @binding(6) var<storage, read_write> cand: array<u32>;
// [0]: candidates found; then k pairs (votes, accumulator index), strongest first.
@group(0) @binding(7) var<storage, read_write> result: array<atomic<u32>>;

// (cos, sin) of angle n: trig[n / 2].xy for even n, .zw for odd n.
@group(0) @binding(8) var<uniform> trig: array<vec4<f32>, 1024>;
// [0]: cells the votes took past the threshold; then their accumulator indices (the first
// HOT_CAPACITY of them).
@group(0) @binding(9) var<storage, read_write> hot: array<atomic<u32>>;
// The accumulator (its buffer rounded up to 16 bytes) as plain vec4 words, for the clear.
@group(0) @binding(10) var<storage, read_write> cells4: array<vec4<u32>>;

// The accumulator again as plain words, for `vote_rows` (an invocation a row: no atomics).
@group(0) @binding(11) var<storage, read_write> cells: array<u32>;
// The edge list's first HEAD_POINTS points once more, bound as a uniform buffer (`vote_rows_head`,
// where the list's buffer holds that many): on lavapipe a loop's load of one point for every
// lane is lane by lane from a storage buffer, with a mask test and a bounds check each, and a
// gather without them from a uniform one (a scratch vote of 4096 points: 3.57 -> 2.81 ms).
@group(0) @binding(12) var<uniform> head_points: array<vec4<u32>, 4096>;
const HEAD_POINTS: u32 = 16384u;

const TRIG_ANGLES: u32 = 2048u;
const ROW_GROUP: u32 = 8u;
const VOTE_GROUP: u32 = 64u;
const MAX_GROUPS: u32 = 65535u;
const HOT_CAPACITY: u32 = 65536u;

@compute @workgroup_size(64, 1, 1)
fn clear(
    @builtin(global_invocation_id) id: vec3<u32>,
    @builtin(num_workgroups) ng: vec3<u32>,
) {
    let i = (id.y * ng.x * 64u + id.x) * 4u;
    if (i == 0u) {
        atomicStore(&result[0], 0u);
        atomicStore(&hot[0], 0u);
    }
    let n = arrayLength(&cells4);
    if (i >= n) {
        return;
    }
    // Past the end, the last word again (zeroed twice) rather than a branch per store.
    cells4[i] = vec4<u32>(0u);
    cells4[min(i + 1u, n - 1u)] = vec4<u32>(0u);
    cells4[min(i + 2u, n - 1u)] = vec4<u32>(0u);
    cells4[min(i + 3u, n - 1u)] = vec4<u32>(0u);
}

@compute @workgroup_size(1, 1, 1)
fn prepare() {
    let groups = (count[0] + VOTE_GROUP - 1u) / VOTE_GROUP;
    let gx = min(groups, MAX_GROUPS);
    indirect[0] = max(gx, 1u);
    indirect[1] = max((groups + MAX_GROUPS - 1u) / MAX_GROUPS, 1u);
    indirect[2] = 1u;
}

// One vote; the one that takes the cell past the threshold lists the cell (each cell once).
fn vote_at(i: u32) {
    if (atomicAdd(&accum[i], 1u) == params.threshold) {
        let slot = atomicAdd(&hot[0], 1u);
        if (slot < HOT_CAPACITY) {
            atomicStore(&hot[slot + 1u], i);
        }
    }
}

@compute @workgroup_size(64, 1, 1)
fn vote(
    @builtin(global_invocation_id) id: vec3<u32>,
    @builtin(num_workgroups) ng: vec3<u32>,
) {
    let i = id.y * ng.x * VOTE_GROUP + id.x;
    if (i >= count[0]) {
        return;
    }
    let p = points[i];
    let x = p & 0xffffu;
    let y = p >> 16u;
    let sin_base = params.numangle * params.width;
    let numrho = i32(params.numrho);
    for (var n = 0u; n < params.numangle; n = n + 1u) {
        let v = table[n * params.width + x] + table[sin_base + n * params.height + y];
        let r = round_half_even(v) + params.offset;
        if (r >= 0 && r < numrho) {
            vote_at((n + 1u) * params.stride + u32(r) + 1u);
        }
    }
}

@compute @workgroup_size(64, 1, 1)
fn vote_trig(
    @builtin(global_invocation_id) id: vec3<u32>,
    @builtin(num_workgroups) ng: vec3<u32>,
) {
    let i = id.y * ng.x * VOTE_GROUP + id.x;
    if (i >= count[0]) {
        return;
    }
    let p = points[i];
    let x = f32(p & 0xffffu);
    let y = f32(p >> 16u);
    let inf = bitcast<f32>(params.inf_bits);
    let numrho = i32(params.numrho);
    for (var n = 0u; n < params.numangle; n = n + 1u) {
        let q = trig[n >> 1u];
        let cs = select(q.xy, q.zw, (n & 1u) != 0u);
        let v = min(x * cs.x, inf) + min(y * cs.y, inf);
        let r = round_half_even(v) + params.offset;
        if (r >= 0 && r < numrho) {
            vote_at((n + 1u) * params.stride + u32(r) + 1u);
        }
    }
}

// The votes of `vote_trig` with an invocation an angle: invocation n walks the whole edge list
// and alone writes accumulator row n, so its votes are plain loads and stores, no atomics. The
// driver picks it on a software adapter (lavapipe): there an atomic on a per-lane address is a
// locked instruction a lane, while here the 8 angles of a SIMD step share each point's load. A
// GPU, with thousands of lanes, keeps `vote_trig`, an invocation a point. The counts, and the
// cells listed past the threshold (each once), are the same.
@compute @workgroup_size(ROW_GROUP, 1, 1)
fn vote_rows(@builtin(global_invocation_id) id: vec3<u32>) {
    let n = id.x;
    if (n >= params.numangle) {
        return;
    }
    let a = angle_row(n);
    vote_stored(a, 0u, listed());
}

// As vote_rows, the first HEAD_POINTS points from the uniform copy of the list's start.
@compute @workgroup_size(ROW_GROUP, 1, 1)
fn vote_rows_head(@builtin(global_invocation_id) id: vec3<u32>) {
    let n = id.x;
    if (n >= params.numangle) {
        return;
    }
    let a = angle_row(n);
    let total = listed();
    let head = min(total, HEAD_POINTS);
    for (var i = 0u; i < head; i = i + 1u) {
        vote_in_row(head_points[i >> 2u][i & 3u], a);
    }
    vote_stored(a, head, total);
}

// What the angle kernels' invocation of angle n needs for each vote: its (cos, sin), the
// rounding limits and its accumulator row.
struct AngleRow {
    cs: vec2<f32>,
    inf: f32,
    numrho: i32,
    row: u32,
}

fn angle_row(n: u32) -> AngleRow {
    let q = trig[n >> 1u];
    return AngleRow(
        select(q.xy, q.zw, (n & 1u) != 0u),
        bitcast<f32>(params.inf_bits),
        i32(params.numrho),
        (n + 1u) * params.stride + 1u,
    );
}

// The points the list holds (every one counted, at most its buffer's).
fn listed() -> u32 {
    return min(count[0], arrayLength(&points));
}

// The votes of points [first, end) of the storage list.
fn vote_stored(a: AngleRow, first: u32, end: u32) {
    for (var i = first; i < end; i = i + 1u) {
        vote_in_row(points[i], a);
    }
}

// One point's vote in its angle's accumulator row, by the invocation that alone writes it.
fn vote_in_row(p: u32, a: AngleRow) {
    let r = row_cell(p, a.cs, a.inf, a.numrho);
    if (r >= 0) {
        let c = a.row + u32(r);
        let votes = cells[c] + 1u;
        cells[c] = votes;
        hot_cell(votes, c);
    }
}

// `round_half_even` of the CPU (stages::hough): adding 1.5 * 2^23 rounds |v| <= 2^22 to an
// integer (half to even) whose bits sit in the low mantissa. The constant comes from the
// uniform, so that the compiler can neither fold nor reassociate the addition: as a literal,
// every vote on lavapipe fell outside the accumulator (NIR may rewrite (a + b) + constant as
// (a + constant) + b, which rounds a alone). Not i32(round(v)): lavapipe converts f32 to i32
// lane by lane (LLVM 15 scalarizes the saturating conversion), about ten instructions a lane;
// the vote executed a sixth more instructions so (callgrind).
fn round_half_even(v: f32) -> i32 {
    return bitcast<i32>(v + bitcast<f32>(params.magic_bits)) - i32(params.magic_bits);
}

// The rho bin of a point in `vote_rows`'s angle, -1 when outside the accumulator.
fn row_cell(p: u32, cs: vec2<f32>, inf: f32, numrho: i32) -> i32 {
    let v = min(f32(p & 0xffffu) * cs.x, inf) + min(f32(p >> 16u) * cs.y, inf);
    let r = round_half_even(v) + params.offset;
    return select(-1, r, r >= 0 && r < numrho);
}

// Lists a cell whose votes just went past the threshold (each cell once: one vote takes it
// there).
fn hot_cell(votes: u32, c: u32) {
    if (votes == params.threshold + 1u) {
        let slot = atomicAdd(&hot[0], 1u);
        if (slot < HOT_CAPACITY) {
            atomicStore(&hot[slot + 1u], c);
        }
    }
}

@compute @workgroup_size(1, 1, 1)
fn prepare_peaks() {
    let n = atomicLoad(&hot[0]);
    let listed = n <= HOT_CAPACITY;
    indirect[3] = select(0u, (n + 63u) / 64u, listed);
    indirect[4] = 1u;
    indirect[5] = 1u;
    indirect[6] = select(((params.numrho + PEAK_RUN - 1u) / PEAK_RUN + 63u) / 64u, 0u, listed);
    indirect[7] = params.numangle;
    indirect[8] = 1u;
}

// The test of `peaks` on one listed cell (past the threshold: listed by its vote).
@compute @workgroup_size(64, 1, 1)
fn peaks_hot(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= atomicLoad(&hot[0])) {
        return;
    }
    let i = atomicLoad(&hot[id.x + 1u]);
    let v = atomicLoad(&accum[i]);
    if (v > atomicLoad(&accum[i - 1u]) && v >= atomicLoad(&accum[i + 1u])
        && v > atomicLoad(&accum[i - params.stride]) && v >= atomicLoad(&accum[i + params.stride])) {
        let slot = atomicAdd(&result[0], 1u);
        if (slot < params.capacity) {
            cand[slot] = i;
        }
    }
}

// Cells a peaks invocation takes along rho: their row's cells are loaded once (10 loads for
// 8 cells), the rows above and below only for the cells that pass the row's tests (on
// lavapipe a load costs a scalar loop over the SIMD lanes, cheap for lanes that skip it).
const PEAK_RUN: u32 = 8u;

@compute @workgroup_size(64, 1, 1)
fn peaks(@builtin(global_invocation_id) id: vec3<u32>) {
    let r0 = id.x * PEAK_RUN;
    if (r0 >= params.numrho || id.y >= params.numangle) {
        return;
    }
    // Cell (n, r) is at (n + 1) stride + r + 1; the bordered accumulator's last row holds the
    // reads past the end of the last angle's row.
    let base = (id.y + 1u) * params.stride + r0 + 1u;
    let last = (params.numangle + 2u) * params.stride - 1u;
    var c: array<u32, 10>;
    for (var k = 0u; k < 10u; k = k + 1u) {
        c[k] = atomicLoad(&accum[min(base + k - 1u, last)]);
    }
    for (var k = 0u; k < PEAK_RUN; k = k + 1u) {
        let v = c[k + 1u];
        let i = base + k;
        if (r0 + k < params.numrho && v > params.threshold && v > c[k] && v >= c[k + 2u]) {
            if (v > atomicLoad(&accum[i - params.stride]) && v >= atomicLoad(&accum[i + params.stride])) {
                let slot = atomicAdd(&result[0], 1u);
                if (slot < params.capacity) {
                    cand[slot] = i;
                }
            }
        }
    }
}

@compute @workgroup_size(64, 1, 1)
fn rank(@builtin(global_invocation_id) id: vec3<u32>) {
    let n = min(atomicLoad(&result[0]), params.capacity);
    if (id.x >= n) {
        return;
    }
    let me = cand[id.x];
    let votes = atomicLoad(&accum[me]);
    var place = 0u;
    for (var j = 0u; j < n; j = j + 1u) {
        let other = cand[j];
        let v = atomicLoad(&accum[other]);
        if (v > votes || (v == votes && other < me)) {
            place = place + 1u;
        }
    }
    if (place < params.k) {
        atomicStore(&result[1u + 2u * place], votes);
        atomicStore(&result[2u + 2u * place], me);
    }
}
