//! The unified camera model (Mei; Kalibr `omni`, OpenCV `omnidir`), INTEROP.md: with
//! d = |X|, x* = X / (Z + ξ d), y* = Y / (Z + ξ d), ξ ≥ 0 (shape\[0\]). Domain Z > −ξ d for
//! ξ ≤ 1, Z > −d/ξ for ξ > 1. ξ = 0 is the perspective model, ξ = 1 the stereographic one.

use super::{Camera, Distortion, Projection, ProjectionModel, Shape};

/// D = Z + ξ|X| of a ray inside the domain (x* = X/D), `None` outside.
fn denominator(z: f64, n: f64, s: Shape) -> Option<f64> {
    let xi = s[0];
    let inside = if xi <= 1.0 { z > -xi * n } else { z > -n / xi };
    let den = z + xi * n;
    (inside && den > 0.0).then_some(den)
}

/// The ucm model's formulas ([`Projection`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ucm;

impl Projection for Ucm {
    fn name(&self) -> &'static str {
        "ucm"
    }

    fn shape_names(&self) -> &'static [&'static str] {
        &["xi"]
    }

    fn default_shape(&self) -> Shape {
        [1.0, 0.0]
    }

    fn check_shape(&self, shape: Shape) -> Result<(), (&'static str, String)> {
        let finite = shape.iter().all(|v| v.is_finite());
        if !(finite && shape[0] >= 0.0) {
            return Err(("xi", "ξ must be ≥ 0".to_string()));
        }
        Ok(())
    }

    /// The largest angle off the axis the model images: acos(−ξ) for ξ ≤ 1, acos(−1/ξ) beyond.
    fn max_angle(&self, s: Shape) -> f64 {
        let xi = s[0];
        if xi <= 1.0 {
            (-xi).acos()
        } else {
            (-1.0 / xi).acos()
        }
    }

    fn radius(&self, phi: f64, s: Shape) -> f64 {
        phi.sin() / (phi.cos() + s[0])
    }

    fn radius_derivative(&self, phi: f64, s: Shape) -> f64 {
        let den = phi.cos() + s[0];
        (1.0 + s[0] * phi.cos()) / (den * den)
    }

    /// ∂r*/∂(ξ, –) at fixed φ.
    fn radius_shape_derivative(&self, phi: f64, s: Shape) -> [f64; 2] {
        let den = phi.cos() + s[0];
        [-phi.sin() / (den * den), 0.0]
    }

    fn radial_scale(&self, _rho: f64, z: f64, n: f64, s: Shape) -> Option<f64> {
        denominator(z, n, s).map(|den| 1.0 / den)
    }

    /// With D = Z + ξ|X|: r* = ρ/D, dr*/dφ = |X|(|X| + ξZ)/D², ∂r*/∂ξ = −ρ|X|/D².
    fn radius_with_derivatives(&self, rho: f64, z: f64, n: f64, s: Shape) -> Option<(f64, f64, [f64; 2])> {
        let xi = s[0];
        denominator(z, n, s).map(|den| {
            let den2 = den * den;
            (rho / den, n * (n + xi * z) / den2, [-rho * n / den2, 0.0])
        })
    }

    /// φ(r*): η = (ξ + sqrt(1 + (1 − ξ²) r²)) / (1 + r²), ray (η x*, η y*, η − ξ).
    fn angle(&self, r: f64, s: Shape) -> Option<f64> {
        let xi = s[0];
        let disc = 1.0 + (1.0 - xi * xi) * r * r;
        if r.is_nan() || r < 0.0 || disc < 0.0 {
            return None;
        }
        let eta = (xi + disc.sqrt()) / (1.0 + r * r);
        Some((eta * r).atan2(eta - xi))
    }

    /// Parameter sets for tests: a 190° Kalibr-omni-like lens with radtan distortion, and ξ > 1.
    fn sample_cameras(&self) -> Vec<Camera> {
        vec![
            Camera::new(ProjectionModel::Ucm, [1280, 960], 560.0, 561.0, 640.0, 480.0, Distortion::NONE)
                .with_shape([0.9, 0.0]),
            Camera::new(
                ProjectionModel::Ucm,
                [1280, 960],
                1290.0,
                1288.0,
                641.2,
                478.6,
                Distortion { k1: -0.08, k2: 0.02, k3: 0.0, k4: 0.0, p1: 2e-4, p2: -1e-4 },
            )
            .with_shape([1.6, 0.0]),
        ]
    }
}
