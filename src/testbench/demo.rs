//! `fisheye-stereo demo`: a built-in rig with > 180° lenses looking into a procedural
//! room, rectified with both epipolar models, with epipolar rows drawn across each pair.

use crate::backend::Backend;
use crate::camera::{Camera, Distortion, ProjectionModel};
use crate::error::Result;
use crate::gpu::SamplingMode;
use crate::io::image_io::Image8;
use crate::pipeline::rectify_pair;
use crate::rectify::{RectificationModel, VirtualOptions, VirtualStereo};
use crate::rig::{RelativeOrientation, StereoRig};
use crate::testbench::room::Room;
use glam::{DMat3, DVec3};
use std::path::{Path, PathBuf};

/// The demo's rig: two equisolid 1280×960 fish-eyes that see 200° across the width
/// (φ = 100° at the left and right edges) and 140° top to bottom, 120 mm apart, slightly
/// rotated and distorted.
pub fn demo_rig() -> StereoRig {
    let left = Camera::new(
        ProjectionModel::Equisolid,
        [1280, 960],
        835.0,
        836.0,
        641.3,
        478.2,
        Distortion { k1: 0.01, k2: -0.004, k3: 0.0, k4: 0.0, p1: 2e-4, p2: -1e-4 },
    );
    let right = Camera::new(
        ProjectionModel::Equisolid,
        [1280, 960],
        838.0,
        837.5,
        636.9,
        482.6,
        Distortion { k1: 0.012, k2: -0.005, k3: 0.0, k4: 0.0, p1: -1e-4, p2: 2e-4 },
    );
    let rotation = DMat3::from_axis_angle(DVec3::new(0.3, -1.0, 0.4).normalize(), 2.5f64.to_radians());
    StereoRig::new(left, right, RelativeOrientation { rotation, translation: DVec3::new(120.0, 0.8, -1.5) })
}

/// A frame-filling rig of two equidistant 960×720 fish-eyes that see 240° across the width
/// (the frame's corners 150° off the axis, behind the camera), 120 mm apart, slightly
/// rotated: epipolar planes seen up to |β| ≈ 180°, where the stretching virtual models
/// upsample without bound.
pub fn frame_filling_rig() -> StereoRig {
    let f = 230.0;
    let left = Camera::new(ProjectionModel::Equidistant, [960, 720], f, f, 479.5, 359.5, Distortion::default());
    let right = Camera::new(
        ProjectionModel::Equidistant,
        [960, 720],
        f * 1.003,
        f * 1.002,
        481.0,
        358.0,
        Distortion::default(),
    );
    let rotation = DMat3::from_axis_angle(DVec3::new(0.3, -1.0, 0.4).normalize(), 1.5f64.to_radians());
    StereoRig::new(left, right, RelativeOrientation { rotation, translation: DVec3::new(120.0, 0.5, -1.0) })
}

/// Two images side by side (same height).
pub fn side_by_side(a: &Image8, b: &Image8) -> Image8 {
    let ch = a.channels;
    let mut out = Image8::new(a.width + b.width, a.height.max(b.height), ch);
    for y in 0..out.height {
        for (img, x0) in [(a, 0), (b, a.width)] {
            if y < img.height {
                let src = &img.data[(y * img.width * ch) as usize..((y + 1) * img.width * ch) as usize];
                let start = ((y * out.width + x0) * ch) as usize;
                out.data[start..start + src.len()].copy_from_slice(src);
            }
        }
    }
    out
}

/// Draw `count` evenly spaced horizontal lines (alternating colours) across an RGB image.
pub fn draw_rows(img: &mut Image8, count: u32) {
    let colours = [[255, 255, 0], [0, 255, 255], [255, 0, 255]];
    for i in 0..count {
        let y = (i + 1) * img.height / (count + 1);
        for x in 0..img.width {
            let c = colours[i as usize % 3];
            let px = img.pixel_mut(x, y);
            let n = px.len().min(3);
            px[..n].copy_from_slice(&c[..n]);
        }
    }
}

/// What the demo wrote and how.
#[derive(Debug, Clone)]
pub struct DemoReport {
    pub files: Vec<PathBuf>,
    pub backend: Backend,
    pub adapter: Option<String>,
    /// (model, virtual size, coverage of the left map).
    pub models: Vec<(RectificationModel, [u32; 2], f64)>,
}

/// Every file the demo writes into its folder ([`run_demo`] and [`run_stereo_demo`] for both
/// epipolar models), so a caller can check them before any work.
pub fn demo_files() -> Vec<String> {
    let mut names = vec!["fisheye_pair.png".to_string(), "calibration.json".to_string()];
    for m in [RectificationModel::EpipolarEquidistant, RectificationModel::EpipolarStereographic] {
        names.push(format!("{}.png", m.name()));
        names.push(format!("{}.json", m.name()));
        for part in ["disparity.png", "points.ply", "left.png", "right.png"] {
            names.push(format!("stereo-{}-{part}", m.name()));
        }
    }
    names
}

/// Render the built-in scene, rectify it with both epipolar models, and write
/// `fisheye_pair.png`, `calibration.json`, and per model `<model>.png` (the rectified
/// pair with epipolar rows) and `<model>.json` (its rectification@1).
pub fn run_demo(dir: &Path, backend: Backend, overwrite: bool) -> Result<DemoReport> {
    let rig = demo_rig();
    let [left, right] = Room::default().render_pair(&rig);
    let mut planned = vec![dir.join("fisheye_pair.png"), dir.join("calibration.json")];
    let models = [RectificationModel::EpipolarEquidistant, RectificationModel::EpipolarStereographic];
    for m in models {
        planned.push(dir.join(format!("{}.png", m.name())));
        planned.push(dir.join(format!("{}.json", m.name())));
    }
    if !overwrite {
        if let Some(p) = planned.iter().find(|p| p.exists()) {
            return Err(crate::Error::WouldOverwrite { path: p.clone() });
        }
    }
    std::fs::create_dir_all(dir).map_err(|source| crate::Error::Io { path: dir.to_path_buf(), source })?;
    side_by_side(&left, &right).save_png(&planned[0], true)?;
    rig.save(&planned[1], true)?;
    let mut report = DemoReport { files: planned.clone(), backend, adapter: None, models: Vec::new() };
    for (i, m) in models.into_iter().enumerate() {
        let rect = VirtualStereo::for_rig(&rig, m, &VirtualOptions::default())?;
        let pair = rectify_pair(&rig, &rect, &left, &right, backend, SamplingMode::Lut)?;
        report.adapter = pair.adapter.clone();
        let mut sbs = side_by_side(&pair.images[0], &pair.images[1]);
        draw_rows(&mut sbs, 12);
        sbs.save_png(&planned[2 + 2 * i], true)?;
        rect.save(&planned[3 + 2 * i], true)?;
        report.models.push((m, rect.size, pair.maps[0].coverage()));
    }
    Ok(report)
}

/// The demo's dense-stereo stage: rectify `images` (of `scene` through `rig`) with `model`,
/// match, triangulate, and compare with the scene within 3 m. Writes
/// `stereo-<model>-disparity.png`, `stereo-<model>-points.ply` and the rectified pair
/// `stereo-<model>-left.png` / `-right.png` (gray: what any other matcher can be run on)
/// into `dir`; the files in that order.
pub fn run_stereo_demo(
    dir: &Path,
    scene: &crate::testbench::render_scene::Scene,
    rig: &crate::StereoRig,
    images: &[Image8; 2],
    model: crate::RectificationModel,
    backend: Backend,
    overwrite: bool,
) -> Result<(crate::testbench::stereo_eval::Accuracy, f64, Vec<PathBuf>)> {
    let rect = VirtualStereo::for_rig(rig, model, &crate::VirtualOptions::default())?;
    let pair =
        crate::pipeline::rectify_pair(rig, &rect, &images[0], &images[1], backend, crate::gpu::SamplingMode::Lut)?;
    let params = crate::stereo::SgmParams::default();
    let t = std::time::Instant::now();
    let result = crate::matcher::match_pair_on(&rect, &pair.images[0], &pair.images[1], &pair.maps, &params, backend)?;
    let secs = t.elapsed().as_secs_f64();
    let acc = crate::testbench::stereo_eval::evaluate(
        scene,
        rig,
        &rect,
        &pair.maps,
        &result,
        params.max_disparity as f64,
        3000.0,
    );
    let png = dir.join(format!("stereo-{}-disparity.png", model.name()));
    let ply = dir.join(format!("stereo-{}-points.ply", model.name()));
    side_by_side(&pair.images[0], &crate::stereo::false_colour(&result.disparity, params.max_disparity as f32))
        .save_png(&png, overwrite)?;
    crate::io::write_file(&ply, &crate::stereo::encode_ply(&result.points, &result.sigma), overwrite)?;
    let mut files = vec![png, ply];
    for (side, image) in ["left", "right"].into_iter().zip(&pair.images) {
        let path = dir.join(format!("stereo-{}-{side}.png", model.name()));
        let (w, h) = (image.width, image.height);
        Image8 { width: w, height: h, channels: 1, data: crate::stereo::luma(image) }.save_png(&path, overwrite)?;
        files.push(path);
    }
    Ok((acc, secs, files))
}
