//! The projection models of Table 1 with the interior orientation of eq 3.
//!
//! Every model maps a camera ray X = (X, Y, Z) to normalised coordinates
//! x* = r*(φ) cos α, y* = r*(φ) sin α with φ = atan2(ρ, Z), α = atan2(Y, X) and
//! ρ = sqrt(X² + Y²) (ERRATA.md: atan2 everywhere, so rays past 90° work), then
//! distorts them (ERRATA.md) and scales to pixels: x' = c_x x_d + x'_H (eq 3).

pub mod distortion;
pub mod ds;
pub mod equidistant;
pub mod equisolid;
pub mod eucm;
pub mod orthogonal;
pub mod perspective;
pub mod stereographic;
pub mod trusted;
pub mod ucm;

pub use distortion::{Distortion, N_DISTORTION};

use glam::{DVec2, DVec3};
use std::fmt;

/// The parameters of a projection model beyond Table 1's: ucm [ξ, –], eucm [α, β], ds [ξ, α];
/// unused (zero) for Table 1's five models.
pub type Shape = [f64; 2];

/// What each model's file provides: the radial law r*(φ) of the model (Table 1, or the
/// unified family of INTEROP.md) with its derivatives, inverse and domain, the names and
/// domain of its [`Shape`] parameters, and sample parameter sets for the generic tests.
pub trait Projection {
    /// The name used in calibration@1 files and on the command line.
    fn name(&self) -> &'static str;

    /// The calibration@1 keys of the shape parameters, in [`Shape`] order.
    fn shape_names(&self) -> &'static [&'static str] {
        &[]
    }

    /// The shape a camera of this model gets unless given one (a start that needs no guess).
    fn default_shape(&self) -> Shape {
        [0.0, 0.0]
    }

    /// Whether `shape` is inside the model's parameter domain; `Err` names the parameter and
    /// the range.
    fn check_shape(&self, _shape: Shape) -> Result<(), (&'static str, String)> {
        Ok(())
    }

    /// Largest angle φ off the optical axis the model can image (at or past it: none).
    fn max_angle(&self, shape: Shape) -> f64;

    /// Whether a ray at angle φ ≥ 0 off the axis has an image.
    fn in_domain(&self, phi: f64, shape: Shape) -> bool {
        phi < self.max_angle(shape)
    }

    /// r*(φ) (no domain check).
    fn radius(&self, phi: f64, shape: Shape) -> f64;

    /// dr*/dφ.
    fn radius_derivative(&self, phi: f64, shape: Shape) -> f64;

    /// ∂r*/∂shape at fixed φ.
    fn radius_shape_derivative(&self, _phi: f64, _shape: Shape) -> [f64; 2] {
        [0.0, 0.0]
    }

    /// r*(φ)/ρ of a ray given by ρ = sqrt(X² + Y²), Z and |X|, in closed forms without
    /// trigonometry where they exist; `None` outside the domain.
    fn radial_scale(&self, rho: f64, z: f64, n: f64, shape: Shape) -> Option<f64>;

    /// (r*(φ), dr*/dφ, ∂r*/∂shape) of a ray given by ρ, Z and |X| (φ = atan2(ρ, Z)), for the
    /// Jacobians; `None` outside the domain. Models with closed forms in ρ, Z and |X| give
    /// them here (no trigonometry, the domain of [`radial_scale`](Self::radial_scale)); the
    /// default goes through φ.
    fn radius_with_derivatives(&self, rho: f64, z: f64, _n: f64, shape: Shape) -> Option<(f64, f64, [f64; 2])> {
        let phi = rho.atan2(z);
        self.in_domain(phi, shape).then(|| {
            (self.radius(phi, shape), self.radius_derivative(phi, shape), self.radius_shape_derivative(phi, shape))
        })
    }

    /// φ(r*), the inverse; `None` for a radius the model never reaches.
    fn angle(&self, r: f64, shape: Shape) -> Option<f64>;

    /// Parameter sets of this model for tests and examples.
    fn sample_cameras(&self) -> Vec<Camera>;
}

/// The one list of models: the enum, [`ProjectionModel::EVERY`] and the one dispatch (each
/// method a `match` that hands the call to the model file's [`Projection`], statically). A
/// new model is a file implementing [`Projection`] and a line here (and its case in
/// `shaders/camera.wgsl`, which switches on [`ProjectionModel::gpu_id`], the line's position).
macro_rules! projection_models {
    ($($(#[$attr:meta])* $variant:ident => $file:ident::$formulas:ident,)*) => {
        /// A projection model: Table 1's five, and the unified, enhanced unified and double
        /// sphere models of other tools (INTEROP.md), whose [`Shape`] parameters live in the
        /// [`Camera`].
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum ProjectionModel {
            $($(#[$attr])* $variant,)*
        }

        impl ProjectionModel {
            /// Every model, in the order of the list (the GPU ids).
            pub const EVERY: [ProjectionModel; [$(stringify!($variant)),*].len()] = [$(ProjectionModel::$variant,)*];

            /// The model's formulas, for code generic over [`Projection`].
            pub fn projection(self) -> &'static dyn Projection {
                match self {
                    $(ProjectionModel::$variant => &$file::$formulas,)*
                }
            }

            /// See [`Projection::name`].
            pub fn name(self) -> &'static str {
                match self { $(ProjectionModel::$variant => $file::$formulas.name(),)* }
            }

            /// See [`Projection::shape_names`].
            pub fn shape_names(self) -> &'static [&'static str] {
                match self { $(ProjectionModel::$variant => $file::$formulas.shape_names(),)* }
            }

            /// See [`Projection::default_shape`].
            pub fn default_shape(self) -> Shape {
                match self { $(ProjectionModel::$variant => $file::$formulas.default_shape(),)* }
            }

            /// See [`Projection::check_shape`].
            pub fn check_shape(self, shape: Shape) -> Result<(), (&'static str, String)> {
                match self { $(ProjectionModel::$variant => $file::$formulas.check_shape(shape),)* }
            }

            /// See [`Projection::max_angle`].
            pub fn max_angle(self, shape: Shape) -> f64 {
                match self { $(ProjectionModel::$variant => $file::$formulas.max_angle(shape),)* }
            }

            /// Whether a ray at angle φ off the axis has an image ([`Projection::in_domain`]
            /// for φ ≥ 0).
            pub fn in_domain(self, phi: f64, shape: Shape) -> bool {
                phi >= 0.0 && match self { $(ProjectionModel::$variant => $file::$formulas.in_domain(phi, shape),)* }
            }

            /// See [`Projection::radius`].
            #[inline]
            pub fn radius(self, phi: f64, shape: Shape) -> f64 {
                match self { $(ProjectionModel::$variant => $file::$formulas.radius(phi, shape),)* }
            }

            /// See [`Projection::radius_derivative`].
            #[inline]
            pub fn radius_derivative(self, phi: f64, shape: Shape) -> f64 {
                match self { $(ProjectionModel::$variant => $file::$formulas.radius_derivative(phi, shape),)* }
            }

            /// See [`Projection::radius_shape_derivative`].
            pub fn radius_shape_derivative(self, phi: f64, shape: Shape) -> [f64; 2] {
                match self { $(ProjectionModel::$variant => $file::$formulas.radius_shape_derivative(phi, shape),)* }
            }

            /// See [`Projection::radial_scale`]; equal to `radius(atan2(ρ, Z)) / ρ`
            /// (tests/camera.rs checks it).
            #[inline]
            pub fn radial_scale(self, rho: f64, z: f64, n: f64, shape: Shape) -> Option<f64> {
                match self { $(ProjectionModel::$variant => $file::$formulas.radial_scale(rho, z, n, shape),)* }
            }

            /// See [`Projection::radius_with_derivatives`].
            #[inline]
            pub fn radius_with_derivatives(self, rho: f64, z: f64, n: f64, shape: Shape) -> Option<(f64, f64, [f64; 2])> {
                match self { $(ProjectionModel::$variant => $file::$formulas.radius_with_derivatives(rho, z, n, shape),)* }
            }

            /// See [`Projection::angle`].
            #[inline]
            pub fn angle(self, r: f64, shape: Shape) -> Option<f64> {
                match self { $(ProjectionModel::$variant => $file::$formulas.angle(r, shape),)* }
            }

            /// See [`Projection::sample_cameras`].
            pub fn sample_cameras(self) -> Vec<Camera> {
                match self { $(ProjectionModel::$variant => $file::$formulas.sample_cameras(),)* }
            }
        }
    };
}

projection_models! {
    Perspective => perspective::Perspective,
    Stereographic => stereographic::Stereographic,
    Equidistant => equidistant::Equidistant,
    Orthogonal => orthogonal::Orthogonal,
    Equisolid => equisolid::Equisolid,
    /// Unified camera model (Kalibr omni, OpenCV omnidir): ξ.
    Ucm => ucm::Ucm,
    /// Enhanced unified camera model (basalt, Kalibr eucm): α, β.
    Eucm => eucm::Eucm,
    /// Double sphere (basalt, Kalibr ds): ξ, α.
    Ds => ds::Ds,
}

impl ProjectionModel {
    /// Table 1's five models, the paper's (`--model auto` tries [`EVERY`](Self::EVERY)).
    pub const TABLE_1: [ProjectionModel; 5] = [
        ProjectionModel::Perspective,
        ProjectionModel::Stereographic,
        ProjectionModel::Equidistant,
        ProjectionModel::Orthogonal,
        ProjectionModel::Equisolid,
    ];

    pub fn from_name(name: &str) -> Option<Self> {
        Self::EVERY.into_iter().find(|m| m.name() == name)
    }

    /// The id the WGSL camera code switches on (`shaders/camera.wgsl`).
    pub fn gpu_id(self) -> u32 {
        self as u32
    }
}

impl fmt::Display for ProjectionModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Number of intrinsic parameters in [`Camera::intrinsics`] order.
pub const N_INTRINSICS: usize = 4 + N_DISTORTION + 2;
/// Names of the intrinsics, in the order of [`Camera::intrinsics`]; `s1`, `s2` are the
/// model's [`Shape`] (named by [`ProjectionModel::shape_names`] in files).
pub const INTRINSIC_NAMES: [&str; N_INTRINSICS] =
    ["cx", "cy", "xh", "yh", "k1", "k2", "k3", "k4", "p1", "p2", "s1", "s2"];
/// Index of the first shape parameter in [`Camera::intrinsics`].
pub const SHAPE_START: usize = 4 + N_DISTORTION;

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
    /// The projection model's own parameters ([`Shape`]; zero for Table 1's models).
    pub shape: Shape,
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
        let shape = model.default_shape();
        Camera { model, image_size, cx, cy, xh, yh, distortion, max_angle: model.max_angle(shape), shape }
    }

    /// The same camera with the model's shape parameters replaced (its field follows the new
    /// domain: call [`trusted`](Self::trusted) again where the distortion may fold).
    pub fn with_shape(&self, shape: Shape) -> Self {
        Camera { shape, max_angle: self.model.max_angle(shape), ..*self }
    }

    /// The model's domain: the largest angle off the axis it images with this shape.
    pub fn domain_angle(&self) -> f64 {
        self.model.max_angle(self.shape)
    }

    /// cos of [`max_angle`](Self::max_angle) where it cuts into the model's domain; `None`
    /// where the model's domain is the limit.
    pub fn cos_max_angle(&self) -> Option<f64> {
        (self.max_angle < self.domain_angle()).then(|| self.max_angle.cos())
    }

    /// Whether a ray (any length) lies beyond the trusted field.
    #[inline]
    fn beyond_field(&self, ray: DVec3, n: f64) -> bool {
        if ray.z >= 0.0 && self.max_angle > 1.571 {
            // a field wider than 90° (cos < 0) holds every ray with Z ≥ 0: decided without
            // the model's domain angle (trigonometry for ucm, eucm and ds)
            return false;
        }
        self.max_angle < self.domain_angle() && ray.z < n * self.max_angle.cos()
    }

    /// Intrinsics as a vector in [`INTRINSIC_NAMES`] order.
    pub fn intrinsics(&self) -> [f64; N_INTRINSICS] {
        let d = self.distortion.to_array();
        [self.cx, self.cy, self.xh, self.yh, d[0], d[1], d[2], d[3], d[4], d[5], self.shape[0], self.shape[1]]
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
            shape: [p[10], p[11]],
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
        let s = self.model.radial_scale(rho, ray.z, n, self.shape)?;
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
    #[inline]
    pub fn project_with_jacobians(&self, ray: DVec3) -> Option<(DVec2, ProjectionJacobians)> {
        if self.beyond_field(ray, ray.length()) {
            return None;
        }
        let (ideal, j_ideal, d_shape) = ideal_with_jacobian(self.model, self.shape, ray)?;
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
        // ∂pixel/∂shape = c · J_dist · ∂x*/∂shape
        for (k, dx) in d_shape.iter().enumerate() {
            let dd = j_dist * *dx;
            j_int[0][SHAPE_START + k] = self.cx * dd.x;
            j_int[1][SHAPE_START + k] = self.cy * dd.y;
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
        let ray = ray_of_ideal(self.model, self.shape, ideal)?;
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
        self.model.radius_derivative(0.0, self.shape) * 0.5 * (self.cx.abs() + self.cy.abs())
    }
}

/// Ray → (x*, y*) with its 2×3 Jacobian and ∂(x*, y*)/∂shape.
fn ideal_with_jacobian(model: ProjectionModel, shape: Shape, ray: DVec3) -> Option<(DVec2, [[f64; 3]; 2], [DVec2; 2])> {
    let n2 = ray.length_squared();
    if !n2.is_finite() || n2 == 0.0 {
        return None;
    }
    let (x, y, z) = (ray.x, ray.y, ray.z);
    let (rho, n) = ((x * x + y * y).sqrt(), n2.sqrt());
    if z < 0.0 && rho <= 1e-12 * n {
        return None; // within 1e-12 rad of φ = 180°, as in `Camera::ideal`
    }
    let (r, dr, dshape_r) = model.radius_with_derivatives(rho, z, n, shape)?;
    if rho <= 1e-12 * n {
        // On the axis (z > 0 here: φ = π is outside every domain): x* → r*'(0) X / Z.
        let s = dr / z;
        return Some((DVec2::new(s * x, s * y), [[s, 0.0, 0.0], [0.0, s, 0.0]], [DVec2::ZERO; 2]));
    }
    let s = r / rho;
    // ∂s/∂X = X q, ∂s/∂Y = Y q, ∂s/∂Z = −r*'/|X|² with q = (r*' Z/|X|² − s)/ρ².
    let q = (dr * z / n2 - s) / (rho * rho);
    let ds_dz = -dr / n2;
    let j = [[s + x * x * q, x * y * q, x * ds_dz], [x * y * q, s + y * y * q, y * ds_dz]];
    let dshape = dshape_r.map(|d| DVec2::new(x, y) * (d / rho));
    Some((DVec2::new(s * x, s * y), j, dshape))
}

/// (x*, y*) → unit ray (the inverse of the model).
pub(crate) fn ray_of_ideal(model: ProjectionModel, shape: Shape, ideal: DVec2) -> Option<DVec3> {
    let r = ideal.length();
    let phi = model.angle(r, shape)?;
    if !model.in_domain(phi, shape) {
        return None;
    }
    if r == 0.0 {
        return Some(DVec3::Z);
    }
    let k = phi.sin() / r;
    Some(DVec3::new(k * ideal.x, k * ideal.y, phi.cos()))
}
