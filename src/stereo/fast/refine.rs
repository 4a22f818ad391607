//! The intensity refinement (`sgm::refine_on_intensities`, bit for bit), with an AVX2 build.

use super::*;

/// sgm::refine_on_intensities, bit for bit: for the default 5×5 window with AVX2, two
/// window rows of 8 lanes per instruction; else the twin itself.
pub fn refine_on_intensities(left: &[u8], right: &[u8], width: usize, height: usize, radius: usize, d: &mut [f32]) {
    refine_with(Kernels::detected(), left, right, width, height, radius, d)
}

/// [`refine_on_intensities`] with the kernels of `isa`.
pub(super) fn refine_with(
    isa: Kernels,
    left: &[u8],
    right: &[u8],
    width: usize,
    height: usize,
    radius: usize,
    d: &mut [f32],
) {
    d.par_chunks_mut(width)
        .enumerate()
        .for_each(|(y, row)| refine_row(isa, left, right, (width, height), radius, y, row));
}

/// Row y of [`refine_with`].
pub(super) fn refine_row(
    isa: Kernels,
    left: &[u8],
    right: &[u8],
    (width, height): (usize, usize),
    radius: usize,
    y: usize,
    row: &mut [f32],
) {
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: a matcher only holds kernels this CPU runs (Kernels::is_available: AVX2)
        #[allow(unsafe_code)]
        Kernels::Avx2 | Kernels::Avx512Bitalg if radius == 2 => unsafe {
            avx2_refine::refine_row(left, right, width, height, y, row)
        },
        _ => crate::stereo::cpu::sgm::refine_row_on_intensities(left, right, width, height, radius, y, row),
    }
}

#[cfg(target_arch = "x86_64")]
pub(super) mod avx2_refine {
    use crate::stereo::cpu::sgm::{refine_window, refined, window_ssds};
    use std::arch::x86_64::*;

    /// Eight bytes of `v` (at least 8 long).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn eight(v: &[u8]) -> i64 {
        i64::from_le_bytes(v[..8].try_into().expect("8 bytes"))
    }

    /// Eight bytes of each of two rows as the i16 lanes of one register (row `a` low).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn two_rows(a: &[u8], b: &[u8]) -> __m256i {
        _mm256_cvtepu8_epi16(_mm_set_epi64x(eight(b), eight(a)))
    }

    /// Row y of sgm::refine_on_intensities for the 5×5 window: the SSDs at the three right
    /// shifts, two window rows per instruction (rows y − 2, y − 1 | y, y + 1, then y + 2
    /// alone in the low half).
    #[target_feature(enable = "avx2")]
    pub(in crate::stereo::fast) fn refine_row(
        left: &[u8],
        right: &[u8],
        width: usize,
        height: usize,
        y: usize,
        row: &mut [f32],
    ) {
        const R: usize = 2;
        // lanes 0..4 of each row; 5..7 are the next pixels'
        let five = _mm256_setr_epi16(-1, -1, -1, -1, -1, 0, 0, 0, -1, -1, -1, -1, -1, 0, 0, 0);
        let five_low = _mm256_setr_epi16(-1, -1, -1, -1, -1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0);
        if y < R || y + R >= height {
            return; // refine_window takes no pixel of these rows
        }
        // the window's rows, each `width` long: the loads below need one bounds check
        let (left_rows, right_rows) = (window_rows(left, width, y), window_rows(right, width, y));
        for (x, d) in row.iter_mut().enumerate() {
            let Some((k0, first)) = refine_window(width, height, R, x, y, *d) else {
                continue;
            };
            // 8-byte loads must stay in the row
            if x - R + 8 > width || first + 8 > width {
                *d = refined(k0, window_ssds(left, right, width, R, (x, y), first), *d);
                continue;
            }
            let (l, r) = (x - R, first);
            let mut acc = [_mm256_setzero_si256(); 3];
            for ((j, k), mask) in [(0, 1), (2, 3), (4, 4)].into_iter().zip([five, five, five_low]) {
                let a = two_rows(&left_rows[j][l..l + 8], &left_rows[k][l..l + 8]);
                let b = two_rows(&right_rows[j][r..r + 8], &right_rows[k][r..r + 8]);
                // right columns first + i + s for s = 0, 1, 2: shifts within each row's half
                let shifted = [b, _mm256_srli_si256::<2>(b), _mm256_srli_si256::<4>(b)];
                for (acc, b) in acc.iter_mut().zip(shifted) {
                    let e = _mm256_and_si256(_mm256_sub_epi16(a, b), mask);
                    *acc = _mm256_add_epi32(*acc, _mm256_madd_epi16(e, e));
                }
            }
            // [s0, s1, s2, s2] in each half, then the halves added
            let t = _mm256_hadd_epi32(acc[0], acc[1]);
            let u = _mm256_hadd_epi32(acc[2], acc[2]);
            let v = _mm256_hadd_epi32(t, u);
            let sums = _mm_add_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256::<1>(v));
            let [s0, s1, s2, _] = bytemuck::cast::<__m128i, [i32; 4]>(sums);
            *d = refined(k0, [s0, s1, s2], *d);
        }
    }

    /// Rows y − 2..=y + 2 of an image.
    fn window_rows(image: &[u8], width: usize, y: usize) -> [&[u8]; 5] {
        [0, 1, 2, 3, 4].map(|j| &image[(y + j - 2) * width..][..width])
    }
}
