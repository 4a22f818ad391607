//! Equidistant model, Table 1: r* = φ, domain φ < 180°.

use super::{Camera, Distortion, Projection, ProjectionModel, Shape};

pub const MAX_ANGLE: f64 = std::f64::consts::PI;

/// The equidistant model's formulas ([`Projection`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Equidistant;

impl Projection for Equidistant {
    fn name(&self) -> &'static str {
        "equidistant"
    }

    fn max_angle(&self, _shape: Shape) -> f64 {
        MAX_ANGLE
    }

    fn in_domain(&self, phi: f64, _shape: Shape) -> bool {
        phi < MAX_ANGLE
    }

    fn radius(&self, phi: f64, _shape: Shape) -> f64 {
        phi
    }

    fn radius_derivative(&self, _phi: f64, _shape: Shape) -> f64 {
        1.0
    }

    /// r*(φ)/ρ from ρ, Z and |X|: φ/ρ with φ = atan2(ρ, Z).
    fn radial_scale(&self, rho: f64, z: f64, n: f64, _shape: Shape) -> Option<f64> {
        if rho > 0.0 {
            Some(rho.atan2(z) / rho)
        } else {
            (z > 0.0).then(|| 1.0 / n)
        }
    }

    fn angle(&self, r: f64, _shape: Shape) -> Option<f64> {
        (0.0..MAX_ANGLE).contains(&r).then_some(r)
    }

    /// Parameter sets for tests and examples: 200° lenses on 1280×960 sensors.
    fn sample_cameras(&self) -> Vec<Camera> {
        vec![
            Camera::new(ProjectionModel::Equidistant, [1280, 960], 270.0, 270.0, 640.0, 480.0, Distortion::NONE),
            Camera::new(
                ProjectionModel::Equidistant,
                [1280, 960],
                265.0,
                266.5,
                645.1,
                472.9,
                Distortion { k1: 0.01, k2: -0.002, k3: 0.0001, k4: 0.0, p1: 2e-4, p2: 1e-4 },
            ),
            // Kannala–Brandt with all four terms (OpenCV fisheye's model), radial only
            Camera::new(
                ProjectionModel::Equidistant,
                [1280, 960],
                272.0,
                271.0,
                638.2,
                483.5,
                Distortion { k1: -0.013, k2: 0.018, k3: -0.012, k4: 0.003, p1: 0.0, p2: 0.0 },
            ),
        ]
    }
}
