//! mrcal .cameramodel: one camera per file, a Python literal dict (single quotes, `#`
//! comments, trailing commas) with 'lensmodel', 'intrinsics' (fx fy cx cy, then the model's
//! terms), 'extrinsics' (rt_cam_ref: X_cam = R(r) X_ref + t, metres), 'imagersize'; other keys
//! ('optimization_inputs' is binary) are skipped. LENSMODEL_PINHOLE, OPENCV4, OPENCV5 and
//! STEREOGRAPHIC have exact counterparts here.

use super::{Lens, ToolCamera};
use crate::calib::linalg::{exp_so3, log_so3};
use crate::error::{Error, Result};
use crate::rig::{RelativeOrientation, Side, StereoRig};
use glam::{DMat3, DVec3};
use std::collections::HashMap;

/// A Python literal value.
#[derive(Debug, Clone, PartialEq)]
pub enum Literal {
    Number(f64),
    Text(String),
    Bytes,
    List(Vec<Literal>),
    Dict(Vec<(Literal, Literal)>),
    Other,
}

struct Parser<'a> {
    s: &'a [u8],
    i: usize,
    depth: usize,
}

impl Parser<'_> {
    fn skip(&mut self) {
        while self.i < self.s.len() {
            match self.s[self.i] {
                b' ' | b'\t' | b'\r' | b'\n' => self.i += 1,
                b'#' => {
                    while self.i < self.s.len() && self.s[self.i] != b'\n' {
                        self.i += 1;
                    }
                }
                _ => break,
            }
        }
    }

    fn string(&mut self) -> std::result::Result<String, String> {
        let quote = self.s[self.i];
        self.i += 1;
        let mut out = Vec::new();
        while self.i < self.s.len() {
            let c = self.s[self.i];
            self.i += 1;
            if c == b'\\' && self.i < self.s.len() {
                out.push(self.s[self.i]);
                self.i += 1;
            } else if c == quote {
                return Ok(String::from_utf8_lossy(&out).into_owned());
            } else {
                out.push(c);
            }
        }
        Err("unterminated string".into())
    }

    fn value(&mut self) -> std::result::Result<Literal, String> {
        self.depth += 1;
        if self.depth > 64 {
            return Err("nested too deeply".into());
        }
        self.skip();
        let c = *self.s.get(self.i).ok_or("unexpected end")?;
        let v = match c {
            b'{' | b'[' | b'(' => {
                let close = match c {
                    b'{' => b'}',
                    b'[' => b']',
                    _ => b')',
                };
                self.i += 1;
                let (mut items, mut pairs) = (Vec::new(), Vec::new());
                loop {
                    self.skip();
                    match self.s.get(self.i) {
                        None => return Err("unterminated list or dict".into()),
                        Some(&x) if x == close => {
                            self.i += 1;
                            break;
                        }
                        _ => {}
                    }
                    let item = self.value()?;
                    self.skip();
                    if c == b'{' {
                        if self.s.get(self.i) != Some(&b':') {
                            return Err("expected `:` in a dict".into());
                        }
                        self.i += 1;
                        let v = self.value()?;
                        pairs.push((item, v));
                    } else {
                        items.push(item);
                    }
                    self.skip();
                    match self.s.get(self.i) {
                        Some(b',') => self.i += 1,
                        Some(&x) if x == close => {}
                        _ => return Err(format!("expected `,` or `{}`", close as char)),
                    }
                }
                if c == b'{' {
                    Literal::Dict(pairs)
                } else {
                    Literal::List(items)
                }
            }
            b'\'' | b'"' => Literal::Text(self.string()?),
            b'b' if matches!(self.s.get(self.i + 1), Some(b'\'' | b'"')) => {
                self.i += 1;
                self.string()?;
                Literal::Bytes
            }
            _ => {
                let start = self.i;
                while self.i < self.s.len() && !b",:]})\n \t\r#".contains(&self.s[self.i]) {
                    self.i += 1;
                }
                let word = std::str::from_utf8(&self.s[start..self.i]).map_err(|_| "not UTF-8")?;
                match word {
                    "True" | "False" | "None" => Literal::Other,
                    "" => return Err(format!("unexpected `{}`", c as char)),
                    w => Literal::Number(w.parse::<f64>().map_err(|_| format!("`{w}` is not a number"))?),
                }
            }
        };
        self.depth -= 1;
        Ok(v)
    }
}

/// Parse a .cameramodel's text into its top-level dict.
pub fn parse(text: &str, label: &str) -> Result<HashMap<String, Literal>> {
    let bad = |m: String| Error::Format { path: label.to_string(), message: format!("not an mrcal .cameramodel: {m}") };
    let mut p = Parser { s: text.as_bytes(), i: 0, depth: 0 };
    let v = p.value().map_err(bad)?;
    p.skip();
    if p.i != p.s.len() {
        return Err(bad("text after the dict".into()));
    }
    match v {
        Literal::Dict(pairs) => Ok(pairs
            .into_iter()
            .filter_map(|(k, v)| match k {
                Literal::Text(k) => Some((k, v)),
                _ => None,
            })
            .collect()),
        _ => Err(bad("the top level is not a dict".into())),
    }
}

fn numbers(d: &HashMap<String, Literal>, key: &str, label: &str, n: Option<usize>) -> Result<Vec<f64>> {
    let bad = |m: String| Error::field(label, key, m);
    let Some(Literal::List(items)) = d.get(key) else { return Err(bad("missing or not a list".into())) };
    let v: Option<Vec<f64>> = items
        .iter()
        .map(|x| match x {
            Literal::Number(v) => Some(*v),
            _ => None,
        })
        .collect();
    let v = v.ok_or_else(|| bad("expected numbers".into()))?;
    if let Some(n) = n.filter(|&n| n != v.len()) {
        return Err(bad(format!("expected {n} numbers, got {}", v.len())));
    }
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        return Err(bad(format!("expected finite numbers, got {x}")));
    }
    Ok(v)
}

/// One camera and its rt_cam_ref.
fn camera(text: &str, label: &str) -> Result<(crate::Camera, DMat3, DVec3)> {
    let d = parse(text, label)?;
    let Some(Literal::Text(model)) = d.get("lensmodel") else {
        return Err(Error::field(label, "lensmodel", "missing or not a string"));
    };
    let n_terms = match model.as_str() {
        "LENSMODEL_PINHOLE" | "LENSMODEL_STEREOGRAPHIC" => 0,
        "LENSMODEL_OPENCV4" => 4,
        "LENSMODEL_OPENCV5" => 5,
        "LENSMODEL_OPENCV8" => 8,
        m if m.starts_with("LENSMODEL_OPENCV") || m.starts_with("LENSMODEL_SPLINED") || m.starts_with("LENSMODEL_CAHVOR") => {
            return Err(Error::field(
                label,
                "lensmodel",
                format!("`{m}` has no counterpart here (PINHOLE, OPENCV4, OPENCV5 and STEREOGRAPHIC are exact, OPENCV8 is refitted; splined and CAHVOR models cannot be evaluated here)"),
            ))
        }
        m => return Err(Error::field(label, "lensmodel", format!("unknown lens model `{m}`"))),
    };
    let i = numbers(&d, "intrinsics", label, Some(4 + n_terms))?;
    let size = numbers(&d, "imagersize", label, Some(2))?;
    if size.iter().any(|&v| !(1.0..=65536.0).contains(&v) || v.fract() != 0.0) {
        return Err(Error::field(label, "imagersize", format!("{size:?} is not an image size")));
    }
    let rt = match d.get("extrinsics") {
        None => vec![0.0; 6],
        Some(_) => numbers(&d, "extrinsics", label, Some(6))?,
    };
    if n_terms == 8 {
        // the rational model: its nearest pinhole + k1..k4 p1 p2, within the default tolerance
        let d = [i[4], i[5], i[6], i[7], i[8], i[9], i[10], i[11]];
        let what = format!("{label}: LENSMODEL_OPENCV8 refitted as perspective with k1..k4 p1 p2");
        let r = super::refit::accept(
            super::refit::pinhole_of_rational([i[0], i[1]], [i[2], i[3]], d, [size[0] as u32, size[1] as u32]),
            super::refit::DEFAULT_MAX_REFIT_ERROR_PX,
            &what,
        )?;
        return Ok((r.camera, exp_so3(DVec3::new(rt[0], rt[1], rt[2])), DVec3::new(rt[3], rt[4], rt[5])));
    }
    let lens = match (model.as_str(), n_terms) {
        ("LENSMODEL_STEREOGRAPHIC", _) => Lens::Stereographic,
        (_, 0) => Lens::RadTan { k1: 0.0, k2: 0.0, p1: 0.0, p2: 0.0, k3: 0.0 },
        (_, 4) => Lens::RadTan { k1: i[4], k2: i[5], p1: i[6], p2: i[7], k3: 0.0 },
        _ => Lens::RadTan { k1: i[4], k2: i[5], p1: i[6], p2: i[7], k3: i[8] },
    };
    let cam = ToolCamera { f: [i[0], i[1]], c: [i[2], i[3]], size: [size[0] as u32, size[1] as u32], lens }
        .to_camera(label, "intrinsics")?;
    Ok((cam, exp_so3(DVec3::new(rt[0], rt[1], rt[2])), DVec3::new(rt[3], rt[4], rt[5])))
}

/// The rig of a left and a right .cameramodel, each (text, label).
pub fn read_pair(left: (&str, &str), right: (&str, &str)) -> Result<StereoRig> {
    let (cl, rl, tl) = camera(left.0, left.1)?;
    let (cr, rr, tr) = camera(right.0, right.1)?;
    if cl.image_size != cr.image_size {
        return Err(Error::field(
            right.1,
            "imagersize",
            format!("{:?}, but the left camera ({}) is {:?}", cr.image_size, left.1, cl.image_size),
        ));
    }
    // X_R = R_R R_Lᵀ (X_L − t_L) + t_R: rotation = R_R R_Lᵀ, translation = t_L − rotationᵀ t_R
    let rotation = rr * rl.transpose();
    let translation = (tl - rotation.transpose() * tr) * 1000.0;
    if translation.length().is_nan() || translation.length() == 0.0 {
        return Err(Error::field(right.1, "extrinsics", "both cameras at one place: zero baseline"));
    }
    Ok(StereoRig::new(cl, cr, RelativeOrientation { rotation, translation }))
}

fn model_text(c: &ToolCamera, rt: [f64; 6]) -> String {
    let (model, terms): (&str, Vec<f64>) = match c.lens {
        Lens::Stereographic => ("LENSMODEL_STEREOGRAPHIC", vec![]),
        Lens::RadTan { k1, k2, p1, p2, k3 } if [k1, k2, p1, p2, k3].iter().all(|v| *v == 0.0) => {
            ("LENSMODEL_PINHOLE", vec![])
        }
        Lens::RadTan { k1, k2, p1, p2, k3 } => ("LENSMODEL_OPENCV5", vec![k1, k2, p1, p2, k3]),
        _ => unreachable!("refused by write_pair"),
    };
    let list = |v: &[f64]| v.iter().map(|x| format!("{x:?}")).collect::<Vec<_>>().join(", ");
    let mut intrinsics = vec![c.f[0], c.f[1], c.c[0], c.c[1]];
    intrinsics.extend(terms);
    format!(
        "# written by fisheye-stereo\n{{\n    'lensmodel': '{model}',\n    # intrinsics are fx,fy,cx,cy,distortion0,distortion1,....\n    'intrinsics': [ {} ],\n    # extrinsics are rt_fromref\n    'extrinsics': [ {} ],\n    'imagersize': [ {}, {} ],\n}}\n",
        list(&intrinsics),
        list(&rt),
        c.size[0],
        c.size[1]
    )
}

/// The rig as two .cameramodel texts (left, right), the left camera the reference.
pub fn write_pair(rig: &StereoRig) -> Result<[String; 2]> {
    let accepts = |l: &Lens| matches!(l, Lens::RadTan { .. } | Lens::Stereographic);
    let l = ToolCamera::from_camera(&rig.left, Side::Left, "mrcal", accepts)?;
    let r = ToolCamera::from_camera(&rig.right, Side::Right, "mrcal", accepts)?;
    let rot = rig.relative.rotation;
    let rv = log_so3(rot);
    let t = -(rot * rig.relative.translation) / 1000.0;
    Ok([model_text(&l, [0.0; 6]), model_text(&r, [rv.x, rv.y, rv.z, t.x, t.y, t.z])])
}
