//! 8-bit images in memory (gray, RGB or RGBA, interleaved) and their PNG/JPEG/TIFF I/O.

use crate::error::{Error, Result};
use std::path::Path;

/// Largest image side and decoder allocation accepted: a corrupt header cannot make the
/// decoder reserve more.
pub const MAX_IMAGE_SIDE: u32 = 32768;
pub const MAX_DECODE_BYTES: u64 = 1 << 30;

fn limits() -> image::Limits {
    let mut l = image::Limits::default();
    l.max_image_width = Some(MAX_IMAGE_SIDE);
    l.max_image_height = Some(MAX_IMAGE_SIDE);
    l.max_alloc = Some(MAX_DECODE_BYTES);
    l
}

/// Decode any PNG/JPEG/TIFF file (format guessed from the content), errors naming the file.
pub fn decode(path: &Path) -> Result<image::DynamicImage> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    decode_bytes(&bytes, &path.display().to_string())
}

/// [`decode`] of bytes in memory; `label` names them in errors.
pub fn decode_bytes(bytes: &[u8], label: &str) -> Result<image::DynamicImage> {
    let bad = |message: String| Error::Image { path: label.to_string(), message };
    let mut reader =
        image::ImageReader::new(std::io::Cursor::new(bytes)).with_guessed_format().map_err(|e| bad(e.to_string()))?;
    if reader.format().is_none() {
        return Err(bad("not a PNG, JPEG or TIFF image".into()));
    }
    reader.limits(limits());
    reader.decode().map_err(|e| bad(e.to_string()))
}

/// An interleaved 8-bit image with 1 (gray), 3 (RGB) or 4 (RGBA) channels.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image8 {
    pub width: u32,
    pub height: u32,
    pub channels: u32,
    pub data: Vec<u8>,
}

impl Image8 {
    pub fn new(width: u32, height: u32, channels: u32) -> Self {
        assert!(matches!(channels, 1 | 3 | 4), "channels must be 1, 3 or 4");
        Image8 { width, height, channels, data: vec![0; (width * height * channels) as usize] }
    }

    pub fn pixel(&self, x: u32, y: u32) -> &[u8] {
        let i = ((y * self.width + x) * self.channels) as usize;
        &self.data[i..i + self.channels as usize]
    }

    pub fn pixel_mut(&mut self, x: u32, y: u32) -> &mut [u8] {
        let i = ((y * self.width + x) * self.channels) as usize;
        &mut self.data[i..i + self.channels as usize]
    }

    /// RGBA copy (for GPU upload: textures have no 3-channel 8-bit format).
    pub fn to_rgba(&self) -> Image8 {
        let mut out = Image8::new(self.width, self.height, 4);
        for (dst, src) in out.data.chunks_exact_mut(4).zip(self.data.chunks_exact(self.channels as usize)) {
            match src.len() {
                1 => dst.copy_from_slice(&[src[0], src[0], src[0], 255]),
                3 => dst.copy_from_slice(&[src[0], src[1], src[2], 255]),
                _ => dst.copy_from_slice(src),
            }
        }
        out
    }

    /// Convert between gray, RGB and RGBA by dropping channels or repeating the last one
    /// (gray → RGB repeats the gray value; RGBA → RGB drops alpha).
    pub fn with_channels(&self, channels: u32) -> Image8 {
        if channels == self.channels {
            return self.clone();
        }
        let mut out = Image8::new(self.width, self.height, channels);
        for (dst, src) in
            out.data.chunks_exact_mut(channels as usize).zip(self.data.chunks_exact(self.channels as usize))
        {
            for (c, d) in dst.iter_mut().enumerate() {
                *d = src[c.min(src.len() - 1)];
            }
        }
        out
    }

    /// Read any PNG/JPEG/TIFF (8 or 16 bit, gray or colour): gray stays gray, colour
    /// becomes RGB, alpha is dropped.
    pub fn load(path: &Path) -> Result<Image8> {
        let img = decode(path)?;
        let gray = !img.color().has_color();
        Ok(if gray {
            let g = img.to_luma8();
            Image8 { width: g.width(), height: g.height(), channels: 1, data: g.into_raw() }
        } else {
            let c = img.to_rgb8();
            Image8 { width: c.width(), height: c.height(), channels: 3, data: c.into_raw() }
        })
    }

    /// Encode as PNG.
    pub fn encode_png(&self) -> Result<Vec<u8>> {
        self.encode_png_with(image::codecs::png::CompressionType::Default)
    }

    /// Encode as PNG with the fastest compression (the same pixels, a larger file): for
    /// previews written on the critical path.
    pub fn encode_png_fast(&self) -> Result<Vec<u8>> {
        self.encode_png_with(image::codecs::png::CompressionType::Fast)
    }

    fn encode_png_with(&self, compression: image::codecs::png::CompressionType) -> Result<Vec<u8>> {
        let color = match self.channels {
            1 => image::ExtendedColorType::L8,
            3 => image::ExtendedColorType::Rgb8,
            _ => image::ExtendedColorType::Rgba8,
        };
        let mut out = Vec::new();
        image::ImageEncoder::write_image(
            image::codecs::png::PngEncoder::new_with_quality(
                &mut out,
                compression,
                image::codecs::png::FilterType::Adaptive,
            ),
            &self.data,
            self.width,
            self.height,
            color,
        )
        .map_err(|e| Error::Image { path: "<png encoder>".into(), message: e.to_string() })?;
        Ok(out)
    }

    /// Write as PNG (see [`crate::io::write_file`] for `overwrite`).
    pub fn save_png(&self, path: &Path, overwrite: bool) -> Result<()> {
        super::write_file(path, &self.encode_png()?, overwrite)
    }
}
