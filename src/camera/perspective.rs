//! Perspective (pinhole) model, Table 1: r* = tan φ, domain φ < 90° (Z > 0).

use super::{Camera, Distortion, Projection, ProjectionModel, Shape};

pub const MAX_ANGLE: f64 = std::f64::consts::FRAC_PI_2;

/// The perspective model's formulas ([`Projection`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Perspective;

impl Projection for Perspective {
    fn name(&self) -> &'static str {
        "perspective"
    }

    fn max_angle(&self, _shape: Shape) -> f64 {
        MAX_ANGLE
    }

    fn in_domain(&self, phi: f64, _shape: Shape) -> bool {
        phi < MAX_ANGLE
    }

    fn radius(&self, phi: f64, _shape: Shape) -> f64 {
        phi.tan()
    }

    fn radius_derivative(&self, phi: f64, _shape: Shape) -> f64 {
        let c = phi.cos();
        1.0 / (c * c)
    }

    /// r*(φ)/ρ from ρ = sqrt(X² + Y²), Z and |X| without trigonometry: tan φ / ρ = 1/Z. A ray
    /// within 1e-12 rad of 90° counts as at 90° (no image), as φ = atan2(ρ, Z) rounds there.
    fn radial_scale(&self, _rho: f64, z: f64, n: f64, _shape: Shape) -> Option<f64> {
        (z > 1e-12 * n).then(|| 1.0 / z)
    }

    /// r* = ρ/Z, dr*/dφ = 1/cos²φ = |X|²/Z².
    fn radius_with_derivatives(&self, rho: f64, z: f64, n: f64, _shape: Shape) -> Option<(f64, f64, [f64; 2])> {
        (z > 1e-12 * n).then(|| (rho / z, (n * n) / (z * z), [0.0, 0.0]))
    }

    fn angle(&self, r: f64, _shape: Shape) -> Option<f64> {
        (r >= 0.0).then(|| r.atan())
    }

    /// Parameter sets for tests and examples: a 640×480 lens of ~ 100° and a wide one.
    fn sample_cameras(&self) -> Vec<Camera> {
        vec![
            Camera::new(ProjectionModel::Perspective, [640, 480], 520.0, 518.0, 321.3, 239.1, Distortion::NONE),
            Camera::new(
                ProjectionModel::Perspective,
                [1280, 960],
                400.0,
                401.5,
                640.2,
                479.6,
                Distortion { k1: -0.02, k2: 0.001, k3: 0.0, k4: 0.0, p1: 2e-4, p2: -1e-4 },
            ),
        ]
    }
}
