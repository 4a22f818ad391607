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
/// [`rectify_map_pixel`] up to rounding (tests/cpu_backend.rs), arranged for speed: T_V⁻¹ is
/// separable, ray = a·R e_x + b·(c·R e_y + d·R e_z) with (a, b) from the column and (c, d)
/// from the row, so a pixel costs 6 multiply-adds for its ray; the rays are unit by
/// construction, and for rays in front of the camera (Z ≥ 0) every model has a branch-free
/// closed form (equidistant: a branch-free atan), which the compiler vectorises. Rays behind
/// the image plane take the reference [`Camera::project`].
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

/// r*/ρ of unit rays with Z ≥ 0 without branches (the closed forms of the model files with
/// |X| = 1, atan2 by [`atan_unit`] for equidistant), one monomorphised row loop per model.
fn map_row(camera: &Camera, cols: &Columns, e: DVec3, u: DVec3, normalise: bool, row: &mut [[f32; 2]]) {
    match camera.model {
        ProjectionModel::Equisolid => {
            map_row_with(camera, cols, e, u, normalise, row, |r| 1.0 / (2.0 * (1.0 + r.z)).sqrt())
        }
        ProjectionModel::Stereographic => map_row_with(camera, cols, e, u, normalise, row, |r| 1.0 / (1.0 + r.z)),
        ProjectionModel::Orthogonal => map_row_with(camera, cols, e, u, normalise, row, |_| 1.0),
        // z ≤ 1e-12 gives a pixel at infinity (or NaN), outside the image like the reference's None
        ProjectionModel::Perspective => map_row_with(camera, cols, e, u, normalise, row, |r| 1.0 / r.z),
        // the models of other tools: their closed forms, through the model's function
        ProjectionModel::Ucm | ProjectionModel::Eucm | ProjectionModel::Ds => {
            let (model, shape) = (camera.model, camera.shape);
            map_row_with(camera, cols, e, u, normalise, row, |r| {
                let rho = (r.x * r.x + r.y * r.y).sqrt();
                model.radial_scale(rho, r.z, 1.0, shape).unwrap_or(f64::NAN)
            })
        }
        ProjectionModel::Equidistant => map_row_with(camera, cols, e, u, normalise, row, |r| {
            let rho = (r.x * r.x + r.y * r.y).sqrt();
            // φ = atan2(ρ, z) for z ≥ 0 from the ratio of the smaller to the larger
            let (lo, hi) = (rho.min(r.z), rho.max(r.z));
            let a = atan_unit(if hi > 0.0 { lo / hi } else { 0.0 });
            let phi = if rho > r.z { std::f64::consts::FRAC_PI_2 - a } else { a };
            if rho > 0.0 {
                phi / rho
            } else {
                1.0
            }
        }),
    }
}

/// atan t for t in [0, 1] without branches (Cephes' atan: one reduction at tan 3π/8 − 1,
/// a rational function of degree 4/5; relative error ~1e-16). tests: rectify_map.rs.
pub(crate) fn atan_unit(t: f64) -> f64 {
    const P: [f64; 5] = [
        -8.750_608_600_031_904e-1,
        -1.615_753_718_733_365e1,
        -7.500_855_792_314_705e1,
        -1.228_866_684_490_136_2e2,
        -6.485_021_904_942_025e1,
    ];
    const Q: [f64; 5] = [
        2.485_846_490_142_306_3e1,
        1.650_270_098_316_988_6e2,
        4.328_810_604_912_903e2,
        4.853_903_996_359_137e2,
        1.945_506_571_482_614e2,
    ];
    const MOREBITS: f64 = 6.123_233_995_736_766e-17; // π/2 − f64(π/2)
    let reduce = t > 0.66;
    let x = if reduce { (t - 1.0) / (t + 1.0) } else { t };
    let base = if reduce { std::f64::consts::FRAC_PI_4 + 0.5 * MOREBITS } else { 0.0 };
    let z = x * x;
    let p = (((P[0] * z + P[1]) * z + P[2]) * z + P[3]) * z + P[4];
    let q = ((((z + Q[0]) * z + Q[1]) * z + Q[2]) * z + Q[3]) * z + Q[4];
    base + (x * z * p / q + x)
}

fn map_row_with(
    camera: &Camera,
    cols: &Columns,
    e: DVec3,
    u: DVec3,
    normalise: bool,
    row: &mut [[f32; 2]],
    scale: impl Fn(DVec3) -> f64,
) {
    let ray_of = |a: f64, b: f64| {
        let ray = a * e + b * u;
        // perspective virtual rays (x, y, 1) are normalised, as ray_from_factors does
        if normalise {
            ray / ray.length()
        } else {
            ray
        }
    };
    let d = camera.distortion;
    let (wmax, hmax) = (camera.image_size[0] as f64 - 1.0, camera.image_size[1] as f64 - 1.0);
    // the trusted field (Camera::max_angle): unit rays with z below cos φ_max have no image
    let cos_max = camera.cos_max_angle().unwrap_or(-2.0);
    let mut behind = false;
    for ((out, (&a, &b)), &ok) in row.iter_mut().zip(cols.a.iter().zip(cols.b)).zip(cols.ok) {
        let ray = ray_of(a, b);
        let s = scale(DVec3::new(ray.x, ray.y, ray.z.max(0.0)));
        let (x, y) = (s * ray.x, s * ray.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * (d.k3 + r2 * d.k4)));
        let xd = x * radial + 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y;
        let (px, py) = (camera.cx * xd + camera.xh, camera.cy * yd + camera.yh);
        let inside = ok & (ray.z >= 0.0) & (ray.z >= cos_max) & (px >= 0.0) & (py >= 0.0) & (px <= wmax) & (py <= hmax);
        *out = if inside { [px as f32, py as f32] } else { [NO_SOURCE; 2] };
        behind |= ok & (ray.z < 0.0);
    }
    if !behind {
        return;
    }
    // rays behind the image plane (fields of view > 180°): the reference path
    for ((out, (&a, &b)), &ok) in row.iter_mut().zip(cols.a.iter().zip(cols.b)).zip(cols.ok) {
        let ray = ray_of(a, b);
        if ok && ray.z < 0.0 {
            if let Some(p) = camera.project(ray).filter(|p| camera.contains(*p)) {
                *out = [p.x as f32, p.y as f32];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::atan_unit;

    #[test]
    fn atan_unit_is_accurate_to_a_few_ulp_on_0_1() {
        let mut worst = 0f64;
        for i in 0..=100_000 {
            let t = i as f64 / 100_000.0;
            let exact = t.atan();
            worst = worst.max((atan_unit(t) - exact).abs() / exact.max(f64::MIN_POSITIVE));
        }
        for t in [1e-300, 1e-20, 1e-8, 0.66, 0.660_000_000_000_001, 1.0] {
            worst = worst.max((atan_unit(t) - t.atan()).abs() / t.atan());
        }
        assert!(worst < 4.0 * f64::EPSILON, "relative error {worst:e}");
    }
}
