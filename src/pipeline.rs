//! The library functions behind the command line: rectify a pair of images on a chosen
//! backend and write the outputs of FORMATS.md.

use crate::error::{Error, Result};
use crate::gpu::{PixelFormat, RectifierOptions, SamplingMode, StereoRectifier};
use crate::io::{image_io::Image8, pfm};
use crate::rectify::{cpu, RectificationMap, VirtualStereo};
use crate::rig::{Side, StereoRig};
use std::path::{Path, PathBuf};

use crate::backend::Backend;

/// A rectified pair, the maps of both cameras and the backend that made the images.
#[derive(Debug, Clone)]
pub struct RectifiedPair {
    pub images: [Image8; 2],
    /// f64 CPU-twin maps (stored as f32): what `--out` writes as PFM.
    pub maps: [RectificationMap; 2],
    pub backend: Backend,
    /// The adapter, for the GPU backend.
    pub adapter: Option<String>,
}

/// Check that an image matches its camera's calibrated size; `label` names the image (its
/// file on the command line), the error names the side (`left`/`right`) too.
pub fn check_image_size(rig: &StereoRig, side: Side, img: &Image8, label: &str) -> Result<()> {
    let cam = rig.camera(side);
    if [img.width, img.height] != cam.image_size {
        return Err(Error::arg(
            side.name(),
            format!(
                "{label} is {}×{}, the calibration's {} camera is {}×{}",
                img.width,
                img.height,
                side.name(),
                cam.image_size[0],
                cam.image_size[1]
            ),
        ));
    }
    Ok(())
}

/// Rectify a pair. With [`Backend::Gpu`] and without a wgpu adapter this fails with
/// [`Error::NoAdapter`]; callers that want a fallback call again with [`Backend::Cpu`].
pub fn rectify_pair(
    rig: &StereoRig,
    rect: &VirtualStereo,
    left: &Image8,
    right: &Image8,
    backend: Backend,
    mode: SamplingMode,
) -> Result<RectifiedPair> {
    check_image_size(rig, Side::Left, left, "the left image")?;
    check_image_size(rig, Side::Right, right, "the right image")?;
    let channels = if left.channels == 1 && right.channels == 1 { 1 } else { 3 };
    let (left, right) = (left.with_channels(channels), right.with_channels(channels));
    let maps = Side::BOTH.map(|s| cpu::rectify_map(rig.camera(s), rect, s));
    let (images, adapter) = match backend {
        Backend::Gpu => {
            let format = if channels == 1 { PixelFormat::Gray8 } else { PixelFormat::Rgba8 };
            let (r, ctx) = StereoRectifier::headless(rig, rect, RectifierOptions { mode, format })?;
            let [l, rr] = r.rectify_images(&left, &right)?;
            ([l.with_channels(channels), rr.with_channels(channels)], Some(ctx.describe()))
        }
        Backend::Cpu => {
            let images = match mode {
                SamplingMode::Lut => [(&left, Side::Left), (&right, Side::Right)]
                    .map(|(img, s)| cpu::CpuLut::new(&maps[s as usize], rig.camera(s).image_size).remap(img)),
                SamplingMode::OnTheFly => Side::BOTH.map(|s| {
                    let src = if s == Side::Left { &left } else { &right };
                    cpu::remap_on_the_fly(src, rig.camera(s), rect, s)
                }),
            };
            (images, None)
        }
    };
    Ok(RectifiedPair { images, maps, backend, adapter })
}

/// The files [`write_rectification`] writes, in its order.
pub const RECTIFICATION_FILES: [&str; 7] = [
    "left.png",
    "right.png",
    "rectification.json",
    "left_map_x.pfm",
    "left_map_y.pfm",
    "right_map_x.pfm",
    "right_map_y.pfm",
];

/// Write `left.png`, `right.png`, `rectification.json` and `{left,right}_map_{x,y}.pfm`
/// into `dir` (created if needed). Existing files are only replaced with `overwrite`;
/// nothing is written if any of them would be replaced without it.
pub fn write_rectification(
    dir: &Path,
    rect: &VirtualStereo,
    pair: &RectifiedPair,
    overwrite: bool,
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Io { path: dir.to_path_buf(), source })?;
    let paths: Vec<PathBuf> = RECTIFICATION_FILES.iter().map(|n| dir.join(n)).collect();
    if !overwrite {
        if let Some(p) = paths.iter().find(|p| p.exists()) {
            return Err(Error::WouldOverwrite { path: p.clone() });
        }
    }
    pair.images[0].save_png(&paths[0], true)?;
    pair.images[1].save_png(&paths[1], true)?;
    rect.save(&paths[2], true)?;
    for (i, m) in pair.maps.iter().enumerate() {
        for (j, img) in [m.map_x(), m.map_y()].iter().enumerate() {
            let path = &paths[3 + 2 * i + j];
            pfm::save(img, path, true)?;
        }
    }
    Ok(paths)
}

/// How [`load_calibration`] reads a calibration file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoadOptions {
    /// Length units of an OpenCV file, which carries none (mm when not given).
    pub units: Option<crate::interop::Units>,
    /// The image size where the file gives none (OpenCV stereo files often do not).
    pub image_size: Option<[u32; 2]>,
    /// Image no ray beyond the angle at which the calibration saw target points
    /// (`quality.max_observed_angle_deg`): the lens model is not extrapolated.
    pub limit_to_observed: bool,
}

/// A calibration in any format `--calibration` and `convert` read: calibration@1, OpenCV,
/// Kalibr or basalt (one file, the format from its content) or an mrcal pair (two
/// `.cameramodel` files, left first). Returns the rig and the notes for the user (values
/// converted, a lens polynomial that folds inside the image).
pub fn load_calibration(paths: &[PathBuf], options: &LoadOptions) -> Result<(StereoRig, Vec<String>)> {
    let read =
        crate::interop::ReadOptions { units: options.units, image_size: options.image_size, ..Default::default() };
    let imported = crate::interop::read(paths, &read)?;
    let mut notes = imported.notes;
    let label = paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(" + ");
    notes.extend(imported.rig.fold_notes(&label));
    let rig = if options.limit_to_observed { imported.rig.limited_to_observed()? } else { imported.rig };
    Ok((rig, notes))
}

/// Calibrate from observations as the `calibrate` command does: checks the options, names
/// `source` (the observations file, or the image folders) in a calibration error, and lists
/// `skipped_before` (views the detection gave up on) ahead of the calibration's own
/// `views_skipped`.
pub fn calibrate_observations(
    obs: &crate::calib::Observations,
    options: &crate::calib::calibrate::CalibrationOptions,
    source: &str,
    skipped_before: &[(String, String)],
) -> Result<crate::calib::calibrate::Calibration> {
    let alpha = options.significance;
    if !(alpha > 0.0 && alpha < 1.0) {
        return Err(Error::arg("significance", format!("must lie strictly between 0 and 1, got {alpha}")));
    }
    let mut cal = crate::calib::calibrate::calibrate(obs, options).map_err(|e| match e {
        Error::Calibration(m) if !source.is_empty() => Error::Calibration(format!("{source}: {m}")),
        e => e,
    })?;
    cal.add_skipped_views(skipped_before);
    Ok(cal)
}
