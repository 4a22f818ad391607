//! Small typed accessors over `serde_json::Value` whose errors name the file and the key.

use crate::error::{Error, Result};
use glam::{DMat3, DVec3};
use serde_json::{Map, Value};

/// A JSON object with the file it came from and its key path, for error messages.
pub(crate) struct Obj<'a> {
    pub path: &'a str,
    pub prefix: String,
    pub map: &'a Map<String, Value>,
}

pub(crate) fn parse_root<'a>(path: &'a str, value: &'a Value) -> Result<Obj<'a>> {
    match value {
        Value::Object(map) => Ok(Obj { path, prefix: String::new(), map }),
        _ => Err(Error::Json { path: path.to_string(), message: "the top level is not an object".into() }),
    }
}

pub(crate) fn parse_text(path: &str, text: &str) -> Result<Value> {
    serde_json::from_str(text).map_err(|e| Error::Json { path: path.to_string(), message: e.to_string() })
}

impl<'a> Obj<'a> {
    pub fn key(&self, key: &str) -> String {
        if self.prefix.is_empty() {
            key.to_string()
        } else {
            format!("{}.{}", self.prefix, key)
        }
    }

    pub fn err(&self, key: &str, message: impl Into<String>) -> Error {
        Error::field(self.path, &self.key(key), message)
    }

    pub fn get(&self, key: &str) -> Result<&'a Value> {
        self.map.get(key).ok_or_else(|| self.err(key, "missing"))
    }

    pub fn opt(&self, key: &str) -> Option<&'a Value> {
        self.map.get(key).filter(|v| !v.is_null())
    }

    pub fn obj(&self, key: &str) -> Result<Obj<'a>> {
        match self.get(key)? {
            Value::Object(map) => Ok(Obj { path: self.path, prefix: self.key(key), map }),
            _ => Err(self.err(key, "expected an object")),
        }
    }

    pub fn str(&self, key: &str) -> Result<&'a str> {
        self.get(key)?.as_str().ok_or_else(|| self.err(key, "expected a string"))
    }

    pub fn f64(&self, key: &str) -> Result<f64> {
        number(self.get(key)?).ok_or_else(|| self.err(key, "expected a finite number"))
    }

    pub fn f64_or(&self, key: &str, default: f64) -> Result<f64> {
        match self.opt(key) {
            None => Ok(default),
            Some(v) => number(v).ok_or_else(|| self.err(key, "expected a finite number")),
        }
    }

    pub fn size(&self, key: &str) -> Result<[u32; 2]> {
        let a = self.array(key, 2)?;
        let mut out = [0u32; 2];
        for (i, v) in a.iter().enumerate() {
            out[i] = v
                .as_u64()
                .filter(|&n| n > 0 && n <= 65536)
                .ok_or_else(|| self.err(key, "expected two positive whole numbers (width, height) up to 65536"))?
                as u32;
        }
        Ok(out)
    }

    pub fn vec3(&self, key: &str) -> Result<DVec3> {
        let a = self.array(key, 3)?;
        let mut out = [0.0; 3];
        for (i, v) in a.iter().enumerate() {
            out[i] = number(v).ok_or_else(|| self.err(key, "expected three finite numbers"))?;
        }
        Ok(DVec3::from_array(out))
    }

    /// A rotation given as rows `[[r00, r01, r02], [r10, ...], [r20, ...]]`; it must be
    /// orthonormal with determinant +1 to 1e-6.
    pub fn rotation(&self, key: &str) -> Result<DMat3> {
        let rows = self.array(key, 3)?;
        let mut m = [[0.0; 3]; 3];
        for (i, row) in rows.iter().enumerate() {
            let row = row
                .as_array()
                .filter(|r| r.len() == 3)
                .ok_or_else(|| self.err(key, "expected a 3×3 matrix as three rows of three numbers"))?;
            for (j, v) in row.iter().enumerate() {
                m[i][j] = number(v).ok_or_else(|| self.err(key, "expected finite numbers"))?;
            }
        }
        let r = mat3_from_rows(m);
        let defect = (r.transpose() * r - DMat3::IDENTITY).to_cols_array().iter().fold(0.0f64, |a, b| a.max(b.abs()));
        if defect > 1e-6 || r.determinant() <= 0.0 {
            return Err(self
                .err(key, format!("not a rotation matrix (|RᵀR − I| = {defect:.1e}, det = {:.6})", r.determinant())));
        }
        Ok(r)
    }

    fn array(&self, key: &str, len: usize) -> Result<&'a Vec<Value>> {
        self.get(key)?
            .as_array()
            .filter(|a| a.len() == len)
            .ok_or_else(|| self.err(key, format!("expected an array of {len} elements")))
    }
}

fn number(v: &Value) -> Option<f64> {
    v.as_f64().filter(|x| x.is_finite())
}

/// Check the `format` key.
pub(crate) fn check_format(root: &Obj<'_>, expected: &str) -> Result<()> {
    let format = root.str("format")?;
    if format != expected {
        return Err(root.err("format", format!("unknown format `{format}`, expected `{expected}`")));
    }
    Ok(())
}

pub(crate) fn mat3_from_rows(m: [[f64; 3]; 3]) -> DMat3 {
    DMat3::from_cols_array_2d(&m).transpose()
}

pub(crate) fn mat3_rows(m: &DMat3) -> Value {
    let t = m.transpose().to_cols_array_2d();
    serde_json::json!(t)
}

pub(crate) fn vec3_value(v: DVec3) -> Value {
    serde_json::json!([v.x, v.y, v.z])
}
