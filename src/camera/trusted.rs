//! The trusted field of a camera: the largest angle φ off the axis up to which the image of
//! a ray moves strictly outwards as φ grows. Every polynomial distortion turns back
//! somewhere (the highest coefficient wins at large radii); beyond that angle the model maps
//! two directions to one pixel and a map that follows it samples a mirrored copy of the
//! scene. Such rays are given no image ([`Camera::max_angle`]).

use super::{Camera, Distortion, ProjectionModel};
use glam::DVec2;

/// Steps of the scan over [0, domain): 0.125° for a 180° model.
const SCAN_STEPS: usize = 1440;
/// Azimuths checked when the distortion has tangential terms (every 1°).
const AZIMUTHS: usize = 360;

/// Whether the image of the ray at (φ, α) still moves outwards and the map is locally
/// one-to-one there: d|x_d|/dφ > 0 along the azimuth and det ∂x_d/∂x* > 0.
fn unfolded(model: ProjectionModel, d: &Distortion, phi: f64, azimuth: (f64, f64)) -> bool {
    let u = DVec2::new(azimuth.1, azimuth.0);
    let (xd, j, _) = d.apply_with_jacobians(u * model.radius(phi));
    let outwards = xd.dot(j * u); // ∝ d|x_d|/dφ (r*'(φ) > 0 inside the domain)
    let det = j.determinant();
    outwards.is_finite() && det.is_finite() && outwards > 0.0 && det > 0.0
}

/// The largest φ (radians) below the model's domain limit up to which the distorted image
/// of a ray moves strictly outwards along every azimuth; the model's
/// [`max_angle`](ProjectionModel::max_angle) where the distortion never folds inside it.
/// Found by a scan every 0.125° (for a 180° model), then bisection to 1e-12 rad.
pub fn fold_angle(model: ProjectionModel, d: &Distortion) -> f64 {
    let domain = model.max_angle();
    if d.is_none() {
        return domain; // Table 1's r*(φ) increases strictly on its domain
    }
    let azimuths: Vec<(f64, f64)> = if d.is_radial() {
        vec![(0.0, 1.0)] // a radial distortion folds at the same φ along every azimuth
    } else {
        (0..AZIMUTHS).map(|k| (k as f64 * std::f64::consts::TAU / AZIMUTHS as f64).sin_cos()).collect()
    };
    let all_unfolded = |phi: f64| azimuths.iter().all(|&a| unfolded(model, d, phi, a));
    let step = domain / SCAN_STEPS as f64;
    for i in 1..SCAN_STEPS {
        let phi = i as f64 * step;
        if !all_unfolded(phi) {
            let (mut good, mut bad) = ((i - 1) as f64 * step, phi);
            while bad - good > 1e-12 {
                let mid = 0.5 * (good + bad);
                if all_unfolded(mid) {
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
        fold_angle(self.model, &self.distortion)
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
