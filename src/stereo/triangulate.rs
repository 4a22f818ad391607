//! Exact triangulation in the epipolar plane (ERRATA.md): a point seen at ψ_L in the left
//! and ψ_R in the right virtual image, in the same row β, lies at
//! λ = B cos ψ_R / sin(ψ_L − ψ_R) from the left centre along the left ray. Unlike the
//! pinhole b·f/d this holds for every ray, including rays beyond 90° off the axis.

use crate::rectify::VirtualStereo;
use crate::rig::Side;
use glam::{DVec2, DVec3};

/// ψ and β of a ray in virtual coordinates (ERRATA.md, section 3).
pub fn psi_beta(v: DVec3) -> (f64, f64) {
    (v.x.atan2((v.y * v.y + v.z * v.z).sqrt()), v.y.atan2(v.z))
}

/// λ of ERRATA.md from the two angles and the baseline; None when the rays do not meet in
/// front of the left camera (ψ_L ≤ ψ_R) or meet at infinity.
pub fn lambda(baseline: f64, psi_left: f64, psi_right: f64) -> Option<f64> {
    let s = (psi_left - psi_right).sin();
    let l = baseline * psi_right.cos() / s;
    (s > 1e-12 && l.is_finite() && l > 0.0).then_some(l)
}

/// The 3D point (left-camera coordinates, target units) of left virtual pixel (x, y)
/// matched at disparity `d` (x_L − x_R, virtual pixels), or None when the rays do not meet.
pub fn triangulate(rect: &VirtualStereo, x: f64, y: f64, d: f64) -> Option<DVec3> {
    let left = rect.ray(DVec2::new(x, y))?;
    let right = rect.ray(DVec2::new(x - d, y))?;
    let (psi_l, _) = psi_beta(left);
    let (psi_r, _) = psi_beta(right);
    let l = lambda(rect.baseline, psi_l, psi_r)?;
    Some(rect.rotation(Side::Left) * (left.normalize() * l))
}
