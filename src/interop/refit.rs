//! The refit of INTEROP.md: where a camera model has no exact counterpart in the other format,
//! fit the nearest model of that format to it over the image — every direction of a dense grid
//! (every 0.5° of φ up to the source's field, 360 azimuths) whose image lies in the frame — by
//! Levenberg–Marquardt on the pixel differences, and report the RMS and the largest error, so
//! a caller can refuse a fit above its tolerance.

use crate::camera::{Camera, Distortion, ProjectionModel};
use crate::error::{Error, Result};
use glam::{DVec2, DVec3};

/// A fitted camera and how far it is from the source over the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refit {
    pub camera: Camera,
    pub rms_px: f64,
    pub max_px: f64,
    pub samples: usize,
}

/// The default tolerance (largest pixel error) of a refit.
pub const DEFAULT_MAX_REFIT_ERROR_PX: f64 = 0.05;

/// (ray, pixel) pairs of `project` over a grid of directions up to `max_angle` whose pixel lies
/// in the `size` frame (bilinear range).
pub fn samples(project: &dyn Fn(DVec3) -> Option<DVec2>, size: [u32; 2], max_angle: f64) -> Vec<(DVec3, DVec2)> {
    let (w, h) = (size[0] as f64 - 1.0, size[1] as f64 - 1.0);
    let n_phi = ((max_angle.to_degrees() / 0.5).ceil() as usize).max(2);
    let mut out = Vec::new();
    for i in 0..n_phi {
        let phi = max_angle * (i as f64 + 0.5) / n_phi as f64;
        for k in 0..360 {
            let a = (k as f64 + 0.25 * (i % 4) as f64).to_radians();
            let ray = DVec3::new(phi.sin() * a.cos(), phi.sin() * a.sin(), phi.cos());
            if let Some(p) = project(ray).filter(|p| p.x >= 0.0 && p.y >= 0.0 && p.x <= w && p.y <= h) {
                out.push((ray, p));
            }
        }
    }
    out
}

/// Fit `start` (its model, with the intrinsics `free` — indices into
/// [`Camera::intrinsics`] — free) to the (ray, pixel) samples.
pub fn fit(start: Camera, free: &[usize], samples: &[(DVec3, DVec2)]) -> Option<Refit> {
    let n = free.len();
    let cost = |cam: &Camera| -> Option<(f64, f64)> {
        let mut sum = 0.0;
        let mut max = 0.0f64;
        for (ray, px) in samples {
            let e = (cam.project(*ray)? - *px).length();
            sum += e * e;
            max = max.max(e);
        }
        Some(((sum / samples.len().max(1) as f64).sqrt(), max))
    };
    let mut cam = start;
    let mut current = cost(&cam)?.0;
    let mut lambda = 1e-3;
    for _ in 0..200 {
        let mut jtj = vec![0.0; n * n];
        let mut jte = vec![0.0; n];
        for (ray, px) in samples {
            let (p, j) = cam.project_with_jacobians(*ray)?;
            let e = *px - p;
            for a in 0..n {
                let (ja0, ja1) = (j.intrinsics[0][free[a]], j.intrinsics[1][free[a]]);
                jte[a] += ja0 * e.x + ja1 * e.y;
                for b in 0..n {
                    jtj[a * n + b] += ja0 * j.intrinsics[0][free[b]] + ja1 * j.intrinsics[1][free[b]];
                }
            }
        }
        let mut improved = false;
        for _ in 0..10 {
            let mut m = crate::calib::linalg::Mat::zeros(n);
            for a in 0..n {
                for b in 0..n {
                    m.a[a * n + b] = jtj[a * n + b];
                }
                m.a[a * n + a] += lambda * jtj[a * n + a] + 1e-18;
            }
            let Some(ch) = m.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let step = ch.cholesky_solve(&jte);
            let mut p = cam.intrinsics();
            for (a, &i) in free.iter().enumerate() {
                p[i] += step[a];
            }
            let candidate = cam.with_intrinsics(p);
            match cost(&candidate) {
                Some((c, _)) if c < current => {
                    let drop = (current - c) / current.max(1e-300);
                    cam = candidate;
                    current = c;
                    lambda = (lambda / 3.0).max(1e-12);
                    improved = drop > 1e-12;
                    break;
                }
                _ => lambda *= 4.0,
            }
        }
        if !improved {
            break;
        }
    }
    let (rms_px, max_px) = cost(&cam)?;
    Some(Refit { camera: cam, rms_px, max_px, samples: samples.len() })
}

/// `model` with the intrinsics `free` fitted to `source` over the directions up to `limit`,
/// started with the same pixels per radian at the centre and no distortion.
fn refit_as(source: &Camera, model: ProjectionModel, free: &[usize], limit: f64) -> Option<Refit> {
    let pts = samples(&|r| source.project(r), source.image_size, limit);
    let scale = source.model.radius_derivative(0.0, source.shape) / model.radius_derivative(0.0, model.default_shape());
    let (cx, cy) = (scale * source.cx, scale * source.cy);
    let start = Camera::new(model, source.image_size, cx, cy, source.xh, source.yh, Distortion::NONE);
    fit(start, free, &pts)
}

/// `model` with the intrinsics `free` (its shape parameters among them where it has any)
/// fitted to `source` over its whole field; the pinhole model over the directions in front
/// of it (up to 89°).
pub fn model_of(source: &Camera, model: ProjectionModel, free: &[usize]) -> Option<Refit> {
    let limit =
        if model == ProjectionModel::Perspective { source.max_angle.min(89f64.to_radians()) } else { source.max_angle };
    refit_as(source, model, free, limit)
}

/// OpenCV's rational model (D = k1 k2 p1 p2 k3 k4 k5 k6, also mrcal OPENCV8): the pixel of a
/// ray in front of the camera.
pub fn rational_project(f: [f64; 2], c: [f64; 2], d: [f64; 8], ray: DVec3) -> Option<DVec2> {
    if ray.z <= 0.0 {
        return None;
    }
    let (x, y) = (ray.x / ray.z, ray.y / ray.z);
    let r2 = x * x + y * y;
    let [k1, k2, p1, p2, k3, k4, k5, k6] = d;
    let den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6));
    if den.abs() < 1e-12 {
        return None;
    }
    let radial = (1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))) / den;
    let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
    let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
    let p = DVec2::new(f[0] * xd + c[0], f[1] * yd + c[1]);
    p.is_finite().then_some(p)
}

/// The pinhole model with k1..k4, p1, p2 fitted to a rational-model camera.
pub fn pinhole_of_rational(f: [f64; 2], c: [f64; 2], d: [f64; 8], size: [u32; 2]) -> Option<Refit> {
    let pts = samples(&|r| rational_project(f, c, d, r), size, 89f64.to_radians());
    let start = Camera::new(ProjectionModel::Perspective, size, f[0], f[1], c[0], c[1], Distortion::NONE);
    fit(start, &[0, 1, 2, 3, 4, 5, 6, 7, 8, 9], &pts)
}

/// `refit` if its largest error is within `tolerance`, else an error naming `what`, both
/// numbers and the flag.
pub fn accept(refit: Option<Refit>, tolerance: f64, what: &str) -> Result<Refit> {
    let r = refit.ok_or_else(|| Error::arg("max_refit_error", format!("{what}: the refit found no model")))?;
    if r.samples < 100 {
        return Err(Error::arg("max_refit_error", format!("{what}: only {} directions to fit over", r.samples)));
    }
    if r.max_px.is_nan() || r.max_px > tolerance {
        return Err(Error::arg(
            "max_refit_error",
            format!(
                "{what}: the nearest model misses by {:.2e} px RMS, {:.2e} px at most over {} directions, above the tolerance {tolerance} px",
                r.rms_px, r.max_px, r.samples
            ),
        ));
    }
    Ok(r)
}
