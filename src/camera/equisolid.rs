//! Equisolid-angle model, Table 1: r* = sin(φ/2), domain φ < 180°.

use super::{Camera, Distortion, Projection, ProjectionModel, Shape};

pub const MAX_ANGLE: f64 = std::f64::consts::PI;

/// The equisolid model's formulas ([`Projection`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Equisolid;

impl Projection for Equisolid {
    fn name(&self) -> &'static str {
        "equisolid"
    }

    fn max_angle(&self, _shape: Shape) -> f64 {
        MAX_ANGLE
    }

    fn in_domain(&self, phi: f64, _shape: Shape) -> bool {
        phi < MAX_ANGLE
    }

    fn radius(&self, phi: f64, _shape: Shape) -> f64 {
        (0.5 * phi).sin()
    }

    fn radius_derivative(&self, phi: f64, _shape: Shape) -> f64 {
        0.5 * (0.5 * phi).cos()
    }

    /// r*(φ)/ρ from ρ, Z and |X| without trigonometry: sin(φ/2) = ρ/sqrt(2|X|(|X| + Z)) =
    /// sqrt((|X| − Z)/(2|X|)), each where it has no cancellation.
    fn radial_scale(&self, rho: f64, z: f64, n: f64, _shape: Shape) -> Option<f64> {
        if z >= 0.0 {
            Some(1.0 / (2.0 * n * (n + z)).sqrt())
        } else {
            (rho > 0.0).then(|| ((n - z) / (2.0 * n)).sqrt() / rho)
        }
    }

    /// r* = sin(φ/2) = ρ/sqrt(2|X|(|X| + Z)) = sqrt((|X| − Z)/(2|X|)),
    /// dr*/dφ = cos(φ/2)/2 = sqrt((|X| + Z)/(2|X|))/2.
    fn radius_with_derivatives(&self, rho: f64, z: f64, n: f64, _shape: Shape) -> Option<(f64, f64, [f64; 2])> {
        let r = if z >= 0.0 {
            rho / (2.0 * n * (n + z)).sqrt()
        } else if rho > 0.0 {
            ((n - z) / (2.0 * n)).sqrt()
        } else {
            return None;
        };
        Some((r, 0.5 * ((n + z) / (2.0 * n)).sqrt(), [0.0, 0.0]))
    }

    fn angle(&self, r: f64, _shape: Shape) -> Option<f64> {
        (0.0..1.0).contains(&r).then(|| 2.0 * r.asin())
    }

    /// Parameter sets for tests and examples: the paper's lens (Table 2) and a 200° lens.
    fn sample_cameras(&self) -> Vec<Camera> {
        vec![
            Camera::new(ProjectionModel::Equisolid, [500, 260], 308.8, 308.3, 245.78, 129.20, Distortion::NONE),
            Camera::new(
                ProjectionModel::Equisolid,
                [1280, 960],
                600.0,
                601.0,
                642.5,
                477.5,
                Distortion { k1: 0.02, k2: -0.01, k3: 0.001, k4: 0.0, p1: 1e-4, p2: -3e-4 },
            ),
        ]
    }
}
