//! The fast CPU matcher: the reference twin's method (census 7×7, Hamming costs, SGM along
//! 4 paths, winner takes all, parabola sub-pixel, left-right check, texture and uniqueness
//! tests, speckle filter — `census.rs`, `sgm.rs`)
//! restructured for speed, with the same result bit for bit (tests/stereo.rs compares the
//! disparity maps).
//!
//! What changed, and why it is still exact:
//! * Path costs are bytes. L(p, d) ≤ C + P2' ≤ 48 + P2' and min_d L ≤ 48, so with
//!   48 + max(P2, P1 + 1) ≤ 255 ([`supports`]) no value leaves a byte; P1 additions saturate,
//!   which cannot change a minimum taken with m + P2' ≤ 255. Bytes give 32 disparities per
//!   AVX2 instruction (16 with SSE2): the disparity loops are written as plain slice loops
//!   without branches, which LLVM vectorises.
//! * No cost volume and no summed volume: the two vertical paths are byte volumes
//!   (w·h·D each, computed at once on two threads), their costs computed on the way
//!   (popcounts are cheaper than the memory traffic of a cost volume); then each row, in
//!   parallel, recomputes its costs, runs the two horizontal paths, sums S in a row buffer
//!   and takes both winner-takes-alls and the left-right check. Peak ≈ 2·w·h·D bytes:
//!   183 MB for 1184×1206×64, what the reference's S volume alone takes (u16).
//! * Tried and measured on 2 cores (1184×1206, 64 disparities): one volume with per-row
//!   joins across strips (the pool's wake-ups cost more than the rows' work, 440 ms), the
//!   same with sequential rows (370 ms, but rows do not scale with cores), four byte volumes
//!   (420 ms, memory-bound); this layout 370–400 ms and it scales with cores.
//! * Instruction sets: on x86-64 the kernels are compiled twice, for AVX2 + POPCNT (chosen
//!   at run time by `is_x86_feature_detected!`) and for the baseline (SSE2); other targets
//!   use the portable build. The crate's only `unsafe` is the call of an AVX2 build after
//!   that check (a `#[target_feature]` function is unsafe to call from code without it);
//!   no SIMD crate is needed, as LLVM vectorises the byte loops for either set.
#![allow(clippy::needless_range_loop)]

use super::census::INVALID;
use super::sgm::{p2_for, SgmParams};
use rayon::prelude::*;

/// Whether the fast path takes `p` (byte path costs): 48 + max(P2, P1 + 1) ≤ 255.
pub fn supports(p: &SgmParams) -> bool {
    48 + p.p2.max(p.p1.saturating_add(1)) as u32 <= 255 && p.max_disparity >= 1
}

/// Left disparities (x_L − x_R, ∞ unknown) of a gray pair with its source masks: equal bit
/// for bit to `sgm::disparities(&sgm::aggregate(census(left), census(right), …)).0`.
/// `None` where [`supports`] refuses `p` (the caller then runs the reference). One-shot:
/// a real-time caller keeps a [`FastMatcher`], whose buffers are allocated once.
pub fn disparities(
    left: (&[u8], &[bool]),
    right: (&[u8], &[bool]),
    width: usize,
    height: usize,
    p: &SgmParams,
) -> Option<Vec<f32>> {
    let mut m = FastMatcher::new(width, height, p)?;
    m.run(left, right);
    Some(std::mem::take(&mut m.disparity))
}

/// The fast CPU matcher for `width × height` pairs with its buffers (2·w·h·D bytes for
/// the two vertical paths + 29·w·h bytes), allocated once: per frame only row scratch
/// (≈ 6·w·D bytes per thread) is allocated.
pub struct FastMatcher {
    width: usize,
    height: usize,
    p: SgmParams,
    cl: Vec<u64>,
    cr: Vec<u64>,
    /// The right census with each row reversed: C(x, d) reads it forwards from w − 1 − x.
    crr: Vec<u64>,
    tex: Vec<bool>,
    /// The bottom→top and top→bottom paths, [y][x][d].
    up: Vec<u8>,
    down: Vec<u8>,
    disparity: Vec<f32>,
}

impl FastMatcher {
    /// `None` where [`supports`] refuses `p`.
    pub fn new(width: usize, height: usize, p: &SgmParams) -> Option<Self> {
        if !supports(p) {
            return None;
        }
        let volume = width * height * p.max_disparity;
        // written once here (not calloc'ed), so that no frame touches a fresh page: the
        // kernel's page clearing cost as much as a whole path
        Some(FastMatcher {
            width,
            height,
            p: *p,
            cl: vec![INVALID; width * height],
            cr: vec![INVALID; width * height],
            crr: vec![INVALID; width * height],
            tex: vec![true; width * height],
            up: vec![1; volume],
            down: vec![1; volume],
            disparity: vec![f32::INFINITY; width * height],
        })
    }

    /// Match a gray pair with its source masks (false: no source); the left disparities,
    /// x_L − x_R, ∞ where unknown. An error where the sizes are not the matcher's.
    pub fn match_gray(&mut self, left: (&[u8], &[bool]), right: (&[u8], &[bool])) -> crate::Result<&[f32]> {
        let n = self.width * self.height;
        for (g, v) in [left, right] {
            if g.len() != n || v.len() != n {
                return Err(crate::Error::InvalidArgument {
                    name: "image".into(),
                    message: format!("{} pixels, the matcher was made for {}×{}", g.len(), self.width, self.height),
                });
            }
        }
        self.run(left, right);
        Ok(&self.disparity)
    }

    fn run(&mut self, left: (&[u8], &[bool]), right: (&[u8], &[bool])) {
        let isa = Isa::current();
        let (width, height, p) = (self.width, self.height, self.p);
        let nd = p.max_disparity;
        let gray = left.0;
        let census = |(gray, valid): (&[u8], &[bool]), out: &mut [u64]| {
            out.fill(INVALID);
            if width >= 7 && height >= 7 {
                out.par_chunks_mut(width).enumerate().skip(3).take(height - 6).for_each(|(y, row)| {
                    isa.census_row(gray, valid, width, y, row);
                });
            }
        };
        let (cl, cr, tex) = (&mut self.cl, &mut self.cr, &mut self.tex);
        rayon::join(
            || rayon::join(|| census(left, cl), || census(right, cr)),
            || super::sgm::textured_into(gray, width, height, p.texture_threshold, tex),
        );
        for (rev, row) in self.crr.chunks_exact_mut(width).zip(self.cr.chunks_exact(width)) {
            for (a, &b) in rev.iter_mut().zip(row.iter().rev()) {
                *a = b;
            }
        }
        let (cl, crr, tex) = (&self.cl, &self.crr, &self.tex);
        // the two vertical paths at once, each over the whole image
        let (up, down) = (&mut self.up, &mut self.down);
        rayon::join(
            || isa.vertical(cl, crr, gray, width, height, &p, true, up),
            || isa.vertical(cl, crr, gray, width, height, &p, false, down),
        );
        // then by rows: costs, the two horizontal paths, S, both winner-takes-alls and the
        // left-right check
        let (up, down) = (&self.up, &self.down);
        let plane = width * nd;
        self.disparity.par_chunks_mut(width).enumerate().for_each_init(
            || RowScratch::new(width, nd),
            |scratch, (y, lrow)| {
                let (r, v) = (y * width..(y + 1) * width, y * plane..(y + 1) * plane);
                let rows = Rows { cl: &cl[r.clone()], crr: &crr[r.clone()], tex: &tex[r.clone()], gray: &gray[r] };
                isa.finish_row(&rows, &up[v.clone()], &down[v], &p, scratch, lrow);
            },
        );
        super::sgm::refine_on_intensities(gray, right.0, width, height, p.refine_radius, &mut self.disparity);
        super::sgm::filter_speckles(&mut self.disparity, width, height, p.speckle_size, p.speckle_range);
    }
}

/// One row of the inputs.
struct Rows<'a> {
    cl: &'a [u64],
    crr: &'a [u64],
    tex: &'a [bool],
    gray: &'a [u8],
}

/// A thread's buffers for [`finish_row_body`].
struct RowScratch {
    costs: Vec<u8>,
    h1: Vec<u8>,
    h2: Vec<u8>,
    sum: Vec<u16>,
    left_best: Vec<(u16, f32)>,
    right_best: Vec<u32>,
}

impl RowScratch {
    fn new(width: usize, nd: usize) -> Self {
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

/// The instruction set a parallel body runs with.
#[derive(Clone, Copy)]
enum Isa {
    #[cfg(target_arch = "x86_64")]
    Avx2,
    Portable,
}

impl Isa {
    #[inline(always)]
    fn current() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("popcnt") {
                return Isa::Avx2;
            }
        }
        Isa::Portable
    }
}

/// Each kernel once as a generic body, then an AVX2 and a portable entry point.
macro_rules! kernels {
    ($($name:ident($($arg:ident: $ty:ty),*) -> $ret:ty = $body:ident;)*) => {
        impl Isa {
            $(
                #[inline(always)]
                #[allow(clippy::too_many_arguments)]
                fn $name(self, $($arg: $ty),*) -> $ret {
                    match self {
                        #[cfg(target_arch = "x86_64")]
                        // SAFETY: Isa::Avx2 is only made after is_x86_feature_detected! found
                        // AVX2 and POPCNT (Isa::current).
                        #[allow(unsafe_code)]
                        Isa::Avx2 => unsafe { avx2::$name($($arg),*) },
                        Isa::Portable => $body($($arg),*),
                    }
                }
            )*
        }
        #[cfg(target_arch = "x86_64")]
        mod avx2 {
            use super::*;
            $(
                #[target_feature(enable = "avx2,popcnt")]
                #[allow(clippy::too_many_arguments)]
                pub(super) fn $name($($arg: $ty),*) -> $ret {
                    $body($($arg),*)
                }
            )*
        }
    };
}

kernels! {
    census_row(gray: &[u8], valid: &[bool], width: usize, y: usize, row: &mut [u64]) -> () = census_row_body;
    vertical(cl: &[u64], crr: &[u64], gray: &[u8], width: usize, height: usize, p: &SgmParams, upward: bool, out: &mut [u8]) -> () = vertical_body;
    finish_row(rows: &Rows<'_>, up: &[u8], down: &[u8], p: &SgmParams, scratch: &mut RowScratch, lrow: &mut [f32]) -> () = finish_row_body;
}

/// Row y (3 ≤ y < height − 3) of census::census, each of the 48 comparisons across the row.
#[inline(always)]
fn census_row_body(gray: &[u8], valid: &[bool], width: usize, y: usize, row: &mut [u64]) {
    let n = width - 6;
    let mut bits = vec![0u64; n];
    let mut ok = vec![true; n];
    let centre = &gray[y * width + 3..y * width + 3 + n];
    for dy in 0..7 {
        for dx in 0..7 {
            if dx == 3 && dy == 3 {
                continue;
            }
            let start = (y + dy - 3) * width + dx;
            let (src, val) = (&gray[start..start + n], &valid[start..start + n]);
            for i in 0..n {
                bits[i] = (bits[i] << 1) | u64::from(src[i] < centre[i]);
                ok[i] &= val[i];
            }
        }
    }
    for i in 0..n {
        if ok[i] {
            row[3 + i] = bits[i];
        }
    }
}

/// C(x, d) of pixel x of a row (sgm::cost): Hamming distances of the census signatures, 24
/// where the left one is invalid, 48 where the right one is or lies left of the image.
/// `crr` is the right row reversed: cr[x − d] = crr[w − 1 − x + d], read forwards.
#[inline(always)]
fn costs_of(cl: &[u64], crr: &[u64], x: usize, out: &mut [u8]) {
    let c = cl[x];
    if c == INVALID {
        out.fill(24);
        return;
    }
    let n = out.len().min(x + 1);
    let k = crr.len() - 1 - x;
    for (o, &r) in out[..n].iter_mut().zip(&crr[k..k + n]) {
        let v = (c ^ r).count_ones() as u8;
        *o = if r == INVALID { 48 } else { v };
    }
    out[n..].fill(48);
}

#[inline(always)]
fn min_of(v: &[u8]) -> u8 {
    v.iter().fold(u8::MAX, |a, &b| a.min(b))
}

/// A vertical path over the whole image (bottom→top with `upward`, else top→bottom) into
/// `out` ([y][x][d]), its costs computed on the way.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn vertical_body(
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
fn finish_row_body(rows: &Rows<'_>, up: &[u8], down: &[u8], p: &SgmParams, scratch: &mut RowScratch, lrow: &mut [f32]) {
    let nd = p.max_disparity;
    let width = rows.gray.len();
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
    for (x, (&(bd, d), l)) in scratch.left_best.iter().zip(lrow.iter_mut()).enumerate() {
        *l = f32::INFINITY;
        if !d.is_finite() {
            continue;
        }
        // d_R at x_R = x − bd, kept at width − 1 − x_R
        let r = scratch.right_best[width - 1 - (x - bd as usize)];
        if r != u32::MAX && ((r & 0xffff) as f32 - bd as f32).abs() <= p.lr_tolerance {
            *l = d;
        }
    }
}

/// A horizontal path of one row (left→right, or right→left with `backward`) into `out`.
#[inline(always)]
fn horizontal_body(costs: &[u8], gray: &[u8], p: &SgmParams, backward: bool, out: &mut [u8]) {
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

/// Per pixel of the row: (first argmin of S over 0..min(D, x + 1), its sub-pixel
/// disparity), the disparity ∞ where the census is invalid or the texture or uniqueness
/// test refuses it (sgm::disparities_row before the left-right check).
#[inline(always)]
fn best_left_body(sum: &[u16], cl: &[u64], tex: &[bool], p: &SgmParams, out: &mut [(u16, f32)]) {
    let nd = p.max_disparity;
    for (x, o) in out.iter_mut().enumerate() {
        *o = (0, f32::INFINITY);
        if cl[x] == INVALID || !tex[x] {
            continue;
        }
        let costs = &sum[x * nd..x * nd + nd.min(x + 1)];
        // (S, d) packed: the smallest is the first minimum
        let packed = costs.iter().enumerate().fold(u32::MAX, |a, (d, &v)| a.min((v as u32) << 16 | d as u32));
        let (best, bd) = ((packed >> 16) as u16, (packed & 0xffff) as usize);
        if p.uniqueness > 0 {
            let lo = costs[..bd.saturating_sub(1)].iter().fold(u16::MAX, |a, &b| a.min(b));
            let hi = costs.get(bd + 2..).map_or(u16::MAX, |r| r.iter().fold(u16::MAX, |a, &b| a.min(b)));
            let second = lo.min(hi);
            let has_second = bd >= 2 || bd + 2 < costs.len();
            if has_second && 100 * (second as u32) < (100 + p.uniqueness as u32) * (best as u32) {
                continue;
            }
        }
        *o = (bd as u16, super::sgm::subpixel(costs, bd));
    }
}

/// d_R(x_R) = first argmin over d of S(x_R + d, d) for the whole row, as (S << 16 | d) at
/// index width − 1 − x_R: pixel x updates the contiguous run from width − 1 − x, and the
/// packed minimum is the first minimum; u32::MAX where none.
#[inline(always)]
fn best_right_body(sum: &[u16], nd: usize, best: &mut [u32]) {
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

/// One path step (sgm::step in bytes): out = C + min(prev, prev∓1 + P1, m + P2) − m, with m
/// the minimum of `prev`; returns the minimum of `out`. `pad` (n + 2 bytes, 255 at both
/// ends, see [`padding`]) takes a copy of `prev`, so that every d runs the same
/// branch-free lanes: 255 + P1 saturates to 255 ≥ m + P2, which the minimum ignores.
#[inline(always)]
fn step(prev: &[u8], m: u8, c: &[u8], p1: u8, p2: u8, out: &mut [u8], pad: &mut [u8]) -> u8 {
    let n = c.len();
    pad[1..n + 1].copy_from_slice(prev);
    let jump = m.wrapping_add(p2);
    let mut least = u8::MAX;
    let (lo, mid, hi) = (&pad[..n], &pad[1..n + 1], &pad[2..n + 2]);
    for (((o, &c), (&a, &b)), &h) in out[..n].iter_mut().zip(&c[..n]).zip(lo.iter().zip(mid)).zip(hi) {
        let best = b.min(jump).min(a.saturating_add(p1)).min(h.saturating_add(p1));
        let v = c.wrapping_add(best.wrapping_sub(m));
        *o = v;
        least = least.min(v);
    }
    least
}

/// The scratch of [`step`] for `nd` disparities.
fn padding(nd: usize) -> Vec<u8> {
    vec![u8::MAX; nd + 2]
}

/// P2 between two pixels (sgm::p2_for), as a byte ([`supports`] bounds it).
#[inline(always)]
fn p2_between(gray: &[u8], a: usize, b: usize, p: &SgmParams) -> u8 {
    p2_for(gray, a, b, p.p1, p.p2) as u8
}
