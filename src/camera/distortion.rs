//! Radial + tangential distortion on normalised coordinates (ERRATA.md, eq 3).
//!
//! x_d = x*(1 + k1 r² + k2 r⁴ + k3 r⁶ + k4 r⁸) + 2 p1 x* y* + p2 (r² + 2 x*²)
//! y_d = y*(1 + k1 r² + k2 r⁴ + k3 r⁶ + k4 r⁸) + p1 (r² + 2 y*²) + 2 p2 x* y*
//!
//! With the equidistant model and p1 = p2 = 0 this is Kannala–Brandt (OpenCV fisheye,
//! Kalibr pinhole-equi, basalt kb4): x_d = θ(1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸).

use glam::{DMat2, DVec2};
use serde::{Deserialize, Serialize};

/// Number of distortion coefficients (k1, k2, k3, k4, p1, p2).
pub const N_DISTORTION: usize = 6;

/// Distortion coefficients of ERRATA.md; all zero means no distortion.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Distortion {
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
    /// The r⁸ term (absent from older calibration@1 files: 0 there).
    #[serde(default)]
    pub k4: f64,
    pub p1: f64,
    pub p2: f64,
}

impl Distortion {
    /// No distortion.
    pub const NONE: Distortion = Distortion { k1: 0.0, k2: 0.0, k3: 0.0, k4: 0.0, p1: 0.0, p2: 0.0 };

    /// Names in [`to_array`](Self::to_array) order.
    pub const NAMES: [&'static str; N_DISTORTION] = ["k1", "k2", "k3", "k4", "p1", "p2"];

    /// Coefficients in the order k1, k2, k3, k4, p1, p2.
    pub fn to_array(&self) -> [f64; N_DISTORTION] {
        [self.k1, self.k2, self.k3, self.k4, self.p1, self.p2]
    }

    pub fn from_array(a: [f64; N_DISTORTION]) -> Self {
        Distortion { k1: a[0], k2: a[1], k3: a[2], k4: a[3], p1: a[4], p2: a[5] }
    }

    pub fn is_none(&self) -> bool {
        self.to_array().iter().all(|&k| k == 0.0)
    }

    /// Whether the tangential terms are zero (then the distortion is radial: it scales the
    /// ideal point and the fold is the same along every azimuth).
    pub fn is_radial(&self) -> bool {
        self.p1 == 0.0 && self.p2 == 0.0
    }

    /// 1 + k1 r² + k2 r⁴ + k3 r⁶ + k4 r⁸ and its derivative with respect to r².
    #[inline]
    pub fn radial_factor(&self, r2: f64) -> (f64, f64) {
        let f = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * (self.k3 + r2 * self.k4)));
        let df = self.k1 + r2 * (2.0 * self.k2 + r2 * (3.0 * self.k3 + 4.0 * r2 * self.k4));
        (f, df)
    }

    /// Ideal normalised point → distorted normalised point.
    pub fn apply(&self, p: DVec2) -> DVec2 {
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * (self.k3 + r2 * self.k4)));
        DVec2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// The distorted point, its Jacobian w.r.t. the ideal point and w.r.t.
    /// (k1, k2, k3, k4, p1, p2) as two rows.
    pub fn apply_with_jacobians(&self, p: DVec2) -> (DVec2, DMat2, [[f64; N_DISTORTION]; 2]) {
        let (x, y) = (p.x, p.y);
        let r2 = x * x + y * y;
        let (radial, d_radial) = self.radial_factor(r2);
        let dxd_dx = radial + 2.0 * x * x * d_radial + 2.0 * self.p1 * y + 6.0 * self.p2 * x;
        let dxd_dy = 2.0 * x * y * d_radial + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let dyd_dx = 2.0 * x * y * d_radial + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let dyd_dy = radial + 2.0 * y * y * d_radial + 6.0 * self.p1 * y + 2.0 * self.p2 * x;
        let j_point = DMat2::from_cols(DVec2::new(dxd_dx, dyd_dx), DVec2::new(dxd_dy, dyd_dy));
        let r4 = r2 * r2;
        let j_coeff = [
            [x * r2, x * r4, x * r4 * r2, x * r4 * r4, 2.0 * x * y, r2 + 2.0 * x * x],
            [y * r2, y * r4, y * r4 * r2, y * r4 * r4, r2 + 2.0 * y * y, 2.0 * x * y],
        ];
        (self.apply(p), j_point, j_coeff)
    }

    /// Inverse of [`apply`](Self::apply) by Newton's method. `None` where it does
    /// not converge or where the distortion folds over (non-positive Jacobian):
    /// such a point has no unique ideal point.
    pub fn remove(&self, distorted: DVec2) -> Option<DVec2> {
        if !distorted.is_finite() {
            return None;
        }
        if self.is_none() {
            return Some(distorted);
        }
        let tolerance = 1e-15 * (1.0 + distorted.length());
        let mut p = distorted;
        for _ in 0..60 {
            let (d, j, _) = self.apply_with_jacobians(p);
            let residual = d - distorted;
            let det = j.determinant();
            if det.is_nan() || det <= 0.0 {
                return None;
            }
            if residual.length() <= tolerance {
                return Some(p);
            }
            p -= j.inverse() * residual;
            if !p.is_finite() {
                return None;
            }
        }
        // Accept a last iterate that meets a slightly looser bound (round-off).
        let (d, j, _) = self.apply_with_jacobians(p);
        ((d - distorted).length() <= 1e3 * tolerance && j.determinant() > 0.0).then_some(p)
    }
}
