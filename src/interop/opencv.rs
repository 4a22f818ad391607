//! OpenCV FileStorage: the stereo samples' K1 D1 K2 D2 R T, in YAML (`%YAML:1.0`,
//! `!!opencv-matrix` nodes or plain sequences) or XML (`<opencv_storage>`). D of 4 values is
//! cv::fisheye (Kannala–Brandt), 5 the pinhole model (k1 k2 p1 p2 k3). Other keys (R1 P1 Q …)
//! are ignored. The file carries no unit: mm unless the caller says otherwise.

use super::{checked_rotation, relative_from_rt, rt_of, Lens, ReadOptions, ToolCamera, Units};
use crate::error::{Error, Result};
use crate::rig::StereoRig;
use glam::{DMat3, DVec3};
use std::collections::HashMap;
use yaml_rust2::Yaml;

/// A FileStorage node: a matrix or sequence of numbers (row-major), or a number.
#[derive(Debug, Clone, PartialEq)]
enum Node {
    Numbers { rows: usize, cols: usize, data: Vec<f64> },
    Text(String),
}

/// A YAML scalar as a number (an integer too), else `None`.
pub(crate) fn yaml_number(y: &Yaml) -> Option<f64> {
    match y {
        Yaml::Real(_) => y.as_f64(),
        Yaml::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

fn yaml_nodes(text: &str, label: &str) -> Result<HashMap<String, Node>> {
    // OpenCV < 5 writes `%YAML:1.0`, which no YAML parser takes; 5.x writes `%YAML 1.2`
    let body = match text.strip_prefix("%YAML:1.0") {
        Some(rest) => rest.to_string(),
        None => text.to_string(),
    };
    let docs = yaml_rust2::YamlLoader::load_from_str(&body)
        .map_err(|e| Error::Format { path: label.to_string(), message: format!("not valid YAML: {e}") })?;
    let Some(Yaml::Hash(map)) = docs.into_iter().next() else {
        return Err(Error::Format { path: label.to_string(), message: "the top level is not a mapping".into() });
    };
    let mut out = HashMap::new();
    for (k, v) in map {
        let Some(key) = k.as_str().map(str::to_string) else { continue };
        let node = match &v {
            Yaml::Hash(h) => {
                let get = |n: &str| h.get(&Yaml::String(n.into()));
                // a mapping without `data` is no matrix (e.g. a nested structure of another tool)
                let Some(data) = get("data") else { continue };
                let nums: Option<Vec<f64>> = data.as_vec().and_then(|d| d.iter().map(yaml_number).collect());
                let Some(nums) = nums else {
                    return Err(Error::field(label, &format!("{key}.data"), "expected a sequence of numbers"));
                };
                let shape = match (get("rows").and_then(Yaml::as_i64), get("cols").and_then(Yaml::as_i64)) {
                    (Some(r), Some(c)) => vec![r, c],
                    // `!!opencv-nd-matrix` (cv2 writes 1-D numpy arrays so): `sizes: [ n, … ]`
                    _ => match get("sizes") {
                        Some(Yaml::Array(a)) => match a.iter().map(Yaml::as_i64).collect::<Option<Vec<i64>>>() {
                            Some(s) if !s.is_empty() => s,
                            _ => return Err(Error::field(label, &format!("{key}.sizes"), "expected integers")),
                        },
                        Some(Yaml::Integer(n)) => vec![*n],
                        Some(_) => return Err(Error::field(label, &format!("{key}.sizes"), "expected integers")),
                        None => {
                            return Err(Error::field(label, &key, "a matrix needs rows and cols (or sizes)"));
                        }
                    },
                };
                Node::from_shape(&shape, nums, label, &key)?
            }
            Yaml::Array(a) => match a.iter().map(yaml_number).collect::<Option<Vec<f64>>>() {
                Some(nums) => Node::Numbers { rows: nums.len(), cols: 1, data: nums },
                None => continue,
            },
            Yaml::String(s) => Node::Text(s.clone()),
            other => match yaml_number(other) {
                Some(n) => Node::Numbers { rows: 1, cols: 1, data: vec![n] },
                None => continue,
            },
        };
        out.insert(key, node);
    }
    Ok(out)
}

impl Node {
    /// A matrix of `shape` (rows, cols; or the `sizes` of an nd-matrix, whose product must be
    /// the number of values: one dimension is a column).
    fn from_shape(shape: &[i64], data: Vec<f64>, label: &str, key: &str) -> Result<Node> {
        let dims = shape.iter().map(|&d| usize::try_from(d).ok()).collect::<Option<Vec<usize>>>();
        let count = dims.as_ref().and_then(|d| d.iter().try_fold(1usize, |a, &b| a.checked_mul(b)));
        let what = || shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join("×");
        if count != Some(data.len()) {
            return Err(Error::field(label, key, format!("a {} matrix with {} values", what(), data.len())));
        }
        let dims = dims.unwrap_or_default();
        let (rows, cols) = match dims[..] {
            [r, c] => (r, c),
            _ => (data.len(), 1),
        };
        Ok(Node::Numbers { rows, cols, data })
    }
}

/// The XML flavour: `<KEY type_id="opencv-matrix"><rows>…</rows><cols>…</cols><dt>…</dt>
/// <data>…</data></KEY>` or `<KEY>numbers</KEY>` under `<opencv_storage>`.
fn xml_nodes(text: &str, label: &str) -> Result<HashMap<String, Node>> {
    let bad = |m: &str| Error::Format { path: label.to_string(), message: format!("not OpenCV XML: {m}") };
    let start = text.find("<opencv_storage>").ok_or_else(|| bad("no <opencv_storage>"))? + "<opencv_storage>".len();
    let end = text.find("</opencv_storage>").ok_or_else(|| bad("no </opencv_storage>"))?;
    let mut rest = &text[start..end.max(start)];
    let mut out = HashMap::new();
    let inner = |body: &str, tag: &str| -> Option<String> {
        let open = format!("<{tag}>");
        let a = body.find(&open)? + open.len();
        let b = body[a..].find(&format!("</{tag}>"))? + a;
        Some(body[a..b].trim().to_string())
    };
    let numbers = |s: &str| -> Option<Vec<f64>> { s.split_whitespace().map(|t| t.parse::<f64>().ok()).collect() };
    while let Some(lt) = rest.find('<') {
        rest = &rest[lt + 1..];
        if rest.starts_with('!') || rest.starts_with('?') || rest.starts_with('/') {
            continue;
        }
        let name_end = rest.find(|c: char| c == '>' || c.is_whitespace()).ok_or_else(|| bad("unclosed tag"))?;
        let key = rest[..name_end].to_string();
        let close = format!("</{key}>");
        let open_end = rest.find('>').ok_or_else(|| bad("unclosed tag"))? + 1;
        let body_end = rest.find(&close).ok_or_else(|| bad(&format!("no {close}")))?;
        let body = &rest[open_end..body_end.max(open_end)];
        let shape = match (inner(body, "rows"), inner(body, "cols"), inner(body, "sizes")) {
            (Some(r), Some(c), _) => Some(vec![r, c]),
            // type_id="opencv-nd-matrix" (cv2 writes 1-D numpy arrays so): <sizes>n …</sizes>
            (_, _, Some(s)) => Some(s.split_whitespace().map(str::to_string).collect()),
            _ => None,
        };
        let node = if let (Some(shape), Some(d)) = (shape, inner(body, "data")) {
            let shape = shape
                .iter()
                .map(|v| v.parse::<i64>())
                .collect::<std::result::Result<Vec<i64>, _>>()
                .ok()
                .filter(|s| !s.is_empty())
                .ok_or_else(|| Error::field(label, &key, "rows, cols or sizes are not integers"))?;
            let data = numbers(&d).ok_or_else(|| Error::field(label, &format!("{key}.data"), "expected numbers"))?;
            Some(Node::from_shape(&shape, data, label, &key)?)
        } else if let Some(nums) = numbers(body.trim()).filter(|n| !n.is_empty()) {
            Some(Node::Numbers { rows: nums.len(), cols: 1, data: nums })
        } else {
            Some(Node::Text(body.trim().trim_matches('"').to_string()))
        };
        if let Some(n) = node {
            out.insert(key, n);
        }
        rest = &rest[body_end + close.len()..];
    }
    Ok(out)
}

/// The default names of K1 D1 K2 D2 R T.
pub const DEFAULT_KEYS: [&str; 6] = ["K1", "D1", "K2", "D2", "R", "T"];

/// The names real writers use for each of K1 D1 K2 D2 R T, tried in this order where no
/// `--opencv-keys` are given: this project's and most scripts' K1 D1, OpenCV's stereo sample
/// (samples/cpp/stereo_calib.cpp) M1 D1, cv::stereoCalibrate's argument names.
const KEY_SPELLINGS: [&[&str]; 6] = [
    &["K1", "M1", "cameraMatrix1", "camera_matrix1"],
    &["D1", "distCoeffs1", "dist_coeffs1"],
    &["K2", "M2", "cameraMatrix2", "camera_matrix2"],
    &["D2", "distCoeffs2", "dist_coeffs2"],
    &["R"],
    &["T"],
];

/// The nodes of one or more FileStorage files (OpenCV's stereo sample splits a rig into
/// intrinsics.yml and extrinsics.yml), each with the file it came from; the first file that
/// has a key wins.
struct Nodes {
    nodes: HashMap<String, (Node, String)>,
    labels: Vec<String>,
}

impl Nodes {
    fn parse(files: &[(&str, &str)]) -> Result<Nodes> {
        let mut nodes = HashMap::new();
        for &(text, label) in files {
            let t = text.trim_start_matches('\u{feff}').trim_start();
            let parsed = if t.starts_with("<?xml") || t.starts_with("<opencv_storage") {
                xml_nodes(t, label)?
            } else {
                yaml_nodes(t, label)?
            };
            for (k, v) in parsed {
                nodes.entry(k).or_insert((v, label.to_string()));
            }
        }
        Ok(Nodes { nodes, labels: files.iter().map(|f| f.1.to_string()).collect() })
    }

    fn get(&self, key: &str) -> Option<(&Node, &str)> {
        self.nodes.get(key).map(|(n, l)| (n, l.as_str()))
    }

    /// The file named in an error about a missing key: the first (or all of them).
    fn where_missing(&self) -> String {
        self.labels.join(" + ")
    }

    /// The key used for `role` (an index into [`DEFAULT_KEYS`]).
    fn key_for(&self, role: usize, options: &ReadOptions) -> String {
        if let Some(keys) = &options.opencv_keys {
            return keys[role].clone();
        }
        let spellings = KEY_SPELLINGS[role];
        // the first spelling the files have; the default's name in the error where none is
        spellings.iter().find(|k| self.nodes.contains_key(**k)).unwrap_or(&spellings[0]).to_string()
    }

    fn numbers(&self, key: &str, expected: &[usize]) -> Result<Vec<f64>> {
        match self.get(key) {
            None => Err(Error::field(
                &self.where_missing(),
                key,
                "missing (other spellings map with option `opencv_keys`; a rig split over two files: give both)",
            )),
            Some((Node::Text(_), label)) => Err(Error::field(label, key, "expected numbers")),
            Some((Node::Numbers { data, .. }, label)) => {
                if !expected.contains(&data.len()) {
                    return Err(Error::field(
                        label,
                        key,
                        format!(
                            "expected {} values, got {}",
                            expected.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(" or "),
                            data.len()
                        ),
                    ));
                }
                if let Some(bad) = data.iter().find(|v| !v.is_finite()) {
                    return Err(Error::field(label, key, format!("expected finite numbers, got {bad}")));
                }
                Ok(data.clone())
            }
        }
    }

    fn label_of(&self, key: &str) -> String {
        self.get(key).map(|(_, l)| l.to_string()).unwrap_or_else(|| self.where_missing())
    }

    fn scalar(&self, key: &str) -> Option<f64> {
        match self.get(key) {
            Some((Node::Numbers { data, .. }, _)) if data.len() == 1 => Some(data[0]),
            _ => None,
        }
    }

    /// The image size: image_width + image_height, or imageSize / image_size as [w, h].
    fn image_size(&self) -> Result<Option<[u32; 2]>> {
        let (key, size) = match (self.scalar("image_width"), self.scalar("image_height")) {
            (Some(w), Some(h)) => ("image_width", Some([w, h])),
            _ => ["imageSize", "image_size"]
                .iter()
                .find_map(|k| match self.get(k) {
                    Some((Node::Numbers { data, .. }, _)) if data.len() == 2 => Some((*k, Some([data[0], data[1]]))),
                    _ => None,
                })
                .unwrap_or(("image_width", None)),
        };
        size.map(|[w, h]| {
            if w >= 1.0 && h >= 1.0 && w <= 65536.0 && h <= 65536.0 && w.fract() == 0.0 && h.fract() == 0.0 {
                Ok([w as u32, h as u32])
            } else {
                Err(Error::field(&self.label_of(key), key, format!("image size {w}×{h} out of range")))
            }
        })
        .transpose()
    }
}

/// A rig from one FileStorage file, or from OpenCV's stereo sample pair (intrinsics.yml with
/// M1 D1 M2 D2, extrinsics.yml with R T); `files` are (text, label) pairs.
pub fn read(files: &[(&str, &str)], options: &ReadOptions, notes: &mut Vec<String>) -> Result<StereoRig> {
    let nodes = Nodes::parse(files)?;
    let keys: [String; 6] = std::array::from_fn(|role| nodes.key_for(role, options));
    // a missing camera says so before the image size does (e.g. extrinsics.yml alone)
    nodes.numbers(&keys[0], &[9])?;
    let size = nodes.image_size()?.or(options.image_size);
    let size = size.ok_or_else(|| {
        Error::field(
            &nodes.where_missing(),
            "image_width",
            "the file gives no image size (image_width/image_height, imageSize): give it (option `image_size`)",
        )
    })?;
    // a file written here says its unit
    let file_units = match nodes.get("units") {
        Some((Node::Text(u), _)) => Units::from_name(u),
        _ => None,
    };
    let units = options.units.or(file_units).unwrap_or(Units::Mm);
    let notes_out = std::cell::RefCell::new(Vec::new());
    let camera = |k_key: &str, d_key: &str| -> Result<crate::Camera> {
        let k = nodes.numbers(k_key, &[9])?;
        let (k_label, d_label) = (nodes.label_of(k_key), nodes.label_of(d_key));
        if k[1] != 0.0 {
            return Err(Error::field(
                &k_label,
                k_key,
                format!("a skewed camera matrix (K[0][1] = {}) has no counterpart here", k[1]),
            ));
        }
        if k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0 {
            return Err(Error::field(&k_label, k_key, "expected [fx 0 cx; 0 fy cy; 0 0 1]"));
        }
        let d = nodes.numbers(d_key, &[4, 5, 8, 12, 14])?;
        let (tolerance, label) = (options.max_refit_error, d_label.as_str());
        let camera =
            lens_of(&d, [k[0], k[4]], [k[2], k[5]], size, (label, d_key), tolerance, &mut notes_out.borrow_mut())?;
        match camera {
            LensOrCamera::Lens(lens) => {
                ToolCamera { f: [k[0], k[4]], c: [k[2], k[5]], size, lens }.to_camera(&k_label, k_key)
            }
            LensOrCamera::Refitted(cam) => Ok(cam),
        }
    };
    let left = camera(&keys[0], &keys[1])?;
    let right = camera(&keys[2], &keys[3])?;
    notes.extend(notes_out.into_inner());
    let r = nodes.numbers(&keys[4], &[9, 3])?;
    let rotation = if r.len() == 3 {
        crate::calib::linalg::exp_so3(DVec3::new(r[0], r[1], r[2])) // a Rodrigues vector
    } else {
        checked_rotation(
            DMat3::from_cols_array(&[r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]]),
            &nodes.label_of(&keys[4]),
            &keys[4],
        )?
    };
    let t = nodes.numbers(&keys[5], &[3])?;
    let t_label = nodes.label_of(&keys[5]);
    let t_file = DVec3::new(t[0], t[1], t[2]);
    if options.units.is_none() && file_units.is_none() && t_file.length() < 1.0 {
        notes.push(format!(
            "note: {t_label}: the baseline is {:.4} mm when read as mm, as OpenCV files carry no unit: a file in metres? give option `units` m",
            t_file.length()
        ));
    }
    let relative = relative_from_rt(rotation, t_file * units.mm(), &t_label, &keys[5])?;
    Ok(StereoRig::new(left, right, relative))
}

/// What OpenCV's distortion vector (k1 k2 p1 p2 [k3 [k4 k5 k6 …]]) or cv::fisheye's (k1..k4)
/// is here: a lens with an exact counterpart, or a camera refitted within the tolerance.
pub(crate) enum LensOrCamera {
    Lens(Lens),
    Refitted(crate::Camera),
}

/// The lens of a distortion vector of `d.len()` values (4: cv::fisheye, 5: pinhole, 8: the
/// rational model, refitted unless k4 = k5 = k6 = 0); `at` names the file and key in errors.
pub(crate) fn lens_of(
    d: &[f64],
    f: [f64; 2],
    c: [f64; 2],
    size: [u32; 2],
    at: (&str, &str),
    tolerance: Option<f64>,
    notes: &mut Vec<String>,
) -> Result<LensOrCamera> {
    let (label, d_key) = at;
    Ok(LensOrCamera::Lens(match d.len() {
        4 => Lens::KannalaBrandt([d[0], d[1], d[2], d[3]]),
        5 => Lens::RadTan { k1: d[0], k2: d[1], p1: d[2], p2: d[3], k3: d[4] },
        // the rational model without its denominator is the pinhole model exactly
        8 if d[5..8].iter().all(|v| *v == 0.0) => Lens::RadTan { k1: d[0], k2: d[1], p1: d[2], p2: d[3], k3: d[4] },
        8 => {
            // the rational model has no exact counterpart: refit the pinhole model with k1..k4
            let tolerance = tolerance.unwrap_or(super::refit::DEFAULT_MAX_REFIT_ERROR_PX);
            let dd = [d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]];
            let what = format!("{label}: {d_key}, OpenCV's rational model, refitted as perspective with k1..k4 p1 p2");
            let r = super::refit::accept(super::refit::pinhole_of_rational(f, c, dd, size), tolerance, &what)?;
            notes.push(format!(
                "note: {what}: RMS {:.2e} px, max {:.2e} px over {} directions",
                r.rms_px, r.max_px, r.samples
            ));
            return Ok(LensOrCamera::Refitted(r.camera));
        }
        n => {
            return Err(Error::field(
                label,
                d_key,
                format!("{n} coefficients (OpenCV's thin-prism/tilted model) have no counterpart here"),
            ))
        }
    }))
}

fn matrix(out: &mut String, key: &str, rows: usize, cols: usize, data: &[f64]) {
    let values: Vec<String> = data.iter().map(|v| super::float_text(*v)).collect();
    out.push_str(&format!(
        "{key}: !!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [ {} ]\n",
        values.join(", ")
    ));
}

/// The rig as an OpenCV FileStorage YAML (K1 D1 K2 D2 R T, image_width, image_height), T in
/// `units`; a camera without an exact cv::fisheye or pinhole counterpart is an error.
pub fn write(rig: &StereoRig, units: Units) -> Result<String> {
    let cams = super::kb_or_pinhole_pair(rig, "OpenCV")?;
    if std::mem::discriminant(&cams[0].lens) != std::mem::discriminant(&cams[1].lens) {
        return Err(Error::arg("format", "OpenCV stereo files hold one lens model for both cameras"));
    }
    let mut out = String::from("%YAML:1.0\n---\n");
    out.push_str(&format!("image_width: {}\nimage_height: {}\n", cams[0].size[0], cams[0].size[1]));
    for (i, c) in cams.iter().enumerate() {
        matrix(&mut out, &format!("K{}", i + 1), 3, 3, &[c.f[0], 0.0, c.c[0], 0.0, c.f[1], c.c[1], 0.0, 0.0, 1.0]);
        match c.lens {
            Lens::KannalaBrandt(k) => matrix(&mut out, &format!("D{}", i + 1), 1, 4, &k),
            Lens::RadTan { k1, k2, p1, p2, k3 } => {
                matrix(&mut out, &format!("D{}", i + 1), 1, 5, &[k1, k2, p1, p2, k3])
            }
            _ => unreachable!("refused above"),
        }
    }
    let (r, t) = rt_of(rig);
    let rows = r.transpose().to_cols_array();
    matrix(&mut out, "R", 3, 3, &rows);
    let t = t / units.mm();
    matrix(&mut out, "T", 3, 1, &[t.x, t.y, t.z]);
    out.push_str(&format!(
        "units: \"{}\"\n",
        match units {
            Units::Mm => "mm",
            Units::Cm => "cm",
            Units::M => "m",
        }
    ));
    Ok(out)
}
