//! Calibration files as real writers write them (tests/fixtures/writers, made by
//! benches/real_writers.py with cv2 5.1): cv2.FileStorage from Python with 1-D arrays
//! (`opencv-nd-matrix`, YAML and XML), OpenCV's stereo sample pair (intrinsics.yml +
//! extrinsics.yml), ROS camera_calibration's camera_info pairs. Each converts, projects as
//! cv2 does (expected.json), and ROS pairs rectify as stereo_image_proc would (cv2's maps).

use fisheye_stereo::interop::{self, Format, ReadOptions, Units};
use fisheye_stereo::{RectificationModel, Side, StereoRig, VirtualStereo};
use glam::{DMat3, DVec2, DVec3};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/writers")
}

fn expected() -> Value {
    serde_json::from_str(&std::fs::read_to_string(fixtures().join("expected.json")).unwrap()).unwrap()
}

fn vec3(v: &Value) -> DVec3 {
    DVec3::new(v[0].as_f64().unwrap(), v[1].as_f64().unwrap(), v[2].as_f64().unwrap())
}

fn pixels(v: &Value) -> Vec<DVec2> {
    v.as_array().unwrap().iter().map(|p| DVec2::new(p[0].as_f64().unwrap(), p[1].as_f64().unwrap())).collect()
}

/// Row-major 3×3 rows as a matrix.
fn mat3_rows(r: &[f64]) -> DMat3 {
    DMat3::from_cols_array(&[r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]])
}

/// The fixtures and the files each is read from.
fn cases() -> Vec<(&'static str, Vec<PathBuf>)> {
    let f = fixtures();
    vec![
        ("python-fisheye.yml", vec![f.join("python-fisheye.yml")]),
        ("python-fisheye.xml", vec![f.join("python-fisheye.xml")]),
        ("python-pinhole.yml", vec![f.join("python-pinhole.yml")]),
        ("stereo-sample", vec![f.join("stereo-sample/intrinsics.yml"), f.join("stereo-sample/extrinsics.yml")]),
        ("ros-equidistant", vec![f.join("ros-equidistant/left.yaml"), f.join("ros-equidistant/right.yaml")]),
        ("ros-plumb_bob", vec![f.join("ros-plumb_bob/left.yaml"), f.join("ros-plumb_bob/right.yaml")]),
        (
            "ros-plumb_bob-17-digits",
            vec![f.join("ros-plumb_bob-17-digits/left.yaml"), f.join("ros-plumb_bob-17-digits/right.yaml")],
        ),
    ]
}

fn read(files: &[PathBuf]) -> interop::Imported {
    // OpenCV files carry no unit: these scripts wrote metres; ROS files are metres
    let options = ReadOptions { units: Some(Units::M), image_size: Some([960, 600]), ..Default::default() };
    interop::read(files, &options).unwrap_or_else(|e| panic!("{files:?}: {e}"))
}

#[test]
fn files_of_real_writers_convert_and_project_as_those_tools_do() {
    let exp = expected();
    let rays: Vec<DVec3> = exp["rays"].as_array().unwrap().iter().map(vec3).collect();
    let r_true = {
        let rows: Vec<f64> = exp["R"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|r| r.as_array().unwrap().clone())
            .map(|v| v.as_f64().unwrap())
            .collect();
        mat3_rows(&rows)
    };
    let t_true_mm = vec3(&exp["T_m"]) * 1000.0;
    for (name, files) in cases() {
        let imported = read(&files);
        let want = if name.starts_with("ros") { Format::Ros } else { Format::OpenCv };
        assert_eq!(imported.format, want, "{name}");
        assert!(imported.notes.is_empty(), "{name}: {:?}", imported.notes);
        let rig = &imported.rig;
        let mut worst = 0f64;
        for side in Side::BOTH {
            let cv2 = pixels(&exp["files"][name][side.name()]);
            for (ray, want) in rays.iter().zip(&cv2) {
                let got = rig.camera(side).project(*ray).unwrap_or_else(|| panic!("{name}: {ray} not imaged"));
                worst = worst.max((got - *want).length());
            }
        }
        assert!(worst <= 0.01, "{name}: {worst} px from cv2's projections");
        // the pose: exact where the file holds full digits; ROS camera_calibration rounds R
        // to 8 decimals and P to 5, which bounds what any reader can recover
        let dr = (rig.relative.rotation - r_true).to_cols_array().iter().fold(0f64, |m, v| m.max(v.abs()));
        let dt = (rig.relative.translation - (-(r_true.transpose() * t_true_mm))).length();
        let (tol_r, tol_t) = match name {
            "ros-equidistant" | "ros-plumb_bob" => (2e-8, 2e-4),
            _ => (1e-9, 1e-9),
        };
        eprintln!("{name:>24}: max {worst:.1e} px from cv2, rotation {dr:.1e}, translation {dt:.1e} mm from the truth");
        assert!(dr <= tol_r && dt <= tol_t, "{name}: rotation {dr:e}, translation {dt:e} mm");
    }
}

/// A ROS camera_info file's numbers, read with a plain YAML reader.
struct Info {
    k: Vec<f64>,
    d: Vec<f64>,
    r: Vec<f64>,
    p: Vec<f64>,
    model: String,
    size: [u32; 2],
}

fn info(path: &Path) -> Info {
    let doc = yaml_rust2::YamlLoader::load_from_str(&std::fs::read_to_string(path).unwrap()).unwrap().remove(0);
    let data = |k: &str| -> Vec<f64> {
        doc[k]["data"].as_vec().unwrap().iter().map(|v| v.as_f64().or(v.as_i64().map(|i| i as f64)).unwrap()).collect()
    };
    Info {
        k: data("camera_matrix"),
        d: data("distortion_coefficients"),
        r: data("rectification_matrix"),
        p: data("projection_matrix"),
        model: doc["distortion_model"].as_str().unwrap().to_string(),
        size: [doc["image_width"].as_i64().unwrap() as u32, doc["image_height"].as_i64().unwrap() as u32],
    }
}

/// The pinhole virtual camera a camera_info pair's R and P describe (X_rect = R·X_cam).
fn virtual_of(l: &Info, r: &Info, rig: &StereoRig) -> VirtualStereo {
    VirtualStereo {
        model: RectificationModel::Perspective,
        size: l.size,
        cx: l.p[0],
        cy: l.p[5],
        xh: l.p[2],
        yh: l.p[6],
        left_rotation: mat3_rows(&l.r).transpose(),
        right_rotation: mat3_rows(&r.r).transpose(),
        baseline: rig.baseline(),
    }
}

#[test]
fn ros_pairs_rectify_as_stereo_image_proc_does() {
    let exp = expected();
    for name in ["ros-equidistant", "ros-plumb_bob", "ros-plumb_bob-17-digits"] {
        let dir = fixtures().join(name);
        let rig = read(&[dir.join("left.yaml"), dir.join("right.yaml")]).rig;
        let (l, r) = (info(&dir.join("left.yaml")), info(&dir.join("right.yaml")));
        let rect = virtual_of(&l, &r, &rig);
        let at = pixels(&exp["files"][name]["rect_pixels"]);
        let mut worst = 0f64;
        for side in Side::BOTH {
            let cv2 = pixels(&exp["files"][name][format!("{}_map", side.name())]);
            for (px, want) in at.iter().zip(&cv2) {
                let ray = rect.camera_ray(side, *px).unwrap();
                let got = rig.camera(side).project(ray).unwrap();
                worst = worst.max((got - *want).length());
            }
        }
        // cv2's maps are float32: 6e-5 px at 1000
        eprintln!("{name}: map from the file's R and P within {worst:.1e} px of cv2.initUndistortRectifyMap's");
        assert!(worst <= 0.01, "{name}: {worst} px");
        // and the rig's own relation gives the same right rectification (R₂ = R₁·Rᵀ)
        let r2 = mat3_rows(&l.r) * rig.relative.rotation.transpose();
        let d = (r2 - mat3_rows(&r.r)).to_cols_array().iter().fold(0f64, |m, v| m.max(v.abs()));
        assert!(d < 1e-7, "{name}: R2 differs by {d:e}");
    }
}

#[test]
fn ros_export_reads_back_with_a_yaml_reader_and_rectifies_onto_common_rows() {
    let dir = std::env::temp_dir().join(format!("fisheye-ros-export-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    for name in ["ros-equidistant", "ros-plumb_bob"] {
        let src = fixtures().join(name);
        let rig = read(&[src.join("left.yaml"), src.join("right.yaml")]).rig;
        let out = dir.join(name);
        let (files, notes) = interop::write(&rig, Format::Ros, &out, &Default::default()).unwrap();
        assert!(notes.is_empty(), "{notes:?}");
        assert_eq!(files, vec![out.join("left.yaml"), out.join("right.yaml")]);
        let (l, r) = (info(&files[0]), info(&files[1]));
        // the numbers as a YAML reader sees them
        for (i, cam) in [(&l, &rig.left), (&r, &rig.right)] {
            assert_eq!(i.size, cam.image_size);
            assert_eq!(i.k, vec![cam.cx, 0.0, cam.xh, 0.0, cam.cy, cam.yh, 0.0, 0.0, 1.0], "{name}");
            let d = cam.distortion;
            let want = if name == "ros-equidistant" {
                vec![d.k1, d.k2, d.k3, d.k4]
            } else {
                vec![d.k1, d.k2, d.p1, d.p2, d.k3]
            };
            assert_eq!(i.d, want, "{name}");
            assert_eq!(i.model, if name == "ros-equidistant" { "equidistant" } else { "plumb_bob" });
        }
        assert_eq!(l.p[3], 0.0);
        // common rows: a point's rectified row is the same in both cameras, its disparity f′B/Z
        let (r1, r2) = (mat3_rows(&l.r), mat3_rows(&r.r));
        let (f, cy) = (l.p[0], l.p[6]);
        let b_m = -r.p[3] / r.p[0];
        assert!((b_m * 1000.0 - rig.baseline()).abs() < 1e-9, "{name}: baseline {b_m} m");
        let mut worst = 0f64;
        for k in 0..50 {
            let x_l = DVec3::new(-900.0 + 37.0 * k as f64, -500.0 + 19.0 * k as f64, 1500.0 + 40.0 * k as f64);
            let x_r = rig.relative.rotation * (x_l - rig.relative.translation);
            let (a, c) = (r1 * x_l, r2 * x_r);
            let (row_l, row_r) = (f * a.y / a.z + cy, r.p[5] * c.y / c.z + r.p[6]);
            let disparity = (f * a.x / a.z + l.p[2]) - (r.p[0] * c.x / c.z + r.p[2]);
            worst = worst.max((row_l - row_r).abs());
            assert!((disparity - f * b_m * 1000.0 / a.z).abs() < 1e-6, "{name}: disparity {disparity}");
        }
        eprintln!("{name}: --to ros rows agree within {worst:.1e} px, baseline {:.3} mm", b_m * 1000.0);
        assert!(worst < 1e-9, "{name}: rows differ by {worst} px");
        // and back: the same rig
        let back = interop::read(&files, &ReadOptions::default()).unwrap().rig;
        let dr =
            (back.relative.rotation - rig.relative.rotation).to_cols_array().iter().fold(0f64, |m, v| m.max(v.abs()));
        let dt = (back.relative.translation - rig.relative.translation).length();
        assert!(dr < 1e-12 && dt < 1e-9, "{name}: round trip {dr:e} / {dt:e} mm");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_fisheye-stereo"))
}

#[test]
fn bad_variants_of_real_writers_name_file_and_key_and_write_nothing() {
    let dir = std::env::temp_dir().join(format!("fisheye-bad-writers-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let f = fixtures();
    let text = |p: &str| std::fs::read_to_string(f.join(p)).unwrap();
    let put = |name: &str, t: String| {
        let p = dir.join(name);
        std::fs::write(&p, t).unwrap();
        p
    };
    let yml = text("python-fisheye.yml");
    let ros_l = text("ros-plumb_bob/left.yaml");
    let ros_r = text("ros-plumb_bob/right.yaml");
    let cases: Vec<(&str, Vec<PathBuf>, [&str; 2])> = vec![
        ("nd sizes", vec![put("sizes.yml", yml.replacen("sizes: [ 4 ]", "sizes: [ 5 ]", 1))], ["sizes.yml", "D1"]),
        (
            "nd sizes (XML)",
            vec![put(
                "sizes.xml",
                text("python-fisheye.xml").replacen("<sizes>\n    4</sizes>", "<sizes>\n    2 3</sizes>", 1),
            )],
            ["sizes.xml", "D1"],
        ),
        (
            "2×2 rectification",
            vec![
                put(
                    "l.yaml",
                    ros_l.replace(
                        "rectification_matrix:\n  rows: 3\n  cols: 3",
                        "rectification_matrix:\n  rows: 2\n  cols: 2",
                    ),
                ),
                put("r.yaml", ros_r.clone()),
            ],
            ["l.yaml", "rectification_matrix"],
        ),
        (
            "P2 without Tx",
            {
                let p = info(&f.join("ros-plumb_bob/right.yaml")).p;
                let tx = ros_r.lines().find(|l| l.contains(&format!("{:.5}", p[3]))).unwrap().to_string();
                let no_tx = tx.replace(&format!("{:.5}", p[3]), "0.");
                vec![put("l2.yaml", ros_l.clone()), put("r2.yaml", ros_r.replace(&tx, &no_tx))]
            },
            ["r2.yaml", "projection_matrix"],
        ),
        (
            "sizes differ",
            vec![put("l3.yaml", ros_l.clone()), put("r3.yaml", ros_r.replace("image_width: 960", "image_width: 1280"))],
            ["r3.yaml", "image_width"],
        ),
        ("extrinsics alone", vec![f.join("stereo-sample/extrinsics.yml")], ["extrinsics.yml", "K1"]),
    ];
    for (what, inputs, [file, key]) in cases {
        let out = dir.join(format!("{}.json", what.replace(' ', "-")));
        let o = bin()
            .arg("convert")
            .args(&inputs)
            .args(["--to", "calibration", "--units", "m", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        eprintln!("{what}: {}", err.trim());
        assert!(!o.status.success(), "{what}: accepted");
        assert!(err.contains(file) && err.contains(&format!("`{key}`")), "{what}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{what}: one line: {err}");
        assert!(!out.exists(), "{what}: wrote {}", out.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn pairs_of_files_are_one_calibration_given_twice() {
    let dir = std::env::temp_dir().join(format!("fisheye-pairs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let f = fixtures();
    // (the stereo sample's pair carries no image size: `rectify` and `stereo` take it from the
    // images, `convert` from --image-size)
    for (name, files) in [
        ("ros-equidistant", [f.join("ros-equidistant/left.yaml"), f.join("ros-equidistant/right.yaml")]),
        ("ros-plumb_bob", [f.join("ros-plumb_bob/left.yaml"), f.join("ros-plumb_bob/right.yaml")]),
    ] {
        let out = dir.join(format!("{name}.json"));
        let o = bin()
            .arg("virtual")
            .arg("--calibration")
            .arg(&files[0])
            .arg("--calibration")
            .arg(&files[1])
            .args(["--units", "m", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{name}: {err}");
        let rect = VirtualStereo::load(&out).unwrap();
        assert!((rect.baseline - 109.905).abs() < 1e-3, "{name}: baseline {}", rect.baseline);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
