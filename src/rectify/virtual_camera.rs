//! The virtual stereo camera (section 3.1, eq 5–6) and its `rectification@1` file.

use super::RectificationModel;
use crate::error::{Error, Result};
use crate::io::json;
use crate::rig::{Side, StereoRig};
use glam::{DMat3, DVec2, DVec3};
use serde_json::json;
use std::path::Path;

pub const RECTIFICATION_FORMAT: &str = "fisheye-stereo/rectification@1";

/// Largest virtual image side the default rule or a user may ask for.
pub const MAX_VIRTUAL_SIDE: u32 = 16384;

/// The virtual stereo camera: one rectification model, one interior orientation
/// (eq 5) and one orientation shared by both virtual cameras (eq 6).
#[derive(Debug, Clone, PartialEq)]
pub struct VirtualStereo {
    pub model: RectificationModel,
    pub size: [u32; 2],
    /// c_xV, c_yV of eq 5.
    pub cx: f64,
    pub cy: f64,
    /// x_HV, y_HV of eq 5.
    pub xh: f64,
    pub yh: f64,
    /// R_{C,V} of the left camera: X_CL = left_rotation · X_V (columns: virtual axes).
    pub left_rotation: DMat3,
    /// R_{C,V} of the right camera: relative.rotation · left_rotation.
    pub right_rotation: DMat3,
    pub baseline: f64,
}

/// What a user may fix of the virtual camera; everything else follows the default rule
/// of [`VirtualStereo::for_rig`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VirtualOptions {
    pub size: Option<[u32; 2]>,
    pub cx: Option<f64>,
    pub cy: Option<f64>,
    pub xh: Option<f64>,
    pub yh: Option<f64>,
}

impl VirtualOptions {
    /// Options from the values a user gives one by one (the CLI's `--width --height --cx
    /// --cy --xh --yh`, Python's keywords), checked: sizes 1..=[`MAX_VIRTUAL_SIDE`], both or
    /// neither; positive principal distances; a finite principal point. Errors name the flag.
    pub fn from_values(
        width: Option<u32>,
        height: Option<u32>,
        cx: Option<f64>,
        cy: Option<f64>,
        xh: Option<f64>,
        yh: Option<f64>,
    ) -> Result<Self> {
        let max = MAX_VIRTUAL_SIDE;
        for (flag, v) in [("width", width), ("height", height)] {
            if let Some(v) = v.filter(|&v| v == 0 || v > max) {
                return Err(Error::arg(flag, format!("{v} pixels: use 1 to {max}")));
            }
        }
        for (flag, v) in [("cx", cx), ("cy", cy)] {
            if let Some(v) = v.filter(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(Error::arg(
                    flag,
                    format!("the virtual principal distance must be a positive number, got {v}"),
                ));
            }
        }
        for (flag, v) in [("xh", xh), ("yh", yh)] {
            if let Some(v) = v.filter(|v| !v.is_finite()) {
                return Err(Error::arg(flag, format!("must be finite, got {v}")));
            }
        }
        let size = match (width, height) {
            (Some(w), Some(h)) => Some([w, h]),
            (None, None) => None,
            _ => return Err(Error::arg("width/height", "give both or neither")),
        };
        Ok(VirtualOptions { size, cx, cy, xh, yh })
    }
}

impl VirtualStereo {
    /// A one-line note where this virtual camera samples a camera of `rig` at angles beyond
    /// those at which the calibration saw target points (the model is extrapolated there).
    pub fn extrapolation_note(&self, rig: &StereoRig) -> Option<String> {
        let rect = self;
        let observed = rig.max_observed_angles()?;
        let reach = Side::BOTH.map(|side| {
            let cam = rig.camera(side);
            let mut max = 0.0f64;
            let step = (rect.size[0].max(rect.size[1]) / 256).max(1) as usize;
            for y in (0..rect.size[1]).step_by(step) {
                for x in (0..rect.size[0]).step_by(step) {
                    let Some(ray) = rect.camera_ray(side, glam::DVec2::new(x as f64, y as f64)) else { continue };
                    if cam.project(ray).is_some_and(|p| cam.contains(p)) {
                        max = max.max((ray.x * ray.x + ray.y * ray.y).sqrt().atan2(ray.z));
                    }
                }
            }
            max
        });
        let margin = 0.5f64.to_radians();
        let beyond: Vec<String> = Side::BOTH
            .iter()
            .filter(|s| reach[**s as usize] > observed[**s as usize] + margin)
            .map(|s| {
                format!(
                    "{} camera to {:.1}° off its axis (target points seen up to {:.1}°)",
                    s.name(),
                    reach[*s as usize].to_degrees(),
                    observed[*s as usize].to_degrees()
                )
            })
            .collect();
        (!beyond.is_empty()).then(|| {
            format!(
                "note: the virtual field reaches the {}: the lens model is extrapolated there (option `limit_to_observed` cuts it)",
                beyond.join(" and the ")
            )
        })
    }

    /// The default virtual camera of a rig.
    ///
    /// * Orientation: x along the baseline (towards the right camera), z the mean of the
    ///   two optical axes made orthogonal to x, y = z × x.
    /// * Principal distances: the mean angular resolution of both real cameras at their
    ///   image centres (c·r*'(0) pixels per radian), divided by the model's
    ///   ∂x*/∂ψ at the centre, so the virtual image has about the real centre's
    ///   resolution.
    /// * Size and principal point: the directions seen by *both* real cameras inside
    ///   their images are sampled every 0.5° of ψ and β; the virtual image is the bounding
    ///   box of their (x*, y*), widened by one sample, so nothing both cameras see within
    ///   the bounds below is cut.
    ///   The poles (towards the baseline, where all epipolar planes meet and no depth can
    ///   be measured) are left out: columns cover |ψ| ≤ 80°, rows the β seen within
    ///   |ψ| ≤ 30° (near a pole a > 180° lens sees every β, and the corners of a
    ///   frame-filling fish-eye see far behind the camera); perspective defaults stop at ±60°,
    ///   cylindrical at ψ = ±70°, epipolar-stereographic at β = ±160°, where these models
    ///   grow without bound; and no direction counts where one source pixel would spread
    ///   over more than [`DEFAULT_MAX_STRETCH`] virtual pixels ([`stretch_at`]).
    ///
    /// `options` override size, principal distances or principal point: with only a size,
    /// the resolution is lowered or raised until the common field fits; with only c, the
    /// size follows; the principal point centres the common field unless given.
    pub fn for_rig(rig: &StereoRig, model: RectificationModel, options: &VirtualOptions) -> Result<Self> {
        let left_rotation = default_orientation(rig)?;
        let right_rotation = rig.relative.rotation * left_rotation;
        let scale = model.angular_scale();
        let resolution = 0.5 * (rig.left.central_resolution() + rig.right.central_resolution());
        let default_c = DVec2::new(resolution / scale.x, resolution / scale.y);
        let (lo, hi) = common_field(rig, model, [left_rotation, right_rotation], default_c)?;
        let span = hi - lo;
        let (cx, cy, size) = match (options.size, options.cx, options.cy) {
            (size, Some(cx), cy) => {
                let cy = cy.unwrap_or(cx * scale.x / scale.y);
                (cx, cy, size.unwrap_or_else(|| fit_size(span, DVec2::new(cx, cy))))
            }
            (size, None, Some(cy)) => {
                let cx = cy * scale.y / scale.x;
                (cx, cy, size.unwrap_or_else(|| fit_size(span, DVec2::new(cx, cy))))
            }
            (Some(size), None, None) => {
                let r = ((size[0].max(2) - 1) as f64 * scale.x / span.x)
                    .min((size[1].max(2) - 1) as f64 * scale.y / span.y);
                (r / scale.x, r / scale.y, size)
            }
            (None, None, None) => (default_c.x, default_c.y, fit_size(span, default_c)),
        };
        for (name, v) in [("cx", cx), ("cy", cy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::arg(name, format!("the virtual principal distance must be positive, got {v}")));
            }
        }
        if size[0] == 0 || size[1] == 0 || size[0] > MAX_VIRTUAL_SIDE || size[1] > MAX_VIRTUAL_SIDE {
            return Err(Error::arg(
                "size",
                format!(
                    "virtual image {}×{} is empty or larger than {MAX_VIRTUAL_SIDE} pixels a side",
                    size[0], size[1]
                ),
            ));
        }
        let centre = 0.5 * (lo + hi);
        let xh = options.xh.unwrap_or(0.5 * (size[0] as f64 - 1.0) - cx * centre.x);
        let yh = options.yh.unwrap_or(0.5 * (size[1] as f64 - 1.0) - cy * centre.y);
        Ok(VirtualStereo { model, size, cx, cy, xh, yh, left_rotation, right_rotation, baseline: rig.baseline() })
    }

    /// The same virtual camera with pixel coordinates scaled by `factor` (a preview or a
    /// pyramid level): same field of view, `factor` times the resolution.
    pub fn scaled(&self, factor: f64) -> Self {
        let side = |n: u32| ((n as f64 - 1.0) * factor).floor().max(0.0) as u32 + 1;
        VirtualStereo {
            size: [side(self.size[0]), side(self.size[1])],
            cx: self.cx * factor,
            cy: self.cy * factor,
            xh: self.xh * factor,
            yh: self.yh * factor,
            ..self.clone()
        }
    }

    pub fn rotation(&self, side: Side) -> DMat3 {
        match side {
            Side::Left => self.left_rotation,
            Side::Right => self.right_rotation,
        }
    }

    /// Virtual pixel → normalised virtual coordinates (inverse of eq 5).
    pub fn normalized(&self, px: DVec2) -> DVec2 {
        DVec2::new((px.x - self.xh) / self.cx, (px.y - self.yh) / self.cy)
    }

    /// Normalised virtual coordinates → virtual pixel (eq 5).
    pub fn pixel(&self, n: DVec2) -> DVec2 {
        DVec2::new(self.cx * n.x + self.xh, self.cy * n.y + self.yh)
    }

    /// Unit ray of a virtual pixel in virtual coordinates (T_V⁻¹).
    pub fn ray(&self, px: DVec2) -> Option<DVec3> {
        self.model.unproject(self.normalized(px))
    }

    /// Virtual pixel of a ray in virtual coordinates (T_V).
    pub fn project(&self, v: DVec3) -> Option<DVec2> {
        self.model.project(v).map(|n| self.pixel(n))
    }

    /// Ray in the real camera's coordinates of a virtual pixel: R_{C,V} T_V⁻¹(x'_V), eq 6.
    pub fn camera_ray(&self, side: Side, px: DVec2) -> Option<DVec3> {
        self.ray(px).map(|v| self.rotation(side) * v)
    }

    /// Virtual pixel of a point given in one real camera's coordinates.
    pub fn project_camera_point(&self, side: Side, p: DVec3) -> Option<DVec2> {
        self.project(self.rotation(side).transpose() * p)
    }

    /// A note if `right_rotation` is not `relative.rotation · left_rotation` of `rig`
    /// (then rows do not match: the file belongs to another rig).
    pub fn mismatch_with(&self, rig: &StereoRig) -> Option<String> {
        let expected = rig.relative.rotation * self.left_rotation;
        let d = (expected - self.right_rotation).to_cols_array().iter().fold(0.0f64, |a, b| a.max(b.abs()));
        (d > 1e-6).then(|| {
            format!("right_rotation differs from relative.rotation · left_rotation by {d:.2e}: epipolar rows will not match")
        })
    }

    pub fn from_json_str(text: &str, label: &str) -> Result<Self> {
        let value = json::parse_text(label, text)?;
        let root = json::parse_root(label, &value)?;
        json::check_format(&root, RECTIFICATION_FORMAT)?;
        let name = root.str("model")?;
        let model = RectificationModel::from_name(name).ok_or_else(|| {
            root.err(
                "model",
                format!(
                    "unknown rectification model `{name}` (one of: {})",
                    RectificationModel::ALL.map(|m| m.name()).join(", ")
                ),
            )
        })?;
        let size = root.size("size")?;
        if size[0] > MAX_VIRTUAL_SIDE || size[1] > MAX_VIRTUAL_SIDE {
            return Err(root.err("size", format!("larger than {MAX_VIRTUAL_SIDE} pixels a side")));
        }
        let (cx, cy) = (root.f64("cx")?, root.f64("cy")?);
        for (k, v) in [("cx", cx), ("cy", cy)] {
            if v <= 0.0 {
                return Err(root.err(k, format!("the principal distance must be positive, got {v}")));
            }
        }
        let baseline = root.f64_or("baseline", 0.0)?;
        if baseline < 0.0 {
            return Err(root.err("baseline", format!("must not be negative, got {baseline}")));
        }
        Ok(VirtualStereo {
            model,
            size,
            cx,
            cy,
            xh: root.f64("xh")?,
            yh: root.f64("yh")?,
            left_rotation: root.rotation("left_rotation")?,
            right_rotation: root.rotation("right_rotation")?,
            baseline,
        })
    }

    pub fn load(path: &Path) -> Result<Self> {
        Self::from_json_str(&crate::io::read_text(path)?, &path.display().to_string())
    }

    pub fn to_json(&self) -> serde_json::Value {
        json!({
            "format": RECTIFICATION_FORMAT,
            "model": self.model.name(),
            "size": self.size,
            "cx": self.cx, "cy": self.cy, "xh": self.xh, "yh": self.yh,
            "left_rotation": json::mat3_rows(&self.left_rotation),
            "right_rotation": json::mat3_rows(&self.right_rotation),
            "baseline": self.baseline,
        })
    }

    pub fn save(&self, path: &Path, overwrite: bool) -> Result<()> {
        let text = serde_json::to_string_pretty(&self.to_json()).expect("JSON of finite numbers");
        crate::io::write_file(path, text.as_bytes(), overwrite)
    }
}

/// x along the baseline, z the mean optical axis made orthogonal to it (left-camera
/// coordinates, as columns of R_{CL,V}).
fn default_orientation(rig: &StereoRig) -> Result<DMat3> {
    let x = rig.relative.translation.normalize();
    // The right optical axis in left coordinates: X_R = R (X_L − t) ⇒ d_L = Rᵀ d_R.
    let mean_axis = DVec3::Z + rig.relative.rotation.transpose() * DVec3::Z;
    let z = mean_axis - mean_axis.dot(x) * x;
    if z.length() < 1e-6 {
        return Err(Error::Rectification("the optical axes lie along the baseline: no default orientation".into()));
    }
    let z = z.normalize();
    Ok(DMat3::from_cols(x, z.cross(x), z))
}

/// The default field stops this far from the poles (the baseline direction), where
/// every epipolar plane meets, rows degenerate and no depth can be measured.
pub const DEFAULT_MAX_PSI_DEG: f64 = 80.0;
/// The default rows (β range) cover the common field of the directions within this ψ.
pub const DEFAULT_ROW_PSI_DEG: f64 = 30.0;

/// The default field leaves out the directions where one source pixel would spread over
/// more than this many virtual pixels along a row or a column (in either camera, at the
/// default principal distances): there the census window covers little of the source and
/// the points gained are wrong three times as often as the rest (chosen on rendered > 180°
/// rooms: README, "The default virtual camera").
pub const DEFAULT_MAX_STRETCH: f64 = 6.0;

/// Virtual pixels per source pixel of `cam` at the virtual direction `v`, along the virtual
/// rows and columns (the larger), for principal distances `c`: the inverse of the map's
/// Jacobian columns, by central differences of ±½ virtual pixel. `None` where a neighbour
/// has no source.
pub fn stretch_at(
    model: RectificationModel,
    c: DVec2,
    cam: &crate::camera::Camera,
    rotation: DMat3,
    v: DVec3,
) -> Option<f64> {
    let n = model.project(v)?;
    let source = |n: DVec2| model.unproject(n).and_then(|v| cam.project(rotation * v));
    let mut worst = 0.0f64;
    for step in [DVec2::new(0.5 / c.x, 0.0), DVec2::new(0.0, 0.5 / c.y)] {
        let moved = source(n + step)?.distance(source(n - step)?);
        worst = worst.max(1.0 / moved);
    }
    Some(worst)
}

/// Bounding box of (x*, y*) of the directions both real cameras image inside their
/// frames and sample at most [`DEFAULT_MAX_STRETCH`] virtual pixels per source pixel
/// (principal distances `c`), sampled every 0.5° in (ψ, β) and widened by one sample.
fn common_field(rig: &StereoRig, model: RectificationModel, rotations: [DMat3; 2], c: DVec2) -> Result<(DVec2, DVec2)> {
    let step = 0.5f64.to_radians();
    let extent = model.default_extent();
    let mut lo = DVec2::splat(f64::INFINITY);
    let mut hi = DVec2::splat(f64::NEG_INFINITY);
    let max_psi = DEFAULT_MAX_PSI_DEG.to_radians();
    let n_psi = (2.0 * max_psi / step).round() as i32;
    let n_beta = (2.0 * std::f64::consts::PI / step).round() as i32;
    for i in 0..=n_psi {
        let psi = -max_psi + i as f64 * step;
        for j in 0..n_beta {
            let beta = -std::f64::consts::PI + (j as f64 + 0.5) * step;
            let v = DVec3::new(psi.sin(), psi.cos() * beta.sin(), psi.cos() * beta.cos());
            let seen = |side: Side| {
                let cam = rig.camera(side);
                cam.project(rotations[side as usize] * v).is_some_and(|p| cam.contains(p))
            };
            if !(seen(Side::Left) && seen(Side::Right)) {
                continue;
            }
            let Some(n) = model.project(v) else { continue };
            if n.x.abs() > extent.x || n.y.abs() > extent.y {
                continue;
            }
            let stretched = |side: Side| {
                stretch_at(model, c, rig.camera(side), rotations[side as usize], v)
                    .is_some_and(|s| s > DEFAULT_MAX_STRETCH)
            };
            if stretched(Side::Left) || stretched(Side::Right) {
                continue;
            }
            // Rows (β) are sized by the directions away from the poles only: near a pole every
            // β is seen in a tiny solid angle and would make the image 360° tall.
            let row_extent_too = psi.abs() <= DEFAULT_ROW_PSI_DEG.to_radians();
            lo.x = lo.x.min(n.x);
            hi.x = hi.x.max(n.x);
            if row_extent_too {
                lo.y = lo.y.min(n.y);
                hi.y = hi.y.max(n.y);
            }
        }
    }
    if !lo.is_finite() {
        return Err(Error::Rectification("the two cameras share no field of view".into()));
    }
    // One sample wider, converted to normalised units at the box edge, within the domain.
    let pad = model.angular_scale() * step * 2.0;
    let d = extent;
    Ok(((lo - pad).max(-d), (hi + pad).min(d)))
}

fn fit_size(span: DVec2, c: DVec2) -> [u32; 2] {
    let w = (span.x * c.x).ceil() + 1.0;
    let h = (span.y * c.y).ceil() + 1.0;
    let clamp = |v: f64| if v.is_finite() && v >= 1.0 { v.min(u32::MAX as f64) as u32 } else { 0 };
    [clamp(w), clamp(h)]
}
