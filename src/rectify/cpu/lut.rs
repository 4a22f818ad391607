//! The CPU backend's look-up table: per virtual pixel the offset of the top-left source
//! pixel and 11-bit fixed-point weights, so sampling is integer arithmetic with no
//! floor, no float conversion and two bounds checks per pixel. It reproduces
//! [`remap`](fn@super::remap) (the shader's twin) to ±1 grey level: weights are exact to
//! 2⁻¹² px. On x86-64 with AVX2 eight pixels are sampled at a time ([`RemapKernel`]), with
//! the same bytes as the portable kernel.

use crate::io::image_io::Image8;
use crate::rectify::RectificationMap;
use rayon::prelude::*;

const FRAC_BITS: u32 = 11;
const ONE: u32 = 1 << FRAC_BITS;
const NONE: u32 = u32::MAX;

/// The table is stored tile by tile: bands of `TILE_ROWS` rows, each band tiles of
/// `TILE_COLUMNS` columns left to right, each tile row by row. A tile's source texels stay in
/// the cache from one of its rows to the next, and the table is still read in order.
const TILE_ROWS: usize = 8;
const TILE_COLUMNS: usize = 64;

/// The row pieces of a band of `rows` rows of `width` pixels in table order: the index of
/// the piece's first entry in the band and its [row, first column, end column].
fn tiles(width: usize, rows: usize) -> impl Iterator<Item = (usize, [usize; 3])> {
    (0..width).step_by(TILE_COLUMNS).flat_map(move |x0| {
        let x1 = (x0 + TILE_COLUMNS).min(width);
        (0..rows).map(move |r| (x0 * rows + r * (x1 - x0), [r, x0, x1]))
    })
}

/// A fixed-point look-up table for one camera, bound to the source image size.
#[derive(Debug, Clone, PartialEq)]
pub struct CpuLut {
    pub width: u32,
    pub height: u32,
    pub src_width: u32,
    pub src_height: u32,
    /// Index of the top-left source pixel, or `u32::MAX` for no source.
    offset: Vec<u32>,
    /// (fx, fy) in units of 2⁻¹¹ px, 0..=2048.
    frac: Vec<[u16; 2]>,
}

impl CpuLut {
    /// Build from a float map for a source of `src_size` (at least 2×2).
    pub fn new(map: &RectificationMap, src_size: [u32; 2]) -> Self {
        let [sw, sh] = src_size;
        assert!(sw >= 2 && sh >= 2, "source images must be at least 2×2");
        // zeroed (calloc'd) tables, filled band by band in table order: one write per entry
        let mut offset = vec![0u32; map.xy.len()];
        let mut frac = vec![[0u16; 2]; map.xy.len()];
        let (sw1, sh1) = ((sw - 1) as f32, (sh - 1) as f32);
        // v ≥ 0 here, so truncation is floor (and needs no libm call)
        let split = |v: f32, n: u32| {
            let i = (v as u32).min(n - 2); // at v = n − 1: last cell, weight 1
            let q = ((v - i as f32) * ONE as f32 + 0.5) as u32;
            (i, q.min(ONE))
        };
        let w = map.width.max(1) as usize;
        let band = TILE_ROWS * w;
        offset.par_chunks_mut(band).zip(frac.par_chunks_mut(band)).zip(map.xy.par_chunks(band)).for_each(
            |((o, f), m)| {
                for (tile, [r, x0, x1]) in tiles(w, m.len() / w) {
                    for (k, &[mx, my]) in (tile..).zip(&m[r * w + x0..r * w + x1]) {
                        if !(mx >= 0.0 && my >= 0.0 && mx <= sw1 && my <= sh1) {
                            o[k] = NONE;
                            continue;
                        }
                        let (x0, fx) = split(mx, sw);
                        let (y0, fy) = split(my, sh);
                        o[k] = y0 * sw + x0;
                        f[k] = [fx as u16, fy as u16];
                    }
                }
            },
        );
        CpuLut { width: map.width, height: map.height, src_width: sw, src_height: sh, offset, frac }
    }

    /// Rectify `src` (1, 3 or 4 channels, of the size given at construction).
    pub fn remap(&self, src: &Image8) -> Image8 {
        let mut out = Image8::new(self.width, self.height, src.channels);
        self.remap_into(src, &mut out);
        out
    }

    /// Rectify into an existing image (no allocation per frame).
    pub fn remap_into(&self, src: &Image8, out: &mut Image8) {
        let done = self.remap_into_with(RemapKernel::detected(), src, out);
        debug_assert!(done.is_some());
    }

    /// Rectify into an existing image with the given kernel (`None` where this CPU does not
    /// run it). Every kernel gives the same bytes.
    pub fn remap_into_with(&self, kernel: RemapKernel, src: &Image8, out: &mut Image8) -> Option<()> {
        if !kernel.is_available() {
            return None;
        }
        assert_eq!([src.width, src.height], [self.src_width, self.src_height], "source size differs from the LUT's");
        assert_eq!([out.width, out.height, out.channels], [self.width, self.height, src.channels], "output shape");
        match src.channels {
            1 => self.run::<1>(kernel, src, out),
            3 => self.run::<3>(kernel, src, out),
            _ => self.run::<4>(kernel, src, out),
        }
        Some(())
    }

    fn run<const CH: usize>(&self, kernel: RemapKernel, src: &Image8, out: &mut Image8) {
        let w = self.width as usize;
        let stride = self.src_width as usize * CH;
        let data = &src.data[..];
        let band = TILE_ROWS * w;
        out.data.par_chunks_mut(band * CH).zip(self.offset.par_chunks(band).zip(self.frac.par_chunks(band))).for_each(
            |(rows, (offs, fracs))| {
                for (tile, [r, x0, x1]) in tiles(w, offs.len() / w) {
                    let n = x1 - x0;
                    // the band's entries from this piece on: what to prefetch for
                    let (next, fracs) = (&offs[tile..], &fracs[tile..tile + n]);
                    let row = &mut rows[(r * w + x0) * CH..(r * w + x1) * CH];
                    match kernel {
                        #[cfg(target_arch = "x86_64")]
                        // SAFETY: `is_available` checked AVX2 on this CPU (remap_into_with)
                        #[allow(unsafe_code)]
                        RemapKernel::Avx2 => unsafe { avx2::row::<CH>(data, stride, next, fracs, row) },
                        _ => row_portable::<CH>(data, stride, &next[..n], fracs, row),
                    }
                }
            },
        );
    }
}

/// The instruction sets the table's sampling is built for; all give the same bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum RemapKernel {
    /// One pixel at a time in plain integer arithmetic.
    Portable,
    /// Eight pixels at a time: AVX2 gathers of the four source texels, `vpmaddwd` for the
    /// horizontal blend (x86-64).
    Avx2,
}

impl RemapKernel {
    /// The fastest kernel this CPU runs.
    pub fn detected() -> RemapKernel {
        if RemapKernel::Avx2.is_available() {
            RemapKernel::Avx2
        } else {
            RemapKernel::Portable
        }
    }

    /// Whether this CPU runs the kernel.
    pub fn is_available(self) -> bool {
        match self {
            RemapKernel::Portable => true,
            #[cfg(target_arch = "x86_64")]
            RemapKernel::Avx2 => std::is_x86_feature_detected!("avx2"),
            #[cfg(not(target_arch = "x86_64"))]
            RemapKernel::Avx2 => false,
        }
    }

    /// Every kernel this CPU runs, the portable one first.
    pub fn available() -> Vec<RemapKernel> {
        [RemapKernel::Portable, RemapKernel::Avx2].into_iter().filter(|k| k.is_available()).collect()
    }
}

/// One output pixel from the table entry (`o`, `fx`, `fy`): the bilinear blend of the 2×2
/// source texels from `o`, rounded to nearest.
#[inline(always)]
fn pixel<const CH: usize>(data: &[u8], stride: usize, o: u32, [fx, fy]: [u16; 2], px: &mut [u8]) {
    if o == NONE {
        px.fill(0);
        return;
    }
    let i = o as usize * CH;
    let top = &data[i..i + 2 * CH];
    let bot = &data[i + stride..i + stride + 2 * CH];
    let (fx, fy) = (fx as u32, fy as u32);
    for c in 0..CH {
        let t = top[c] as u32 * (ONE - fx) + top[CH + c] as u32 * fx;
        let b = bot[c] as u32 * (ONE - fx) + bot[CH + c] as u32 * fx;
        px[c] = ((t * (ONE - fy) + b * fy + (1 << (2 * FRAC_BITS - 1))) >> (2 * FRAC_BITS)) as u8;
    }
}

fn row_portable<const CH: usize>(data: &[u8], stride: usize, offs: &[u32], fracs: &[[u16; 2]], row: &mut [u8]) {
    for ((px, &o), &f) in row.chunks_exact_mut(CH).zip(offs).zip(fracs) {
        pixel::<CH>(data, stride, o, f, px);
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    //! Eight output pixels per step. Per pixel, a gather fetches 4 (gray) or 8 bytes from
    //! the top-left texel, which hold the top-right one too, and one from a source row
    //! lower; bytes widen to 16-bit (left, right) pairs that `vpmaddwd` blends with
    //! (2048 − fx, fx) into 32-bit sums t and b, then (t·2048 + (b − t)·fy + 2²¹) >> 22,
    //! which equals the portable t·(2048 − fy) + b·fy form exactly (no sum leaves 31 bits).
    //! Eight entries whose reads would pass the end of the image, and the row's tail, go
    //! through the portable pixel.
    #![allow(unsafe_code)]
    use super::{pixel, FRAC_BITS, NONE, ONE};
    use std::arch::x86_64::*;

    /// How many table entries ahead [`row`] prefetches the source, in the band's table order
    /// (on into the tile's next rows): four rows of a tile, as far as a source read waits
    /// when other tenants load the memory (32, within the row only, was slower).
    const AHEAD: usize = 256;

    /// The largest table offset whose gathers stay inside `len` bytes: entry `o` reads 4
    /// (gray) or 8 bytes from byte CH·o and as many one source row lower.
    fn max_safe_offset<const CH: usize>(len: usize, stride: usize) -> Option<i32> {
        let read = if CH == 1 { 4 } else { 8 };
        let end = len.checked_sub(stride + read)?;
        (len < i32::MAX as usize).then_some((end / CH) as i32)
    }

    /// One piece of a tile's row: `fracs.len()` pixels, whose offsets are the first of
    /// `next` (the band's table from the piece on, what the prefetches look ahead into).
    ///
    /// # Safety
    /// The CPU runs AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn row<const CH: usize>(
        data: &[u8],
        stride: usize,
        next: &[u32],
        fracs: &[[u16; 2]],
        out: &mut [u8],
    ) {
        let n = fracs.len();
        let offs = &next[..n];
        let mut x = 0;
        if let Some(limit) = max_safe_offset::<CH>(data.len(), stride) {
            let base = data.as_ptr() as *const i32;
            let limit = _mm256_set1_epi32(limit);
            let all_ones = _mm256_set1_epi32(NONE as i32);
            let one = _mm256_set1_epi32(ONE as i32);
            let low16 = _mm256_set1_epi32(0xFFFF);
            let round = _mm256_set1_epi32(1 << (2 * FRAC_BITS - 1));
            let stride_v = _mm256_set1_epi32(stride as i32);
            while x + 8 <= n {
                // ask now for the source lines of the pixels AHEAD entries on in the band (a
                // fish-eye row's texels lie on a curve across the source, which the hardware
                // prefetcher does not follow); a prefetch reads nothing, so any address is sound
                if x + AHEAD + 8 <= next.len() {
                    for k in [x + AHEAD, x + AHEAD + 7] {
                        let o = next[k];
                        if o != NONE {
                            let p = data.as_ptr().wrapping_add(o as usize * CH) as *const i8;
                            _mm_prefetch::<_MM_HINT_T0>(p);
                            _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(stride));
                        }
                    }
                }
                let o: __m256i = bytemuck::cast(<[u32; 8]>::try_from(&offs[x..x + 8]).unwrap());
                let f: __m256i = bytemuck::cast(<[[u16; 2]; 8]>::try_from(&fracs[x..x + 8]).unwrap());
                let none = _mm256_cmpeq_epi32(o, all_ones);
                let o = _mm256_andnot_si256(none, o);
                let over = _mm256_cmpgt_epi32(o, limit);
                if _mm256_testz_si256(over, over) == 0 {
                    for k in x..x + 8 {
                        pixel::<CH>(data, stride, offs[k], fracs[k], &mut out[k * CH..(k + 1) * CH]);
                    }
                    x += 8;
                    continue;
                }
                let fx = _mm256_and_si256(f, low16);
                let fy = _mm256_srli_epi32::<16>(f);
                // (2048 − fx, fx) as i16 pairs
                let wx = _mm256_or_si256(_mm256_sub_epi32(one, fx), _mm256_slli_epi32::<16>(fx));
                let top = match CH {
                    1 => o,
                    3 => _mm256_add_epi32(o, _mm256_slli_epi32::<1>(o)),
                    _ => _mm256_slli_epi32::<2>(o),
                };
                let bot = _mm256_add_epi32(top, stride_v);
                // SAFETY (all gathers): every lane's offset is ≤ max_safe_offset, so each
                // 4-byte read lies inside `data`
                let result = if CH == 1 {
                    // bytes (l, r, ·, ·) → i16 (l, r)
                    let widen = _mm256_setr_epi8(
                        0, -1, 1, -1, 4, -1, 5, -1, 8, -1, 9, -1, 12, -1, 13, -1, 0, -1, 1, -1, 4, -1, 5, -1, 8, -1, 9,
                        -1, 12, -1, 13, -1,
                    );
                    let t = _mm256_madd_epi16(_mm256_shuffle_epi8(_mm256_i32gather_epi32::<1>(base, top), widen), wx);
                    let b = _mm256_madd_epi16(_mm256_shuffle_epi8(_mm256_i32gather_epi32::<1>(base, bot), widen), wx);
                    let v = blend_rows(t, b, fy, round);
                    let v = _mm256_andnot_si256(none, v);
                    // bytes 0, 4, 8, 12 of each half, then both halves' first words
                    let pick = _mm256_setr_epi8(
                        0, 4, 8, 12, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, 0, 4, 8, 12, -1, -1, -1, -1, -1,
                        -1, -1, -1, -1, -1, -1, -1,
                    );
                    let v = _mm256_shuffle_epi8(v, pick);
                    _mm256_permutevar8x32_epi32(v, _mm256_setr_epi32(0, 4, 1, 1, 1, 1, 1, 1))
                } else {
                    // 8 bytes from the top-left texel: both texels of a source row
                    let texels = |at: __m256i| {
                        let base = base as *const i64;
                        [
                            _mm256_i32gather_epi64::<1>(base, _mm256_castsi256_si128(at)),
                            _mm256_i32gather_epi64::<1>(base, _mm256_extracti128_si256::<1>(at)),
                        ]
                    };
                    // each half's first (second) pixel: its (left, right) i16 pair per channel
                    let (first, second) = (pairs_of::<CH, 0>(), pairs_of::<CH, 8>());
                    let (t, b) = (texels(top), texels(bot));
                    // pixels [0 | 2], [1 | 3], [4 | 6], [5 | 7]
                    let split = |g: [__m256i; 2]| {
                        [
                            _mm256_shuffle_epi8(g[0], first),
                            _mm256_shuffle_epi8(g[0], second),
                            _mm256_shuffle_epi8(g[1], first),
                            _mm256_shuffle_epi8(g[1], second),
                        ]
                    };
                    let (t, b) = (split(t), split(b));
                    let spread = |v: __m256i, k: usize| {
                        let [p, q] = [[0, 2], [1, 3], [4, 6], [5, 7]][k];
                        _mm256_permutevar8x32_epi32(v, _mm256_setr_epi32(p, p, p, p, q, q, q, q))
                    };
                    let v: [__m256i; 4] = std::array::from_fn(|k| {
                        let w = spread(wx, k);
                        blend_rows(_mm256_madd_epi16(t[k], w), _mm256_madd_epi16(b[k], w), spread(fy, k), round)
                    });
                    // pixels 0 1 4 5 | 2 3 6 7, 4 bytes each → in order
                    let v = _mm256_packus_epi16(_mm256_packs_epi32(v[0], v[1]), _mm256_packs_epi32(v[2], v[3]));
                    let v = _mm256_permutevar8x32_epi32(v, _mm256_setr_epi32(0, 1, 4, 5, 2, 3, 6, 7));
                    let v = _mm256_andnot_si256(none, v);
                    if CH == 3 {
                        let rgb = _mm256_setr_epi8(
                            0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1, 0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13,
                            14, -1, -1, -1, -1,
                        );
                        let v = _mm256_shuffle_epi8(v, rgb);
                        _mm256_permutevar8x32_epi32(v, _mm256_setr_epi32(0, 1, 2, 4, 5, 6, 3, 3))
                    } else {
                        v
                    }
                };
                let bytes: [u8; 32] = bytemuck::cast(result);
                out[x * CH..(x + 8) * CH].copy_from_slice(&bytes[..8 * CH]);
                x += 8;
            }
        }
        for k in x..n {
            pixel::<CH>(data, stride, offs[k], fracs[k], &mut out[k * CH..(k + 1) * CH]);
        }
    }

    /// The `vpshufb` control that turns the 8 bytes at byte `AT` of each half (a pixel's
    /// left and right texels, CH bytes each) into (left, right) i16 pairs, channel by
    /// channel (4 pairs; beyond CH zero).
    #[inline(always)]
    fn pairs_of<const CH: usize, const AT: i8>() -> __m256i {
        let mut c = [-1i8; 32];
        for half in [0, 16] {
            for ch in 0..CH.min(4) {
                c[half + 4 * ch] = AT + ch as i8;
                c[half + 4 * ch + 2] = AT + (CH + ch) as i8;
            }
        }
        bytemuck::cast(c)
    }

    /// (t·2048 + (b − t)·fy + 2²¹) >> 22 per 32-bit lane.
    #[inline(always)]
    fn blend_rows(t: __m256i, b: __m256i, fy: __m256i, round: __m256i) -> __m256i {
        // SAFETY: only called from `row`, which runs with AVX2 enabled
        unsafe {
            let v = _mm256_add_epi32(
                _mm256_slli_epi32::<{ FRAC_BITS as i32 }>(t),
                _mm256_mullo_epi32(_mm256_sub_epi32(b, t), fy),
            );
            _mm256_srli_epi32::<{ 2 * FRAC_BITS as i32 }>(_mm256_add_epi32(v, round))
        }
    }
}
