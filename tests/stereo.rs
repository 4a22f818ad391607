//! Dense stereo (issue 5): exact triangulation against closed forms (rays beyond 90°
//! included), and census + SGM + left-right check on a rendered > 180° scene with known
//! depth: coverage, relative depth error, occlusions removed.

use fisheye_stereo::gpu::SamplingMode;
use fisheye_stereo::pipeline::{rectify_pair, Backend};
use fisheye_stereo::stereo::eval::evaluate;
use fisheye_stereo::stereo::scene::Scene;
use fisheye_stereo::stereo::triangulate::{lambda, psi_beta, triangulate};
use fisheye_stereo::stereo::{match_pair, SgmParams};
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
    let rig = fisheye_stereo::demo::demo_rig();
    let scene = Scene::default();
    let ([l, r], _) = scene.render_pair(&rig);
    let rect =
        VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default()).unwrap();
    let pair = rectify_pair(&rig, &rect, &l, &r, Backend::Cpu, SamplingMode::Lut).unwrap();
    let params = SgmParams::default();
    let t0 = std::time::Instant::now();
    let result = match_pair(&rect, &pair.images[0], &pair.images[1], &pair.maps, &params).unwrap();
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
        "SGM {w}×{h}, {} disparities: {secs:.1} s; within 3 m: {visible} pixels seen by both, {:.1} % matched, median |Δλ|/λ {:.3} %, p90 {:.3} %; {occluded} occluded pixels, {:.1} % of them kept ({:.1} % without the left-right check)",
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
    assert!(
        occ < 0.3 && occ < 0.5 * occ_unchecked,
        "the left-right check keeps {occ:.2} of the occluded pixels ({occ_unchecked:.2} without it)"
    );
}
