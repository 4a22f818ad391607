//! The bundle adjustment's normal equations: each observation linearised in place (its
//! prediction and Jacobians w.r.t. its camera block, free target coordinates and view pose),
//! and JᵀWJ, JᵀWe summed over batches of one view and camera block ([`BlockBatch`]), compiled
//! for AVX2 where the CPU has it with the same sums bit for bit.

use super::{Layout, Obs, Settings, State};
use crate::calib::linalg::{skew, Mat};
use crate::camera::N_INTRINSICS;
use glam::{DMat3, DVec2};

/// The most parameters of an observation's camera block: its camera's intrinsics and, for
/// the second camera, the relative orientation (contiguous in the [`Layout`]).
const MAX_BLOCK: usize = N_INTRINSICS + 6;

/// Prediction of one observation with its Jacobians, filled in place by [`linearise`] (one
/// per adjustment, no copy per observation): w.r.t. its camera block (the camera's free
/// intrinsics and, for the second camera, the relative orientation's δ rotation and
/// translation: global slots `block_start..block_start + n_block`), its free target
/// coordinates (global slot, ∂) and the view's pose (2×6).
#[derive(Clone, Copy)]
pub(super) struct Linearised {
    pub(super) pixel: DVec2,
    pub(super) block_start: usize,
    pub(super) n_block: usize,
    /// ∂u and ∂v per block parameter.
    pub(super) block: [[f64; MAX_BLOCK]; 2],
    pub(super) target: [(usize, [f64; 2]); 3],
    pub(super) n_target: usize,
    pub(super) pose: [[f64; 6]; 2],
}

impl Linearised {
    pub(super) fn new() -> Self {
        Linearised {
            pixel: DVec2::ZERO,
            block_start: 0,
            n_block: 0,
            block: [[0.0; MAX_BLOCK]; 2],
            target: [(0, [0.0; 2]); 3],
            n_target: 0,
            pose: [[0.0; 6]; 2],
        }
    }

    /// Every global (slot, ∂) of the observation, block first.
    pub(super) fn global(&self) -> impl Iterator<Item = (usize, [f64; 2])> + '_ {
        (0..self.n_block)
            .map(|a| (self.block_start + a, [self.block[0][a], self.block[1][a]]))
            .chain(self.target[..self.n_target].iter().copied())
    }
}

fn mat_rows(j: &[[f64; 3]; 2], m: DMat3) -> [[f64; 3]; 2] {
    // (2×3) · (3×3)
    let mut out = [[0.0; 3]; 2];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = (0..3).map(|k| j[r][k] * m.col(c)[k]).sum();
        }
    }
    out
}

/// Linearise one observation into `l`; `false` where its point has no image.
pub(super) fn linearise(
    state: &State,
    settings: &Settings,
    layout: &Layout,
    target_index: &[[Option<usize>; 3]],
    o: &Obs,
    l: &mut Linearised,
) -> bool {
    let (r, t) = state.poses[o.view];
    let x = state.target[o.point];
    let q = r * (x - t);
    let cam = &state.cameras[o.cam];
    let (ray, to_ray) = match (o.cam, state.relative) {
        (0, _) => (q, DMat3::IDENTITY),
        (_, Some(rel)) => (rel.rotation * (q - rel.translation), rel.rotation),
        _ => return false,
    };
    let Some((pixel, j)) = cam.project_with_jacobians(ray) else { return false };
    l.pixel = pixel;
    l.block_start = layout.camera_start[o.cam];
    let free = &settings.free_intrinsics[o.cam];
    for (k, &p) in free.iter().enumerate() {
        l.block[0][k] = j.intrinsics[0][p];
        l.block[1][k] = j.intrinsics[1][p];
    }
    l.n_block = free.len();
    if o.cam == 1 {
        // the relative orientation follows the second camera's intrinsics in the layout
        let rel = state.relative.unwrap();
        debug_assert_eq!(layout.relative_start, Some(l.block_start + free.len()));
        let d_rot = mat_rows(&j.ray, -skew(ray));
        let d_t = mat_rows(&j.ray, -rel.rotation);
        for row in 0..2 {
            l.block[row][l.n_block..l.n_block + 3].copy_from_slice(&d_rot[row]);
            l.block[row][l.n_block + 3..l.n_block + 6].copy_from_slice(&d_t[row]);
        }
        l.n_block += 6;
    }
    // d ray / d q = to_ray; q = R (X − t)
    let j_q = mat_rows(&j.ray, to_ray);
    let d_pose_rot = mat_rows(&j_q, -skew(q));
    let d_pose_t = mat_rows(&j_q, -r);
    for row in 0..2 {
        for k in 0..3 {
            l.pose[row][k] = d_pose_rot[row][k];
            l.pose[row][3 + k] = d_pose_t[row][k];
        }
    }
    l.n_target = 0;
    if !settings.free_target.is_empty() {
        let d_x = mat_rows(&j_q, r);
        for (axis, slot) in target_index[o.point].iter().enumerate() {
            if let Some(g) = slot {
                l.target[l.n_target] = (layout.target_start + g, [d_x[0][axis], d_x[1][axis]]);
                l.n_target += 1;
            }
        }
    }
    true
}

pub(super) struct Normal {
    pub(super) u: Mat,
    pub(super) bg: Vec<f64>,
    pub(super) v: Vec<[[f64; 6]; 6]>,
    pub(super) w: Vec<Vec<[f64; 6]>>,
    pub(super) bp: Vec<[f64; 6]>,
    pub(super) omega: f64,
    /// Per observation, observed − predicted (unweighted), where asked for.
    pub(super) residuals: Vec<DVec2>,
    /// Per observation with [`Settings::geodesic_acceleration`]: its prediction and its
    /// Jacobian rows, weighted (for [`geodesic_step`](super::geodesic_step)).
    pub(super) rows: Vec<Linearised>,
}

/// What one build of the normal equations reads.
#[derive(Clone, Copy)]
pub(super) struct Problem<'a> {
    pub(super) state: &'a State,
    pub(super) settings: &'a Settings,
    pub(super) layout: &'a Layout,
    pub(super) target_index: &'a [[Option<usize>; 3]],
    pub(super) obs: &'a [Obs],
}

/// The normal equations of the observations at the state ([`build_body`]), compiled for
/// AVX2's wider vectors where the CPU has them: the same sums (the same products in the same
/// order, no fused multiply-adds), more cells per instruction.
pub(super) fn build(problem: Problem, keep_residuals: bool) -> Option<Normal> {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU runs AVX2 (just checked)
        #[allow(unsafe_code)]
        return unsafe { build_avx2(problem, keep_residuals, BATCH) };
    }
    build_body(problem, keep_residuals, BATCH)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) fn build_avx2(problem: Problem, keep_residuals: bool, batch: usize) -> Option<Normal> {
    build_body(problem, keep_residuals, batch)
}

#[inline(always)]
/// `batch`: how many observations of one block are summed together (≤ [`BATCH`]; 1 sums one
/// observation at a time, for the tests).
pub(super) fn build_body(problem: Problem, keep_residuals: bool, batch: usize) -> Option<Normal> {
    let Problem { state, settings, layout, target_index, obs } = problem;
    let g = layout.n_global;
    let nv = state.poses.len();
    let mut n = Normal {
        u: Mat::zeros(g),
        bg: vec![0.0; g],
        v: vec![[[0.0; 6]; 6]; nv],
        w: vec![vec![[0.0; 6]; g]; nv],
        bp: vec![[0.0; 6]; nv],
        omega: 0.0,
        residuals: Vec::with_capacity(if keep_residuals { obs.len() } else { 0 }),
        rows: Vec::with_capacity(if settings.geodesic_acceleration { obs.len() } else { 0 }),
    };
    let mut l = Linearised::new();
    let mut batch = BlockBatch::new(batch);
    for o in obs {
        if !linearise(state, settings, layout, target_index, o, &mut l) {
            return None;
        }
        if keep_residuals {
            n.residuals.push(o.pixel - l.pixel);
        }
        // weighted: the residual and its Jacobian rows scaled by 1/σ
        let e = (o.pixel - l.pixel) * o.weight;
        let e = [e.x, e.y];
        if o.weight != 1.0 {
            l.block.iter_mut().for_each(|row| row[..l.n_block].iter_mut().for_each(|v| *v *= o.weight));
            for (_, j) in l.target[..l.n_target].iter_mut() {
                *j = [j[0] * o.weight, j[1] * o.weight];
            }
            for row in l.pose.iter_mut() {
                row.iter_mut().for_each(|v| *v *= o.weight);
            }
        }
        n.omega += e[0] * e[0] + e[1] * e[1];
        if settings.geodesic_acceleration {
            n.rows.push(l);
        }
        // the camera block and the view's pose block: summed with the batch's other
        // observations of this view and camera
        batch.push(o.view, &l, e, &mut n, g);
        let (m, s0) = (l.n_block, l.block_start);
        let [ju, jv] = &l.block;
        // free target coordinates: against the block and each other, one pair at a time
        for (b, &(i, ji)) in l.target[..l.n_target].iter().enumerate() {
            n.bg[i] += ji[0] * e[0] + ji[1] * e[1];
            for a in 0..m {
                n.u.add(s0 + a, i, ju[a] * ji[0] + jv[a] * ji[1]);
            }
            for &(k, jk) in &l.target[b..l.n_target] {
                n.u.add(i, k, ji[0] * jk[0] + ji[1] * jk[1]);
            }
            let w = &mut n.w[o.view][i];
            for (p, wp) in w.iter_mut().enumerate() {
                *wp += ji[0] * l.pose[0][p] + ji[1] * l.pose[1][p];
            }
        }
    }
    batch.flush(&mut n, g);
    // each pair (i, k) was summed into one of its two cells, the other holding 0
    for i in 0..g {
        for k in i + 1..g {
            let v = n.u.at(i, k) + n.u.at(k, i);
            n.u.a[i * g + k] = v;
            n.u.a[k * g + i] = v;
        }
    }
    Some(n)
}

/// Observations of one camera block in one view, at most this many at a time, are summed
/// together ([`BlockBatch`]).
pub(super) const BATCH: usize = 32;
/// A block row as [`BlockBatch`] keeps it: room for a 4-wide chunk past the block's end.
const PADDED_BLOCK: usize = MAX_BLOCK + 3;

/// The weighted camera-block rows, residuals and pose rows of consecutive observations of one
/// view and camera block, kept until their sums go into the normal equations together: each
/// cell of the block's upper triangle, W, the gradient and the view's pose block is then
/// loaded and stored once per batch instead of once per observation, its running sum kept in
/// registers. Each cell gets the same products in the same order as one observation at a
/// time: the same sums.
struct BlockBatch {
    /// At most this many (≤ [`BATCH`]) before the sums go in.
    limit: usize,
    view: usize,
    block_start: usize,
    n_block: usize,
    len: usize,
    ju: [[f64; PADDED_BLOCK]; BATCH],
    jv: [[f64; PADDED_BLOCK]; BATCH],
    e: [[f64; 2]; BATCH],
    p0: [[f64; 6]; BATCH],
    p1: [[f64; 6]; BATCH],
}

impl BlockBatch {
    fn new(limit: usize) -> Self {
        BlockBatch {
            limit: limit.clamp(1, BATCH),
            view: 0,
            block_start: 0,
            n_block: 0,
            len: 0,
            ju: [[0.0; PADDED_BLOCK]; BATCH],
            jv: [[0.0; PADDED_BLOCK]; BATCH],
            e: [[0.0; 2]; BATCH],
            p0: [[0.0; 6]; BATCH],
            p1: [[0.0; 6]; BATCH],
        }
    }

    /// Keep one observation's (weighted) rows, first summing the batch where it is full or
    /// holds another view or block.
    #[inline(always)]
    fn push(&mut self, view: usize, l: &Linearised, e: [f64; 2], n: &mut Normal, g: usize) {
        if self.len > 0
            && (self.len == self.limit
                || view != self.view
                || l.block_start != self.block_start
                || l.n_block != self.n_block)
        {
            self.flush(n, g);
        }
        let (k, m) = (self.len, l.n_block);
        (self.view, self.block_start, self.n_block) = (view, l.block_start, m);
        // whole rows (a fixed size, no call to memcpy): the cells past the block are never summed
        self.ju[k][..MAX_BLOCK].copy_from_slice(&l.block[0]);
        self.jv[k][..MAX_BLOCK].copy_from_slice(&l.block[1]);
        self.e[k] = e;
        [self.p0[k], self.p1[k]] = l.pose;
        self.len += 1;
    }

    /// Add the batch's sums to the block's upper triangle, gradient and W, and to its view's
    /// pose block.
    #[inline(always)]
    fn flush(&mut self, n: &mut Normal, g: usize) {
        let (m, s0, len) = (self.n_block, self.block_start, self.len);
        if len == 0 {
            return;
        }
        let w_block = &mut n.w[self.view][s0..s0 + m];
        for (a, w) in w_block.iter_mut().enumerate() {
            let i = s0 + a;
            let mut gradient = n.bg[i];
            for (o, e) in self.e[..len].iter().enumerate() {
                gradient += self.ju[o][a] * e[0] + self.jv[o][a] * e[1];
            }
            n.bg[i] = gradient;
            let row = &mut n.u.a[i * g + i..i * g + s0 + m];
            match row.len().div_ceil(4) {
                1 => self.row_sums::<4>(a, row),
                2 => self.row_sums::<8>(a, row),
                3 => self.row_sums::<12>(a, row),
                4 => self.row_sums::<16>(a, row),
                _ => self.row_sums::<20>(a, row),
            }
            let mut acc = *w;
            for o in 0..len {
                let (ua, va) = (self.ju[o][a], self.jv[o][a]);
                for ((wp, q0), q1) in acc.iter_mut().zip(&self.p0[o]).zip(&self.p1[o]) {
                    *wp += ua * q0 + va * q1;
                }
            }
            *w = acc;
        }
        // the view's pose block: a batch is a run of consecutive observations, flushed before
        // the next, so its view's sums too get every observation in order
        let (mut v, mut bp) = (n.v[self.view], n.bp[self.view]);
        for ((p0, p1), e) in self.p0[..len].iter().zip(&self.p1[..len]).zip(&self.e[..len]) {
            for a in 0..6 {
                bp[a] += p0[a] * e[0] + p1[a] * e[1];
                for b in 0..6 {
                    v[a][b] += p0[a] * p0[b] + p1[a] * p1[b];
                }
            }
        }
        (n.v[self.view], n.bp[self.view]) = (v, bp);
        self.len = 0;
    }

    /// Row `a` of the block's upper triangle (`row`: its cells a..m), summed over the batch in
    /// `W` ≥ row.len() lanes (the lanes past the row are computed and dropped).
    #[inline(always)]
    fn row_sums<const W: usize>(&self, a: usize, row: &mut [f64]) {
        let mut acc = [0.0; W];
        acc[..row.len()].copy_from_slice(row);
        for o in 0..self.len {
            let (ua, va) = (self.ju[o][a], self.jv[o][a]);
            let (ju, jv) = (&self.ju[o][a..a + W], &self.jv[o][a..a + W]);
            for k in 0..W {
                acc[k] += ua * ju[k] + va * jv[k];
            }
        }
        row.copy_from_slice(&acc[..row.len()]);
    }
}
