//! A calibrated stereo rig: two cameras and their relative orientation (eq 2), read
//! from and written to `calibration@1` (FORMATS.md).

use crate::camera::{Camera, Distortion, ProjectionModel};
use crate::error::Result;
use crate::io::json::{self, Obj};
use glam::{DMat3, DVec3};
use serde_json::{json, Value};
use std::path::Path;

pub const CALIBRATION_FORMAT: &str = "fisheye-stereo/calibration@1";

/// A camera whose distortion folds closer than this to its axis (degrees) is refused.
pub const MIN_TRUSTED_FIELD_DEG: f64 = 5.0;

/// Which camera of the rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// Relative orientation, eq 2: X_R = rotation · (X_L − translation); `translation` is
/// the right camera's centre in left-camera coordinates (ERRATA.md, section 2.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelativeOrientation {
    pub rotation: DMat3,
    pub translation: DVec3,
}

impl RelativeOrientation {
    /// A point in left-camera coordinates expressed in right-camera coordinates.
    pub fn left_to_right(&self, p: DVec3) -> DVec3 {
        self.rotation * (p - self.translation)
    }
}

/// A calibrated fish-eye stereo rig.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoRig {
    pub left: Camera,
    pub right: Camera,
    pub relative: RelativeOrientation,
    /// `quality` as read or written by a calibration (kept verbatim).
    pub quality: Option<Value>,
    /// `model_selection` as read or written by a calibration (kept verbatim).
    pub model_selection: Option<Value>,
}

impl StereoRig {
    /// A rig of two cameras, each limited to its trusted field ([`Camera::trusted`]).
    pub fn new(left: Camera, right: Camera, relative: RelativeOrientation) -> Self {
        StereoRig { left: left.trusted(), right: right.trusted(), relative, quality: None, model_selection: None }
    }

    pub fn camera(&self, side: Side) -> &Camera {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }

    /// Per camera (left, right), the largest angle off the axis (radians) at which the
    /// calibration saw target points (`quality.max_observed_angle_deg`), where recorded.
    pub fn max_observed_angles(&self) -> Option<[f64; 2]> {
        let q = self.quality.as_ref()?.get("max_observed_angle_deg")?;
        let get = |side: &str| q.get(side)?.as_f64().filter(|a| a.is_finite() && *a > 0.0).map(f64::to_radians);
        Some([get("left")?, get("right")?])
    }

    /// The rig with each camera's field limited to the angle at which its calibration saw
    /// target points, so no ray is imaged by an extrapolated model. An error where the
    /// calibration does not record that angle.
    pub fn limited_to_observed(&self) -> Result<StereoRig> {
        let [l, r] = self.max_observed_angles().ok_or_else(|| {
            crate::error::Error::arg(
                "limit_to_observed",
                "the calibration records no quality.max_observed_angle_deg (made by another tool or by hand): there is no observed field to limit to",
            )
        })?;
        Ok(StereoRig { left: self.left.with_max_angle(l), right: self.right.with_max_angle(r), ..self.clone() })
    }

    /// One line per camera whose distortion folds inside its image (`label` names the file):
    /// the field is cut there ([`Camera::max_angle`]), so part of the frame has no ray.
    pub fn fold_notes(&self, label: &str) -> Vec<String> {
        Side::BOTH
            .iter()
            .filter_map(|&side| {
                let cam = self.camera(side);
                if cam.max_angle >= cam.domain_angle() {
                    return None;
                }
                let open = Camera { max_angle: cam.domain_angle(), ..*cam };
                let centre = glam::DVec2::new(cam.xh, cam.yh);
                let (phi, [w, h]) = (cam.max_angle, cam.image_size.map(|n| n as f64));
                // the fold's image: its nearest point to the principal point, over the azimuths
                let fold_px = (0..36)
                    .filter_map(|k| {
                        let a = k as f64 * std::f64::consts::TAU / 36.0;
                        let ray = glam::DVec3::new(phi.sin() * a.cos(), phi.sin() * a.sin(), phi.cos());
                        open.project(ray).map(|p| (p - centre).length())
                    })
                    .fold(f64::INFINITY, f64::min);
                let corner = [(0.0, 0.0), (w - 1.0, 0.0), (0.0, h - 1.0), (w - 1.0, h - 1.0)]
                    .iter()
                    .map(|&(x, y)| (glam::DVec2::new(x, y) - centre).length())
                    .fold(0.0, f64::max);
                (fold_px < corner).then(|| {
                    format!(
                        "note: {label}: the {} camera's distortion stops increasing {:.1}° off its axis ({fold_px:.0} px from the principal point, inside the image): rays beyond are not imaged",
                        side.name(),
                        phi.to_degrees()
                    )
                })
            })
            .collect()
    }

    /// Length of the baseline in target units.
    pub fn baseline(&self) -> f64 {
        self.relative.translation.length()
    }

    /// One line: `left MODEL W×H, right MODEL W×H, baseline B` (B in target units, 3 decimals).
    pub fn summary(&self) -> String {
        let cam = |c: &Camera| format!("{} {}×{}", c.model, c.image_size[0], c.image_size[1]);
        format!("left {}, right {}, baseline {:.3}", cam(&self.left), cam(&self.right), self.baseline())
    }

    /// Parse calibration@1 text; `label` names the file in errors.
    pub fn from_json_str(text: &str, label: &str) -> Result<Self> {
        let value = json::parse_text(label, text)?;
        let root = json::parse_root(label, &value)?;
        json::check_format(&root, CALIBRATION_FORMAT)?;
        let left = camera_from(&root.obj("left")?)?;
        let right = camera_from(&root.obj("right")?)?;
        let rel = root.obj("relative")?;
        let relative =
            RelativeOrientation { rotation: rel.rotation("rotation")?, translation: rel.vec3("translation")? };
        if relative.translation.length() == 0.0 {
            return Err(rel.err("translation", "the baseline has zero length"));
        }
        Ok(StereoRig {
            left,
            right,
            relative,
            quality: root.opt("quality").cloned(),
            model_selection: root.opt("model_selection").cloned(),
        })
    }

    pub fn load(path: &Path) -> Result<Self> {
        Self::from_json_str(&crate::io::read_text(path)?, &path.display().to_string())
    }

    pub fn to_json(&self) -> Value {
        let mut v = json!({
            "format": CALIBRATION_FORMAT,
            "left": camera_json(&self.left),
            "right": camera_json(&self.right),
            "relative": {
                "rotation": json::mat3_rows(&self.relative.rotation),
                "translation": json::vec3_value(self.relative.translation),
            },
        });
        if let Some(q) = &self.quality {
            v["quality"] = q.clone();
        }
        if let Some(m) = &self.model_selection {
            v["model_selection"] = m.clone();
        }
        v
    }

    pub fn save(&self, path: &Path, overwrite: bool) -> Result<()> {
        let text = serde_json::to_string_pretty(&self.to_json()).expect("JSON of finite numbers");
        crate::io::write_file(path, text.as_bytes(), overwrite)
    }
}

fn camera_from(o: &Obj<'_>) -> Result<Camera> {
    let model_name = o.str("model")?;
    let model = ProjectionModel::from_name(model_name).ok_or_else(|| {
        o.err(
            "model",
            format!("unknown model `{model_name}` (one of: {})", ProjectionModel::EVERY.map(|m| m.name()).join(", ")),
        )
    })?;
    let image_size = o.size("image_size")?;
    let (cx, cy) = (o.f64("cx")?, o.f64("cy")?);
    for (k, v) in [("cx", cx), ("cy", cy)] {
        if v <= 0.0 {
            return Err(o.err(k, format!("the principal distance must be positive, got {v}")));
        }
    }
    let distortion = match o.opt("distortion") {
        None => Distortion::NONE,
        Some(_) => {
            let d = o.obj("distortion")?;
            Distortion {
                k1: d.f64_or("k1", 0.0)?,
                k2: d.f64_or("k2", 0.0)?,
                k3: d.f64_or("k3", 0.0)?,
                k4: d.f64_or("k4", 0.0)?,
                p1: d.f64_or("p1", 0.0)?,
                p2: d.f64_or("p2", 0.0)?,
            }
        }
    };
    let (xh, yh) = (o.f64("xh")?, o.f64("yh")?);
    for (k, v, n) in [("xh", xh, image_size[0]), ("yh", yh, image_size[1])] {
        // a principal point far off the sensor is a unit or convention mix-up, not a lens
        if (v - 0.5 * n as f64).abs() > 2.0 * n as f64 {
            return Err(o.err(k, format!("the principal point {v} lies far outside the image (0 … {n} px)")));
        }
    }
    // the shape parameters of ucm (xi), eucm (alpha, beta), ds (xi, alpha)
    let mut shape = model.default_shape();
    for (i, key) in model.shape_names().iter().enumerate() {
        shape[i] = o.f64(key)?;
    }
    if let Err((key, why)) = model.check_shape(shape) {
        return Err(o.err(
            key,
            format!("{why}, got {}", shape[model.shape_names().iter().position(|k| *k == key).unwrap_or(0)]),
        ));
    }
    let camera = Camera::new(model, image_size, cx, cy, xh, yh, distortion).with_shape(shape);
    // a distortion that folds right at the centre leaves no usable field
    let fold = camera.fold_angle();
    if fold < MIN_TRUSTED_FIELD_DEG.to_radians() {
        return Err(o.err(
            "distortion",
            format!(
                "the distortion stops increasing {:.2}° off the axis (the map folds there): no usable field",
                fold.to_degrees()
            ),
        ));
    }
    // the trusted field: as given where it lies inside the fold, never beyond it
    let given = o.f64_or("max_angle_deg", f64::INFINITY)?;
    if given.is_nan() || given <= 0.0 {
        return Err(o.err("max_angle_deg", format!("must be a positive angle in degrees, got {given}")));
    }
    // the fold found above, not scanned again (Camera::trusted would)
    let trusted = camera.with_max_angle(fold);
    // a value written from this angle (in degrees) reads back as the same angle
    let given = given.to_radians();
    Ok(if given >= trusted.max_angle - 1e-9 { trusted } else { trusted.with_max_angle(given) })
}

fn camera_json(c: &Camera) -> Value {
    let d = &c.distortion;
    let mut v = json!({
        "model": c.model.name(),
        "image_size": c.image_size,
        "cx": c.cx, "cy": c.cy, "xh": c.xh, "yh": c.yh,
        "distortion": { "k1": d.k1, "k2": d.k2, "k3": d.k3, "k4": d.k4, "p1": d.p1, "p2": d.p2 },
        "max_angle_deg": c.max_angle.to_degrees(),
    });
    for (i, key) in c.model.shape_names().iter().enumerate() {
        v[*key] = json!(c.shape[i]);
    }
    v
}
