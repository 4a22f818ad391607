//! PFM float images (FORMATS.md): `Pf` header, width height, negative scale for
//! little-endian, rows stored bottom to top (the Middlebury convention, read by
//! OpenCV's `imread`).

use crate::error::{Error, Result};

/// Largest width or height a PFM may claim (the readers allocate only what the file holds).
pub const MAX_SIDE: u32 = 65536;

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
    refuse_nan(img, label)?;
    let mut out = Vec::with_capacity(32 + img.data.len() * 4);
    write_to(img, &mut out).expect("writing to a Vec does not fail");
    Ok(out)
}

/// Write `img` as little-endian PFM to `path` straight from its rows (no encoded copy), by
/// [`write_file_with`](crate::io::write_file_with)'s rules; NaN is refused as by [`encode`].
pub fn save(img: &FloatImage, path: &std::path::Path, overwrite: bool) -> Result<()> {
    refuse_nan(img, &path.display().to_string())?;
    crate::io::write_file_with(path, overwrite, |w| write_to(img, w))
}

fn refuse_nan(img: &FloatImage, label: &str) -> Result<()> {
    if img.data.iter().any(|v| v.is_nan()) {
        return Err(Error::Pfm { path: label.to_string(), message: "refusing to write NaN".into() });
    }
    Ok(())
}

fn write_to(img: &FloatImage, out: &mut dyn std::io::Write) -> std::io::Result<()> {
    write!(out, "Pf\n{} {}\n-1.0\n", img.width, img.height)?;
    let w = img.width as usize;
    if cfg!(target_endian = "little") {
        // the rows' bytes as they are, bottom row first, handed over a few hundred rows a call
        // (a buffered writer passes slices longer than its buffer through without a copy)
        let rows: Vec<&[f32]> = img.data.chunks_exact(w.max(1)).rev().collect();
        for group in rows.chunks(512) {
            let mut slices: Vec<std::io::IoSlice> =
                group.iter().map(|r| std::io::IoSlice::new(bytemuck::cast_slice(r))).collect();
            let mut slices = &mut slices[..];
            while !slices.is_empty() {
                match out.write_vectored(slices) {
                    Ok(0) => return Err(std::io::ErrorKind::WriteZero.into()),
                    Ok(n) => std::io::IoSlice::advance_slices(&mut slices, n),
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                    Err(e) => return Err(e),
                }
            }
        }
        return Ok(());
    }
    for row in img.data.chunks_exact(w.max(1)).rev() {
        for v in row {
            out.write_all(&v.to_le_bytes())?;
        }
    }
    Ok(())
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
    let size = |f: &str, what: &str| -> Result<u32> {
        f.parse::<u32>()
            .ok()
            .filter(|&n| n > 0 && n <= MAX_SIDE)
            .ok_or_else(|| bad(&format!("bad {what} `{f}` (expected 1 to {MAX_SIDE})")))
    };
    let width = size(fields[1], "width")?;
    let height = size(fields[2], "height")?;
    let scale: f32 = fields[3]
        .parse()
        .ok()
        .filter(|s: &f32| s.is_finite() && *s != 0.0)
        .ok_or_else(|| bad("bad scale (expected a finite non-zero number, negative for little-endian)"))?;
    let n = width as usize * height as usize;
    let body = bytes.get(pos..).ok_or_else(|| bad("truncated"))?;
    if body.len() < n * 4 {
        return Err(bad(&format!("truncated pixel data ({} of {} bytes)", body.len(), n * 4)));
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
