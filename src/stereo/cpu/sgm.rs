//! Semi-global matching along rectified rows (CPU twin): census Hamming costs, aggregation
//! along 4 paths (left→right, right→left, top→bottom, bottom→top; Hirschmüller 2008),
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
    /// their distance, exceeds this are dropped (σ_λ/λ for a disparity σ of
    /// [`DISPARITY_SIGMA_PX`](crate::stereo::triangulate::DISPARITY_SIGMA_PX)). It removes the
    /// ill-conditioned zones — near the baseline direction, far away — by itself.
    /// ∞ keeps every point.
    pub max_depth_error: f64,
    /// Sub-pixel refinement on the intensities ([`refine_on_intensities`]): the half size of
    /// its window (2: 5×5); 0 keeps the parabola through the aggregated costs.
    pub refine_radius: usize,
}

impl Default for SgmParams {
    fn default() -> Self {
        SgmParams {
            max_disparity: 64,
            p1: 6,
            p2: 60,
            lr_tolerance: 1.0,
            uniqueness: DEFAULT_UNIQUENESS,
            texture_threshold: DEFAULT_TEXTURE_THRESHOLD,
            speckle_size: DEFAULT_SPECKLE_SIZE,
            speckle_range: 1.0,
            max_depth_error: DEFAULT_MAX_DEPTH_ERROR,
            refine_radius: 2,
        }
    }
}

/// The invalidation defaults, measured on the rendered rooms (README, Dense stereo).
pub const DEFAULT_UNIQUENESS: u16 = 10;
pub const DEFAULT_TEXTURE_THRESHOLD: u32 = 42;
pub const DEFAULT_SPECKLE_SIZE: usize = 100;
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
    out.fill(threshold == 0);
    if threshold == 0 || width < 7 || height < 7 {
        return;
    }
    // per row, the horizontal differences; then window sums
    let diff: Vec<u32> = (0..width * height)
        .map(|i| if i % width + 1 < width { (gray[i] as i32 - gray[i + 1] as i32).unsigned_abs() } else { 0 })
        .collect();
    out.par_chunks_mut(width).enumerate().skip(3).take(height - 6).for_each(|(y, row)| {
        for x in 3..width - 3 {
            let mut sum = 0u32;
            for yy in y - 3..=y + 3 {
                for xx in x - 3..x + 3 {
                    sum += diff[yy * width + xx];
                }
            }
            row[x] = sum >= threshold;
        }
    });
}

/// Remove speckles from a disparity map in place ([`SgmParams::speckle_size`]): regions of
/// finite disparities connected through 4-neighbours whose disparities differ by at most
/// `range` that have fewer than `size` pixels become ∞.
pub fn filter_speckles(disparity: &mut [f32], width: usize, height: usize, size: usize, range: f32) {
    if size == 0 {
        return;
    }
    let n = width * height;
    let mut seen = vec![false; n];
    let mut region = Vec::new();
    let mut stack = Vec::new();
    for start in 0..n {
        if seen[start] || !disparity[start].is_finite() {
            continue;
        }
        region.clear();
        seen[start] = true;
        stack.push(start);
        while let Some(i) = stack.pop() {
            region.push(i);
            let (x, y) = (i % width, i / width);
            let d = disparity[i];
            let mut visit = |j: usize| {
                if !seen[j] && disparity[j].is_finite() && (disparity[j] - d).abs() <= range {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < width {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - width);
            }
            if y + 1 < height {
                visit(i + width);
            }
        }
        if region.len() < size {
            for &i in &region {
                disparity[i] = f32::INFINITY;
            }
        }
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

pub(crate) fn p2_for(gray: &[u8], a: usize, b: usize, p1: u16, p2: u16) -> u16 {
    let g = (gray[a] as i32 - gray[b] as i32).unsigned_abs();
    if g > 16 {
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
    // vertical paths: rows in sequence, columns in parallel
    for dir in [0, 1] {
        let mut prev = vec![0u16; width * nd];
        for k in 0..height {
            let y = if dir == 0 { k } else { height - 1 - k };
            let yp = if dir == 0 { y.wrapping_sub(1) } else { y + 1 };
            let srow = &mut s[y * width * nd..(y + 1) * width * nd];
            srow.par_chunks_mut(nd).zip(prev.par_chunks_mut(nd)).enumerate().for_each(|(x, (sx, px))| {
                let mut c = vec![0u16; nd];
                row_costs(y, x, &mut c);
                let mut cur = vec![0u16; nd];
                if k == 0 {
                    cur.copy_from_slice(&c);
                } else {
                    let p2 = p2_for(gray, y * width + x, yp * width + x, p.p1, p.p2);
                    step(px, &c, p.p1, p2, &mut cur);
                }
                for d in 0..nd {
                    sx[d] += cur[d];
                }
                px.copy_from_slice(&cur);
            });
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
    refine_on_intensities(gray, gray_right, width, height, p.refine_radius, &mut left);
    filter_speckles(&mut left, width, height, p.speckle_size, p.speckle_range);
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
    let r = radius as i64;
    disparity.par_chunks_mut(width).enumerate().for_each(|(y, row)| {
        let y = y as i64;
        if y < r || y + r >= height as i64 {
            return;
        }
        for (x, d) in row.iter_mut().enumerate() {
            if !d.is_finite() {
                continue;
            }
            let (x, k0) = (x as i64, d.round() as i64);
            if x - r < 0 || x + r >= width as i64 || x - k0 - 1 - r < 0 || x - k0 + 1 + r >= width as i64 {
                continue;
            }
            let ssd = |k: i64| -> i64 {
                let mut s = 0i64;
                for j in -r..=r {
                    let base = ((y + j) * width as i64) as usize;
                    for i in -r..=r {
                        let a = left[base + (x + i) as usize] as i64;
                        let b = right[base + (x + i - k) as usize] as i64;
                        s += (a - b) * (a - b);
                    }
                }
                s
            };
            let (a, b, c) = (ssd(k0 - 1) as f64, ssd(k0) as f64, ssd(k0 + 1) as f64);
            let denom = a - 2.0 * b + c;
            if denom > 0.0 && b <= a && b <= c {
                *d = (k0 as f64 + 0.5 * (a - c) / denom) as f32;
            }
        }
    });
}
