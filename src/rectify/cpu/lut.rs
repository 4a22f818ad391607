//! The CPU backend's look-up table: per virtual pixel the offset of the top-left source
//! pixel and 11-bit fixed-point weights, so sampling is integer arithmetic with no
//! floor, no float conversion and two bounds checks per pixel. It reproduces
//! [`remap`](fn@super::remap) (the shader's twin) to ±1 grey level: weights are exact to
//! 2⁻¹² px.

use crate::io::image_io::Image8;
use crate::rectify::RectificationMap;
use rayon::prelude::*;

const FRAC_BITS: u32 = 11;
const ONE: u32 = 1 << FRAC_BITS;
const NONE: u32 = u32::MAX;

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
        // zeroed (calloc'd) tables, filled row by row: one write per entry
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
        offset.par_chunks_mut(w).zip(frac.par_chunks_mut(w)).zip(map.xy.par_chunks(w)).for_each(|((o, f), m)| {
            for ((o, f), &[mx, my]) in o.iter_mut().zip(f.iter_mut()).zip(m) {
                if !(mx >= 0.0 && my >= 0.0 && mx <= sw1 && my <= sh1) {
                    *o = NONE;
                    continue;
                }
                let (x0, fx) = split(mx, sw);
                let (y0, fy) = split(my, sh);
                *o = y0 * sw + x0;
                *f = [fx as u16, fy as u16];
            }
        });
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
        assert_eq!([src.width, src.height], [self.src_width, self.src_height], "source size differs from the LUT's");
        assert_eq!([out.width, out.height, out.channels], [self.width, self.height, src.channels], "output shape");
        match src.channels {
            1 => self.run::<1>(src, out),
            3 => self.run::<3>(src, out),
            _ => self.run::<4>(src, out),
        }
    }

    fn run<const CH: usize>(&self, src: &Image8, out: &mut Image8) {
        let w = self.width as usize;
        let stride = self.src_width as usize * CH;
        let data = &src.data[..];
        out.data.par_chunks_mut(w * CH).zip(self.offset.par_chunks(w).zip(self.frac.par_chunks(w))).for_each(
            |(row, (offs, fracs))| {
                for ((px, &o), &[fx, fy]) in row.chunks_exact_mut(CH).zip(offs).zip(fracs) {
                    if o == NONE {
                        px.fill(0);
                        continue;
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
            },
        );
    }
}
