//! CPU twin (f64) of `shaders/rectify_map.wgsl`: x' = T(R_{C,V} T_V⁻¹(x'_V)), eq 6.

use crate::camera::{Camera, ProjectionModel};
use crate::rectify::{RectificationMap, VirtualStereo, NO_SOURCE};
use crate::rig::Side;
use glam::{DVec2, DVec3};
use rayon::prelude::*;

/// Real pixel sampled by virtual pixel `px` of camera `side`; `None` where the ray has no
/// image in the real camera or it falls outside [0, w−1] × [0, h−1].
pub fn rectify_map_pixel(camera: &Camera, rect: &VirtualStereo, side: Side, px: DVec2) -> Option<DVec2> {
    let ray = rect.camera_ray(side, px)?;
    let p = camera.project(ray)?;
    camera.contains(p).then_some(p)
}

/// The whole look-up table of one camera (rayon over rows). The same arithmetic as
/// [`rectify_map_pixel`] up to rounding (≤ 1e-9 px, tests/epipolar.rs), arranged for speed:
/// T_V⁻¹ is separable, ray = a·R e_x + b·(c·R e_y + d·R e_z) with (a, b) from the column
/// and (c, d) from the row, so a pixel costs 6 multiply-adds for its ray; the rays are unit
/// by construction, and for rays in front of the camera (Z ≥ 0) the projection has closed
/// forms without branches, which the compiler vectorises. Rays behind the image plane and
/// the equidistant model take the reference [`Camera::project`].
pub fn rectify_map(camera: &Camera, rect: &VirtualStereo, side: Side) -> RectificationMap {
    let [w, h] = rect.size;
    let model = rect.model;
    let rotation = rect.rotation(side);
    let (mut col_a, mut col_b, mut col_ok) = (Vec::new(), Vec::new(), Vec::new());
    for x in 0..w {
        let cf = model.column_factors(rect.normalized(DVec2::new(x as f64, 0.0)).x);
        let (a, b) = cf.unwrap_or((0.0, 0.0));
        col_a.push(a);
        col_b.push(b);
        col_ok.push(cf.is_some());
    }
    let columns = Columns { a: &col_a, b: &col_b, ok: &col_ok };
    let mut xy = vec![[NO_SOURCE; 2]; (w * h) as usize];
    xy.par_chunks_mut(w as usize).enumerate().for_each(|(y, row)| {
        let Some((c, d)) = model.row_factors(rect.normalized(DVec2::new(0.0, y as f64)).y) else { return };
        let e = rotation.x_axis;
        let u = c * rotation.y_axis + d * rotation.z_axis;
        // perspective rays are normalised by ray_from_factors; the others are unit already
        let perspective = model == crate::RectificationModel::Perspective;
        map_row(camera, &columns, e, u, perspective, row);
    });
    RectificationMap { width: w, height: h, xy }
}

struct Columns<'a> {
    a: &'a [f64],
    b: &'a [f64],
    ok: &'a [bool],
}

/// r*/ρ of a unit ray with Z ≥ 0 without branches (the closed forms of the model files with
/// |X| = 1); `None` where the model needs the general path.
fn unit_scale(model: ProjectionModel) -> Option<fn(f64) -> f64> {
    match model {
        ProjectionModel::Equisolid => Some(|z| 1.0 / (2.0 * (1.0 + z)).sqrt()),
        ProjectionModel::Stereographic => Some(|z| 1.0 / (1.0 + z)),
        ProjectionModel::Orthogonal => Some(|_| 1.0),
        ProjectionModel::Perspective | ProjectionModel::Equidistant => None,
    }
}

fn map_row(camera: &Camera, cols: &Columns, e: DVec3, u: DVec3, normalise: bool, row: &mut [[f32; 2]]) {
    let general = |out: &mut [f32; 2], ray: DVec3| {
        if let Some(p) = camera.project(ray).filter(|p| camera.contains(*p)) {
            *out = [p.x as f32, p.y as f32];
        }
    };
    let Some(scale) = unit_scale(camera.model).filter(|_| !normalise) else {
        for (i, out) in row.iter_mut().enumerate() {
            if cols.ok[i] {
                let ray = cols.a[i] * e + cols.b[i] * u;
                general(out, if normalise { ray.normalize() } else { ray });
            }
        }
        return;
    };
    let d = camera.distortion;
    let (wmax, hmax) = (camera.image_size[0] as f64 - 1.0, camera.image_size[1] as f64 - 1.0);
    for ((out, (&a, &b)), &ok) in row.iter_mut().zip(cols.a.iter().zip(cols.b)).zip(cols.ok) {
        let ray = a * e + b * u;
        let s = scale(ray.z.max(0.0));
        let (x, y) = (s * ray.x, s * ray.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
        let xd = x * radial + 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y;
        let (px, py) = (camera.cx * xd + camera.xh, camera.cy * yd + camera.yh);
        let inside = px >= 0.0 && py >= 0.0 && px <= wmax && py <= hmax;
        *out = if ok && inside { [px as f32, py as f32] } else { [NO_SOURCE; 2] };
        // rays behind the image plane (fields of view > 180°): the reference path
        if ok && ray.z < 0.0 {
            *out = [NO_SOURCE; 2];
            general(out, ray);
        }
    }
}
