//! Semi-global matching along rectified rows (CPU twin): census Hamming costs, aggregation
//! along 5 paths in one downward sweep (left→right, right→left, top→bottom and the two
//! downward diagonals; [`SgmPaths::Downward`]) or along the 4 axis paths (left→right,
//! right→left, top→bottom, bottom→top; Hirschmüller 2008; [`SgmPaths::Cross`]),
//! winner-takes-all with a parabola through the aggregated costs for the sub-pixel part,
//! and a left-right consistency check that removes occlusions and mismatches.
//!
//! Disparities are x_L − x_R in virtual pixels (FORMATS.md), ∞ where unknown.
#![allow(clippy::needless_range_loop)]

use super::census::INVALID;
use rayon::prelude::*;

/// Matching settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SgmParams {
    /// Disparities 0..max_disparity (pixels) are searched.
    pub max_disparity: usize,
    /// Penalty of a ±1 disparity step between neighbours.
    pub p1: u16,
    /// Penalty of a larger step (divided by 3 across an intensity edge of > 16 grey levels).
    pub p2: u16,
    /// Largest |d_L − d_R| (pixels) the left-right check accepts.
    pub lr_tolerance: f32,
    /// Uniqueness in percent (OpenCV's uniquenessRatio): a pixel keeps its disparity only
    /// where every aggregated cost more than 1 px from the minimum exceeds the minimum by
    /// this much. 0 turns the test off.
    pub uniqueness: u16,
    /// Texture threshold: a pixel whose 7×7 census window has a sum of horizontal
    /// intensity differences |I(x+1, y) − I(x, y)| (42 of them) below this gets no
    /// disparity: on a uniform surface census costs are flat and SGM propagates anything.
    /// 0 turns the test off.
    pub texture_threshold: u32,
    /// Speckle filter (OpenCV's filterSpeckles): connected regions of disparities (4
    /// neighbours, steps ≤ `speckle_range` px) of fewer than this many pixels are removed.
    /// 0 turns the filter off.
    pub speckle_size: usize,
    pub speckle_range: f32,
    /// Triangulation (not matching): points whose depth standard deviation, relative to
    /// their distance, exceeds this are dropped (σ_λ/λ for the disparity σ of
    /// [`DisparitySigma`](crate::stereo::DisparitySigma)). It removes the ill-conditioned
    /// zones — near the baseline direction, far away, where the virtual image stretches its
    /// source — by itself.
    /// ∞ keeps every point.
    pub max_depth_error: f64,
    /// Sub-pixel refinement on the intensities ([`refine_on_intensities`]): the half size of
    /// its window (2: 5×5); 0 keeps the parabola through the aggregated costs.
    pub refine_radius: usize,
    /// The paths costs are aggregated along.
    pub paths: SgmPaths,
}

/// The paths of semi-global matching.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SgmPaths {
    /// 5 paths that all come from above or from the side: ←, →, ↓, ↘, ↙ (OpenCV's
    /// single-pass StereoSGBM takes the same 5 directions). One sweep from the top row down
    /// needs no cost volume: each row depends on the row above only, so the fast CPU
    /// matcher pipelines rows in a few rows of buffers (`--paths downward`, the default).
    #[default]
    Downward,
    /// The 4 axis paths ←, →, ↓, ↑ (Hirschmüller 2008): the ↑ path needs the whole image
    /// below a row, hence a volume (`--paths cross`).
    Cross,
}

impl SgmPaths {
    /// The paths that run across rows, as (dx, dy) steps from a pixel's predecessor to it.
    pub(crate) fn across_rows(self) -> &'static [(i64, i64)] {
        match self {
            SgmPaths::Downward => &[(0, 1), (1, 1), (-1, 1)],
            SgmPaths::Cross => &[(0, 1), (0, -1)],
        }
    }
}

impl Default for SgmParams {
    fn default() -> Self {
        SgmParams {
            max_disparity: 64,
            p1: DEFAULT_P1,
            p2: DEFAULT_P2,
            lr_tolerance: 1.0,
            uniqueness: DEFAULT_UNIQUENESS,
            texture_threshold: DEFAULT_TEXTURE_THRESHOLD,
            speckle_size: DEFAULT_SPECKLE_SIZE,
            speckle_range: 1.0,
            max_depth_error: DEFAULT_MAX_DEPTH_ERROR,
            refine_radius: 2,
            paths: SgmPaths::Downward,
        }
    }
}

/// The penalties and invalidation defaults, chosen on the rendered rooms and the real boards
/// together (README, "Depth on real boards"): the stronger smoothness fills the plain
/// squares of a real board from their edges, a texture cut of 10 keeps only surfaces flat to
/// the last bit out (renders), and the uniqueness test and the speckle filter, which removed
/// mostly right points there (coverage 84.6 → 78.6 % for 0.76 → 0.24 % of the points > 5 %
/// off), are off; the per-point σ cut stays. P2 = 150 keeps the fast matcher's 16-bit
/// winners at 64 disparities.
pub const DEFAULT_P1: u16 = 10;
pub const DEFAULT_P2: u16 = 150;
pub const DEFAULT_UNIQUENESS: u16 = 0;
pub const DEFAULT_TEXTURE_THRESHOLD: u32 = 10;
pub const DEFAULT_SPECKLE_SIZE: usize = 0;
pub const DEFAULT_MAX_DEPTH_ERROR: f64 = 0.02;

impl SgmParams {
    /// The same matcher without uniqueness, texture and speckle invalidation.
    pub fn without_invalidation(self) -> Self {
        SgmParams { uniqueness: 0, texture_threshold: 0, speckle_size: 0, max_depth_error: f64::INFINITY, ..self }
    }
}

/// Which pixels have texture enough to be matched ([`SgmParams::texture_threshold`]): the
/// sum of |I(x+1, y) − I(x, y)| over the 7×7 window around the pixel (x + dx for dx in
/// −3..=2, rows y − 3..=y + 3). Pixels whose window leaves the image are not (their census
/// is invalid anyway).
pub fn textured(gray: &[u8], width: usize, height: usize, threshold: u32) -> Vec<bool> {
    let mut out = vec![false; width * height];
    textured_into(gray, width, height, threshold, &mut out);
    out
}

/// [`textured`] into a buffer of the image's size.
pub fn textured_into(gray: &[u8], width: usize, height: usize, threshold: u32, out: &mut [bool]) {
    out.par_chunks_mut(width.max(1)).enumerate().for_each_init(
        || vec![0u16; width],
        |columns, (y, row)| textured_row(gray, width, height, threshold, y, row, columns),
    );
}

/// Row y of [`textured_into`] (`columns`: a scratch of `width`): per column the sum of the
/// horizontal differences |I(x) − I(x + 1)| over rows y − 3..=y + 3 (`texture_columns`),
/// then each window the sum of its 6 columns (`texture_of_columns`).
pub fn textured_row(
    gray: &[u8],
    width: usize,
    height: usize,
    threshold: u32,
    y: usize,
    row: &mut [bool],
    columns: &mut [u16],
) {
    if texture_tested(width, height, threshold, y, row) {
        texture_columns(gray, width, y, columns);
        texture_of_columns(columns, threshold, row);
    }
}

/// Whether [`textured_row`] tests row y; `row` is filled with the answer of the rows it
/// does not test (all true without a threshold, else false).
#[inline(always)]
pub(crate) fn texture_tested(width: usize, height: usize, threshold: u32, y: usize, row: &mut [bool]) -> bool {
    row.fill(threshold == 0);
    threshold > 0 && width >= 7 && height >= 7 && y >= 3 && y + 3 < height
}

/// |I(x) − I(x + 1)| along row r (`width` − 1 values).
#[inline(always)]
pub(crate) fn texture_differences(gray: &[u8], width: usize, r: usize) -> impl Iterator<Item = u16> + '_ {
    let g = &gray[r * width..(r + 1) * width];
    g.iter().zip(&g[1..]).map(|(&a, &b)| a.abs_diff(b) as u16)
}

/// Per column x of row y, Σ |I(x) − I(x + 1)| over rows y − 3..=y + 3 (≤ 7·255; the last
/// column 0).
#[inline(always)]
pub(crate) fn texture_columns(gray: &[u8], width: usize, y: usize, columns: &mut [u16]) {
    let columns = &mut columns[..width];
    columns.fill(0);
    for r in y - 3..=y + 3 {
        for (c, d) in columns.iter_mut().zip(texture_differences(gray, width, r)) {
            *c += d;
        }
    }
}

/// The texture test of a row from its column sums: pixel x's window is columns x − 3..=x + 2
/// (a sum ≤ 6·7·255 < 2¹⁶, in u16 lanes).
#[inline(always)]
pub(crate) fn texture_of_columns(columns: &[u16], threshold: u32, row: &mut [bool]) {
    let width = row.len();
    let (c, n) = (&columns[..width], width - 6);
    let sums = c[..n].iter().zip(&c[1..]).zip(&c[2..]).zip(&c[3..]).zip(&c[4..]).zip(&c[5..]);
    for (t, (((((&a, &b), &c), &d), &e), &f)) in row[3..3 + n].iter_mut().zip(sums) {
        *t = a.wrapping_add(b).wrapping_add(c).wrapping_add(d).wrapping_add(e).wrapping_add(f) as u32 >= threshold;
    }
}

/// Remove speckles from a disparity map in place ([`SgmParams::speckle_size`]): regions of
/// finite disparities connected through 4-neighbours whose disparities differ by at most
/// `range` that have fewer than `size` pixels become ∞.
pub fn filter_speckles(disparity: &mut [f32], width: usize, height: usize, size: usize, range: f32) {
    for i in speckles(disparity, width, height, size, range) {
        disparity[i as usize] = f32::INFINITY;
    }
}

/// The pixels (indices, ascending) [`filter_speckles`] removes (`SpeckleRegions`: a union-find in raster order).
pub fn speckles(disparity: &[f32], width: usize, height: usize, size: usize, range: f32) -> Vec<u32> {
    if size == 0 || width * height == 0 {
        return Vec::new();
    }
    let mut regions = SpeckleRegions::new(width, height, range);
    for (y, row) in disparity.chunks_exact(width).enumerate() {
        let above = (y > 0).then(|| &disparity[(y - 1) * width..y * width]);
        regions.add_row(y, row, above);
    }
    regions.small(size)
}

/// The regions of the speckle filter: the connected components of the graph of
/// 4-neighbours whose disparities differ by at most `range`, labelled in raster order with a
/// union-find over each pixel's left and upper neighbour (the same components a flood fill
/// finds, with memory read in sequence). Rows go in one at a time, so that a matcher can
/// label each row as it finishes it.
pub(crate) struct SpeckleRegions {
    width: usize,
    range: f32,
    /// u32::MAX where there is no disparity; else parent[i] = i for roots and parent[i] < i
    /// otherwise (a root is the smallest index of its region)
    parent: Vec<u32>,
    /// The size of each region at its root (other entries are not read): [`Self::small`].
    count: Vec<u32>,
}

impl SpeckleRegions {
    /// Regions of `width × height` maps; one is labelled again from row 0 without being
    /// cleared (every row added overwrites its labels), so a matcher keeps it. Nothing is
    /// read before a row writes it (the labels of rows 0..y, then counts at roots first), so
    /// both tables start as zeroed pages, first touched where the rows are labelled.
    pub(crate) fn new(width: usize, height: usize, range: f32) -> Self {
        SpeckleRegions { width, range, parent: vec![0; width * height], count: vec![0; width * height] }
    }

    fn root(&mut self, mut i: u32) -> u32 {
        while self.parent[i as usize] != i {
            let up = self.parent[self.parent[i as usize] as usize];
            self.parent[i as usize] = up;
            i = up;
        }
        i
    }

    /// Row y of the map, after rows 0..y (`above` is row y − 1).
    pub(crate) fn add_row(&mut self, y: usize, row: &[f32], above: Option<&[f32]>) {
        let (width, range) = (self.width, self.range);
        let base = (y * width) as u32;
        // the root of the previous pixel's region, u32::MAX where it has none: joining the
        // left neighbour needs no search
        let mut left_root = u32::MAX;
        let mut previous = f32::INFINITY;
        for (x, &d) in row.iter().enumerate() {
            let i = base + x as u32;
            if !d.is_finite() {
                self.parent[i as usize] = u32::MAX;
                (left_root, previous) = (u32::MAX, d);
                continue;
            }
            // ∞ − d is never ≤ range: the finite test of the neighbour is in the difference
            let mut r = if (previous - d).abs() <= range { left_root } else { i };
            if above.is_some_and(|a| (a[x] - d).abs() <= range) {
                let ra = self.root(i - width as u32);
                if ra != r {
                    // roots are the smallest index of their region: i is larger than both
                    let (small, large) = (ra.min(r), ra.max(r));
                    if large != i {
                        self.parent[large as usize] = small;
                    }
                    r = small;
                }
            }
            self.parent[i as usize] = r;
            (left_root, previous) = (r, d);
        }
    }

    /// The pixels of regions of fewer than `size` pixels, ascending.
    pub(crate) fn small(&mut self, size: usize) -> Vec<u32> {
        self.count();
        (0..self.parent.len()).filter(|&i| self.in_small(i, size)).map(|i| i as u32).collect()
    }

    /// Whether pixel i lies in a region of fewer than `size` pixels (after [`Self::count`]).
    #[inline]
    pub(crate) fn in_small(&self, i: usize, size: usize) -> bool {
        let p = self.parent[i];
        p != u32::MAX && (self.count[p as usize] as usize) < size
    }

    /// The regions' sizes, after the last row: each pixel's parent is then its root.
    pub(crate) fn count(&mut self) {
        let n = self.parent.len();
        let count = &mut self.count;
        for i in 0..n {
            let p = self.parent[i];
            if p != u32::MAX {
                // parent[i] ≤ i, and every smaller index points at its root already; a root
                // is its region's first pixel, so its count starts there (no clearing)
                let r = self.parent[p as usize];
                self.parent[i] = r;
                if r as usize == i {
                    count[i] = 1;
                } else {
                    count[r as usize] += 1;
                }
            }
        }
    }
}

/// The CPU passes after the winner-takes-all, on both backends: the speckle regions are
/// found on the map as matched, the refinement on the intensities of `pair` (when given)
/// runs at the same time on a copy, and then the speckles are removed. `refine` is
/// [`refine_on_intensities`] or a twin of it.
#[allow(clippy::too_many_arguments)]
pub fn refine_and_filter(
    pair: Option<(&[u8], &[u8])>,
    width: usize,
    height: usize,
    refine_radius: usize,
    (speckle_size, speckle_range): (usize, f32),
    disparity: &mut [f32],
    refine: impl Fn(&[u8], &[u8], usize, usize, usize, &mut [f32]) + Sync,
) {
    let removed = match pair {
        Some((left, right)) if refine_radius > 0 => {
            let matched = if speckle_size > 0 { disparity.to_vec() } else { Vec::new() };
            rayon::join(
                || speckles(&matched, width, height, speckle_size, speckle_range),
                || refine(left, right, width, height, refine_radius, disparity),
            )
            .0
        }
        _ => speckles(disparity, width, height, speckle_size, speckle_range),
    };
    for i in removed {
        disparity[i as usize] = f32::INFINITY;
    }
}

/// Cost of matching census signatures: Hamming distance; 48 where the right pixel is
/// invalid or left of the image, 24 where the left one is (paths cross it neutrally).
#[inline]
fn cost(cl: u64, cr: Option<u64>) -> u16 {
    if cl == INVALID {
        return 24;
    }
    match cr {
        Some(r) if r != INVALID => (cl ^ r).count_ones() as u16,
        _ => 48,
    }
}

/// One path step: L(p, d) = C(p, d) + min(L(p−r, d), L(p−r, d±1) + P1, min L(p−r) + P2) − min L(p−r).
#[inline]
fn step(prev: &[u16], costs: &[u16], p1: u16, p2: u16, out: &mut [u16]) {
    let n = prev.len();
    let m = *prev.iter().min().unwrap_or(&0);
    let jump = m.saturating_add(p2);
    for d in 0..n {
        let mut best = prev[d].min(jump);
        if d > 0 {
            best = best.min(prev[d - 1] + p1);
        }
        if d + 1 < n {
            best = best.min(prev[d + 1] + p1);
        }
        out[d] = costs[d] + best - m;
    }
}

/// The intensity step (grey levels) beyond which P2 is divided by 3 ([`p2_for`]; the same
/// in shaders/sgm.wgsl).
pub(crate) const P2_EDGE: u32 = 16;

pub(crate) fn p2_for(gray: &[u8], a: usize, b: usize, p1: u16, p2: u16) -> u16 {
    let g = (gray[a] as i32 - gray[b] as i32).unsigned_abs();
    if g > P2_EDGE {
        (p2 / 3).max(p1 + 1)
    } else {
        p2
    }
}

/// The aggregated cost volume S (height × width × D, u16).
pub fn aggregate(cl: &[u64], cr: &[u64], gray: &[u8], width: usize, height: usize, p: &SgmParams) -> Vec<u16> {
    let nd = p.max_disparity;
    let row_costs = |y: usize, x: usize, out: &mut [u16]| {
        let c = cl[y * width + x];
        for d in 0..nd {
            out[d] = cost(c, (x >= d).then(|| cr[y * width + x - d]));
        }
    };
    let mut s = vec![0u16; width * height * nd];
    // horizontal paths, rows in parallel
    s.par_chunks_mut(width * nd).enumerate().for_each(|(y, srow)| {
        let mut costs = vec![0u16; width * nd];
        for x in 0..width {
            row_costs(y, x, &mut costs[x * nd..(x + 1) * nd]);
        }
        let mut prev = vec![0u16; nd];
        let mut cur = vec![0u16; nd];
        for dir in [0, 1] {
            for k in 0..width {
                let x = if dir == 0 { k } else { width - 1 - k };
                let c = &costs[x * nd..(x + 1) * nd];
                if k == 0 {
                    cur.copy_from_slice(c);
                } else {
                    let xp = if dir == 0 { x - 1 } else { x + 1 };
                    let p2 = p2_for(gray, y * width + x, y * width + xp, p.p1, p.p2);
                    step(&prev, c, p.p1, p2, &mut cur);
                }
                for d in 0..nd {
                    srow[x * nd + d] += cur[d];
                }
                std::mem::swap(&mut prev, &mut cur);
            }
        }
    });
    // paths across rows: rows in sequence, columns in parallel; (dx, dy) leads from a
    // pixel's predecessor to it, and a path starts where the predecessor leaves the image
    for &(dx, dy) in p.paths.across_rows() {
        let mut prev = vec![0u16; width * nd];
        let mut next = vec![0u16; width * nd];
        for k in 0..height {
            let y = if dy > 0 { k } else { height - 1 - k };
            let yp = (y as i64 - dy) as usize;
            let srow = &mut s[y * width * nd..(y + 1) * width * nd];
            let prev_row = &prev;
            srow.par_chunks_mut(nd).zip(next.par_chunks_mut(nd)).enumerate().for_each(|(x, (sx, cur))| {
                let mut c = vec![0u16; nd];
                row_costs(y, x, &mut c);
                let xp = x as i64 - dx;
                if k == 0 || xp < 0 || xp >= width as i64 {
                    cur.copy_from_slice(&c);
                } else {
                    let xp = xp as usize;
                    let p2 = p2_for(gray, y * width + x, yp * width + xp, p.p1, p.p2);
                    step(&prev_row[xp * nd..(xp + 1) * nd], &c, p.p1, p2, cur);
                }
                for d in 0..nd {
                    sx[d] += cur[d];
                }
            });
            std::mem::swap(&mut prev, &mut next);
        }
    }
    s
}

/// Disparity of the minimum of `costs` with a parabola through its neighbours.
pub(crate) fn subpixel(costs: &[u16], d: usize) -> f32 {
    if d == 0 || d + 1 >= costs.len() {
        return d as f32;
    }
    let (a, b, c) = (costs[d - 1] as f32, costs[d] as f32, costs[d + 1] as f32);
    let denom = a - 2.0 * b + c;
    if denom <= 0.0 {
        d as f32
    } else {
        d as f32 + 0.5 * (a - c) / denom
    }
}

/// Left and right disparity maps from the aggregated volume; the left map after the
/// left-right check, the texture and uniqueness tests, the refinement on the intensities
/// and the speckle filter (∞ where a pixel is refused or cannot be matched). `gray` is the
/// pair (left, right).
pub fn disparities(
    s: &[u16],
    cl: &[u64],
    (gray, gray_right): (&[u8], &[u8]),
    width: usize,
    height: usize,
    p: &SgmParams,
) -> (Vec<f32>, Vec<f32>) {
    let nd = p.max_disparity;
    let tex = textured(gray, width, height, p.texture_threshold);
    let mut left = vec![f32::INFINITY; width * height];
    let mut right = vec![f32::INFINITY; width * height];
    left.par_chunks_mut(width).zip(right.par_chunks_mut(width)).enumerate().for_each(|(y, (lrow, rrow))| {
        let srow = &s[y * width * nd..(y + 1) * width * nd];
        let row = y * width..(y + 1) * width;
        disparities_row(srow, &cl[row.clone()], &tex[row], p, lrow, rrow);
    });
    let speckle = (p.speckle_size, p.speckle_range);
    refine_and_filter(
        Some((gray, gray_right)),
        width,
        height,
        p.refine_radius,
        speckle,
        &mut left,
        refine_on_intensities,
    );
    (left, right)
}

/// One row of [`disparities`] before the speckle filter: `srow` the row's aggregated costs
/// (width × D), `clrow` its left census, `texrow` its [`textured`] flags; fills the row's
/// left (checked) and right maps, which start as ∞.
pub(crate) fn disparities_row(
    srow: &[u16],
    clrow: &[u64],
    texrow: &[bool],
    p: &SgmParams,
    lrow: &mut [f32],
    rrow: &mut [f32],
) {
    let nd = p.max_disparity;
    let width = clrow.len();
    // right image: d_R(x_R) = argmin_d S(x_R + d, d)
    for xr in 0..width {
        let mut best = (u16::MAX, usize::MAX);
        for d in 0..nd.min(width - xr) {
            let v = srow[(xr + d) * nd + d];
            if v < best.0 {
                best = (v, d);
            }
        }
        if best.1 != usize::MAX {
            rrow[xr] = best.1 as f32;
        }
    }
    for x in 0..width {
        if clrow[x] == INVALID || !texrow[x] {
            continue;
        }
        let costs = &srow[x * nd..(x + 1) * nd];
        let dmax = nd.min(x + 1);
        let (mut best, mut bd) = (u16::MAX, 0);
        for d in 0..dmax {
            if costs[d] < best {
                best = costs[d];
                bd = d;
            }
        }
        if p.uniqueness > 0 {
            // the best cost more than 1 px away must exceed the minimum by `uniqueness` %
            let second = costs[..dmax]
                .iter()
                .enumerate()
                .filter(|&(d, _)| d + 1 < bd || d > bd + 1)
                .map(|(_, &v)| v as u32)
                .min();
            if second.is_some_and(|s2| 100 * s2 < (100 + p.uniqueness as u32) * best as u32) {
                continue;
            }
        }
        let d = subpixel(&costs[..dmax], bd);
        let xr = x as i64 - bd as i64;
        if xr >= 0 && (rrow[xr as usize] - bd as f32).abs() <= p.lr_tolerance {
            lrow[x] = d;
        }
    }
}

/// Refine each finite disparity of the left map on the intensities: the sum of squared
/// differences of the (2r+1)² windows of the left pixel and of the right pixel x − k, for the
/// nearest whole k and its two neighbours, and a parabola through the three. Census costs
/// are steps of whole bits; the intensities of a textured surface vary smoothly, so their
/// minimum is located more finely. Where a window leaves the image, or the three do not
/// form a minimum, the disparity stays.
pub fn refine_on_intensities(
    left: &[u8],
    right: &[u8],
    width: usize,
    height: usize,
    radius: usize,
    disparity: &mut [f32],
) {
    if radius == 0 {
        return;
    }
    disparity
        .par_chunks_mut(width)
        .enumerate()
        .for_each(|(y, row)| refine_row_on_intensities(left, right, width, height, radius, y, row));
}

/// Row y of [`refine_on_intensities`] (each pixel needs its own disparity only).
pub(crate) fn refine_row_on_intensities(
    left: &[u8],
    right: &[u8],
    width: usize,
    height: usize,
    radius: usize,
    y: usize,
    row: &mut [f32],
) {
    let r = radius;
    if r == 0 {
        return;
    }
    for (x, d) in row.iter_mut().enumerate() {
        let Some((k0, first)) = refine_window(width, height, r, x, y, *d) else {
            continue;
        };
        *d = refined(k0, window_ssds(left, right, width, r, (x, y), first), *d);
    }
}

/// The SSDs of the (2r + 1)² window at (x, y) against the right image at k0 + 1, k0, k0 − 1:
/// right columns first + i, + 1, + 2 for left column x − r + i ([`refine_window`]).
pub(crate) fn window_ssds(
    left: &[u8],
    right: &[u8],
    width: usize,
    r: usize,
    (x, y): (usize, usize),
    first: usize,
) -> [i32; 3] {
    let mut ssd = [0i32; 3];
    for yy in y - r..=y + r {
        let base = yy * width;
        let a = &left[base + x - r..base + x + r + 1];
        let b = &right[base + first..base + first + 2 * r + 3];
        for (i, &a) in a.iter().enumerate() {
            for (s, &b) in ssd.iter_mut().zip(&b[i..i + 3]) {
                let e = a as i32 - b as i32;
                *s += e * e;
            }
        }
    }
    ssd
}

/// The nearest whole disparity k0 of a finite `d` at (x, y) and the first right column
/// of the windows at k0 + 1, k0, k0 − 1, where all of them lie in the image.
#[inline(always)]
pub(crate) fn refine_window(width: usize, height: usize, r: usize, x: usize, y: usize, d: f32) -> Option<(i64, usize)> {
    if !d.is_finite() || y < r || y + r >= height || x < r || x + r >= width {
        return None;
    }
    // d ≥ 0: the nearest whole disparity without a call of roundf
    let k0 = (d + 0.5) as i64;
    let first: usize = (x as i64 - k0 - 1 - r as i64).try_into().ok()?;
    (first + 2 * r + 3 <= width).then_some((k0, first))
}

/// The parabola's minimum through the SSDs at k0 + 1, k0, k0 − 1; `d` where they do not
/// form a minimum.
#[inline(always)]
pub(crate) fn refined(k0: i64, ssd: [i32; 3], d: f32) -> f32 {
    let (c, b, a) = (ssd[0] as f64, ssd[1] as f64, ssd[2] as f64);
    let denom = a - 2.0 * b + c;
    if denom > 0.0 && b <= a && b <= c {
        (k0 as f64 + 0.5 * (a - c) / denom) as f32
    } else {
        d
    }
}

#[cfg(test)]
mod tests {
    use super::SpeckleRegions;

    fn label(regions: &mut SpeckleRegions, d: &[f32], width: usize, size: usize) -> Vec<u32> {
        for (y, row) in d.chunks_exact(width).enumerate() {
            regions.add_row(y, row, (y > 0).then(|| &d[(y - 1) * width..y * width]));
        }
        regions.small(size)
    }

    /// Regions kept from another map (as a matcher keeps them) find what fresh ones find:
    /// labels of pixels without a disparity now are not left over from before.
    #[test]
    fn kept_regions_equal_fresh_ones() {
        let (w, h) = (9, 7);
        // one plane everywhere, then a lone pixel among holes: the old plane's labels must
        // not count towards it
        let plane = vec![5.0f32; w * h];
        let mut lone = vec![f32::INFINITY; w * h];
        lone[0] = 5.0;
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let noisy: Vec<f32> =
            (0..w * h).map(|_| if next() % 3 == 0 { f32::INFINITY } else { (next() % 4) as f32 }).collect();
        for (first, second) in [(&plane, &lone), (&noisy, &plane), (&plane, &noisy), (&noisy, &lone)] {
            let mut kept = SpeckleRegions::new(w, h, 1.0);
            label(&mut kept, first, w, 3);
            let fresh = label(&mut SpeckleRegions::new(w, h, 1.0), second, w, 3);
            assert_eq!(label(&mut kept, second, w, 3), fresh);
        }
        assert_eq!(label(&mut SpeckleRegions::new(w, h, 1.0), &lone, w, 3), vec![0]);
    }

    /// The texture test equals the window sums written out (42 horizontal differences of
    /// the 7×7 window, pixels within 3 of the border untextured), for several thresholds,
    /// on images with a smooth and a noisy half; and the rows alone give the same.
    #[test]
    fn texture_test_equals_the_window_sums() {
        let (w, h) = (23, 17);
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let gray: Vec<u8> = (0..w * h)
            .map(|i| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                if i % w < w / 2 {
                    (i % w) as u8
                } else {
                    (state % 256) as u8
                }
            })
            .collect();
        let mut tested = [0; 2];
        for threshold in [0, 1, 42, 600, 3000] {
            let fast = super::textured(&gray, w, h, threshold);
            for y in 0..h {
                for x in 0..w {
                    let inside = (3..h - 3).contains(&y) && (3..w - 3).contains(&x);
                    let sum: u32 = if inside {
                        (y - 3..=y + 3)
                            .flat_map(|yy| (x - 3..x + 3).map(move |xx| (yy, xx)))
                            .map(|(yy, xx)| gray[yy * w + xx].abs_diff(gray[yy * w + xx + 1]) as u32)
                            .sum()
                    } else {
                        0
                    };
                    let expected = threshold == 0 || (inside && sum >= threshold);
                    assert_eq!(fast[y * w + x], expected, "pixel ({x}, {y}), threshold {threshold}");
                    tested[expected as usize] += 1;
                }
                let (mut row, mut columns) = (vec![false; w], vec![0u16; w]);
                super::textured_row(&gray, w, h, threshold, y, &mut row, &mut columns);
                assert_eq!(row, fast[y * w..(y + 1) * w], "row {y}, threshold {threshold}");
            }
        }
        // both outcomes occur inside the image
        assert!(tested.iter().all(|&n| n > 100), "{tested:?}");
    }
}
