//! The producer's row of the downward sweep (↓ ↘ ↙ paths) and the path step in bytes.

use super::*;

/// Row y of the downward sweep's producer, from the row's costs ([`costs_row_body`]): the
/// ↓ ↘ ↙ paths from `prev` (row y − 1) into `cur`, their sum into `partial`. A path starts
/// (L = C) where its predecessor leaves the image, as in sgm::aggregate.
#[inline(always)]
pub(super) fn downward_paths_body(
    row: &DownwardRow<'_>,
    p: &SgmParams,
    prev: &PathRow,
    cur: &mut PathRow,
    costs: &[u8],
    partial: &mut [u16],
) {
    let (width, y, nd) = (row.width, row.y, p.max_disparity);
    let slot = nd + 2;
    let mut m = 0u8;
    let gray_row = &row.gray[y * width..(y + 1) * width];
    for x in 0..width {
        let c = &costs[x * nd..(x + 1) * nd];
        step_across(row.gray, width, y, x, 0, prev, cur, c, p);
        step_across(row.gray, width, y, x, 1, prev, cur, c, p);
        // → along the row
        let [h0, h1] = &mut cur.forward;
        let out = &mut h1[1..nd + 1];
        m = if x == 0 {
            out.copy_from_slice(c);
            min_of(c)
        } else {
            step_padded(h0, m, c, p.p1 as u8, p2_between(gray_row, x, x - 1, p), out)
        };
        let (a, b) = (&cur.paths[0][x * slot + 1..x * slot + 1 + nd], &cur.paths[1][x * slot + 1..x * slot + 1 + nd]);
        for (((s, &a), &b), &f) in partial[x * nd..(x + 1) * nd].iter_mut().zip(a).zip(b).zip(&*out) {
            *s = a as u16 + b as u16 + f as u16;
        }
        std::mem::swap(h0, h1);
    }
}

/// Pixel x of row y on downward path `path` of `cur` from its predecessor in `prev` (row
/// y − 1, x − dx with dx = [`ACROSS`]`[path]`); a path starts (L = C) where the
/// predecessor leaves the image, as in sgm::aggregate.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn step_across(
    gray: &[u8],
    width: usize,
    y: usize,
    x: usize,
    path: usize,
    prev: &PathRow,
    cur: &mut PathRow,
    c: &[u8],
    p: &SgmParams,
) {
    let nd = c.len();
    let slot = nd + 2;
    let xp = x as i64 - ACROSS[path];
    let out = &mut cur.paths[path][x * slot + 1..x * slot + 1 + nd];
    cur.mins[path][x] = if y == 0 || xp < 0 || xp >= width as i64 {
        out.copy_from_slice(c);
        min_of(c)
    } else {
        let xp = xp as usize;
        let here = y * width + x;
        let p2 = p2_between(gray, here, here - width - x + xp, p);
        step_padded(&prev.paths[path][xp * slot..(xp + 1) * slot], prev.mins[path][xp], c, p.p1 as u8, p2, out)
    };
}

/// The paths across rows of the downward sweep as dx (the predecessor of (x, y) is
/// (x − dx, y − 1)): ↓ and ↘ in the producer, ↙ in the consumer, which balances the two
/// threads' work.
pub(super) const ACROSS: [i64; 3] = [0, 1, -1];

#[inline(always)]
pub(super) fn min_of(v: &[u8]) -> u8 {
    v.iter().fold(u8::MAX, |a, &b| a.min(b))
}

/// One path step (sgm::step in bytes): out = C + min(prev, prev∓1 + P1, m + P2) − m, with m
/// the minimum of `prev`; returns the minimum of `out`. `pad` (n + 2 bytes, 255 at both
/// ends, see [`padding`]) takes a copy of `prev`, so that every d runs the same
/// branch-free lanes: 255 + P1 saturates to 255 ≥ m + P2, which the minimum ignores.
#[inline(always)]
pub(super) fn step(prev: &[u8], m: u8, c: &[u8], p1: u8, p2: u8, out: &mut [u8], pad: &mut [u8]) -> u8 {
    let n = c.len();
    pad[1..n + 1].copy_from_slice(prev);
    step_padded(pad, m, c, p1, p2, &mut out[..n])
}

/// [`step`] on a previous pixel held padded (n + 2 bytes, 255 at both ends).
#[inline(always)]
pub(super) fn step_padded(pad: &[u8], m: u8, c: &[u8], p1: u8, p2: u8, out: &mut [u8]) -> u8 {
    let n = c.len();
    let jump = m.wrapping_add(p2);
    let mut least = u8::MAX;
    let (lo, mid, hi) = (&pad[..n], &pad[1..n + 1], &pad[2..n + 2]);
    for (((o, &c), (&a, &b)), &h) in out[..n].iter_mut().zip(&c[..n]).zip(lo.iter().zip(mid)).zip(hi) {
        // min(a + P1, h + P1) as min(a, h) + P1: a saturating add keeps the order
        let best = b.min(jump).min(a.min(h).saturating_add(p1));
        let v = c.wrapping_add(best.wrapping_sub(m));
        *o = v;
        least = least.min(v);
    }
    least
}

/// The scratch of [`step`] for `nd` disparities.
pub(super) fn padding(nd: usize) -> Vec<u8> {
    vec![u8::MAX; nd + 2]
}

/// P2 between two pixels (sgm::p2_for), as a byte ([`supports`] bounds it).
#[inline(always)]
pub(super) fn p2_between(gray: &[u8], a: usize, b: usize, p: &SgmParams) -> u8 {
    p2_for(gray, a, b, p.p1, p.p2) as u8
}
