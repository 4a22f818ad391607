//! The projection models of Table 1 with the interior orientation of eq 3.
//!
//! Every model maps a camera ray X = (X, Y, Z) to normalised coordinates
//! x* = r*(φ) cos α, y* = r*(φ) sin α with φ = atan2(ρ, Z), α = atan2(Y, X) and
//! ρ = sqrt(X² + Y²) (ERRATA.md: atan2 everywhere, so rays past 90° work), then
//! distorts them (ERRATA.md) and scales to pixels: x' = c_x x_d + x'_H (eq 3).

pub mod distortion;
pub mod equidistant;
pub mod equisolid;
pub mod orthogonal;
pub mod perspective;
pub mod stereographic;
pub mod trusted;

pub use distortion::{Distortion, N_DISTORTION};

use glam::{DVec2, DVec3};
use std::fmt;

/// A projection model of Table 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ProjectionModel {
    Perspective,
    Stereographic,
    Equidistant,
    Orthogonal,
    Equisolid,
}

impl ProjectionModel {
    pub const ALL: [ProjectionModel; 5] = [
        ProjectionModel::Perspective,
        ProjectionModel::Stereographic,
        ProjectionModel::Equidistant,
        ProjectionModel::Orthogonal,
        ProjectionModel::Equisolid,
    ];

    /// The name used in calibration@1 files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ProjectionModel::Perspective => "perspective",
            ProjectionModel::Stereographic => "stereographic",
            ProjectionModel::Equidistant => "equidistant",
            ProjectionModel::Orthogonal => "orthogonal",
            ProjectionModel::Equisolid => "equisolid",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The id the WGSL camera code switches on (`shaders/camera.wgsl`).
    pub fn gpu_id(self) -> u32 {
        self as u32
    }

    /// Largest angle φ off the optical axis the model can image (at or past it: none).
    pub fn max_angle(self) -> f64 {
        match self {
            ProjectionModel::Perspective => perspective::MAX_ANGLE,
            ProjectionModel::Stereographic => stereographic::MAX_ANGLE,
            ProjectionModel::Equidistant => equidistant::MAX_ANGLE,
            ProjectionModel::Orthogonal => orthogonal::MAX_ANGLE,
            ProjectionModel::Equisolid => equisolid::MAX_ANGLE,
        }
    }

    /// Whether a ray at angle φ off the axis has an image.
    pub fn in_domain(self, phi: f64) -> bool {
        phi >= 0.0
            && match self {
                ProjectionModel::Perspective => perspective::in_domain(phi),
                ProjectionModel::Stereographic => stereographic::in_domain(phi),
                ProjectionModel::Equidistant => equidistant::in_domain(phi),
                ProjectionModel::Orthogonal => orthogonal::in_domain(phi),
                ProjectionModel::Equisolid => equisolid::in_domain(phi),
            }
    }

    /// r*(φ) of Table 1 (no domain check).
    pub fn radius(self, phi: f64) -> f64 {
        match self {
            ProjectionModel::Perspective => perspective::radius(phi),
            ProjectionModel::Stereographic => stereographic::radius(phi),
            ProjectionModel::Equidistant => equidistant::radius(phi),
            ProjectionModel::Orthogonal => orthogonal::radius(phi),
            ProjectionModel::Equisolid => equisolid::radius(phi),
        }
    }

    /// dr*/dφ.
    pub fn radius_derivative(self, phi: f64) -> f64 {
        match self {
            ProjectionModel::Perspective => perspective::radius_derivative(phi),
            ProjectionModel::Stereographic => stereographic::radius_derivative(phi),
            ProjectionModel::Equidistant => equidistant::radius_derivative(phi),
            ProjectionModel::Orthogonal => orthogonal::radius_derivative(phi),
            ProjectionModel::Equisolid => equisolid::radius_derivative(phi),
        }
    }

    /// r*(φ)/ρ of a ray given by ρ = sqrt(X² + Y²), Z and |X|, in closed forms without
    /// trigonometry where they exist (all but equidistant); `None` outside the domain.
    /// Equal to `radius(atan2(ρ, Z)) / ρ` (tests/camera.rs checks it).
    pub fn radial_scale(self, rho: f64, z: f64, n: f64) -> Option<f64> {
        match self {
            ProjectionModel::Perspective => perspective::radial_scale(rho, z, n),
            ProjectionModel::Stereographic => stereographic::radial_scale(rho, z, n),
            ProjectionModel::Equidistant => equidistant::radial_scale(rho, z, n),
            ProjectionModel::Orthogonal => orthogonal::radial_scale(rho, z, n),
            ProjectionModel::Equisolid => equisolid::radial_scale(rho, z, n),
        }
    }

    /// φ(r*), the inverse of Table 1; `None` for a radius the model never reaches.
    pub fn angle(self, r: f64) -> Option<f64> {
        match self {
            ProjectionModel::Perspective => perspective::angle(r),
            ProjectionModel::Stereographic => stereographic::angle(r),
            ProjectionModel::Equidistant => equidistant::angle(r),
            ProjectionModel::Orthogonal => orthogonal::angle(r),
            ProjectionModel::Equisolid => equisolid::angle(r),
        }
    }

    /// Parameter sets of this model for tests and examples.
    pub fn sample_cameras(self) -> Vec<Camera> {
        match self {
            ProjectionModel::Perspective => perspective::sample_cameras(),
            ProjectionModel::Stereographic => stereographic::sample_cameras(),
            ProjectionModel::Equidistant => equidistant::sample_cameras(),
            ProjectionModel::Orthogonal => orthogonal::sample_cameras(),
            ProjectionModel::Equisolid => equisolid::sample_cameras(),
        }
    }
}

impl fmt::Display for ProjectionModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Number of intrinsic parameters in [`Camera::intrinsics`] order.
pub const N_INTRINSICS: usize = 4 + N_DISTORTION;
/// Names of the intrinsics, in the order of [`Camera::intrinsics`].
pub const INTRINSIC_NAMES: [&str; N_INTRINSICS] = ["cx", "cy", "xh", "yh", "k1", "k2", "k3", "k4", "p1", "p2"];

/// A real camera: projection model, principal distances, principal point and
/// distortion (eq 3), and its image size in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub model: ProjectionModel,
    pub image_size: [u32; 2],
    pub cx: f64,
    pub cy: f64,
    pub xh: f64,
    pub yh: f64,
    pub distortion: Distortion,
    /// Largest angle φ off the axis (radians) the camera images: the model's domain
    /// ([`ProjectionModel::max_angle`]) or less, the *trusted field*, where the distortion
    /// polynomial stops increasing and folds back ([`Camera::trusted`]). Rays beyond it have
    /// no image: `project` gives `None`, `unproject` gives `None` for pixels whose ray lies
    /// beyond it.
    pub max_angle: f64,
}

/// Jacobians of [`Camera::project`]: rows are (u, v).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProjectionJacobians {
    /// ∂pixel/∂ray.
    pub ray: [[f64; 3]; 2],
    /// ∂pixel/∂intrinsics in [`INTRINSIC_NAMES`] order.
    pub intrinsics: [[f64; N_INTRINSICS]; 2],
}

impl Camera {
    pub fn new(
        model: ProjectionModel,
        image_size: [u32; 2],
        cx: f64,
        cy: f64,
        xh: f64,
        yh: f64,
        distortion: Distortion,
    ) -> Self {
        Camera { model, image_size, cx, cy, xh, yh, distortion, max_angle: model.max_angle() }
    }

    /// cos of [`max_angle`](Self::max_angle) where it cuts into the model's domain; `None`
    /// where the model's domain is the limit.
    pub fn cos_max_angle(&self) -> Option<f64> {
        (self.max_angle < self.model.max_angle()).then(|| self.max_angle.cos())
    }

    /// Whether a ray (any length) lies beyond the trusted field.
    #[inline]
    fn beyond_field(&self, ray: DVec3, n: f64) -> bool {
        self.max_angle < self.model.max_angle() && ray.z < n * self.max_angle.cos()
    }

    /// Intrinsics as a vector in [`INTRINSIC_NAMES`] order.
    pub fn intrinsics(&self) -> [f64; N_INTRINSICS] {
        let d = self.distortion.to_array();
        [self.cx, self.cy, self.xh, self.yh, d[0], d[1], d[2], d[3], d[4], d[5]]
    }

    /// The same lens on a sensor binned `factor`×: the image size divided, pixel centres kept at
    /// integer coordinates (a point at x in this camera is at (x + 0.5)/factor − 0.5 in the
    /// binned one).
    pub fn binned(&self, factor: u32) -> Self {
        let f = factor.max(1) as f64;
        Camera {
            image_size: self.image_size.map(|n| (n / factor.max(1)).max(1)),
            cx: self.cx / f,
            cy: self.cy / f,
            xh: (self.xh + 0.5) / f - 0.5,
            yh: (self.yh + 0.5) / f - 0.5,
            ..*self
        }
    }

    /// The same camera with intrinsics replaced (in [`INTRINSIC_NAMES`] order).
    pub fn with_intrinsics(&self, p: [f64; N_INTRINSICS]) -> Self {
        Camera {
            cx: p[0],
            cy: p[1],
            xh: p[2],
            yh: p[3],
            distortion: Distortion::from_array([p[4], p[5], p[6], p[7], p[8], p[9]]),
            ..*self
        }
    }

    /// Ideal normalised coordinates (x*, y*) of a ray, `None` outside the model's domain.
    pub fn ideal(&self, ray: DVec3) -> Option<DVec2> {
        let n = ray.length();
        if !n.is_finite() || n == 0.0 {
            return None;
        }
        let rho = (ray.x * ray.x + ray.y * ray.y).sqrt();
        if ray.z < 0.0 && rho <= 1e-12 * n {
            return None; // within 1e-12 rad of φ = 180°: no model images it
        }
        if self.beyond_field(ray, n) {
            return None;
        }
        let s = self.model.radial_scale(rho, ray.z, n)?;
        Some(ray.truncate() * s)
    }

    /// Pixel of a ray (eq 3), `None` where the model cannot image it. The pixel may lie
    /// outside the image; see [`Camera::contains`].
    pub fn project(&self, ray: DVec3) -> Option<DVec2> {
        let ideal = self.ideal(ray)?;
        let d = self.distortion.apply(ideal);
        let px = DVec2::new(self.cx * d.x + self.xh, self.cy * d.y + self.yh);
        px.is_finite().then_some(px)
    }

    /// Pixel with analytic Jacobians w.r.t. the ray and the intrinsics.
    pub fn project_with_jacobians(&self, ray: DVec3) -> Option<(DVec2, ProjectionJacobians)> {
        if self.beyond_field(ray, ray.length()) {
            return None;
        }
        let (ideal, j_ideal) = ideal_with_jacobian(self.model, ray)?;
        let (d, j_dist, j_coeff) = self.distortion.apply_with_jacobians(ideal);
        let px = DVec2::new(self.cx * d.x + self.xh, self.cy * d.y + self.yh);
        if !px.is_finite() {
            return None;
        }
        let scale = [self.cx, self.cy];
        let mut j_ray = [[0.0; 3]; 2];
        for (row, jr) in j_ray.iter_mut().enumerate() {
            for (col, v) in jr.iter_mut().enumerate() {
                // ∂d_row/∂ray_col = Σ_k ∂d_row/∂ideal_k · ∂ideal_k/∂ray_col
                let dd = j_dist.col(0)[row] * j_ideal[0][col] + j_dist.col(1)[row] * j_ideal[1][col];
                *v = scale[row] * dd;
            }
        }
        let mut j_int = [[0.0; N_INTRINSICS]; 2];
        j_int[0][0] = d.x;
        j_int[1][1] = d.y;
        j_int[0][2] = 1.0;
        j_int[1][3] = 1.0;
        for k in 0..N_DISTORTION {
            j_int[0][4 + k] = self.cx * j_coeff[0][k];
            j_int[1][4 + k] = self.cy * j_coeff[1][k];
        }
        Some((px, ProjectionJacobians { ray: j_ray, intrinsics: j_int }))
    }

    /// Unit ray of a pixel: inverse of eq 3 (distortion removed by Newton's method)
    /// and of Table 1. `None` where the inversion does not converge or the point lies
    /// outside what the model can image.
    pub fn unproject(&self, px: DVec2) -> Option<DVec3> {
        if !px.is_finite() || self.cx == 0.0 || self.cy == 0.0 {
            return None;
        }
        let distorted = DVec2::new((px.x - self.xh) / self.cx, (px.y - self.yh) / self.cy);
        let ideal = self.distortion.remove(distorted)?;
        let ray = ray_of_ideal(self.model, ideal)?;
        (!self.beyond_field(ray, 1.0)).then_some(ray)
    }

    /// Whether a pixel lies in [0, w−1] × [0, h−1], where bilinear interpolation has
    /// its four neighbours (FORMATS.md).
    pub fn contains(&self, px: DVec2) -> bool {
        px.x >= 0.0
            && px.y >= 0.0
            && px.x <= (self.image_size[0] as f64 - 1.0)
            && px.y <= (self.image_size[1] as f64 - 1.0)
    }

    /// Pixels per radian at the image centre, the mean over both axes: the angular
    /// resolution of the optical axis, r*'(0)·c.
    pub fn central_resolution(&self) -> f64 {
        self.model.radius_derivative(0.0) * 0.5 * (self.cx.abs() + self.cy.abs())
    }
}

/// (ρ, φ, |X|²) of a ray inside the model's domain.
fn polar(model: ProjectionModel, ray: DVec3) -> Option<(f64, f64, f64)> {
    let n2 = ray.length_squared();
    if !n2.is_finite() || n2 == 0.0 {
        return None;
    }
    let rho = (ray.x * ray.x + ray.y * ray.y).sqrt();
    let phi = rho.atan2(ray.z);
    model.in_domain(phi).then_some((rho, phi, n2))
}

/// Ray → (x*, y*) with its 2×3 Jacobian.
fn ideal_with_jacobian(model: ProjectionModel, ray: DVec3) -> Option<(DVec2, [[f64; 3]; 2])> {
    let (rho, phi, n2) = polar(model, ray)?;
    let (x, y, z) = (ray.x, ray.y, ray.z);
    let r = model.radius(phi);
    let dr = model.radius_derivative(phi);
    if rho <= 1e-12 * n2.sqrt() {
        // On the axis (z > 0 here: φ = π is outside every domain): x* → r*'(0) X / Z.
        let s = dr / z;
        return Some((DVec2::new(s * x, s * y), [[s, 0.0, 0.0], [0.0, s, 0.0]]));
    }
    let s = r / rho;
    // ∂s/∂X = X q, ∂s/∂Y = Y q, ∂s/∂Z = −r*'/|X|² with q = (r*' Z/|X|² − s)/ρ².
    let q = (dr * z / n2 - s) / (rho * rho);
    let ds_dz = -dr / n2;
    let j = [[s + x * x * q, x * y * q, x * ds_dz], [x * y * q, s + y * y * q, y * ds_dz]];
    Some((DVec2::new(s * x, s * y), j))
}

/// (x*, y*) → unit ray (inverse column of Table 1).
pub(crate) fn ray_of_ideal(model: ProjectionModel, ideal: DVec2) -> Option<DVec3> {
    let r = ideal.length();
    let phi = model.angle(r)?;
    if !model.in_domain(phi) {
        return None;
    }
    if r == 0.0 {
        return Some(DVec3::Z);
    }
    let k = phi.sin() / r;
    Some(DVec3::new(k * ideal.x, k * ideal.y, phi.cos()))
}
