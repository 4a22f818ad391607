//! The trusted field (issue: a lens model is trusted only where it is monotonic): every
//! camera × distortion sample set has its fold found against an independent dense scan,
//! rays beyond the fold have no image in the f64 models, the CPU maps and the WGSL kernels
//! (LUT and on the fly), the default virtual camera bounds itself by it, and calibration@1
//! records it.

mod common;

use common::{gpu, rot_deg};
use fisheye_stereo::camera::trusted::fold_angle;
use fisheye_stereo::gpu::{PixelFormat, RectifierOptions, SamplingMode, StereoRectifier};
use fisheye_stereo::rectify::cpu;
use fisheye_stereo::{
    Camera, Distortion, ProjectionModel, RectificationModel, RelativeOrientation, Side, StereoRig, VirtualOptions,
    VirtualStereo,
};
use glam::{DVec2, DVec3};

/// The fold by brute force, independent of the library's derivatives: the distorted radius
/// along each azimuth (signed: x_d · u) sampled every 0.002°, the first sample where it stops
/// growing.
fn dense_scan_fold(model: ProjectionModel, shape: fisheye_stereo::camera::Shape, d: &Distortion) -> f64 {
    let domain = model.max_angle(shape);
    let n = (domain.to_degrees() / 0.002) as usize;
    let azimuths = if d.p1 == 0.0 && d.p2 == 0.0 { 1 } else { 72 };
    let mut fold = domain;
    for k in 0..azimuths {
        let a = k as f64 * std::f64::consts::TAU / azimuths as f64;
        let u = DVec2::new(a.cos(), a.sin());
        let mut last = 0.0;
        for i in 1..n {
            let phi = domain * i as f64 / n as f64;
            // the signed distorted radius along the azimuth (negative: flipped through the centre)
            let r = d.apply(u * model.radius(phi, shape)).dot(u);
            if r.is_nan() || r <= last {
                fold = fold.min(domain * (i - 1) as f64 / n as f64);
                break;
            }
            last = r;
        }
    }
    fold
}

/// Distortion sets that fold inside the domain, with the fold in closed form where there is one.
fn folding_sets() -> Vec<(ProjectionModel, Distortion, Option<f64>)> {
    let none = Distortion::NONE;
    vec![
        // θ(1 − 0.004 θ⁴): d/dθ = 1 − 0.02 θ⁴ = 0 at θ = 50^¼
        (ProjectionModel::Equidistant, Distortion { k2: -0.004, ..none }, Some(50f64.powf(0.25))),
        // r(1 − 0.05 r²), r = tan(φ/2): 1 − 0.15 r² = 0 at r = √(1/0.15)
        (ProjectionModel::Stereographic, Distortion { k1: -0.05, ..none }, Some(2.0 * (1.0 / 0.15f64).sqrt().atan())),
        // r(1 − 0.6 r²), r = sin(φ/2): 1 − 1.8 r² = 0 at r = √(1/1.8)
        (ProjectionModel::Equisolid, Distortion { k1: -0.6, ..none }, Some(2.0 * (1.0 / 1.8f64).sqrt().asin())),
        // OpenCV-like Kannala–Brandt with a negative k4 (folds near 87°, as the real set's right lens)
        (ProjectionModel::Equidistant, Distortion { k1: 0.0201, k2: -0.0155, k3: 0.0201, k4: -0.0098, ..none }, None),
        // a radial factor that turns negative almost at once (1 + k1 r² < 0 beyond 0.0006°)
        (ProjectionModel::Equidistant, Distortion { k1: -1e10, ..none }, Some((1.0f64 / 3e10).sqrt())),
        // a folding radial polynomial with tangential terms: the fold depends on the azimuth
        (ProjectionModel::Equidistant, Distortion { k2: -0.004, p1: 2e-3, p2: -1e-3, ..none }, None),
    ]
}

/// A rig whose polynomial folds inside the frame: equidistant, c = 250 px on 1280×960,
/// θ(1 − 0.004 θ⁴) folds at 152.4°, 532 px from the centre, and the rays beyond it fall back
/// to 480–532 px: inside the frame's width.
pub fn folding_rig() -> StereoRig {
    folding_rig_with(-0.004)
}

/// [`folding_rig`] with θ(1 + k2 θ⁴), folding at (−1/(5 k2))^¼.
fn folding_rig_with(k2: f64) -> StereoRig {
    let cam = |xh: f64| {
        Camera::new(
            ProjectionModel::Equidistant,
            [1280, 960],
            250.0,
            251.0,
            xh,
            481.0,
            Distortion { k2, ..Distortion::NONE },
        )
    };
    StereoRig::new(
        cam(641.0),
        cam(636.0),
        RelativeOrientation { rotation: rot_deg(0.8, -1.2, 0.5), translation: DVec3::new(120.0, 1.0, -1.5) },
    )
}

/// The same rig with the fold ignored (the cameras image their whole model domain): what a
/// rectification that trusts the polynomial everywhere does.
fn untrusted(rig: &StereoRig) -> StereoRig {
    let open = |c: &Camera| Camera { max_angle: c.domain_angle(), ..*c };
    StereoRig { left: open(&rig.left), right: open(&rig.right), ..rig.clone() }
}

fn ray_angle(ray: DVec3) -> f64 {
    (ray.x * ray.x + ray.y * ray.y).sqrt().atan2(ray.z)
}

#[test]
fn folds_are_found_for_every_sample_and_folding_set() {
    let mut sets: Vec<(ProjectionModel, fisheye_stereo::camera::Shape, Distortion, Option<f64>)> =
        ProjectionModel::EVERY
            .iter()
            .flat_map(|m| m.sample_cameras().into_iter().map(|c| (c.model, c.shape, c.distortion, None)))
            .collect();
    sets.extend(folding_sets().into_iter().map(|(m, d, e)| (m, m.default_shape(), d, e)));
    let mut folding = 0;
    for (model, shape, d, exact) in sets {
        let found = fold_angle(model, shape, &d);
        let scan = dense_scan_fold(model, shape, &d);
        eprintln!("{model:>13} {d:?}: fold {:.4}° (dense scan {:.4}°)", found.to_degrees(), scan.to_degrees());
        assert!((found - scan).abs() < 0.005f64.to_radians(), "{model} {d:?}: {found} vs scan {scan}");
        if let Some(e) = exact {
            assert!((found - e).abs() < 1e-9, "{model}: {found} vs closed form {e}");
        }
        folding += (found < model.max_angle(shape)) as usize;
    }
    assert_eq!(folding, 6, "the six folding sets fold; the samples do not");
}

#[test]
fn no_image_beyond_the_fold_and_calibration_files_record_it() {
    let rig = folding_rig();
    let cam = rig.left;
    let fold = 50f64.powf(0.25);
    assert!((cam.max_angle - fold).abs() < 1e-9, "StereoRig::new trims to the fold: {}", cam.max_angle);
    let ray = |phi: f64, a: f64| DVec3::new(phi.sin() * a.cos(), phi.sin() * a.sin(), phi.cos());
    for a in [0.0, 1.0, 2.5, 4.0] {
        assert!(cam.project(ray(fold - 1e-6, a)).is_some());
        assert!(cam.project(ray(fold + 1e-6, a)).is_none(), "beyond the fold");
        assert!(cam.project_with_jacobians(ray(fold + 1e-6, a)).is_none());
        // the untrimmed camera images that ray inside the frame: the folded ring
        let open = Camera { max_angle: cam.domain_angle(), ..cam };
        let p = open.project(ray(fold + 0.2, a)).unwrap();
        assert!(open.contains(p), "beyond-fold ray lands in the frame at {p}");
        // that pixel unprojects to a ray inside the trusted field (the unfolded branch)
        let back = cam.unproject(p).unwrap();
        assert!(ray_angle(back) <= fold + 1e-12);
    }
    // calibration@1 records max_angle_deg; a larger given value is cut at the fold, a smaller kept
    let json = rig.to_json();
    assert!((json["left"]["max_angle_deg"].as_f64().unwrap() - fold.to_degrees()).abs() < 1e-9);
    for (given, expected) in [(170.0, fold.to_degrees()), (120.0, 120.0)] {
        let mut j = json.clone();
        j["left"]["max_angle_deg"] = serde_json::json!(given);
        let back = StereoRig::from_json_str(&j.to_string(), "hand-made.json").unwrap();
        assert!((back.left.max_angle.to_degrees() - expected).abs() < 1e-9, "given {given}");
    }
    let mut j = json.clone();
    j["left"]["max_angle_deg"] = serde_json::json!(-3.0);
    let e = StereoRig::from_json_str(&j.to_string(), "hand-made.json").unwrap_err().to_string();
    assert!(e.contains("hand-made.json") && e.contains("left.max_angle_deg"), "{e}");
    // absent: computed
    let mut j = json.clone();
    j["left"].as_object_mut().unwrap().remove("max_angle_deg");
    let back = StereoRig::from_json_str(&j.to_string(), "old.json").unwrap();
    assert!((back.left.max_angle - fold).abs() < 1e-9);
}

/// Virtual pixels whose camera ray lies beyond `limit` and still have a source in `map`.
fn sources_beyond(map: &fisheye_stereo::RectificationMap, rect: &VirtualStereo, side: Side, limit: f64) -> usize {
    let mut n = 0;
    for y in 0..rect.size[1] {
        for x in 0..rect.size[0] {
            if map.get(x, y).is_some() {
                let ray = rect.camera_ray(side, DVec2::new(x as f64, y as f64)).unwrap();
                n += (ray_angle(ray) > limit) as usize;
            }
        }
    }
    n
}

#[test]
fn maps_and_kernels_sample_nothing_beyond_the_fold() {
    let ctx = gpu();
    let rig = folding_rig();
    let before = untrusted(&rig);
    let fold = rig.left.max_angle;
    for model in [RectificationModel::EpipolarEquidistant, RectificationModel::EpipolarStereographic] {
        // a virtual camera wider than the untrusted rig's default (whose stretch bound stops
        // short of the fold, where the polynomial's slope goes to 0) includes the folded ring
        let default = VirtualStereo::for_rig(&before, model, &VirtualOptions::default()).unwrap();
        let wider = VirtualOptions {
            // (epipolar-stereographic rows reach the fold's ring later: tan(β/2))
            size: Some(default.size.map(|n| {
                if model == RectificationModel::EpipolarStereographic {
                    n * 3
                } else {
                    n * 3 / 2
                }
            })),
            cx: Some(default.cx),
            cy: Some(default.cy),
            ..Default::default()
        };
        let rect_before = VirtualStereo::for_rig(&before, model, &wider).unwrap();
        let rect = VirtualStereo::for_rig(&rig, model, &VirtualOptions::default()).unwrap();
        // with the same virtual camera (a --virtual file), the trusted rig samples nothing beyond
        for side in Side::BOTH {
            let limit = rig.camera(side).max_angle;
            let folded =
                sources_beyond(&cpu::rectify_map(before.camera(side), &rect_before, side), &rect_before, side, limit);
            let now =
                sources_beyond(&cpu::rectify_map(rig.camera(side), &rect_before, side), &rect_before, side, limit);
            eprintln!(
                "{model} {}: {folded} virtual pixels sample beyond the fold ({:.1}°) when the polynomial is trusted everywhere, {now} when cut",
                side.name(),
                limit.to_degrees()
            );
            assert!(folded > 1000, "the test rig must fold inside the frame");
            assert_eq!(now, 0);
        }
        // the default virtual camera bounds itself by the trusted field: with a fold at 100°
        // (θ(1 − 0.0216 θ⁴), 349 px from the centre) the rows shrink to what is really seen
        let near = folding_rig_with(-0.0216);
        let area = |r: &VirtualStereo| r.size[0] as f64 * r.size[1] as f64;
        let cut = VirtualStereo::for_rig(&near, model, &VirtualOptions::default()).unwrap();
        let open = VirtualStereo::for_rig(&untrusted(&near), model, &VirtualOptions::default()).unwrap();
        eprintln!(
            "{model}, fold at {:.1}°: default virtual camera {}×{} (trusting the polynomial everywhere: {}×{}); fold at 152.4°: {}×{} either way",
            near.left.max_angle.to_degrees(),
            cut.size[0],
            cut.size[1],
            open.size[0],
            open.size[1],
            rect.size[0],
            rect.size[1]
        );
        assert!(area(&cut) < 0.8 * area(&open));
        // GPU kernels, LUT and on the fly, against the CPU twin and the fold
        let small = rect_before.scaled(320.0 / rect_before.size[0].max(rect_before.size[1]) as f64);
        for mode in [SamplingMode::Lut, SamplingMode::OnTheFly] {
            let options = RectifierOptions { mode, format: PixelFormat::Gray8 };
            let r = StereoRectifier::new(&ctx.device, &ctx.queue, &rig, &small, options).unwrap();
            let maps = r.maps().unwrap();
            for side in Side::BOTH {
                let cam = rig.camera(side);
                let cpu_map = cpu::rectify_map(cam, &small, side);
                let g = &maps[side as usize];
                let (mut differ, mut worst) = (0, 0f64);
                for y in 0..small.size[1] {
                    for x in 0..small.size[0] {
                        let Some(ray) = small.camera_ray(side, DVec2::new(x as f64, y as f64)) else {
                            assert!(cpu_map.get(x, y).is_none() && g.get(x, y).is_none());
                            continue;
                        };
                        match (cpu_map.get(x, y), g.get(x, y)) {
                            (Some(c), Some(q)) => {
                                worst = worst.max(DVec2::new((c[0] - q[0]) as f64, (c[1] - q[1]) as f64).length())
                            }
                            (None, None) => {}
                            _ => {
                                differ += 1;
                                // only at the image border or at the cut (f32 cos comparison)
                                let at_cut = (ray_angle(ray) - fold).abs() < 1e-4;
                                let p = cam.project(ray).or_else(|| untrusted(&rig).camera(side).project(ray));
                                let at_border = p.is_some_and(|p| {
                                    let (w, h) = (cam.image_size[0] as f64 - 1.0, cam.image_size[1] as f64 - 1.0);
                                    p.x.abs().min(p.y.abs()).min((p.x - w).abs()).min((p.y - h).abs()) < 0.01
                                });
                                assert!(
                                    at_cut || at_border,
                                    "{model} {mode:?} {}: validity differs at ({x}, {y})",
                                    side.name()
                                );
                            }
                        }
                    }
                }
                let beyond = sources_beyond(g, &small, side, fold + 1e-4);
                eprintln!("{model} {mode:?} {}: GPU vs CPU max {worst:.2e} px, {differ} validity differences at the cut/border, {beyond} GPU sources beyond the fold", side.name());
                assert_eq!(beyond, 0);
                assert!(worst <= 0.01, "{worst} px");
            }
        }
    }
}

#[test]
fn no_disparity_or_point_from_beyond_the_fold() {
    // the folding rig at a quarter of its resolution (quick to render), fold at 99.9°: a large
    // part of the untrusted virtual field lies beyond it
    let full = folding_rig_with(-0.0216);
    let rig = StereoRig::new(full.left.binned(4), full.right.binned(4), full.relative);
    let open = untrusted(&rig);
    let rect = VirtualStereo::for_rig(&open, RectificationModel::EpipolarEquidistant, &VirtualOptions::default())
        .unwrap()
        .scaled(0.5);
    let (images, _) = fisheye_stereo::testbench::render_scene::Scene::default().render_pair(&rig);
    let pair = fisheye_stereo::pipeline::rectify_pair(
        &rig,
        &rect,
        &images[0],
        &images[1],
        fisheye_stereo::backend::Backend::Cpu,
        SamplingMode::Lut,
    )
    .unwrap();
    // every disparity, however uncertain its depth: this test is about the fold
    let params =
        fisheye_stereo::stereo::SgmParams { max_disparity: 16, max_depth_error: f64::INFINITY, ..Default::default() };
    let result =
        fisheye_stereo::matcher::match_pair(&rect, &pair.images[0], &pair.images[1], &pair.maps, &params).unwrap();
    let (mut matched, mut beyond) = (0, 0);
    for y in 0..rect.size[1] {
        for x in 0..rect.size[0] {
            let d = result.disparity.get(x, y);
            if !d.is_finite() {
                continue;
            }
            matched += 1;
            let left_ray = rect.camera_ray(Side::Left, DVec2::new(x as f64, y as f64)).unwrap();
            let right_ray = rect.camera_ray(Side::Right, DVec2::new(x as f64 - d as f64, y as f64)).unwrap();
            beyond += (ray_angle(left_ray) > rig.left.max_angle || ray_angle(right_ray) > rig.right.max_angle + 1e-3)
                as usize;
        }
    }
    // every point comes from a finite disparity; none of them from beyond the fold
    let fold_side: usize = (0..rect.size[1])
        .flat_map(|y| (0..rect.size[0]).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            rect.camera_ray(Side::Left, DVec2::new(x as f64, y as f64))
                .is_some_and(|r| ray_angle(r) > rig.left.max_angle)
        })
        .count();
    eprintln!(
        "{}×{} virtual: {matched} disparities, {} points, {beyond} from beyond the fold ({fold_side} virtual pixels look beyond it)",
        rect.size[0],
        rect.size[1],
        result.points.len()
    );
    assert!(matched > 1000 && fold_side > 1000);
    assert_eq!(beyond, 0);
    assert!(result.points.len() <= matched);
}
