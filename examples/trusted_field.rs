//! The trusted field, before and after: a rig whose distortion polynomial folds inside the
//! frame (equidistant, c = 250 px on 1280×960, θ(1 − 0.0216 θ⁴), which stops increasing at
//! 99.9°, 349 px from the centre) looks into the test room; the pair is rectified (epipolar-equidistant) once with
//! the polynomial trusted everywhere and once cut at its fold, with the same virtual camera.
//! Trusting the polynomial beyond the fold puts a mirrored copy of the room's rim into the
//! rectified images; cut, those virtual pixels have no source (black).
//!
//! cargo run --release --example trusted_field -- docs/trusted-field.jpg

use fisheye_stereo::backend::Backend;
use fisheye_stereo::gpu::SamplingMode;
use fisheye_stereo::pipeline::rectify_pair;
use fisheye_stereo::testbench::demo::side_by_side;
use fisheye_stereo::testbench::render_scene::Scene;
use fisheye_stereo::{
    Camera, Distortion, Image8, ProjectionModel, RectificationModel, RelativeOrientation, StereoRig, VirtualOptions,
    VirtualStereo,
};
use glam::{DMat3, DVec3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args().nth(1).unwrap_or_else(|| "trusted-field.png".into());
    let cam = |xh: f64| {
        Camera::new(
            ProjectionModel::Equidistant,
            [1280, 960],
            250.0,
            251.0,
            xh,
            481.0,
            Distortion { k2: -0.0216, ..Distortion::NONE },
        )
    };
    let rotation = DMat3::from_axis_angle(DVec3::new(0.5, -1.0, 0.3).normalize(), 1.5f64.to_radians());
    // StereoRig::new cuts each camera at its fold
    let rig = StereoRig::new(
        cam(641.0),
        cam(636.0),
        RelativeOrientation { rotation, translation: DVec3::new(120.0, 1.0, -1.5) },
    );
    let open = |c: &Camera| Camera { max_angle: c.domain_angle(), ..*c };
    let trusting = StereoRig { left: open(&rig.left), right: open(&rig.right), ..rig.clone() };
    println!(
        "fold of the polynomial: {:.1}° (left), {:.1}° (right)",
        rig.left.max_angle.to_degrees(),
        rig.right.max_angle.to_degrees()
    );
    // the scene as the (unfolded) lens sees it
    let (images, _) = Scene::default().render_pair(&rig);
    let rect = VirtualStereo::for_rig(&trusting, RectificationModel::EpipolarEquidistant, &VirtualOptions::default())?;
    let rect = rect.scaled(0.4);
    let mut rows = Vec::new();
    for (label, r) in [("trusted everywhere", &trusting), ("cut at the fold", &rig)] {
        let pair = rectify_pair(r, &rect, &images[0], &images[1], Backend::Cpu, SamplingMode::Lut)?;
        println!(
            "{label}: {:.1} % / {:.1} % of the virtual pixels have a source",
            100.0 * pair.maps[0].coverage(),
            100.0 * pair.maps[1].coverage()
        );
        rows.push(side_by_side(&pair.images[0], &pair.images[1]));
    }
    // the two pairs one above the other, a white line between
    let (w, h) = (rows[0].width, rows[0].height);
    let ch = rows[0].channels;
    let mut sheet = Image8::new(w, 2 * h + 6, ch);
    sheet.data.fill(255);
    for (k, row) in rows.iter().enumerate() {
        let start = (k as u32 * (h + 6) * w * ch) as usize;
        sheet.data[start..start + row.data.len()].copy_from_slice(&row.data);
    }
    if out.ends_with(".jpg") {
        // small enough for the README
        let file = std::fs::File::create(&out)?;
        let colour = if ch == 1 { image::ExtendedColorType::L8 } else { image::ExtendedColorType::Rgb8 };
        let sheet = sheet.with_channels(if ch == 1 { 1 } else { 3 });
        image::codecs::jpeg::JpegEncoder::new_with_quality(file, 80).encode(
            &sheet.data,
            sheet.width,
            sheet.height,
            colour,
        )?;
    } else {
        sheet.save_png(out.as_ref(), true)?;
    }
    println!("wrote {out}: top trusted everywhere, bottom cut at the fold (left | right)");
    Ok(())
}
