//! Dense stereo along epipolar rows and exact 3D (paper sections 3–4): census + semi-global
//! matching of a rectified pair, a left-right check, and triangulation in the epipolar plane
//! (ERRATA.md), giving disparity and depth maps (PFM) and a coloured point cloud (PLY).
//!
//! This layer is the CPU's: `cpu/` holds the twins of `shaders/sgm.wgsl` (the reference:
//! the integer stages agree exactly, tests/stereo.rs), `fast/` the CPU matcher users run.
//! [`crate::matcher`] runs either, or the GPU's [`crate::gpu::StereoMatcher`].

pub mod cpu {
    pub mod census;
    pub mod sgm;
}
pub mod fast;
pub mod precision;
pub mod range;
pub mod triangulate;

pub use cpu::sgm::{SgmParams, SgmPaths};
pub use precision::DisparitySigma;

use crate::error::Result;
use crate::io::image_io::Image8;
use crate::io::pfm::FloatImage;
use crate::rectify::VirtualStereo;
use glam::{DVec3, Vec3};
use std::path::{Path, PathBuf};

/// What matching a rectified pair gives.
#[derive(Debug, Clone)]
pub struct StereoResult {
    /// x_L − x_R (virtual pixels) per left virtual pixel, ∞ where unknown.
    pub disparity: FloatImage,
    /// Distance from the left camera's centre (target units), ∞ where unknown.
    pub depth: FloatImage,
    /// Standard deviation of `depth` (target units; the disparity σ of
    /// [`DisparitySigma`] propagated exactly), ∞ where unknown.
    pub depth_sigma: FloatImage,
    /// Points in left-camera coordinates with the left image's colour.
    pub points: Vec<(Vec3, [u8; 3])>,
    /// Each point's depth standard deviation (target units), in the order of `points`.
    pub sigma: Vec<f32>,
}

/// Luma (BT.601) of a gray, RGB or RGBA image (gray: the first channel).
pub fn luma(img: &Image8) -> Vec<u8> {
    let mut out = Vec::new();
    luma_into(img, &mut out);
    out
}

/// [`luma`] into a buffer that a caller keeps from frame to frame.
pub fn luma_into(img: &Image8, out: &mut Vec<u8>) {
    use rayon::prelude::*;
    let c = (img.channels as usize).max(1);
    out.resize(img.data.len() / c, 0);
    // in blocks of pixels on all cores: `match` converts its pair inside the timed call
    const BLOCK: usize = 1 << 14;
    out.par_chunks_mut(BLOCK).zip(img.data.par_chunks(BLOCK * c)).for_each(|(out, src)| {
        if c < 3 {
            for (o, p) in out.iter_mut().zip(src.chunks_exact(c)) {
                *o = p[0];
            }
        } else {
            for (o, p) in out.iter_mut().zip(src.chunks_exact(c)) {
                *o = ((299 * p[0] as u32 + 587 * p[1] as u32 + 114 * p[2] as u32 + 500) / 1000) as u8;
            }
        }
    });
}

/// The disparity range the matchers take: 2 to 1024 pixels (`--max-disparity`).
pub fn check_max_disparity(max_disparity: usize) -> Result<()> {
    if !(2..=1024).contains(&max_disparity) {
        return Err(crate::Error::InvalidArgument {
            name: "max_disparity".into(),
            message: format!("{max_disparity} pixels: use 2 to 1024"),
        });
    }
    Ok(())
}

/// An error naming `left/right` where a rectified pair's images differ in size.
pub fn check_pair_size(left: &Image8, right: &Image8) -> Result<()> {
    if (left.width, left.height) != (right.width, right.height) {
        return Err(crate::Error::InvalidArgument {
            name: "left/right".into(),
            message: format!(
                "a rectified pair has one size; the left is {}×{}, the right {}×{}",
                left.width, left.height, right.width, right.height
            ),
        });
    }
    Ok(())
}

/// Depth, its σ (for the disparity σ `sigma_d`) and coloured points of every finite
/// disparity (∞ where the rays do not meet or the relative depth σ exceeds
/// `max_depth_error`; such pixels lose their disparity too).
pub fn triangulate_all(
    rect: &VirtualStereo,
    disp: &[f32],
    left: &Image8,
    sigma_d: &DisparitySigma,
    max_depth_error: f64,
) -> StereoResult {
    let [w, h] = rect.size;
    let (w, h) = (w as usize, h as usize);
    let mut depth = vec![f32::INFINITY; w * h];
    let mut depth_sigma = vec![f32::INFINITY; w * h];
    let rows = triangulate_rows(rect, disp, sigma_d, max_depth_error);
    let n = rows.iter().map(Vec::len).sum();
    let (mut points, mut sigma) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let rgb = left.with_channels(3);
    for (y, row) in rows.into_iter().enumerate() {
        for (x, p, s) in row {
            depth[y * w + x as usize] = p.length() as f32;
            depth_sigma[y * w + x as usize] = s as f32;
            let c = rgb.pixel(x, y as u32);
            points.push((p.as_vec3(), [c[0], c[1], c[2]]));
            sigma.push(s as f32);
        }
    }
    let disp: Vec<f32> = disp.iter().zip(&depth).map(|(d, z)| if z.is_finite() { *d } else { f32::INFINITY }).collect();
    StereoResult {
        disparity: FloatImage::new(w as u32, h as u32, disp),
        depth: FloatImage::new(w as u32, h as u32, depth),
        depth_sigma: FloatImage::new(w as u32, h as u32, depth_sigma),
        points,
        sigma,
    }
}

/// Every finite disparity of `disp` (`rect`'s size, row-major) triangulated, row by row on all
/// cores: per row (column, point in left-camera coordinates, σ of its distance), without the
/// points whose rays do not meet or whose σ exceeds `max_depth_error` times their distance.
fn triangulate_rows(
    rect: &VirtualStereo,
    disp: &[f32],
    sigma_d: &DisparitySigma,
    max_depth_error: f64,
) -> Vec<Vec<(u32, DVec3, f64)>> {
    use rayon::prelude::*;
    let [w, h] = rect.size;
    (0..h)
        .into_par_iter()
        .map(|y| {
            let mut row = Vec::new();
            for x in 0..w {
                let d = disp[(y * w + x) as usize];
                if !d.is_finite() {
                    continue;
                }
                let sd = sigma_d.at(x, y, d as f64);
                let Some((p, s)) = triangulate::triangulate_with_sigma(rect, x as f64, y as f64, d as f64, sd) else {
                    continue;
                };
                if s > max_depth_error * p.length() {
                    continue;
                }
                row.push((x, p, s));
            }
            row
        })
        .collect()
}

/// The points of a disparity map with their uncertainty: what [`point_cloud`] gives.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    /// Left-camera coordinates (target units).
    pub points: Vec<[f32; 3]>,
    /// Standard deviation of each point's distance from the left centre (target units).
    pub sigma: Vec<f32>,
    /// The left virtual pixel (column, row) each point was matched at.
    pub pixel: Vec<[u32; 2]>,
}

/// Triangulate every finite disparity of `disparity` (a map of `rect`'s size: x_L − x_R per
/// left virtual pixel, ∞ or NaN where unknown) with a depth σ for the disparity σ
/// `sigma_d` ([`DisparitySigma::of_maps`] is the measured model `stereo` uses). Pixels
/// whose rays do not meet in front of the cameras give no point, nor those whose σ exceeds
/// `max_depth_error` times their distance (∞ keeps all; `stereo` uses
/// [`cpu::sgm::DEFAULT_MAX_DEPTH_ERROR`]).
pub fn point_cloud(
    rect: &VirtualStereo,
    disparity: &FloatImage,
    sigma_d: &DisparitySigma,
    max_depth_error: f64,
) -> Result<PointCloud> {
    let [w, h] = rect.size;
    if [disparity.width, disparity.height] != rect.size {
        return Err(crate::Error::InvalidArgument {
            name: "disparity".into(),
            message: format!("the map is {}×{}, the virtual camera {w}×{h}", disparity.width, disparity.height),
        });
    }
    if max_depth_error.is_nan() || max_depth_error <= 0.0 {
        return Err(crate::Error::InvalidArgument {
            name: "max_depth_error".into(),
            message: format!("a positive fraction of the distance or inf, got {max_depth_error}"),
        });
    }
    let mut cloud = PointCloud::default();
    for (y, row) in triangulate_rows(rect, &disparity.data, sigma_d, max_depth_error).into_iter().enumerate() {
        for (x, p, s) in row {
            cloud.points.push(p.as_vec3().to_array());
            cloud.sigma.push(s as f32);
            cloud.pixel.push([x, y as u32]);
        }
    }
    Ok(cloud)
}

/// Binary little-endian PLY with `x y z` float, `red green blue` uchar and, where `sigma`
/// has one value per point, `sigma` float (the depth standard deviation; viewers that do not
/// know the property skip it).
pub fn encode_ply(points: &[(Vec3, [u8; 3])], sigma: &[f32]) -> Vec<u8> {
    let with_sigma = sigma.len() == points.len() && !points.is_empty();
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment fisheye-stereo: left-camera coordinates, target units{}\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n{}end_header\n",
        if with_sigma { "; sigma: depth standard deviation" } else { "" },
        points.len(),
        if with_sigma { "property float sigma\n" } else { "" }
    );
    let mut out = Vec::with_capacity(header.len() + points.len() * 19);
    out.extend_from_slice(header.as_bytes());
    for (i, (p, c)) in points.iter().enumerate() {
        for v in [p.x, p.y, p.z] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(c);
        if with_sigma {
            out.extend_from_slice(&sigma[i].to_le_bytes());
        }
    }
    out
}

/// The colour-mapped preview of a disparity map: a short rainbow for 0 … `max`, black where
/// the disparity is unknown; rows on all cores.
pub fn false_colour(disparity: &FloatImage, max: f32) -> Image8 {
    use rayon::prelude::*;
    let mut img = Image8::new(disparity.width, disparity.height, 3);
    let w = disparity.width.max(1) as usize;
    img.data
        .par_chunks_mut(3 * w)
        .zip(disparity.data.par_chunks(w))
        .for_each(|(row, ds)| false_colour_row(ds, max, row));
    img
}

/// [`false_colour`] as PNG bytes, made and encoded strip by strip on all cores
/// ([`crate::io::png_strips`]): the same pixels, without an image-sized buffer.
pub fn false_colour_png(disparity: &FloatImage, max: f32) -> Vec<u8> {
    let w = disparity.width.max(1) as usize;
    crate::io::png_strips::encode(disparity.width, disparity.height, 3, |y, row| {
        false_colour_row(&disparity.data[y * w..(y + 1) * w], max, row)
    })
}

/// Pixels of [`false_colour`] computed together, each packed into a word (the loop has no
/// branch and no float-to-integer conversion, so it vectorises), then written.
const COLOUR_RUN: usize = 64;

/// One row of [`false_colour`]: a short rainbow, blue → cyan → green → yellow → red, for
/// 0 … `max`, black where the disparity is unknown. Per channel it is
/// round(255 · (seg[k] · (1 − a) + seg[k + 1] · a)) with k = min(⌊4t⌋, 3), a = 4t − k and
/// t = clamp(d / max, 0, 1): the same operations on the same values as that formula
/// (tests/stereo.rs compares them byte for byte).
fn false_colour_row(ds: &[f32], max: f32, row: &mut [u8]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU runs AVX2 (just checked)
        #[allow(unsafe_code)]
        return unsafe { false_colour_row_avx2(ds, max, row) };
    }
    false_colour_row_body(ds, max, row)
}

/// [`false_colour_row_body`] compiled for AVX2's wider vectors: the same operations (no fused
/// multiply-adds), so the same bytes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn false_colour_row_avx2(ds: &[f32], max: f32, row: &mut [u8]) {
    false_colour_row_body(ds, max, row)
}

#[inline(always)]
fn false_colour_row_body(ds: &[f32], max: f32, row: &mut [u8]) {
    let m = max.max(1e-6);
    const TWO_23: f32 = 8_388_608.0;
    // ⌊x⌋ for 0 ≤ x < 2²³: the nearest integer (2²³ added and taken away again), less 1 where
    // that is above x
    let floor = |x: f32| {
        let r = (x + TWO_23) - TWO_23;
        r - if r > x { 1.0 } else { 0.0 }
    };
    // an integer-valued 0 ≤ y < 2²³ as an integer, from the bits of y + 2²³
    let int = |y: f32| (y + TWO_23).to_bits().wrapping_sub(TWO_23.to_bits());
    // rounded half up (f32::round for x ≥ 0)
    let round = |x: f32| {
        let i = floor(x);
        int(i) + if x - i >= 0.5 { 1 } else { 0 }
    };
    let one = |c: bool| if c { 1.0f32 } else { 0.0 };
    for (ds, row) in ds.chunks(COLOUR_RUN).zip(row.chunks_mut(3 * COLOUR_RUN)) {
        let mut d = [0.0f32; COLOUR_RUN];
        d[..ds.len()].copy_from_slice(ds);
        // each pixel's bytes R, G, B packed into one word, written 4 bytes at a time (the
        // next pixel's store overwrites the fourth)
        let mut packed = [0u32; COLOUR_RUN];
        for x in 0..COLOUR_RUN {
            let f = (d[x] / m).clamp(0.0, 1.0) * 4.0;
            let k = floor(f).min(3.0);
            let a = f - k;
            let b = 1.0 - a;
            // seg[k] and seg[k + 1] of each channel, 0 or 1
            let rgb = [
                one(k >= 3.0) * b + one(k >= 2.0) * a,
                one(k >= 1.0) * b + one(k <= 2.0) * a,
                one(k <= 1.0) * b + one(k == 0.0) * a,
            ];
            let known = if d[x].is_finite() { u32::MAX } else { 0 };
            let [r, g, b] = rgb.map(|v| round(255.0 * v) & known);
            packed[x] = r | g << 8 | b << 16;
        }
        let n = ds.len();
        for (x, p) in packed[..n - 1].iter().enumerate() {
            row[3 * x..3 * x + 4].copy_from_slice(&p.to_le_bytes());
        }
        row[3 * n - 3..3 * n].copy_from_slice(&packed[n - 1].to_le_bytes()[..3]);
    }
}

/// The files [`write_result`] writes, in its order.
pub const RESULT_FILES: [&str; 5] = ["disparity.pfm", "depth.pfm", "depth_sigma.pfm", "points.ply", "disparity.png"];

/// Write `disparity.pfm`, `depth.pfm`, `depth_sigma.pfm`, `points.ply` (with `sigma`) and
/// `disparity.png` into `dir`; nothing is written if one of them exists and `overwrite` is
/// false. See [`write_result_files`].
pub fn write_result(dir: &Path, result: &StereoResult, max_disparity: f32, overwrite: bool) -> Result<Vec<PathBuf>> {
    write_result_files(dir, result, max_disparity, true, overwrite)
}

/// [`write_result`], the colour-mapped `disparity.png` only with `preview`. The preview is
/// coloured and encoded on another thread while the other files are written, and written
/// after them. Returns the files written.
pub fn write_result_files(
    dir: &Path,
    result: &StereoResult,
    max_disparity: f32,
    preview: bool,
    overwrite: bool,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|source| crate::Error::Io { path: dir.to_path_buf(), source })?;
    let count = if preview { RESULT_FILES.len() } else { RESULT_FILES.len() - 1 };
    let paths: Vec<PathBuf> = RESULT_FILES[..count].iter().map(|n| dir.join(n)).collect();
    if !overwrite {
        if let Some(p) = paths.iter().find(|p| p.exists()) {
            return Err(crate::Error::WouldOverwrite { path: p.clone() });
        }
    }
    let (data, png) = rayon::join(
        || -> Result<()> {
            crate::io::pfm::save(&result.disparity, &paths[0], overwrite)?;
            crate::io::pfm::save(&result.depth, &paths[1], overwrite)?;
            crate::io::pfm::save(&result.depth_sigma, &paths[2], overwrite)?;
            crate::io::write_file(&paths[3], &encode_ply(&result.points, &result.sigma), overwrite)
        },
        || preview.then(|| false_colour_png(&result.disparity, max_disparity)),
    );
    data?;
    // the preview is written last, once the data files are: a failure leaves nothing after it
    if let Some(bytes) = png {
        crate::io::write_file(&paths[4], &bytes, overwrite)?;
    }
    Ok(paths)
}

/// Write `disparity.pfm` and, with `preview`, its colour-mapped `disparity.png` (coloured and
/// encoded strip by strip on all cores while the PFM is written) into `dir`, as `match` does.
/// Returns the files written.
pub fn write_disparity(
    dir: &Path,
    disparity: &FloatImage,
    max_disparity: f32,
    preview: bool,
    overwrite: bool,
) -> Result<Vec<PathBuf>> {
    let (pfm, png) = (dir.join(RESULT_FILES[0]), dir.join(RESULT_FILES[4]));
    // the preview's strips on all cores, beside the PFM
    let (data, colour) = rayon::join(
        || crate::io::pfm::save(disparity, &pfm, overwrite),
        || preview.then(|| false_colour_png(disparity, max_disparity)),
    );
    data?;
    match colour {
        Some(bytes) => {
            crate::io::write_file(&png, &bytes, overwrite)?;
            Ok(vec![pfm, png])
        }
        None => Ok(vec![pfm]),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_avx2_colour_build_gives_the_portable_bytes() {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // a sweep over 0 … max and beyond, unknown pixels, a row that ends mid-run
            let ds: Vec<f32> = (0..5000)
                .map(|k| match k % 97 {
                    0 => f32::INFINITY,
                    1 => f32::NAN,
                    _ => k as f32 * 0.0137 - 2.0,
                })
                .collect();
            for max in [64.0f32, 17.5, 1e-9] {
                let (mut portable, mut wide) = (vec![0u8; 3 * ds.len()], vec![1u8; 3 * ds.len()]);
                super::false_colour_row_body(&ds, max, &mut portable);
                // SAFETY: the CPU runs AVX2 (checked above)
                #[allow(unsafe_code)]
                unsafe {
                    super::false_colour_row_avx2(&ds, max, &mut wide)
                };
                assert!(portable == wide, "max {max}");
            }
            return;
        }
        println!("no AVX2 on this CPU: only the portable build runs here");
    }
}
