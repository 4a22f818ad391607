//! Start values without a guess from the user (paper section 4: a DLT-like start with the
//! equidistant model). Rays, not image points, enter the DLT, so points past 90° off the
//! axis take part like any other.

// Index loops read like the matrix algebra they implement.
#![allow(clippy::needless_range_loop)]

use super::bundle::{adjust, Obs, Pose, Settings, State};
use super::linalg::{nearest_rotation, null_vector};
use crate::camera::{Camera, Distortion, ProjectionModel};
use glam::{DMat3, DQuat, DVec2, DVec3};

/// Is the target planar? Returns (origin, in-plane axes, normal) when it is.
pub fn target_plane(points: &[DVec3]) -> Option<(DVec3, DMat3)> {
    let c = points.iter().copied().sum::<DVec3>() / points.len() as f64;
    let mut m = super::linalg::Mat::zeros(3);
    for p in points {
        let d = *p - c;
        for i in 0..3 {
            for j in 0..3 {
                m.add(i, j, d[i] * d[j]);
            }
        }
    }
    let (vals, vecs) = super::linalg::symmetric_eigen(&m);
    let mut idx = [0, 1, 2];
    idx.sort_by(|&a, &b| vals[b].total_cmp(&vals[a]));
    let col = |k: usize| DVec3::new(vecs.at(0, k), vecs.at(1, k), vecs.at(2, k));
    let (e1, e2) = (col(idx[0]), col(idx[1]));
    let e3 = e1.cross(e2);
    let spread = vals[idx[0]].max(1e-300);
    (vals[idx[2]] <= 1e-10 * spread).then_some((c, DMat3::from_cols(e1, e2, e3)))
}

/// The DLT rows of one ray d and homogeneous point q for a 3 × len(q) matrix P (row-major
/// unknowns): d × (P q) = 0, i.e. d_i (Pq)_j − d_j (Pq)_i = 0 for the three (i, j).
fn push_ray_rows(rows: &mut Vec<Vec<f64>>, d: DVec3, q: &[f64]) {
    let n = q.len();
    for (i, j) in [(1usize, 2usize), (2, 0), (0, 1)] {
        let mut row = vec![0.0; 3 * n];
        for c in 0..n {
            row[j * n + c] += d[i] * q[c];
            row[i * n + c] -= d[j] * q[c];
        }
        rows.push(row);
    }
}

/// Pose (R, t) with ray ∝ R (X − t) from unit rays and target points; DLT on rays
/// (homography for a planar target, 3×4 projection otherwise).
pub fn pose_from_rays(rays: &[DVec3], points: &[DVec3]) -> Option<Pose> {
    if rays.len() < 6 {
        return None;
    }
    let (r, t) = match target_plane(points) {
        Some((origin, axes)) => {
            // Plane coordinates (a, b): X = origin + a e1 + b e2; ray ∝ H (a, b, 1).
            let mut rows = Vec::new();
            for (d, p) in rays.iter().zip(points) {
                let local = axes.transpose() * (*p - origin);
                push_ray_rows(&mut rows, *d, &[local.x, local.y, 1.0]);
            }
            let h = null_vector(&rows);
            let hm = DMat3::from_cols(
                DVec3::new(h[0], h[3], h[6]),
                DVec3::new(h[1], h[4], h[7]),
                DVec3::new(h[2], h[5], h[8]),
            );
            // sign: rays point towards the target
            let mut sign = 0.0;
            for (d, p) in rays.iter().zip(points) {
                let local = axes.transpose() * (*p - origin);
                sign += d.dot(hm * DVec3::new(local.x, local.y, 1.0));
            }
            let hm = if sign < 0.0 { -hm } else { hm };
            let scale = 2.0 / (hm.x_axis.length() + hm.y_axis.length());
            let r1 = hm.x_axis * scale;
            let r2 = hm.y_axis * scale;
            let rot_plane = nearest_rotation(DMat3::from_cols(r1, r2, r1.cross(r2)))?;
            // camera-frame position of the plane origin; X_C = rot_plane · axesᵀ (X − origin) + t_cam = R (X − t)
            let t_cam = hm.z_axis * scale;
            let r = rot_plane * axes.transpose();
            let t = origin - r.transpose() * t_cam;
            (r, t)
        }
        None => {
            let mut rows = Vec::new();
            for (d, p) in rays.iter().zip(points) {
                push_ray_rows(&mut rows, *d, &[p.x, p.y, p.z, 1.0]);
            }
            let h = null_vector(&rows);
            let m = DMat3::from_cols(
                DVec3::new(h[0], h[4], h[8]),
                DVec3::new(h[1], h[5], h[9]),
                DVec3::new(h[2], h[6], h[10]),
            );
            let p4 = DVec3::new(h[3], h[7], h[11]);
            let det = m.determinant();
            let (m, p4) = if det < 0.0 { (-m, -p4) } else { (m, p4) };
            let scale = 1.0 / m.determinant().abs().cbrt();
            let r = nearest_rotation(m * scale)?;
            let t_cam = p4 * scale;
            (r, -(r.transpose() * t_cam))
        }
    };
    // Most rays must point at their points.
    let agree = rays.iter().zip(points).filter(|(d, p)| d.dot((r * (**p - t)).normalize()) > 0.5).count();
    (agree * 10 >= rays.len() * 8 && r.is_finite() && t.is_finite()).then_some((r, t))
}

/// A camera's start: the camera, each view's pose (`None` where it failed) and a score.
pub type CameraStart = (Camera, Vec<Option<Pose>>, f64);

/// Per-camera start for `model`: principal point at the image centre, no distortion, and
/// the principal distance that makes the poses of all views agree best, found by trying
/// half fields of view of the image width of 30°…135° (those the model can image), each
/// refined by a single-camera adjustment. Views whose pose fails are `None`.
pub fn init_camera(
    model: ProjectionModel,
    image_size: [u32; 2],
    target: &[DVec3],
    views: &[Vec<(usize, DVec2)>],
) -> Option<CameraStart> {
    let half_width = 0.5 * image_size[0] as f64;
    let centre = DVec2::new(0.5 * (image_size[0] as f64 - 1.0), 0.5 * (image_size[1] as f64 - 1.0));
    let mut best: Option<CameraStart> = None;
    // the models of other tools start from their default shape (all of them stereographic)
    let shape = model.default_shape();
    for half_fov_deg in [30.0, 50.0, 70.0, 85.0, 105.0, 135.0] {
        let phi = f64::to_radians(half_fov_deg);
        if phi >= 0.97 * model.max_angle(shape) {
            continue;
        }
        let c = half_width / model.radius(phi, shape);
        let cam = Camera::new(model, image_size, c, c, centre.x, centre.y, Distortion::NONE);
        let poses: Vec<Option<Pose>> = views
            .iter()
            .map(|obs| {
                let mut rays = Vec::new();
                let mut pts = Vec::new();
                for &(i, px) in obs {
                    if let Some(r) = cam.unproject(px) {
                        rays.push(r);
                        pts.push(target[i]);
                    }
                }
                pose_from_rays(&rays, &pts)
            })
            .collect();
        let used: Vec<usize> = (0..views.len()).filter(|&j| poses[j].is_some()).collect();
        if used.len() < 2 {
            continue;
        }
        let mut state = State {
            cameras: vec![cam],
            relative: None,
            poses: used.iter().map(|&j| poses[j].unwrap()).collect(),
            target: target.to_vec(),
        };
        let obs: Vec<Obs> = used
            .iter()
            .enumerate()
            .flat_map(|(k, &j)| {
                views[j].iter().map(move |&(p, px)| Obs { view: k, cam: 0, point: p, pixel: px, weight: 1.0 })
            })
            .collect();
        let settings = Settings {
            free_intrinsics: vec![vec![0, 1, 2, 3]],
            free_target: vec![],
            max_iterations: 15,
            geodesic_acceleration: false,
        };
        let Some(fit) = adjust(&mut state, &obs, &settings) else { continue };
        if !fit.rms.is_finite() {
            continue;
        }
        // Re-derive every view's pose with the refined camera (views that failed at first may work now).
        let cam = state.cameras[0];
        let mut all = vec![None; views.len()];
        for (k, &j) in used.iter().enumerate() {
            all[j] = Some(state.poses[k]);
        }
        for (j, obs) in views.iter().enumerate() {
            if all[j].is_none() {
                let (rays, pts): (Vec<DVec3>, Vec<DVec3>) =
                    obs.iter().filter_map(|&(i, px)| cam.unproject(px).map(|r| (r, target[i]))).unzip();
                all[j] = pose_from_rays(&rays, &pts);
            }
        }
        let score = fit.rms / (used.len() as f64).sqrt().max(1.0) * (views.len() as f64 / used.len() as f64);
        if best.as_ref().is_none_or(|b| score < b.2) {
            best = Some((cam, all, score));
        }
    }
    best
}

/// k with r*(φ) = k tan(φ/2) for every φ where `model` at its default shape is the
/// stereographic model up to scale (ucm ξ = 1, eucm α = ½ β = 1, ds ξ = 0 α = ½: k = 1, 2, 2),
/// checked at several angles; `None` for Table 1's models and any other.
pub fn stereographic_scale(model: ProjectionModel) -> Option<f64> {
    if model.shape_names().is_empty() {
        return None;
    }
    let shape = model.default_shape();
    let stereographic = ProjectionModel::Stereographic;
    let scale = |phi: f64| model.radius(phi, shape) / stereographic.radius(phi, stereographic.default_shape());
    let k = scale(1.0);
    let same = [0.1, 0.5, 1.5, 2.0, 2.5].iter().all(|&phi| (scale(phi) - k).abs() <= 1e-12 * k);
    let same_field = model.max_angle(shape) == stereographic.max_angle(stereographic.default_shape());
    (same && same_field && k.is_finite() && k > 0.0).then_some(k)
}

/// `start` (a stereographic camera's) as the start of `model`, which images as the
/// stereographic model at its default shape with r* = `scale` tan(φ/2)
/// ([`stereographic_scale`]): the principal distances divided by it, the rest the same.
pub fn stereographic_start_as(start: &CameraStart, model: ProjectionModel, scale: f64) -> CameraStart {
    let (camera, poses, score) = start;
    let as_model = Camera::new(
        model,
        camera.image_size,
        camera.cx / scale,
        camera.cy / scale,
        camera.xh,
        camera.yh,
        camera.distortion,
    );
    (as_model, poses.clone(), *score)
}

/// The relative orientation (eq 2) from per-view poses of both cameras: rotations averaged
/// as quaternions, translations as the mean.
pub fn relative_from_poses(pairs: &[(Pose, Pose)]) -> Option<crate::rig::RelativeOrientation> {
    if pairs.is_empty() {
        return None;
    }
    let mut q_sum = glam::DVec4::ZERO;
    let mut first: Option<DQuat> = None;
    let mut t_sum = DVec3::ZERO;
    for &((rl, tl), (rr, tr)) in pairs {
        let rel = rr * rl.transpose();
        let mut q = DQuat::from_mat3(&rel);
        if let Some(f) = first {
            if f.dot(q) < 0.0 {
                q = -q;
            }
        } else {
            first = Some(q);
        }
        q_sum += glam::DVec4::new(q.x, q.y, q.z, q.w);
        // X_CR = R_rel (X_CL − t_rel) with t_rel = R_L (t_R − t_L)
        t_sum += rl * (tr - tl);
    }
    let q = DQuat::from_xyzw(q_sum.x, q_sum.y, q_sum.z, q_sum.w).normalize();
    Some(crate::rig::RelativeOrientation { rotation: DMat3::from_quat(q), translation: t_sum / pairs.len() as f64 })
}
