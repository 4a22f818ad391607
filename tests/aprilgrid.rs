//! Kalibr's AprilGrid: the spec and Kalibr's target file, Kalibr's numbering and drawing
//! (checked against Kalibr's own code table and drawing rule), and detection through a 200°
//! rig with half the views cut by the image circle, against the exact corners.

use fisheye_stereo::detect::printable::{board_is_black, render_printable};
use fisheye_stereo::detect::{detect_board, Board, DetectOptions};
use fisheye_stereo::testbench::board_views::RimScene;

/// The first codes of Kalibr's tag36h11 table (`kalibr_create_target_pdf`, from the AprilTags
/// C++ library); Kalibr draws bit cell (x, y) of the upright tag (y from the top) black where
/// bit 35 − (6y + x) of the code is 0, inside a 2-bit black border.
const KALIBR_T36H11: [u64; 4] = [0xd5d628584, 0xd97f18b49, 0xdd280910e, 0xe479e9c98];

fn kalibr_black(id: usize, x: usize, y: usize) -> bool {
    (KALIBR_T36H11[id] >> (35 - (6 * y + x))) & 1 == 0
}

#[test]
fn specs_and_kalibr_target_files_parse_or_name_the_problem() {
    let b: Board = "aprilgrid:6x6:88mm:0.3".parse().unwrap();
    let g = *b.aprilgrid().unwrap();
    assert_eq!((g.tag_cols, g.tag_rows, g.tag_size, g.spacing), (6, 6, 88.0, 0.3));
    assert_eq!((b.cols, b.rows, b.len()), (12, 12, 144));
    assert_eq!(b.to_string(), "aprilgrid:6x6:88:0.3");
    assert_eq!(b.to_string().parse::<Board>().unwrap(), b);
    assert_eq!("aprilgrid:7x5:2.5cm:0.25".parse::<Board>().unwrap().aprilgrid().unwrap().tag_size, 25.0);

    let dir = std::env::temp_dir().join(format!("fisheye-aprilgrid-yaml-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let yaml = dir.join("aprilgrid.yaml");
    std::fs::write(
        &yaml,
        "target_type: 'aprilgrid' #gridtype\ntagCols: 6               #number of apriltags\ntagRows: 6\ntagSize: 0.088           #size of apriltag, edge to edge [m]\ntagSpacing: 0.3\n",
    )
    .unwrap();
    let from_yaml: Board = yaml.to_str().unwrap().parse().unwrap();
    assert_eq!(from_yaml.cols, 12);
    assert!((from_yaml.aprilgrid().unwrap().tag_size - 88.0).abs() < 1e-9);
    let checker = dir.join("checkerboard.yaml");
    std::fs::write(
        &checker,
        "target_type: 'checkerboard'\ntargetCols: 6\ntargetRows: 7\nrowSpacingMeters: 0.06\ncolSpacingMeters: 0.06\n",
    )
    .unwrap();
    let c: Board = checker.to_str().unwrap().parse().unwrap();
    assert_eq!((c.cols, c.rows, c.square, c.labels_parts()), (6, 7, 60.0, false));

    let wrong = |text: &str| {
        std::fs::write(&yaml, text).unwrap();
        yaml.to_str().unwrap().parse::<Board>().unwrap_err().to_string()
    };
    let e = wrong("target_type: 'aprilgrid'\ntagCols: 6\ntagRows: 6\ntagSize: 88\ntagSpacing: 0.3\n");
    assert!(e.contains("aprilgrid.yaml") && e.contains("metres"), "{e}");
    let e = wrong("target_type: 'aprilgrid'\ntagCols: 6\ntagSize: 0.088\ntagSpacing: 0.3\n");
    assert!(e.contains("tagRows"), "{e}");
    let e = wrong("target_type: 'circlegrid'\n");
    assert!(e.contains("circlegrid"), "{e}");
    let e = "no/such/aprilgrid.yaml".parse::<Board>().unwrap_err().to_string();
    assert!(e.contains("no/such/aprilgrid.yaml"), "{e}");
    for (spec, words) in [
        ("aprilgrid:6x6:88", "four fields"),
        ("aprilgrid:6x6:88:0", "(0, 1]"),
        ("aprilgrid:30x30:10:0.3", "tag36h11 has 587"),
        ("aprilgrid:6:88:0.3", "COLSxROWS"),
    ] {
        let e = spec.parse::<Board>().unwrap_err().to_string();
        assert!(e.contains(words), "{spec}: {e}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn target_points_and_the_printed_grid_are_kalibrs() {
    let board: Board = "aprilgrid:6x6:88mm:0.3".parse().unwrap();
    let points = board.points();
    // point (2·ty + r)·12 + 2·tx + c at (tx·1.3·88 + c·88, ty·1.3·88 + r·88)
    for (tx, ty, c, r) in [(0, 0, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1), (2, 1, 1, 1), (5, 5, 1, 1), (3, 4, 0, 1)] {
        let k = (2 * ty + r) * 12 + 2 * tx + c;
        let (x, y) = (tx as f64 * 1.3 * 88.0 + c as f64 * 88.0, ty as f64 * 1.3 * 88.0 + r as f64 * 88.0);
        assert!((points[k].x - x).abs() < 1e-9 && (points[k].y - y).abs() < 1e-9 && points[k].z == 0.0, "point {k}");
    }
    // the printed page (mm from the pattern's top-left, y down): tags 0–3 along the bottom row,
    // their bits as Kalibr draws them, black corner squares at the tags' corners, white gaps
    let g = *board.aprilgrid().unwrap();
    let (x0, y0, _, y1) = g.extent();
    assert!((x0 + 26.4).abs() < 1e-9 && (y0 + 26.4).abs() < 1e-9);
    let page = |x: f64, y: f64| board_is_black(&board, x - x0, y1 - y).unwrap(); // target → page coordinates
    let bit = 88.0 / 10.0;
    for id in 0..4 {
        let left = id as f64 * 1.3 * 88.0;
        for y in 0..6 {
            for x in 0..6 {
                let (px, py) = (left + (x as f64 + 2.5) * bit, 88.0 - (y as f64 + 2.5) * bit);
                assert_eq!(page(px, py), kalibr_black(id, x, y), "tag {id} bit ({x}, {y})");
            }
        }
        assert!(page(left + 0.5 * bit, 44.0) && page(left + 44.0, 88.0 - 1.5 * bit), "tag {id}'s 2-bit border");
    }
    for (x, y, black) in
        [(-13.2, -13.2, true), (88.0 + 13.2, 88.0 + 13.2, true), (88.0 + 13.2, 44.0, false), (44.0, 88.0 + 13.2, false)]
    {
        assert_eq!(page(x, y), black, "({x}, {y})");
    }
    // the printable PNG at true scale carries the spec and Kalibr's yaml values
    let printable = render_printable(&board, 100.0).unwrap();
    assert!(printable.caption.contains("aprilgrid:6x6:88:0.3") && printable.caption.contains("tagSize 0.088"));
    // six tags, five gaps and the two outer corner squares, and a margin of half a tag each side
    let w_mm = 6.0 * 88.0 + 7.0 * 26.4 + 2.0 * 44.0;
    assert!((printable.size_mm.0 - w_mm).abs() < 1e-9, "{:?}", printable.size_mm);
}

/// Per image of view `k`: (corners in the frame and the field, right ones, wrong ones, errors).
fn score(scene: &RimScene, board: &Board, k: usize) -> Vec<(usize, usize, usize, Vec<f64>)> {
    let images = scene.render(k, board);
    (0..2)
        .map(|cam| {
            let truth = scene.visible_corners(k, cam, board);
            let visible = truth.iter().flatten().count();
            let (mut right, mut wrong, mut errors) = (0, 0, Vec::new());
            if let Ok(found) = detect_board(&images[cam], board, &DetectOptions::default()) {
                for (point, pixel) in &found.corners {
                    match truth[*point] {
                        Some(t) if (t - *pixel).length() < 1.5 => {
                            right += 1;
                            errors.push((t - *pixel).length());
                        }
                        _ => wrong += 1,
                    }
                }
            }
            (visible, right, wrong, errors)
        })
        .collect()
}

#[test]
fn rendered_rim_views_are_detected_without_a_wrong_label() {
    let board: Board = "aprilgrid:6x6:88mm:0.3".parse().unwrap();
    let views = 8;
    let scene = RimScene::at_distances(&board, views, views / 2, 2801, (700.0, 1200.0));
    let (mut visible, mut right, mut wrong, mut errors) = (0, 0, 0, Vec::new());
    for k in 0..views {
        for (v, r, w, e) in score(&scene, &board, k) {
            visible += v;
            right += r;
            wrong += w;
            errors.extend(e);
        }
    }
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    let p95 = errors[errors.len() * 95 / 100];
    let recall = right as f64 / visible as f64;
    eprintln!(
        "AprilGrid rim set ({views} pairs, {} cut): {right}/{visible} corners ({:.1} %), {wrong} wrong, median error {median:.3} px, p95 {p95:.3} px",
        views / 2,
        100.0 * recall
    );
    assert_eq!(wrong, 0, "a mislabelled corner");
    assert!(recall >= 0.95, "recall {recall:.3}");
    assert!(median <= 0.07 && p95 <= 0.15, "median {median:.3}, p95 {p95:.3}");
}
