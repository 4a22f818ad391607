//! The trusted field of a camera: the largest angle φ off the axis up to which the image of
//! a ray moves strictly outwards as φ grows. Every polynomial distortion turns back
//! somewhere (the highest coefficient wins at large radii); beyond that angle the model maps
//! two directions to one pixel and a map that follows it samples a mirrored copy of the
//! scene. Such rays are given no image ([`Camera::max_angle`]).

use super::{Camera, Distortion, ProjectionModel, Shape};
use glam::DVec2;

/// Steps of the scan over [0, domain): 0.125° for a 180° model.
const SCAN_STEPS: usize = 1440;
/// Azimuths scanned when the distortion has tangential terms (every 5°: the fold's angle is
/// a low-order trigonometric function of the azimuth), and checked while bisecting (every 1°).
const SCAN_AZIMUTHS: usize = 72;
const BISECT_AZIMUTHS: usize = 360;

/// Whether the image of the ray at (φ, α) still moves outwards and the map is locally
/// one-to-one there: d|x_d|/dφ > 0 along the azimuth, det ∂x_d/∂x* > 0, and x_d on the
/// ray's side of the centre.
fn unfolded(model: ProjectionModel, shape: Shape, d: &Distortion, phi: f64, azimuth: (f64, f64)) -> bool {
    let u = DVec2::new(azimuth.1, azimuth.0);
    let (xd, j, _) = d.apply_with_jacobians(u * model.radius(phi, shape));
    let outwards = xd.dot(j * u); // ∝ d|x_d|/dφ (r*'(φ) > 0 inside the domain)
    let det = j.determinant();
    // and the image still lies on the ray's side of the centre (a radial factor that has
    // turned negative flips it through the centre, where both tests above hold again)
    let same_side = xd.dot(u);
    outwards.is_finite() && det.is_finite() && outwards > 0.0 && det > 0.0 && same_side > 0.0
}

/// The largest φ (radians) below the model's domain limit up to which the distorted image
/// of a ray moves strictly outwards along every azimuth; the model's
/// [`max_angle`](ProjectionModel::max_angle) where the distortion never folds inside it.
/// Found by a scan every 0.125° (for a 180° model; with tangential terms every 5° of azimuth,
/// every 1° at each 1°), then bisection to 1e-12 rad on 1° azimuths.
pub fn fold_angle(model: ProjectionModel, shape: Shape, d: &Distortion) -> f64 {
    let domain = model.max_angle(shape);
    if d.is_none() {
        return domain; // Table 1's r*(φ) increases strictly on its domain
    }
    let circle = |n: usize| -> Vec<(f64, f64)> {
        (0..n).map(|k| (k as f64 * std::f64::consts::TAU / n as f64).sin_cos()).collect()
    };
    let (scan, fine) = if d.is_radial() {
        // a radial distortion folds at the same φ along every azimuth
        (vec![(0.0, 1.0)], vec![(0.0, 1.0)])
    } else {
        (circle(SCAN_AZIMUTHS), circle(BISECT_AZIMUTHS))
    };
    let unfolded_on = |azimuths: &[(f64, f64)], phi: f64| azimuths.iter().all(|&a| unfolded(model, shape, d, phi, a));
    let step = domain / SCAN_STEPS as f64;
    for i in 1..SCAN_STEPS {
        let phi = i as f64 * step;
        if !unfolded_on(&scan, phi) || (i % 8 == 0 && !unfolded_on(&fine, phi)) {
            // the last step where every fine azimuth is unfolded, then bisection between
            let mut k = i - 1;
            while k > 0 && !unfolded_on(&fine, k as f64 * step) {
                k -= 1;
            }
            let (mut good, mut bad) = (k as f64 * step, (k + 1) as f64 * step);
            while bad - good > 1e-12 {
                let mid = 0.5 * (good + bad);
                if unfolded_on(&fine, mid) {
                    good = mid;
                } else {
                    bad = mid;
                }
            }
            return good;
        }
    }
    domain
}

impl Camera {
    /// [`fold_angle`] of this camera's model and distortion.
    pub fn fold_angle(&self) -> f64 {
        fold_angle(self.model, self.shape, &self.distortion)
    }

    /// The same camera limited to its trusted field: `max_angle` lowered to the fold of the
    /// distortion where that lies inside (never raised).
    pub fn trusted(&self) -> Camera {
        Camera { max_angle: self.max_angle.min(self.fold_angle()), ..*self }
    }

    /// The same camera with its field limited to `max_angle` (radians) where that is smaller.
    pub fn with_max_angle(&self, max_angle: f64) -> Camera {
        Camera { max_angle: self.max_angle.min(max_angle), ..*self }
    }
}
