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

/// The whole look-up table of one camera (rayon over rows). The same arithmetic as
/// [`rectify_map_pixel`], with the separable part of T_V⁻¹ computed once per column and
/// once per row.
pub fn rectify_map(camera: &Camera, rect: &VirtualStereo, side: Side) -> RectificationMap {
    let [w, h] = rect.size;
    let model = rect.model;
    let rotation = rect.rotation(side);
    let columns: Vec<Option<(f64, f64)>> =
        (0..w).map(|x| model.column_factors(rect.normalized(DVec2::new(x as f64, 0.0)).x)).collect();
    let mut xy = vec![[NO_SOURCE; 2]; (w * h) as usize];
    xy.par_chunks_mut(w as usize).enumerate().for_each(|(y, row)| {
        let Some(rf) = model.row_factors(rect.normalized(DVec2::new(0.0, y as f64)).y) else { return };
        for (out, cf) in row.iter_mut().zip(&columns) {
            let Some(cf) = *cf else { continue };
            let ray = rotation * model.ray_from_factors(cf, rf);
            if let Some(p) = camera.project(ray).filter(|p| camera.contains(*p)) {
                *out = [p.x as f32, p.y as f32];
            }
        }
    });
    RectificationMap { width: w, height: h, xy }
}
