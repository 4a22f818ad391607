//! PFM float images (FORMATS.md): `Pf` header, width height, negative scale for
//! little-endian, rows stored bottom to top (the Middlebury convention, read by
//! OpenCV's `imread`).

use crate::error::{Error, Result};

/// A one-channel float image, rows top to bottom in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct FloatImage {
    pub width: u32,
    pub height: u32,
    pub data: Vec<f32>,
}

impl FloatImage {
    pub fn new(width: u32, height: u32, data: Vec<f32>) -> Self {
        assert_eq!(data.len(), width as usize * height as usize, "FloatImage size mismatch");
        FloatImage { width, height, data }
    }

    pub fn get(&self, x: u32, y: u32) -> f32 {
        self.data[y as usize * self.width as usize + x as usize]
    }
}

/// Encode as little-endian PFM. NaN is refused (a map never holds NaN: −1 marks "no source").
pub fn encode(img: &FloatImage, label: &str) -> Result<Vec<u8>> {
    if img.data.iter().any(|v| v.is_nan()) {
        return Err(Error::Pfm { path: label.to_string(), message: "refusing to write NaN".into() });
    }
    let header = format!("Pf\n{} {}\n-1.0\n", img.width, img.height);
    let mut out = Vec::with_capacity(header.len() + img.data.len() * 4);
    out.extend_from_slice(header.as_bytes());
    let w = img.width as usize;
    for row in img.data.chunks_exact(w.max(1)).rev() {
        for v in row {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    Ok(out)
}

/// Decode a one-channel PFM (either endianness).
pub fn decode(bytes: &[u8], label: &str) -> Result<FloatImage> {
    let bad = |m: &str| Error::Pfm { path: label.to_string(), message: m.to_string() };
    let mut fields = Vec::new();
    let mut pos = 0;
    while fields.len() < 4 && pos < bytes.len() {
        while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        let start = pos;
        while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        fields.push(std::str::from_utf8(&bytes[start..pos]).map_err(|_| bad("header is not ASCII"))?);
    }
    pos += 1; // the single whitespace after the scale
    if fields.len() < 4 || fields[0] != "Pf" {
        return Err(bad("not a one-channel PFM (expected the `Pf` header)"));
    }
    let width: u32 = fields[1].parse().map_err(|_| bad("bad width"))?;
    let height: u32 = fields[2].parse().map_err(|_| bad("bad height"))?;
    let scale: f32 = fields[3].parse().map_err(|_| bad("bad scale"))?;
    let n = width as usize * height as usize;
    let body = bytes.get(pos..).ok_or_else(|| bad("truncated"))?;
    if body.len() < n * 4 {
        return Err(bad("truncated pixel data"));
    }
    let mut data = vec![0f32; n];
    let w = width as usize;
    for (i, chunk) in body[..n * 4].chunks_exact(4).enumerate() {
        let b = [chunk[0], chunk[1], chunk[2], chunk[3]];
        let v = if scale < 0.0 { f32::from_le_bytes(b) } else { f32::from_be_bytes(b) };
        let (row, col) = (i / w, i % w);
        data[(height as usize - 1 - row) * w + col] = v;
    }
    Ok(FloatImage { width, height, data })
}
