//! ROS camera_info YAML pairs (`left.yaml`, `right.yaml`), as the ROS `camera_calibration`
//! stereo calibrator saves them and `camera_info_manager` reads them: `image_width`,
//! `image_height`, `camera_name`, `camera_matrix` (K), `distortion_model` (`plumb_bob`: k1 k2
//! p1 p2 k3; `rational_polynomial`: eight; `equidistant`: cv::fisheye's k1..k4),
//! `distortion_coefficients` (D), `rectification_matrix` (R) and `projection_matrix` (P),
//! each matrix `{rows, cols, data}` row-major.
//!
//! The stereo relation: R rotates a camera's frame into the rectified frame both cameras
//! share (X_rect = R·X_cam), P = [K′ | p₄] projects from it, and p₄ = −K′·c holds the camera's
//! centre c in the rectified frame (the right camera's Tx = −f′·B). So with cᵢ = −K′ᵢ⁻¹·p₄ᵢ,
//! X_R = R₂ᵀ(R₁·X_L − (c_R − c_L)): OpenCV's R = R₂ᵀR₁, T = −R₂ᵀ(c_R − c_L). Lengths are metres.

use super::opencv::{lens_of, yaml_number, LensOrCamera};
use super::{relative_from_rt, Lens, ReadOptions, ToolCamera, Units};
use crate::error::{Error, Result};
use crate::rectify::{RectificationModel, VirtualOptions, VirtualStereo};
use crate::rig::{Side, StereoRig};
use glam::{DMat3, DVec3};
use yaml_rust2::Yaml;

/// Whether a YAML text is a camera_info file.
pub fn looks_like(text: &str) -> bool {
    let has = |k: &str| text.lines().any(|l| l.trim_start_matches('\u{feff}').starts_with(k));
    has("camera_matrix:") && has("projection_matrix:") && (has("distortion_model:") || has("rectification_matrix:"))
}

/// One camera_info file.
struct CameraInfo {
    label: String,
    size: [u32; 2],
    k: [f64; 9],
    distortion_model: String,
    d: Vec<f64>,
    r: DMat3,
    p: [f64; 12],
}

/// Row-major `data` of a `{rows, cols, data}` matrix of the given shape (`None`: any count
/// with rows = 1, as D).
fn matrix(map: &yaml_rust2::yaml::Hash, label: &str, key: &str, shape: Option<[usize; 2]>) -> Result<Vec<f64>> {
    let node = map.get(&Yaml::String(key.into())).ok_or_else(|| Error::field(label, key, "missing"))?;
    let get = |n: &str| node.as_hash().and_then(|h| h.get(&Yaml::String(n.into())));
    let dims = (get("rows").and_then(Yaml::as_i64), get("cols").and_then(Yaml::as_i64));
    let data: Option<Vec<f64>> = get("data").and_then(Yaml::as_vec).and_then(|d| d.iter().map(yaml_number).collect());
    let (Some(rows), Some(cols)) = dims else {
        return Err(Error::field(label, key, "expected {rows, cols, data}"));
    };
    let data = data.ok_or_else(|| Error::field(label, &format!("{key}.data"), "expected a sequence of numbers"))?;
    if let Some([r, c]) = shape {
        if (rows, cols) != (r as i64, c as i64) {
            return Err(Error::field(label, key, format!("expected a {r}×{c} matrix, got {rows}×{cols}")));
        }
    }
    if rows < 0 || cols < 0 || (rows * cols) as usize != data.len() {
        return Err(Error::field(label, key, format!("a {rows}×{cols} matrix with {} values", data.len())));
    }
    if let Some(bad) = data.iter().find(|v| !v.is_finite()) {
        return Err(Error::field(label, &format!("{key}.data"), format!("expected finite numbers, got {bad}")));
    }
    Ok(data)
}

fn parse(text: &str, label: &str) -> Result<CameraInfo> {
    let docs = yaml_rust2::YamlLoader::load_from_str(text.trim_start_matches('\u{feff}'))
        .map_err(|e| Error::Format { path: label.to_string(), message: format!("not valid YAML: {e}") })?;
    let Some(Yaml::Hash(map)) = docs.into_iter().next() else {
        return Err(Error::Format { path: label.to_string(), message: "the top level is not a mapping".into() });
    };
    let int = |key: &str| -> Result<u32> {
        let v = map.get(&Yaml::String(key.into())).ok_or_else(|| Error::field(label, key, "missing"))?;
        v.as_i64()
            .filter(|n| (1..=65536).contains(n))
            .map(|n| n as u32)
            .ok_or_else(|| Error::field(label, key, "expected a number of pixels, 1 to 65536"))
    };
    let size = [int("image_width")?, int("image_height")?];
    let k: [f64; 9] = matrix(&map, label, "camera_matrix", Some([3, 3]))?.try_into().expect("3×3");
    let distortion_model = match map.get(&Yaml::String("distortion_model".into())) {
        Some(Yaml::String(s)) => s.clone(),
        Some(_) => return Err(Error::field(label, "distortion_model", "expected a name (plumb_bob, equidistant, …)")),
        // camera_info files older than the key are plumb_bob
        None => "plumb_bob".into(),
    };
    let d = matrix(&map, label, "distortion_coefficients", None)?;
    let r = matrix(&map, label, "rectification_matrix", Some([3, 3]))?;
    let r = DMat3::from_cols_array(&[r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]]);
    // ROS writes R to 8 decimals: orthonormal to ~1e-8, made exactly so
    let r = super::checked_rotation(r, label, "rectification_matrix").and_then(|r| {
        crate::calib::linalg::nearest_rotation(r)
            .ok_or_else(|| Error::field(label, "rectification_matrix", "not a rotation matrix"))
    })?;
    let p: [f64; 12] = matrix(&map, label, "projection_matrix", Some([3, 4]))?.try_into().expect("3×4");
    if p[8] != 0.0
        || p[9] != 0.0
        || p[10] != 1.0
        || p[11] != 0.0
        || p[1] != 0.0
        || p[4] != 0.0
        || !(p[0] > 0.0 && p[5] > 0.0)
    {
        return Err(Error::field(label, "projection_matrix", "expected [f′x 0 c′x Tx; 0 f′y c′y Ty; 0 0 1 0]"));
    }
    Ok(CameraInfo { label: label.to_string(), size, k, distortion_model, d, r, p })
}

impl CameraInfo {
    fn camera(&self, tolerance: Option<f64>, notes: &mut Vec<String>) -> Result<crate::Camera> {
        let (label, k) = (self.label.as_str(), &self.k);
        if k[1] != 0.0 || k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0 {
            return Err(Error::field(label, "camera_matrix", "expected [fx 0 cx; 0 fy cy; 0 0 1]"));
        }
        let counts: &[usize] = match self.distortion_model.as_str() {
            "plumb_bob" => &[5],
            "rational_polynomial" => &[8],
            "equidistant" | "fisheye" => &[4],
            other => {
                return Err(Error::field(
                    label,
                    "distortion_model",
                    format!("`{other}` has no counterpart here (plumb_bob, rational_polynomial, equidistant)"),
                ))
            }
        };
        if !counts.contains(&self.d.len()) {
            return Err(Error::field(
                label,
                "distortion_coefficients",
                format!("{} expects {} coefficients, got {}", self.distortion_model, counts[0], self.d.len()),
            ));
        }
        let (f, c) = ([k[0], k[4]], [k[2], k[5]]);
        match lens_of(&self.d, f, c, self.size, (label, "distortion_coefficients"), tolerance, notes)? {
            LensOrCamera::Lens(lens) => ToolCamera { f, c, size: self.size, lens }.to_camera(label, "camera_matrix"),
            LensOrCamera::Refitted(cam) => Ok(cam),
        }
    }

    /// The camera's centre in the rectified frame, in the file's unit: c = −K′⁻¹·p₄ with
    /// K′ = [f′x 0 c′x; 0 f′y c′y; 0 0 1] and p₄ = (Tx, Ty, 0).
    fn centre(&self) -> DVec3 {
        let p = &self.p;
        DVec3::new(-p[3] / p[0], -p[7] / p[5], 0.0)
    }
}

/// A rig from a camera_info pair (left, right); lengths in metres unless `options.units`.
pub fn read_pair(
    left: (&str, &str),
    right: (&str, &str),
    options: &ReadOptions,
    notes: &mut Vec<String>,
) -> Result<StereoRig> {
    let l = parse(left.0, left.1)?;
    let r = parse(right.0, right.1)?;
    if l.size != r.size {
        return Err(Error::field(
            &r.label,
            "image_width",
            format!(
                "{}×{} here, {}×{} in {}: a stereo pair's camera_info files share one size",
                r.size[0], r.size[1], l.size[0], l.size[1], l.label
            ),
        ));
    }
    let cams = [l.camera(options.max_refit_error, notes)?, r.camera(options.max_refit_error, notes)?];
    let baseline = r.centre() - l.centre();
    if baseline.length() == 0.0 {
        let which = if r.p[3] == 0.0 && l.p[3] == 0.0 { &r.label } else { &l.label };
        return Err(Error::field(
            which,
            "projection_matrix",
            "no baseline: the right camera's P carries Tx = −f′·B (P[0][3]); both files give 0 (a monocular camera_info?)",
        ));
    }
    if l.p[3] != 0.0 && r.p[3] == 0.0 {
        return Err(Error::field(
            &l.label,
            "projection_matrix",
            "the left camera's P has Tx ≠ 0 and the right's none: give the left file first",
        ));
    }
    let units = options.units.unwrap_or(Units::M);
    let rotation = r.r.transpose() * l.r; // X_R = R₂ᵀ R₁ X_L − R₂ᵀ c
    let t = -(r.r.transpose() * baseline) * units.mm();
    let relative = relative_from_rt(rotation, t, &r.label, "projection_matrix")?;
    let [left_cam, right_cam] = cams;
    Ok(StereoRig::new(left_cam, right_cam, relative))
}

/// The rectification a ROS pair carries: the rig's default perspective virtual camera at the
/// raw image size (stereo_image_proc rectifies with a pinhole model only).
pub fn rectification_of(rig: &StereoRig) -> Result<VirtualStereo> {
    let size = rig.left.image_size;
    VirtualStereo::for_rig(
        rig,
        RectificationModel::Perspective,
        &VirtualOptions { size: Some(size), ..Default::default() },
    )
}

fn data_line(values: &[f64]) -> String {
    let v: Vec<String> = values.iter().map(|v| super::float_text(*v)).collect();
    format!("[{}]", v.join(", "))
}

/// The rig as a camera_info pair (left, right) in camera_calibration's layout, lengths in
/// metres (ROS's unit), with R and P of [`rectification_of`]. Cameras must have an exact
/// counterpart (equidistant or plumb_bob); [`super::write`] refits the others first.
pub fn write_pair(rig: &StereoRig) -> Result<[String; 2]> {
    let cams = super::kb_or_pinhole_pair(rig, "ROS")?;
    let rect = rectification_of(rig)?;
    let b = rect.baseline / Units::M.mm();
    let out: Vec<String> = Side::BOTH
        .iter()
        .zip(&cams)
        .map(|(side, c)| {
            let (model, d): (&str, Vec<f64>) = match c.lens {
                Lens::KannalaBrandt(k) => ("equidistant", k.to_vec()),
                Lens::RadTan { k1, k2, p1, p2, k3 } => ("plumb_bob", vec![k1, k2, p1, p2, k3]),
                _ => unreachable!("refused above"),
            };
            // X_rect = R X_cam: the virtual frame's axes as rows
            let r = rect.rotation(*side).transpose();
            let r_rows = r.transpose().to_cols_array();
            let tx = if *side == Side::Right { -rect.cx * b } else { 0.0 };
            let p = [rect.cx, 0.0, rect.xh, tx, 0.0, rect.cy, rect.yh, 0.0, 0.0, 0.0, 1.0, 0.0];
            let k = [c.f[0], 0.0, c.c[0], 0.0, c.f[1], c.c[1], 0.0, 0.0, 1.0];
            format!(
                "image_width: {}\nimage_height: {}\ncamera_name: fisheye_stereo/{}\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: {}\n\
distortion_model: {model}\ndistortion_coefficients:\n  rows: 1\n  cols: {}\n  data: {}\nrectification_matrix:\n  rows: 3\n  cols: 3\n  data: {}\n\
projection_matrix:\n  rows: 3\n  cols: 4\n  data: {}\n",
                c.size[0],
                c.size[1],
                side.name(),
                data_line(&k),
                d.len(),
                data_line(&d),
                data_line(&r_rows),
                data_line(&p)
            )
        })
        .collect();
    Ok([out[0].clone(), out[1].clone()])
}
