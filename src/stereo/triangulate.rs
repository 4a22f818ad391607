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

/// The standard deviation of a matched disparity (virtual pixels) where the virtual image
/// does not upsample its source (where it does, [`super::DisparitySigma`] scales
/// [`super::precision::SOURCE_SIGMA_PX`] by the stretch): census + SGM, sub-pixel refined on
/// the intensities; 1.4826 × the median absolute disparity error of the matched pixels seen
/// by both cameras within 3 m of the demo room (tests/stereo.rs re-measures it). Heavier
/// tails than a Gaussian: textureless and occluded regions are not covered by it.
pub const DISPARITY_SIGMA_PX: f64 = 0.09;

/// ∂λ/∂ψ_R at fixed ψ_L: λ = B cos ψ_R / sin(ψ_L − ψ_R) gives B cos ψ_L / sin²(ψ_L − ψ_R).
pub fn dlambda_dpsi_right(baseline: f64, psi_left: f64, psi_right: f64) -> f64 {
    let s = (psi_left - psi_right).sin();
    baseline * psi_left.cos() / (s * s)
}

/// [`triangulate`] with the standard deviation of the distance λ from the left centre for a
/// disparity of standard deviation `sigma_d` (virtual pixels), propagated exactly:
/// σ_λ = |∂λ/∂ψ_R · ∂ψ_R/∂x_R| σ_d. It grows without bound towards the baseline direction
/// (ψ → ±90°, where ∂ψ/∂x of the virtual model and the intersection angle both degrade) and
/// with range (λ² / B): no angle or distance is cut by hand.
pub fn triangulate_with_sigma(rect: &VirtualStereo, x: f64, y: f64, d: f64, sigma_d: f64) -> Option<(DVec3, f64)> {
    let left = rect.ray(DVec2::new(x, y))?;
    let xr = x - d;
    let right = rect.ray(DVec2::new(xr, y))?;
    let (psi_l, _) = psi_beta(left);
    let (psi_r, _) = psi_beta(right);
    let l = lambda(rect.baseline, psi_l, psi_r)?;
    // ∂ψ_R/∂x_R of the virtual model, by a central difference (exact to O(h²) for the smooth
    // epipolar mappings; one-sided at the image's last ray)
    const H: f64 = 1e-3;
    let psi_at = |x: f64| rect.ray(DVec2::new(x, y)).map(|v| psi_beta(v).0);
    let dpsi_dx = match (psi_at(xr + H), psi_at(xr - H)) {
        (Some(a), Some(b)) => (a - b) / (2.0 * H),
        (Some(a), None) => (a - psi_r) / H,
        (None, Some(b)) => (psi_r - b) / H,
        (None, None) => return None,
    };
    let sigma = (dlambda_dpsi_right(rect.baseline, psi_l, psi_r) * dpsi_dx).abs() * sigma_d;
    sigma.is_finite().then(|| (rect.rotation(Side::Left) * (left.normalize() * l), sigma))
}
