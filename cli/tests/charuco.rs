//! ChArUco boards (issue 14): the board syntax, the marker layout against an independent
//! decoder, rendered views through a 200° rig (half of them cut by the image circle) with
//! exact corners — recall, id correctness, sub-pixel error — and the rig recovered by
//! `calibrate` from those partial views.

#[path = "../../tests/common/mod.rs"]
mod common;

use fisheye_stereo::detect::{detect_board, Board, DetectOptions, Miss};
use fisheye_stereo::testbench::board_views::RimScene;
use glam::DVec2;
use std::path::PathBuf;
use std::process::Command;

fn board() -> Board {
    "charuco:11x8:30mm:22mm:DICT_5X5_100".parse().unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fisheye-charuco-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn charuco_board_strings_parse_or_name_the_problem() {
    let b = board();
    assert_eq!((b.cols, b.rows, b.square), (10, 7, 30.0));
    assert_eq!(b.markers().unwrap().size, 22.0);
    assert_eq!(b.markers().unwrap().dictionary.name(), "DICT_5X5_100");
    assert_eq!(b.to_string(), "charuco:11x8:30:22:DICT_5X5_100");
    assert_eq!(b.to_string().parse::<Board>().unwrap(), b);
    // units, case, the dictionary without its prefix
    let c: Board = "ChArUco:5x7:4cm:0.03m:dict_apriltag_36H11".parse().unwrap();
    assert_eq!((c.cols, c.rows, c.square, c.markers().unwrap().size), (4, 6, 40.0, 30.0));
    assert_eq!(c.markers().unwrap().dictionary.name(), "DICT_APRILTAG_36h11");
    // OpenCV's getChessboardCorners(): corner (j, i) at ((j + 1)·square, (i + 1)·square)
    let p = b.points();
    assert_eq!(p.len(), 70);
    assert_eq!((p[0].x, p[0].y), (30.0, 30.0));
    assert_eq!((p[13].x, p[13].y), (30.0 + 3.0 * 30.0, 60.0));
    // markers: the k-th white square in row-major order, the top-left square black
    assert_eq!(b.marker_square(0), Some((1, 0)));
    assert_eq!(b.marker_square(5), Some((0, 1)));
    assert_eq!(b.marker_square(6), Some((2, 1)));
    assert_eq!(b.marker_id(0, 0), None);
    let mut seen = 0;
    for sy in 0..8 {
        for sx in 0..11 {
            if let Some(id) = b.marker_id(sx, sy) {
                assert_eq!(b.marker_square(id), Some((sx, sy)));
                seen += 1;
            }
        }
    }
    assert_eq!(seen, 44);
    assert_eq!(b.marker_square(44), None);
    for (text, needle) in [
        ("charuco:11x8:30:22", "five fields"),
        ("charuco:11x8:30:22:DICT_9X9_1", "unknown marker dictionary `DICT_9X9_1`"),
        ("charuco:11x8:30:30:DICT_5X5_100", "smaller than the square"),
        ("charuco:20x20:30:22:DICT_4X4_50", "need 200 markers; DICT_4X4_50 has 50"),
        ("charuco:2x8:30:22:DICT_4X4_50", "at least 3x3"),
        ("charuco:11x8:abc:22:DICT_4X4_50", "SQUARE is not a length"),
        ("charuco-legacy:11x8:30:22:DICT_4X4_50", "legacy ChArUco layout"),
        ("aruco:11x8:30", "unknown board kind `aruco`"),
    ] {
        let e = text.parse::<Board>().unwrap_err().to_string();
        assert!(e.contains(needle) && e.contains("charuco:SXxSY"), "{text}: {e}");
    }
}

/// The rendered view's labelled corners against the truth: (found among the visible, all
/// visible, mislabelled or off by more than 1.5 px, errors of the correct ones).
fn score(
    found: &[(usize, DVec2)],
    visible: &[Option<DVec2>],
    projected: &[Option<DVec2>],
) -> (usize, usize, usize, Vec<f64>) {
    let (mut hit, mut wrong, mut errors) = (0, 0, Vec::new());
    for (k, p) in found {
        match projected[*k] {
            Some(t) if (*p - t).length() < 1.5 => {
                errors.push((*p - t).length());
                hit += usize::from(visible[*k].is_some());
            }
            _ => wrong += 1,
        }
    }
    (hit, visible.iter().flatten().count(), wrong, errors)
}

#[test]
fn charuco_corners_through_a_200_degree_rig_also_where_the_image_circle_cuts_the_board() {
    let board = board();
    let scene = RimScene::new(&board, 12, 6, 7);
    let (mut hits, mut visible, mut wrong, mut errors) = ([0usize; 2], [0usize; 2], 0, Vec::new());
    let mut cut_images = 0;
    for k in 0..scene.poses.len() {
        for (cam, img) in scene.render(k, &board).iter().enumerate() {
            let truth = scene.visible_corners(k, cam, &board);
            let (rot, off) = fisheye_stereo::testbench::board_views::view_transforms(&scene.rig, &scene.poses[k])[cam];
            let camera = if cam == 0 { &scene.rig.left } else { &scene.rig.right };
            let projected: Vec<Option<DVec2>> = board.points().iter().map(|p| camera.project(rot * *p + off)).collect();
            let found = detect_board(img, &board, &DetectOptions::default()).map(|d| d.corners).unwrap_or_default();
            let (h, v, w, e) = score(&found, &truth, &projected);
            let cut = usize::from(v < board.len());
            cut_images += cut;
            eprintln!(
                "view {k} camera {cam}: {h} of {v} visible corners found{}",
                if cut == 1 { " (cut)" } else { "" }
            );
            hits[cut] += h;
            visible[cut] += v;
            wrong += w;
            errors.extend(e);
        }
    }
    errors.sort_by(|a, b| a.total_cmp(b));
    let median = errors[errors.len() / 2];
    let p95 = errors[errors.len() * 95 / 100];
    let recall = |c: usize| hits[c] as f64 / visible[c] as f64;
    let all = (hits[0] + hits[1]) as f64 / (visible[0] + visible[1]) as f64;
    eprintln!(
        "ChArUco through a 200° rig, 24 images ({cut_images} cut by the circle or the frame): recall {:.1} % (whole boards {:.1} %, cut {:.1} %), {wrong} mislabelled, error median {median:.3} px, p95 {p95:.3} px",
        100.0 * all,
        100.0 * recall(0),
        100.0 * recall(1)
    );
    assert!(cut_images >= 12, "only {cut_images} of the images are cut");
    assert_eq!(wrong, 0, "mislabelled corners");
    assert!(all >= 0.9 && recall(1) >= 0.85, "recall {all:.3}, on cut views {:.3}", recall(1));
    assert!(median <= 0.1 && p95 < 0.4, "corner error median {median:.3} px, p95 {p95:.3} px");
}

#[test]
fn a_board_of_another_dictionary_gives_no_corner_rather_than_wrong_ids() {
    let board = board();
    let scene = RimScene::new(&board, 3, 1, 11);
    for other in
        ["charuco:11x8:30:22:DICT_4X4_100", "charuco:11x8:30:22:DICT_6X6_100", "charuco:8x11:30:22:DICT_5X5_100"]
    {
        let wrong: Board = other.parse().unwrap();
        for k in 0..3 {
            let [left, _] = scene.render(k, &board);
            let r = detect_board(&left, &wrong, &DetectOptions::default());
            match (other, r) {
                // the same markers on a board turned by 90°: ids exist, but no placement fits
                // both the markers and the squares
                (_, Err(Miss::Markers)) | (_, Err(Miss::NotFound)) => {}
                (o, Ok(c)) => panic!("{o}: view {k} labelled {} corners", c.corners.len()),
                (o, Err(e)) => panic!("{o}: view {k}: {e}"),
            }
        }
    }
}

/// `fisheye-stereo calibrate` on dir/left and dir/right, the equidistant model, writing `out`.
fn calibrate_folders(
    dir: &std::path::Path,
    board: &Board,
    out: &std::path::Path,
    extra: &[&std::ffi::OsStr],
) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_fisheye-stereo"))
        .args(["calibrate", "--left-dir"])
        .arg(dir.join("left"))
        .arg("--right-dir")
        .arg(dir.join("right"))
        .args(["--board", &board.to_string(), "--model", "equidistant", "--force", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn calibrate_uses_the_partial_views_and_recovers_the_rig() {
    let dir = tmp("calibrate");
    let board = board();
    let scene = RimScene::new(&board, 16, 8, 21);
    common::render_folders(&dir, &scene, &board);
    let out = dir.join("calibration.json");
    let obs = dir.join("observations.json");
    let report = dir.join("report");
    let run = calibrate_folders(
        &dir,
        &board,
        &out,
        &["--observations-out".as_ref(), obs.as_os_str(), "--report".as_ref(), report.as_os_str()],
    );
    let text = format!("{}{}", String::from_utf8_lossy(&run.stdout), String::from_utf8_lossy(&run.stderr));
    eprintln!("{text}");
    assert!(run.status.success(), "{text}");
    let observations = fisheye_stereo::calib::Observations::load(&obs).unwrap();
    let partial =
        observations.views.iter().filter(|v| v.left.len() < board.len() || v.right.len() < board.len()).count();
    let unshared = observations
        .views
        .iter()
        .map(|v| {
            let only = |a: &[fisheye_stereo::calib::Observation], b: &[fisheye_stereo::calib::Observation]| {
                a.iter().filter(|o| !b.iter().any(|r| r.point == o.point)).count()
            };
            only(&v.left, &v.right) + only(&v.right, &v.left)
        })
        .sum::<usize>();
    assert_eq!(observations.target, board.points());
    let est = fisheye_stereo::StereoRig::load(&out).unwrap();
    let truth = &scene.rig;
    let q = est.quality.clone().unwrap();
    let used = q["views_used"].as_u64().unwrap();
    let (r_err, t_err, c_err) = common::rig_errors(&est, truth);
    eprintln!(
        "ChArUco calibration: {used} views used ({partial} partial, {unshared} corners seen by one camera only), model {}, R error {r_err:.4}°, t error {t_err:.3} mm, principal distance error {c_err:.3} px",
        est.left.model
    );
    assert_eq!(used, 16, "every view is used");
    assert!(partial >= 8 && unshared >= 30, "{partial} partial views, {unshared} unshared corners");
    assert!(r_err < 0.02 && t_err < 0.3 && c_err < 0.5, "errors above the bounds");
    // overlays with the ids, one per image
    let overlays = std::fs::read_dir(dir.join("report"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("overlay-"));
    assert_eq!(overlays.count(), 32);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn board_writes_a_printable_png_and_keeps_existing_files() {
    let dir = tmp("board");
    let out = dir.join("board.png");
    let bin = env!("CARGO_BIN_EXE_fisheye-stereo");
    let run = |args: &[&str]| Command::new(bin).args(args).output().unwrap();
    let path = out.to_str().unwrap();
    let ok = run(&["board", "--board", "charuco:5x4:20mm:15mm:DICT_4X4_50", "--out", path, "--dpi", "127"]);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let img = image::open(&out).unwrap().to_luma8();
    // 5 px per mm: the board 100 × 80 mm, the margin 10 mm, 12 mm of caption below
    assert_eq!(img.dimensions(), (600, 560));
    // square (0, 0) black, square (1, 0) white with marker 0's black border inside its rim
    let at = |x_mm: f64, y_mm: f64| img.get_pixel((x_mm * 5.0) as u32, (y_mm * 5.0) as u32).0[0];
    assert_eq!(at(10.0 + 10.0, 10.0 + 10.0), 0);
    assert_eq!(at(10.0 + 21.0, 10.0 + 10.0), 255);
    assert_eq!(at(10.0 + 24.0, 10.0 + 10.0), 0);
    let bytes = std::fs::read(&out).unwrap();
    let at_phys = bytes.windows(4).position(|w| w == b"pHYs").expect("a pHYs chunk");
    assert_eq!(u32::from_be_bytes(bytes[at_phys + 4..at_phys + 8].try_into().unwrap()), 5000);
    let again = run(&["board", "--board", "chessboard:9x6:25", "--out", path]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("exists"), "{}", String::from_utf8_lossy(&again.stderr));
    assert_eq!(std::fs::read(&out).unwrap(), bytes, "the existing file is kept");
    let bad = run(&["board", "--board", "chessboard:9x6:25", "--out", path, "--dpi", "nan", "--force"]);
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--dpi"), "{}", String::from_utf8_lossy(&bad.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn charuco_corners_through_other_lens_models_beyond_180_degrees() {
    use fisheye_stereo::ProjectionModel;
    let board = board();
    for model in [ProjectionModel::Equisolid, ProjectionModel::Ds] {
        let scene = RimScene::with_model(&board, 6, 3, 13, (400.0, 700.0), model);
        let (mut hits, mut visible, mut wrong) = (0, 0, 0);
        for k in 0..scene.poses.len() {
            for (cam, img) in scene.render(k, &board).iter().enumerate() {
                let (rot, off) =
                    fisheye_stereo::testbench::board_views::view_transforms(&scene.rig, &scene.poses[k])[cam];
                let camera = if cam == 0 { &scene.rig.left } else { &scene.rig.right };
                let projected: Vec<Option<DVec2>> =
                    board.points().iter().map(|p| camera.project(rot * *p + off)).collect();
                let found = detect_board(img, &board, &DetectOptions::default()).map(|d| d.corners).unwrap_or_default();
                let (h, v, w, _) = score(&found, &scene.visible_corners(k, cam, &board), &projected);
                (hits, visible, wrong) = (hits + h, visible + v, wrong + w);
            }
        }
        let recall = hits as f64 / visible as f64;
        eprintln!(
            "ChArUco through a 200° {model} rig, 12 images (6 cut): recall {:.1} %, {wrong} mislabelled",
            100.0 * recall
        );
        assert_eq!(wrong, 0, "{model}: mislabelled corners");
        // lower than the equidistant rig: at the rim these lenses squeeze the squares radially
        // (equisolid by cos 50° = 0.64), and a board whose markers all fall below a pixel per
        // bit cannot be placed at all
        assert!(recall >= 0.8, "{model}: recall {recall:.3}");
    }
}

#[test]
fn few_views_of_small_squares_at_the_rim_fit_with_the_defaults() {
    // 8 pairs, 4 at the rim: one σ for every corner refused them (more than 5 % of the
    // corners beyond the limit); weighed by each corner's σ they fit as they are
    let dir = tmp("few");
    let board = board();
    let scene = RimScene::new(&board, 8, 4, 7);
    common::render_folders(&dir, &scene, &board);
    let out = dir.join("calibration.json");
    let calibrate = |extra: &[&str]| {
        let extra: Vec<&std::ffi::OsStr> = extra.iter().map(|a| a.as_ref()).collect();
        calibrate_folders(&dir, &board, &out, &extra)
    };
    let fitted = calibrate(&[]);
    assert!(fitted.status.success(), "{}", String::from_utf8_lossy(&fitted.stderr));
    let est = fisheye_stereo::StereoRig::load(&out).unwrap();
    let t_err = (est.relative.translation - scene.rig.relative.translation).length();
    let c_err = (est.left.cx - scene.rig.left.cx).abs().max((est.right.cy - scene.rig.right.cy).abs());
    let sigma0 = est.quality.as_ref().and_then(|q| q["sigma0_px"].as_f64()).unwrap();
    eprintln!(
        "8 ChArUco pairs, defaults: t error {t_err:.3} mm, principal distance error {c_err:.3} px, σ̂0 {sigma0:.3}"
    );
    assert!(t_err < 0.3 && c_err < 0.5);
    let bad = calibrate(&["--max-outlier-fraction", "0.9"]);
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--max-outlier-fraction"));
    let _ = std::fs::remove_dir_all(&dir);
}
