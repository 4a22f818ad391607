//! CPU twin (f64) of `shaders/rectify_map.wgsl`: x' = T(R_{C,V} T_V⁻¹(x'_V)), eq 6.

use crate::camera::Camera;
use crate::rectify::{RectificationMap, VirtualStereo, NO_SOURCE};
use crate::rig::Side;
use glam::DVec2;
use rayon::prelude::*;

/// Real pixel sampled by virtual pixel `px` of camera `side`; `None` where the ray has no
/// image in the real camera or it falls outside [0, w−1] × [0, h−1].
pub fn rectify_map_pixel(camera: &Camera, rect: &VirtualStereo, side: Side, px: DVec2) -> Option<DVec2> {
    let ray = rect.camera_ray(side, px)?;
    let p = camera.project(ray)?;
    camera.contains(p).then_some(p)
}

/// The whole look-up table of one camera (rayon over rows).
pub fn rectify_map(camera: &Camera, rect: &VirtualStereo, side: Side) -> RectificationMap {
    let [w, h] = rect.size;
    let mut xy = vec![[NO_SOURCE; 2]; (w * h) as usize];
    xy.par_chunks_mut(w as usize).enumerate().for_each(|(y, row)| {
        for (x, out) in row.iter_mut().enumerate() {
            if let Some(p) = rectify_map_pixel(camera, rect, side, DVec2::new(x as f64, y as f64)) {
                *out = [p.x as f32, p.y as f32];
            }
        }
    });
    RectificationMap { width: w, height: h, xy }
}
