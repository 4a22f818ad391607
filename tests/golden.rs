//! Golden images: small rectified pairs of the procedural room, made on the GPU. A missing
//! golden file fails; goldens are rewritten only with FISHEYE_BLESS=1.
//! Tolerance: every byte within 2 grey levels, and at most 0.5 % of bytes differ at all
//! (the f32 maps of two conformant drivers differ by < 0.01 px).

mod common;

use fisheye_stereo::gpu::{PixelFormat, RectifierOptions, SamplingMode, StereoRectifier};
use fisheye_stereo::testbench::room::Room;
use fisheye_stereo::{
    Camera, Distortion, Image8, ProjectionModel, RectificationModel, RelativeOrientation, StereoRig, VirtualOptions,
    VirtualStereo,
};
use glam::DVec3;
use std::path::PathBuf;

fn small_rig() -> StereoRig {
    let cam = Camera::new(
        ProjectionModel::Equidistant,
        [160, 120],
        48.0,
        48.0,
        79.5,
        59.5,
        Distortion { k1: 0.01, ..Distortion::NONE },
    );
    let rotation = common::rot_deg(1.0, -2.0, 0.5);
    StereoRig::new(cam, cam, RelativeOrientation { rotation, translation: DVec3::new(120.0, 0.0, 0.0) })
}

fn check_golden(name: &str, img: &Image8) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden").join(name);
    if std::env::var("FISHEYE_BLESS").as_deref() == Ok("1") {
        img.save_png(&path, true).unwrap();
        eprintln!("blessed {}", path.display());
        return;
    }
    assert!(
        path.exists(),
        "golden {} is missing: create it with FISHEYE_BLESS=1 cargo test --test golden",
        path.display()
    );
    let golden = Image8::load(&path).unwrap();
    assert_eq!((golden.width, golden.height, golden.channels), (img.width, img.height, img.channels), "{name}: shape");
    let mut differ = 0;
    for (i, (a, b)) in golden.data.iter().zip(&img.data).enumerate() {
        let d = (*a as i32 - *b as i32).abs();
        assert!(d <= 2, "{name}: byte {i} differs by {d} from the golden image");
        differ += (d > 0) as usize;
    }
    assert!(differ * 200 <= img.data.len(), "{name}: {differ} of {} bytes differ", img.data.len());
}

#[test]
fn rectified_pairs_match_golden_images() {
    let ctx = common::gpu();
    let rig = small_rig();
    let [left, right] = Room { half_size: 3000.0, square: 400.0 }.render_pair(&rig);
    for model in [RectificationModel::EpipolarEquidistant, RectificationModel::EpipolarStereographic] {
        let rect = VirtualStereo::for_rig(&rig, model, &VirtualOptions { size: Some([96, 80]), ..Default::default() })
            .unwrap();
        for (format, l, r, tag) in [
            (PixelFormat::Rgba8, left.clone(), right.clone(), "rgb"),
            (PixelFormat::Gray8, left.with_channels(1), right.with_channels(1), "gray"),
        ] {
            let rectifier = StereoRectifier::new(
                &ctx.device,
                &ctx.queue,
                &rig,
                &rect,
                RectifierOptions { mode: SamplingMode::Lut, format },
            )
            .unwrap();
            let [a, b] = rectifier.rectify_images(&l, &r).unwrap();
            let ch = if tag == "rgb" { 3 } else { 1 };
            let pair = fisheye_stereo::testbench::demo::side_by_side(&a.with_channels(ch), &b.with_channels(ch));
            check_golden(&format!("{}-{tag}.png", model.name()), &pair);
        }
    }
}
