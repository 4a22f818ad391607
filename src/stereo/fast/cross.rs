//! The second path set (`SgmPaths::Cross`, the GPU's): two vertical byte volumes, then each row's
//! horizontal paths, S and winners, rows in parallel.

use super::*;

/// The right winners of a row are spread over this many arrays by x mod SPREAD and
/// merged at the end (a minimum in any order is the same): pixel x updates the run of D
/// values one place beside x + 1's, and loads that straddle stores still in flight cannot
/// be forwarded, which stalled every pixel.
pub(super) const SPREAD: usize = 4;

/// The Cross layout (module docs) into `disparity`, before refinement and speckles.
#[allow(clippy::too_many_arguments)]
pub(super) fn run_cross(
    isa: Kernels,
    left: (&[u8], &[bool]),
    (cl, cr, crr): (&mut [u64], &mut [u64], &mut [u64]),
    width: usize,
    height: usize,
    p: &SgmParams,
    (up, down): (&mut [u8], &mut [u8]),
    right: (&[u8], &[bool]),
    tex: &mut [bool],
    disparity: &mut [f32],
) {
    let p = *p;
    let nd = p.max_disparity;
    let gray = left.0;
    // the byte planes of the downward layout, packed: plane j is bits 47 − 8j..40 − 8j of
    // census::census (the first comparison in the top bit of both)
    let census = |(gray, valid): (&[u8], &[bool]), out: &mut [u64]| {
        out.par_chunks_mut(width).enumerate().for_each_init(
            || (vec![0u8; 6 * width], vec![false; width]),
            |(planes, ok), (y, row)| {
                isa.census_planes_row(gray, valid, width, height, y, planes, ok);
                for (x, c) in row.iter_mut().enumerate() {
                    *c = if ok[x] { (0..6).fold(0u64, |a, j| a << 8 | planes[j * width + x] as u64) } else { INVALID };
                }
            },
        );
    };
    rayon::join(
        || rayon::join(|| census(left, cl), || census(right, cr)),
        || crate::stereo::cpu::sgm::textured_into(gray, width, height, p.texture_threshold, tex),
    );
    for (rev, row) in crr.chunks_exact_mut(width).zip(cr.chunks_exact(width)) {
        for (a, &b) in rev.iter_mut().zip(row.iter().rev()) {
            *a = b;
        }
    }
    let (cl, crr, tex) = (&*cl, &*crr, &*tex);
    // the two vertical paths at once, each over the whole image
    rayon::join(
        || isa.vertical(cl, crr, gray, width, height, &p, true, up),
        || isa.vertical(cl, crr, gray, width, height, &p, false, down),
    );
    // then by rows: costs, the two horizontal paths, S, both winner-takes-alls and the
    // left-right check
    let (up, down) = (&*up, &*down);
    let plane = width * nd;
    disparity.par_chunks_mut(width).enumerate().for_each_init(
        || RowScratch::new(width, nd),
        |scratch, (y, lrow)| {
            let (r, v) = (y * width..(y + 1) * width, y * plane..(y + 1) * plane);
            let rows = Rows { cl: &cl[r.clone()], crr: &crr[r.clone()], tex: &tex[r.clone()], gray: &gray[r] };
            isa.finish_row(&rows, &up[v.clone()], &down[v], &p, scratch, lrow);
        },
    );
}

/// One row of the inputs.
pub(super) struct Rows<'a> {
    pub(super) cl: &'a [u64],
    pub(super) crr: &'a [u64],
    pub(super) tex: &'a [bool],
    pub(super) gray: &'a [u8],
}

/// A thread's buffers for [`finish_row_body`].
pub(super) struct RowScratch {
    pub(super) costs: Vec<u8>,
    pub(super) h1: Vec<u8>,
    pub(super) h2: Vec<u8>,
    pub(super) sum: Vec<u16>,
    pub(super) left_best: Vec<(u16, f32)>,
    pub(super) right_best: Vec<u32>,
}

impl RowScratch {
    pub(super) fn new(width: usize, nd: usize) -> Self {
        let plane = width * nd;
        RowScratch {
            costs: vec![0; plane],
            h1: vec![0; plane],
            h2: vec![0; plane],
            sum: vec![0; plane],
            left_best: vec![(0, f32::INFINITY); width],
            right_best: vec![0; width + nd],
        }
    }
}

/// A vertical path over the whole image (bottom→top with `upward`, else top→bottom) into
/// `out` ([y][x][d]), its costs computed on the way.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn vertical_body(
    cl: &[u64],
    crr: &[u64],
    gray: &[u8],
    width: usize,
    height: usize,
    p: &SgmParams,
    upward: bool,
    out: &mut [u8],
) {
    let nd = p.max_disparity;
    let plane = width * nd;
    let mut mins = vec![0u8; width];
    let mut c = vec![0u8; nd];
    let mut pad = padding(nd);
    for k in 0..height {
        let y = if upward { height - 1 - k } else { k };
        let row = y * width..(y + 1) * width;
        // the previous row on the path and this one, borrowed apart
        let (prev, cur) = if k == 0 {
            (&[][..], &mut out[y * plane..(y + 1) * plane])
        } else if upward {
            let (a, b) = out.split_at_mut((y + 1) * plane);
            (&b[..plane], &mut a[y * plane..])
        } else {
            let (a, b) = out.split_at_mut(y * plane);
            (&a[(y - 1) * plane..], &mut b[..plane])
        };
        let yp = if upward { y + 1 } else { y.wrapping_sub(1) };
        for x in 0..width {
            costs_of(&cl[row.clone()], &crr[row.clone()], x, &mut c);
            let r = x * nd..(x + 1) * nd;
            if k == 0 {
                cur[r].copy_from_slice(&c);
                mins[x] = min_of(&c);
            } else {
                let p2 = p2_between(gray, y * width + x, yp * width + x, p);
                mins[x] = step(&prev[r.clone()], mins[x], &c, p.p1 as u8, p2, &mut cur[r], &mut pad);
            }
        }
    }
}

/// One row after the vertical paths: its costs, the two horizontal paths, S = U + D + both,
/// the winner-takes-all of the left image (texture and uniqueness tests, sub-pixel) and of
/// the right, and the left-right check into `lrow` (sgm::disparities_row).
#[inline(always)]
pub(super) fn finish_row_body(
    rows: &Rows<'_>,
    up: &[u8],
    down: &[u8],
    p: &SgmParams,
    scratch: &mut RowScratch,
    lrow: &mut [f32],
) {
    let nd = p.max_disparity;
    for (x, c) in scratch.costs.chunks_exact_mut(nd).enumerate() {
        costs_of(rows.cl, rows.crr, x, c);
    }
    horizontal_body(&scratch.costs, rows.gray, p, false, &mut scratch.h1);
    horizontal_body(&scratch.costs, rows.gray, p, true, &mut scratch.h2);
    for ((((s, &u), &d), &a), &b) in scratch.sum.iter_mut().zip(up).zip(down).zip(&scratch.h1).zip(&scratch.h2) {
        *s = u as u16 + d as u16 + a as u16 + b as u16;
    }
    best_left_body(&scratch.sum, rows.cl, rows.tex, p, &mut scratch.left_best);
    best_right_body(&scratch.sum, nd, &mut scratch.right_best);
    left_right_check(&scratch.left_best, &scratch.right_best, p, lrow);
}

/// A horizontal path of one row (left→right, or right→left with `backward`) into `out`.
#[inline(always)]
pub(super) fn horizontal_body(costs: &[u8], gray: &[u8], p: &SgmParams, backward: bool, out: &mut [u8]) {
    let nd = p.max_disparity;
    let width = gray.len();
    let mut m = 0u8;
    let mut pad = padding(nd);
    for k in 0..width {
        let x = if backward { width - 1 - k } else { k };
        let c = &costs[x * nd..(x + 1) * nd];
        if k == 0 {
            out[x * nd..(x + 1) * nd].copy_from_slice(c);
            m = min_of(c);
            continue;
        }
        let xp = if backward { x + 1 } else { x - 1 };
        let p2 = p2_between(gray, x, xp, p);
        // the previous pixel's values and this one's, borrowed apart
        let (prev, cur) = if backward {
            let (a, b) = out.split_at_mut(xp * nd);
            (&b[..nd], &mut a[x * nd..])
        } else {
            let (a, b) = out.split_at_mut(x * nd);
            (&a[xp * nd..], &mut b[..nd])
        };
        m = step(prev, m, c, p.p1 as u8, p2, cur, &mut pad);
    }
}
