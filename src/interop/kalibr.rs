//! Kalibr camchain.yaml: `cam0`, `cam1` with `camera_model`, `intrinsics` [fu fv pu pv],
//! `distortion_model` (equidistant, radtan, none), `distortion_coeffs`, `resolution` [w, h];
//! `cam1.T_cn_cnm1` (4×4, cam0 → cam1 coordinates, metres).

use super::{checked_rotation, relative_from_rt, rt_of, Lens, ToolCamera};
use crate::error::{Error, Result};
use crate::rig::{Side, StereoRig};
use glam::{DMat3, DVec3};
use yaml_rust2::Yaml;

fn numbers(y: &Yaml, label: &str, key: &str, n: usize) -> Result<Vec<f64>> {
    let a = y.as_vec().ok_or_else(|| Error::field(label, key, format!("expected a list of {n} numbers")))?;
    let v: Option<Vec<f64>> = a
        .iter()
        .map(|x| match x {
            Yaml::Real(_) => x.as_f64(),
            Yaml::Integer(i) => Some(*i as f64),
            _ => None,
        })
        .collect();
    let v = v
        .filter(|v| v.len() == n)
        .ok_or_else(|| Error::field(label, key, format!("expected a list of {n} numbers")))?;
    if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
        return Err(Error::field(label, key, format!("expected finite numbers, got {bad}")));
    }
    Ok(v)
}

fn camera(doc: &Yaml, cam: &str, label: &str) -> Result<crate::Camera> {
    let node = &doc[cam];
    if node.is_badvalue() {
        return Err(Error::field(label, cam, "missing (a stereo camchain has cam0 and cam1)"));
    }
    let key = |k: &str| format!("{cam}.{k}");
    let text = |k: &str| -> Result<String> {
        node[k].as_str().map(str::to_string).ok_or_else(|| Error::field(label, &key(k), "missing or not a string"))
    };
    let model = text("camera_model")?;
    let n_intrinsics = match model.as_str() {
        "pinhole" => 4,
        "omni" => 5,
        "eucm" | "ds" => 6,
        other => {
            return Err(Error::field(
                label,
                &key("camera_model"),
                format!("unknown camera model `{other}` (pinhole, omni, eucm, ds)"),
            ))
        }
    };
    let all = numbers(&node["intrinsics"], label, &key("intrinsics"), n_intrinsics)?;
    // [ξ] [α β] [ξ α] come first, then fu fv pu pv
    let (shape, i) = all.split_at(n_intrinsics - 4);
    let res = numbers(&node["resolution"], label, &key("resolution"), 2)?;
    if res.iter().any(|&v| !(1.0..=65536.0).contains(&v) || v.fract() != 0.0) {
        return Err(Error::field(label, &key("resolution"), format!("{res:?} is not an image size")));
    }
    let dm = if node["distortion_model"].is_badvalue() { "none".to_string() } else { text("distortion_model")? };
    let lens = match (model.as_str(), dm.as_str()) {
        ("omni", "radtan") => {
            let d = numbers(&node["distortion_coeffs"], label, &key("distortion_coeffs"), 4)?;
            Lens::Ucm { xi: shape[0], k1: d[0], k2: d[1], p1: d[2], p2: d[3] }
        }
        ("omni", "none") => Lens::Ucm { xi: shape[0], k1: 0.0, k2: 0.0, p1: 0.0, p2: 0.0 },
        ("eucm", "none") => Lens::Eucm { alpha: shape[0], beta: shape[1] },
        ("ds", "none") => Lens::Ds { xi: shape[0], alpha: shape[1] },
        ("omni" | "eucm" | "ds", other) => {
            return Err(Error::field(
                label,
                &key("distortion_model"),
                format!(
                "`{other}` with camera model `{model}` has no counterpart here (omni: radtan or none; eucm, ds: none)"
            ),
            ))
        }
        (_, "equidistant") => {
            let d = numbers(&node["distortion_coeffs"], label, &key("distortion_coeffs"), 4)?;
            Lens::KannalaBrandt([d[0], d[1], d[2], d[3]])
        }
        (_, "radtan") => {
            let d = numbers(&node["distortion_coeffs"], label, &key("distortion_coeffs"), 4)?;
            Lens::RadTan { k1: d[0], k2: d[1], p1: d[2], p2: d[3], k3: 0.0 }
        }
        (_, "none") => Lens::RadTan { k1: 0.0, k2: 0.0, p1: 0.0, p2: 0.0, k3: 0.0 },
        (_, other) => {
            return Err(Error::field(
                label,
                &key("distortion_model"),
                format!("unknown distortion model `{other}` (equidistant, radtan, none)"),
            ))
        }
    };
    ToolCamera { f: [i[0], i[1]], c: [i[2], i[3]], size: [res[0] as u32, res[1] as u32], lens }.to_camera(label, cam)
}

pub fn read(text: &str, label: &str) -> Result<StereoRig> {
    let docs = yaml_rust2::YamlLoader::load_from_str(text)
        .map_err(|e| Error::Format { path: label.to_string(), message: format!("not valid YAML: {e}") })?;
    let doc =
        docs.into_iter().next().ok_or_else(|| Error::Format { path: label.to_string(), message: "empty".into() })?;
    let left = camera(&doc, "cam0", label)?;
    let right = camera(&doc, "cam1", label)?;
    let t = &doc["cam1"]["T_cn_cnm1"];
    let rows = t
        .as_vec()
        .filter(|r| r.len() == 4)
        .ok_or_else(|| Error::field(label, "cam1.T_cn_cnm1", "expected four rows of four numbers"))?;
    let mut m = [[0.0; 4]; 4];
    for (i, row) in rows.iter().enumerate() {
        let r = numbers(row, label, "cam1.T_cn_cnm1", 4)?;
        m[i].copy_from_slice(&r);
    }
    let rot = DMat3::from_cols_array_2d(&[
        [m[0][0], m[1][0], m[2][0]],
        [m[0][1], m[1][1], m[2][1]],
        [m[0][2], m[1][2], m[2][2]],
    ]);
    let rot = checked_rotation(rot, label, "cam1.T_cn_cnm1")?;
    let t_m = DVec3::new(m[0][3], m[1][3], m[2][3]);
    let relative = relative_from_rt(rot, t_m * 1000.0, label, "cam1.T_cn_cnm1")?;
    Ok(StereoRig::new(left, right, relative))
}

fn list(v: &[f64]) -> String {
    format!("[{}]", v.iter().map(|x| super::float_text(*x)).collect::<Vec<_>>().join(", "))
}

/// The rig as a Kalibr camchain.yaml (pinhole cameras, equidistant or radtan distortion).
pub fn write(rig: &StereoRig) -> Result<String> {
    let accepts = |l: &Lens| match l {
        Lens::RadTan { k3, .. } => *k3 == 0.0,
        Lens::Stereographic => false,
        _ => true,
    };
    let cams = [
        ToolCamera::from_camera(&rig.left, Side::Left, "Kalibr", accepts)?,
        ToolCamera::from_camera(&rig.right, Side::Right, "Kalibr", accepts)?,
    ];
    let (r, t) = rt_of(rig);
    let t = t / 1000.0;
    let mut out = String::from("# Kalibr camchain written by fisheye-stereo\n");
    for (i, c) in cams.iter().enumerate() {
        out.push_str(&format!("cam{i}:\n"));
        if i == 1 {
            out.push_str("  T_cn_cnm1:\n");
            for row in 0..3 {
                let rr = r.row(row);
                out.push_str(&format!("  - {}\n", list(&[rr.x, rr.y, rr.z, t[row]])));
            }
            out.push_str("  - [0.0, 0.0, 0.0, 1.0]\n");
        }
        let (camera_model, shape, model, coeffs) = match c.lens {
            Lens::KannalaBrandt(k) => ("pinhole", vec![], "equidistant", k.to_vec()),
            Lens::RadTan { k1, k2, p1, p2, .. } => ("pinhole", vec![], "radtan", vec![k1, k2, p1, p2]),
            Lens::Ucm { xi, k1, k2, p1, p2 } => ("omni", vec![xi], "radtan", vec![k1, k2, p1, p2]),
            Lens::Eucm { alpha, beta } => ("eucm", vec![alpha, beta], "none", vec![]),
            Lens::Ds { xi, alpha } => ("ds", vec![xi, alpha], "none", vec![]),
            Lens::Stereographic => unreachable!("refused above"),
        };
        let mut intrinsics = shape;
        intrinsics.extend([c.f[0], c.f[1], c.c[0], c.c[1]]);
        out.push_str(&format!("  camera_model: {camera_model}\n"));
        out.push_str(&format!("  intrinsics: {}\n", list(&intrinsics)));
        out.push_str(&format!("  distortion_model: {model}\n"));
        out.push_str(&format!("  distortion_coeffs: {}\n", list(&coeffs)));
        out.push_str(&format!("  resolution: [{}, {}]\n", c.size[0], c.size[1]));
        out.push_str(&format!("  rostopic: /cam{i}/image_raw\n"));
    }
    Ok(out)
}
