//! Orthogonal (orthographic) model, Table 1: r* = sin φ, domain φ ≤ 90° (Z ≥ 0).

use super::{Camera, Distortion, Projection, ProjectionModel, Shape};

pub const MAX_ANGLE: f64 = std::f64::consts::FRAC_PI_2;

/// The orthogonal model's formulas ([`Projection`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Orthogonal;

impl Projection for Orthogonal {
    fn name(&self) -> &'static str {
        "orthogonal"
    }

    fn max_angle(&self, _shape: Shape) -> f64 {
        MAX_ANGLE
    }

    fn in_domain(&self, phi: f64, _shape: Shape) -> bool {
        phi <= MAX_ANGLE
    }

    fn radius(&self, phi: f64, _shape: Shape) -> f64 {
        phi.sin()
    }

    fn radius_derivative(&self, phi: f64, _shape: Shape) -> f64 {
        phi.cos()
    }

    /// r*(φ)/ρ from ρ, Z and |X| without trigonometry: sin φ / ρ = 1/|X|, for Z ≥ 0.
    fn radial_scale(&self, _rho: f64, z: f64, n: f64, _shape: Shape) -> Option<f64> {
        (z >= 0.0).then(|| 1.0 / n)
    }

    /// r* = sin φ = ρ/|X|, dr*/dφ = cos φ = Z/|X|.
    fn radius_with_derivatives(&self, rho: f64, z: f64, n: f64, _shape: Shape) -> Option<(f64, f64, [f64; 2])> {
        (z >= 0.0).then(|| (rho / n, z / n, [0.0, 0.0]))
    }

    fn angle(&self, r: f64, _shape: Shape) -> Option<f64> {
        (0.0..=1.0).contains(&r).then(|| r.asin())
    }

    /// Parameter sets for tests and examples: 180° lenses on 1280×960 sensors.
    fn sample_cameras(&self) -> Vec<Camera> {
        vec![
            Camera::new(ProjectionModel::Orthogonal, [1280, 960], 460.0, 460.0, 640.0, 480.0, Distortion::NONE),
            Camera::new(
                ProjectionModel::Orthogonal,
                [1280, 960],
                455.0,
                457.0,
                636.4,
                483.3,
                Distortion { k1: 0.02, k2: -0.005, k3: 0.0, k4: 0.0, p1: -2e-4, p2: 1e-4 },
            ),
        ]
    }
}
