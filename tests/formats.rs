//! calibration@1, rectification@1 and PFM: round trips and the errors of bad files.

mod common;

use common::sample_rig;
use fisheye_stereo::io::pfm::{self, FloatImage};
use fisheye_stereo::{ProjectionModel, RectificationModel, StereoRig, VirtualOptions, VirtualStereo};
use serde_json::json;

fn calibration_value() -> serde_json::Value {
    json!({
        "format": "fisheye-stereo/calibration@1",
        "left":  { "model": "equisolid", "image_size": [500, 260], "cx": 308.8, "cy": 308.3, "xh": 245.78, "yh": 129.20,
                   "distortion": { "k1": 0.01, "k2": 0, "k3": 0, "p1": 0, "p2": 0 } },
        "right": { "model": "equisolid", "image_size": [500, 260], "cx": 311.0, "cy": 310.7, "xh": 251.67, "yh": 125.56,
                   "distortion": { "k1": 0, "k2": 0, "k3": 0, "p1": 0, "p2": 0 } },
        "relative": { "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "translation": [78.64, 0.42, 0.62] },
        "quality": { "sigma0_px": 0.13 },
        "extra_key_is_ignored": true
    })
}

fn parse_err(v: &serde_json::Value) -> String {
    StereoRig::from_json_str(&v.to_string(), "cal.json").unwrap_err().to_string()
}

#[test]
fn calibration_reads_the_papers_rig_and_round_trips() {
    let rig = StereoRig::from_json_str(&calibration_value().to_string(), "cal.json").unwrap();
    assert_eq!(rig.left.model, ProjectionModel::Equisolid);
    assert_eq!(rig.left.cx, 308.8);
    assert_eq!(rig.right.yh, 125.56);
    assert_eq!(rig.left.distortion.k1, 0.01);
    assert!((rig.baseline() - (78.64f64.powi(2) + 0.42f64.powi(2) + 0.62f64.powi(2)).sqrt()).abs() < 1e-12);
    assert_eq!(rig.quality.as_ref().unwrap()["sigma0_px"], 0.13);
    let again = StereoRig::from_json_str(&rig.to_json().to_string(), "again.json").unwrap();
    assert_eq!(rig, again);
    // rows of the rotation are rows in the file
    let mut v = calibration_value();
    let r = common::rot_deg(3.0, -4.0, 5.0);
    v["relative"]["rotation"] = json!([
        [r.x_axis.x, r.y_axis.x, r.z_axis.x],
        [r.x_axis.y, r.y_axis.y, r.z_axis.y],
        [r.x_axis.z, r.y_axis.z, r.z_axis.z]
    ]);
    let rig = StereoRig::from_json_str(&v.to_string(), "cal.json").unwrap();
    assert!((rig.relative.rotation - r).abs_diff_eq(glam::DMat3::ZERO, 1e-15));
    let p = glam::DVec3::new(100.0, 20.0, 3000.0);
    let expected = r * (p - rig.relative.translation); // eq 2
    assert!((rig.relative.left_to_right(p) - expected).length() < 1e-12);
}

#[test]
fn bad_calibration_files_name_the_file_and_key() {
    type Mutation = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: Vec<(Mutation, &str)> = vec![
        (Box::new(|v| v["format"] = json!("fisheye-stereo/calibration@2")), "`format`"),
        (Box::new(|v| v["left"]["model"] = json!("fisheye")), "`left.model`"),
        (Box::new(|v| v["right"]["cx"] = json!("300")), "`right.cx`"),
        (Box::new(|v| v["left"]["image_size"] = json!([640])), "`left.image_size`"),
        (Box::new(|v| v["left"]["distortion"]["k2"] = json!(null)), "never"),
        (Box::new(|v| v["relative"]["rotation"] = json!([[1, 0, 0], [0, 2, 0], [0, 0, 1]])), "`relative.rotation`"),
        (Box::new(|v| v["relative"]["translation"] = json!([0, 0, 0])), "`relative.translation`"),
        (
            Box::new(|v| v["relative"].as_object_mut().unwrap().remove("translation").map(|_| ()).unwrap()),
            "`relative.translation`: missing",
        ),
        (Box::new(|v| v["right"]["cy"] = json!(0.0)), "`right.cy`"),
    ];
    for (mutate, expect) in cases {
        let mut v = calibration_value();
        mutate(&mut v);
        if expect == "never" {
            assert!(StereoRig::from_json_str(&v.to_string(), "cal.json").is_ok(), "a null distortion term means 0");
            continue;
        }
        let e = parse_err(&v);
        assert!(e.starts_with("cal.json: key ") && e.contains(expect), "{e} (expected {expect})");
    }
    let e = StereoRig::from_json_str("{ not json", "broken.json").unwrap_err().to_string();
    assert!(e.starts_with("broken.json: not valid JSON"), "{e}");
    let e = StereoRig::from_json_str("{\"cx\": NaN}", "nan.json").unwrap_err().to_string();
    assert!(e.starts_with("nan.json"), "{e}");
    let e = StereoRig::load("/nonexistent/cal.json".as_ref()).unwrap_err().to_string();
    assert!(e.contains("/nonexistent/cal.json"), "{e}");
}

#[test]
fn rectification_round_trips_and_rejects_bad_keys() {
    let rig = sample_rig(ProjectionModel::Equidistant);
    for model in RectificationModel::ALL {
        let rect = VirtualStereo::for_rig(&rig, model, &VirtualOptions::default()).unwrap();
        let text = rect.to_json().to_string();
        let back = VirtualStereo::from_json_str(&text, "rect.json").unwrap();
        assert_eq!(rect, back);
        assert!(back.mismatch_with(&rig).is_none());
        // the file's right rotation is relative · left (FORMATS.md)
        assert!(
            (rect.right_rotation - rig.relative.rotation * rect.left_rotation).abs_diff_eq(glam::DMat3::ZERO, 1e-12)
        );
    }
    let rect =
        VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default()).unwrap();
    let mut v = rect.to_json();
    v["model"] = json!("fisheye");
    let e = VirtualStereo::from_json_str(&v.to_string(), "rect.json").unwrap_err().to_string();
    assert!(e.contains("rect.json: key `model`") && e.contains("epipolar-equidistant"), "{e}");
    let mut v = rect.to_json();
    v["size"] = json!([0, 10]);
    let e = VirtualStereo::from_json_str(&v.to_string(), "rect.json").unwrap_err().to_string();
    assert!(e.contains("key `size`"), "{e}");
    let mut v = rect.to_json();
    v["format"] = json!("fisheye-stereo/calibration@1");
    let e = VirtualStereo::from_json_str(&v.to_string(), "rect.json").unwrap_err().to_string();
    assert!(e.contains("key `format`"), "{e}");
    // a rectification of another rig is flagged
    let other = sample_rig(ProjectionModel::Stereographic);
    let mut tilted = other.clone();
    tilted.relative.rotation = common::rot_deg(0.0, 5.0, 0.0);
    let r2 =
        VirtualStereo::for_rig(&tilted, RectificationModel::EpipolarEquidistant, &VirtualOptions::default()).unwrap();
    assert!(r2.mismatch_with(&rig).is_some());
}

#[test]
fn pfm_is_bottom_to_top_little_endian_and_round_trips() {
    let img = FloatImage::new(3, 2, vec![0.0, 1.0, 2.0, 10.0, 11.0, -1.0]);
    let bytes = pfm::encode(&img, "m.pfm").unwrap();
    let header = b"Pf\n3 2\n-1.0\n";
    assert_eq!(&bytes[..header.len()], header);
    // first stored row is the bottom row: 10, 11, -1
    let first = f32::from_le_bytes(bytes[header.len()..header.len() + 4].try_into().unwrap());
    assert_eq!(first, 10.0);
    assert_eq!(bytes.len(), header.len() + 6 * 4);
    assert_eq!(pfm::decode(&bytes, "m.pfm").unwrap(), img);
    let nan = FloatImage::new(1, 1, vec![f32::NAN]);
    assert!(pfm::encode(&nan, "n.pfm").unwrap_err().to_string().contains("NaN"));
    assert!(pfm::decode(&bytes[..20], "t.pfm").unwrap_err().to_string().contains("t.pfm"));
}

#[test]
fn default_virtual_camera_follows_the_documented_rule() {
    let rig = sample_rig(ProjectionModel::Equidistant);
    let res = 0.5 * (rig.left.central_resolution() + rig.right.central_resolution());
    let ee = VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default()).unwrap();
    assert!((ee.cx - res).abs() < 1e-9 && (ee.cy - res).abs() < 1e-9, "EE has the real centre's resolution");
    let es =
        VirtualStereo::for_rig(&rig, RectificationModel::EpipolarStereographic, &VirtualOptions::default()).unwrap();
    assert!((es.cx - 2.0 * res).abs() < 1e-9, "ES: tan(ψ/2) has slope 1/2 at the centre");
    // x-axis along the baseline, z orthogonal to it
    let x = ee.left_rotation.x_axis;
    assert!((x - rig.relative.translation.normalize()).length() < 1e-12);
    assert!(ee.left_rotation.z_axis.dot(x).abs() < 1e-12);
    // every pixel seen by both cameras (sampled) lies inside the virtual image
    let rect = ee;
    let mut inside = 0;
    for v in 0..rig.left.image_size[1] / 8 {
        for u in 0..rig.left.image_size[0] / 8 {
            let Some(ray) = rig.left.unproject(glam::DVec2::new(u as f64 * 8.0, v as f64 * 8.0)) else { continue };
            let Some(rp) = rig.right.project(rig.relative.rotation * ray) else { continue };
            if !rig.right.contains(rp) {
                continue;
            }
            let vr = rect.left_rotation.transpose() * ray;
            let (psi, beta) = (vr.x.atan2(vr.y.hypot(vr.z)), vr.y.atan2(vr.z));
            if psi.abs() > 80f64.to_radians() || psi.abs() > 30f64.to_radians() && beta.abs() > 1.5 {
                continue; // outside the documented default field
            }
            let p = rect.project(vr).unwrap();
            assert!(
                p.x >= -0.5 && p.y >= -0.5 && p.x <= rect.size[0] as f64 - 0.5 && p.y <= rect.size[1] as f64 - 0.5,
                "{p}"
            );
            inside += 1;
        }
    }
    assert!(inside > 1000);
    // overrides
    let o = VirtualOptions { size: Some([640, 480]), ..Default::default() };
    let small = VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &o).unwrap();
    assert_eq!(small.size, [640, 480]);
    let o = VirtualOptions { cx: Some(100.0), xh: Some(12.5), ..Default::default() };
    let c = VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &o).unwrap();
    assert_eq!((c.cx, c.cy, c.xh), (100.0, 100.0, 12.5));
}
