//! The enhanced unified camera model (basalt, Kalibr `eucm`), INTEROP.md: with
//! ρ = sqrt(β(X² + Y²) + Z²) and n = αρ + (1 − α)Z, x* = X/n, y* = Y/n, with α ∈ [0, 1]
//! (shape\[0\]) and β > 0 (shape\[1\]). Domain Z > −wρ, w = α/(1 − α) for α ≤ 0.5, else
//! (1 − α)/α.

use super::{Camera, Distortion, Projection, ProjectionModel, Shape};

fn w(alpha: f64) -> f64 {
    if alpha <= 0.5 {
        alpha / (1.0 - alpha)
    } else {
        (1.0 - alpha) / alpha
    }
}

fn parts(phi: f64, s: Shape) -> (f64, f64, f64, f64) {
    let (alpha, beta) = (s[0], s[1]);
    let (sn, cs) = phi.sin_cos();
    let rho = (beta * sn * sn + cs * cs).sqrt();
    (sn, cs, rho, alpha * rho + (1.0 - alpha) * cs)
}

/// (ρ_e, D) = (sqrt(βρ² + Z²), αρ_e + (1 − α)Z) of a ray inside the domain (x* = X/D),
/// `None` outside.
fn denominator(rho: f64, z: f64, s: Shape) -> Option<(f64, f64)> {
    let (alpha, beta) = (s[0], s[1]);
    let re = (beta * rho * rho + z * z).sqrt();
    let den = alpha * re + (1.0 - alpha) * z;
    (z > -w(alpha) * re && den > 0.0).then_some((re, den))
}

/// The eucm model's formulas ([`Projection`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Eucm;

impl Projection for Eucm {
    fn name(&self) -> &'static str {
        "eucm"
    }

    fn shape_names(&self) -> &'static [&'static str] {
        &["alpha", "beta"]
    }

    fn default_shape(&self) -> Shape {
        [0.5, 1.0]
    }

    fn check_shape(&self, shape: Shape) -> Result<(), (&'static str, String)> {
        let finite = shape.iter().all(|v| v.is_finite());
        if !(finite && (0.0..=1.0).contains(&shape[0])) {
            return Err(("alpha", "α must lie in [0, 1]".to_string()));
        }
        if shape[1].is_nan() || shape[1] <= 0.0 {
            return Err(("beta", "β must be > 0".to_string()));
        }
        Ok(())
    }

    /// The domain's edge: cos φ = −w sqrt(β sin²φ + cos²φ), π where w ≥ 1.
    fn max_angle(&self, s: Shape) -> f64 {
        let (w, beta) = (w(s[0]), s[1]);
        if w >= 1.0 {
            std::f64::consts::PI
        } else {
            std::f64::consts::PI - ((1.0 - w * w).sqrt()).atan2(w * beta.sqrt())
        }
    }

    fn radius(&self, phi: f64, s: Shape) -> f64 {
        let (sn, _, _, n) = parts(phi, s);
        sn / n
    }

    fn radius_derivative(&self, phi: f64, s: Shape) -> f64 {
        let (alpha, beta) = (s[0], s[1]);
        let (sn, cs, rho, n) = parts(phi, s);
        let dn = alpha * (beta - 1.0) * sn * cs / rho - (1.0 - alpha) * sn;
        (cs * n - sn * dn) / (n * n)
    }

    /// ∂r*/∂(α, β) at fixed φ.
    fn radius_shape_derivative(&self, phi: f64, s: Shape) -> [f64; 2] {
        let (sn, cs, rho, n) = parts(phi, s);
        [-sn * (rho - cs) / (n * n), -sn * s[0] * sn * sn / (2.0 * rho) / (n * n)]
    }

    fn radial_scale(&self, rho: f64, z: f64, _n: f64, s: Shape) -> Option<f64> {
        denominator(rho, z, s).map(|(_, den)| 1.0 / den)
    }

    /// With ρ_e = sqrt(βρ² + Z²) and D = αρ_e + (1 − α)Z (|X| times `parts`' ρ and n):
    /// r* = ρ/D, dr*/dφ = (Z D − ρ D')/D² with D' = α(β − 1)ρZ/ρ_e − (1 − α)ρ, ∂r*/∂α =
    /// −ρ(ρ_e − Z)/D², ∂r*/∂β = −αρ³/(2ρ_e D²).
    fn radius_with_derivatives(&self, rho: f64, z: f64, _n: f64, s: Shape) -> Option<(f64, f64, [f64; 2])> {
        let (alpha, beta) = (s[0], s[1]);
        denominator(rho, z, s).map(|(re, den)| {
            let den2 = den * den;
            let d_den = alpha * (beta - 1.0) * rho * z / re - (1.0 - alpha) * rho;
            let d_shape = [-rho * (re - z) / den2, -alpha * rho * rho * rho / (2.0 * re * den2)];
            (rho / den, (z * den - rho * d_den) / den2, d_shape)
        })
    }

    /// φ(r*): m_z = (1 − βα²r²) / (α sqrt(1 − (2α − 1)βr²) + 1 − α), ray ∝ (x*, y*, m_z).
    fn angle(&self, r: f64, s: Shape) -> Option<f64> {
        let (alpha, beta) = (s[0], s[1]);
        let disc = 1.0 - (2.0 * alpha - 1.0) * beta * r * r;
        if r.is_nan() || r < 0.0 || disc < 0.0 {
            return None;
        }
        let mz = (1.0 - beta * alpha * alpha * r * r) / (alpha * disc.sqrt() + 1.0 - alpha);
        Some(r.atan2(mz))
    }

    /// Parameter sets for tests: basalt's TUM-VI-like lens (α ≈ 0.6, β ≈ 1.1) and a wider one.
    fn sample_cameras(&self) -> Vec<Camera> {
        vec![
            Camera::new(ProjectionModel::Eucm, [1280, 960], 420.0, 420.5, 640.5, 479.5, Distortion::NONE)
                .with_shape([0.6, 1.1]),
            Camera::new(
                ProjectionModel::Eucm,
                [1280, 960],
                300.0,
                301.0,
                637.0,
                483.0,
                Distortion { k1: 0.01, k2: -0.002, k3: 0.0, k4: 0.0, p1: 1e-4, p2: 2e-4 },
            )
            .with_shape([0.7, 0.9]),
        ]
    }
}
