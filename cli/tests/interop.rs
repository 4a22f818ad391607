//! Other tools' files (INTEROP.md): round trips calibration@1 → format → calibration@1 exact
//! to 1e-12, projections equal to OpenCV's own (values from cv2 5.1, benches/opencv_interop.py),
//! the source's real OpenCV file, and bad files of each tool named by file and key.

// The reference values are the tools' printouts, digit for digit.
#![allow(clippy::excessive_precision)]

#[path = "../../tests/common/mod.rs"]
mod common;

use fisheye_stereo::interop::{self, Format, ReadOptions, Units};
use fisheye_stereo::{Camera, Distortion, ProjectionModel, RelativeOrientation, StereoRig};
use glam::{DVec2, DVec3};
use std::path::{Path, PathBuf};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fisheye-stereo-interop-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn rig_of(left: Camera, right: Camera) -> StereoRig {
    StereoRig::new(
        left,
        right,
        RelativeOrientation { rotation: common::rot_deg(0.7, -1.9, 0.4), translation: DVec3::new(109.9, 0.43, -1.2) },
    )
}

/// Kannala–Brandt, pinhole with radtan, stereographic without distortion.
fn rigs() -> Vec<(&'static str, StereoRig)> {
    let kb = |k: [f64; 4], f: f64, c: [f64; 2]| {
        let d = Distortion { k1: k[0], k2: k[1], k3: k[2], k4: k[3], ..Distortion::NONE };
        Camera::new(ProjectionModel::Equidistant, [960, 600], f, f * 0.998, c[0], c[1], d)
    };
    let pin =
        |d: Distortion, f: f64| Camera::new(ProjectionModel::Perspective, [1280, 960], f, f * 1.001, 641.7, 478.2, d);
    let stereo =
        |f: f64| Camera::new(ProjectionModel::Stereographic, [1280, 960], f, f, 630.2, 470.9, Distortion::NONE);
    vec![
        (
            "kannala-brandt",
            rig_of(
                kb([0.0128, 0.0027, -0.0059, 0.0013], 227.5, [472.4, 307.4]),
                kb([0.02, -0.0155, 0.02, -0.0098], 226.9, [477.8, 296.2]),
            ),
        ),
        (
            "pinhole radtan",
            rig_of(
                pin(Distortion { k1: -0.28, k2: 0.07, k3: 0.0, k4: 0.0, p1: 2e-4, p2: -1.5e-4 }, 702.0),
                pin(Distortion { k1: -0.27, k2: 0.065, k3: 0.0, k4: 0.0, p1: -1e-4, p2: 3e-4 }, 699.0),
            ),
        ),
        ("stereographic", rig_of(stereo(600.0), stereo(603.0))),
        ("ucm", {
            let u = ProjectionModel::Ucm.sample_cameras();
            rig_of(u[1], Camera { cx: u[1].cx * 1.01, ..u[1] }.with_shape([1.55, 0.0]))
        }),
        ("eucm", {
            let e = ProjectionModel::Eucm.sample_cameras()[0];
            rig_of(e, e.with_shape([0.62, 1.05]))
        }),
        ("ds", {
            let d = ProjectionModel::Ds.sample_cameras()[0];
            rig_of(d, Camera { xh: d.xh + 4.0, ..d }.with_shape([-0.21, 0.58]))
        }),
    ]
}

fn assert_same(a: &StereoRig, b: &StereoRig, what: &str) {
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(y.abs()).max(1e-300) || x == y;
    for (ca, cb) in [(&a.left, &b.left), (&a.right, &b.right)] {
        assert_eq!(ca.model, cb.model, "{what}");
        assert_eq!(ca.image_size, cb.image_size, "{what}");
        for (i, (x, y)) in ca.intrinsics().iter().zip(cb.intrinsics()).enumerate() {
            assert!(close(*x, y) || (x.abs() < 1e-15 && y.abs() < 1e-15), "{what}: intrinsic {i}: {x} vs {y}");
        }
    }
    let dr = (a.relative.rotation - b.relative.rotation).to_cols_array().iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(dr < 1e-12, "{what}: rotation differs by {dr:e}");
    let dt = (a.relative.translation - b.relative.translation).length() / a.relative.translation.length();
    assert!(dt < 1e-12, "{what}: translation differs by {dt:e} relative");
}

/// Which formats each test rig has an exact counterpart in.
fn formats_for(name: &str) -> Vec<Format> {
    match name {
        "kannala-brandt" => vec![Format::OpenCv, Format::Kalibr, Format::Basalt, Format::Ros],
        "pinhole radtan" => vec![Format::OpenCv, Format::Kalibr, Format::Mrcal, Format::Ros],
        "ucm" => vec![Format::Kalibr],
        "eucm" | "ds" => vec![Format::Kalibr, Format::Basalt],
        _ => vec![Format::Mrcal],
    }
}

#[test]
fn every_format_round_trips_exactly() {
    let dir = scratch("roundtrip");
    for (name, rig) in rigs() {
        for format in formats_for(name) {
            let out = dir.join(format!("{}-{}", name.replace(' ', "-"), format.name()));
            let files = interop::write(
                &rig,
                format,
                &out,
                &interop::WriteOptions { units: Units::M, overwrite: false, ..Default::default() },
            )
            .map(|w| w.0)
            .unwrap();
            let back = interop::read(&files, &ReadOptions::default()).unwrap();
            assert_eq!(back.format, format, "{name}: detected as {:?}", back.format);
            assert!(back.notes.is_empty(), "{name} {format:?}: {:?}", back.notes);
            assert_same(&rig, &back.rig, &format!("{name} via {}", format.name()));
            eprintln!("{name:>15} → {:<7} → calibration@1: exact to 1e-12 ({} file(s))", format.name(), files.len());
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

// cv2 5.1.0 (benches/opencv_interop.py on the file `convert mystereocalib.yml --units m
// --image-size 960x600 --to calibration` then `--to opencv` writes): cv2.fisheye.projectPoints
// of the rays below, for both cameras of the source's real calibration.
const RAYS: [[f64; 3]; 6] =
    [[0.0, 0.0, 1.0], [0.3, -0.2, 1.0], [-0.9, 0.4, 0.8], [1.5, 1.1, 0.6], [-2.0, -0.7, 0.5], [0.05, 3.0, 0.4]];
const CV2_LEFT: [[f64; 2]; 6] = [
    [472.386575423776, 307.398340160886],
    [537.995173065786, 263.751985506227],
    [285.905740614128, 390.103035835174],
    [706.011753612601, 478.360325707946],
    [181.742383270549, 205.888492806980],
    [477.888836854998, 636.834261998652],
];
const CV2_RIGHT: [[f64; 2]; 6] = [
    [477.804219170845, 296.157885506212],
    [543.268284742682, 252.679627639148],
    [291.321950448283, 378.726585309487],
    [710.614344336819, 466.241983161498],
    [190.921590572119, 196.127321909346],
    [483.096437412795, 612.494465983075],
];

fn real_file() -> Option<PathBuf> {
    let p =
        PathBuf::from(std::env::var_os("FISHEYE_DATA")?).join("sourishg-fisheye-stereo/reference/mystereocalib.yml");
    p.exists().then_some(p)
}

#[test]
fn the_real_opencv_file_converts_and_projects_as_opencv_does() {
    let Some(path) = real_file() else {
        eprintln!("FISHEYE_DATA not set (or no sourishg-fisheye-stereo in it): the real OpenCV file NOT tested");
        return;
    };
    // no image size in the file: refused by name, then given
    let e = interop::read(std::slice::from_ref(&path), &ReadOptions { units: Some(Units::M), ..Default::default() })
        .unwrap_err();
    assert!(e.to_string().contains("image_width") && e.to_string().contains("option `image_size`"), "{e}");
    let options = ReadOptions { units: Some(Units::M), image_size: Some([960, 600]), ..Default::default() };
    let imported = interop::read(std::slice::from_ref(&path), &options).unwrap();
    assert_eq!(imported.format, Format::OpenCv);
    let rig = imported.rig;
    assert!((rig.baseline() - 109.961).abs() < 1e-3, "baseline {} mm", rig.baseline());
    let mut worst = 0f64;
    for (cam, expected) in [(&rig.left, &CV2_LEFT), (&rig.right, &CV2_RIGHT)] {
        for (ray, cv) in RAYS.iter().zip(expected.iter()) {
            let p = cam.project(DVec3::from_array(*ray));
            // the right polynomial folds at 86.6°: cv2 projects the 84° ray, which is inside
            let Some(p) = p else { panic!("{ray:?} has no image") };
            worst = worst.max((p - DVec2::new(cv[0], cv[1])).length());
        }
    }
    eprintln!("real OpenCV calibration: max |ours − cv2.fisheye.projectPoints| = {worst:.2e} px over 12 rays");
    assert!(worst < 1e-6, "{worst} px");
    // without --units a baseline below one unit is noted
    let notes =
        interop::read(&[path], &ReadOptions { image_size: Some([960, 600]), ..Default::default() }).unwrap().notes;
    assert!(notes.iter().any(|n| n.contains("option `units` m")), "{notes:?}");
}

/// `text` with its first line that starts with `prefix` replaced by `line`.
fn first_line_replaced(text: &str, prefix: &str, line: &str) -> String {
    let mut done = false;
    text.lines()
        .map(|l| {
            if !done && l.starts_with(prefix) {
                done = true;
                line.to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_fisheye-stereo"))
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn bad_files_of_each_tool_name_file_and_key_and_write_nothing() {
    let dir = scratch("bad");
    let (_, kb) = rigs().remove(0);
    let (_, pin) = rigs().remove(1);
    let text = |rig: &StereoRig, f: Format| {
        let out = dir.join(format!("valid-{}", f.name()));
        let files = interop::write(
            rig,
            f,
            &out,
            &interop::WriteOptions { units: Units::Mm, overwrite: true, ..Default::default() },
        )
        .map(|w| w.0)
        .unwrap();
        std::fs::read_to_string(&files[0]).unwrap()
    };
    let ocv = text(&kb, Format::OpenCv);
    let kalibr = text(&kb, Format::Kalibr);
    let basalt = text(&kb, Format::Basalt);
    let mrcal_l = text(&pin, Format::Mrcal);
    let mrcal_r = std::fs::read_to_string(dir.join("valid-mrcal/right.cameramodel")).unwrap();
    let cases: Vec<(&str, Vec<PathBuf>, Vec<&str>)> = vec![
        (
            "OpenCV without D2",
            vec![write(&dir, "no-d2.yml", &ocv.replace("D2:", "X2:"))],
            vec!["no-d2.yml", "D2", "missing"],
        ),
        (
            "OpenCV K of wrong shape",
            vec![write(&dir, "k-shape.yml", &ocv.replacen("rows: 3\n   cols: 3", "rows: 2\n   cols: 3", 1))],
            vec!["k-shape.yml", "K1"],
        ),
        (
            "OpenCV skewed K",
            vec![write(
                &dir,
                "skew.yml",
                &ocv.replacen(
                    "data: [ 2.2750000000000000e+2, 0.0000000000000000e+0",
                    "data: [ 2.2750000000000000e+2, 1.5000000000000000e+0",
                    1,
                ),
            )],
            vec!["skew.yml", "K1", "skew"],
        ),
        (
            "OpenCV NaN",
            vec![write(&dir, "nan.yml", &ocv.replacen("data: [ 1.2800000000000001e-2", "data: [ .nan", 1))],
            vec!["nan.yml", "D1"],
        ),
        (
            "OpenCV rational model",
            vec![write(
                &dir,
                "d8.yml",
                &ocv.replacen(
                    "cols: 4\n   dt: d\n   data: [ ",
                    "cols: 8\n   dt: d\n   data: [ 0.0, 0.0, 0.0, 0.0, ",
                    1,
                ),
            )],
            vec!["d8.yml", "D1", "rational", "--max-refit-error"],
        ),
        (
            "Kalibr unknown camera_model",
            vec![write(&dir, "fov.yaml", &kalibr.replacen("camera_model: pinhole", "camera_model: fov", 1))],
            vec!["fov.yaml", "cam0.camera_model", "fov"],
        ),
        (
            "Kalibr omni with equidistant distortion",
            vec![write(
                &dir,
                "omni.yaml",
                &first_line_replaced(
                    &kalibr.replacen("camera_model: pinhole", "camera_model: omni", 1),
                    "  intrinsics:",
                    "  intrinsics: [1.0, 300.0, 300.0, 640.0, 480.0]",
                ),
            )],
            vec!["omni.yaml", "cam0.distortion_model"],
        ),
        (
            "Kalibr chain of one camera",
            vec![write(&dir, "one.yaml", kalibr.split("cam1:").next().unwrap())],
            vec!["one.yaml", "cam1"],
        ),
        (
            "Kalibr intrinsics of three numbers",
            vec![write(
                &dir,
                "i3.yaml",
                &first_line_replaced(&kalibr, "  intrinsics:", "  intrinsics: [1.0, 2.0, 3.0]"),
            )],
            vec!["i3.yaml", "cam0.intrinsics"],
        ),
        (
            "Kalibr T not a rotation",
            vec![write(&dir, "t.yaml", &kalibr.replacen("  - [9.", "  - [7.", 1))],
            vec!["t.yaml", "cam1.T_cn_cnm1"],
        ),
        (
            "basalt unknown camera_type",
            vec![write(&dir, "type.json", &basalt.replacen("\"kb4\"", "\"fov\"", 1))],
            vec!["type.json", "value0.intrinsics[0].camera_type"],
        ),
        (
            "basalt ds without xi",
            vec![write(&dir, "ds.json", &basalt.replacen("\"kb4\"", "\"ds\"", 1))],
            vec!["ds.json", "value0.intrinsics[0].intrinsics.xi", "missing"],
        ),
        (
            "basalt without k3",
            vec![write(&dir, "k3.json", &basalt.replacen("\"k3\"", "\"kk\"", 1))],
            vec!["k3.json", "value0.intrinsics[0].intrinsics.k3"],
        ),
        (
            "basalt one camera",
            vec![write(&dir, "one.json", &{
                let mut v: serde_json::Value = serde_json::from_str(&basalt).unwrap();
                v["value0"]["intrinsics"].as_array_mut().unwrap().pop();
                v.to_string()
            })],
            vec!["one.json", "value0.intrinsics"],
        ),
        (
            "mrcal unknown lensmodel",
            vec![
                write(
                    &dir,
                    "l.cameramodel",
                    &mrcal_l.replace(
                        "LENSMODEL_OPENCV5",
                        "LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=16_Ny=12_fov_x_deg=100",
                    ),
                ),
                write(&dir, "r.cameramodel", &mrcal_r),
            ],
            vec!["l.cameramodel", "lensmodel", "no counterpart"],
        ),
        (
            "mrcal files of different sizes",
            vec![
                write(&dir, "l2.cameramodel", &mrcal_l),
                write(
                    &dir,
                    "r2.cameramodel",
                    &mrcal_r.replace("'imagersize': [ 1280, 960 ]", "'imagersize': [ 640, 480 ]"),
                ),
            ],
            vec!["r2.cameramodel", "imagersize"],
        ),
        (
            "mrcal without its right file",
            vec![write(&dir, "l3.cameramodel", &mrcal_l)],
            vec!["l3.cameramodel", "right"],
        ),
        (
            "mrcal broken literal",
            vec![
                write(&dir, "l4.cameramodel", &mrcal_l.replace("'intrinsics': [", "'intrinsics': [[")),
                write(&dir, "r4.cameramodel", &mrcal_r),
            ],
            vec!["l4.cameramodel"],
        ),
        ("unknown format", vec![write(&dir, "what.txt", "hello: world\n")], vec!["what.txt", "known format"]),
    ];
    for (what, inputs, needles) in cases {
        let out = dir.join("out.json");
        let _ = std::fs::remove_file(&out);
        let o = bin().arg("convert").args(&inputs).args(["--to", "calibration", "--out"]).arg(&out).output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error:")).collect();
        eprintln!("{what:<36} → {}", errors.first().unwrap_or(&"(none)"));
        assert_eq!(o.status.code(), Some(1), "{what}: {stderr}");
        assert_eq!(errors.len(), 1, "{what}: {stderr}");
        for n in needles {
            assert!(errors[0].contains(n), "{what}: `{n}` not in {}", errors[0]);
        }
        assert!(!out.exists(), "{what}: wrote {}", out.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn rectify_takes_a_kalibr_file_directly() {
    // Kannala–Brandt (pinhole-equi) and the double sphere (ds), on the GPU kernels' backend
    // too where there is an adapter
    for (index, backend) in [(0, "cpu"), (5, "gpu")] {
        rectify_through_kalibr(index, backend);
    }
}

fn rectify_through_kalibr(index: usize, backend: &str) {
    let dir = scratch(&format!("rectify-{index}"));
    let (_, rig) = rigs().remove(index);
    let files = interop::write(
        &rig,
        Format::Kalibr,
        &dir.join("camchain.yaml"),
        &interop::WriteOptions { units: Units::Mm, overwrite: false, ..Default::default() },
    )
    .map(|w| w.0)
    .unwrap();
    let small = StereoRig { left: rig.left.binned(3), right: rig.right.binned(3), ..rig.clone() };
    let [l, r] = fisheye_stereo::testbench::room::Room::default().render_pair(&small);
    // the camchain holds the full-size rig; write the binned one to match the images
    let files_small = interop::write(
        &small,
        Format::Kalibr,
        &dir.join("camchain-small.yaml"),
        &interop::WriteOptions { units: Units::Mm, overwrite: false, ..Default::default() },
    )
    .map(|w| w.0)
    .unwrap();
    l.save_png(&dir.join("l.png"), false).unwrap();
    r.save_png(&dir.join("r.png"), false).unwrap();
    let o = bin()
        .args(["rectify", "--calibration"])
        .arg(&files_small[0])
        .args(["--backend", backend, "--left"])
        .arg(dir.join("l.png"))
        .arg("--right")
        .arg(dir.join("r.png"))
        .arg("--out")
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // the maps equal those of the rig itself (the file's projection is the rig's, exactly)
    let rect = fisheye_stereo::VirtualStereo::load(&dir.join("out/rectification.json")).unwrap();
    let want = fisheye_stereo::rectify::cpu::rectify_map(&small.left, &rect, fisheye_stereo::Side::Left);
    let bytes = std::fs::read(dir.join("out/left_map_x.pfm")).unwrap();
    let got = fisheye_stereo::io::pfm::decode(&bytes, "left_map_x.pfm").unwrap();
    let mut worst = 0f32;
    for y in 0..rect.size[1] {
        for x in 0..rect.size[0] {
            let w = want.get(x, y).map_or(-1.0, |p| p[0]);
            worst = worst.max((w - got.get(x, y)).abs());
        }
    }
    assert!(worst < 1e-3, "maps differ by {worst} px");
    assert!(files[0].exists());
    let _ = std::fs::remove_dir_all(&dir);
}

// mrcal 2.2 (benches/mrcal_interop.py write tests/fixtures/mrcal): mrcal.project of these rays
// through the fixture models, which mrcal wrote; the files `convert --to mrcal` writes from
// them were read back by mrcal with the same projections (benches/mrcal_interop.py read).
const MRCAL_RAYS: [[f64; 3]; 5] =
    [[0.0, 0.0, 1.0], [0.3, -0.2, 1.0], [-0.9, 0.4, 0.8], [0.5, 0.45, 0.6], [-0.7, -0.2, 0.5]];
const OPENCV5_LEFT: [[f64; 2]; 5] = [
    [640.300000000000, 479.100000000000],
    [843.279197954500, 343.657465952800],
    [75.004170403385, 730.758971830750],
    [1078.896225773380, 874.486655184663],
    [5.592775696000, 297.913644774400],
];
const OPENCV5_RIGHT: [[f64; 2]; 5] = [
    [642.900000000000, 481.500000000000],
    [845.550944413320, 346.234283824800],
    [72.555217094192, 735.348682571411],
    [1085.497834743951, 880.026510552903],
    [-5.561855283840, 295.711119110400],
];
const STEREOGRAPHIC_LEFT: [[f64; 2]; 5] = [
    [639.500000000000, 479.500000000000],
    [732.567689265425, 417.164037294095],
    [361.085498628977, 603.819808598311],
    [852.636137098606, 672.221691467130],
    [315.607760733042, 386.525575960422],
];
const STEREOGRAPHIC_RIGHT: [[f64; 2]; 5] = [
    [641.200000000000, 477.800000000000],
    [733.889601777784, 415.774262924980],
    [363.916557540797, 601.501109706375],
    [853.470271541643, 669.562578850186],
    [318.623572955064, 385.288279159375],
];

#[test]
fn mrcal_models_project_as_mrcal_does() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/mrcal");
    for (name, want) in
        [("opencv5", [OPENCV5_LEFT, OPENCV5_RIGHT]), ("stereographic", [STEREOGRAPHIC_LEFT, STEREOGRAPHIC_RIGHT])]
    {
        let files =
            [fixtures.join(format!("{name}-left.cameramodel")), fixtures.join(format!("{name}-right.cameramodel"))];
        let rig = interop::read(&files, &ReadOptions::default()).unwrap().rig;
        let mut worst = 0f64;
        for (cam, expected) in [(&rig.left, &want[0]), (&rig.right, &want[1])] {
            for (ray, m) in MRCAL_RAYS.iter().zip(expected.iter()) {
                let p = cam.project(DVec3::from_array(*ray)).unwrap();
                worst = worst.max((p - DVec2::new(m[0], m[1])).length());
            }
        }
        // the pair's extrinsics: right rt_cam_ref = (0.011, −0.032, 0.007 | −0.1202, 0.0011, 0.0023 m)
        let r = fisheye_stereo::calib::exp_so3(DVec3::new(0.011, -0.032, 0.007));
        let t = -(r.transpose() * DVec3::new(-0.1202, 0.0011, 0.0023)) * 1000.0;
        assert!((rig.relative.rotation - r).to_cols_array().iter().all(|v| v.abs() < 1e-14));
        assert!((rig.relative.translation - t).length() < 1e-12);
        eprintln!("mrcal {name}: max |ours − mrcal.project| = {worst:.2e} px over 10 rays");
        assert!(worst < 1e-6, "{name}: {worst} px");
        // and back to mrcal: the same text numbers (mrcal read these files in the script)
        let dir = scratch(&format!("mrcal-{name}"));
        let written = interop::write(
            &rig,
            Format::Mrcal,
            &dir.join("out"),
            &interop::WriteOptions { units: Units::Mm, overwrite: false, ..Default::default() },
        )
        .map(|w| w.0)
        .unwrap();
        let again = interop::read(&written, &ReadOptions::default()).unwrap().rig;
        assert_same(&rig, &again, name);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn opencv_xml_written_by_cv2_reads() {
    // tests/fixtures/opencv/stereo-fisheye.xml: written by cv2 5.1's FileStorage (K1 D1 K2 D2,
    // R = Rodrigues(0.01, −0.02, 0.005), T in mm, image size, and an R1 that is ignored)
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/opencv/stereo-fisheye.xml");
    let imported = interop::read(&[path], &ReadOptions::default()).unwrap();
    assert_eq!(imported.format, Format::OpenCv);
    let rig = imported.rig;
    assert_eq!(rig.left.model, ProjectionModel::Equidistant);
    assert_eq!([rig.left.cx, rig.left.cy, rig.left.xh, rig.left.yh], [300.5, 301.0, 640.25, 480.75]);
    assert_eq!(rig.right.distortion.to_array(), [0.011, -0.0021, 0.00031, -0.000041, 0.0, 0.0]);
    assert_eq!(rig.left.image_size, [1280, 960]);
    let r = fisheye_stereo::calib::exp_so3(DVec3::new(0.01, -0.02, 0.005));
    assert!((rig.relative.rotation - r).to_cols_array().iter().all(|v| v.abs() < 1e-15));
    let t = -(r.transpose() * DVec3::new(-120.0, 0.5, 1.25));
    assert!((rig.relative.translation - t).length() < 1e-12);
}

/// Largest pixel difference between two cameras over directions that land in `a`'s frame.
fn max_difference(a: &Camera, b: &dyn Fn(DVec3) -> Option<DVec2>, max_angle: f64) -> (f64, usize) {
    let mut rng = fisheye_stereo::testbench::synth::Rng::new(5);
    let (mut worst, mut n) = (0f64, 0);
    for _ in 0..20_000 {
        let phi = max_angle * rng.uniform().sqrt();
        let al = rng.range(0.0, std::f64::consts::TAU);
        let ray = DVec3::new(phi.sin() * al.cos(), phi.sin() * al.sin(), phi.cos());
        let Some(p) = a.project(ray).filter(|p| a.contains(*p)) else { continue };
        let q = b(ray).expect("the refit images every direction the source does in the frame");
        worst = worst.max((p - q).length());
        n += 1;
    }
    (worst, n)
}

#[test]
fn models_without_an_exact_counterpart_are_refitted_within_the_tolerance_or_refused() {
    let dir = scratch("refit");
    // an equisolid 200° rig has no exact counterpart in OpenCV: refitted as Kannala–Brandt
    let eq = ProjectionModel::Equisolid.sample_cameras()[0];
    let rig = rig_of(eq, Camera { cx: eq.cx * 1.01, ..eq });
    let options = interop::WriteOptions { units: Units::Mm, overwrite: false, ..Default::default() };
    let (files, notes) = interop::write(&rig, Format::OpenCv, &dir.join("eq.yml"), &options).unwrap();
    eprintln!("{notes:#?}");
    assert_eq!(notes.len(), 2, "both cameras refitted: {notes:?}");
    assert!(notes[0].contains("RMS") && notes[0].contains("max"), "{notes:?}");
    let back = interop::read(&files, &ReadOptions::default()).unwrap().rig;
    assert_eq!(back.left.model, ProjectionModel::Equidistant);
    // independent of the refit's own numbers: the written file against the source
    let (worst, n) = max_difference(&rig.left, &|r| back.left.project(r), rig.left.max_angle);
    eprintln!("equisolid → cv::fisheye: max {worst:.2e} px over {n} random directions in the frame");
    assert!(n > 2_000 && worst <= 0.05, "{worst} px");
    // a 200° Kannala–Brandt lens has no pinhole counterpart in mrcal: refused with both numbers
    let (_, kb) = rigs().remove(0);
    let wide = rig_of(
        Camera::new(ProjectionModel::Equidistant, [1280, 960], 270.0, 270.0, 640.0, 480.0, kb.left.distortion),
        Camera::new(ProjectionModel::Equidistant, [1280, 960], 271.0, 270.5, 641.0, 479.0, kb.right.distortion),
    );
    let e = interop::write(&wide, Format::Mrcal, &dir.join("mr"), &options).unwrap_err().to_string();
    assert!(e.contains("max_refit_error") && e.contains("RMS") && e.contains("tolerance"), "{e}");
    assert!(!dir.join("mr").exists());
    // OpenCV's rational model (D of 8) is read as its nearest pinhole + k1..k4 p1 p2
    let d8 = [0.12, 0.015, 2e-4, -1e-4, 0.001, 0.1, 0.012, 0.0008];
    let mut yml = interop::write(&rigs()[1].1, Format::OpenCv, &dir.join("pin.yml"), &options).map(|w| w.0).unwrap();
    let text = std::fs::read_to_string(&yml[0]).unwrap();
    let d_line = |k: &str| {
        format!(
            "{k}: !!opencv-matrix\n   rows: 1\n   cols: 8\n   dt: d\n   data: [ {} ]\n",
            d8.map(|v| format!("{v:e}")).join(", ")
        )
    };
    let mut out = String::new();
    let mut skip = 0;
    for line in text.lines() {
        if skip > 0 {
            skip -= 1;
            continue;
        }
        if line.starts_with("D1:") || line.starts_with("D2:") {
            out.push_str(&d_line(&line[..2]));
            skip = 4;
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    std::fs::write(dir.join("rational.yml"), out).unwrap();
    yml[0] = dir.join("rational.yml");
    let imported = interop::read(&yml, &ReadOptions::default()).unwrap();
    eprintln!("{:#?}", imported.notes);
    assert!(imported.notes.iter().any(|n| n.contains("rational") && n.contains("RMS")), "{:?}", imported.notes);
    let k = &rigs()[1].1.left;
    let rational = |r: DVec3| interop::refit::rational_project([k.cx, k.cy], [k.xh, k.yh], d8, r);
    let (worst, n) = max_difference(&imported.rig.left, &rational, 80f64.to_radians());
    eprintln!("OpenCV rational → pinhole k1..k4: max {worst:.2e} px over {n} random directions in the frame");
    assert!(n > 5_000 && worst <= 0.05, "{worst} px");
    let _ = std::fs::remove_dir_all(&dir);
}

// mrcal 2.2, LENSMODEL_OPENCV8 (rational) fixtures: mrcal.project of MRCAL_RAYS (the first two
// land in the frame)
const OPENCV8_LEFT: [[f64; 2]; 2] = [[640.300000000000, 479.100000000000], [850.961348574610, 338.530914427869]];
const OPENCV8_RIGHT: [[f64; 2]; 2] = [[642.900000000000, 481.500000000000], [852.817209762863, 341.383861746463]];

#[test]
fn mrcal_opencv8_is_refitted_within_the_tolerance() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/mrcal");
    let files = [fixtures.join("opencv8-left.cameramodel"), fixtures.join("opencv8-right.cameramodel")];
    let rig = interop::read(&files, &ReadOptions::default()).unwrap().rig;
    assert_eq!(rig.left.model, ProjectionModel::Perspective);
    let mut worst = 0f64;
    for (cam, want) in [(&rig.left, &OPENCV8_LEFT), (&rig.right, &OPENCV8_RIGHT)] {
        for (ray, m) in MRCAL_RAYS.iter().zip(want.iter()) {
            worst = worst.max((cam.project(DVec3::from_array(*ray)).unwrap() - DVec2::new(m[0], m[1])).length());
        }
    }
    eprintln!("mrcal OPENCV8 refitted: max |ours − mrcal.project| = {worst:.2e} px");
    assert!(worst <= 0.05, "{worst} px");
}

/// The double sphere projection written from INTEROP.md, independent of the library's.
fn ds_pixel(f: [f64; 2], c: [f64; 2], xi: f64, alpha: f64, p: DVec3) -> DVec2 {
    let d = p.length();
    let k = xi * d + p.z;
    let d2 = (p.x * p.x + p.y * p.y + k * k).sqrt();
    let n = alpha * d2 + (1.0 - alpha) * k;
    DVec2::new(f[0] * p.x / n + c[0], f[1] * p.y / n + c[1])
}

#[test]
fn basalts_real_double_sphere_file_reads() {
    // tests/fixtures/basalt/euroc_ds_calib.json: the numbers of basalt's own EuRoC calibration
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/basalt/euroc_ds_calib.json");
    let imported = interop::read(&[path], &ReadOptions::default()).unwrap();
    assert_eq!(imported.format, Format::Basalt);
    let rig = imported.rig;
    assert_eq!((rig.left.model, rig.left.shape), (ProjectionModel::Ds, [-0.2409573942178872, 0.566996899163044]));
    // the EuRoC stereo baseline is about 11 cm
    assert!((rig.baseline() - 110.0).abs() < 2.0, "baseline {} mm", rig.baseline());
    let (f, c) = ([349.7560023050409, 348.72454229977037], [365.89440762590149, 249.32995565708704]);
    let mut worst = 0f64;
    for ray in
        [DVec3::new(0.0, 0.0, 1.0), DVec3::new(0.4, -0.3, 1.0), DVec3::new(-1.2, 0.5, 0.4), DVec3::new(0.9, 0.8, -0.1)]
    {
        let want = ds_pixel(f, c, rig.left.shape[0], rig.left.shape[1], ray);
        let got = rig.left.project(ray).unwrap();
        worst = worst.max((got - want).length());
        // and back
        let back = rig.left.unproject(got).unwrap();
        assert!((back - ray.normalize()).length() < 1e-9, "{ray}: {back}");
    }
    eprintln!("basalt's EuRoC double sphere: max |ours − INTEROP.md's formula| = {worst:.2e} px");
    assert!(worst < 1e-9);
}

#[test]
fn calibration_at_1_is_written_for_every_camera_even_one_no_other_tool_has() {
    // equisolid with decentering has no counterpart in any other tool: `convert --to
    // calibration` must write it as it is (it reached an unreachable!() before)
    let d = Distortion { k1: 0.01, k2: -0.002, p1: 3e-4, p2: -1e-4, ..Distortion::NONE };
    let odd = Camera::new(ProjectionModel::Equisolid, [1280, 960], 402.0, 401.0, 640.5, 479.0, d);
    let mut all = rigs();
    all.push(("equisolid radtan", rig_of(odd, odd)));
    let dir = scratch("calibration-at-1");
    for (name, rig) in all {
        let path = dir.join(format!("{}.json", name.replace(' ', "-")));
        let (files, notes) =
            interop::write(&rig, Format::Calibration, &path, &interop::WriteOptions::default()).unwrap();
        assert_eq!(files, vec![path.clone()], "{name}");
        assert!(notes.is_empty(), "{name}: {notes:?}");
        let back = interop::read(&[path], &ReadOptions::default()).unwrap().rig;
        assert_same(&rig, &back, name);
    }
}
