//! Overlay PNGs: detected corners (green crosses, point 0 and the first row marked so the
//! labelling can be checked by eye; on ChArUco boards every corner's id in yellow),
//! reprojected corners (red circles) and removed outliers (magenta).

use crate::io::image_io::Image8;
use glam::DVec2;

pub const DETECTED: [u8; 3] = [40, 230, 40];
pub const REPROJECTED: [u8; 3] = [255, 40, 40];
pub const OUTLIER: [u8; 3] = [255, 0, 255];
pub const FIRST_ROW: [u8; 3] = [40, 160, 255];
pub const LABEL: [u8; 3] = [255, 230, 40];

/// 3 × 5 pixel digits, one row of 3 bits per line, top line first.
const DIGITS: [[u8; 5]; 10] = [
    [0b111, 0b101, 0b101, 0b101, 0b111],
    [0b010, 0b110, 0b010, 0b010, 0b111],
    [0b111, 0b001, 0b111, 0b100, 0b111],
    [0b111, 0b001, 0b111, 0b001, 0b111],
    [0b101, 0b101, 0b111, 0b001, 0b001],
    [0b111, 0b100, 0b111, 0b001, 0b111],
    [0b111, 0b100, 0b111, 0b101, 0b111],
    [0b111, 0b001, 0b010, 0b010, 0b010],
    [0b111, 0b101, 0b111, 0b101, 0b111],
    [0b111, 0b101, 0b111, 0b001, 0b111],
];

/// Write the number `n` with its top-left corner at (x, y), each font pixel `scale` image
/// pixels, on a black shadow so that it reads on white and black squares alike.
fn number(img: &mut Image8, n: usize, x: i64, y: i64, scale: i64, c: [u8; 3]) {
    let text = n.to_string();
    for (pass, colour) in [(0, [0, 0, 0]), (1, c)] {
        for (k, ch) in text.bytes().enumerate() {
            let glyph = DIGITS[(ch - b'0') as usize];
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..3 {
                    if bits >> (2 - col) & 1 == 0 {
                        continue;
                    }
                    let (px, py) = (x + (4 * k as i64 + col) * scale, y + row as i64 * scale);
                    for dy in 0..scale {
                        for dx in 0..scale {
                            if pass == 0 {
                                for (sx, sy) in [(1, 0), (0, 1), (1, 1), (-1, 0), (0, -1)] {
                                    put(img, px + dx + sx, py + dy + sy, colour);
                                }
                            } else {
                                put(img, px + dx, py + dy, colour);
                            }
                        }
                    }
                }
            }
        }
    }
}

/// What to draw on one image.
#[derive(Debug, Clone, Default)]
pub struct Overlay {
    /// (point index, pixel) as detected.
    pub detected: Vec<(usize, DVec2)>,
    /// Reprojections of the calibrated rig.
    pub reprojected: Vec<DVec2>,
    pub outliers: Vec<DVec2>,
    /// Inner corners per board row (to draw the first row).
    pub cols: usize,
    /// Write each detected corner's point index next to it (ChArUco boards, whose ids come
    /// from the markers and are worth checking by eye).
    pub labels: bool,
}

fn put(img: &mut Image8, x: i64, y: i64, c: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as u32) < img.width && (y as u32) < img.height {
        img.pixel_mut(x as u32, y as u32).copy_from_slice(&c);
    }
}

fn line(img: &mut Image8, a: DVec2, b: DVec2, c: [u8; 3]) {
    let n = (b - a).abs().max_element().ceil().max(1.0) as usize;
    if n > 100_000 {
        return;
    }
    for k in 0..=n {
        let p = a + (b - a) * (k as f64 / n as f64);
        put(img, p.x.round() as i64, p.y.round() as i64, c);
    }
}

fn cross(img: &mut Image8, p: DVec2, r: f64, c: [u8; 3]) {
    line(img, p - DVec2::new(r, 0.0), p + DVec2::new(r, 0.0), c);
    line(img, p - DVec2::new(0.0, r), p + DVec2::new(0.0, r), c);
}

fn circle(img: &mut Image8, p: DVec2, r: f64, c: [u8; 3]) {
    let n = (8.0 * r).ceil() as usize;
    for k in 0..n {
        let a = k as f64 / n as f64 * std::f64::consts::TAU;
        put(img, (p.x + r * a.cos()).round() as i64, (p.y + r * a.sin()).round() as i64, c);
    }
}

/// Draw the overlay on an RGB copy of `image`.
pub fn draw(image: &Image8, o: &Overlay) -> Image8 {
    let mut img = image.with_channels(3);
    let cols = o.cols.max(1);
    let first_row: Vec<DVec2> = o.detected.iter().filter(|(k, _)| *k < cols).map(|(_, p)| *p).collect();
    for w in first_row.windows(2) {
        line(&mut img, w[0], w[1], FIRST_ROW);
    }
    for (k, p) in &o.detected {
        cross(&mut img, *p, 3.0, DETECTED);
        if *k == 0 {
            circle(&mut img, *p, 7.0, FIRST_ROW);
        }
    }
    if o.labels {
        // digits twice as large where the squares leave room for them
        let mut gaps: Vec<f64> = o
            .detected
            .iter()
            .filter_map(|(k, p)| o.detected.iter().find(|(j, _)| *j == k + 1).map(|(_, q)| (*q - *p).length()))
            .collect();
        gaps.sort_by(|a, b| a.total_cmp(b));
        let scale = if gaps.get(gaps.len() / 2).is_some_and(|g| *g >= 40.0) { 2 } else { 1 };
        for (k, p) in &o.detected {
            number(&mut img, *k, p.x.round() as i64 + 2 * scale, p.y.round() as i64 + scale, scale, LABEL);
        }
    }
    for p in &o.reprojected {
        circle(&mut img, *p, 2.5, REPROJECTED);
    }
    for p in &o.outliers {
        circle(&mut img, *p, 5.0, OUTLIER);
    }
    img
}

/// Write `overlay-<camera>-<image stem>.png` for every readable image of a folder
/// detection into `dir`, with the calibration's reprojections when one is given.
/// The overlay file of one image: `overlay-<side>-<image stem>.png`.
pub fn overlay_file_name(image: &std::path::Path, side: crate::Side) -> String {
    let stem = image.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    format!("overlay-{}-{stem}.png", side.name())
}

/// Write an overlay PNG per image of `detection` into `dir` (created if missing).
pub fn write_overlays(
    dir: &std::path::Path,
    detection: &super::FolderDetection,
    board: &super::Board,
    calibration: Option<&crate::calib::calibrate::Calibration>,
    overwrite: bool,
) -> crate::Result<Vec<std::path::PathBuf>> {
    use rayon::prelude::*;
    use std::collections::HashMap;
    std::fs::create_dir_all(dir).map_err(|source| crate::Error::Io { path: dir.to_path_buf(), source })?;
    // (view name, camera) → reprojections / outlier pixels
    let mut reprojected: HashMap<(String, usize), Vec<DVec2>> = HashMap::new();
    let mut outliers: HashMap<(String, usize), Vec<usize>> = HashMap::new();
    if let Some(cal) = calibration {
        for (o, r) in &cal.residuals {
            if let Some(name) = cal.views_used.get(o.view) {
                reprojected.entry((name.clone(), o.cam)).or_default().push(o.pixel - *r);
            }
        }
        for o in &cal.outliers {
            let cam = usize::from(o.camera == "right");
            outliers.entry((o.view.clone(), cam)).or_default().push(o.point);
        }
    }
    let jobs: Vec<(usize, usize)> = (0..detection.views.len()).flat_map(|v| [(v, 0), (v, 1)]).collect();
    let written: Vec<Option<std::path::PathBuf>> = jobs
        .par_iter()
        .map(|&(vi, cam)| -> crate::Result<Option<std::path::PathBuf>> {
            let v = &detection.views[vi];
            let path = if cam == 0 { &v.pair.left } else { &v.pair.right };
            let Ok(image) = Image8::load(path) else { return Ok(None) };
            let result = if cam == 0 { &v.left } else { &v.right };
            let detected = result.corners().map(|c| c.corners.clone()).unwrap_or_default();
            let key = (v.pair.name.clone(), cam);
            let bad: Vec<DVec2> = outliers
                .get(&key)
                .map(|pts| detected.iter().filter(|(k, _)| pts.contains(k)).map(|(_, p)| *p).collect())
                .unwrap_or_default();
            let o = Overlay {
                detected,
                reprojected: reprojected.get(&key).cloned().unwrap_or_default(),
                outliers: bad,
                cols: board.cols,
                labels: board.labels_parts(),
            };
            let side = if cam == 0 { crate::Side::Left } else { crate::Side::Right };
            let out = dir.join(overlay_file_name(path, side));
            draw(&image, &o).save_png(&out, overwrite)?;
            Ok(Some(out))
        })
        .collect::<crate::Result<Vec<_>>>()?;
    Ok(written.into_iter().flatten().collect())
}
