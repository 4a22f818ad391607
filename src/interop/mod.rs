//! Other tools' calibration files (../shared/INTEROP.md): OpenCV FileStorage (YAML, XML),
//! Kalibr camchain.yaml, basalt calibration.json and a pair of mrcal .cameramodel files, read
//! and written exactly where the camera models have an exact counterpart here:
//! Kannala–Brandt (OpenCV fisheye, Kalibr pinhole-equi, basalt kb4) = equidistant + k1..k4,
//! the pinhole models (OpenCV, Kalibr pinhole-radtan, mrcal OPENCV4/5, PINHOLE) = perspective
//! with radial-tangential distortion, mrcal STEREOGRAPHIC = stereographic with c = 2f. Models
//! without an exact counterpart are refused by name.

pub mod basalt;
pub mod kalibr;
pub mod mrcal;
pub mod opencv;
pub mod refit;
pub mod ros;

use crate::camera::{Camera, Distortion, ProjectionModel};
use crate::error::{Error, Result};
use crate::rig::{RelativeOrientation, Side, StereoRig};
use glam::{DMat3, DVec3};
use std::path::{Path, PathBuf};

/// A calibration file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// This project's calibration@1.
    Calibration,
    /// OpenCV FileStorage with K1 D1 K2 D2 R T.
    OpenCv,
    /// Kalibr camchain.yaml.
    Kalibr,
    /// basalt calibration.json.
    Basalt,
    /// Two mrcal .cameramodel files (left, right).
    Mrcal,
    /// Two ROS camera_info YAML files (left.yaml, right.yaml).
    Ros,
}

impl Format {
    pub const ALL: [Format; 6] =
        [Format::Calibration, Format::OpenCv, Format::Kalibr, Format::Basalt, Format::Mrcal, Format::Ros];

    pub fn name(self) -> &'static str {
        match self {
            Format::Calibration => "calibration",
            Format::OpenCv => "opencv",
            Format::Kalibr => "kalibr",
            Format::Basalt => "basalt",
            Format::Mrcal => "mrcal",
            Format::Ros => "ros",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.name() == name)
    }
}

/// Length units of a file (calibration@1 is in mm).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Units {
    Mm,
    Cm,
    M,
}

impl Units {
    /// Millimetres per unit.
    pub fn mm(self) -> f64 {
        match self {
            Units::Mm => 1.0,
            Units::Cm => 10.0,
            Units::M => 1000.0,
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "mm" => Some(Units::Mm),
            "cm" => Some(Units::Cm),
            "m" => Some(Units::M),
            _ => None,
        }
    }
}

/// What a reader may need beyond the file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReadOptions {
    /// Units of an OpenCV file (which carries none): mm when not given.
    pub units: Option<Units>,
    /// Image size where the file has none (OpenCV stereo files often do not).
    pub image_size: Option<[u32; 2]>,
    /// OpenCV key names for K1 D1 K2 D2 R T, in that order (other spellings: M1, K_l, …).
    pub opencv_keys: Option<[String; 6]>,
    /// Largest pixel error of a refit of a model without an exact counterpart here (OpenCV's
    /// and mrcal's rational OPENCV8); `None`: [`refit::DEFAULT_MAX_REFIT_ERROR_PX`].
    pub max_refit_error: Option<f64>,
}

/// A calibration read from any supported file, with notes for the user.
#[derive(Debug, Clone)]
pub struct Imported {
    pub rig: StereoRig,
    pub format: Format,
    pub notes: Vec<String>,
}

/// The format of a file's text, from its content.
pub fn detect(text: &str) -> Option<Format> {
    let t = text.trim_start_matches('\u{feff}').trim_start();
    if t.starts_with('{') {
        if let Ok(v) = serde_json::from_str::<serde_json::Value>(t) {
            if v.get("format").and_then(|f| f.as_str()).is_some_and(|f| f.starts_with("fisheye-stereo/")) {
                return Some(Format::Calibration);
            }
            if v.get("value0").is_some() {
                return Some(Format::Basalt);
            }
            // JSON of neither: calibration@1's reader names what is missing
            return Some(Format::Calibration);
        }
        // a Python literal dict, else broken JSON: the JSON reader of the format it names says where
        if t.contains("'lensmodel'") || t.contains("\"lensmodel\"") {
            return Some(Format::Mrcal);
        }
        return Some(if t.contains("\"value0\"") { Format::Basalt } else { Format::Calibration });
    }
    if t.starts_with('[') {
        return Some(Format::Calibration); // JSON whose top level is not an object: said so by the reader
    }
    // OpenCV < 5 writes `%YAML:1.0`, 5.x `%YAML 1.2`
    if t.starts_with("%YAML") || t.starts_with("<?xml") || t.starts_with("<opencv_storage") {
        return Some(Format::OpenCv);
    }
    if ros::looks_like(t) {
        return Some(Format::Ros);
    }
    if t.starts_with('#') && (t.contains("'lensmodel'") || t.contains("\"lensmodel\"")) {
        return Some(Format::Mrcal);
    }
    let has = |k: &str| t.lines().any(|l| l.starts_with(k));
    if has("cam0:") {
        return Some(Format::Kalibr);
    }
    if has("K1:") || has("M1:") || has("cameraMatrix1:") {
        return Some(Format::OpenCv);
    }
    None
}

/// Read a calibration from one file of any supported format, or from a pair: two mrcal
/// .cameramodel files, two ROS camera_info files (left, right), or OpenCV's stereo sample pair
/// (intrinsics.yml, extrinsics.yml).
pub fn read(paths: &[PathBuf], options: &ReadOptions) -> Result<Imported> {
    let first = paths.first().ok_or_else(|| Error::arg("INPUT", "no calibration file given"))?;
    let text = crate::io::read_text(first)?;
    let label = first.display().to_string();
    let format = detect(&text).ok_or_else(|| {
        Error::Format {
            path: label.clone(),
            message: "not a calibration file of a known format (calibration@1, OpenCV FileStorage with K1 D1 K2 D2 R T, Kalibr camchain, basalt calibration.json, mrcal .cameramodel, ROS camera_info)".into(),
        }
    })?;
    let pair = matches!(format, Format::Mrcal | Format::Ros | Format::OpenCv);
    if paths.len() > 2 || (!pair && paths.len() > 1) {
        return Err(Error::arg(
            "INPUT2",
            format!(
                "{label} is a {} file, which holds both cameras: give it alone (pairs: mrcal and ROS left + right, \
                 OpenCV intrinsics + extrinsics)",
                format.name()
            ),
        ));
    }
    let second = match paths.get(1) {
        Some(p) => Some((crate::io::read_text(p)?, p.display().to_string())),
        None => None,
    };
    let mut notes = Vec::new();
    let rig = match format {
        Format::Calibration => StereoRig::from_json_str(&text, &label)?,
        Format::OpenCv => {
            let mut files = vec![(text.as_str(), label.as_str())];
            if let Some((t, l)) = &second {
                if detect(t) != Some(Format::OpenCv) {
                    return Err(Error::Format {
                        path: l.clone(),
                        message: format!("not an OpenCV FileStorage file, as {label} is: give the stereo sample's intrinsics.yml and extrinsics.yml"),
                    });
                }
                files.push((t.as_str(), l.as_str()));
            }
            opencv::read(&files, options, &mut notes)?
        }
        Format::Kalibr => kalibr::read(&text, &label)?,
        Format::Basalt => basalt::read(&text, &label)?,
        Format::Mrcal | Format::Ros => {
            let Some((text2, label2)) = &second else {
                let what = if format == Format::Ros { "a ROS camera_info" } else { "an mrcal .cameramodel" };
                return Err(Error::arg(
                    "INPUT2",
                    format!("{label} is {what} file of one camera: give the left and the right file"),
                ));
            };
            if format == Format::Ros {
                ros::read_pair((&text, &label), (text2, label2), options, &mut notes)?
            } else {
                mrcal::read_pair((&text, &label), (text2, label2))?
            }
        }
    };
    Ok(Imported { rig, format, notes })
}

/// How [`write()`] writes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WriteOptions {
    /// Lengths of formats without a fixed unit (OpenCV).
    pub units: Units,
    pub overwrite: bool,
    /// A camera without an exact counterpart in the format is refitted ([`refit`]) when the
    /// largest pixel error stays within this; else refused with both numbers.
    pub max_refit_error: f64,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions { units: Units::Mm, overwrite: false, max_refit_error: refit::DEFAULT_MAX_REFIT_ERROR_PX }
    }
}

/// Whether `format` has `lens` (its writers accept exactly these).
fn format_accepts(format: Format, lens: &Lens) -> bool {
    match (format, lens) {
        (Format::Calibration, _) => true,
        (Format::OpenCv, l) => matches!(l, Lens::KannalaBrandt(_) | Lens::RadTan { .. }),
        (Format::Kalibr, Lens::KannalaBrandt(_)) => true,
        (Format::Kalibr, Lens::RadTan { k3, .. }) => *k3 == 0.0,
        (Format::Kalibr, Lens::Ucm { .. } | Lens::Eucm { .. } | Lens::Ds { .. }) => true,
        (Format::Basalt, Lens::Eucm { .. } | Lens::Ds { .. }) => true,
        (Format::Basalt, Lens::KannalaBrandt(_)) => true,
        (Format::Basalt, Lens::RadTan { k1, k2, p1, p2, k3 }) => [k1, k2, p1, p2, k3].iter().all(|v| **v == 0.0),
        (Format::Mrcal, l) => matches!(l, Lens::RadTan { .. } | Lens::Stereographic),
        (Format::Ros, l) => matches!(l, Lens::KannalaBrandt(_) | Lens::RadTan { .. }),
        _ => false,
    }
}

/// The camera models `format` offers, as (name, projection model, free intrinsics —
/// indices into [`Camera::intrinsics`]), each a refit candidate for a camera without an exact
/// counterpart there.
fn refit_candidates(format: Format) -> Vec<(&'static str, ProjectionModel, &'static [usize])> {
    use ProjectionModel as P;
    const KB: &[usize] = &[0, 1, 2, 3, 4, 5, 6, 7]; // k1..k4
    const RADTAN_K3: &[usize] = &[0, 1, 2, 3, 4, 5, 6, 8, 9]; // k1 k2 k3 p1 p2
    const RADTAN: &[usize] = &[0, 1, 2, 3, 4, 5, 8, 9]; // k1 k2 p1 p2
    const OMNI_RADTAN: &[usize] = &[0, 1, 2, 3, 4, 5, 8, 9, 10]; // ξ, k1 k2 p1 p2
    const SHAPE: &[usize] = &[0, 1, 2, 3, 10, 11]; // the model's two shape parameters
    const PLAIN: &[usize] = &[0, 1, 2, 3];
    match format {
        Format::Calibration => Vec::new(),
        Format::OpenCv => {
            vec![
                ("Kannala–Brandt (cv::fisheye)", P::Equidistant, KB),
                ("pinhole k1 k2 p1 p2 k3", P::Perspective, RADTAN_K3),
            ]
        }
        Format::Kalibr => vec![
            ("pinhole-equi", P::Equidistant, KB),
            ("pinhole-radtan", P::Perspective, RADTAN),
            ("omni-radtan", P::Ucm, OMNI_RADTAN),
            ("eucm-none", P::Eucm, SHAPE),
            ("ds-none", P::Ds, SHAPE),
        ],
        Format::Basalt => vec![
            ("kb4", P::Equidistant, KB),
            ("ds", P::Ds, SHAPE),
            ("eucm", P::Eucm, SHAPE),
            ("pinhole", P::Perspective, PLAIN),
        ],
        Format::Mrcal => {
            vec![("LENSMODEL_OPENCV5", P::Perspective, RADTAN_K3), ("LENSMODEL_STEREOGRAPHIC", P::Stereographic, PLAIN)]
        }
        Format::Ros => vec![("equidistant", P::Equidistant, KB), ("plumb_bob", P::Perspective, RADTAN_K3)],
    }
}

/// The rig with each camera that has no exact counterpart in `format` replaced by the best
/// refit among every model the format offers ([`refit_candidates`], all tried) whose largest
/// error is within `tolerance` px, and a note per refitted camera; where none is, an error
/// that lists every candidate with its RMS and largest error.
fn exact_or_refit(rig: &StereoRig, format: Format, tolerance: f64) -> Result<(StereoRig, Vec<String>)> {
    use rayon::prelude::*;
    let mut out = rig.clone();
    let mut notes = Vec::new();
    for side in Side::BOTH {
        let cam = *rig.camera(side);
        if format == Format::Calibration
            || ToolCamera::from_camera(&cam, side, format.name(), |l| format_accepts(format, l)).is_ok()
        {
            continue;
        }
        let fits: Vec<(&str, Option<refit::Refit>)> = refit_candidates(format)
            .into_par_iter()
            .map(|(name, model, free)| {
                let fit = refit::model_of(&cam, model, free).filter(|r| {
                    // the writer takes exactly the fitted lens
                    ToolCamera::from_camera(&r.camera, side, format.name(), |l| format_accepts(format, l)).is_ok()
                });
                (name, fit)
            })
            .collect();
        let what = format!("the {} camera ({}{})", side.name(), cam.model, distortion_words(&cam));
        let best = fits
            .iter()
            .filter_map(|(name, r)| r.filter(|r| r.samples >= 100 && r.max_px <= tolerance).map(|r| (*name, r)))
            .min_by(|a, b| a.1.max_px.total_cmp(&b.1.max_px));
        let Some((name, r)) = best else {
            let list: Vec<String> = fits
                .iter()
                .map(|(name, r)| match r {
                    Some(r) => format!("{name} {:.2e} px RMS, {:.2e} px at most", r.rms_px, r.max_px),
                    None => format!("{name}: no fit"),
                })
                .collect();
            let nearest = fits
                .iter()
                .filter_map(|(n, r)| r.filter(|r| r.samples >= 100).map(|r| (*n, r.max_px)))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let hint = match nearest {
                Some((n, max)) if max <= 5.0 => {
                    format!(
                        " (the nearest, {n}, is written with option `max_refit_error` {:.2})",
                        (max * 1.01).max(0.01)
                    )
                }
                _ => String::new(),
            };
            return Err(Error::arg(
                "max_refit_error",
                format!(
                    "{what} has no exact counterpart in {}, and no model it offers comes within the tolerance {tolerance} px: {}{hint}",
                    format.name(),
                    list.join("; ")
                ),
            ));
        };
        let others: Vec<String> = fits
            .iter()
            .filter(|(n, _)| *n != name)
            .map(|(n, r)| match r {
                Some(r) => format!("{n} max {:.2e}", r.max_px),
                None => format!("{n} no fit"),
            })
            .collect();
        notes.push(format!(
            "note: {what} refitted as {} {name}: RMS {:.2e} px, max {:.2e} px over {} directions (option `max_refit_error` {tolerance}; also tried: {})",
            format.name(),
            r.rms_px,
            r.max_px,
            r.samples,
            if others.is_empty() { "none".to_string() } else { others.join(", ") }
        ));
        let trusted = r.camera.trusted();
        match side {
            Side::Left => out.left = trusted,
            Side::Right => out.right = trusted,
        }
    }
    Ok((out, notes))
}

/// " with k1 k2 p1 p2" (the non-zero distortion terms), or "".
fn distortion_words(cam: &Camera) -> String {
    let terms: Vec<&str> =
        Distortion::NAMES.iter().zip(cam.distortion.to_array()).filter(|(_, v)| *v != 0.0).map(|(n, _)| *n).collect();
    if terms.is_empty() {
        String::new()
    } else {
        format!(" with {}", terms.join(" "))
    }
}

/// Write `rig` in `format` to `path` (for mrcal: a folder with left.cameramodel and
/// right.cameramodel); cameras without an exact counterpart in the format are refitted within
/// `options.max_refit_error`, else nothing is written. Returns the files and the notes.
pub fn write(
    rig: &StereoRig,
    format: Format,
    path: &Path,
    options: &WriteOptions,
) -> Result<(Vec<PathBuf>, Vec<String>)> {
    let (rig, notes) = exact_or_refit(rig, format, options.max_refit_error)?;
    let (rig, units, overwrite) = (&rig, options.units, options.overwrite);
    let files = match format {
        Format::Calibration => {
            rig.save(path, overwrite)?;
            vec![path.to_path_buf()]
        }
        Format::OpenCv => {
            let text = opencv::write(rig, units)?;
            crate::io::write_file(path, text.as_bytes(), overwrite)?;
            vec![path.to_path_buf()]
        }
        Format::Kalibr => {
            let text = kalibr::write(rig)?;
            crate::io::write_file(path, text.as_bytes(), overwrite)?;
            vec![path.to_path_buf()]
        }
        Format::Basalt => {
            let text = basalt::write(rig)?;
            crate::io::write_file(path, text.as_bytes(), overwrite)?;
            vec![path.to_path_buf()]
        }
        Format::Mrcal | Format::Ros => {
            let [l, r] = if format == Format::Mrcal { mrcal::write_pair(rig)? } else { ros::write_pair(rig)? };
            let files = pair_files(format, path);
            if !overwrite {
                if let Some(p) = files.iter().find(|p| p.exists()) {
                    return Err(Error::WouldOverwrite { path: p.clone() });
                }
            }
            std::fs::create_dir_all(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
            crate::io::write_file(&files[0], l.as_bytes(), overwrite)?;
            crate::io::write_file(&files[1], r.as_bytes(), overwrite)?;
            files.to_vec()
        }
    };
    Ok((files, notes))
}

/// The names of the left and right file [`write()`] writes into the folder it is given, for
/// the formats of two files (mrcal, ROS); `None`: the format is one file at the path given.
pub fn pair_file_names(format: Format) -> Option<[&'static str; 2]> {
    match format {
        Format::Mrcal => Some(["left.cameramodel", "right.cameramodel"]),
        Format::Ros => Some(["left.yaml", "right.yaml"]),
        _ => None,
    }
}

/// The files [`write()`] writes for `format` at `path` ([`pair_file_names`] in the folder
/// `path`, or the path itself).
pub fn pair_files(format: Format, path: &Path) -> Vec<PathBuf> {
    match pair_file_names(format) {
        Some(names) => names.iter().map(|n| path.join(n)).collect(),
        None => vec![path.to_path_buf()],
    }
}

/// A lens model of another tool that has an exact counterpart here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lens {
    /// θ_d = θ(1 + k1θ² + k2θ⁴ + k3θ⁶ + k4θ⁸): equidistant + k1..k4.
    KannalaBrandt([f64; 4]),
    /// The pinhole model with k1 k2 p1 p2 k3 (OpenCV's order): perspective + radtan.
    RadTan { k1: f64, k2: f64, p1: f64, p2: f64, k3: f64 },
    /// u = f · 2 tan(θ/2) cos α + c (mrcal): stereographic with c = 2f.
    Stereographic,
    /// The unified model with radial-tangential distortion (Kalibr omni + radtan).
    Ucm { xi: f64, k1: f64, k2: f64, p1: f64, p2: f64 },
    /// The enhanced unified model (basalt, Kalibr eucm), no distortion.
    Eucm { alpha: f64, beta: f64 },
    /// The double sphere model (basalt, Kalibr ds), no distortion.
    Ds { xi: f64, alpha: f64 },
}

/// A camera as the tools write it: focal lengths, principal point, size and lens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolCamera {
    pub f: [f64; 2],
    pub c: [f64; 2],
    pub size: [u32; 2],
    pub lens: Lens,
}

impl ToolCamera {
    /// The camera here; `label`/`key` name the file and the camera's key in errors.
    pub fn to_camera(&self, label: &str, key: &str) -> Result<Camera> {
        for (k, v) in [("fx", self.f[0]), ("fy", self.f[1])] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::field(
                    label,
                    &format!("{key}.{k}"),
                    format!("the focal length must be positive, got {v}"),
                ));
            }
        }
        for (k, v) in [("cx", self.c[0]), ("cy", self.c[1])] {
            if !v.is_finite() {
                return Err(Error::field(label, &format!("{key}.{k}"), format!("expected a finite number, got {v}")));
            }
        }
        if self.size.iter().any(|&n| n == 0 || n > 65536) {
            return Err(Error::field(
                label,
                &format!("{key}.size"),
                format!("image size {:?} out of range", self.size),
            ));
        }
        let (model, scale, d) = match self.lens {
            Lens::KannalaBrandt(k) => (
                ProjectionModel::Equidistant,
                1.0,
                Distortion { k1: k[0], k2: k[1], k3: k[2], k4: k[3], ..Distortion::NONE },
            ),
            Lens::RadTan { k1, k2, p1, p2, k3 } => {
                (ProjectionModel::Perspective, 1.0, Distortion { k1, k2, k3, k4: 0.0, p1, p2 })
            }
            Lens::Stereographic => (ProjectionModel::Stereographic, 2.0, Distortion::NONE),
            Lens::Ucm { k1, k2, p1, p2, .. } => {
                (ProjectionModel::Ucm, 1.0, Distortion { k1, k2, k3: 0.0, k4: 0.0, p1, p2 })
            }
            Lens::Eucm { .. } => (ProjectionModel::Eucm, 1.0, Distortion::NONE),
            Lens::Ds { .. } => (ProjectionModel::Ds, 1.0, Distortion::NONE),
        };
        let shape = match self.lens {
            Lens::Ucm { xi, .. } => [xi, 0.0],
            Lens::Eucm { alpha, beta } => [alpha, beta],
            Lens::Ds { xi, alpha } => [xi, alpha],
            _ => model.default_shape(),
        };
        if let Err((k, why)) = model.check_shape(shape) {
            return Err(Error::field(label, &format!("{key}.{k}"), format!("{why}, got {shape:?}")));
        }
        if let Some(bad) = d.to_array().iter().find(|v| !v.is_finite()) {
            return Err(Error::field(
                label,
                &format!("{key}.distortion"),
                format!("expected finite coefficients, got {bad}"),
            ));
        }
        let cam = Camera::new(model, self.size, scale * self.f[0], scale * self.f[1], self.c[0], self.c[1], d)
            .with_shape(shape);
        if cam.fold_angle() < crate::rig::MIN_TRUSTED_FIELD_DEG.to_radians() {
            return Err(Error::field(
                label,
                &format!("{key}.distortion"),
                "the distortion folds at the centre: no usable field",
            ));
        }
        Ok(cam)
    }

    /// The tool's camera of `cam`, where `accepts` takes its lens; else an error naming the
    /// camera, the tool and why.
    pub fn from_camera(cam: &Camera, side: Side, tool: &str, accepts: impl Fn(&Lens) -> bool) -> Result<ToolCamera> {
        let d = &cam.distortion;
        let lens = match cam.model {
            ProjectionModel::Equidistant if d.is_radial() => Some(Lens::KannalaBrandt([d.k1, d.k2, d.k3, d.k4])),
            ProjectionModel::Perspective if d.k4 == 0.0 => {
                Some(Lens::RadTan { k1: d.k1, k2: d.k2, p1: d.p1, p2: d.p2, k3: d.k3 })
            }
            ProjectionModel::Stereographic if d.is_none() => Some(Lens::Stereographic),
            ProjectionModel::Ucm if d.k3 == 0.0 && d.k4 == 0.0 => {
                Some(Lens::Ucm { xi: cam.shape[0], k1: d.k1, k2: d.k2, p1: d.p1, p2: d.p2 })
            }
            ProjectionModel::Eucm if d.is_none() => Some(Lens::Eucm { alpha: cam.shape[0], beta: cam.shape[1] }),
            ProjectionModel::Ds if d.is_none() => Some(Lens::Ds { xi: cam.shape[0], alpha: cam.shape[1] }),
            _ => None,
        };
        let scale = if matches!(lens, Some(Lens::Stereographic)) { 0.5 } else { 1.0 };
        match lens.filter(|l| accepts(l)) {
            Some(lens) => {
                Ok(ToolCamera { f: [scale * cam.cx, scale * cam.cy], c: [cam.xh, cam.yh], size: cam.image_size, lens })
            }
            None => {
                let terms: Vec<&str> =
                    Distortion::NAMES.iter().zip(d.to_array()).filter(|(_, v)| *v != 0.0).map(|(n, _)| *n).collect();
                let terms = if terms.is_empty() { "no distortion".to_string() } else { terms.join(" ") };
                Err(Error::arg(
                    "format",
                    format!(
                        "the {} camera ({} with {terms}) has no exact counterpart in {tool}'s models; \
                         refitting is not implemented yet",
                        side.name(),
                        cam.model
                    ),
                ))
            }
        }
    }
}

/// Both cameras as `tool`'s Kannala–Brandt or pinhole cameras of one image size, as OpenCV's
/// and ROS's stereo files hold them; else an error naming the camera or the sizes.
pub(crate) fn kb_or_pinhole_pair(rig: &StereoRig, tool: &str) -> Result<[ToolCamera; 2]> {
    let accepts = |l: &Lens| matches!(l, Lens::KannalaBrandt(_) | Lens::RadTan { .. });
    let cams = [
        ToolCamera::from_camera(&rig.left, Side::Left, tool, accepts)?,
        ToolCamera::from_camera(&rig.right, Side::Right, tool, accepts)?,
    ];
    if cams[0].size != cams[1].size {
        return Err(Error::arg(
            "format",
            format!(
                "{tool} stereo files hold one image size; the cameras' are {:?} and {:?}",
                cams[0].size, cams[1].size
            ),
        ));
    }
    Ok(cams)
}

/// A rotation read from another tool's file: orthonormal with det +1 to 1e-6, else an error.
pub(crate) fn checked_rotation(m: DMat3, label: &str, key: &str) -> Result<DMat3> {
    let defect = (m.transpose() * m - DMat3::IDENTITY).to_cols_array().iter().fold(0.0f64, |a, b| a.max(b.abs()));
    if defect.is_nan() || defect > 1e-6 || m.determinant() <= 0.0 {
        return Err(Error::field(
            label,
            key,
            format!("not a rotation matrix (|RᵀR − I| = {defect:.1e}, det = {:.6})", m.determinant()),
        ));
    }
    Ok(m)
}

/// The relative orientation from another tool's X_R = R X_L + T (OpenCV, Kalibr), T in mm.
pub(crate) fn relative_from_rt(r: DMat3, t_mm: DVec3, label: &str, key: &str) -> Result<RelativeOrientation> {
    if !t_mm.is_finite() || t_mm.length() == 0.0 {
        return Err(Error::field(label, key, "the baseline has zero length or is not finite"));
    }
    Ok(RelativeOrientation { rotation: r, translation: -(r.transpose() * t_mm) })
}

/// OpenCV's (R, T) of a rig, T in mm: X_R = R X_L + T.
pub(crate) fn rt_of(rig: &StereoRig) -> (DMat3, DVec3) {
    let r = rig.relative.rotation;
    (r, -(r * rig.relative.translation))
}

/// A number as YAML 1.1 (PyYAML, Kalibr), YAML 1.2 and OpenCV read it back exactly: 17
/// significant digits, a point and a signed exponent.
pub(crate) fn float_text(v: f64) -> String {
    let s = format!("{v:.16e}");
    match s.find('e') {
        Some(i) if !s[i + 1..].starts_with('-') => format!("{}e+{}", &s[..i], &s[i + 1..]),
        _ => s,
    }
}
