//! The downward sweep's two row kernels for D = 32·K disparities (K = 1..=4) written with
//! AVX2 intrinsics, each pixel's K registers held in registers: the same arithmetic as
//! [`downward_paths_body`] and [`downward_finish_body`] (bit for bit: tests/stereo.rs), with
//! a third of their instructions. The generic bodies spent most of theirs on what is not
//! lane arithmetic — slice bounds, loop set-up per disparity loop, spills — and the
//! horizontal paths went through memory: a pixel read its predecessor one byte beside
//! where that was just stored, which no store can forward. Here the → and ← predecessors
//! stay in registers, their d ± 1 neighbours made by two lane shifts each; the u16 sums
//! are widened in registers; the left winner, the uniqueness test and the right winners
//! share one packed (S << bits | d) per lane.
//!
//! Only for the fast path's own parameters ([`takes`]): D a multiple of 32 up to 128, and
//! the winners in u16 lanes ([`narrow_shift`]); anything else runs the generic bodies. The
//! rows split between the threads differently (↙ in the producer, whose row also starts
//! with its P2 values in vector loops; module docs of `fast`), so producer and consumer
//! always come from the same set.

use super::*;
use std::arch::x86_64::*;

/// Whether these kernels take `p` (D = 32·K with K ≤ 4, S and d in one u16).
pub(super) fn takes(p: &SgmParams) -> bool {
    p.max_disparity.is_multiple_of(32) && (32..=128).contains(&p.max_disparity) && narrow_shift(p).is_some()
}

/// The byte popcount a set of kernels is compiled with: AVX2's two table look-ups, or
/// AVX-512 BITALG's one instruction (on 256-bit registers: VL).
macro_rules! row_kernels {
    ($module:ident, $features:literal, $popcount:ident) => {
        pub(super) mod $module {
            use super::super::*;
            use super::{
                hmin, hmin16, hmin_lanes, pair_sums, shift_down, shift_up, step_along, step_regs, $popcount, Penalties,
                AHEAD, NEAR, NEAR_CENTRE,
            };
            use std::arch::x86_64::*;

            /// [`costs_row_body`] for D = 32·K.
            #[target_feature(enable = $features)]
            pub(in super::super) fn costs_row<const K: usize>(row: &DownwardRow<'_>, costs: &mut [u8]) {
                let nd = 32 * K;
                let width = row.width;
                let stride = width + nd;
                let right: [&[u8]; 7] = std::array::from_fn(|j| &row.right[j * stride..(j + 1) * stride]);
                let left: [&[u8]; 6] = std::array::from_fn(|j| &row.left[j * width..(j + 1) * width]);
                for (x, cost_out) in costs.chunks_exact_mut(nd).enumerate().take(width) {
                    let mut c = [_mm256_set1_epi8(24); K];
                    if row.left_ok[x] {
                        let k = width - 1 - x;
                        let mut acc = [_mm256_setzero_si256(); K];
                        for (plane, left) in right.iter().zip(&left) {
                            let (r, l) = (&plane[k..k + nd], _mm256_set1_epi8(left[x] as i8));
                            for (i, acc) in acc.iter_mut().enumerate() {
                                let v = _mm256_xor_si256(load(&r[32 * i..]), l);
                                *acc = _mm256_add_epi8(*acc, $popcount(v));
                            }
                        }
                        let invalid = &right[6][k..k + nd];
                        for (i, c) in c.iter_mut().enumerate() {
                            *c = _mm256_max_epu8(acc[i], load(&invalid[32 * i..]));
                        }
                    }
                    for (i, &v) in c.iter().enumerate() {
                        store(&mut cost_out[32 * i..], v);
                    }
                }
            }

            /// [`downward_paths_body`] for D = 32·K.
            #[target_feature(enable = $features)]
            pub(in super::super) fn producer<const K: usize>(
                row: &DownwardRow<'_>,
                p: &SgmParams,
                paths: &mut PathRow,
                costs: &[u8],
                partial: &mut [u16],
                stream: bool,
            ) {
                // lengths known at compile time, so that the loads below need no bounds checks
                let nd = 32 * K;
                let slot = nd + 2;
                debug_assert_eq!(p.max_disparity, nd);
                let (width, y) = (row.width, row.y);
                let p1 = _mm256_set1_epi8(p.p1 as i8);
                let penalties = Penalties::new(p);
                let here = &row.gray[y * width..(y + 1) * width];
                let above = &row.gray[y.saturating_sub(1) * width..][..width];
                // P2 of the row's four predecessors, in vector loops (outside the image: any)
                penalties.row(here, above, &mut paths.penalties);
                // the paths of row y − 1 become row y's in place, left to right: ↓ reads the
                // slot it writes, ↙ the next one (not yet written), ↘ the one before, which
                // is read into registers before this pixel overwrites it
                let [down, down_right, down_left] = &mut paths.paths;
                let [down_min, down_right_min, down_left_min] = &mut paths.mins;
                let mut above_left =
                    ([_mm256_setzero_si256(); K], [_mm256_setzero_si256(); K], [_mm256_setzero_si256(); K], 0u8);
                let mut forward = [_mm256_setzero_si256(); K];
                let mut forward_min = _mm256_setzero_si256();
                let outputs = costs
                    .chunks_exact(nd)
                    .zip(partial.chunks_exact_mut(nd))
                    .zip(down.chunks_exact_mut(slot).zip(down_right.chunks_exact_mut(slot)))
                    .zip(down_min.iter_mut().zip(down_right_min.iter_mut()))
                    .zip(&paths.penalties)
                    .take(width);
                for (
                    x,
                    (
                        (((cost_row, partial_out), (down_out, down_right_out)), (down_m, down_right_m)),
                        &[p2_down, p2_down_right, p2_down_left, p2_forward],
                    ),
                ) in outputs.enumerate()
                {
                    // C(x, ·), made with the row's census (costs_row)
                    let c: [__m256i; K] = std::array::from_fn(|i| load(&cost_row[32 * i..]));
                    // ↓ and ↘ from the row above (step_across)
                    let (d, dm) = if y == 0 { (c, hmin(&c)) } else { step_slot(down_out, *down_m, &c, p1, p2_down) };
                    let this_above = if y == 0 { above_left } else { load_slot::<K>(down_right_out, *down_right_m) };
                    let (dr, drm) = if y == 0 || x == 0 {
                        (c, hmin(&c))
                    } else {
                        let (lo, mid, hi, m) = &above_left;
                        step_regs(lo, mid, hi, *m, &c, p1, p2_down_right)
                    };
                    above_left = this_above;
                    let (down_left_out, next) = down_left[x * slot..].split_at_mut(slot);
                    let (dl, dlm) = if y == 0 || x + 1 == width {
                        (c, hmin(&c))
                    } else {
                        step_slot(&next[..slot], down_left_min[x + 1], &c, p1, p2_down_left)
                    };
                    for i in 0..K {
                        store(&mut down_out[1 + 32 * i..], d[i]);
                        store(&mut down_right_out[1 + 32 * i..], dr[i]);
                        store(&mut down_left_out[1 + 32 * i..], dl[i]);
                    }
                    (*down_m, *down_right_m, down_left_min[x]) = (dm, drm, dlm);
                    // → from the previous pixel, in registers
                    (forward, forward_min) = if x == 0 {
                        (c, hmin_lanes(&c))
                    } else {
                        let (lo, hi) = (shift_up(&forward), shift_down(&forward));
                        step_along([&lo, &forward, &hi], forward_min, &c, p1, p2_forward)
                    };
                    // the four paths' sum as u16 in the interleaved order of [`PARTIAL_ORDER`]:
                    // two paths' bytes side by side, each pair added by one multiply-add
                    for i in 0..K {
                        let [a0, a1] = pair_sums(d[i], dr[i]);
                        let [b0, b1] = pair_sums(dl[i], forward[i]);
                        let (s0, s1) = (_mm256_add_epi16(a0, b0), _mm256_add_epi16(a1, b1));
                        if stream {
                            stream16(&mut partial_out[32 * i..], s0);
                            stream16(&mut partial_out[32 * i + 16..], s1);
                        } else {
                            store16(&mut partial_out[32 * i..], s0);
                            store16(&mut partial_out[32 * i + 16..], s1);
                        }
                    }
                }
                if stream {
                    // the streamed sums are seen by the consumer before the row's hand-over
                    _mm_sfence();
                }
            }

            /// [`downward_finish_body`] for D = 32·K.
            #[target_feature(enable = $features)]
            pub(in super::super) fn consumer<const K: usize>(
                row: &FinishRow<'_>,
                costs: &[u8],
                partial: &mut [u16],
                p: &SgmParams,
                scratch: &mut FinishScratch,
                lrow: &mut [f32],
            ) {
                let nd = p.max_disparity;
                debug_assert_eq!(nd, 32 * K);
                let width = row.gray.len();
                let bits = narrow_shift(p).expect("takes() checked it");
                let shift = _mm_cvtsi32_si128(bits as i32);
                let p1 = _mm256_set1_epi8(p.p1 as i8);
                let index: [[__m256i; 2]; K] =
                    std::array::from_fn(|i| [0, 1].map(|h| load16(&INDEX[32 * i + 16 * h..])));
                scratch.right_narrow.fill(u16::MAX);
                // P2 towards the pixel on the right, in a vector loop (the last one: any)
                let backward_p2 = &mut scratch.backward_p2[..width];
                Penalties::new(p).towards_right(row.gray, backward_p2);
                let zero = _mm256_setzero_si256();
                let mut backward = [_mm256_setzero_si256(); K];
                let mut backward_min = _mm256_setzero_si256();
                for x in (0..width).rev() {
                    if x >= AHEAD {
                        let q = (x - AHEAD) * nd;
                        _mm_prefetch::<_MM_HINT_T0>(partial[q..].as_ptr() as *const i8);
                        _mm_prefetch::<_MM_HINT_T0>(partial[q + nd - 1..].as_ptr() as *const i8);
                        _mm_prefetch::<_MM_HINT_T0>(costs[q..].as_ptr() as *const i8);
                        _mm_prefetch::<_MM_HINT_T0>(costs[q + nd - 1..].as_ptr() as *const i8);
                    }
                    let cost_row = &costs[x * nd..(x + 1) * nd];
                    let mut c = [_mm256_setzero_si256(); K];
                    for (i, c) in c.iter_mut().enumerate() {
                        *c = load(&cost_row[32 * i..]);
                    }
                    // ← from the pixel on the right, in registers
                    (backward, backward_min) = if x == width - 1 {
                        (c, hmin_lanes(&c))
                    } else {
                        let (lo, hi) = (shift_up(&backward), shift_down(&backward));
                        step_along([&lo, &backward, &hi], backward_min, &c, p1, backward_p2[x])
                    };
                    // S, and (S << bits | d)
                    let part = &partial[x * nd..(x + 1) * nd];
                    let mut sum = [[_mm256_setzero_si256(); 2]; K];
                    let mut packed = [[_mm256_setzero_si256(); 2]; K];
                    for i in 0..K {
                        // in the producer's interleaved order, then back to d = 0..16, 16..32
                        let b = [_mm256_unpacklo_epi8(backward[i], zero), _mm256_unpackhi_epi8(backward[i], zero)];
                        let s0 = _mm256_add_epi16(load16(&part[32 * i..]), b[0]);
                        let s1 = _mm256_add_epi16(load16(&part[32 * i + 16..]), b[1]);
                        sum[i] = [_mm256_permute2x128_si256::<0x20>(s0, s1), _mm256_permute2x128_si256::<0x31>(s0, s1)];
                        for h in 0..2 {
                            packed[i][h] = _mm256_or_si256(_mm256_sll_epi16(sum[i][h], shift), index[i][h]);
                        }
                    }
                    let textured = row.left_ok[x] && row.tex[x];
                    if x + 1 < nd {
                        // fewer than D disparities inside the image: as the generic body
                        let n = x + 1;
                        let s = &mut scratch.sum[..nd];
                        for i in 0..K {
                            store16(&mut s[32 * i..], sum[i][0]);
                            store16(&mut s[32 * i + 16..], sum[i][1]);
                        }
                        let k = (x % SPREAD) * (width + nd) + width - 1 - x;
                        let sum = &mut s[..n];
                        for (b, (&v, &d)) in scratch.right_narrow[k..k + n].iter_mut().zip(sum.iter().zip(&INDEX[..n]))
                        {
                            *b = (*b).min(v << bits | d);
                        }
                        scratch.left_best[x] = if textured { best_of_narrow(sum, bits, p) } else { (0, f32::INFINITY) };
                        continue;
                    }
                    // the right winners: a minimum over the run from width − 1 − x
                    let k = (x % SPREAD) * (width + nd) + width - 1 - x;
                    let right = &mut scratch.right_narrow[k..k + nd];
                    for i in 0..K {
                        for h in 0..2 {
                            let r = &mut right[32 * i + 16 * h..];
                            store16(r, _mm256_min_epu16(load16(r), packed[i][h]));
                        }
                    }
                    scratch.left_best[x] = if textured {
                        best_packed(&packed, &sum, bits, p, &mut scratch.sum)
                    } else {
                        (0, f32::INFINITY)
                    };
                }
                merge_right_narrow(scratch, width, nd, bits);
                left_right_check(&scratch.left_best, &scratch.right_best, p, lrow);
            }

            /// [`best_of_narrow`] of a pixel with all D disparities, from its packed lanes.
            #[inline]
            #[target_feature(enable = $features)]
            fn best_packed<const K: usize>(
                packed: &[[__m256i; 2]; K],
                sum: &[[__m256i; 2]; K],
                bits: u32,
                p: &SgmParams,
                spill: &mut [u16],
            ) -> (u16, f32) {
                let nd = 32 * K;
                let mut least = packed[0][0];
                for (i, v) in packed.iter().enumerate() {
                    for (h, &v) in v.iter().enumerate() {
                        if i + h > 0 {
                            least = _mm256_min_epu16(least, v);
                        }
                    }
                }
                let packed_min = hmin16(least);
                let (best, bd) = (packed_min >> bits, (packed_min & ((1 << bits) - 1)) as usize);
                if p.uniqueness > 0 {
                    // the minimum with bd − 1..=bd + 1 set aside (all ones there: NEAR)
                    let near = &NEAR[NEAR_CENTRE - bd..][..nd];
                    let mut second = _mm256_set1_epi16(-1);
                    for (i, v) in packed.iter().enumerate() {
                        for h in 0..2 {
                            let v = _mm256_or_si256(v[h], load16(&near[32 * i + 16 * h..]));
                            second = _mm256_min_epu16(second, v);
                        }
                    }
                    let second = hmin16(second) >> bits;
                    let has_second = bd >= 2 || bd + 2 < nd;
                    if has_second && 100 * (second as u32) < (100 + p.uniqueness as u32) * (best as u32) {
                        return (bd as u16, f32::INFINITY);
                    }
                }
                for (i, s) in sum.iter().enumerate() {
                    store16(&mut spill[32 * i..], s[0]);
                    store16(&mut spill[32 * i + 16..], s[1]);
                }
                (bd as u16, crate::stereo::cpu::sgm::subpixel(&spill[..nd], bd))
            }

            #[inline]
            #[target_feature(enable = $features)]
            fn load(v: &[u8]) -> __m256i {
                bytemuck::pod_read_unaligned(&v[..32])
            }

            #[inline]
            #[target_feature(enable = $features)]
            fn load16(v: &[u16]) -> __m256i {
                bytemuck::pod_read_unaligned(bytemuck::cast_slice(&v[..16]))
            }

            #[inline]
            #[target_feature(enable = $features)]
            fn store(v: &mut [u8], a: __m256i) {
                v[..32].copy_from_slice(bytemuck::bytes_of(&a));
            }

            #[inline]
            #[target_feature(enable = $features)]
            fn store16(v: &mut [u16], a: __m256i) {
                bytemuck::cast_slice_mut::<u16, u8>(&mut v[..16]).copy_from_slice(bytemuck::bytes_of(&a));
            }

            /// [`store16`] past the caches (a streaming store: [`Handover::Streamed`]), where
            /// `v` starts at a 32-byte boundary (else a plain store).
            #[inline]
            #[target_feature(enable = $features)]
            #[allow(unsafe_code)]
            fn stream16(v: &mut [u16], a: __m256i) {
                let v = &mut v[..16];
                if (v.as_ptr() as usize).is_multiple_of(32) {
                    // SAFETY: 32 writable bytes at a 32-byte boundary (just checked)
                    unsafe { _mm256_stream_si256(v.as_mut_ptr() as *mut __m256i, a) }
                } else {
                    store16(v, a)
                }
            }

            /// A padded slot (n + 2 bytes, 255 at both ends) in registers at d − 1, d, d + 1,
            /// with its minimum `m`.
            #[inline]
            #[target_feature(enable = $features)]
            #[allow(clippy::type_complexity)]
            fn load_slot<const K: usize>(s: &[u8], m: u8) -> ([__m256i; K], [__m256i; K], [__m256i; K], u8) {
                let s = &s[..32 * K + 2];
                (
                    std::array::from_fn(|i| load(&s[32 * i..])),
                    std::array::from_fn(|i| load(&s[32 * i + 1..])),
                    std::array::from_fn(|i| load(&s[32 * i + 2..])),
                    m,
                )
            }

            /// A step from a padded slot of the row above (n + 2 bytes, 255 at both ends).
            #[inline]
            #[target_feature(enable = $features)]
            fn step_slot<const K: usize>(s: &[u8], m: u8, c: &[__m256i; K], p1: __m256i, p2: u8) -> ([__m256i; K], u8) {
                let s = &s[..32 * K + 2];
                let (mut lo, mut mid, mut hi) =
                    ([_mm256_setzero_si256(); K], [_mm256_setzero_si256(); K], [_mm256_setzero_si256(); K]);
                for i in 0..K {
                    lo[i] = load(&s[32 * i..]);
                    mid[i] = load(&s[32 * i + 1..]);
                    hi[i] = load(&s[32 * i + 2..]);
                }
                step_regs(&lo, &mid, &hi, m, c, p1, p2)
            }
        }
    };
}

/// A kernel's instance for K = D / 32 from the set `bitalg` picks.
macro_rules! by_k {
    ($bitalg:expr, $p:expr, $kernel:ident($($arg:expr),*)) => {
        match ($bitalg, $p.max_disparity / 32) {
            (false, 1) => unsafe { avx2::$kernel::<1>($($arg),*) },
            (false, 2) => unsafe { avx2::$kernel::<2>($($arg),*) },
            (false, 3) => unsafe { avx2::$kernel::<3>($($arg),*) },
            (false, 4) => unsafe { avx2::$kernel::<4>($($arg),*) },
            (true, 1) => unsafe { bitalg::$kernel::<1>($($arg),*) },
            (true, 2) => unsafe { bitalg::$kernel::<2>($($arg),*) },
            (true, 3) => unsafe { bitalg::$kernel::<3>($($arg),*) },
            (true, 4) => unsafe { bitalg::$kernel::<4>($($arg),*) },
            _ => unreachable!("takes() allows D = 32·K, K ≤ 4"),
        }
    };
}

/// [`costs_row_body`] in registers; `bitalg`: with AVX-512 BITALG's popcount.
///
/// # Safety
/// The CPU has AVX2 and POPCNT, and with `bitalg` AVX-512 F, BW, VL and BITALG.
#[allow(unsafe_code)]
pub(super) unsafe fn costs_row(bitalg: bool, row: &DownwardRow<'_>, p: &SgmParams, costs: &mut [u8]) {
    by_k!(bitalg, p, costs_row(row, costs))
}

/// [`downward_paths_body`] in registers; `bitalg` as for [`costs_row`].
///
/// # Safety
/// As for [`costs_row`].
#[allow(unsafe_code, clippy::too_many_arguments)]
pub(super) unsafe fn producer(
    bitalg: bool,
    row: &DownwardRow<'_>,
    p: &SgmParams,
    paths: &mut PathRow,
    costs: &[u8],
    partial: &mut [u16],
    stream: bool,
) {
    by_k!(bitalg, p, producer(row, p, paths, costs, partial, stream))
}

/// [`downward_finish_body`] in registers; `bitalg` as for [`costs_row`].
///
/// # Safety
/// As for [`costs_row`].
#[allow(unsafe_code)]
pub(super) unsafe fn consumer(
    bitalg: bool,
    row: &FinishRow<'_>,
    costs: &[u8],
    partial: &mut [u16],
    p: &SgmParams,
    scratch: &mut FinishScratch,
    lrow: &mut [f32],
) {
    by_k!(bitalg, p, consumer(row, costs, partial, p, scratch, lrow))
}

/// All ones at NEAR_CENTRE − 1..=NEAR_CENTRE + 1, else 0: lanes d of
/// `NEAR[NEAR_CENTRE − bd..]` are all ones where |d − bd| ≤ 1 (the uniqueness test's
/// neighbours of the winner bd, for bd < D ≤ 128).
static NEAR: [u16; 2 * NEAR_CENTRE] = {
    let mut near = [0; 2 * NEAR_CENTRE];
    near[NEAR_CENTRE - 1] = u16::MAX;
    near[NEAR_CENTRE] = u16::MAX;
    near[NEAR_CENTRE + 1] = u16::MAX;
    near
};
const NEAR_CENTRE: usize = 128;

/// How many pixels ahead the consumer prefetches its costs and sums (the other core wrote
/// them; module docs of `fast`).
const AHEAD: usize = 8;

/// P2 between two neighbours as sgm::p2_for gives it (a byte: [`supports`]).
#[derive(Clone, Copy)]
struct Penalties {
    flat: u8,
    edge: u8,
}

impl Penalties {
    fn new(p: &SgmParams) -> Self {
        // sgm::p2_for of a flat pair and of an edge
        let (a, b) = (p2_for(&[0, 0], 0, 1, p.p1, p.p2), p2_for(&[0, 255], 0, 1, p.p1, p.p2));
        Penalties { flat: a as u8, edge: b as u8 }
    }

    #[inline(always)]
    fn between(self, a: u8, b: u8) -> u8 {
        if a.abs_diff(b) as u32 > crate::stereo::cpu::sgm::P2_EDGE {
            self.edge
        } else {
            self.flat
        }
    }

    /// P2 of each pixel of a row towards its right neighbour (the ← path's predecessor);
    /// the last pixel's is not used.
    #[inline(always)]
    fn towards_right(self, here: &[u8], out: &mut [u8]) {
        for (o, w) in out.iter_mut().zip(here.windows(2)) {
            *o = self.between(w[0], w[1]);
        }
    }

    /// P2 of each pixel of a row towards ↓ ↘ ↙ → (above[x], above[x − 1], above[x + 1],
    /// here[x − 1]); where a predecessor leaves the image the value is not used.
    #[inline(always)]
    fn row(self, here: &[u8], above: &[u8], out: &mut [[u8; 4]]) {
        let w = here.len();
        if w == 0 {
            return;
        }
        for (o, (&a, &b)) in out.iter_mut().zip(here.iter().zip(above)) {
            o[0] = self.between(a, b);
        }
        for (o, (&a, &b)) in out[1..].iter_mut().zip(here[1..].iter().zip(&above[..w - 1])) {
            o[1] = self.between(a, b);
        }
        for (o, (&a, &b)) in out[..w - 1].iter_mut().zip(here[..w - 1].iter().zip(&above[1..])) {
            o[2] = self.between(a, b);
        }
        for (o, (&a, &b)) in out[1..].iter_mut().zip(here[1..].iter().zip(&here[..w - 1])) {
            o[3] = self.between(a, b);
        }
    }
}

/// The byte popcount with AVX2: two 16-entry table look-ups per byte.
#[inline]
#[target_feature(enable = "avx2,popcnt")]
fn popcount_avx2(v: __m256i) -> __m256i {
    let table = _mm256_setr_epi8(
        0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4, 0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4,
    );
    let low = _mm256_set1_epi8(0x0f);
    let lo = _mm256_shuffle_epi8(table, _mm256_and_si256(v, low));
    let hi = _mm256_shuffle_epi8(table, _mm256_and_si256(_mm256_srli_epi16::<4>(v), low));
    _mm256_add_epi8(lo, hi)
}

/// The byte popcount of AVX-512 BITALG.
#[inline]
#[target_feature(enable = "avx2,popcnt,avx512f,avx512bw,avx512vl,avx512bitalg")]
fn popcount_bitalg(v: __m256i) -> __m256i {
    _mm256_popcnt_epi8(v)
}

row_kernels!(avx2, "avx2,popcnt", popcount_avx2);
row_kernels!(bitalg, "avx2,popcnt,avx512f,avx512bw,avx512vl,avx512bitalg", popcount_bitalg);

/// One path step on registers (sgm::step): out = C + min(mid, lo + P1, hi + P1, m + P2) − m
/// with lo, mid, hi the predecessor at d − 1, d, d + 1 (255 outside); its minimum.
#[inline]
#[target_feature(enable = "avx2")]
fn step_regs<const K: usize>(
    lo: &[__m256i; K],
    mid: &[__m256i; K],
    hi: &[__m256i; K],
    m: u8,
    c: &[__m256i; K],
    p1: __m256i,
    p2: u8,
) -> ([__m256i; K], u8) {
    let out = step_lanes([lo, mid, hi], _mm256_set1_epi8(m as i8), c, p1, p2);
    (out, hmin(&out))
}

/// A step along a row (→, ←) from the predecessor (its d − 1, d, d + 1 as for [`step_regs`]),
/// the minimum kept in every lane from one pixel to the next: it never goes through a general
/// register, which shortens the chain from pixel to pixel (the same bytes).
#[inline]
#[target_feature(enable = "avx2")]
fn step_along<const K: usize>(at: Neighbours<K>, m: __m256i, c: &[__m256i; K], p1: __m256i, p2: u8) -> Step<K> {
    let out = step_lanes(at, m, c, p1, p2);
    (out, hmin_lanes(&out))
}

/// A predecessor at d − 1, d, d + 1.
type Neighbours<'a, const K: usize> = [&'a [__m256i; K]; 3];

/// A step's bytes and their minimum in every lane.
type Step<const K: usize> = ([__m256i; K], __m256i);

/// The bytes of a path step, the predecessor's minimum m in every lane.
#[inline]
#[target_feature(enable = "avx2")]
fn step_lanes<const K: usize>(at: Neighbours<K>, m: __m256i, c: &[__m256i; K], p1: __m256i, p2: u8) -> [__m256i; K] {
    let [lo, mid, hi] = at;
    // m + P2 wrapping, as the scalar step's u8 arithmetic
    let jump = _mm256_add_epi8(m, _mm256_set1_epi8(p2 as i8));
    let mut out = [_mm256_setzero_si256(); K];
    for (i, out) in out.iter_mut().enumerate() {
        let best = _mm256_min_epu8(
            _mm256_min_epu8(mid[i], jump),
            // min(lo + P1, hi + P1) as min(lo, hi) + P1: a saturating add keeps the order
            _mm256_adds_epu8(_mm256_min_epu8(lo[i], hi[i]), p1),
        );
        *out = _mm256_add_epi8(c[i], _mm256_sub_epi8(best, m));
    }
    out
}

/// The smallest byte of K registers.
#[inline]
#[target_feature(enable = "avx2")]
fn hmin<const K: usize>(v: &[__m256i; K]) -> u8 {
    _mm_cvtsi128_si32(hmin_low(v)) as u8
}

/// [`hmin`] in every byte lane.
#[inline]
#[target_feature(enable = "avx2")]
fn hmin_lanes<const K: usize>(v: &[__m256i; K]) -> __m256i {
    _mm256_broadcastb_epi8(hmin_low(v))
}

/// The smallest byte of K registers in the low byte (the u16 lane 0 of `_mm_minpos_epu16`).
#[inline]
#[target_feature(enable = "avx2")]
fn hmin_low<const K: usize>(v: &[__m256i; K]) -> __m128i {
    let mut a = v[0];
    for &b in &v[1..] {
        a = _mm256_min_epu8(a, b);
    }
    let x = _mm_min_epu8(_mm256_castsi256_si128(a), _mm256_extracti128_si256::<1>(a));
    // each u16 the smaller of its bytes, its high byte 0; then the u16 minimum
    let x = _mm_min_epu8(x, _mm_srli_epi16::<8>(x));
    _mm_minpos_epu16(x)
}

/// The smallest u16 of a register.
#[inline]
#[target_feature(enable = "avx2")]
fn hmin16(v: __m256i) -> u16 {
    let x = _mm_min_epu16(_mm256_castsi256_si128(v), _mm256_extracti128_si256::<1>(v));
    _mm_cvtsi128_si32(_mm_minpos_epu16(x)) as u16
}

/// The K registers' bytes moved one disparity up: lane d holds d − 1, lane 0 255.
#[inline]
#[target_feature(enable = "avx2")]
fn shift_up<const K: usize>(a: &[__m256i; K]) -> [__m256i; K] {
    let mut out = [_mm256_setzero_si256(); K];
    for (i, out) in out.iter_mut().enumerate() {
        let below = if i == 0 { _mm256_set1_epi8(-1) } else { a[i - 1] };
        // [below's high half, a's low half], then per 128-bit lane one byte in from it
        let t = _mm256_permute2x128_si256::<0x03>(a[i], below);
        *out = _mm256_alignr_epi8::<15>(a[i], t);
    }
    out
}

/// The K registers' bytes moved one disparity down: lane d holds d + 1, the last 255.
#[inline]
#[target_feature(enable = "avx2")]
fn shift_down<const K: usize>(a: &[__m256i; K]) -> [__m256i; K] {
    let mut out = [_mm256_setzero_si256(); K];
    for (i, out) in out.iter_mut().enumerate() {
        let next = if i + 1 == K { _mm256_set1_epi8(-1) } else { a[i + 1] };
        // [a's high half, next's low half]
        let t = _mm256_permute2x128_si256::<0x21>(a[i], next);
        *out = _mm256_alignr_epi8::<1>(t, a[i]);
    }
    out
}

/// The order of the u16 sums that the producer leaves in `partial` for each 32 disparities:
/// entry j of the first 16 holds d = j for j < 8 and 8 + j above (0..8, 16..24), of the
/// second 16 d = 8..16, 24..32 — the order of AVX2's in-lane byte unpacks, which widen
/// without crossing 128-bit lanes; the consumer restores 0..32 with two lane permutes.
#[cfg_attr(not(test), allow(dead_code))]
const PARTIAL_ORDER: [usize; 32] = {
    let mut order = [0; 32];
    let mut j = 0;
    while j < 32 {
        let (h, k) = (j / 16, j % 16);
        order[j] = 8 * h + if k < 8 { k } else { k + 8 };
        j += 1;
    }
    order
};

/// a + b per byte lane as u16, in [`PARTIAL_ORDER`]: the two registers' bytes interleaved,
/// each pair added by a multiply-add with ones (≤ 510: no saturation).
#[inline]
#[target_feature(enable = "avx2")]
fn pair_sums(a: __m256i, b: __m256i) -> [__m256i; 2] {
    let ones = _mm256_set1_epi8(1);
    [_mm256_maddubs_epi16(_mm256_unpacklo_epi8(a, b), ones), _mm256_maddubs_epi16(_mm256_unpackhi_epi8(a, b), ones)]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The producer's pair sums land in PARTIAL_ORDER, and the consumer's two permutes
    /// (and its unpacks of the ← path with zero) give 0..32 back.
    #[test]
    #[allow(unsafe_code)]
    fn pair_sums_follow_the_partial_order_and_the_permutes_undo_it() {
        if !is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 on this CPU: the register kernels do not run here");
            return;
        }
        let a: [u8; 32] = std::array::from_fn(|d| 200 + d as u8);
        let b: [u8; 32] = std::array::from_fn(|d| 3 * d as u8 + 1);
        let (va, vb) = (bytemuck::pod_read_unaligned(&a), bytemuck::pod_read_unaligned(&b));
        // SAFETY: AVX2 was detected above
        let (sums, zero_padded, natural) = unsafe { sums_both_ways(va, vb) };
        for (j, &d) in PARTIAL_ORDER.iter().enumerate() {
            assert_eq!(sums[j], a[d] as u16 + b[d] as u16, "lane {j}");
            assert_eq!(zero_padded[j], a[d] as u16, "lane {j}");
        }
        for d in 0..32 {
            assert_eq!(natural[d], a[d] as u16 + b[d] as u16, "d {d}");
        }
        let mut seen = PARTIAL_ORDER;
        seen.sort_unstable();
        assert_eq!(seen, std::array::from_fn(|d| d));
    }

    #[target_feature(enable = "avx2")]
    fn sums_both_ways(a: __m256i, b: __m256i) -> ([u16; 32], [u16; 32], [u16; 32]) {
        let [s0, s1] = pair_sums(a, b);
        let zero = _mm256_setzero_si256();
        let (z0, z1) = (_mm256_unpacklo_epi8(a, zero), _mm256_unpackhi_epi8(a, zero));
        let (n0, n1) = (_mm256_permute2x128_si256::<0x20>(s0, s1), _mm256_permute2x128_si256::<0x31>(s0, s1));
        let lanes = |x: __m256i, y: __m256i| -> [u16; 32] { bytemuck::cast([x, y]) };
        (lanes(s0, s1), lanes(z0, z1), lanes(n0, n1))
    }
}
