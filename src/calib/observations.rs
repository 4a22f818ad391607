//! `observations@1` (FORMATS.md): target points and their measured image points per view.

use crate::error::{Error, Result};
use crate::io::json;
use glam::{DVec2, DVec3};
use serde_json::{json, Value};
use std::path::Path;

pub const OBSERVATIONS_FORMAT: &str = "fisheye-stereo/observations@1";

/// One image point: which target point, where, and (where the detector knows it) its
/// standard deviation in pixels per coordinate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    pub point: usize,
    pub pixel: DVec2,
    /// observations@1's optional fourth number: `None` is the file's common, unknown σ (what
    /// σ̂0 estimates), weighted as 1 px.
    pub sigma: Option<f64>,
}

/// One stereo view of the target: the observations of each camera (either may be empty).
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    pub name: String,
    pub left: Vec<Observation>,
    pub right: Vec<Observation>,
}

impl View {
    pub fn camera(&self, right: bool) -> &[Observation] {
        if right {
            &self.right
        } else {
            &self.left
        }
    }
}

/// What a calibration consumes.
#[derive(Debug, Clone, PartialEq)]
pub struct Observations {
    pub image_size: [[u32; 2]; 2],
    pub units: String,
    pub target: Vec<DVec3>,
    pub views: Vec<View>,
}

impl Observations {
    pub fn from_json_str(text: &str, label: &str) -> Result<Self> {
        let value = json::parse_text(label, text)?;
        let root = json::parse_root(label, &value)?;
        json::check_format(&root, OBSERVATIONS_FORMAT)?;
        let cams = root.obj("cameras")?;
        let image_size = [cams.obj("left")?.size("image_size")?, cams.obj("right")?.size("image_size")?];
        let target = root.obj("target")?;
        let units = match target.opt("units") {
            None => "mm".to_string(),
            Some(v) => v.as_str().ok_or_else(|| target.err("units", "expected a string"))?.to_string(),
        };
        let pts = target.get("points")?.as_array().ok_or_else(|| target.err("points", "expected an array"))?;
        let mut points = Vec::with_capacity(pts.len());
        for (i, p) in pts.iter().enumerate() {
            let v = p
                .as_array()
                .filter(|a| a.len() == 3)
                .and_then(|a| {
                    let n: Vec<f64> = a.iter().filter_map(|x| x.as_f64().filter(|x| x.is_finite())).collect();
                    (n.len() == 3).then(|| DVec3::new(n[0], n[1], n[2]))
                })
                .ok_or_else(|| target.err(&format!("points[{i}]"), "expected three finite numbers"))?;
            points.push(v);
        }
        if points.is_empty() {
            return Err(target.err("points", "no target points"));
        }
        let views_v = root.get("views")?.as_array().ok_or_else(|| root.err("views", "expected an array"))?;
        let mut views = Vec::with_capacity(views_v.len());
        for (vi, v) in views_v.iter().enumerate() {
            let key = format!("views[{vi}]");
            let o = v.as_object().ok_or_else(|| root.err(&key, "expected an object"))?;
            let name = match o.get("name") {
                Some(Value::String(s)) => s.clone(),
                None | Some(Value::Null) => format!("view{vi:02}"),
                Some(_) => return Err(root.err(&format!("{key}.name"), "expected a string")),
            };
            let mut sides = [Vec::new(), Vec::new()];
            for (si, side) in ["left", "right"].iter().enumerate() {
                let k = format!("{key}.{side}");
                let list = match o.get(*side) {
                    None | Some(Value::Null) => continue,
                    Some(Value::Array(a)) => a,
                    Some(_) => return Err(root.err(&k, format!("view `{name}`: expected an array"))),
                };
                for (oi, ob) in list.iter().enumerate() {
                    let bad = || {
                        root.err(
                            &format!("{k}[{oi}]"),
                            format!("view `{name}`: expected [point_index, u, v] or [point_index, u, v, sigma_px] with finite u, v and sigma_px > 0"),
                        )
                    };
                    let a = ob.as_array().filter(|a| a.len() == 3 || a.len() == 4).ok_or_else(bad)?;
                    let idx = a[0].as_u64().ok_or_else(bad)? as usize;
                    let (u, vv) = (a[1].as_f64().ok_or_else(bad)?, a[2].as_f64().ok_or_else(bad)?);
                    if !(u.is_finite() && vv.is_finite()) {
                        return Err(bad());
                    }
                    let sigma = match a.get(3) {
                        None => None,
                        Some(s) => Some(s.as_f64().filter(|s| s.is_finite() && *s > 0.0).ok_or_else(bad)?),
                    };
                    let [w, h] = image_size[si];
                    if u < -0.5 || vv < -0.5 || u > w as f64 - 0.5 || vv > h as f64 - 0.5 {
                        return Err(root.err(
                            &format!("{k}[{oi}]"),
                            format!("view `{name}`: pixel ({u}, {vv}) lies outside the {w}×{h} {side} image"),
                        ));
                    }
                    if idx >= points.len() {
                        return Err(root.err(
                            &format!("{k}[{oi}]"),
                            format!("view `{name}`: point_index {idx} but the target has {} points", points.len()),
                        ));
                    }
                    sides[si].push(Observation { point: idx, pixel: DVec2::new(u, vv), sigma });
                }
            }
            let [left, right] = sides;
            views.push(View { name, left, right });
        }
        Ok(Observations { image_size, units, target: points, views })
    }

    pub fn load(path: &Path) -> Result<Self> {
        Self::from_json_str(&crate::io::read_text(path)?, &path.display().to_string())
    }

    pub fn to_json(&self) -> Value {
        let side = |obs: &[Observation]| -> Vec<Value> {
            obs.iter()
                .map(|o| match o.sigma {
                    Some(s) => json!([o.point, o.pixel.x, o.pixel.y, s]),
                    None => json!([o.point, o.pixel.x, o.pixel.y]),
                })
                .collect()
        };
        json!({
            "format": OBSERVATIONS_FORMAT,
            "cameras": { "left": { "image_size": self.image_size[0] }, "right": { "image_size": self.image_size[1] } },
            "target": { "units": self.units, "points": self.target.iter().map(|p| json!([p.x, p.y, p.z])).collect::<Vec<_>>() },
            "views": self.views.iter().map(|v| json!({ "name": v.name, "left": side(&v.left), "right": side(&v.right) })).collect::<Vec<_>>(),
        })
    }

    pub fn save(&self, path: &Path, overwrite: bool) -> Result<()> {
        let text = serde_json::to_string(&self.to_json())
            .map_err(|e| Error::Json { path: path.display().to_string(), message: e.to_string() })?;
        crate::io::write_file(path, text.as_bytes(), overwrite)
    }
}
