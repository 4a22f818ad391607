//! Stereographic model, Table 1: r* = tan(φ/2), domain φ < 180°.

use super::{Camera, Distortion, Projection, ProjectionModel, Shape};

pub const MAX_ANGLE: f64 = std::f64::consts::PI;

/// The stereographic model's formulas ([`Projection`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stereographic;

impl Projection for Stereographic {
    fn name(&self) -> &'static str {
        "stereographic"
    }

    fn max_angle(&self, _shape: Shape) -> f64 {
        MAX_ANGLE
    }

    fn in_domain(&self, phi: f64, _shape: Shape) -> bool {
        phi < MAX_ANGLE
    }

    fn radius(&self, phi: f64, _shape: Shape) -> f64 {
        (0.5 * phi).tan()
    }

    fn radius_derivative(&self, phi: f64, _shape: Shape) -> f64 {
        let c = (0.5 * phi).cos();
        0.5 / (c * c)
    }

    /// r*(φ)/ρ from ρ, Z and |X| without trigonometry: tan(φ/2) = ρ/(|X| + Z) = (|X| − Z)/ρ,
    /// each where it has no cancellation.
    fn radial_scale(&self, rho: f64, z: f64, n: f64, _shape: Shape) -> Option<f64> {
        if z >= 0.0 {
            Some(1.0 / (n + z))
        } else {
            (rho > 0.0).then(|| (n - z) / (rho * rho))
        }
    }

    /// r* = tan(φ/2) = ρ/(|X| + Z) = (|X| − Z)/ρ, dr*/dφ = (1 + r*²)/2.
    fn radius_with_derivatives(&self, rho: f64, z: f64, n: f64, _shape: Shape) -> Option<(f64, f64, [f64; 2])> {
        let r = if z >= 0.0 {
            rho / (n + z)
        } else if rho > 0.0 {
            (n - z) / rho
        } else {
            return None;
        };
        Some((r, 0.5 * (1.0 + r * r), [0.0, 0.0]))
    }

    fn angle(&self, r: f64, _shape: Shape) -> Option<f64> {
        (r >= 0.0).then(|| 2.0 * r.atan())
    }

    /// Parameter sets for tests and examples: 200° lenses on 1280×960 sensors.
    fn sample_cameras(&self) -> Vec<Camera> {
        vec![
            Camera::new(ProjectionModel::Stereographic, [1280, 960], 400.0, 400.0, 640.0, 480.0, Distortion::NONE),
            Camera::new(
                ProjectionModel::Stereographic,
                [1280, 960],
                390.0,
                392.0,
                633.7,
                488.2,
                Distortion { k1: 0.015, k2: -0.003, k3: 0.0002, k4: 0.0, p1: 3e-4, p2: -2e-4 },
            ),
        ]
    }
}
