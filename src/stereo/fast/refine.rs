//! The intensity refinement (`sgm::refine_on_intensities`, bit for bit), with an AVX2 build.

use super::*;

/// sgm::refine_on_intensities, bit for bit: for the default 5×5 window with AVX2, eight
/// pixels at a time where they share their whole disparity (else one pixel, two window
/// rows of 8 lanes per instruction); other windows the twin itself.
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

    /// Row y of sgm::refine_on_intensities for the 5×5 window. Eight pixels at a time where
    /// they share their whole disparity k0: a window's SSD is the sum of its five columns'
    /// SSDs over its rows, and the eight windows at one disparity cover 12 left columns t
    /// against right columns t − k0 − 1 + s (s = 0, 1, 2), so the 16-column block's squared
    /// differences are made once per row and disparity and the windows' sums are lane shifts
    /// of their column sums. Other pixels one at a time ([`pixel`]). The SSDs are exact
    /// integers either way: the same refined disparities bit for bit.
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
        if y < R || y + R >= height {
            return; // refine_window takes no pixel of these rows
        }
        // the window's rows, each `width` long: the loads below need one bounds check
        let (left_rows, right_rows) = (window_rows(left, width, y), window_rows(right, width, y));
        let mut x = 0;
        while x < row.len() {
            if let Some((top, below)) = close_disparities(width, height, y, x, row) {
                // lanes at top − 1 take the SSDs one shift further (top + 1, top, top − 1, top − 2)
                let ssds = if below == 0 {
                    block_ssds::<3>(&left_rows, &right_rows, x, top)
                } else {
                    let [c, b, a, beyond] = block_ssds::<4>(&left_rows, &right_rows, x, top);
                    let pick = |here: [i32; 8], next: [i32; 8]| -> [i32; 8] {
                        std::array::from_fn(|i| if below >> i & 1 == 1 { next[i] } else { here[i] })
                    };
                    [pick(c, b), pick(b, a), pick(a, beyond)]
                };
                let k0: [i32; 8] = std::array::from_fn(|i| top as i32 - (below >> i & 1) as i32);
                block_refined(k0, &ssds, &mut row[x..x + 8]);
                x += 8;
            } else {
                pixel(left, right, &left_rows, &right_rows, (width, height), (x, y), &mut row[x]);
                x += 1;
            }
        }
    }

    /// Where pixels x..x + 8 refine at whole disparities k0 ([`refine_window`]) of top or
    /// top − 1 and the 16-byte loads of [`block_ssds`] (four shifts where both occur) stay
    /// in the rows: top and the lanes at top − 1 (bit i for pixel x + i). The first pixel's
    /// window as [`refine_window`] finds it, the others' k0 = (d + 0.5) truncated (∞ and NaN
    /// give i32::MIN, never a k0 ≥ 0).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn close_disparities(width: usize, height: usize, y: usize, x: usize, row: &[f32]) -> Option<(usize, u8)> {
        const R: usize = 2;
        if x < R || x + 14 > width || x + 8 > row.len() {
            return None;
        }
        let (first, _) = refine_window(width, height, R, x, y, row[x])?;
        let first = i32::try_from(first).ok()?;
        let d: __m256 = bytemuck::pod_read_unaligned(bytemuck::cast_slice(&row[x..x + 8]));
        let k = _mm256_cvttps_epi32(_mm256_add_ps(d, _mm256_set1_ps(0.5)));
        let at = |v: i32| _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(k, _mm256_set1_epi32(v)))) as u8;
        let (same, above, below) = (at(first), at(first + 1), if first > 0 { at(first - 1) } else { 0 });
        // the lanes' k0 span at most two neighbours: top and top − 1
        let (top, lower) = match (same, above, below) {
            (0xff, _, _) => (first, 0),
            (_, 0, b) if same | b == 0xff => (first, b),
            (_, a, 0) if same | a == 0xff => (first + 1, same),
            _ => return None,
        };
        // the windows' right columns: x − 3 − top .. x − 3 − top + shifts − 1 + 16, so
        // every pixel's refine_window holds too (x + 7 + R < width, first ≥ 0, first + 7 ≤ width)
        let top = top as usize;
        let shifts = if lower == 0 { 3 } else { 4 };
        (x >= 3 + top && x + 12 + shifts <= width + top).then_some((top, lower))
    }

    /// [`refined`] of eight pixels with their k0, four at a time in f64 lanes: the same
    /// operations in the same order on the same values (IEEE division and the conversion
    /// to f32 round alike in lanes).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn block_refined(k0: [i32; 8], ssds: &[[i32; 8]; 3], d: &mut [f32]) {
        for h in 0..2 {
            let four = |v: &[i32; 8]| {
                _mm256_cvtepi32_pd(bytemuck::pod_read_unaligned::<__m128i>(bytemuck::cast_slice(&v[4 * h..4 * h + 4])))
            };
            let lanes = |s: usize| four(&ssds[s]);
            let (c, b, a) = (lanes(0), lanes(1), lanes(2));
            let denom = _mm256_add_pd(_mm256_sub_pd(a, _mm256_mul_pd(_mm256_set1_pd(2.0), b)), c);
            let minimum = _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GT_OQ>(denom, _mm256_setzero_pd()),
                _mm256_and_pd(_mm256_cmp_pd::<_CMP_LE_OQ>(b, a), _mm256_cmp_pd::<_CMP_LE_OQ>(b, c)),
            );
            let offset = _mm256_div_pd(_mm256_mul_pd(_mm256_set1_pd(0.5), _mm256_sub_pd(a, c)), denom);
            let v = _mm256_cvtpd_ps(_mm256_add_pd(four(&k0), offset));
            // the lanes' masks as four 32-bit ones (the low halves of the 64-bit ones), then
            // a blend: no branch per pixel on whether its SSDs form a minimum
            let take =
                _mm256_permutevar8x32_epi32(_mm256_castpd_si256(minimum), _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6));
            let out = &mut d[4 * h..4 * h + 4];
            let old: __m128 = bytemuck::pod_read_unaligned(bytemuck::cast_slice(out));
            let new = _mm_blendv_ps(old, v, _mm_castsi128_ps(_mm256_castsi256_si128(take)));
            out.copy_from_slice(&bytemuck::cast::<__m128, [f32; 4]>(new));
        }
    }

    /// Per disparity top + 1 − s (s = 0..S), the SSDs of the 5×5 windows of pixels x..x + 8.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn block_ssds<const S: usize>(
        left_rows: &[&[u8]; 5],
        right_rows: &[&[u8]; 5],
        x: usize,
        top: usize,
    ) -> [[i32; 8]; S] {
        let zero = _mm256_setzero_si256();
        let sixteen = |r: &[u8], at: usize| -> __m256i {
            _mm256_cvtepu8_epi16(bytemuck::pod_read_unaligned::<__m128i>(&r[at..at + 16]))
        };
        std::array::from_fn(|s| {
            // columns t = x − 2 + c, c = 0..16: u32 sums over the rows of (L − R)², in the
            // order the unpacks leave them (c 0..4, 8..12 | 4..8, 12..16)
            let (mut low, mut high) = (zero, zero);
            for (l, r) in left_rows.iter().zip(right_rows) {
                let e = _mm256_sub_epi16(sixteen(l, x - 2), sixteen(r, x - 3 - top + s));
                // e² ≤ 255² fits 16 bits unsigned
                let e2 = _mm256_mullo_epi16(e, e);
                low = _mm256_add_epi32(low, _mm256_unpacklo_epi16(e2, zero));
                high = _mm256_add_epi32(high, _mm256_unpackhi_epi16(e2, zero));
            }
            // columns 0..8 and 8..16 in order, then each window the sum of columns i..i + 5
            let a = _mm256_permute2x128_si256::<0x20>(low, high);
            let b = _mm256_permute2x128_si256::<0x31>(low, high);
            let four = _mm256_permute2x128_si256::<0x21>(a, b);
            let w = _mm256_add_epi32(
                _mm256_add_epi32(a, _mm256_alignr_epi8::<4>(four, a)),
                _mm256_add_epi32(_mm256_alignr_epi8::<8>(four, a), _mm256_alignr_epi8::<12>(four, a)),
            );
            bytemuck::cast(_mm256_add_epi32(w, four))
        })
    }

    /// One pixel of the row: the SSDs at the three right shifts, two window rows per
    /// instruction (rows y − 2, y − 1 | y, y + 1, then y + 2 alone in the low half).
    #[inline]
    #[target_feature(enable = "avx2")]
    fn pixel(
        left: &[u8],
        right: &[u8],
        left_rows: &[&[u8]; 5],
        right_rows: &[&[u8]; 5],
        (width, height): (usize, usize),
        (x, y): (usize, usize),
        d: &mut f32,
    ) {
        const R: usize = 2;
        // lanes 0..4 of each row; 5..7 are the next pixels'
        let five = _mm256_setr_epi16(-1, -1, -1, -1, -1, 0, 0, 0, -1, -1, -1, -1, -1, 0, 0, 0);
        let five_low = _mm256_setr_epi16(-1, -1, -1, -1, -1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0);
        let Some((k0, first)) = refine_window(width, height, R, x, y, *d) else {
            return;
        };
        // 8-byte loads must stay in the row
        if x - R + 8 > width || first + 8 > width {
            *d = refined(k0, window_ssds(left, right, width, R, (x, y), first), *d);
            return;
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

    /// Rows y − 2..=y + 2 of an image.
    fn window_rows(image: &[u8], width: usize, y: usize) -> [&[u8]; 5] {
        [0, 1, 2, 3, 4].map(|j| &image[(y + j - 2) * width..][..width])
    }
}
