//! Chessboard detection (issue 4): board strings, the labelling of detector grids, corner
//! accuracy on rendered fish-eye boards with known corners, images → observations →
//! calibration against the truth, bad input, and the real fish-eye set (FISHEYE_DATA).

// The reference values are copied digit for digit from SOURCE.md.
#![allow(clippy::excessive_precision)]

use fisheye_stereo::calib::calibrate::{calibrate, CalibrationOptions};
use fisheye_stereo::detect::{
    detect_board, detect_folders, label_corners, pair_folders, Board, DetectOptions, GridCorner, LabelError, Refinement,
};
use fisheye_stereo::testbench::board_views::{
    corner_truth, render_board, render_stereo_views, view_transforms, RenderOptions,
};
use fisheye_stereo::testbench::synth::{generate, Board as SynthBoard, SynthConfig};
use fisheye_stereo::{Camera, ProjectionModel, StereoRig};
use glam::{DMat3, DVec2, DVec3};
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fisheye-detect-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn board_strings_parse_or_name_the_problem() {
    let b: Board = "chessboard:9x6:24.23".parse().unwrap();
    assert_eq!((b.cols, b.rows, b.square), (9, 6, 24.23));
    let m: Board = "chessboard:9x6:0.02423m".parse().unwrap();
    assert!((m.square - 24.23).abs() < 1e-9);
    let c: Board = "Chessboard:11X8:3cm".parse().unwrap();
    assert_eq!((c.cols, c.rows, c.square), (11, 8, 30.0));
    assert_eq!(b.points().len(), 54);
    assert_eq!(b.points()[10], DVec3::new(24.23, 24.23, 0.0)); // j fastest: point 10 = (1, 1)
    for bad in [
        "chessboard:9x6",
        "charuco:9x6:20",
        "chessboard:9by6:20",
        "chessboard:2x6:20",
        "chessboard:9x6:-1",
        "chessboard:9x6:abc",
    ] {
        let e = bad.parse::<Board>().expect_err(bad).to_string();
        assert!(e.contains("board") && e.contains(bad), "{bad}: {e}");
    }
}

/// A synthetic detector output: the 9×6 board's corners at pixel (40 + 30 j', 50 + 30 i')
/// after turning the board, labelled from the visual top-left as calib-targets does; and a
/// cell sampler that knows which cells are black.
fn fake_grid(quarter: u8, transpose_labels: bool) -> (Vec<GridCorner>, Vec<DVec2>, impl Fn(DVec2) -> Option<f64>) {
    let board = Board::new(9, 6, 20.0).unwrap();
    // board point (j, i) → image position for a board turned by `quarter` × 90°
    let place = move |j: f64, i: f64| -> DVec2 {
        let (x, y) = match quarter % 4 {
            0 => (j, i),
            1 => (5.0 - i, j),
            2 => (8.0 - j, 5.0 - i),
            _ => (i, 8.0 - j),
        };
        DVec2::new(40.0 + 30.0 * x, 50.0 + 30.0 * y)
    };
    let truth: Vec<DVec2> = (0..54).map(|k| place((k % 9) as f64, (k / 9) as f64)).collect();
    let (minx, miny) = truth.iter().fold((f64::MAX, f64::MAX), |a, p| (a.0.min(p.x), a.1.min(p.y)));
    let corners = truth
        .iter()
        .map(|p| {
            let (u, v) = (((p.x - minx) / 30.0).round() as i32, ((p.y - miny) / 30.0).round() as i32);
            let (u, v) = if transpose_labels { (v, u) } else { (u, v) };
            GridCorner { u: u + 3, v: v - 2, pixel: *p }
        })
        .collect();
    // The cell whose centre is at image p: invert `place` and check the board parity.
    let inverse: Vec<(DVec2, f64)> = (0..8)
        .flat_map(|j| (0..5).map(move |i| (j, i)))
        .map(|(j, i)| {
            let c = (place(j as f64, i as f64) + place(j as f64 + 1.0, i as f64 + 1.0)) * 0.5;
            (c, if (i + j) % 2 == 0 { 20.0 } else { 230.0 })
        })
        .collect();
    let sampler = move |p: DVec2| inverse.iter().find(|(c, _)| (*c - p).length() < 3.0).map(|(_, g)| *g);
    let _ = board;
    (corners, truth, sampler)
}

#[test]
fn labels_follow_the_board_whatever_its_turn_and_the_detector_labelling() {
    let board = Board::new(9, 6, 20.0).unwrap();
    for quarter in 0..4 {
        for transpose in [false, true] {
            let (corners, truth, sampler) = fake_grid(quarter, transpose);
            let labelled = label_corners(&corners, &board, sampler).unwrap();
            assert_eq!(labelled.len(), 54);
            for (k, p) in &labelled {
                assert!(
                    (*p - truth[*k]).length() < 1e-9,
                    "turn {quarter}, transposed {transpose}: point {k} at {p}, truth {}",
                    truth[*k]
                );
            }
        }
    }
}

#[test]
fn a_false_edge_corner_is_trimmed_and_partial_or_oversized_grids_are_refused() {
    let board = Board::new(9, 6, 20.0).unwrap();
    let (mut corners, truth, sampler) = fake_grid(0, false);
    // one false corner beside the last column, as calib-targets sometimes adds
    let last = corners.iter().map(|c| c.u).max().unwrap();
    corners.push(GridCorner { u: last + 1, v: corners[20].v, pixel: DVec2::new(330.0, 110.0) });
    let labelled = label_corners(&corners, &board, &sampler).unwrap();
    assert_eq!(labelled.len(), 54);
    assert!(labelled.iter().all(|(k, p)| (*p - truth[*k]).length() < 1e-9));
    // a missing column: partial
    let (all, _, sampler2) = fake_grid(0, false);
    let min_u = all.iter().map(|c| c.u).min().unwrap();
    let partial: Vec<GridCorner> = all.iter().copied().filter(|c| c.u != min_u).collect();
    assert_eq!(label_corners(&partial, &board, &sampler2), Err(LabelError::Partial { found: (8, 6) }));
    // two full extra columns: too large
    let (mut wide, _, sampler3) = fake_grid(0, false);
    let extra: Vec<GridCorner> = wide
        .iter()
        .filter(|c| c.u == last)
        .flat_map(|c| {
            [1, 2].map(|d| GridCorner { u: c.u + d, v: c.v, pixel: c.pixel + DVec2::new(30.0 * d as f64, 0.0) })
        })
        .collect();
    wide.extend(extra);
    assert!(matches!(label_corners(&wide, &board, &sampler3), Err(LabelError::TooLarge { .. })));
    // no colour contrast: the 180° turn cannot be told
    let (corners, _, _) = fake_grid(0, false);
    assert_eq!(label_corners(&corners, &board, |_| Some(128.0)), Err(LabelError::Orientation));
}

fn cameras(rig: &StereoRig) -> [&Camera; 2] {
    [&rig.left, &rig.right]
}

/// Detected corners vs the truth: (errors of matched points, number of label mistakes).
fn corner_errors(
    img: &image::GrayImage,
    truth: &[Option<DVec2>],
    board: &Board,
    refinement: Refinement,
) -> Option<(Vec<f64>, usize)> {
    let found = detect_board(img, board, &DetectOptions { refinement }).ok()?;
    let mut errors = Vec::new();
    let mut wrong = 0;
    for (k, p) in &found.corners {
        match truth[*k] {
            Some(t) if (*p - t).length() < 1.5 => errors.push((*p - t).length()),
            _ => wrong += 1,
        }
    }
    Some((errors, wrong))
}

fn stats(mut e: Vec<f64>) -> (f64, f64, f64) {
    e.sort_by(|a, b| a.total_cmp(b));
    let n = e.len();
    (e[n / 2], e[n * 95 / 100], (e.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt())
}

/// A 200° rig of `model` viewing a 9×6 board of 24.23 mm, exact corners (the noise is in
/// the rendered images), radial distortion only (the calibrations below estimate k1..k3;
/// tangential terms would move the principal point).
fn board_rig(model: ProjectionModel, image_size: [u32; 2], views: usize, seed: u64) -> SynthConfig {
    SynthConfig {
        model,
        half_fov_deg: 100.0,
        image_size,
        board: SynthBoard::Planar { cols: 9, rows: 6, square: 24.23 },
        noise_px: 0.0,
        views,
        baseline: 110.0,
        seed,
        distortion: fisheye_stereo::Distortion { k1: 0.01, k2: -0.003, k3: 0.0, k4: 0.0, p1: 0.0, p2: 0.0 },
        ..Default::default()
    }
}

#[test]
fn refined_corners_are_closer_to_the_truth_than_the_detectors_on_rendered_fisheye_boards() {
    // a 200° equisolid lens: boards reach the rim, where squares are a few pixels wide
    let board = Board::new(9, 6, 24.23).unwrap();
    let data = generate(&board_rig(ProjectionModel::Equisolid, [960, 720], 6, 3));
    let (mut raw, mut refined, mut images, mut wrong) = (Vec::new(), Vec::new(), 0, 0);
    for (v, pose) in data.poses.iter().enumerate() {
        for (c, (rot, off)) in view_transforms(&data.rig, pose).into_iter().enumerate() {
            let cam = cameras(&data.rig)[c];
            let img =
                render_board(cam, rot, off, &board, &RenderOptions { seed: (2 * v + c) as u64, ..Default::default() });
            let truth = corner_truth(cam, rot, off, &board);
            if let (Some((a, wa)), Some((b, wb))) = (
                corner_errors(&img, &truth, &board, Refinement::Detector),
                corner_errors(&img, &truth, &board, Refinement::Saddle),
            ) {
                images += 1;
                wrong += wa + wb;
                raw.extend(a);
                refined.extend(b);
            }
        }
    }
    let (rm, rp, rr) = stats(raw);
    let (fm, fp, fr) = stats(refined.clone());
    eprintln!("rendered boards, {images} images: detector median {rm:.3} p95 {rp:.3} rms {rr:.3} px; refined median {fm:.3} p95 {fp:.3} rms {fr:.3} px");
    assert!(images >= 6, "the board was found in only {images} images");
    assert_eq!(wrong, 0, "labels that do not match the truth");
    assert!(fm < 0.08 && fr < 0.1, "refined corners: median {fm:.3}, rms {fr:.3} px");
    assert!(fr < 0.7 * rr, "refinement must beat the detector: {fr:.3} vs {rr:.3} px rms");
}

/// Render a stereo set into `dir/left`, `dir/right` (some views as 16-bit PNG and TIFF).
fn render_folders(dir: &Path, data: &fisheye_stereo::testbench::synth::SynthData, board: &Board) {
    for side in ["left", "right"] {
        std::fs::create_dir_all(dir.join(side)).unwrap();
    }
    let images = render_stereo_views(&data.rig, &data.poses, board, &RenderOptions::default());
    for (v, pair) in images.into_iter().enumerate() {
        for (c, img) in pair.into_iter().enumerate() {
            let side = ["left", "right"][c];
            match v % 4 {
                1 => {
                    let wide =
                        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(img.width(), img.height(), |x, y| {
                            image::Luma([img.get_pixel(x, y).0[0] as u16 * 257])
                        });
                    wide.save(dir.join(side).join(format!("{side}_{v}.png"))).unwrap();
                }
                2 => image::DynamicImage::ImageLuma8(img)
                    .to_rgb8()
                    .save(dir.join(side).join(format!("{side}_{v}.tif")))
                    .unwrap(),
                _ => img.save(dir.join(side).join(format!("{side}_{v}.png"))).unwrap(),
            }
        }
    }
}

#[test]
fn images_to_calibration_recovers_the_rendered_rig() {
    let dir = tmp("e2e");
    let board = Board::new(9, 6, 24.23).unwrap();
    let data = generate(&board_rig(ProjectionModel::Equidistant, [800, 600], 14, 5));
    render_folders(&dir, &data, &board);
    // a file that is no image, and one that is a truncated PNG: named, skipped, no panic
    std::fs::write(dir.join("left").join("left_99.png"), b"not an image").unwrap();
    std::fs::write(
        dir.join("right").join("right_99.png"),
        &std::fs::read(dir.join("right").join("right_0.png")).unwrap()[..500],
    )
    .unwrap();
    let (pairs, warnings) = pair_folders(&dir.join("left"), &dir.join("right")).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(pairs.len(), data.poses.len() + 1);
    assert!(pairs
        .iter()
        .all(|p| p.left.file_stem().unwrap().to_string_lossy()[5..]
            == p.right.file_stem().unwrap().to_string_lossy()[6..]));
    let done = std::sync::atomic::AtomicUsize::new(0);
    let found = detect_folders(&pairs, &board, &DetectOptions::default(), &|| {
        done.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    })
    .unwrap();
    assert_eq!(done.into_inner(), 2 * pairs.len(), "progress once per image");
    let bad = found.skipped.iter().find(|(n, _)| n == "left_99.png").expect("the broken pair is skipped by name");
    assert!(bad.1.contains("left_99.png") && bad.1.contains("right_99.png"), "{}", bad.1);
    eprintln!("skipped: {:?}\nwarnings: {:?}", found.skipped, found.warnings);
    let used = found.observations.views.len();
    assert!(used + 3 >= data.poses.len(), "only {used} of {} rendered views detected", data.poses.len());
    let mut cal = calibrate(&found.observations, &CalibrationOptions::default()).unwrap();
    cal.add_skipped_views(&found.skipped);
    let q = cal.rig.quality.clone().unwrap();
    assert!(q["views_skipped"].as_array().unwrap().iter().any(|v| v["name"] == "left_99.png"));
    let (truth, est) = (&data.rig, &cal.rig);
    let baseline_err = (est.relative.translation - truth.relative.translation).length();
    let rot_err = (est.relative.rotation.transpose() * truth.relative.rotation - DMat3::IDENTITY)
        .abs()
        .to_cols_array()
        .iter()
        .fold(0.0f64, |a, b| a.max(*b))
        .to_degrees();
    let c_err = (est.left.cx - truth.left.cx).abs().max((est.right.cx - truth.right.cx).abs());
    let h_err = (est.left.xh - truth.left.xh).abs().max((est.left.yh - truth.left.yh).abs());
    let sd = |side: &str, k: &str| q["std"][side][k].as_f64().unwrap();
    let h_sd = sd("left", "xh").max(sd("left", "yh"));
    eprintln!(
        "rendered {used} views: principal point σ {h_sd:.3} px, model {}, rms {:.3} px, σ̂0 {:.3}, t error {baseline_err:.3} mm, R error {rot_err:.4}°, c error {c_err:.3} px, principal point error {h_err:.3} px",
        est.left.model, cal.fit.rms, cal.fit.sigma0
    );
    assert!(cal.fit.rms < 0.12, "rms {:.3}", cal.fit.rms);
    assert!(baseline_err < 0.1 && rot_err < 0.02 && c_err < 0.2 && h_err < 0.1, "errors above the bounds");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_folders_give_clear_errors() {
    let dir = tmp("bad");
    let (l, r) = (dir.join("l"), dir.join("r"));
    std::fs::create_dir_all(&l).unwrap();
    std::fs::create_dir_all(&r).unwrap();
    let e = pair_folders(&l, &r).unwrap_err().to_string();
    assert!(e.contains("holds no image") && e.contains(&l.display().to_string()), "{e}");
    let e = pair_folders(&dir.join("missing"), &r).unwrap_err().to_string();
    assert!(e.contains("missing"), "{e}");
    // counts differ and names do not pair: error naming both
    let blank = image::GrayImage::from_pixel(64, 48, image::Luma([128]));
    for n in ["a1", "a2", "a3"] {
        blank.save(l.join(format!("{n}.png"))).unwrap();
    }
    for n in ["xyz", "uvw"] {
        blank.save(r.join(format!("{n}.png"))).unwrap();
    }
    let e = pair_folders(&l, &r).unwrap_err().to_string();
    assert!(e.contains("3 images") && e.contains("2"), "{e}");
    // names pair up but one is missing on the right: a named warning
    std::fs::remove_file(r.join("xyz.png")).unwrap();
    std::fs::remove_file(r.join("uvw.png")).unwrap();
    for n in ["b1", "b2"] {
        blank.save(r.join(format!("{n}.png"))).unwrap();
    }
    let (pairs, warnings) = pair_folders(&l, &r).unwrap();
    assert_eq!(pairs.len(), 2);
    assert!(warnings.len() == 1 && warnings[0].contains("a3.png"), "{warnings:?}");
    // a board that is never found
    let board = Board::new(9, 6, 20.0).unwrap();
    let e = detect_folders(&pairs, &board, &DetectOptions::default(), &|| {}).unwrap_err().to_string();
    assert!(e.contains("found in none of the 4 images") && e.contains("inner corners"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn data_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(std::env::var_os("FISHEYE_DATA")?).join("sourishg-fisheye-stereo");
    dir.join("SOURCE.md").exists().then_some(dir)
}

#[test]
fn real_fisheye_pairs_calibrate_at_least_as_well_as_opencv() {
    let Some(dir) = data_dir() else {
        eprintln!("FISHEYE_DATA not set (or no sourishg-fisheye-stereo in it): detection on real images NOT tested");
        return;
    };
    let board: Board = "chessboard:9x6:24.23".parse().unwrap();
    let (pairs, warnings) = pair_folders(&dir.join("left"), &dir.join("right")).unwrap();
    assert!(warnings.is_empty() && pairs.len() == 29, "{warnings:?}");
    assert!(pairs
        .iter()
        .all(|p| p.left.file_name().unwrap().to_string_lossy()[4..]
            == p.right.file_name().unwrap().to_string_lossy()[5..]));
    let found = detect_folders(&pairs, &board, &DetectOptions::default(), &|| {}).unwrap();
    let images = found
        .views
        .iter()
        .map(|v| v.left.corners().is_some() as usize + v.right.corners().is_some() as usize)
        .sum::<usize>();
    eprintln!("board found in {images}/58 images in {:.2} s", found.seconds);
    assert!(images >= 56, "board found in only {images} of 58 images");
    let cal = calibrate(&found.observations, &CalibrationOptions::default()).unwrap();
    let baseline = cal.rig.relative.translation.length();
    eprintln!("real set: common σ {:.4} px; warnings {:?}", cal.common_sigma, cal.warnings);
    eprintln!(
        "real set: model {}, rms {:.3} px, σ̂0 {:.3}, {} views used, skipped {:?}, {} outliers, baseline {baseline:.2} mm",
        cal.rig.left.model,
        cal.fit.rms,
        cal.fit.sigma0,
        cal.views_used.len(),
        cal.views_skipped,
        cal.outliers.len()
    );
    // SOURCE.md: OpenCV 5.1 findChessboardCorners + cornerSubPix + fisheye.stereoCalibrate
    // reached RMS 0.488 px on these images; the reference T has |T| = 109.96 mm.
    let reference_t =
        DVec3::new(-1.0995575263878363e-01, 4.3325053142132761e-04, 1.0159552508102005e-03).length() * 1000.0;
    assert!(cal.fit.rms <= 0.488, "rms {:.3} px above OpenCV's 0.488", cal.fit.rms);
    // like with like: OpenCV's 0.488 px is over every corner it found, none rejected; the same
    // model and terms refitted here with no point rejected (every detected corner counts)
    let every_corner = CalibrationOptions {
        model: Some(cal.rig.left.model),
        distortion: Some(cal.distortion_terms),
        outlier_sigmas: f64::INFINITY,
        max_outlier_fraction: 0.5,
        ..CalibrationOptions::default()
    };
    let all = calibrate(&found.observations, &every_corner).unwrap();
    let n_all: usize = all.residuals.len();
    eprintln!(
        "real set, no corner rejected: rms {:.3} px over {n_all} corners ({} views used, skipped {:?}); OpenCV 0.488 px over its corners of 29 pairs",
        all.fit.rms,
        all.views_used.len(),
        all.views_skipped
    );
    assert!(all.outliers.is_empty());
    assert!(all.fit.rms <= 0.488, "rms {:.3} px over every corner, above OpenCV's 0.488", all.fit.rms);
    // at least as good as the radial-only default before `--distortion auto` (0.310 px) and
    // as one σ for every corner before the detector's per-corner σ (0.295 px)
    assert!(cal.fit.rms <= 0.2955, "rms {:.4} px above the one-σ default's 0.295", cal.fit.rms);
    // the trusted field: the fitted polynomials stop increasing somewhere; the default virtual
    // camera then samples nothing beyond (the folded rings of lens housing and mirrored board)
    eprintln!(
        "real set: distortion {}, trusted field left {:.1}°, right {:.1}°, target seen up to {:.1}° / {:.1}°",
        cal.distortion_terms,
        cal.rig.left.max_angle.to_degrees(),
        cal.rig.right.max_angle.to_degrees(),
        cal.max_observed_angle[0].to_degrees(),
        cal.max_observed_angle[1].to_degrees()
    );
    let open_cam = |c: &fisheye_stereo::Camera| fisheye_stereo::Camera { max_angle: c.domain_angle(), ..*c };
    let open_rig =
        fisheye_stereo::StereoRig { left: open_cam(&cal.rig.left), right: open_cam(&cal.rig.right), ..cal.rig.clone() };
    let model = fisheye_stereo::RectificationModel::EpipolarEquidistant;
    let rect = fisheye_stereo::VirtualStereo::for_rig(&cal.rig, model, &Default::default()).unwrap();
    let rect_open = fisheye_stereo::VirtualStereo::for_rig(&open_rig, model, &Default::default()).unwrap();
    // (pixels with a source from beyond the fold, pixels with a source)
    let count = |c: &fisheye_stereo::Camera, r: &fisheye_stereo::VirtualStereo, side: fisheye_stereo::Side| {
        let map = fisheye_stereo::rectify::cpu::rectify_map(c, r, side);
        let limit = cal.rig.camera(side).max_angle;
        let mut n = (0, 0);
        for y in 0..r.size[1] {
            for x in 0..r.size[0] {
                if map.get(x, y).is_some() {
                    let ray = r.camera_ray(side, glam::DVec2::new(x as f64, y as f64)).unwrap();
                    n.0 += ((ray.x * ray.x + ray.y * ray.y).sqrt().atan2(ray.z) > limit) as usize;
                    n.1 += 1;
                }
            }
        }
        n
    };
    for side in fisheye_stereo::Side::BOTH {
        let cam = cal.rig.camera(side);
        let before = count(&open_cam(cam), &rect_open, side);
        let given = count(cam, &rect_open, side);
        let default = count(cam, &rect, side);
        eprintln!(
            "real set {}: trusting the polynomial everywhere, {} of {} rectified pixels come from beyond the fold \
             ({}×{} virtual); cut: {} with that virtual camera, {} of {} with the default ({}×{})",
            side.name(),
            before.0,
            before.1,
            rect_open.size[0],
            rect_open.size[1],
            given.0,
            default.0,
            default.1,
            rect.size[0],
            rect.size[1]
        );
        assert_eq!((given.0, default.0), (0, 0));
    }
    // no farther from the source's reference than with one σ for every corner (109.64 mm)
    assert!((baseline - reference_t).abs() <= 0.325, "baseline {baseline:.2} mm vs reference {reference_t:.2} mm");
    assert!(cal.views_used.len() >= 25);
    let (l, r) = (&cal.rig.left, &cal.rig.right);
    // principal distance and point agree with the reference K1/K2 (fx ≈ 227.5/226.9, c ≈ (472.4, 307.4)/(477.8, 296.2));
    // the reference has no decentering terms, which --distortion auto selects here (p ≈ 1e-3)
    // and which move c by about 3 px
    assert!((l.cx - 227.5).abs() < 4.5 && (r.cx - 226.9).abs() < 4.5, "c {} {}", l.cx, r.cx);
    assert!(
        (l.xh - 472.4).abs() < 3.0
            && (l.yh - 307.4).abs() < 3.0
            && (r.xh - 477.8).abs() < 3.0
            && (r.yh - 296.2).abs() < 3.0
    );
    // every model × term set converged or was refused for a stated reason other than the
    // iteration limit (ucm, eucm and ds with radtan crawl ≈ 350 iterations here), and
    // model selection weighed them all
    for m in &cal.selection {
        for c in &m.candidates {
            let why = c.fit.as_ref().err().map(String::as_str).unwrap_or("");
            eprintln!("real set: {} {}: {}", m.model, c.terms, if why.is_empty() { &c.verdict } else { why });
            assert!(!why.contains("did not converge"), "{} {}: {why}", m.model, c.terms);
        }
        if let Err(why) = &m.sigma0 {
            assert!(!why.contains("did not converge"), "{}: {why}", m.model);
        }
    }
    for model in [
        fisheye_stereo::ProjectionModel::Ucm,
        fisheye_stereo::ProjectionModel::Eucm,
        fisheye_stereo::ProjectionModel::Ds,
    ] {
        let m = cal.selection.iter().find(|m| m.model == model).unwrap();
        let radtan = m.candidates.iter().find(|c| c.terms == fisheye_stereo::calib::calibrate::DistortionTerms::RadTan);
        assert!(radtan.is_some_and(|c| c.fit.is_ok()), "{model} radtan not fitted");
    }
    // the export tries every model each format offers: written within the tolerance, or
    // each candidate listed with its error
    let out = std::env::temp_dir().join(format!("fisheye-real-export-{}", std::process::id()));
    for (format, names) in [
        (
            fisheye_stereo::interop::Format::Kalibr,
            &["pinhole-equi", "pinhole-radtan", "omni-radtan", "eucm-none", "ds-none"][..],
        ),
        (fisheye_stereo::interop::Format::Basalt, &["kb4", "ds", "eucm", "pinhole"][..]),
        (fisheye_stereo::interop::Format::OpenCv, &["cv::fisheye", "pinhole k1 k2 p1 p2 k3"][..]),
        (fisheye_stereo::interop::Format::Mrcal, &["LENSMODEL_OPENCV5", "LENSMODEL_STEREOGRAPHIC"][..]),
    ] {
        let path = out.join(format.name());
        match fisheye_stereo::interop::write(&cal.rig, format, &path, &Default::default()) {
            Ok((_, notes)) => eprintln!("real set → {}: {notes:?}", format.name()),
            Err(e) => {
                let e = e.to_string();
                eprintln!("real set → {}: {e}", format.name());
                for n in names {
                    assert!(e.contains(n) && e.contains("px at most"), "{}: {n} not listed: {e}", format.name());
                }
                assert!(!path.exists());
            }
        }
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn low_contrast_and_turned_boards_are_found_and_labelled() {
    // a dim board (55 grey levels between black and white) in a 190° equidistant view, turned
    // by 90° and 180° in the image: the labels must stay those of the truth
    let board = Board::new(9, 6, 24.23).unwrap();
    let data = generate(&board_rig(ProjectionModel::Equidistant, [800, 600], 4, 21));
    let dim = RenderOptions { black: 95.0, white: 150.0, background: 120.0, ..Default::default() };
    let (mut found, mut visible) = (0, 0);
    for (v, pose) in data.poses.iter().enumerate() {
        for quarter in 0..3 {
            // turn the board about its own normal by quarter × 90° (about its centre)
            let centre = DVec3::new(4.0 * 24.23, 2.5 * 24.23, 0.0);
            let spin = DMat3::from_rotation_z(quarter as f64 * std::f64::consts::FRAC_PI_2);
            let (r, t) = *pose;
            let rot = r * spin;
            let off = -(r * t) + r * (centre - spin * centre);
            let img = render_board(
                &data.rig.left,
                rot,
                off,
                &board,
                &RenderOptions { seed: (v * 3 + quarter) as u64, ..dim },
            );
            let truth = corner_truth(&data.rig.left, rot, off, &board);
            let whole = truth.iter().all(|t| t.is_some());
            visible += whole as usize;
            if let Err(m) = detect_board(&img, &board, &DetectOptions::default()) {
                eprintln!(
                    "view {v}, turn {quarter}: {m} ({} of 54 corners in the image)",
                    truth.iter().flatten().count()
                );
                assert!(!whole, "view {v}, turn {quarter}: the whole board is in the image but was not taken: {m}");
            }
            if let Some((errors, wrong)) = corner_errors(&img, &truth, &board, Refinement::Saddle) {
                assert_eq!(wrong, 0, "view {v}, turn {quarter}: labels differ from the truth");
                let (median, _, _) = stats(errors);
                assert!(median < 0.15, "view {v}, turn {quarter}: median error {median:.3} px");
                found += 1;
            }
        }
    }
    eprintln!("dim boards found in {found} of {} images ({visible} show the whole board)", 3 * data.poses.len());
    assert!(visible >= 6 && found >= visible, "{found} found, {visible} whole boards");
}
