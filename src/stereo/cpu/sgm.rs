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
}

impl Default for SgmParams {
    fn default() -> Self {
        SgmParams { max_disparity: 64, p1: 6, p2: 60, lr_tolerance: 1.0 }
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

fn p2_for(gray: &[u8], a: usize, b: usize, p1: u16, p2: u16) -> u16 {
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
fn subpixel(costs: &[u16], d: usize) -> f32 {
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
/// left-right check (∞ where it fails or the pixel cannot be matched).
pub fn disparities(s: &[u16], cl: &[u64], width: usize, height: usize, p: &SgmParams) -> (Vec<f32>, Vec<f32>) {
    let nd = p.max_disparity;
    let mut left = vec![f32::INFINITY; width * height];
    let mut right = vec![f32::INFINITY; width * height];
    left.par_chunks_mut(width).zip(right.par_chunks_mut(width)).enumerate().for_each(|(y, (lrow, rrow))| {
        let srow = &s[y * width * nd..(y + 1) * width * nd];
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
            if cl[y * width + x] == INVALID {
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
            let d = subpixel(&costs[..dmax], bd);
            let xr = x as i64 - bd as i64;
            if xr >= 0 && (rrow[xr as usize] - bd as f32).abs() <= p.lr_tolerance {
                lrow[x] = d;
            }
        }
    });
    (left, right)
}
