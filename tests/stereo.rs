//! Dense stereo (issue 5): exact triangulation against closed forms (rays beyond 90°
//! included), and census + SGM + left-right check on a rendered > 180° scene with known
//! depth: coverage, relative depth error, occlusions removed.

use fisheye_stereo::gpu::SamplingMode;
mod common;

use fisheye_stereo::backend::Backend;
use fisheye_stereo::matcher::{match_pair, match_pair_on};
use fisheye_stereo::pipeline::rectify_pair;
use fisheye_stereo::stereo::triangulate::{lambda, psi_beta, triangulate};
use fisheye_stereo::stereo::{SgmParams, SgmPaths};
use fisheye_stereo::testbench::render_scene::Scene;
use fisheye_stereo::testbench::stereo_eval::evaluate;
use fisheye_stereo::{RectificationModel, VirtualOptions, VirtualStereo};
use glam::{DMat3, DVec3};

#[test]
fn triangulation_matches_the_closed_form_also_behind_the_image_plane() {
    let b = 120.0;
    // points in virtual coordinates, some with Z < 0 (more than 90° off the axis)
    for p in [
        DVec3::new(300.0, -200.0, 2000.0),
        DVec3::new(-1500.0, 400.0, -800.0),
        DVec3::new(2500.0, -100.0, -1500.0),
        DVec3::new(50.0, 1800.0, -300.0),
        DVec3::new(-400.0, -900.0, 10.0),
    ] {
        let (psi_l, beta_l) = psi_beta(p);
        let (psi_r, beta_r) = psi_beta(p - DVec3::new(b, 0.0, 0.0));
        assert!((beta_l - beta_r).abs() < 1e-12, "the epipolar plane is a plane of constant β");
        let l = lambda(b, psi_l, psi_r).unwrap();
        assert!((l - p.length()).abs() < 1e-9 * p.length(), "{p}: λ {l} vs |P| {}", p.length());
        let dir = DVec3::new(psi_l.sin(), psi_l.cos() * beta_l.sin(), psi_l.cos() * beta_l.cos());
        assert!((dir * l - p).length() < 1e-8 * p.length());
    }
    // rays that do not meet in front of the cameras
    assert!(lambda(b, 0.1, 0.1).is_none() && lambda(b, 0.1, 0.2).is_none());
    // through a virtual camera with a rotated left frame: pixel + disparity → the point
    let rot = DMat3::from_axis_angle(DVec3::new(0.2, 1.0, -0.3).normalize(), 0.4);
    let rect = VirtualStereo {
        model: RectificationModel::EpipolarEquidistant,
        size: [1200, 1000],
        cx: 400.0,
        cy: 410.0,
        xh: 600.0,
        yh: 500.0,
        left_rotation: rot,
        right_rotation: rot,
        baseline: b,
    };
    let p_v = DVec3::new(-900.0, 300.0, -600.0); // behind the image plane
    let xl = rect.project(p_v).unwrap();
    let xr = rect.project(p_v - DVec3::new(b, 0.0, 0.0)).unwrap();
    assert!((xl.y - xr.y).abs() < 1e-9);
    let q = triangulate(&rect, xl.x, xl.y, xl.x - xr.x).unwrap();
    assert!((q - rot * p_v).length() < 1e-6, "{q} vs {}", rot * p_v);
}

#[test]
fn sgm_on_a_rendered_scene_recovers_depth() {
    let rig = fisheye_stereo::testbench::demo::demo_rig();
    let scene = Scene::default();
    // the test bed rendered on the GPU (its twin test is below)
    let ctx = common::gpu();
    let ([l, r], _) = fisheye_stereo::testbench::scene_renderer::render_scene_pair(&ctx, &scene, &rig).unwrap();
    let rect =
        VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default()).unwrap();
    let pair = rectify_pair(&rig, &rect, &l, &r, Backend::Cpu, SamplingMode::Lut).unwrap();
    let params = SgmParams::default();
    let t0 = std::time::Instant::now();
    // on the GPU (lavapipe here; fails without an adapter), whose twin test is below
    let result = match_pair_on(&rect, &pair.images[0], &pair.images[1], &pair.maps, &params, Backend::Gpu).unwrap();
    let secs = t0.elapsed().as_secs_f64();
    // the control: no left-right check
    let unchecked = SgmParams { lr_tolerance: f32::INFINITY, ..params };
    let without_check = match_pair(&rect, &pair.images[0], &pair.images[1], &pair.maps, &unchecked).unwrap();
    let acc = evaluate(&scene, &rig, &rect, &pair.maps, &result, params.max_disparity as f64, 3000.0);
    let control = evaluate(&scene, &rig, &rect, &pair.maps, &without_check, params.max_disparity as f64, 3000.0);
    let [w, h] = rect.size;
    let (coverage, median, p90, occ, occluded) =
        (acc.coverage, acc.median_rel_error, acc.p90_rel_error, acc.occluded_kept, acc.occluded);
    let (occ_unchecked, visible) = (control.occluded_kept, acc.visible);
    eprintln!(
        "SGM on the GPU {w}×{h}, {} disparities: {secs:.1} s; within 3 m: {visible} pixels seen by both, {:.1} % matched, median |Δλ|/λ {:.3} %, p90 {:.3} %; {occluded} occluded pixels, {:.1} % of them kept ({:.1} % without the left-right check)",
        params.max_disparity,
        100.0 * coverage,
        100.0 * median,
        100.0 * p90,
        100.0 * occ,
        100.0 * occ_unchecked
    );
    assert!(coverage >= 0.9, "coverage {coverage:.3}");
    assert!(median < 0.01, "median relative depth error {median:.4}");
    assert!(occluded > 1000, "the scene must have occlusions to test the check ({occluded})");
    // with the defaults' stronger smoothness and no uniqueness test, the unchecked map keeps
    // nearly every occluded pixel (0.99; 0.47 with the earlier defaults) and the check removes
    // two thirds of them (half before): 0.31 kept (0.23 before)
    assert!(
        occ < 0.35 && occ < 0.4 * occ_unchecked,
        "the left-right check keeps {occ:.2} of the occluded pixels ({occ_unchecked:.2} without it)"
    );
}

#[test]
fn gpu_matcher_equals_its_cpu_twin() {
    use fisheye_stereo::stereo::cpu::{census::census, sgm};
    let ctx = common::gpu();
    // the demo rig at a quarter of the resolution: a 297×301 virtual pair
    let mut rig = fisheye_stereo::testbench::demo::demo_rig();
    (rig.left, rig.right) = (rig.left.binned(4), rig.right.binned(4));
    let ([l, r], _) = Scene::default().render_pair(&rig);
    let rect =
        VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default()).unwrap();
    let pair = rectify_pair(&rig, &rect, &l, &r, Backend::Cpu, SamplingMode::Lut).unwrap();
    let [w, h] = rect.size;
    let (w, h) = (w as usize, h as usize);
    for (nd, paths) in [
        (24usize, SgmPaths::Downward),
        (33, SgmPaths::Downward),
        (64, SgmPaths::Downward),
        (33, SgmPaths::Cross),
        (64, SgmPaths::Cross),
    ] {
        let params = SgmParams { max_disparity: nd, paths, ..SgmParams::default() };
        let valid: Vec<Vec<bool>> = pair.maps.iter().map(|m| m.source_mask()).collect();
        let gray: Vec<Vec<u8>> = pair.images.iter().map(fisheye_stereo::stereo::luma).collect();
        let cl = census(&gray[0], &valid[0], w, h);
        let cr = census(&gray[1], &valid[1], w, h);
        let s = sgm::aggregate(&cl, &cr, &gray[0], w, h, &params);
        let (cpu, cpu_right) = sgm::disparities(&s, &cl, (&gray[0], &gray[1]), w, h, &params);
        let matcher =
            fisheye_stereo::gpu::StereoMatcher::new(&ctx.device, &ctx.queue, w as u32, h as u32, &params).unwrap();
        let gpu = matcher.match_gray((&gray[0], &valid[0]), (&gray[1], &valid[1])).unwrap();
        // integer stages exactly equal: the aggregated volume and the right disparities
        let gpu_s = matcher.cost_volume().unwrap();
        let differing = s.iter().zip(&gpu_s).filter(|(a, b)| a != b).count();
        assert_eq!(differing, 0, "{paths:?}, {nd} disparities: {differing} cells of S differ");
        assert_eq!(matcher.right_disparity().unwrap(), cpu_right, "right disparities differ");
        let (mut finite, mut worst) = (0, 0.0f32);
        for (a, b) in cpu.iter().zip(&gpu) {
            assert_eq!(a.is_finite(), b.is_finite(), "GPU and CPU disagree on which pixels match");
            if a.is_finite() {
                finite += 1;
                worst = worst.max((a - b).abs());
            }
        }
        eprintln!(
            "{paths:?} paths, {w}×{h}, {nd} disparities: {finite} matched pixels, largest GPU − CPU difference {worst:.2e} px"
        );
        assert!(finite > w * h / 3 && worst < 1e-4, "{finite} matched, worst {worst}");
    }
}

#[test]
fn gpu_scene_renderer_equals_its_cpu_twin() {
    let ctx = common::gpu();
    // every other camera sees the room with plain (textureless) surfaces
    let scenes = [Scene::default(), Scene::with_plain_surfaces()];
    // every camera model, the demo's > 180° equisolid rig among them (half size)
    let half = |cam: fisheye_stereo::Camera| cam.binned(2);
    let rig = fisheye_stereo::testbench::demo::demo_rig();
    let mut cameras = vec![
        (half(rig.left), DMat3::IDENTITY, DVec3::ZERO),
        (half(rig.right), rig.relative.rotation.transpose(), rig.relative.translation),
    ];
    for model in fisheye_stereo::ProjectionModel::EVERY {
        let cam = half(model.sample_cameras().last().copied().unwrap());
        cameras.push((cam, DMat3::from_rotation_y(0.3), DVec3::new(100.0, -50.0, 200.0)));
    }
    for (i, (cam, axes, centre)) in cameras.into_iter().enumerate() {
        let scene = &scenes[i % 2];
        let (cpu_img, cpu_depth) = scene.render(&cam, axes, centre);
        let (gpu_img, gpu_depth) =
            fisheye_stereo::testbench::scene_renderer::render_scene(&ctx, scene, &cam, axes, centre).unwrap();
        let n = cpu_depth.len();
        let (mut colour_ok, mut mask_same, mut depth_ok, mut depth_n) = (0usize, 0usize, 0usize, 0usize);
        for i in 0..n {
            let (a, b) = (&cpu_img.data[3 * i..3 * i + 3], &gpu_img.data[3 * i..3 * i + 3]);
            colour_ok += a.iter().zip(b).all(|(x, y)| (*x as i32 - *y as i32).abs() <= 2) as usize;
            mask_same += (cpu_depth[i].is_finite() == gpu_depth[i].is_finite()) as usize;
            if cpu_depth[i].is_finite() && gpu_depth[i].is_finite() {
                depth_n += 1;
                depth_ok += (((cpu_depth[i] - gpu_depth[i]) / cpu_depth[i]).abs() < 1e-4) as usize;
            }
        }
        let (c, m, d) =
            (colour_ok as f64 / n as f64, mask_same as f64 / n as f64, depth_ok as f64 / depth_n.max(1) as f64);
        eprintln!(
            "{} {}×{}: colour within 2 grey levels {:.3} %, same ray/no-ray {:.3} %, depth within 1e-4 {:.3} %",
            cam.model,
            cam.image_size[0],
            cam.image_size[1],
            100.0 * c,
            100.0 * m,
            100.0 * d
        );
        assert!(depth_n > n / 4, "{}: too few pixels with a depth", cam.model);
        // the README: ≥ 99.999 % of pixels within 2 grey levels (measured 99.999–100 % per
        // camera), the same pixels with and without a ray (100 %), depths within 1e-4
        // (99.999–100 %); asserted with a margin of 5e-5 (15 pixels of 640×480)
        assert!(c >= 0.99995 && m >= 0.99995 && d >= 0.99995, "{}: GPU render differs from the CPU twin", cam.model);
    }
}

/// Rectify → match on the device (`StereoRectifier::encode_into_matcher` + `StereoMatcher::encode`)
/// against the same frame downloaded and matched with `match_gray`: the matcher's input words
/// are the downloaded gray values with the no-source flag of the rectifier's own maps, and
/// the disparities are identical.
#[test]
fn rectify_into_matcher_on_the_device_equals_download_then_match() {
    use fisheye_stereo::gpu::{PixelFormat, RectifierOptions, StereoMatcher, StereoRectifier};
    let ctx = common::gpu();
    let mut rig = fisheye_stereo::testbench::demo::demo_rig();
    (rig.left, rig.right) = (rig.left.binned(8), rig.right.binned(8));
    let ([l, r], _) = Scene::default().render_pair(&rig);
    let (l, r) = (l.with_channels(1), r.with_channels(1));
    let rect =
        VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default()).unwrap();
    let [w, h] = rect.size;
    let params = SgmParams { max_disparity: 16, ..SgmParams::default() };
    let matcher = StereoMatcher::new(&ctx.device, &ctx.queue, w, h, &params).unwrap();
    for mode in [SamplingMode::Lut, SamplingMode::OnTheFly] {
        let options = RectifierOptions { mode, format: PixelFormat::Gray8 };
        let rectifier = StereoRectifier::new(&ctx.device, &ctx.queue, &rig, &rect, options).unwrap();
        let (tl, tr) = (rectifier.upload(&l).unwrap(), rectifier.upload(&r).unwrap());
        // the reference: rectify, download, mask from the maps, match
        rectifier.rectify(&tl, &tr).unwrap();
        let images = rectifier.download().unwrap();
        let masks = rectifier.maps().unwrap().map(|m| m.source_mask());
        let reference = matcher.match_gray((&images[0].data, &masks[0]), (&images[1].data, &masks[1])).unwrap();
        // on the device
        let mut encoder = ctx.device.create_command_encoder(&Default::default());
        rectifier.encode_into_matcher(&mut encoder, &tl, &tr, &matcher).unwrap();
        matcher.encode(&mut encoder);
        ctx.queue.submit([encoder.finish()]);
        let on_device = matcher.disparity().unwrap();
        for (i, words) in matcher.inputs().unwrap().iter().enumerate() {
            let expected: Vec<u32> =
                images[i].data.iter().zip(&masks[i]).map(|(&g, &ok)| if ok { g as u32 } else { 0x100 }).collect();
            let differing = words.iter().zip(&expected).filter(|(a, b)| a != b).count();
            assert_eq!(differing, 0, "{mode:?} camera {i}: {differing} input words differ");
        }
        let same = reference.iter().zip(&on_device).all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same, "{mode:?}: disparities differ");
        let finite = on_device.iter().filter(|d| d.is_finite()).count();
        eprintln!("{mode:?}: {w}×{h}, {finite} matched pixels on the device, identical to download → match");
        assert!(finite > (w * h / 4) as usize, "{mode:?}: only {finite} matched");
    }
    // wrong format or size: one clear error
    let rgba = StereoRectifier::new(&ctx.device, &ctx.queue, &rig, &rect, RectifierOptions::default()).unwrap();
    let t = rgba.upload(&l.to_rgba()).unwrap();
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    let e = rgba.encode_into_matcher(&mut encoder, &t, &t, &matcher).unwrap_err().to_string();
    assert!(e.contains("Gray8"), "{e}");
    let small = StereoMatcher::new(&ctx.device, &ctx.queue, w - 1, h, &params).unwrap();
    let gray = StereoRectifier::new(
        &ctx.device,
        &ctx.queue,
        &rig,
        &rect,
        RectifierOptions { format: PixelFormat::Gray8, ..Default::default() },
    )
    .unwrap();
    let t = gray.upload(&l).unwrap();
    let e = gray.encode_into_matcher(&mut encoder, &t, &t, &small).unwrap_err().to_string();
    assert!(e.contains("matcher") && e.contains(&format!("{}", w - 1)), "{e}");
}

#[test]
fn depth_sigma_is_the_exact_propagation_of_the_measured_disparity_sigma() {
    use fisheye_stereo::stereo::triangulate::{triangulate, triangulate_with_sigma, DISPARITY_SIGMA_PX};
    let rig = fisheye_stereo::testbench::demo::demo_rig();
    let scene = Scene::default();
    let ([l, r], _) = scene.render_pair(&rig);
    let rect =
        VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default()).unwrap();
    let pair = rectify_pair(&rig, &rect, &l, &r, Backend::Cpu, SamplingMode::Lut).unwrap();
    let params = SgmParams::default();
    let result = match_pair(&rect, &pair.images[0], &pair.images[1], &pair.maps, &params).unwrap();
    let truth = fisheye_stereo::testbench::stereo_eval::truth(
        &scene,
        &rig,
        &rect,
        &pair.maps,
        params.max_disparity as f64,
        3000.0,
    );
    // disparity errors of the matched pixels both cameras see within 3 m
    let mut errors: Vec<f64> = truth
        .iter()
        .filter(|t| t.seen)
        .filter_map(|t| {
            let d = result.disparity.get(t.x, t.y);
            d.is_finite().then_some(d as f64 - t.disparity)
        })
        .collect();
    assert!(errors.len() > 50_000, "{} matched pixels", errors.len());
    errors.sort_by(|a, b| a.total_cmp(b));
    let median = errors[errors.len() / 2];
    let mut dev: Vec<f64> = errors.iter().map(|e| (e - median).abs()).collect();
    dev.sort_by(|a, b| a.total_cmp(b));
    let robust_sigma = 1.4826 * dev[dev.len() / 2];
    eprintln!(
        "disparity error within 3 m: median {median:.3} px, 1.4826·MAD {robust_sigma:.3} px over {} pixels (DISPARITY_SIGMA_PX = {DISPARITY_SIGMA_PX})",
        errors.len()
    );
    assert!(
        (0.67..=1.5).contains(&(DISPARITY_SIGMA_PX / robust_sigma)),
        "the documented disparity σ {DISPARITY_SIGMA_PX} px is not the measured {robust_sigma:.3} px"
    );
    // σ_λ is |∂λ/∂d| σ_d: against a central difference of the triangulation itself
    let mut checked = 0;
    for t in truth.iter().step_by(997) {
        let (x, y, d) = (t.x as f64, t.y as f64, t.disparity);
        let (Some((p, sigma)), Some(a), Some(b)) = (
            triangulate_with_sigma(&rect, x, y, d, 1.0),
            triangulate(&rect, x, y, d + 1e-4),
            triangulate(&rect, x, y, d - 1e-4),
        ) else {
            continue;
        };
        let numeric = (a.length() - b.length()).abs() / 2e-4;
        assert!((sigma - numeric).abs() <= 1e-4 * numeric + 1e-6, "at ({x}, {y}) d {d}: σ {sigma} vs {numeric}");
        assert!((p - triangulate(&rect, x, y, d).unwrap()).length() < 1e-9);
        checked += 1;
    }
    assert!(checked > 50, "{checked} pixels checked");
    // the ill-conditioned zones flag themselves: at the same range (2 m), the relative σ
    // near the baseline direction (|ψ| → 90°) is many times that straight ahead
    let [w, h] = rect.size;
    let rel_at_2m = |x: f64| {
        let y = h as f64 / 2.0;
        let (mut lo, mut hi) = (1e-3, 200.0);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            match triangulate(&rect, x, y, mid) {
                Some(p) if p.length() < 2000.0 => hi = mid,
                _ => lo = mid,
            }
        }
        let (p, s) = triangulate_with_sigma(&rect, x, y, hi, 1.0).unwrap();
        assert!((p.length() - 2000.0).abs() < 1.0, "bisection at x = {x}: {}", p.length());
        s / p.length()
    };
    let (centre, rim) = (rel_at_2m(w as f64 / 2.0), rel_at_2m(w as f64 - 3.0));
    eprintln!("relative depth σ per pixel of disparity at 2 m: {centre:.4} straight ahead, {rim:.4} at the rim");
    assert!(rim > 3.0 * centre, "relative σ at the rim {rim:.4} vs the centre {centre:.4}");
}

/// The reference twin's left disparities (census.rs + sgm.rs).
fn reference_disparities(
    left: (&[u8], &[bool]),
    right: (&[u8], &[bool]),
    w: usize,
    h: usize,
    p: &SgmParams,
) -> Vec<f32> {
    use fisheye_stereo::stereo::cpu::{census::census, sgm};
    let (cl, cr) = (census(left.0, left.1, w, h), census(right.0, right.1, w, h));
    sgm::disparities(&sgm::aggregate(&cl, &cr, left.0, w, h, p), &cl, (left.0, right.0), w, h, p).0
}

/// A xorshift64 stream: reproducible test data without a crate.
fn xorshift(mut seed: u64) -> impl FnMut() -> u64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    }
}

fn same_bits(a: &[f32], b: &[f32]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x.to_bits() != y.to_bits()).count()
}

/// Each set of the fast matcher's kernels this CPU runs gives `expected` bit for bit.
fn assert_every_kernel_set_gives(
    expected: &[f32],
    left: (&[u8], &[bool]),
    right: (&[u8], &[bool]),
    w: usize,
    h: usize,
    p: &SgmParams,
) {
    use fisheye_stereo::stereo::fast::{FastMatcher, Handover, Kernels};
    // the two-thread sweep, and the one-thread path a machine with one core takes
    for (kernels, one_thread) in Kernels::available().into_iter().flat_map(|k| [(k, false), (k, true)]) {
        let m = FastMatcher::new(w, h, p).unwrap().with_kernels(kernels).unwrap();
        let mut m = if one_thread { m.with_one_thread() } else { m };
        // a kept matcher (its buffers and labels from another frame: the pair swapped) gives
        // what a fresh one does
        m.match_gray(right, left).unwrap();
        let mut maps = vec![("lent", m.match_gray(left, right).unwrap().to_vec())];
        if !one_thread {
            // the map handed over, and the new one the next frame makes (pages the sweep
            // writes first: no value of the old map is left to rely on)
            m.match_gray(right, left).unwrap();
            maps.push(("handed over", m.match_gray_owned(left, right).unwrap()));
            m.match_gray_owned(right, left).unwrap();
            maps.push(("made again", m.match_gray(left, right).unwrap().to_vec()));
            // the sums streamed past the caches (what Auto chooses across dies), and cached
            // (a single row has no second thread to hand over to)
            if p.paths == SgmPaths::Downward && h >= 2 {
                for (handover, how) in [(Handover::Streamed, "streamed"), (Handover::Cached, "cached")] {
                    m = m.with_handover(handover);
                    maps.push((how, m.match_gray(left, right).unwrap().to_vec()));
                    assert_eq!(m.last_handover().map(|h| h.0), Some(handover), "{kernels:?}");
                }
            }
        }
        let (nd, p1, p2) = (p.max_disparity, p.p1, p.p2);
        for (how, d) in &maps {
            assert_eq!(
                same_bits(d, expected),
                0,
                "{:?}, {kernels:?}, one thread {one_thread}, map {how}: {w}×{h}, {nd} disparities, P1 {p1}, P2 {p2}",
                p.paths
            );
        }
    }
}

#[test]
fn the_fast_matcher_equals_the_reference_twin_bit_for_bit() {
    use fisheye_stereo::stereo::fast;
    // the rendered room, rectified (masks with holes at the rim)
    let rig = fisheye_stereo::testbench::demo::demo_rig();
    let ([l, r], _) = Scene::default().render_pair(&rig);
    let rect =
        VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default()).unwrap();
    let pair = rectify_pair(&rig, &rect, &l, &r, Backend::Cpu, SamplingMode::Lut).unwrap();
    let (gl, gr) = (fisheye_stereo::stereo::luma(&pair.images[0]), fisheye_stereo::stereo::luma(&pair.images[1]));
    let (vl, vr) = (pair.maps[0].source_mask(), pair.maps[1].source_mask());
    let [w, h] = rect.size.map(|v| v as usize);
    for paths in [SgmPaths::Downward, SgmPaths::Cross] {
        // every stage on: the uniqueness test and the speckle filter (off by default) too
        let p = SgmParams { paths, uniqueness: 10, speckle_size: 100, ..SgmParams::default() };
        let t = std::time::Instant::now();
        let fast = fast::disparities((&gl, &vl), (&gr, &vr), w, h, &p).unwrap();
        let t_fast = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        let reference = reference_disparities((&gl, &vl), (&gr, &vr), w, h, &p);
        let t_ref = t.elapsed().as_secs_f64();
        eprintln!(
            "{paths:?} paths, rendered room {w}×{h}: fast {t_fast:.2} s, reference {t_ref:.2} s (test build; see bench --stereo)"
        );
        assert_eq!(same_bits(&fast, &reference), 0, "{paths:?}");
        assert!(fast.iter().filter(|d| d.is_finite()).count() > w * h / 3);
        // every set of kernels this CPU runs (the portable one is what a machine without
        // AVX2 runs)
        assert_every_kernel_set_gives(&reference, (&gl, &vl), (&gr, &vr), w, h, &p);
    }
    eprintln!("kernels compared: {:?} (detected: {:?})", fast::Kernels::available(), fast::Kernels::detected());

    // random pairs: odd sizes, a width below the disparity range, other penalties, masks
    let mut next = xorshift(0x9e3779b97f4a7c15u64);
    for (w, h, nd, p1, p2) in [
        (61, 40, 16, 6, 60),
        (23, 17, 32, 1, 200),
        (90, 12, 7, 10, 11),
        (8, 8, 3, 0, 0),
        (40, 30, 1, 6, 60),
        (5, 9, 4, 6, 60),
        (33, 1, 8, 6, 60),
        // D = 32·K: the register kernels (K = 1..4; 128 with P2 60 does not fit their u16
        // winners and takes the generic ones), widths beyond and below D
        (150, 11, 32, 6, 60),
        (300, 9, 64, 6, 60),
        (64, 10, 64, 3, 150),
        (260, 8, 96, 6, 40),
        (400, 9, 128, 6, 50),
        (300, 9, 128, 6, 60),
    ] {
        let base: Vec<u8> = (0..w * h).map(|_| next() as u8).collect();
        let gl: Vec<u8> = base.iter().enumerate().map(|(i, &v)| if i % 7 == 0 { v } else { v / 2 + 60 }).collect();
        let gr: Vec<u8> = (0..w * h).map(|i| gl[(i + 3) % (w * h)].wrapping_add((next() % 5) as u8)).collect();
        // masks with holes, and for D = 64 none (a pair rectified elsewhere: `match`), where
        // the AVX2 census skips gathering the validity
        let vl: Vec<bool> = (0..w * h).map(|_| nd == 64 || !next().is_multiple_of(23)).collect();
        let vr: Vec<bool> = (0..w * h).map(|_| nd == 64 || !next().is_multiple_of(29)).collect();
        // every test and the speckle filter (which leaves nothing of such small random
        // pairs), the uniqueness and texture tests alone, the defaults (texture test and σ
        // cut), and nothing refused but by the left-right check
        let defaults = SgmParams { max_disparity: nd, p1, p2, ..SgmParams::default() };
        let every = SgmParams { uniqueness: 10, texture_threshold: 42, speckle_size: 100, ..defaults };
        let tests_only = SgmParams { speckle_size: 0, ..every };
        let mut matched = 0;
        for (paths, base) in [SgmPaths::Downward, SgmPaths::Cross]
            .into_iter()
            .flat_map(|paths| [every, tests_only, defaults, defaults.without_invalidation()].map(|b| (paths, b)))
        {
            let p = SgmParams { paths, ..base };
            assert!(fast::supports(&p));
            let a = fast::disparities((&gl, &vl), (&gr, &vr), w, h, &p).unwrap();
            let b = reference_disparities((&gl, &vl), (&gr, &vr), w, h, &p);
            assert_eq!(same_bits(&a, &b), 0, "{paths:?}: {w}×{h}, {nd} disparities, P1 {p1}, P2 {p2}");
            matched += b.iter().filter(|d| d.is_finite()).count();
            assert_every_kernel_set_gives(&b, (&gl, &vl), (&gr, &vr), w, h, &p);
        }
        // 3 of 4 rows or columns lie where no census is: tiny pairs may match nothing
        assert!(matched > 0 || w < 10 || h < 10, "{w}×{h}, {nd} disparities: nothing matched, nothing compared");
    }
    let p = SgmParams::default();
    // penalties beyond a byte: refused, the caller runs the reference
    assert!(fast::disparities((&[0; 64], &[true; 64]), (&[0; 64], &[true; 64]), 8, 8, &SgmParams { p2: 300, ..p })
        .is_none());
}

#[test]
fn rendered_rooms_give_dense_trustworthy_clouds_with_the_defaults() {
    // the demo room and the same room with plain (textureless) boxes and a plain sphere, seen by
    // the demo's 1280×960 rig of two 200° lenses; every kept point counts, at any range
    let rig = fisheye_stereo::testbench::demo::demo_rig();
    // the README's table (points kept, fraction > 5 % off, median within 3 m; then without
    // invalidation: points, fraction off), asserted within 1 % of the points and 0.1
    // percentage points of the fractions (0.02 of the median); the CPU matcher is
    // deterministic, bit for bit on every instruction set
    let readme = [(1_217_660, 0.0118, 0.00289, 1_337_870, 0.0268), (1_138_533, 0.0143, 0.00284, 1_309_393, 0.0645)];
    let scenes = [("room", Scene::default()), ("room with plain surfaces", Scene::with_plain_surfaces())];
    for ((name, scene), (kept, off, median, kept_all, off_all)) in scenes.into_iter().zip(readme) {
        let ([l, r], _) = scene.render_pair(&rig);
        let rect =
            VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default()).unwrap();
        let pair = rectify_pair(&rig, &rect, &l, &r, Backend::Cpu, SamplingMode::Lut).unwrap();
        let defaults = SgmParams::default();
        let mut acc = Vec::new();
        for p in [defaults, defaults.without_invalidation()] {
            let result = match_pair(&rect, &pair.images[0], &pair.images[1], &pair.maps, &p).unwrap();
            acc.push(evaluate(&scene, &rig, &rect, &pair.maps, &result, p.max_disparity as f64, 3000.0));
        }
        let (a, b) = (acc[0], acc[1]);
        eprintln!(
            "{name}: defaults keep {} points, {:.2} % of them > 5 % off, median within 3 m {:.3} %; without invalidation {} points, {:.2} % off",
            a.kept,
            100.0 * a.kept_off_5pct,
            100.0 * a.median_rel_error,
            b.kept,
            100.0 * b.kept_off_5pct
        );
        let near = |got: usize, want: usize| (got as f64 - want as f64).abs() <= 0.01 * want as f64;
        assert!(near(a.kept, kept), "{name}: {} points (README {kept})", a.kept);
        assert!((a.kept_off_5pct - off).abs() <= 0.001, "{name}: {:.4} off (README {off})", a.kept_off_5pct);
        assert!(
            (a.median_rel_error - median).abs() <= 0.0002,
            "{name}: median {:.5} (README {median})",
            a.median_rel_error
        );
        assert!(near(b.kept, kept_all), "{name}: {} points without invalidation (README {kept_all})", b.kept);
        assert!(
            (b.kept_off_5pct - off_all).abs() <= 0.001,
            "{name}: {:.4} off without (README {off_all})",
            b.kept_off_5pct
        );
        assert!(a.kept_off_5pct < 0.5 * b.kept_off_5pct, "{name}: invalidation barely helps");
    }
}

#[test]
fn every_model_gives_trustworthy_clouds_with_honest_sigma_through_both_rigs() {
    // issue 27: default `stereo` (default virtual camera, default matcher and cut) for every
    // rectification model through the demo rig (200° across) and the frame-filling rig
    // (240°, the corners 150° off the axis: epipolar-stereographic rows stretch without
    // bound there); every kept point counts, at any range. The README's table: points,
    // fraction > 5 % off (asserted within 1 % of the points and 0.1 percentage points) and
    // the goals: ≥ 300 000 points, < 5 % off, median < 1 % within 3 m, and σ honest within
    // a factor 1.5 in every band of |β| with 5 000 points or more
    use fisheye_stereo::testbench::demo::{demo_rig, frame_filling_rig};
    use fisheye_stereo::testbench::stereo_eval::sigma_honesty;
    let readme: [(&str, RectificationModel, usize, f64); 7] = [
        ("demo", RectificationModel::EpipolarStereographic, 1_759_000, 0.0100),
        ("demo", RectificationModel::Perspective, 1_986_000, 0.0352),
        ("demo", RectificationModel::Cylindrical, 2_549_000, 0.0080),
        ("frame-filling", RectificationModel::EpipolarEquidistant, 451_000, 0.0222),
        ("frame-filling", RectificationModel::EpipolarStereographic, 712_000, 0.0208),
        ("frame-filling", RectificationModel::Perspective, 607_000, 0.0121),
        ("frame-filling", RectificationModel::Cylindrical, 1_359_000, 0.0197),
    ];
    let scene = Scene::default();
    let mut rendered = Vec::new();
    for (rig_name, model, kept, off) in readme {
        let rig = if rig_name == "demo" { demo_rig() } else { frame_filling_rig() };
        if rendered.last().is_none_or(|(n, _)| *n != rig_name) {
            rendered.push((rig_name, scene.render_pair(&rig).0));
        }
        let [l, r] = &rendered.last().unwrap().1;
        let rect = VirtualStereo::for_rig(&rig, model, &VirtualOptions::default()).unwrap();
        let pair = rectify_pair(&rig, &rect, l, r, Backend::Cpu, SamplingMode::Lut).unwrap();
        let p = SgmParams::default();
        let result = match_pair(&rect, &pair.images[0], &pair.images[1], &pair.maps, &p).unwrap();
        let a = evaluate(&scene, &rig, &rect, &pair.maps, &result, p.max_disparity as f64, 3000.0);
        let bands = sigma_honesty(&scene, &rect, &result, &[0.0, 30.0, 60.0, 100.0, 130.0, 160.0, 180.0]);
        let name = format!("{rig_name} rig, {} {}×{}", model.name(), rect.size[0], rect.size[1]);
        let listed: Vec<String> = bands
            .iter()
            .map(|b| {
                let [lo, hi] = b.beta_deg;
                format!(
                    "|β| {lo}–{hi}°: {} points, honesty {:.2}, {:.2} % off",
                    b.points,
                    b.honesty,
                    100.0 * b.off_5pct
                )
            })
            .collect();
        eprintln!(
            "{name}: {} points, {:.2} % > 5 % off, median within 3 m {:.3} %; {}",
            a.kept,
            100.0 * a.kept_off_5pct,
            100.0 * a.median_rel_error,
            listed.join("; ")
        );
        assert!((a.kept as f64 - kept as f64).abs() <= 0.01 * kept as f64, "{name}: {} points (README {kept})", a.kept);
        assert!((a.kept_off_5pct - off).abs() <= 0.001, "{name}: {:.4} off (README {off})", a.kept_off_5pct);
        assert!(a.kept >= 300_000 && a.kept_off_5pct < 0.05 && a.median_rel_error < 0.01, "{name}: {a:?}");
        for b in bands.iter().filter(|b| b.points >= 5000) {
            assert!((1.0 / 1.5..=1.5).contains(&b.honesty), "{name}: σ not honest in {b:?}");
        }
    }
}

#[test]
fn the_maps_stretch_is_the_rays_and_bounds_the_default_field() {
    // two computations of "virtual pixels per source pixel": central differences of the f32
    // look-up tables (stereo::precision::stretch, what the disparity σ uses) and of the f64
    // rays (virtual_camera::stretch_at, what the default field uses)
    use fisheye_stereo::rectify::cpu::rectify_map;
    use fisheye_stereo::rectify::{stretch_at, DEFAULT_MAX_STRETCH};
    use fisheye_stereo::stereo::precision::stretch;
    use fisheye_stereo::stereo::triangulate::psi_beta;
    use fisheye_stereo::Side;
    use glam::DVec2;
    let rig = fisheye_stereo::testbench::demo::frame_filling_rig();
    for model in RectificationModel::ALL {
        let rect = VirtualStereo::for_rig(&rig, model, &VirtualOptions::default()).unwrap();
        let c = DVec2::new(rect.cx, rect.cy);
        let maps = Side::BOTH.map(|side| rectify_map(rig.camera(side), &rect, side));
        let (mut compared, mut worst_field) = (0, 0.0f64);
        for (side, map) in Side::BOTH.into_iter().zip(&maps) {
            for y in (1..rect.size[1] - 1).step_by(5) {
                for x in (1..rect.size[0] - 1).step_by(5) {
                    let interior = [(x - 1, y), (x + 1, y), (x, y - 1), (x, y + 1), (x, y)]
                        .iter()
                        .all(|&(x, y)| maps.iter().all(|m| m.get(x, y).is_some()));
                    let v = rect.ray(DVec2::new(x as f64, y as f64)).unwrap();
                    let (Some(from_map), true) = (stretch(map, x, y), interior) else { continue };
                    let from_rays = stretch_at(model, c, rig.camera(side), rect.rotation(side), v).unwrap();
                    let m = from_map.x.max(from_map.y);
                    assert!(
                        (m - from_rays).abs() <= 0.02 * from_rays,
                        "{} {side:?} ({x}, {y}): maps {m:.4}, rays {from_rays:.4}",
                        model.name()
                    );
                    compared += 1;
                    if psi_beta(v).0.abs() <= 30f64.to_radians() {
                        worst_field = worst_field.max(m);
                    }
                }
            }
        }
        eprintln!(
            "{} {}×{}: {compared} pixels compared; largest stretch within |ψ| ≤ 30°: {worst_field:.2}",
            model.name(),
            rect.size[0],
            rect.size[1]
        );
        assert!(compared > 10_000, "{compared}");
        // the rule: a direction both cameras see within the default field's bounds (|ψ| ≤ 30°
        // sizes the rows; the model's default extent) lies outside the image only where it stretches beyond
        // the bound (the frame's corners, behind the camera, for the stretching models)
        let mut outside = 0;
        for i in -30..=30 {
            for j in -157..=157 {
                let (psi, beta) = ((i as f64).to_radians(), (j as f64).to_radians());
                let v = DVec3::new(psi.sin(), psi.cos() * beta.sin(), psi.cos() * beta.cos());
                let seen = Side::BOTH.iter().all(|&side| {
                    let cam = rig.camera(side);
                    cam.project(rect.rotation(side) * v).is_some_and(|p| cam.contains(p))
                });
                let extent = model.default_extent();
                let within = model.project(v).is_some_and(|n| n.x.abs() <= extent.x && n.y.abs() <= extent.y);
                let Some(px) = rect.project(v).filter(|_| seen && within) else { continue };
                let [w, h] = rect.size.map(|n| n as f64 - 0.5);
                if (-0.5..=w).contains(&px.x) && (-0.5..=h).contains(&px.y) {
                    continue;
                }
                let worst = Side::BOTH
                    .iter()
                    .filter_map(|&side| stretch_at(model, c, rig.camera(side), rect.rotation(side), v))
                    .fold(0.0f64, f64::max);
                assert!(
                    worst > 0.95 * DEFAULT_MAX_STRETCH,
                    "{}: ψ {i}°, β {j}° left out at stretch {worst:.2}",
                    model.name()
                );
                outside += 1;
            }
        }
        eprintln!("  {outside} directions seen by both left out by the bound");
        if model == RectificationModel::EpipolarStereographic {
            // the bound is what ends these rows (the corners would take them to β ≈ ±160°)
            assert!(outside > 20, "{outside} directions left out");
        }
    }
    // closed form: straight ahead, epipolar-equidistant through an equidistant lens samples
    // c_V / f virtual pixels per source pixel
    let rect =
        VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default()).unwrap();
    let f = rig.left.cx;
    let s = stretch_at(rect.model, DVec2::new(rect.cx, rect.cy), &rig.left, rect.left_rotation, DVec3::Z).unwrap();
    assert!((s - rect.cx / f).abs() < 1e-3 * s, "{s} vs c_V/f = {}", rect.cx / f);
}

/// `img` as a real camera gives it: a 3×3 binomial blur and noise of σ ≈ 2 grey levels
/// (the sum of four uniforms), deterministic.
fn blurred_and_noisy(img: &fisheye_stereo::Image8, seed: u64) -> fisheye_stereo::Image8 {
    let mut next = xorshift(seed);
    let mut out = img.clone();
    let (w, h, c) = (img.width as usize, img.height as usize, img.channels as usize);
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            for k in 0..c {
                let mut v = 0.0;
                for (dy, wy) in [(0, 1.0), (1, 2.0), (2, 1.0)] {
                    for (dx, wx) in [(0, 1.0), (1, 2.0), (2, 1.0)] {
                        v += wy * wx * img.data[((y + dy - 1) * w + x + dx - 1) * c + k] as f64;
                    }
                }
                let noise: f64 = (0..4).map(|_| (next() >> 11) as f64 / (1u64 << 53) as f64 - 0.5).sum();
                out.data[(y * w + x) * c + k] = (v / 16.0 + noise * 2.0 * 12f64.sqrt()).round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    out
}

#[test]
fn sub_pixel_disparities_are_unbiased_in_the_fraction() {
    // issue 27, pixel locking: on the rendered room through the demo rig, blurred and noisy as
    // a real camera's, the disparity error per tenth of the true disparity's fraction and the
    // histogram of the matched fractions. The default refinement on the intensities:
    // measured ±0.008 px and 0.87–1.08; the parabola on the census costs alone (refine
    // radius 0) locks: −0.062…+0.069 px, 0.59–1.49 (real boards: tests/real_data.rs)
    use fisheye_stereo::testbench::stereo_eval::{truth, SubpixelBias};
    let rig = fisheye_stereo::testbench::demo::demo_rig();
    let scene = Scene::default();
    let ([l, r], _) = scene.render_pair(&rig);
    let (l, r) = (blurred_and_noisy(&l, 7), blurred_and_noisy(&r, 11));
    let rect =
        VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default()).unwrap();
    let pair = rectify_pair(&rig, &rect, &l, &r, Backend::Cpu, SamplingMode::Lut).unwrap();
    let t = truth(&scene, &rig, &rect, &pair.maps, 64.0, 3000.0);
    let bias_with = |refine_radius: usize| {
        let p = SgmParams { refine_radius, ..SgmParams::default() };
        let result = match_pair(&rect, &pair.images[0], &pair.images[1], &pair.maps, &p).unwrap();
        let pairs: Vec<(f64, f64)> = t
            .iter()
            .filter(|t| t.seen)
            .filter_map(|t| {
                let d = result.disparity.get(t.x, t.y);
                d.is_finite().then_some((t.disparity, d as f64))
            })
            .collect();
        let b = SubpixelBias::of(&pairs);
        eprintln!(
            "refine radius {refine_radius}: {} disparities within 1 px, median error {:+.3} px; by true fraction {:+.3?}; matched fractions {:.2?}",
            b.pairs, b.median_error, b.bias_by_fraction, b.fraction_histogram
        );
        b
    };
    let refined = bias_with(SgmParams::default().refine_radius);
    assert!(refined.pairs > 400_000, "{} disparities", refined.pairs);
    assert!(refined.median_error.abs() < 0.02, "{}", refined.median_error);
    assert!(refined.bias_by_fraction.iter().all(|b| b.abs() < 0.03), "{:?}", refined.bias_by_fraction);
    assert!(refined.fraction_histogram.iter().all(|h| (0.8..1.2).contains(h)), "{:?}", refined.fraction_histogram);
    // the same measure sees the locking of the parabola alone
    let parabola = bias_with(0);
    assert!(parabola.bias_by_fraction.iter().any(|b| b.abs() > 0.05), "{:?}", parabola.bias_by_fraction);
    assert!(parabola.fraction_histogram.iter().any(|h| *h < 0.7), "{:?}", parabola.fraction_histogram);
}

/// A flood fill over 4-neighbours, written plainly: the regions `filter_speckles` must find.
fn speckles_by_flood_fill(d: &[f32], w: usize, h: usize, size: usize, range: f32) -> Vec<u32> {
    let mut seen = vec![false; w * h];
    let mut removed = Vec::new();
    for start in 0..w * h {
        if seen[start] || !d[start].is_finite() {
            continue;
        }
        seen[start] = true;
        let (mut stack, mut region) = (vec![start], Vec::new());
        while let Some(i) = stack.pop() {
            region.push(i as u32);
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for (nx, ny) in [(x - 1, y), (x + 1, y), (x, y - 1), (x, y + 1)] {
                if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                    continue;
                }
                let j = ny as usize * w + nx as usize;
                if !seen[j] && d[j].is_finite() && (d[j] - d[i]).abs() <= range {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        if region.len() < size {
            removed.extend(region);
        }
    }
    removed.sort_unstable();
    removed
}

#[test]
fn the_speckle_filter_removes_exactly_the_small_regions() {
    use fisheye_stereo::stereo::cpu::sgm::{filter_speckles, speckles};
    // a hand case: a 2×2 island (range 1 from nothing around it) goes, the large plane stays,
    // a ramp of steps ≤ 1 px is one region, ∞ splits
    let (w, h) = (8, 6);
    let mut d = vec![10.0f32; w * h];
    for (x, y) in [(1, 1), (2, 1), (1, 2), (2, 2)] {
        d[y * w + x] = 30.0;
    }
    for x in 0..w {
        d[5 * w + x] = 10.0 + x as f32 * 0.9;
        d[4 * w + x] = f32::INFINITY;
    }
    let mut filtered = d.clone();
    filter_speckles(&mut filtered, w, h, 5, 1.0);
    for (i, (&a, &b)) in d.iter().zip(&filtered).enumerate() {
        let island = [(1, 1), (2, 1), (1, 2), (2, 2)].contains(&(i % w, i / w));
        assert_eq!(b.is_finite(), a.is_finite() && !island, "pixel {i}");
    }
    // random maps against the flood fill: plateaus, ramps, holes
    let mut next = xorshift(0x2545f4914f6cdd1du64);
    for (w, h, size) in [(37, 23, 4), (64, 64, 30), (5, 90, 2), (1, 1, 1), (13, 1, 3)] {
        let d: Vec<f32> = (0..w * h)
            .map(|i| match next() % 9 {
                0 => f32::INFINITY,
                1 | 2 => (next() % 40) as f32 * 0.7,
                _ => (i % 11) as f32 * 0.5 + (i / w / 7) as f32 * 3.0,
            })
            .collect();
        assert_eq!(speckles(&d, w, h, size, 1.0), speckles_by_flood_fill(&d, w, h, size, 1.0), "{w}×{h}, {size}");
    }
    assert!(speckles(&[1.0; 12], 4, 3, 0, 1.0).is_empty());
}

#[test]
fn the_fast_intensity_refinement_equals_the_twin_bit_for_bit() {
    use fisheye_stereo::stereo::{cpu::sgm, fast};
    let mut next = xorshift(0x9e3779b97f4a7c15u64);
    // windows at every border, disparities that put them outside, ∞, and the last rows;
    // random disparities per pixel, and runs of one whole disparity (what the fast build
    // takes eight pixels at a time) with ∞ among them and values at k + 0.5 and just below;
    // and slanted runs, whose whole disparity steps by one (eight pixels at two of them)
    for (w, h, runs, slanted) in [
        (40, 30, false, false),
        (9, 7, false, false),
        (64, 5, false, false),
        (6, 6, false, false),
        (120, 20, true, false),
        (23, 9, true, false),
        (150, 24, true, true),
        (31, 8, true, true),
    ] {
        let left: Vec<u8> = (0..w * h).map(|_| next() as u8).collect();
        let right: Vec<u8> = (0..w * h).map(|i| left[(i + 2) % (w * h)].wrapping_add((next() % 7) as u8)).collect();
        let mut k = 0u64;
        let d: Vec<f32> = (0..w * h)
            .map(|i| {
                if runs {
                    if i % w == 0 || (!slanted && next().is_multiple_of(11)) {
                        k = next() % 40;
                    } else if slanted && next().is_multiple_of(6) {
                        k = if next().is_multiple_of(2) { k + 1 } else { k.saturating_sub(1) };
                    }
                    match next() % 16 {
                        0 => f32::INFINITY,
                        1 => k as f32 + 0.5,
                        2 => k as f32 + 0.499_999_97,
                        _ => k as f32 + (next() % 1000) as f32 / 1000.0 - 0.499,
                    }
                } else if next().is_multiple_of(10) {
                    f32::INFINITY
                } else {
                    (next() % 4000) as f32 / 100.0
                }
            })
            .collect();
        for radius in [0, 1, 2, 3] {
            let (mut a, mut b) = (d.clone(), d.clone());
            sgm::refine_on_intensities(&left, &right, w, h, radius, &mut a);
            fast::refine_on_intensities(&left, &right, w, h, radius, &mut b);
            assert_eq!(same_bits(&a, &b), 0, "{w}×{h}, radius {radius}");
            if radius == 2 && w * h > 100 {
                assert!(same_bits(&a, &d) > 0, "the refinement changed nothing");
            }
        }
    }
}

#[test]
fn a_kept_pair_matcher_gives_each_frame_what_a_fresh_one_does() {
    use fisheye_stereo::matcher::{match_images, PairMatcher};
    use fisheye_stereo::Image8;
    // two different pairs, matched A, B, A by one matcher: no state of one frame may leak
    // into the next (the fast matcher reuses its census, texture, label and row buffers)
    let mut next = xorshift(0x51f15e5b2a0f3c47u64);
    let (w, h) = (300u32, 48u32);
    let pair = |shift: usize, next: &mut dyn FnMut() -> u64| {
        let mut left = Image8::new(w, h, 1);
        for v in left.data.iter_mut() {
            *v = (next() % 200) as u8 + 20;
        }
        let mut right = Image8::new(w, h, 1);
        for (i, v) in right.data.iter_mut().enumerate() {
            let (x, y) = (i % w as usize, i / w as usize);
            *v = left.data[y * w as usize + (x + shift).min(w as usize - 1)];
        }
        (left, right)
    };
    let (a, b) = (pair(9, &mut next), pair(23, &mut next));
    let p = SgmParams { max_disparity: 64, ..SgmParams::default() };
    let mut kept = PairMatcher::new(w, h, &p, Backend::Cpu).unwrap();
    for (l, r) in [&a, &b, &a] {
        let fresh = match_images(l, r, &p, Backend::Cpu).unwrap();
        let again = kept.match_images(l, r).unwrap();
        assert_eq!(same_bits(&fresh.data, &again.data), 0);
        assert!(fresh.data.iter().filter(|d| d.is_finite()).count() > (w * h / 2) as usize);
    }
    // a pair of another size is named, not matched
    let small = Image8::new(w / 2, h, 1);
    let err = kept.match_images(&small, &a.1).unwrap_err().to_string();
    assert!(err.contains("`left`") && err.contains("150×48"), "{err}");
}

/// The preview's colours (`stereo::false_colour`, rows in parallel, rounding without libm)
/// are the rainbow formula with `f32::round` and `floor`, byte for byte, over a dense sweep
/// of disparities (every f32 step near the segment joints and the rounding points included)
/// and unknown pixels black.
#[test]
fn false_colour_is_the_rainbow_formula_byte_for_byte() {
    let max = 64.0f32;
    let mut values: Vec<f32> = (0..=200_000).map(|k| k as f32 * (max * 1.1 / 200_000.0) - 1.0).collect();
    for joint in [0.0f32, 16.0, 32.0, 48.0, 64.0] {
        let mut v = joint;
        for _ in 0..64 {
            v = f32::from_bits(v.to_bits().saturating_sub(1));
        }
        for _ in 0..128 {
            values.push(v);
            v = f32::from_bits(v.to_bits() + 1);
        }
    }
    values.extend([f32::INFINITY, f32::NAN, f32::NEG_INFINITY]);
    let width = 1000;
    values.resize(values.len().div_ceil(width) * width, f32::INFINITY);
    let image = fisheye_stereo::io::pfm::FloatImage {
        width: width as u32,
        height: (values.len() / width) as u32,
        data: values.clone(),
    };
    let colour = fisheye_stereo::stereo::false_colour(&image, max);
    let seg = [[0.0f32, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0], [1.0, 0.0, 0.0]];
    for (d, px) in values.iter().zip(colour.data.chunks_exact(3)) {
        let expect = if d.is_finite() {
            let f = (d / max).clamp(0.0, 1.0) * 4.0;
            let k = (f.floor() as usize).min(3);
            let a = f - k as f32;
            [0, 1, 2].map(|c| (255.0 * (seg[k][c] * (1.0 - a) + seg[k + 1][c] * a)).round() as u8)
        } else {
            [0, 0, 0]
        };
        assert_eq!(px, expect, "disparity {d} ({:#x})", d.to_bits());
    }
    // the PNG made strip by strip on all cores holds the same pixels
    let png = fisheye_stereo::stereo::false_colour_png(&image, max);
    let decoded = image::load_from_memory_with_format(&png, image::ImageFormat::Png).expect("a PNG").to_rgb8();
    assert_eq!((decoded.width(), decoded.height()), (image.width, image.height));
    assert!(decoded.into_raw() == colour.data, "the PNG's pixels are false_colour's");
}
