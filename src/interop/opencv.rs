//! OpenCV FileStorage: the stereo samples' K1 D1 K2 D2 R T, in YAML (`%YAML:1.0`,
//! `!!opencv-matrix` nodes or plain sequences) or XML (`<opencv_storage>`). D of 4 values is
//! cv::fisheye (Kannala–Brandt), 5 the pinhole model (k1 k2 p1 p2 k3). Other keys (R1 P1 Q …)
//! are ignored. The file carries no unit: mm unless the caller says otherwise.

use super::{checked_rotation, relative_from_rt, rt_of, Lens, ReadOptions, ToolCamera, Units};
use crate::error::{Error, Result};
use crate::rig::{Side, StereoRig};
use glam::{DMat3, DVec3};
use std::collections::HashMap;
use yaml_rust2::Yaml;

/// A FileStorage node: a matrix or sequence of numbers (row-major), or a number.
#[derive(Debug, Clone, PartialEq)]
enum Node {
    Numbers { rows: usize, cols: usize, data: Vec<f64> },
    Text(String),
}

fn yaml_number(y: &Yaml) -> Option<f64> {
    match y {
        Yaml::Real(_) => y.as_f64(),
        Yaml::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

fn yaml_nodes(text: &str, label: &str) -> Result<HashMap<String, Node>> {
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
                let (rows, cols) = (get("rows").and_then(Yaml::as_i64), get("cols").and_then(Yaml::as_i64));
                let data = get("data").and_then(Yaml::as_vec);
                match (rows, cols, data) {
                    (Some(r), Some(c), Some(d)) => {
                        let nums: Option<Vec<f64>> = d.iter().map(yaml_number).collect();
                        let Some(nums) = nums else {
                            return Err(Error::field(label, &format!("{key}.data"), "expected numbers"));
                        };
                        if r < 0 || c < 0 || (r * c) as usize != nums.len() {
                            return Err(Error::field(
                                label,
                                &key,
                                format!("a {r}×{c} matrix with {} values", nums.len()),
                            ));
                        }
                        Node::Numbers { rows: r as usize, cols: c as usize, data: nums }
                    }
                    _ => continue,
                }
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
        let node = if let (Some(r), Some(c), Some(d)) = (inner(body, "rows"), inner(body, "cols"), inner(body, "data"))
        {
            let (r, c) = (r.parse::<usize>().map_err(|_| bad("rows"))?, c.parse::<usize>().map_err(|_| bad("cols"))?);
            let data = numbers(&d).ok_or_else(|| Error::field(label, &format!("{key}.data"), "expected numbers"))?;
            if r.checked_mul(c) != Some(data.len()) {
                return Err(Error::field(label, &key, format!("a {r}×{c} matrix with {} values", data.len())));
            }
            Some(Node::Numbers { rows: r, cols: c, data })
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

pub fn read(text: &str, label: &str, options: &ReadOptions, notes: &mut Vec<String>) -> Result<StereoRig> {
    let t = text.trim_start_matches('\u{feff}').trim_start();
    let nodes = if t.starts_with("<?xml") || t.starts_with("<opencv_storage") {
        xml_nodes(t, label)?
    } else {
        yaml_nodes(t, label)?
    };
    let keys: [String; 6] = options.opencv_keys.clone().unwrap_or(DEFAULT_KEYS.map(String::from));
    let numbers = |key: &str, expected: &[usize]| -> Result<Vec<f64>> {
        match nodes.get(key) {
            None => Err(Error::field(label, key, "missing (other spellings map with --opencv-keys)")),
            Some(Node::Text(_)) => Err(Error::field(label, key, "expected numbers")),
            Some(Node::Numbers { data, .. }) => {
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
    };
    let scalar = |key: &str| -> Option<f64> {
        match nodes.get(key) {
            Some(Node::Numbers { data, .. }) if data.len() == 1 => Some(data[0]),
            _ => None,
        }
    };
    let size_key = ["image_width", "imageSize", "image_size"];
    let size: Option<[u32; 2]> = match (scalar("image_width"), scalar("image_height")) {
        (Some(w), Some(h)) => Some([w, h]),
        _ => ["imageSize", "image_size"].iter().find_map(|k| match nodes.get(*k) {
            Some(Node::Numbers { data, .. }) if data.len() == 2 => Some([data[0], data[1]]),
            _ => None,
        }),
    }
    .map(|[w, h]| {
        if w >= 1.0 && h >= 1.0 && w <= 65536.0 && h <= 65536.0 && w.fract() == 0.0 && h.fract() == 0.0 {
            Ok([w as u32, h as u32])
        } else {
            Err(Error::field(label, size_key[0], format!("image size {w}×{h} out of range")))
        }
    })
    .transpose()?
    .or(options.image_size);
    let size = size.ok_or_else(|| {
        Error::field(
            label,
            "image_width",
            "the file gives no image size (image_width/image_height): pass --image-size WxH",
        )
    })?;
    // a file written here says its unit
    let file_units = match nodes.get("units") {
        Some(Node::Text(u)) => Units::from_name(u),
        _ => None,
    };
    let units = options.units.or(file_units).unwrap_or(Units::Mm);
    let notes_out = std::cell::RefCell::new(Vec::new());
    let camera = |k_key: &str, d_key: &str| -> Result<crate::Camera> {
        let k = numbers(k_key, &[9])?;
        if k[1] != 0.0 {
            return Err(Error::field(
                label,
                k_key,
                format!("a skewed camera matrix (K[0][1] = {}) has no counterpart here", k[1]),
            ));
        }
        if k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0 {
            return Err(Error::field(label, k_key, "expected [fx 0 cx; 0 fy cy; 0 0 1]"));
        }
        let d = numbers(d_key, &[4, 5, 8, 12, 14])?;
        let lens = match d.len() {
            4 => Lens::KannalaBrandt([d[0], d[1], d[2], d[3]]),
            5 => Lens::RadTan { k1: d[0], k2: d[1], p1: d[2], p2: d[3], k3: d[4] },
            8 => {
                // the rational model has no exact counterpart: refit the pinhole model with k1..k4
                let tolerance = options.max_refit_error.unwrap_or(super::refit::DEFAULT_MAX_REFIT_ERROR_PX);
                let dd = [d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]];
                let what =
                    format!("{label}: {d_key}, OpenCV's rational model, refitted as perspective with k1..k4 p1 p2");
                let r = super::refit::accept(
                    super::refit::pinhole_of_rational([k[0], k[4]], [k[2], k[5]], dd, size),
                    tolerance,
                    &what,
                )?;
                notes_out.borrow_mut().push(format!(
                    "note: {what}: RMS {:.2e} px, max {:.2e} px over {} directions",
                    r.rms_px, r.max_px, r.samples
                ));
                return Ok(r.camera);
            }
            n => {
                return Err(Error::field(
                    label,
                    d_key,
                    format!("{n} coefficients (OpenCV's thin-prism/tilted model) have no counterpart here"),
                ))
            }
        };
        ToolCamera { f: [k[0], k[4]], c: [k[2], k[5]], size, lens }.to_camera(label, k_key)
    };
    let left = camera(&keys[0], &keys[1])?;
    let right = camera(&keys[2], &keys[3])?;
    notes.extend(notes_out.into_inner());
    let r = numbers(&keys[4], &[9, 3])?;
    let rotation = if r.len() == 3 {
        crate::calib::linalg::exp_so3(DVec3::new(r[0], r[1], r[2])) // a Rodrigues vector
    } else {
        checked_rotation(
            DMat3::from_cols_array(&[r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]]),
            label,
            &keys[4],
        )?
    };
    let t = numbers(&keys[5], &[3])?;
    let t_file = DVec3::new(t[0], t[1], t[2]);
    if options.units.is_none() && file_units.is_none() && t_file.length() < 1.0 {
        notes.push(format!(
            "note: {label}: the baseline is {:.4} mm when read as mm, as OpenCV files carry no unit: a file in metres? pass --units m",
            t_file.length()
        ));
    }
    let relative = relative_from_rt(rotation, t_file * units.mm(), label, &keys[5])?;
    Ok(StereoRig::new(left, right, relative))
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
    let accepts = |l: &Lens| matches!(l, Lens::KannalaBrandt(_) | Lens::RadTan { .. });
    let cams = [
        ToolCamera::from_camera(&rig.left, Side::Left, "OpenCV", accepts)?,
        ToolCamera::from_camera(&rig.right, Side::Right, "OpenCV", accepts)?,
    ];
    if cams[0].size != cams[1].size {
        return Err(Error::arg(
            "--to",
            format!(
                "OpenCV stereo files hold one image size; the cameras' are {:?} and {:?}",
                cams[0].size, cams[1].size
            ),
        ));
    }
    if std::mem::discriminant(&cams[0].lens) != std::mem::discriminant(&cams[1].lens) {
        return Err(Error::arg("--to", "OpenCV stereo files hold one lens model for both cameras"));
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
