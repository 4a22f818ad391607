//! Hamming costs C(x, 0..D): from the census byte planes (downward sweep) or the u64 census
//! (cross paths).

use super::*;

/// The byte popcounts of the downward costs with AVX2's byte shuffle (LLVM does not
/// vectorise `u8::count_ones`): two 16-entry table look-ups per byte, 32 bytes at once.
/// The intrinsics are safe inside these `target_feature` functions; loads and stores go
/// through bytemuck (`__m256i` is `Pod`), so this needs no `unsafe` either.
#[cfg(target_arch = "x86_64")]
pub(super) mod avx2_costs {
    use super::*;
    use std::arch::x86_64::*;

    #[target_feature(enable = "avx2,popcnt")]
    pub(in crate::stereo::fast) fn costs_row(row: &DownwardRow<'_>, costs: &mut [u8]) {
        let costs_of = |r: &DownwardRow<'_>, x: usize, o: &mut [u8]| costs_avx2(r, x, o);
        costs_row_body(row, costs, costs_of)
    }

    #[inline]
    #[target_feature(enable = "avx2,popcnt")]
    fn load(v: &[u8]) -> __m256i {
        bytemuck::pod_read_unaligned(&v[..32])
    }

    /// [`costs_planar`], 32 disparities at a time, the rest as there.
    #[inline]
    #[target_feature(enable = "avx2,popcnt")]
    fn costs_avx2(row: &DownwardRow<'_>, x: usize, out: &mut [u8]) {
        let width = row.width;
        let (nd, stride, k) = (out.len(), width + out.len(), width - 1 - x);
        let table = _mm256_setr_epi8(
            0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4, 0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4,
        );
        let low = _mm256_set1_epi8(0x0f);
        let lefts: [__m256i; 6] = std::array::from_fn(|j| _mm256_set1_epi8(row.left[j * width + x] as i8));
        let whole = nd / 32 * 32;
        for c in (0..whole).step_by(32) {
            let mut acc = _mm256_setzero_si256();
            for (j, l) in lefts.iter().enumerate() {
                let v = _mm256_xor_si256(load(&row.right[j * stride + k + c..]), *l);
                let lo = _mm256_shuffle_epi8(table, _mm256_and_si256(v, low));
                let hi = _mm256_shuffle_epi8(table, _mm256_and_si256(_mm256_srli_epi16::<4>(v), low));
                acc = _mm256_add_epi8(acc, _mm256_add_epi8(lo, hi));
            }
            acc = _mm256_max_epu8(acc, load(&row.right[6 * stride + k + c..]));
            out[c..c + 32].copy_from_slice(bytemuck::bytes_of(&acc));
        }
        if whole < nd {
            costs_tail(row, x, whole, out);
        }
    }
}

/// The disparities `from..` of [`costs_planar`] (the rest after whole SIMD registers).
#[inline(always)]
pub(super) fn costs_tail(row: &DownwardRow<'_>, x: usize, from: usize, out: &mut [u8]) {
    let width = row.width;
    let (nd, stride, k) = (out.len(), width + out.len(), width - 1 - x);
    let rest = &mut out[from..];
    rest.fill(0);
    for j in 0..6 {
        let l = row.left[j * width + x];
        for (o, &b) in rest.iter_mut().zip(&row.right[j * stride + k + from..j * stride + k + nd]) {
            *o += (l ^ b).count_ones() as u8;
        }
    }
    for (o, &m) in rest.iter_mut().zip(&row.right[6 * stride + k + from..6 * stride + k + nd]) {
        *o = (*o).max(m);
    }
}

/// C(x, 0..D) from the planes (sgm::cost) where the left census is valid: the Hamming
/// distance, 48 where the right pixel is invalid or left of the image.
#[inline(always)]
pub(super) fn costs_planar(row: &DownwardRow<'_>, x: usize, out: &mut [u8]) {
    let width = row.width;
    let (nd, stride, k) = (out.len(), width + out.len(), width - 1 - x);
    out.fill(0);
    for j in 0..6 {
        let l = row.left[j * width + x];
        let r = &row.right[j * stride + k..j * stride + k + nd];
        for (o, &b) in out.iter_mut().zip(r) {
            *o += (l ^ b).count_ones() as u8;
        }
    }
    for (o, &m) in out.iter_mut().zip(&row.right[6 * stride + k..6 * stride + k + nd]) {
        *o = (*o).max(m);
    }
}

/// C(x, ·) of row y for every pixel (`costs_of_pixel`: [`costs_planar`] or its AVX2 twin),
/// 24 where the left census is invalid (paths cross it neutrally: sgm::cost).
#[inline(always)]
pub(super) fn costs_row_body(
    row: &DownwardRow<'_>,
    costs: &mut [u8],
    costs_of_pixel: impl Fn(&DownwardRow<'_>, usize, &mut [u8]),
) {
    let nd = costs.len() / row.width.max(1);
    for (x, c) in costs.chunks_exact_mut(nd).enumerate().take(row.width) {
        if row.left_ok[x] {
            costs_of_pixel(row, x, c);
        } else {
            c.fill(24);
        }
    }
}

/// C(x, d) of pixel x of a row (sgm::cost): Hamming distances of the census signatures, 24
/// where the left one is invalid, 48 where the right one is or lies left of the image.
/// `crr` is the right row reversed: cr[x − d] = crr[w − 1 − x + d], read forwards.
#[inline(always)]
pub(super) fn costs_of(cl: &[u64], crr: &[u64], x: usize, out: &mut [u8]) {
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
