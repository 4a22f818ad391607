//! Shared test helpers: sample rigs and the GPU context (which fails loudly without an adapter).
#![allow(dead_code)]

use fisheye_stereo::gpu::GpuContext;
use fisheye_stereo::{Camera, ProjectionModel, RelativeOrientation, StereoRig};
use glam::{DMat3, DVec3};

/// Rotation from a rotation vector in degrees.
pub fn rot_deg(rx: f64, ry: f64, rz: f64) -> DMat3 {
    let v = DVec3::new(rx, ry, rz) * std::f64::consts::PI / 180.0;
    if v.length() == 0.0 {
        return DMat3::IDENTITY;
    }
    DMat3::from_axis_angle(v.normalize(), v.length())
}

/// A rig of two cameras of `model` (its second sample parameter set for the left, the
/// first for the right), 120 mm baseline, rotated by a few degrees.
pub fn sample_rig(model: ProjectionModel) -> StereoRig {
    let samples = model.sample_cameras();
    let left = samples[samples.len() - 1];
    let mut right: Camera = samples[0];
    if right.image_size != left.image_size {
        right = left;
        right.cx *= 1.01;
        right.xh += 3.0;
    }
    StereoRig::new(
        left,
        right,
        RelativeOrientation { rotation: rot_deg(1.5, -2.0, 0.8), translation: DVec3::new(120.0, 1.5, -2.0) },
    )
}

/// The GPU context; panics (fails the test) when wgpu finds no GPU or lavapipe.
pub fn gpu() -> GpuContext {
    match GpuContext::headless() {
        Ok(ctx) => {
            eprintln!("GPU adapter: {}", ctx.describe());
            ctx
        }
        Err(e) => panic!("GPU tests need an adapter (lavapipe: apt-get install mesa-vulkan-drivers): {e}"),
    }
}

/// How far `est` is from `truth`: the relative rotation's angle (degrees), the translation's
/// distance (mm) and the largest principal-distance error (cx, cy of both cameras, px).
pub fn rig_errors(est: &StereoRig, truth: &StereoRig) -> (f64, f64, f64) {
    let t = (est.relative.translation - truth.relative.translation).length();
    let d = est.relative.rotation.transpose() * truth.relative.rotation;
    let r = ((d.x_axis.x + d.y_axis.y + d.z_axis.z - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees();
    let c = [
        est.left.cx - truth.left.cx,
        est.left.cy - truth.left.cy,
        est.right.cx - truth.right.cx,
        est.right.cy - truth.right.cy,
    ]
    .map(f64::abs)
    .into_iter()
    .fold(0.0, f64::max);
    (r, t, c)
}

/// Every view of `scene` as dir/left/left_K.png and dir/right/right_K.png.
pub fn render_folders(
    dir: &std::path::Path,
    scene: &fisheye_stereo::testbench::board_views::RimScene,
    board: &fisheye_stereo::detect::Board,
) {
    for side in ["left", "right"] {
        std::fs::create_dir_all(dir.join(side)).unwrap();
    }
    for k in 0..scene.poses.len() {
        let [l, r] = scene.render(k, board);
        l.save(dir.join("left").join(format!("left_{k}.png"))).unwrap();
        r.save(dir.join("right").join(format!("right_{k}.png"))).unwrap();
    }
}
