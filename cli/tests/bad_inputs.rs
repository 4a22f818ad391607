//! A corpus of bad inputs, each run through the command line: exit status 1, one error line
//! naming the file and the key (or the flag), and nothing written. Then a run that fails
//! half-way: the files written before are complete, no temporary file is left, and a
//! successful headless run prints no `error:` line.

#[path = "../../tests/common/mod.rs"]
mod common;

use fisheye_stereo::testbench::room::Room;
use fisheye_stereo::{Image8, ProjectionModel, RectificationModel, StereoRig, VirtualOptions, VirtualStereo};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fisheye-stereo"))
}

/// A small rig (320×240), its files and a rendered pair in a fresh folder.
fn setup(name: &str) -> (PathBuf, StereoRig) {
    let dir = std::env::temp_dir().join(format!("fisheye-stereo-bad-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut rig = common::sample_rig(ProjectionModel::Equidistant);
    rig.left = rig.left.binned(4);
    rig.right = rig.right.binned(4);
    rig.save(&dir.join("cal.json"), false).unwrap();
    let [l, r] = Room::default().render_pair(&rig);
    l.save_png(&dir.join("l.png"), false).unwrap();
    r.save_png(&dir.join("r.png"), false).unwrap();
    let big = fisheye_stereo::Image8::new(640, 480, 1);
    big.save_png(&dir.join("big.png"), false).unwrap();
    let png = std::fs::read(dir.join("l.png")).unwrap();
    std::fs::write(dir.join("trunc.png"), &png[..png.len() / 2]).unwrap();
    std::fs::write(dir.join("garbage.png"), b"this is not an image at all, just text").unwrap();
    let rect = VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default())
        .unwrap()
        .scaled(0.25);
    rect.save(&dir.join("rect.json"), false).unwrap();
    let data = fisheye_stereo::testbench::synth::generate(&fisheye_stereo::testbench::synth::SynthConfig {
        views: 4,
        ..Default::default()
    });
    data.observations.save(&dir.join("obs.json"), false).unwrap();
    (dir, rig)
}

fn json_of(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A file edit: (file to start from, new file name, change).
type Edit = (&'static str, &'static str, fn(&mut Value));

struct Case {
    what: &'static str,
    edit: Option<Edit>,
    /// A file written verbatim instead (name, text).
    raw: Option<(&'static str, &'static str)>,
    args: Vec<&'static str>,
    needles: Vec<&'static str>,
}

fn rectify(cal: &'static str, extra: &[&'static str]) -> Vec<&'static str> {
    let mut a = vec!["rectify", "--calibration", cal, "--left", "l.png", "--right", "r.png", "--out", "OUT"];
    a.extend_from_slice(extra);
    a
}

fn corpus() -> Vec<Case> {
    let cal = |what, name, change: fn(&mut Value), needles: Vec<&'static str>| Case {
        what,
        edit: Some(("cal.json", name, change)),
        raw: None,
        args: rectify(name, &[]),
        needles,
    };
    let rect = |what, change: fn(&mut Value), needles: Vec<&'static str>| Case {
        what,
        edit: Some(("rect.json", "rect-bad.json", change)),
        raw: None,
        args: rectify("cal.json", &["--virtual", "rect-bad.json"]),
        needles,
    };
    let obs = |what, change: fn(&mut Value), needles: Vec<&'static str>| Case {
        what,
        edit: Some(("obs.json", "obs-bad.json", change)),
        raw: None,
        args: vec!["calibrate", "obs-bad.json", "--out", "OUT/cal.json"],
        needles,
    };
    let raw = |what, name, text, args: Vec<&'static str>, needles: Vec<&'static str>| Case {
        what,
        edit: None,
        raw: Some((name, text)),
        args,
        needles,
    };
    let flags =
        |what, args: Vec<&'static str>, needles: Vec<&'static str>| Case { what, edit: None, raw: None, args, needles };
    vec![
        cal(
            "negative principal distance",
            "neg-cx.json",
            |v| v["left"]["cx"] = json!(-5.0),
            vec!["neg-cx.json", "left.cx", "positive"],
        ),
        cal(
            "zero principal distance",
            "zero-cy.json",
            |v| v["right"]["cy"] = json!(0),
            vec!["zero-cy.json", "right.cy"],
        ),
        cal(
            "no relative orientation",
            "no-rel.json",
            |v| {
                v.as_object_mut().unwrap().remove("relative");
            },
            vec!["no-rel.json", "relative", "missing"],
        ),
        cal(
            "rotation not orthonormal",
            "skew-r.json",
            |v| v["relative"]["rotation"][0][1] = json!(0.3),
            vec!["skew-r.json", "relative.rotation"],
        ),
        cal(
            "zero baseline",
            "zero-t.json",
            |v| v["relative"]["translation"] = json!([0, 0, 0]),
            vec!["zero-t.json", "relative.translation"],
        ),
        cal(
            "unknown model",
            "model.json",
            |v| v["left"]["model"] = json!("fisheye9"),
            vec!["model.json", "left.model", "fisheye9"],
        ),
        cal(
            "10⁹ × 10⁹ pixels",
            "huge.json",
            |v| v["left"]["image_size"] = json!([1_000_000_000u64, 1_000_000_000u64]),
            vec!["huge.json", "left.image_size"],
        ),
        cal(
            "empty image",
            "empty.json",
            |v| v["right"]["image_size"] = json!([0, 240]),
            vec!["empty.json", "right.image_size"],
        ),
        cal(
            "distortion of the wrong type",
            "k1-type.json",
            |v| v["left"]["distortion"]["k1"] = json!("0.1"),
            vec!["k1-type.json", "left.distortion.k1"],
        ),
        cal(
            "distortion that folds at the centre",
            "k1-huge.json",
            |v| v["left"]["distortion"]["k1"] = json!(-1e12),
            vec!["k1-huge.json", "left.distortion", "folds"],
        ),
        cal(
            "negative trusted field",
            "max-angle.json",
            |v| v["left"]["max_angle_deg"] = json!(-3),
            vec!["max-angle.json", "left.max_angle_deg"],
        ),
        cal(
            "principal point far off the sensor",
            "xh.json",
            |v| v["left"]["xh"] = json!(1e9),
            vec!["xh.json", "left.xh"],
        ),
        cal(
            "unknown format",
            "format.json",
            |v| v["format"] = json!("fisheye-stereo/calibration@9"),
            vec!["format.json", "format"],
        ),
        cal(
            "translation of two numbers",
            "t2.json",
            |v| v["relative"]["translation"] = json!([1, 2]),
            vec!["t2.json", "relative.translation"],
        ),
        raw(
            "truncated JSON",
            "trunc.json",
            "{\"format\": \"fisheye-stereo/calibration@1\", \"left\": {",
            rectify("trunc.json", &[]),
            vec!["trunc.json", "not valid JSON"],
        ),
        raw(
            "top level not an object",
            "array.json",
            "[1, 2, 3]",
            rectify("array.json", &[]),
            vec!["array.json", "top level"],
        ),
        raw(
            "number out of range",
            "inf.json",
            "{\"format\": \"fisheye-stereo/calibration@1\", \"left\": {\"cx\": 1e400}}",
            rectify("inf.json", &[]),
            vec!["inf.json"],
        ),
        flags("missing calibration file", rectify("missing.json", &[]), vec!["missing.json"]),
        flags(
            "corrupt image",
            vec!["rectify", "--calibration", "cal.json", "--left", "garbage.png", "--right", "r.png", "--out", "OUT"],
            vec!["garbage.png"],
        ),
        flags(
            "truncated image",
            vec!["rectify", "--calibration", "cal.json", "--left", "trunc.png", "--right", "r.png", "--out", "OUT"],
            vec!["trunc.png"],
        ),
        flags(
            "missing image",
            vec!["rectify", "--calibration", "cal.json", "--left", "l.png", "--right", "nope.png", "--out", "OUT"],
            vec!["nope.png"],
        ),
        flags(
            "image of the wrong size",
            vec!["rectify", "--calibration", "cal.json", "--left", "big.png", "--right", "r.png", "--out", "OUT"],
            vec!["--left", "big.png", "640×480"],
        ),
        flags("zero width", rectify("cal.json", &["--width", "0", "--height", "10"]), vec!["--width"]),
        flags("huge height", rectify("cal.json", &["--width", "10", "--height", "100000"]), vec!["--height"]),
        flags("negative --cx", rectify("cal.json", &["--cx=-5"]), vec!["--cx"]),
        flags("NaN --cy", rectify("cal.json", &["--cy", "NaN"]), vec!["--cy"]),
        flags("infinite --xh", rectify("cal.json", &["--xh", "inf"]), vec!["--xh"]),
        flags("width without height", rectify("cal.json", &["--width", "100"]), vec!["--width/--height"]),
        rect("negative virtual principal distance", |v| v["cx"] = json!(-1.0), vec!["rect-bad.json", "cx"]),
        rect("empty virtual image", |v| v["size"] = json!([0, 0]), vec!["rect-bad.json", "size"]),
        rect("unknown rectification model", |v| v["model"] = json!("fisheye"), vec!["rect-bad.json", "model"]),
        rect("negative baseline", |v| v["baseline"] = json!(-1.0), vec!["rect-bad.json", "baseline"]),
        rect(
            "rotation of the wrong shape",
            |v| v["left_rotation"] = json!([[1, 0], [0, 1]]),
            vec!["rect-bad.json", "left_rotation"],
        ),
        obs(
            "point index beyond the target",
            |v| v["views"][0]["left"][0][0] = json!(5000),
            vec!["obs-bad.json", "views[0].left[0]", "point_index"],
        ),
        obs(
            "pixel of the wrong type",
            |v| v["views"][1]["right"][2][1] = json!("12.5"),
            vec!["obs-bad.json", "views[1].right[2]"],
        ),
        obs(
            "pixel outside the image",
            |v| v["views"][0]["left"][3][1] = json!(5000.0),
            vec!["obs-bad.json", "views[0].left[3]", "outside"],
        ),
        obs(
            "no target",
            |v| {
                v.as_object_mut().unwrap().remove("target");
            },
            vec!["obs-bad.json", "target"],
        ),
        obs(
            "collinear target",
            |v| {
                for (i, p) in v["target"]["points"].as_array_mut().unwrap().iter_mut().enumerate() {
                    *p = json!([i as f64 * 10.0, 0.0, 0.0]);
                }
            },
            vec!["obs-bad.json", "collinear"],
        ),
        obs(
            "too few views",
            |v| {
                v["views"].as_array_mut().unwrap().truncate(2);
            },
            vec!["obs-bad.json", "views"],
        ),
        flags(
            "bad --significance",
            vec!["calibrate", "obs.json", "--significance", "2", "--out", "OUT/cal.json"],
            vec!["--significance"],
        ),
        flags(
            "bad --max-disparity",
            vec![
                "stereo",
                "--calibration",
                "cal.json",
                "--left",
                "l.png",
                "--right",
                "r.png",
                "--out",
                "OUT",
                "--max-disparity",
                "5000",
            ],
            vec!["--max-disparity"],
        ),
        flags(
            "--max-disparity not a number",
            vec![
                "stereo",
                "--calibration",
                "cal.json",
                "--left",
                "l.png",
                "--right",
                "r.png",
                "--out",
                "OUT",
                "--max-disparity",
                "far",
            ],
            vec!["--max-disparity", "far"],
        ),
        flags(
            "nothing observed to limit to",
            rectify("cal.json", &["--limit-to-observed"]),
            vec!["--limit-to-observed"],
        ),
    ]
}

#[test]
fn every_bad_input_exits_1_names_file_and_key_and_writes_nothing() {
    let (dir, _) = setup("corpus");
    let cases = corpus();
    assert!(cases.len() >= 30, "{} cases", cases.len());
    for (k, case) in cases.iter().enumerate() {
        if let Some((from, name, change)) = case.edit {
            let mut v = json_of(&dir.join(from));
            change(&mut v);
            std::fs::write(dir.join(name), v.to_string()).unwrap();
        }
        if let Some((name, text)) = case.raw {
            std::fs::write(dir.join(name), text).unwrap();
        }
        let out = dir.join(format!("out{k}"));
        let args: Vec<String> = case
            .args
            .iter()
            .map(
                |a| if a.starts_with("OUT") { a.replacen("OUT", &out.display().to_string(), 1) } else { a.to_string() },
            )
            .collect();
        let o = bin().current_dir(&dir).args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        let errors: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error:")).collect();
        eprintln!("{:>2} {:<40} → {}", k + 1, case.what, errors.first().unwrap_or(&"(no error line)"));
        assert_eq!(o.status.code(), Some(1), "{}: exit status {:?}, stderr {stderr}", case.what, o.status.code());
        assert_eq!(errors.len(), 1, "{}: one error line, got {stderr}", case.what);
        for needle in &case.needles {
            assert!(errors[0].contains(needle), "{}: the error does not name `{needle}`: {}", case.what, errors[0]);
        }
        assert!(!out.exists(), "{}: wrote {}", case.what, out.display());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_failing_half_way_leaves_complete_files_and_no_temporary_ones() {
    let (dir, rig) = setup("halfway");
    let out = dir.join("out");
    // points.ply is a folder: the command sees it before any work and writes nothing
    std::fs::create_dir_all(out.join("points.ply")).unwrap();
    let o = bin()
        .current_dir(&dir)
        .args(["stereo", "--calibration", "cal.json", "--left", "l.png", "--right", "r.png", "--backend", "cpu"])
        .args(["--max-disparity", "16", "--force", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("points.ply") && stderr.contains("--out"), "{stderr}");
    assert_eq!(stderr.lines().filter(|l| l.starts_with("error:")).count(), 1, "{stderr}");
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 1, "nothing written next to the folder in the way");
    // the library's writers, past such a check, fail half-way: the rectification files are
    // written, then the result fails at points.ply; what was written is whole
    let (l, r) = (Image8::load(&dir.join("l.png")).unwrap(), Image8::load(&dir.join("r.png")).unwrap());
    let rect =
        VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default()).unwrap();
    let pair = fisheye_stereo::pipeline::rectify_pair(
        &rig,
        &rect,
        &l,
        &r,
        fisheye_stereo::backend::Backend::Cpu,
        fisheye_stereo::gpu::SamplingMode::Lut,
    )
    .unwrap();
    let params = fisheye_stereo::stereo::SgmParams { max_disparity: 16, ..Default::default() };
    let result =
        fisheye_stereo::matcher::match_pair(&rect, &pair.images[0], &pair.images[1], &pair.maps, &params).unwrap();
    fisheye_stereo::pipeline::write_rectification(&out, &rect, &pair, true).unwrap();
    let e = fisheye_stereo::stereo::write_result(&out, &result, 16.0, true).unwrap_err().to_string();
    assert!(e.contains("points.ply"), "{e}");
    let names: Vec<String> =
        std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    eprintln!("after the failed write: {names:?}");
    assert!(names.iter().all(|n| !n.contains(".tmp-")), "temporary files left: {names:?}");
    VirtualStereo::load(&out.join("rectification.json")).unwrap();
    for f in ["disparity.pfm", "depth.pfm", "left_map_x.pfm"] {
        let bytes = std::fs::read(out.join(f)).unwrap();
        fisheye_stereo::io::pfm::decode(&bytes, f).unwrap();
    }
    Image8::load(&out.join("left.png")).unwrap();
    assert!(!out.join("disparity.png").exists(), "nothing after the failure");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_successful_headless_run_prints_no_error_line_and_says_its_backend() {
    let (dir, _) = setup("quiet");
    let o = bin()
        .current_dir(&dir)
        .env_remove("XDG_RUNTIME_DIR")
        .args(["rectify", "--calibration", "cal.json", "--left", "l.png", "--right", "r.png", "--out", "out"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(!stderr.lines().any(|l| l.starts_with("error:")), "{stderr}");
    // --backend auto (the default) on a software rasterizer takes the CPU and says so in one line
    let ctx = common::gpu();
    let backend_lines: Vec<&str> = stderr.lines().filter(|l| l.starts_with("backend:")).collect();
    assert_eq!(backend_lines.len(), 1, "{stderr}");
    if ctx.adapter_info.device_type == wgpu::DeviceType::Cpu {
        assert!(backend_lines[0].starts_with("backend: cpu") && backend_lines[0].contains("software"), "{stderr}");
    } else {
        assert!(backend_lines[0].starts_with("backend: gpu"), "{stderr}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
