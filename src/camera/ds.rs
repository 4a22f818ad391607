//! The double sphere model (basalt, Kalibr `ds`), INTEROP.md: d = |X|, k = ξd + Z,
//! d₂ = sqrt(X² + Y² + k²), n = αd₂ + (1 − α)k, x* = X/n, y* = Y/n, with ξ (shape\[0\]; basalt's
//! files hold small negative values too) and α ∈ [0, 1] (shape\[1\]). Domain Z > −w₂ d with
//! w₁ = α/(1 − α) for α ≤ 0.5, (1 − α)/α beyond, w₂ = (w₁ + ξ)/sqrt(2w₁ξ + ξ² + 1).

use super::{Camera, Distortion, Projection, ProjectionModel, Shape};

fn w2(s: Shape) -> f64 {
    let (xi, alpha) = (s[0], s[1]);
    let w1 = if alpha <= 0.5 { alpha / (1.0 - alpha) } else { (1.0 - alpha) / alpha };
    (w1 + xi) / (2.0 * w1 * xi + xi * xi + 1.0).sqrt()
}

fn parts(phi: f64, s: Shape) -> (f64, f64, f64, f64, f64) {
    let (xi, alpha) = (s[0], s[1]);
    let (sn, cs) = phi.sin_cos();
    let k = xi + cs;
    let d2 = (sn * sn + k * k).sqrt();
    (sn, cs, k, d2, alpha * d2 + (1.0 - alpha) * k)
}

/// (K, D₂, D) = (ξ|X| + Z, sqrt(ρ² + K²), αD₂ + (1 − α)K) of a ray inside the domain
/// (x* = X/D), `None` outside.
fn denominator(rho: f64, z: f64, n: f64, s: Shape) -> Option<(f64, f64, f64)> {
    let (xi, alpha) = (s[0], s[1]);
    let k = xi * n + z;
    let d2 = (rho * rho + k * k).sqrt();
    let den = alpha * d2 + (1.0 - alpha) * k;
    (z > -w2(s) * n && den > 0.0).then_some((k, d2, den))
}

/// The ds model's formulas ([`Projection`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ds;

impl Projection for Ds {
    fn name(&self) -> &'static str {
        "ds"
    }

    fn shape_names(&self) -> &'static [&'static str] {
        &["xi", "alpha"]
    }

    fn default_shape(&self) -> Shape {
        [0.0, 0.5]
    }

    fn check_shape(&self, shape: Shape) -> Result<(), (&'static str, String)> {
        let finite = shape.iter().all(|v| v.is_finite());
        if !(finite && shape[0] > -1.0 && shape[0] <= 1.0) {
            return Err(("xi", "ξ must lie in (−1, 1]".to_string()));
        }
        if !(0.0..1.0).contains(&shape[1]) {
            return Err(("alpha", "α must lie in [0, 1)".to_string()));
        }
        Ok(())
    }

    fn max_angle(&self, s: Shape) -> f64 {
        (-w2(s).clamp(-1.0, 1.0)).acos()
    }

    fn radius(&self, phi: f64, s: Shape) -> f64 {
        let (sn, _, _, _, n) = parts(phi, s);
        sn / n
    }

    fn radius_derivative(&self, phi: f64, s: Shape) -> f64 {
        let alpha = s[1];
        let (sn, cs, k, d2, n) = parts(phi, s);
        let dn = alpha * (sn * cs - k * sn) / d2 - (1.0 - alpha) * sn;
        (cs * n - sn * dn) / (n * n)
    }

    /// ∂r*/∂(ξ, α) at fixed φ.
    fn radius_shape_derivative(&self, phi: f64, s: Shape) -> [f64; 2] {
        let alpha = s[1];
        let (sn, _, k, d2, n) = parts(phi, s);
        [-sn * (alpha * k / d2 + 1.0 - alpha) / (n * n), -sn * (d2 - k) / (n * n)]
    }

    fn radial_scale(&self, rho: f64, z: f64, n: f64, s: Shape) -> Option<f64> {
        denominator(rho, z, n, s).map(|(_, _, den)| 1.0 / den)
    }

    /// With K = ξ|X| + Z, D₂ = sqrt(ρ² + K²) and D = αD₂ + (1 − α)K (|X| times `parts`' k, d₂
    /// and n): r* = ρ/D, dr*/dφ = (Z D − ρ D')/D² with D' = αρ(Z − K)/D₂ − (1 − α)ρ,
    /// ∂r*/∂ξ = −ρ|X|(αK/D₂ + 1 − α)/D², ∂r*/∂α = −ρ(D₂ − K)/D².
    fn radius_with_derivatives(&self, rho: f64, z: f64, n: f64, s: Shape) -> Option<(f64, f64, [f64; 2])> {
        let alpha = s[1];
        denominator(rho, z, n, s).map(|(k, d2, den)| {
            let den2 = den * den;
            let d_den = alpha * rho * (z - k) / d2 - (1.0 - alpha) * rho;
            let d_shape = [-rho * n * (alpha * k / d2 + 1.0 - alpha) / den2, -rho * (d2 - k) / den2];
            (rho / den, (z * den - rho * d_den) / den2, d_shape)
        })
    }

    /// φ(r*): m_z = (1 − α²r²) / (α sqrt(1 − (2α − 1)r²) + 1 − α),
    /// s = (m_z ξ + sqrt(m_z² + (1 − ξ²)r²)) / (m_z² + r²), ray (s x*, s y*, s m_z − ξ).
    fn angle(&self, r: f64, s: Shape) -> Option<f64> {
        let (xi, alpha) = (s[0], s[1]);
        let disc = 1.0 - (2.0 * alpha - 1.0) * r * r;
        if r.is_nan() || r < 0.0 || disc < 0.0 {
            return None;
        }
        let mz = (1.0 - alpha * alpha * r * r) / (alpha * disc.sqrt() + 1.0 - alpha);
        let inner = mz * mz + (1.0 - xi * xi) * r * r;
        if inner < 0.0 {
            return None;
        }
        let sc = (mz * xi + inner.sqrt()) / (mz * mz + r * r);
        Some((sc * r).atan2(sc * mz - xi))
    }

    /// Parameter sets for tests: basalt's EuRoC values (ξ ≈ −0.24, α ≈ 0.57) and a 195° lens.
    fn sample_cameras(&self) -> Vec<Camera> {
        vec![
            Camera::new(ProjectionModel::Ds, [752, 480], 349.76, 348.72, 365.89, 249.33, Distortion::NONE)
                .with_shape([-0.2409573942178872, 0.566996899163044]),
            Camera::new(
                ProjectionModel::Ds,
                [1280, 960],
                330.0,
                331.0,
                642.0,
                477.0,
                Distortion { k1: 0.005, k2: -0.001, k3: 0.0, k4: 0.0, p1: -1e-4, p2: 1e-4 },
            )
            .with_shape([-0.1, 0.62]),
        ]
    }
}
