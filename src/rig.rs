//! A calibrated stereo rig: two cameras and their relative orientation (eq 2), read
//! from and written to `calibration@1` (FORMATS.md).

use crate::camera::{Camera, Distortion, ProjectionModel};
use crate::error::Result;
use crate::io::json::{self, Obj};
use glam::{DMat3, DVec3};
use serde_json::{json, Value};
use std::path::Path;

pub const CALIBRATION_FORMAT: &str = "fisheye-stereo/calibration@1";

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
    pub fn new(left: Camera, right: Camera, relative: RelativeOrientation) -> Self {
        StereoRig { left, right, relative, quality: None, model_selection: None }
    }

    pub fn camera(&self, side: Side) -> &Camera {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }

    /// Length of the baseline in target units.
    pub fn baseline(&self) -> f64 {
        self.relative.translation.length()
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
            format!("unknown model `{model_name}` (one of: {})", ProjectionModel::ALL.map(|m| m.name()).join(", ")),
        )
    })?;
    let image_size = o.size("image_size")?;
    let (cx, cy) = (o.f64("cx")?, o.f64("cy")?);
    for (k, v) in [("cx", cx), ("cy", cy)] {
        if v == 0.0 {
            return Err(o.err(k, "the principal distance must not be zero"));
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
                p1: d.f64_or("p1", 0.0)?,
                p2: d.f64_or("p2", 0.0)?,
            }
        }
    };
    Ok(Camera { model, image_size, cx, cy, xh: o.f64("xh")?, yh: o.f64("yh")?, distortion })
}

fn camera_json(c: &Camera) -> Value {
    let d = &c.distortion;
    json!({
        "model": c.model.name(),
        "image_size": c.image_size,
        "cx": c.cx, "cy": c.cy, "xh": c.xh, "yh": c.yh,
        "distortion": { "k1": d.k1, "k2": d.k2, "k3": d.k3, "p1": d.p1, "p2": d.p2 },
    })
}
