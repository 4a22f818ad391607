//! CPU twin of `shaders/remap.wgsl`: bilinear interpolation of an 8-bit image at the
//! map's real pixels, 0 where there is no source. The arithmetic mirrors the shader
//! (f32, values in [0, 1], `pack4x8unorm` rounding), so both agree to ±1 grey level.

use crate::camera::Camera;
use crate::io::image_io::Image8;
use crate::rectify::{cpu::rectify_map_pixel, RectificationMap, VirtualStereo};
use crate::rig::Side;
use glam::DVec2;
use rayon::prelude::*;

/// Rectify `src` through a precomputed map (the look-up-table path).
pub fn remap(src: &Image8, map: &RectificationMap) -> Image8 {
    let mut out = Image8::new(map.width, map.height, src.channels);
    let ch = src.channels as usize;
    let w = map.width as usize;
    out.data.par_chunks_mut(w * ch).zip(map.xy.par_chunks(w)).for_each(|(row, map_row)| {
        for (px, m) in row.chunks_exact_mut(ch).zip(map_row) {
            sample_bilinear(src, m[0], m[1], px);
        }
    });
    out
}

/// Rectify `src` computing the map per pixel (no table in memory).
pub fn remap_on_the_fly(src: &Image8, camera: &Camera, rect: &VirtualStereo, side: Side) -> Image8 {
    let [w, h] = rect.size;
    let mut out = Image8::new(w, h, src.channels);
    let ch = src.channels as usize;
    out.data.par_chunks_mut(w as usize * ch).enumerate().for_each(|(y, row)| {
        for (x, px) in row.chunks_exact_mut(ch).enumerate() {
            let (mx, my) = match rectify_map_pixel(camera, rect, side, DVec2::new(x as f64, y as f64)) {
                Some(p) => (p.x as f32, p.y as f32),
                None => (-1.0, -1.0),
            };
            sample_bilinear(src, mx, my, px);
        }
    });
    out
}

/// Bilinear sample at real pixel (mx, my), as `bilinear` of the shader: clamp into the
/// image, use the last cell at the right/bottom edge, zeros where mx < 0 (no source).
#[inline]
pub fn sample_bilinear(src: &Image8, mx: f32, my: f32, out: &mut [u8]) {
    if mx.is_nan() || mx < 0.0 {
        out.fill(0);
        return;
    }
    let (w, h) = (src.width as usize, src.height as usize);
    let hi = [(w - 1) as f32, (h - 1) as f32];
    let q = [mx.clamp(0.0, hi[0]), my.clamp(0.0, hi[1])];
    let p0 = [q[0].floor().min(hi[0] - 1.0), q[1].floor().min(hi[1] - 1.0)];
    let (fx, fy) = (q[0] - p0[0], q[1] - p0[1]);
    let (x0, y0) = (p0[0] as usize, p0[1] as usize);
    let ch = src.channels as usize;
    let d = &src.data;
    let i00 = (y0 * w + x0) * ch;
    let (i10, i01, i11) = (i00 + ch, i00 + w * ch, i00 + w * ch + ch);
    const INV: f32 = 1.0 / 255.0;
    for (c, o) in out.iter_mut().enumerate() {
        let a = d[i00 + c] as f32 * INV;
        let b = d[i10 + c] as f32 * INV;
        let cc = d[i01 + c] as f32 * INV;
        let dd = d[i11 + c] as f32 * INV;
        let top = a + (b - a) * fx;
        let bottom = cc + (dd - cc) * fx;
        let v = top + (bottom - top) * fy;
        *o = (0.5 + 255.0 * v.clamp(0.0, 1.0)) as u8;
    }
}
