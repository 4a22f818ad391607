//! Orthogonal (orthographic) model, Table 1: r* = sin φ, domain φ ≤ 90° (Z ≥ 0).

use super::{Camera, Distortion, ProjectionModel};

pub const MAX_ANGLE: f64 = std::f64::consts::FRAC_PI_2;

pub fn in_domain(phi: f64) -> bool {
    phi <= MAX_ANGLE
}

pub fn radius(phi: f64) -> f64 {
    phi.sin()
}

pub fn radius_derivative(phi: f64) -> f64 {
    phi.cos()
}

/// r*(φ)/ρ from ρ, Z and |X| without trigonometry: sin φ / ρ = 1/|X|, for Z ≥ 0.
pub fn radial_scale(_rho: f64, z: f64, n: f64) -> Option<f64> {
    (z >= 0.0).then(|| 1.0 / n)
}

pub fn angle(r: f64) -> Option<f64> {
    (0.0..=1.0).contains(&r).then(|| r.asin())
}

/// Parameter sets for tests and examples: 180° lenses on 1280×960 sensors.
pub fn sample_cameras() -> Vec<Camera> {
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
