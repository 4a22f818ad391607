//! `calibrate` and `board` with Kalibr's AprilGrid: a Kalibr user's aprilgrid.yaml and folders
//! of rendered views through a 200° rig, half of them cut by the image circle.

#[path = "../../tests/common/mod.rs"]
mod common;

use fisheye_stereo::detect::Board;
use fisheye_stereo::testbench::board_views::RimScene;
use std::path::PathBuf;
use std::process::Command;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fisheye-aprilgrid-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn run(args: &[&std::ffi::OsStr]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_fisheye-stereo")).args(args).output().unwrap();
    (out.status.success(), format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr)))
}

#[test]
fn plain_calibrate_with_a_kalibr_aprilgrid_yaml_recovers_the_rig() {
    let dir = tmp("calibrate");
    let yaml = dir.join("aprilgrid.yaml");
    std::fs::write(&yaml, "target_type: 'aprilgrid'\ntagCols: 6\ntagRows: 6\ntagSize: 0.088\ntagSpacing: 0.3\n")
        .unwrap();
    let board = Board::from_kalibr_yaml_file(&yaml).unwrap();
    let scene = RimScene::at_distances(&board, 12, 6, 2811, (500.0, 1000.0));
    common::render_folders(&dir, &scene, &board);
    let out = dir.join("calibration.json");
    let obs = dir.join("observations.json");
    let (ok, text) = run(&[
        "calibrate".as_ref(),
        "--left-dir".as_ref(),
        dir.join("left").as_os_str(),
        "--right-dir".as_ref(),
        dir.join("right").as_os_str(),
        "--board".as_ref(),
        yaml.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
        "--observations-out".as_ref(),
        obs.as_os_str(),
    ]);
    eprintln!("{text}");
    assert!(ok, "{text}");
    let observations = fisheye_stereo::calib::Observations::load(&obs).unwrap();
    assert_eq!(observations.target, board.points(), "Kalibr's target points");
    let partial =
        observations.views.iter().filter(|v| v.left.len() < board.len() || v.right.len() < board.len()).count();
    let est = fisheye_stereo::StereoRig::load(&out).unwrap();
    let truth = &scene.rig;
    let (r_err, t_err, c_err) = common::rig_errors(&est, truth);
    eprintln!(
        "AprilGrid calibration from aprilgrid.yaml: {partial} partial views, model {}, R error {r_err:.4}°, t error {t_err:.3} mm, principal distance error {c_err:.3} px",
        est.left.model
    );
    assert!(partial >= 6, "{partial} partial views");
    assert!(r_err < 0.02 && t_err < 0.3 && c_err < 0.5, "errors above the bounds");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn board_prints_an_aprilgrid_at_true_scale() {
    let dir = tmp("board");
    let png = dir.join("grid.png");
    let (ok, text) = run(&[
        "board".as_ref(),
        "--board".as_ref(),
        "aprilgrid:6x6:88mm:0.3".as_ref(),
        "--dpi".as_ref(),
        "100".as_ref(),
        "--out".as_ref(),
        png.as_os_str(),
    ]);
    assert!(ok, "{text}");
    let image = image::open(&png).unwrap().to_luma8();
    // 100 dpi: 712.8 mm of pattern plus 44 mm margins → 3.937 px/mm
    let px_per_mm: f64 = 100.0 / 25.4;
    assert_eq!(image.width(), ((712.8 + 88.0) * px_per_mm).round() as u32);
    // the bottom-left corner square of tag 0 (26.4 mm, from 44 mm in) is black, the gap beside it white
    let at = |x_mm: f64, y_mm_from_pattern_bottom: f64| {
        let y = 44.0 + 712.8 - y_mm_from_pattern_bottom;
        image.get_pixel((x_mm * px_per_mm) as u32, (y * px_per_mm) as u32).0[0]
    };
    assert_eq!(at(44.0 + 13.2, 13.2), 0);
    assert_eq!(at(44.0 + 13.2, 26.4 + 44.0), 255);
    assert!(text.contains("aprilgrid:6x6:88:0.3"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}
