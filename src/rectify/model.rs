//! The rectification models of the virtual camera (section 3, eq 5–10, ERRATA.md).
//!
//! Virtual-camera coordinates have their x-axis along the baseline, so each epipolar
//! plane is a plane of constant β = atan2(Y, Z); ψ = atan2(X, sqrt(Y² + Z²)) is the
//! angle within the plane.

use glam::{DVec2, DVec3};
use std::f64::consts::{FRAC_PI_2, PI};
use std::fmt;

/// A rectification model T_V (eq 5): virtual ray ↔ normalised virtual coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RectificationModel {
    /// Eq 7–8: x* = ψ, y* = β.
    EpipolarEquidistant,
    /// Eq 9–10: x* = tan(ψ/2), y* = tan(β/2).
    EpipolarStereographic,
    /// The classical case: x* = X/Z, y* = Y/Z (field of view below 180°).
    Perspective,
    /// Roy et al.: x* = tan ψ, y* = β.
    Cylindrical,
}

impl RectificationModel {
    pub const ALL: [RectificationModel; 4] = [
        RectificationModel::EpipolarEquidistant,
        RectificationModel::EpipolarStereographic,
        RectificationModel::Perspective,
        RectificationModel::Cylindrical,
    ];

    pub fn name(self) -> &'static str {
        match self {
            RectificationModel::EpipolarEquidistant => "epipolar-equidistant",
            RectificationModel::EpipolarStereographic => "epipolar-stereographic",
            RectificationModel::Perspective => "perspective",
            RectificationModel::Cylindrical => "cylindrical",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }

    /// The id the WGSL code switches on (`shaders/virtual.wgsl`).
    pub fn gpu_id(self) -> u32 {
        self as u32
    }

    /// (∂x*/∂ψ, ∂y*/∂β) at the centre: how many normalised units one radian is there.
    pub fn angular_scale(self) -> DVec2 {
        match self {
            RectificationModel::EpipolarStereographic => DVec2::splat(0.5),
            _ => DVec2::ONE,
        }
    }

    /// Range of x* and y* the inverse accepts (each side symmetric).
    pub fn domain(self) -> DVec2 {
        match self {
            RectificationModel::EpipolarEquidistant => DVec2::new(FRAC_PI_2, PI),
            RectificationModel::EpipolarStereographic => DVec2::new(1.0, f64::INFINITY),
            RectificationModel::Perspective => DVec2::splat(f64::INFINITY),
            RectificationModel::Cylindrical => DVec2::new(f64::INFINITY, PI),
        }
    }

    /// Largest |x*|, |y*| a default virtual image covers. Perspective and cylindrical
    /// images grow without bound towards 90°, so their defaults stop at ±60° / ±70°;
    /// epipolar-stereographic rows grow without bound towards β = ±180°: stop at ±160°.
    pub fn default_extent(self) -> DVec2 {
        match self {
            RectificationModel::EpipolarStereographic => DVec2::new(1.0, 80f64.to_radians().tan()),
            RectificationModel::Perspective => DVec2::splat(60f64.to_radians().tan()),
            RectificationModel::Cylindrical => DVec2::new(70f64.to_radians().tan(), PI),
            m => m.domain(),
        }
    }

    /// Virtual ray → (x*, y*); `None` where the model has no image of it.
    pub fn project(self, v: DVec3) -> Option<DVec2> {
        if !v.is_finite() || v == DVec3::ZERO {
            return None;
        }
        let yz = v.y.hypot(v.z);
        let p = match self {
            RectificationModel::EpipolarEquidistant => DVec2::new(v.x.atan2(yz), v.y.atan2(v.z)),
            RectificationModel::EpipolarStereographic => {
                // eq 9, with tan(β/2) = (sqrt(Y²+Z²) − Z)/Y behind the camera (no cancellation)
                let x = v.x / (v.length() + yz);
                let y = if v.z >= 0.0 {
                    v.y / (yz + v.z)
                } else if v.y != 0.0 {
                    (yz - v.z) / v.y
                } else {
                    return None;
                };
                DVec2::new(x, y)
            }
            RectificationModel::Perspective => {
                if v.z <= 0.0 {
                    return None;
                }
                DVec2::new(v.x / v.z, v.y / v.z)
            }
            RectificationModel::Cylindrical => {
                if yz == 0.0 {
                    return None;
                }
                DVec2::new(v.x / yz, v.y.atan2(v.z))
            }
        };
        p.is_finite().then_some(p)
    }

    /// (x*, y*) → unit virtual ray; `None` outside [`domain`](Self::domain).
    pub fn unproject(self, n: DVec2) -> Option<DVec3> {
        Some(self.ray_from_factors(self.column_factors(n.x)?, self.row_factors(n.y)?))
    }

    /// Every inverse here is separable: T_V⁻¹(x*, y*) ∝ (a, b·c, b·d) with (a, b) depending
    /// on the column x* only and (c, d) on the row y* only, so a look-up table needs
    /// trigonometry once per column and once per row. This is (a, b).
    pub fn column_factors(self, x: f64) -> Option<(f64, f64)> {
        if !x.is_finite() || x.abs() > self.domain().x {
            return None;
        }
        Some(match self {
            // eq 8: (sin x, cos x sin y, cos x cos y)
            RectificationModel::EpipolarEquidistant => (x.sin(), x.cos()),
            // eq 10 (ERRATA.md): X = 2x/(1 + x²), s = (1 − x²)/(1 + x²)
            RectificationModel::EpipolarStereographic => (2.0 * x / (1.0 + x * x), (1.0 - x * x) / (1.0 + x * x)),
            RectificationModel::Perspective => (x, 1.0),
            // ψ = atan x: (sin ψ, cos ψ sin β, cos ψ cos β)
            RectificationModel::Cylindrical => {
                let c = 1.0 / (1.0 + x * x).sqrt();
                (x * c, c)
            }
        })
    }

    /// (c, d) of [`column_factors`](Self::column_factors), from the row y*.
    pub fn row_factors(self, y: f64) -> Option<(f64, f64)> {
        if !y.is_finite() || y.abs() > self.domain().y {
            return None;
        }
        Some(match self {
            RectificationModel::EpipolarEquidistant | RectificationModel::Cylindrical => (y.sin(), y.cos()),
            RectificationModel::EpipolarStereographic => (2.0 * y / (1.0 + y * y), (1.0 - y * y) / (1.0 + y * y)),
            RectificationModel::Perspective => (y, 1.0),
        })
    }

    /// The unit ray (a, b·c, b·d) of column and row factors.
    pub fn ray_from_factors(self, (a, b): (f64, f64), (c, d): (f64, f64)) -> DVec3 {
        let v = DVec3::new(a, b * c, b * d);
        match self {
            RectificationModel::Perspective => v.normalize(),
            _ => v,
        }
    }
}

impl fmt::Display for RectificationModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}
