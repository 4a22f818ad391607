// Census + semi-global matching along rectified rows. CPU twin: src/stereo/cpu/{census,sgm}.rs
// (integer arithmetic throughout, so the GPU result equals the twin exactly except for the
// last bits of the sub-pixel parabola's f32 division).

struct SgmUniform {
    width: u32,
    height: u32,
    // disparities 0..nd are searched; ndp = nd rounded up to even (two u16 costs per word)
    nd: u32,
    ndp: u32,
    // rows >= split live in the second cost buffer (a binding holds at most 128 MiB)
    split: u32,
    p1: u32,
    p2: u32,
    lr_tolerance: f32,
    // percent; 0 off (SgmParams::uniqueness)
    uniqueness: u32,
    // 0 off (SgmParams::texture_threshold)
    texture_threshold: u32,
    pad0: u32,
    pad1: u32,
}

const INVALID_CENSUS: u32 = 0xffffffffu;

@group(0) @binding(0) var<uniform> prm: SgmUniform;
// gray value in bits 0..7, bit 8 set where the pixel has no source
@group(0) @binding(1) var<storage, read> gray_left: array<u32>;
@group(0) @binding(2) var<storage, read> gray_right: array<u32>;
@group(0) @binding(3) var<storage, read_write> census_left: array<vec2<u32>>;
@group(0) @binding(4) var<storage, read_write> census_right: array<vec2<u32>>;
@group(0) @binding(5) var<storage, read_write> cost_a: array<u32>;
@group(0) @binding(6) var<storage, read_write> cost_b: array<u32>;
@group(0) @binding(7) var<storage, read_write> disparity_left: array<f32>;
@group(0) @binding(8) var<storage, read_write> disparity_right: array<f32>;

fn infinity() -> f32 {
    return bitcast<f32>(0x7f800000u);
}

// 7×7 census: bit 47 − k is "neighbour k (raster order, centre skipped) darker than the
// centre"; (hi, lo) = bits 32..47 and 0..31. Invalid where a neighbour has no source.
fn census_of(img: u32, x: u32, y: u32) -> vec2<u32> {
    let w = prm.width;
    if (x < 3u || y < 3u || x + 3u >= w || y + 3u >= prm.height) {
        return vec2<u32>(INVALID_CENSUS, INVALID_CENSUS);
    }
    var centre: u32;
    if (img == 0u) { centre = gray_left[y * w + x] & 0xffu; } else { centre = gray_right[y * w + x] & 0xffu; }
    var hi = 0u;
    var lo = 0u;
    var ok = true;
    var k = 0u;
    for (var dy = 0u; dy < 7u; dy++) {
        for (var dx = 0u; dx < 7u; dx++) {
            if (dx == 3u && dy == 3u) {
                continue;
            }
            let i = (y + dy - 3u) * w + (x + dx - 3u);
            var v: u32;
            if (img == 0u) { v = gray_left[i]; } else { v = gray_right[i]; }
            ok = ok && (v & 0x100u) == 0u;
            let bit = select(0u, 1u, (v & 0xffu) < centre);
            if (k < 16u) {
                hi = hi | (bit << (15u - k));
            } else {
                lo = lo | (bit << (47u - k));
            }
            k++;
        }
    }
    if (!ok) {
        return vec2<u32>(INVALID_CENSUS, INVALID_CENSUS);
    }
    return vec2<u32>(hi, lo);
}

@compute @workgroup_size(64, 1, 1)
fn census(@builtin(global_invocation_id) id: vec3<u32>) {
    let n = prm.width * prm.height;
    if (id.x >= n) {
        return;
    }
    let x = id.x % prm.width;
    let y = id.x / prm.width;
    census_left[id.x] = census_of(0u, x, y);
    census_right[id.x] = census_of(1u, x, y);
}

fn is_invalid(c: vec2<u32>) -> bool {
    return c.x == INVALID_CENSUS && c.y == INVALID_CENSUS;
}

fn match_cost(x: u32, y: u32, d: u32) -> u32 {
    let cl = census_left[y * prm.width + x];
    if (is_invalid(cl)) {
        return 24u;
    }
    if (x < d) {
        return 48u;
    }
    let cr = census_right[y * prm.width + x - d];
    if (is_invalid(cr)) {
        return 48u;
    }
    return countOneBits(cl.x ^ cr.x) + countOneBits(cl.y ^ cr.y);
}

// The aggregated cost S(x, y, d): u16 halves of u32 words (d even low, odd high), rows split
// over two buffers (the halves never carry: S < 2^16). A lane owns whole words.
fn cost_word(x: u32, y: u32, d: u32) -> u32 {
    var row = y;
    if (y >= prm.split) {
        row = y - prm.split;
    }
    return ((row * prm.width + x) * prm.ndp + d) / 2u;
}

fn s_get(x: u32, y: u32, d: u32) -> u32 {
    let k = cost_word(x, y, d);
    var word: u32;
    if (y >= prm.split) { word = cost_b[k]; } else { word = cost_a[k]; }
    return (word >> ((d & 1u) * 16u)) & 0xffffu;
}

// S(x, y, d) += lo, S(x, y, d + 1) += hi (d even)
fn s_add_pair(x: u32, y: u32, d: u32, lo: u32, hi: u32) {
    let k = cost_word(x, y, d);
    let add = lo | (hi << 16u);
    if (y >= prm.split) {
        cost_b[k] += add;
    } else {
        cost_a[k] += add;
    }
}

fn p2_between(a: u32, b: u32) -> u32 {
    let ga = i32(a & 0xffu);
    let gb = i32(b & 0xffu);
    if (abs(ga - gb) > 16) {
        return max(prm.p2 / 3u, prm.p1 + 1u);
    }
    return prm.p2;
}

// One workgroup walks one path (a row or a column, one direction); lane j owns disparities
// j·PER_LANE .. j·PER_LANE + PER_LANE − 1. A workgroup of 8 lanes is one SIMD row on
// llvmpipe, where its barriers cost little. Every invocation runs O(path length × PER_LANE)
// loop iterations: llvmpipe ends loops after 65535 iterations per invocation.
const LANES: u32 = 8u;
const PER_LANE: u32 = 8u;
const NO_COST: u32 = 0x3fffffffu;
var<workgroup> path_prev: array<u32, 64>;
var<workgroup> path_min: array<u32, LANES>;

// Path kinds: rows, columns, and the downward diagonals ↘ (from the pixel up-left) and ↙
// (from the pixel up-right); the diagonal lines start on the top row (line < width) or on
// the left (↘) / right (↙) column below it.
const ROWS: u32 = 0u;
const COLUMNS: u32 = 1u;
const DOWN_RIGHT: u32 = 2u;
const DOWN_LEFT: u32 = 3u;

// the first pixel of diagonal line `path` and its length
fn diagonal_start(kind: u32, path: u32) -> vec3<u32> {
    var x0 = path;
    var y0 = 0u;
    if (path >= prm.width) {
        y0 = path - prm.width + 1u;
        x0 = select(0u, prm.width - 1u, kind == DOWN_LEFT);
    }
    var n = min(prm.width - x0, prm.height - y0);
    if (kind == DOWN_LEFT) {
        n = min(x0 + 1u, prm.height - y0);
    }
    return vec3<u32>(x0, y0, n);
}

fn path_length(kind: u32, path: u32) -> u32 {
    if (kind == ROWS) {
        return prm.width;
    }
    if (kind == COLUMNS) {
        return prm.height;
    }
    return diagonal_start(kind, path).z;
}

// pixel k of path `path` (a row, a column or a diagonal line) in direction dir (1: backwards;
// rows and columns only)
fn path_pixel(kind: u32, path: u32, dir: u32, k: u32) -> vec2<u32> {
    if (kind >= DOWN_RIGHT) {
        let s = diagonal_start(kind, path);
        if (kind == DOWN_LEFT) {
            return vec2<u32>(s.x - k, s.y + k);
        }
        return vec2<u32>(s.x + k, s.y + k);
    }
    let n = path_length(kind, path);
    var t = k;
    if (dir == 1u) {
        t = n - 1u - k;
    }
    if (kind == ROWS) {
        return vec2<u32>(t, path);
    }
    return vec2<u32>(path, t);
}

fn walk_path(kind: u32, path: u32, dir: u32, lane: u32) {
    let n = path_length(kind, path);
    var m = 0u;
    var l: array<u32, PER_LANE>;
    for (var k = 0u; k < n; k++) {
        let p = path_pixel(kind, path, dir, k);
        var p2 = prm.p2;
        if (k > 0u) {
            let q = path_pixel(kind, path, dir, k - 1u);
            p2 = p2_between(gray_left[p.y * prm.width + p.x], gray_left[q.y * prm.width + q.x]);
        }
        var lane_min = NO_COST;
        for (var i = 0u; i < PER_LANE; i++) {
            let d = lane * PER_LANE + i;
            var v = NO_COST;
            if (d < prm.nd) {
                let c = match_cost(p.x, p.y, d);
                if (k == 0u) {
                    v = c;
                } else {
                    var best = min(path_prev[d], m + p2);
                    if (d > 0u) {
                        best = min(best, path_prev[d - 1u] + prm.p1);
                    }
                    if (d + 1u < prm.nd) {
                        best = min(best, path_prev[d + 1u] + prm.p1);
                    }
                    v = c + best - m;
                }
            }
            l[i] = v;
            lane_min = min(lane_min, v);
        }
        for (var i = 0u; i < PER_LANE; i += 2u) {
            let d = lane * PER_LANE + i;
            if (d < prm.nd) {
                s_add_pair(p.x, p.y, d, l[i], select(0u, l[i + 1u], d + 1u < prm.nd));
            }
        }
        workgroupBarrier();
        for (var i = 0u; i < PER_LANE; i++) {
            path_prev[lane * PER_LANE + i] = l[i];
        }
        path_min[lane] = lane_min;
        workgroupBarrier();
        m = path_min[0];
        for (var j = 1u; j < LANES; j++) {
            m = min(m, path_min[j]);
        }
        workgroupBarrier();
    }
}

// One dispatch per path direction: within a dispatch every cell of S is added to by one
// workgroup only (S += is not atomic; two directions of a row, or ↘ and ↙ lines, would meet
// on a cell at the same step). Workgroup wg.x walks row, column or line wg.x.
@compute @workgroup_size(8, 1, 1)
fn aggregate_rows_forward(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) d: u32) {
    walk_path(ROWS, wg.x, 0u, d);
}

@compute @workgroup_size(8, 1, 1)
fn aggregate_rows_backward(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) d: u32) {
    walk_path(ROWS, wg.x, 1u, d);
}

@compute @workgroup_size(8, 1, 1)
fn aggregate_columns_down(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) d: u32) {
    walk_path(COLUMNS, wg.x, 0u, d);
}

// SgmPaths::Cross only
@compute @workgroup_size(8, 1, 1)
fn aggregate_columns_up(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) d: u32) {
    walk_path(COLUMNS, wg.x, 1u, d);
}

// SgmPaths::Downward only: the diagonal lines, width + height − 1 of each
@compute @workgroup_size(8, 1, 1)
fn aggregate_down_right(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) d: u32) {
    walk_path(DOWN_RIGHT, wg.x, 0u, d);
}

@compute @workgroup_size(8, 1, 1)
fn aggregate_down_left(@builtin(workgroup_id) wg: vec3<u32>, @builtin(local_invocation_index) d: u32) {
    walk_path(DOWN_LEFT, wg.x, 0u, d);
}

// d_R(x_R) = argmin_d S(x_R + d, d) (first minimum)
@compute @workgroup_size(64, 1, 1)
fn disparity_right_image(@builtin(global_invocation_id) id: vec3<u32>) {
    let n = prm.width * prm.height;
    if (id.x >= n) {
        return;
    }
    let xr = id.x % prm.width;
    let y = id.x / prm.width;
    let dmax = min(prm.nd, prm.width - xr);
    var best = 0xffffffffu;
    var bd = 0u;
    for (var d = 0u; d < dmax; d++) {
        let v = s_get(xr + d, y, d);
        if (v < best) {
            best = v;
            bd = d;
        }
    }
    disparity_right[id.x] = f32(bd);
}

// sum of |I(x+1, y) − I(x, y)| over the 7×7 window (sgm::textured); x, y at least 3 from
// the border (the census is valid)
fn texture_of(x: u32, y: u32) -> u32 {
    var sum = 0u;
    for (var yy = y - 3u; yy <= y + 3u; yy++) {
        for (var xx = x - 3u; xx < x + 3u; xx++) {
            let a = i32(gray_left[yy * prm.width + xx] & 0xffu);
            let b = i32(gray_left[yy * prm.width + xx + 1u] & 0xffu);
            sum += u32(abs(a - b));
        }
    }
    return sum;
}

// winner takes all, texture and uniqueness tests, parabola sub-pixel, left-right check
@compute @workgroup_size(64, 1, 1)
fn disparity_left_image(@builtin(global_invocation_id) id: vec3<u32>) {
    let n = prm.width * prm.height;
    if (id.x >= n) {
        return;
    }
    let x = id.x % prm.width;
    let y = id.x / prm.width;
    disparity_left[id.x] = infinity();
    if (is_invalid(census_left[id.x])) {
        return;
    }
    if (prm.texture_threshold > 0u && texture_of(x, y) < prm.texture_threshold) {
        return;
    }
    let dmax = min(prm.nd, x + 1u);
    var best = 0xffffffffu;
    var bd = 0u;
    for (var d = 0u; d < dmax; d++) {
        let v = s_get(x, y, d);
        if (v < best) {
            best = v;
            bd = d;
        }
    }
    if (prm.uniqueness > 0u) {
        // the best cost more than 1 px away must exceed the minimum by uniqueness %
        var second = 0xffffffffu;
        for (var d = 0u; d < dmax; d++) {
            if (d + 1u < bd || d > bd + 1u) {
                second = min(second, s_get(x, y, d));
            }
        }
        if (second != 0xffffffffu && 100u * second < (100u + prm.uniqueness) * best) {
            return;
        }
    }
    var disparity = f32(bd);
    if (bd > 0u && bd + 1u < dmax) {
        let a = f32(s_get(x, y, bd - 1u));
        let b = f32(best);
        let c = f32(s_get(x, y, bd + 1u));
        let denom = a - 2.0 * b + c;
        if (denom > 0.0) {
            disparity = f32(bd) + 0.5 * (a - c) / denom;
        }
    }
    let xr = x - bd;
    if (abs(disparity_right[y * prm.width + xr] - f32(bd)) <= prm.lr_tolerance) {
        disparity_left[id.x] = disparity;
    }
}
