//! The epipolar property: a 3D point projects into the same row of both virtual images,
//! for every rectification model and camera model, at rig rotations of a few degrees;
//! and the map of that virtual pixel returns the point's real pixel.

mod common;

use common::rot_deg;
use fisheye_stereo::rectify::cpu::rectify_map_pixel;
use fisheye_stereo::{
    ProjectionModel, RectificationModel, RelativeOrientation, Side, StereoRig, VirtualOptions, VirtualStereo,
};
use glam::DVec3;

fn points() -> Vec<DVec3> {
    // a deterministic spread of points 0.5–20 m away, including some behind the image plane
    let mut pts = Vec::new();
    let mut s = 12345u64;
    let mut rnd = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..400 {
        let dir = DVec3::new(rnd() * 2.0 - 1.0, rnd() * 2.0 - 1.0, rnd() * 2.2 - 0.6).normalize();
        pts.push(dir * (500.0 + rnd() * 19500.0));
    }
    pts
}

#[test]
fn points_project_into_the_same_row_of_both_virtual_images() {
    let rotations = [rot_deg(0.0, 0.0, 0.0), rot_deg(2.0, -3.0, 1.0), rot_deg(-4.0, 1.5, -2.5)];
    let mut checked = 0;
    for cam_model in ProjectionModel::EVERY {
        let cams = cam_model.sample_cameras();
        for (k, rot) in rotations.iter().enumerate() {
            let rig = StereoRig::new(
                cams[cams.len() - 1],
                cams[cams.len() - 1],
                RelativeOrientation { rotation: *rot, translation: DVec3::new(120.0, 2.0 * k as f64, -1.0) },
            );
            for rect_model in RectificationModel::ALL {
                let rect = VirtualStereo::for_rig(&rig, rect_model, &VirtualOptions::default()).unwrap();
                for p in points() {
                    let pr = rig.relative.left_to_right(p);
                    let (Some(l), Some(r)) = (rig.left.project(p), rig.right.project(pr)) else { continue };
                    if !(rig.left.contains(l) && rig.right.contains(r)) {
                        continue;
                    }
                    // through the real images: pixel → ray → virtual pixel (what the map inverts)
                    let (Some(vl), Some(vr)) = (
                        rig.left.unproject(l).and_then(|ray| rect.project_camera_point(Side::Left, ray)),
                        rig.right.unproject(r).and_then(|ray| rect.project_camera_point(Side::Right, ray)),
                    ) else {
                        continue;
                    };
                    assert!((vl.y - vr.y).abs() < 1e-6, "{cam_model} {rect_model} rot {k}: rows {} vs {}", vl.y, vr.y);
                    // the map sends the virtual pixel back to the real pixel
                    let back = rectify_map_pixel(&rig.left, &rect, Side::Left, vl);
                    if let Some(b) = back {
                        assert!((b - l).length() < 1e-6, "{cam_model} {rect_model}: map gives {b}, expected {l}");
                    }
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 5000, "only {checked} point checks");
}

#[test]
fn epipolar_models_reach_past_90_degrees() {
    // A point behind the left camera's image plane (Z < 0) in front of a 200° lens is
    // rectified by both epipolar models, and on the same row.
    let cam = ProjectionModel::Equidistant.sample_cameras()[1];
    let rig = StereoRig::new(
        cam,
        cam,
        RelativeOrientation { rotation: rot_deg(1.0, 2.0, 0.0), translation: DVec3::new(120.0, 0.0, 0.0) },
    );
    let p = DVec3::new(3000.0, 800.0, -400.0);
    assert!(rig.left.project(p).is_some_and(|q| rig.left.contains(q)));
    for model in [RectificationModel::EpipolarEquidistant, RectificationModel::EpipolarStereographic] {
        let rect = VirtualStereo::for_rig(&rig, model, &VirtualOptions::default()).unwrap();
        let l = rect.project_camera_point(Side::Left, p).unwrap();
        let r = rect.project_camera_point(Side::Right, rig.relative.left_to_right(p)).unwrap();
        assert!((l.y - r.y).abs() < 1e-9);
        assert!(l.x > r.x, "{model}: positive disparity ψ_L − ψ_R");
    }
}

#[test]
fn rectification_models_invert_exactly() {
    for model in RectificationModel::ALL {
        for &(x, y, z) in &[(0.1, 0.2, 1.0), (-0.7, 0.3, 0.4), (0.2, -0.9, 0.3), (0.5, 0.5, -0.2), (0.0, 0.0, 1.0)] {
            let v = DVec3::new(x, y, z).normalize();
            let Some(n) = model.project(v) else {
                assert!(model == RectificationModel::Perspective && z <= 0.0, "{model}: {v}");
                continue;
            };
            let back = model.unproject(n).unwrap().normalize();
            assert!((back - v).length() < 1e-12, "{model}: {v} → {n} → {back}");
        }
    }
    // eq 7 closed form for a ray behind the image plane: ψ = asin(X/|X|), β = 3π/4
    let n = RectificationModel::EpipolarEquidistant.project(DVec3::new(1.0, 1.0, -1.0)).unwrap();
    assert!(
        (n.x - (1.0 / 3f64.sqrt()).asin()).abs() < 1e-15 && (n.y - 0.75 * std::f64::consts::PI).abs() < 1e-15,
        "{n}"
    );
    // eq 9: tan(ψ/2), tan(β/2)
    let n = RectificationModel::EpipolarStereographic.project(DVec3::new(1.0, 1.0, -1.0)).unwrap();
    assert!(
        (n.x - ((1.0 / 3f64.sqrt()).asin() / 2.0).tan()).abs() < 1e-15
            && (n.y - (0.375 * std::f64::consts::PI).tan()).abs() < 1e-14,
        "{n}"
    );
}
