//! Calibration that weighs each corner (its σ from the detector): rendered ChArUco and
//! chessboard sets through a 200° rig with half the views at the rim fit with the defaults,
//! pick the true model and recover the rig; a wrong model is refused or loses.

use fisheye_stereo::calib::calibrate::{calibrate, CalibrationOptions, DistortionTerms};
use fisheye_stereo::calib::{log_so3, Observations, View};
use fisheye_stereo::detect::{detect_board, Board, DetectOptions};
use fisheye_stereo::testbench::board_views::RimScene;
use fisheye_stereo::testbench::sweep::parameters_within_3_sigma;
use fisheye_stereo::ProjectionModel;

/// The observations the detector gives on every rendered view of `scene` (σ per corner).
fn observations(scene: &RimScene, board: &Board) -> Observations {
    let mut views = Vec::new();
    for k in 0..scene.poses.len() {
        let images = scene.render(k, board);
        let sides = images.map(|img| match detect_board(&img, board, &DetectOptions::default()) {
            Ok(found) => found.observations(),
            Err(_) => Vec::new(),
        });
        let [left, right] = sides;
        views.push(View { name: format!("view{k:02}"), left, right });
    }
    Observations {
        image_size: [scene.rig.left.image_size, scene.rig.right.image_size],
        units: "mm".into(),
        target: board.points(),
        views,
    }
}

#[test]
fn rim_sets_fit_with_the_defaults_and_recover_the_rig() {
    for (spec, views, seed, band) in
        [("charuco:11x8:30mm:22mm:DICT_4X4_50", 12, 4401, (88.0, 104.0)), ("chessboard:8x6:35", 12, 4402, (70.0, 86.0))]
    {
        let board: Board = spec.parse().unwrap();
        let scene =
            RimScene::with_rim_band(&board, views, views / 2, seed, (400.0, 800.0), ProjectionModel::Equidistant, band);
        let obs = observations(&scene, &board);
        let n: usize = obs.views.iter().map(|v| v.left.len() + v.right.len()).sum();
        let cal = calibrate(&obs, &CalibrationOptions::default()).unwrap_or_else(|e| panic!("{spec}: {e}"));
        let truth = &scene.rig;
        let rot = log_so3(cal.rig.relative.rotation * truth.relative.rotation.transpose()).length().to_degrees();
        let t = (cal.rig.relative.translation - truth.relative.translation).length();
        let c = [
            cal.rig.left.cx - truth.left.cx,
            cal.rig.left.cy - truth.left.cy,
            cal.rig.right.cx - truth.right.cx,
            cal.rig.right.cy - truth.right.cy,
        ]
        .map(f64::abs)
        .into_iter()
        .fold(0.0, f64::max);
        eprintln!(
            "{spec}: {n} corners, model {} {}, σ̂0 {:.3}, rms {:.3} px, {} outliers, {} views skipped; rotation {rot:.4}°, translation {t:.3} mm, principal distances {c:.3} px",
            cal.rig.left.model,
            cal.distortion_terms,
            cal.fit.sigma0,
            cal.fit.rms,
            cal.outliers.len(),
            cal.views_skipped.len()
        );
        let (within, total) = parameters_within_3_sigma(&cal, truth);
        eprintln!("  {within}/{total} parameters within 3σ; σ̂0 per model: {:?}", cal.model_table);
        assert_eq!(cal.rig.left.model, ProjectionModel::Equidistant, "{spec}: the true model");
        assert!(rot < 0.02 && t < 0.3 && c < 0.5, "{spec}: rotation {rot:.4}°, translation {t:.3} mm, c {c:.3} px");
        assert!(10 * within >= 9 * total, "{spec}: {within}/{total} parameters within 3σ");
        // σ̂0 is the variance factor of the detector's σ: about 1 where they are right, and
        // then no common σ is added to them
        assert!((0.6..1.05).contains(&cal.fit.sigma0), "{spec}: σ̂0 {:.3}", cal.fit.sigma0);
        assert_eq!(cal.common_sigma, 0.0, "{spec}");
        // a wrong model: the same corners as stereographic without distortion are refused or
        // lose by far (and perspective cannot image the rim at all)
        for (model, terms) in [
            (ProjectionModel::Stereographic, DistortionTerms::None),
            (ProjectionModel::Perspective, DistortionTerms::Radial),
        ] {
            let forced =
                CalibrationOptions { model: Some(model), distortion: Some(terms), ..CalibrationOptions::default() };
            match calibrate(&obs, &forced) {
                Err(e) => eprintln!("  {model} {terms}: refused: {e}"),
                Ok(w) => {
                    // fitted alone, its σ̂0 is 1 by the common σ it needs (which says how wrong it is)
                    eprintln!(
                        "  {model} {terms}: rms {:.3} px, common σ {:.3} px (the default: rms {:.3} px, common σ {:.3} px)",
                        w.fit.rms, w.common_sigma, cal.fit.rms, cal.common_sigma
                    );
                    assert!(w.fit.rms > 3.0 * cal.fit.rms, "{spec}: {model} {terms} fits with rms {:.3} px", w.fit.rms);
                }
            }
        }
    }
}
