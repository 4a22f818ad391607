//! The command line end to end: rectify writes what FORMATS.md says, matches the CPU
//! twin, never overwrites without --force, and bad input gives one clear error.

#[path = "../../tests/common/mod.rs"]
mod common;

use fisheye_stereo::io::pfm;
use fisheye_stereo::rectify::cpu;
use fisheye_stereo::testbench::room::Room;
use fisheye_stereo::{Image8, ProjectionModel, Side, StereoRig, VirtualStereo};
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fisheye-stereo"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fisheye-stereo-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A small rig, its calibration file and a rendered pair on disk.
fn inputs(dir: &Path) -> StereoRig {
    let mut rig = common::sample_rig(ProjectionModel::Equidistant);
    for cam in [&mut rig.left, &mut rig.right] {
        // a quarter-size sensor keeps the test quick
        cam.image_size = [320, 240];
        cam.cx /= 4.0;
        cam.cy /= 4.0;
        cam.xh /= 4.0;
        cam.yh /= 4.0;
    }
    rig.save(&dir.join("cal.json"), false).unwrap();
    let [l, r] = Room::default().render_pair(&rig);
    l.save_png(&dir.join("l.png"), false).unwrap();
    r.save_png(&dir.join("r.png"), false).unwrap();
    rig
}

fn run(cmd: &mut Command) -> (bool, String, String) {
    let out = cmd.output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn rectify_writes_maps_images_and_rectification() {
    let dir = scratch("rectify");
    let rig = inputs(&dir);
    let out = dir.join("out");
    let args = |cmd: &mut Command| {
        cmd.args(["rectify", "--calibration"]).arg(dir.join("cal.json")).arg("--left").arg(dir.join("l.png"));
        cmd.arg("--right").arg(dir.join("r.png")).arg("--out").arg(&out).args(["--model", "epipolar-stereographic"]);
    };
    let mut cmd = bin();
    args(&mut cmd);
    let (ok, stdout, stderr) = run(&mut cmd);
    assert!(ok, "{stderr}");
    assert!(!stderr.contains("using the CPU backend"), "the GPU backend must not fall back in tests: {stderr}");
    // --backend auto: the CPU on a software adapter (lavapipe's llvmpipe), else the GPU by name
    let ctx = common::gpu();
    if ctx.adapter_info.device_type == wgpu::DeviceType::Cpu {
        assert!(stdout.contains(" via CPU;") && stderr.contains("backend: cpu"), "{stdout}\n{stderr}");
    } else {
        assert!(stdout.contains(&format!(" via {}", ctx.adapter_info.name)), "{stdout}");
    }
    let rect = VirtualStereo::load(&out.join("rectification.json")).unwrap();
    for side in Side::BOTH {
        let cam = rig.camera(side);
        let mx = pfm::decode(&std::fs::read(out.join(format!("{}_map_x.pfm", side.name()))).unwrap(), "x").unwrap();
        let my = pfm::decode(&std::fs::read(out.join(format!("{}_map_y.pfm", side.name()))).unwrap(), "y").unwrap();
        assert_eq!([mx.width, mx.height], rect.size);
        let mut valid = 0;
        for y in (0..rect.size[1]).step_by(7) {
            for x in (0..rect.size[0]).step_by(5) {
                let p = cpu::rectify_map_pixel(cam, &rect, side, glam::DVec2::new(x as f64, y as f64));
                let (gx, gy) = (mx.get(x, y), my.get(x, y));
                match p {
                    Some(p) => {
                        assert!((gx as f64 - p.x).abs() < 1e-3 && (gy as f64 - p.y).abs() < 1e-3);
                        valid += 1;
                    }
                    None => assert_eq!((gx, gy), (-1.0, -1.0)),
                }
            }
        }
        assert!(valid > 100);
        let img = Image8::load(&out.join(format!("{}.png", side.name()))).unwrap();
        assert_eq!((img.width, img.height, img.channels), (rect.size[0], rect.size[1], 3));
    }
    // Running again must not overwrite without --force, and must leave the files as they were.
    let before = std::fs::read(out.join("left.png")).unwrap();
    let mut cmd = bin();
    args(&mut cmd);
    let (ok, _, stderr) = run(&mut cmd);
    assert!(!ok && stderr.contains("exists already") && stderr.contains("--force"), "{stderr}");
    assert_eq!(before, std::fs::read(out.join("left.png")).unwrap());
    let mut cmd = bin();
    args(&mut cmd);
    cmd.arg("--force").args(["--backend", "cpu"]);
    let (ok, _, stderr) = run(&mut cmd);
    assert!(ok, "{stderr}");
    // --virtual uses the file exactly as given
    let mut cmd = bin();
    cmd.args(["rectify", "--calibration"])
        .arg(dir.join("cal.json"))
        .arg("--virtual")
        .arg(out.join("rectification.json"));
    cmd.arg("--left").arg(dir.join("l.png")).arg("--right").arg(dir.join("r.png")).arg("--out").arg(dir.join("out2"));
    let (ok, _, stderr) = run(&mut cmd);
    assert!(ok, "{stderr}");
    assert_eq!(VirtualStereo::load(&dir.join("out2/rectification.json")).unwrap(), rect);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_gives_one_clear_error() {
    let dir = scratch("bad");
    inputs(&dir);
    std::fs::write(dir.join("corrupt.png"), b"\x89PNG\r\n\x1a\nthis is not a png").unwrap();
    std::fs::write(dir.join("bad.json"), r#"{"format": "fisheye-stereo/calibration@1", "left": {}}"#).unwrap();
    Image8::new(100, 80, 3).save_png(&dir.join("small.png"), false).unwrap();
    let cases: [(&str, &str, &str, &str); 4] = [
        ("cal.json", "corrupt.png", "r.png", "corrupt.png"),
        ("bad.json", "l.png", "r.png", "key `left.model`"),
        ("cal.json", "small.png", "r.png", "100×80"),
        ("missing.json", "l.png", "r.png", "missing.json"),
    ];
    for (cal, l, r, expect) in cases {
        let mut cmd = bin();
        cmd.args(["rectify", "--calibration"]).arg(dir.join(cal)).arg("--left").arg(dir.join(l));
        cmd.arg("--right").arg(dir.join(r)).arg("--out").arg(dir.join("o"));
        let (ok, _, stderr) = run(&mut cmd);
        let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error:")).collect();
        assert!(!ok && errors.len() == 1 && errors[0].contains(expect), "{cal}/{l}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    assert!(!dir.join("o/left.png").exists(), "nothing written on error");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn help_teaches() {
    let (ok, stdout, _) = run(bin().args(["rectify", "--help"]));
    assert!(ok);
    for word in ["--calibration", "--virtual", "epipolar-equidistant", "cv2.remap", "Examples"] {
        assert!(stdout.contains(word), "rectify --help lacks {word}");
    }
}

#[test]
fn synth_then_calibrate() {
    let dir = scratch("calibrate");
    let obs = dir.join("obs.json");
    let (ok, _, stderr) = run(bin()
        .args(["synth", "--model", "equidistant", "--half-fov", "100", "--views", "12", "--out"])
        .arg(&obs)
        .arg("--truth")
        .arg(dir.join("truth.json")));
    assert!(ok, "{stderr}");
    let out = dir.join("cal.json");
    let (ok, stdout, stderr) = run(bin()
        .arg("calibrate")
        .arg(&obs)
        .args(["--model", "auto", "--out"])
        .arg(&out)
        .arg("--report")
        .arg(dir.join("report")));
    assert!(ok, "{stderr}");
    assert!(stdout.contains("equidistant (selected)") && stdout.contains("σ̂0"), "{stdout}");
    let cal = StereoRig::load(&out).unwrap();
    let truth = StereoRig::load(&dir.join("truth.json")).unwrap();
    assert!((cal.baseline() - truth.baseline()).abs() < 0.2);
    assert!(dir.join("report/report.md").exists() && dir.join("report/residuals.png").exists());
    // the trusted field and the observed field are recorded
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let observed = json["quality"]["max_observed_angle_deg"]["left"].as_f64().unwrap();
    let trusted = json["left"]["max_angle_deg"].as_f64().unwrap();
    assert!(trusted > 90.0 && observed > 60.0 && observed < 120.0, "trusted {trusted}°, observed {observed}°");
    assert!(json["model_selection"][0]["candidates"].is_array(), "{}", json["model_selection"]);
    // a calibration from the central points only (within 62° of the axis): the default virtual
    // camera then reaches past the observed field, which is said in one line; limited, it does not
    let mut central: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&obs).unwrap()).unwrap();
    for view in central["views"].as_array_mut().unwrap() {
        for side in ["left", "right"] {
            view[side].as_array_mut().unwrap().retain(|o| {
                let (u, v) = (o[1].as_f64().unwrap() - 639.5, o[2].as_f64().unwrap() - 479.5);
                (u * u + v * v).sqrt() < 400.0
            });
        }
    }
    std::fs::write(dir.join("central.json"), central.to_string()).unwrap();
    let central_cal = dir.join("central-cal.json");
    let (ok, _, stderr) = run(bin()
        .arg("calibrate")
        .arg(dir.join("central.json"))
        .args(["--model", "equidistant", "--out"])
        .arg(&central_cal));
    assert!(ok, "{stderr}");
    let (ok, _, stderr) =
        run(bin().args(["virtual", "--calibration"]).arg(&central_cal).arg("--out").arg(dir.join("v.json")));
    assert!(ok && stderr.lines().filter(|l| l.contains("extrapolated")).count() == 1, "{stderr}");
    let (ok, _, stderr) = run(bin()
        .args(["virtual", "--limit-to-observed", "--calibration"])
        .arg(&central_cal)
        .arg("--out")
        .arg(dir.join("v-observed.json")));
    assert!(ok && !stderr.contains("extrapolated"), "{stderr}");
    let size = |f: &str| {
        let v = VirtualStereo::load(&dir.join(f)).unwrap();
        v.size[0] * v.size[1]
    };
    assert!(size("v-observed.json") < size("v.json"));
    // a calibration without quality has no observed field to limit to
    let mut bare = json.clone();
    bare.as_object_mut().unwrap().remove("quality");
    std::fs::write(dir.join("bare.json"), bare.to_string()).unwrap();
    let (ok, _, stderr) = run(bin()
        .args(["virtual", "--limit-to-observed", "--calibration"])
        .arg(dir.join("bare.json"))
        .arg("--out")
        .arg(dir.join("v-bare.json")));
    assert!(!ok && stderr.contains("--limit-to-observed") && !dir.join("v-bare.json").exists(), "{stderr}");
    // no silent overwrite
    let (ok, _, stderr) = run(bin().arg("calibrate").arg(&obs).arg("--out").arg(&out));
    assert!(!ok && stderr.contains("exists already"), "{stderr}");
    // a broken observations file names itself and the key
    std::fs::write(dir.join("bad.json"), r#"{"format": "fisheye-stereo/observations@1", "cameras": {}}"#).unwrap();
    let (ok, _, stderr) = run(bin().arg("calibrate").arg(dir.join("bad.json")).arg("--out").arg(dir.join("x.json")));
    assert!(!ok && stderr.contains("bad.json") && stderr.contains("cameras.left"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Rendered board images of a small equidistant rig in `dir/left`, `dir/right`.
fn board_folders(dir: &Path, views: usize) {
    use fisheye_stereo::testbench::board_views::{render_stereo_views, RenderOptions};
    use fisheye_stereo::testbench::synth::{generate, Board as SynthBoard, SynthConfig};
    let board = fisheye_stereo::detect::Board::new(9, 6, 24.23).unwrap();
    let data = generate(&SynthConfig {
        model: ProjectionModel::Equidistant,
        half_fov_deg: 100.0,
        image_size: [640, 480],
        board: SynthBoard::Planar { cols: 9, rows: 6, square: 24.23 },
        noise_px: 0.0,
        views,
        seed: 11,
        ..Default::default()
    });
    for side in ["left", "right"] {
        std::fs::create_dir_all(dir.join(side)).unwrap();
    }
    for (k, [l, r]) in
        render_stereo_views(&data.rig, &data.poses, &board, &RenderOptions::default()).into_iter().enumerate()
    {
        l.save(dir.join("left").join(format!("cam0_{k:03}.png"))).unwrap();
        r.save(dir.join("right").join(format!("cam1_{k:03}.png"))).unwrap();
    }
}

#[test]
fn detect_and_calibrate_from_image_folders() {
    let dir = scratch("folders");
    board_folders(&dir, 8);
    let (l, r) = (dir.join("left"), dir.join("right"));
    let obs = dir.join("obs.json");
    let (ok, out, err) = run(bin()
        .args(["detect", "--board", "chessboard:9x6:24.23", "--overlays"])
        .arg(dir.join("overlays"))
        .arg("--left-dir")
        .arg(&l)
        .arg("--right-dir")
        .arg(&r)
        .arg("--out")
        .arg(&obs));
    assert!(ok, "{out}\n{err}");
    assert!(out.contains("board found in") && out.contains("images/s"), "{out}");
    let o = fisheye_stereo::calib::Observations::load(&obs).unwrap();
    assert!(o.views.len() >= 6 && o.target.len() == 54 && o.image_size == [[640, 480]; 2]);
    assert_eq!(o.views[0].name, "cam0_000.png");
    assert_eq!(std::fs::read_dir(dir.join("overlays")).unwrap().count(), 16);
    // never overwrites without --force
    let (ok, _, err) = run(bin()
        .args(["detect", "--board", "chessboard:9x6:24.23", "--left-dir"])
        .arg(&l)
        .arg("--right-dir")
        .arg(&r)
        .arg("--out")
        .arg(&obs));
    assert!(!ok && err.contains("--force"), "{err}");
    // detection and calibration in one go, with the report and an overlay per image
    let cal = dir.join("cal.json");
    let report = dir.join("report");
    let (ok, out, err) = run(bin()
        .args(["calibrate", "--board", "chessboard:9x6:24.23", "--model", "equidistant", "--left-dir"])
        .arg(&l)
        .arg("--right-dir")
        .arg(&r)
        .arg("--out")
        .arg(&cal)
        .arg("--report")
        .arg(&report));
    assert!(ok, "{out}\n{err}");
    let text = std::fs::read_to_string(&cal).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(v["quality"]["views_used"].as_u64().unwrap() >= 6, "{}", v["quality"]);
    assert!(v["quality"]["views_skipped"].is_array());
    assert!(report.join("report.md").exists());
    let overlays = std::fs::read_dir(&report)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().starts_with("overlay-"))
        .count();
    assert_eq!(overlays, 16);
    // a bad board string and a missing folder: one clear error each
    let (ok, _, err) =
        run(bin().args(["detect", "--board", "chessboard:9:24", "--left-dir"]).arg(&l).arg("--right-dir").arg(&r));
    assert!(!ok && err.contains("COLSxROWS"), "{err}");
    let (ok, _, err) = run(bin()
        .args(["calibrate", "--board", "chessboard:9x6:24", "--left-dir"])
        .arg(dir.join("nope"))
        .arg("--right-dir")
        .arg(&r));
    assert!(!ok && err.contains("nope") && !err.contains("panicked"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn stereo_writes_disparity_depth_and_points() {
    let dir = scratch("stereo");
    let rig = inputs(&dir);
    // a scene with depth instead of the far room
    let ([l, r], _) = fisheye_stereo::testbench::render_scene::Scene::default().render_pair(&rig);
    l.save_png(&dir.join("sl.png"), false).unwrap();
    r.save_png(&dir.join("sr.png"), false).unwrap();
    let out = dir.join("stereo");
    let stereo_with = |b: &mut Command, out: &Path, range: &str| {
        b.args(["stereo", "--backend", "cpu", "--max-disparity", range, "--calibration"])
            .arg(dir.join("cal.json"))
            .arg("--left")
            .arg(dir.join("sl.png"))
            .arg("--right")
            .arg(dir.join("sr.png"))
            .arg("--out")
            .arg(out);
    };
    let stereo_into = |b: &mut Command, out: &Path| stereo_with(b, out, "6deg");
    // every point first (at this size most depths are too uncertain for the default cut)
    let args = |b: &mut Command| {
        stereo_into(b, &out);
        b.args(["--max-depth-error", "inf"]);
    };
    let mut cmd = bin();
    args(&mut cmd);
    let (ok, stdout, err) = run(&mut cmd);
    assert!(ok, "{stdout}\n{err}");
    for f in [
        "left.png",
        "right.png",
        "rectification.json",
        "disparity.pfm",
        "depth.pfm",
        "depth_sigma.pfm",
        "points.ply",
        "disparity.png",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let disp = pfm::decode(&std::fs::read(out.join("disparity.pfm")).unwrap(), "disparity.pfm").unwrap();
    let depth = pfm::decode(&std::fs::read(out.join("depth.pfm")).unwrap(), "depth.pfm").unwrap();
    assert!(disp.data.iter().all(|d| !d.is_nan()) && depth.data.iter().all(|d| !d.is_nan()));
    let known = depth.data.iter().filter(|d| d.is_finite()).count();
    assert!(known > disp.data.len() / 4, "only {known} depths");
    // a depth σ exactly where there is a depth, positive, growing with range (σ ∝ λ²/B)
    let sigma = pfm::decode(&std::fs::read(out.join("depth_sigma.pfm")).unwrap(), "depth_sigma.pfm").unwrap();
    assert!(depth
        .data
        .iter()
        .zip(&sigma.data)
        .all(|(z, s)| z.is_finite() == s.is_finite() && (s.is_nan() || *s > 0.0)));
    let (mut near, mut far) = (Vec::new(), Vec::new());
    for (z, s) in depth.data.iter().zip(&sigma.data).filter(|(z, _)| z.is_finite()) {
        if *z < 1500.0 {
            near.push(s / z);
        } else if *z > 3000.0 {
            far.push(s / z);
        }
    }
    let median = |v: &mut Vec<f32>| {
        v.sort_by(|a, b| a.total_cmp(b));
        v[v.len() / 2]
    };
    let (near, far) = (median(&mut near), median(&mut far));
    assert!(far > 1.5 * near, "relative σ near {near:.4}, far {far:.4}");
    // at this small size (c ≈ 100 px/rad) far points have 1–3 px of disparity, so single
    // depths scatter; their median lies inside the scene's room (surfaces 0.9–4.5 m away)
    let mut finite: Vec<f32> = depth.data.iter().copied().filter(|d| d.is_finite()).collect();
    finite.sort_by(|a, b| a.total_cmp(b));
    let median = finite[finite.len() / 2];
    assert!(median > 900.0 && median < 4500.0, "median depth {median}");
    let ply = std::fs::read(out.join("points.ply")).unwrap();
    let header = String::from_utf8_lossy(&ply[..ply.len().min(400)]);
    assert!(
        header.starts_with("ply\nformat binary_little_endian 1.0")
            && header.contains(&format!("element vertex {known}"))
            && header.contains("property float sigma\nend_header"),
        "{header}"
    );
    // the default cut keeps only points whose σ is within 2 % of their distance
    let cut = dir.join("stereo-cut");
    let mut cmd = bin();
    stereo_into(&mut cmd, &cut);
    let (ok, stdout, err) = run(&mut cmd);
    assert!(ok, "{stdout}\n{err}");
    let depth_cut = pfm::decode(&std::fs::read(cut.join("depth.pfm")).unwrap(), "depth.pfm").unwrap();
    let sigma_cut = pfm::decode(&std::fs::read(cut.join("depth_sigma.pfm")).unwrap(), "depth_sigma.pfm").unwrap();
    let kept: Vec<(f32, f32)> =
        depth_cut.data.iter().zip(&sigma_cut.data).filter(|(z, _)| z.is_finite()).map(|(z, s)| (*z, *s)).collect();
    assert!(!kept.is_empty() && kept.len() < known, "{} of {known} kept", kept.len());
    assert!(kept.iter().all(|(z, s)| *s <= 0.02 * z * (1.0 + 1e-5)));
    // the range as the nearest distance: 2 m does not reach the scene's 0.9 m, which a note says;
    // --no-preview leaves the false-colour PNG out
    let near = dir.join("stereo-2m");
    let mut cmd = bin();
    stereo_with(&mut cmd, &near, "2m");
    cmd.arg("--no-preview");
    let (ok, stdout, err) = run(&mut cmd);
    assert!(ok, "{stdout}\n{err}");
    let text = format!("{stdout}{err}");
    // the pixels rounded up reach 2 m or a little nearer
    let reach: f64 = text.split("reaching ").nth(1).and_then(|t| t.split(' ').next()).unwrap().parse().unwrap();
    assert!(reach <= 2000.0 && reach > 1500.0, "{text}");
    assert!(text.contains("range's limit") && text.contains("raise --max-disparity"), "{text}");
    assert!(near.join("disparity.pfm").exists() && !near.join("disparity.png").exists());
    // never overwrites
    let mut again = bin();
    args(&mut again);
    let (ok, _, err) = run(&mut again);
    assert!(!ok && err.contains("--force"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn match_finds_a_known_shift_and_names_bad_pairs() {
    let dir = scratch("match");
    // a textured image and the same shifted by 7 px: x_R = x_L − 7, disparity 7
    let (w, h) = (160u32, 96u32);
    let mut left = Image8::new(w, h, 1);
    let mut rng = fisheye_stereo::testbench::synth::Rng::new(3);
    for v in left.data.iter_mut() {
        *v = (rng.uniform() * 255.0) as u8;
    }
    let mut right = Image8::new(w, h, 1);
    for y in 0..h {
        for x in 0..w {
            right.data[(y * w + x) as usize] = left.data[(y * w + (x + 7).min(w - 1)) as usize];
        }
    }
    left.save_png(&dir.join("l.png"), false).unwrap();
    right.save_png(&dir.join("r.png"), false).unwrap();
    let out = dir.join("out");
    let args = |extra: &[&str]| {
        let mut c = bin();
        c.args(["match", "--left"]).arg(dir.join("l.png")).arg("--right").arg(dir.join("r.png"));
        c.args(["--max-disparity", "16", "--backend", "cpu", "--out"]).arg(&out).args(extra);
        c
    };
    let (ok, stdout, stderr) = run(&mut args(&[]));
    assert!(ok, "{stderr}");
    assert!(stdout.contains("matched"), "{stdout}");
    let d = pfm::decode(&std::fs::read(out.join("disparity.pfm")).unwrap(), "disparity.pfm").unwrap();
    let mut inside: Vec<f32> = (8..h - 8)
        .flat_map(|y| (24..w - 8).map(move |x| (x, y)))
        .map(|(x, y)| d.get(x, y))
        .filter(|v| v.is_finite())
        .collect();
    assert!(inside.len() > 8000, "{} matched", inside.len());
    inside.sort_by(f32::total_cmp);
    let median = inside[inside.len() / 2];
    let good = inside.iter().filter(|v| (**v - 7.0).abs() < 0.5).count();
    assert!((median - 7.0).abs() < 0.25 && good * 10 >= inside.len() * 9, "median {median}, {good}/{}", inside.len());
    // the 4 axis paths find the same shift; a path set that does not exist is named
    let cross_out = dir.join("cross");
    let mut cross = bin();
    cross.args(["match", "--left"]).arg(dir.join("l.png")).arg("--right").arg(dir.join("r.png"));
    cross.args(["--max-disparity", "16", "--backend", "cpu", "--paths", "cross", "--out"]).arg(&cross_out);
    let (ok, _, stderr) = run(&mut cross);
    assert!(ok, "{stderr}");
    let c = pfm::decode(&std::fs::read(cross_out.join("disparity.pfm")).unwrap(), "disparity.pfm").unwrap();
    let near =
        (8..h - 8).flat_map(|y| (24..w - 8).map(move |x| (x, y))).filter(|&(x, y)| (c.get(x, y) - 7.0).abs() < 0.5);
    assert!(near.count() * 10 >= inside.len() * 9, "--paths cross");
    let (ok, _, stderr) = run(&mut args(&["--paths", "up", "--force"]));
    assert!(!ok && stderr.contains("--paths"), "{stderr}");
    // --repeat: the same map from a kept matcher, each later frame timed; 0 refused
    let (ok, stdout, stderr) = run(&mut args(&["--repeat", "3", "--force"]));
    assert!(ok, "{stderr}");
    let kept = stdout.lines().find_map(|l| l.strip_prefix("then, with the matcher kept: ")).expect("kept times");
    assert_eq!(kept.split(" ms (median").next().unwrap().split(", ").count(), 2, "{stdout}");
    let again = pfm::decode(&std::fs::read(out.join("disparity.pfm")).unwrap(), "disparity.pfm").unwrap();
    assert!(again.data.iter().zip(&d.data).all(|(a, b)| a.to_bits() == b.to_bits()), "--repeat changed the map");
    let (ok, _, stderr) = run(&mut args(&["--repeat", "0", "--force"]));
    assert!(!ok && stderr.contains("--repeat"), "{stderr}");
    // the false-colour preview is the one file --no-preview leaves out
    assert!(out.join("disparity.png").exists());
    let quiet = dir.join("no-preview");
    let mut c = bin();
    c.args(["match", "--left"]).arg(dir.join("l.png")).arg("--right").arg(dir.join("r.png"));
    c.args(["--max-disparity", "16", "--backend", "cpu", "--no-preview", "--out"]).arg(&quiet);
    let (ok, stdout, stderr) = run(&mut c);
    assert!(ok && !quiet.join("disparity.png").exists() && !stdout.contains("disparity.png"), "{stdout}{stderr}");
    let same = pfm::decode(&std::fs::read(quiet.join("disparity.pfm")).unwrap(), "disparity.pfm").unwrap();
    assert!(same.data.iter().zip(&d.data).all(|(a, b)| a.to_bits() == b.to_bits()), "--no-preview changed the map");
    // no overwrite without --force; a pair of two sizes names the flags
    let (ok, _, stderr) = run(&mut args(&[]));
    assert!(!ok && stderr.contains("exists already"), "{stderr}");
    Image8::new(80, 96, 1).save_png(&dir.join("small.png"), false).unwrap();
    let mut c = bin();
    c.args(["match", "--left"]).arg(dir.join("l.png")).arg("--right").arg(dir.join("small.png"));
    c.args(["--backend", "cpu", "--out"]).arg(dir.join("out2"));
    let (ok, _, stderr) = run(&mut c);
    assert!(!ok && stderr.contains("--left/--right") && !dir.join("out2").exists(), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_command_creates_missing_output_folders_or_refuses_before_any_work() {
    let dir = scratch("outputs");
    inputs(&dir);
    board_folders(&dir, 6);
    let p = |s: &str| dir.join(s).display().to_string();
    std::fs::write(dir.join("blocker"), b"a file where a folder must be").unwrap();
    let images = ["--left-dir", &p("left"), "--right-dir", &p("right"), "--board", "chessboard:9x6:24.23"];
    let pair = ["--left", &p("l.png"), "--right", &p("r.png")];
    let cal = ["--calibration", &p("cal.json")];
    let (cal_json, obs_ok, cal_ok) = (p("cal.json"), p("obs-ok.json"), p("cal-ok.json"));
    // (command, its arguments with OUT standing for the output under test, the flag, what a run that got to work prints)
    let cases: Vec<(&str, Vec<&str>, &str, &str)> = vec![
        ("rectify", [&cal[..], &pair[..], &["--backend", "cpu", "--out", "OUT"]].concat(), "--out", "virtual pixels"),
        (
            "match",
            [&pair[..], &["--backend", "cpu", "--max-disparity", "16", "--out", "OUT"]].concat(),
            "--out",
            "matched",
        ),
        (
            "stereo",
            [&cal[..], &pair[..], &["--backend", "cpu", "--max-disparity", "16", "--out", "OUT"]].concat(),
            "--out",
            "points",
        ),
        ("virtual", [&cal[..], &["--out", "OUT/v.json"]].concat(), "--out", "wrote"),
        ("convert", vec![&cal_json, "--to", "kalibr", "--out", "OUT/camchain.yaml"], "--out", "read"),
        ("convert", vec![&cal_json, "--to", "ros", "--out", "OUT"], "--out", "read"),
        ("synth", vec!["--views", "4", "--out", "OUT/obs.json"], "--out", "wrote"),
        ("board", vec!["--board", "chessboard:9x6:20", "--dpi", "50", "--out", "OUT/board.png"], "--out", "wrote"),
        ("detect", [&images[..], &["--out", "OUT/obs.json"]].concat(), "--out", "board found"),
        ("detect", [&images[..], &["--out", &obs_ok, "--overlays", "OUT"]].concat(), "--overlays", "board found"),
        (
            "calibrate",
            [&images[..], &["--model", "equidistant", "--out", "OUT/cal.json"]].concat(),
            "--out",
            "board found",
        ),
        (
            "calibrate",
            [&images[..], &["--model", "equidistant", "--out", &cal_ok, "--report", "OUT"]].concat(),
            "--report",
            "board found",
        ),
    ];
    for (k, (command, args, flag, worked)) in cases.iter().enumerate() {
        // refused before any work where the output would pass through a file
        let blocked: Vec<String> = args.iter().map(|a| a.replace("OUT", &p("blocker/sub"))).collect();
        let (ok, out, err) = run(bin().arg(command).args(&blocked));
        eprintln!("{command} {flag} through a file: {}", err.trim());
        assert!(!ok, "{command}: accepted an output through a file");
        let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
        assert_eq!(errors.len(), 1, "{command}: {err}");
        assert!(errors[0].contains(flag) && errors[0].contains("blocker") && errors[0].contains("is a file"), "{err}");
        assert!(!out.contains(worked), "{command}: worked before refusing: {out}");
        // created where the folder is missing
        let target = p(&format!("missing-{k}/a/b"));
        let args: Vec<String> = args.iter().map(|a| a.replace("OUT", &target)).collect();
        let (ok, out, err) = run(bin().arg(command).args(&args));
        assert!(ok, "{command} into a missing folder: {out}\n{err}");
        assert!(Path::new(&target).exists(), "{command}: {target} not created");
        let _ = std::fs::remove_file(dir.join("obs-ok.json"));
        let _ = std::fs::remove_file(dir.join("cal-ok.json"));
    }
    // an existing output is refused before the detection, not after the adjustment
    std::fs::write(dir.join("taken.json"), b"{}").unwrap();
    let (ok, out, err) =
        run(bin().arg("calibrate").args(images).args(["--model", "equidistant", "--out"]).arg(dir.join("taken.json")));
    assert!(
        !ok && err.contains("--force") && err.contains("taken.json") && !out.contains("board found"),
        "{out}\n{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_closed_pipe_ends_the_program_quietly_as_a_unix_tool() {
    let dir = scratch("pipe");
    // the reader is gone before the command starts: its stdout is a pipe nobody reads (not a
    // race against the command's first line, which a busy test machine can lose)
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let child = bin()
        .args(["synth", "--views", "30", "--out"])
        .arg(dir.join("obs.json"))
        .stdout(writer)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked") && !err.contains("Broken pipe"), "{err}");
    // 128 + SIGPIPE, as `yes | head` reports for `yes`
    assert_eq!(out.status.code(), Some(141), "{err}");
    assert!(dir.join("obs.json").exists(), "the work itself was done");
    let _ = std::fs::remove_dir_all(&dir);
}
