//! Winner takes all and the left-right check: the consumer's row of the downward sweep (→ and ←
//! paths, S, both winners, the check) and the winners both path sets share.

use super::*;

/// Where S and d fit one u16 together, the bits d takes: the winners are then minima of
/// (S << bits | d) over 16-bit lanes, twice as many per instruction as u32. S ≤ 5·(48 + P2')
/// with P2' ≤ max(P2, P1 + 1) (module docs).
pub(super) fn narrow_shift(p: &SgmParams) -> Option<u32> {
    let bits = usize::BITS - (p.max_disparity.max(2) - 1).leading_zeros();
    let s_max = 5 * (48 + p.p2.max(p.p1.saturating_add(1)) as u32);
    ((s_max << bits) + (1 << bits) - 1 < u16::MAX as u32).then_some(bits)
}

/// Row y of the downward sweep's consumer: the → path (adding to `partial`), the ← path,
/// S, the winner-takes-all of the left image (texture and uniqueness tests, sub-pixel) and
/// of the right, and the left-right check into `lrow` (sgm::disparities_row).
#[inline(always)]
pub(super) fn downward_finish_body(
    row: &FinishRow<'_>,
    costs: &[u8],
    partial: &mut [u16],
    p: &SgmParams,
    scratch: &mut FinishScratch,
    lrow: &mut [f32],
) {
    let nd = p.max_disparity;
    let width = row.gray.len();
    if scratch.down_left.0.paths[0].is_empty() {
        // made for the register kernels (↙ in their producer), then given these: from row 0
        scratch.down_left = (PathRow::new(width, nd), PathRow::new(width, nd));
    }
    let p1 = p.p1 as u8;
    let mut m = 0u8;
    let [h0, h1] = &mut scratch.h;
    let narrow = narrow_shift(p);
    scratch.right_best.fill(u32::MAX);
    scratch.right_narrow.fill(u16::MAX);
    for x in (0..width).rev() {
        let c = &costs[x * nd..(x + 1) * nd];
        let out = &mut h1[1..nd + 1];
        m = if x == width - 1 {
            out.copy_from_slice(c);
            min_of(c)
        } else {
            step_padded(h0, m, c, p1, p2_between(row.gray, x, x + 1, p), out)
        };
        let (above, this) = (&scratch.down_left.0, &mut scratch.down_left.1);
        step_across(row.image, width, row.y, x, 2, above, this, c, p);
        let slot = nd + 2;
        let dl = &this.paths[2][x * slot + 1..x * slot + 1 + nd];
        let n = nd.min(x + 1);
        let sum = &mut scratch.sum[..n];
        for (((s, &a), &b), &e) in sum.iter_mut().zip(&partial[x * nd..x * nd + n]).zip(&*out).zip(dl) {
            *s = a + b as u16 + e as u16;
        }
        let textured = row.left_ok[x] && row.tex[x];
        let k = (x % SPREAD) * (width + nd) + width - 1 - x;
        if let Some(bits) = narrow {
            for (b, (&v, &d)) in scratch.right_narrow[k..k + n].iter_mut().zip(sum.iter().zip(&INDEX[..n])) {
                *b = (*b).min(v << bits | d);
            }
            scratch.left_best[x] = if textured { best_of_narrow(sum, bits, p) } else { (0, f32::INFINITY) };
        } else {
            scratch.left_best[x] = if textured { best_of(sum, p) } else { (0, f32::INFINITY) };
            for (b, (&v, d)) in scratch.right_best[k..k + n].iter_mut().zip(sum.iter().zip(0u32..)) {
                *b = (*b).min((v as u32) << 16 | d);
            }
        }
        std::mem::swap(h0, h1);
    }
    if let Some(bits) = narrow {
        merge_right_narrow(scratch, width, nd, bits);
    } else {
        let (first, rest) = scratch.right_best.split_at_mut(width + nd);
        for other in rest.chunks_exact(width + nd) {
            for (a, &b) in first.iter_mut().zip(other) {
                *a = (*a).min(b);
            }
        }
    }
    std::mem::swap(&mut scratch.down_left.0, &mut scratch.down_left.1);
    left_right_check(&scratch.left_best, &scratch.right_best, p, lrow);
}

/// The right winners of a row from the [`SPREAD`] packed arrays into `right_best`.
#[inline(always)]
pub(super) fn merge_right_narrow(scratch: &mut FinishScratch, width: usize, nd: usize, bits: u32) {
    let (first, rest) = scratch.right_narrow.split_at_mut(width + nd);
    for other in rest.chunks_exact(width + nd) {
        for (a, &b) in first.iter_mut().zip(other) {
            *a = (*a).min(b);
        }
    }
    for (r, &v) in scratch.right_best.iter_mut().zip(&*first) {
        *r = if v == u16::MAX { u32::MAX } else { ((v >> bits) as u32) << 16 | (v & ((1 << bits) - 1)) as u32 };
    }
}

/// The left map of a row from its winners: d where the right winner at x − bd agrees
/// within the tolerance, else ∞. `right_best` is indexed by width − 1 − x_R.
#[inline(always)]
pub(super) fn left_right_check(left_best: &[(u16, f32)], right_best: &[u32], p: &SgmParams, lrow: &mut [f32]) {
    let width = lrow.len();
    for (x, (&(bd, d), l)) in left_best.iter().zip(lrow.iter_mut()).enumerate() {
        *l = f32::INFINITY;
        if !d.is_finite() {
            continue;
        }
        let r = right_best[width - 1 - (x - bd as usize)];
        if r != u32::MAX && ((r & 0xffff) as f32 - bd as f32).abs() <= p.lr_tolerance {
            *l = d;
        }
    }
}

/// Per pixel of the row: (first argmin of S over 0..min(D, x + 1), its sub-pixel
/// disparity), the disparity ∞ where the census is invalid or the texture or uniqueness
/// test refuses it (sgm::disparities_row before the left-right check).
#[inline(always)]
pub(super) fn best_left_body(sum: &[u16], cl: &[u64], tex: &[bool], p: &SgmParams, out: &mut [(u16, f32)]) {
    let nd = p.max_disparity;
    for (x, o) in out.iter_mut().enumerate() {
        *o = if cl[x] == INVALID || !tex[x] {
            (0, f32::INFINITY)
        } else {
            best_of(&sum[x * nd..x * nd + nd.min(x + 1)], p)
        };
    }
}

/// The winner of one pixel's S over its disparities: (first argmin, sub-pixel disparity),
/// the disparity ∞ where the uniqueness test refuses it.
#[inline(always)]
pub(super) fn best_of(costs: &[u16], p: &SgmParams) -> (u16, f32) {
    // (S, d) packed: the smallest is the first minimum
    let packed = costs.iter().zip(0u32..).fold(u32::MAX, |a, (&v, d)| a.min((v as u32) << 16 | d));
    let (best, bd) = ((packed >> 16) as u16, (packed & 0xffff) as usize);
    if p.uniqueness > 0 {
        let lo = costs[..bd.saturating_sub(1)].iter().fold(u16::MAX, |a, &b| a.min(b));
        let hi = costs.get(bd + 2..).map_or(u16::MAX, |r| r.iter().fold(u16::MAX, |a, &b| a.min(b)));
        let second = lo.min(hi);
        let has_second = bd >= 2 || bd + 2 < costs.len();
        if has_second && 100 * (second as u32) < (100 + p.uniqueness as u32) * (best as u32) {
            return (bd as u16, f32::INFINITY);
        }
    }
    (bd as u16, crate::stereo::cpu::sgm::subpixel(costs, bd))
}

/// 0, 1, 2, … as u16 lanes (zipped with costs, where a counting iterator would not vectorise).
pub(super) static INDEX: [u16; 1024] = {
    let mut v = [0u16; 1024];
    let mut i = 0;
    while i < 1024 {
        v[i] = i as u16;
        i += 1;
    }
    v
};

/// [`best_of`] on (S << bits | d) in u16 lanes ([`narrow_shift`]), `costs` as scratch.
#[inline(always)]
pub(super) fn best_of_narrow(costs: &mut [u16], bits: u32, p: &SgmParams) -> (u16, f32) {
    let index = &INDEX[..costs.len()];
    let packed = costs.iter().zip(index).fold(u16::MAX, |a, (&v, &d)| a.min(v << bits | d));
    let (best, bd) = (packed >> bits, (packed & ((1 << bits) - 1)) as usize);
    if p.uniqueness > 0 {
        // the minimum with bd − 1..=bd + 1 set aside (restored for the sub-pixel fit)
        let near = bd.saturating_sub(1)..(bd + 2).min(costs.len());
        let mut kept = [u16::MAX; 3];
        kept[..near.len()].copy_from_slice(&costs[near.clone()]);
        costs[near.clone()].fill(u16::MAX);
        let second = costs.iter().fold(u16::MAX, |a, &b| a.min(b));
        costs[near.clone()].copy_from_slice(&kept[..near.len()]);
        let has_second = bd >= 2 || bd + 2 < costs.len();
        if has_second && 100 * (second as u32) < (100 + p.uniqueness as u32) * (best as u32) {
            return (bd as u16, f32::INFINITY);
        }
    }
    (bd as u16, crate::stereo::cpu::sgm::subpixel(costs, bd))
}

/// d_R(x_R) = first argmin over d of S(x_R + d, d) for the whole row, as (S << 16 | d) at
/// index width − 1 − x_R: pixel x updates the contiguous run from width − 1 − x, and the
/// packed minimum is the first minimum; u32::MAX where none.
#[inline(always)]
pub(super) fn best_right_body(sum: &[u16], nd: usize, best: &mut [u32]) {
    let width = sum.len() / nd;
    best.fill(u32::MAX);
    for x in 0..width {
        let n = nd.min(x + 1);
        let k = width - 1 - x;
        for (d, (b, &v)) in best[k..k + n].iter_mut().zip(&sum[x * nd..x * nd + n]).enumerate() {
            *b = (*b).min((v as u32) << 16 | d as u32);
        }
    }
}
