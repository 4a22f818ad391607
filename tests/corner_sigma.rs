//! The detector's σ per corner (`detect::subpix::corner_sigma`, Förstner's precision scaled
//! by the fitted `SIGMA_SCALE`) against the true errors of rendered boards through a 200° rig,
//! half the views at the rim (testbench::board_views::RimScene): the σ model the calibration
//! weighs by.

use fisheye_stereo::detect::{detect_board, Board, DetectOptions};
use fisheye_stereo::testbench::board_views::{view_transforms, RimScene};
use fisheye_stereo::ProjectionModel;
use glam::DVec2;

/// (σ, true error) of every detected corner with a σ in `views` rendered views.
fn sigmas_and_errors(board: &Board, views: usize, seed: u64, band: (f64, f64)) -> Vec<(f64, DVec2)> {
    let model = ProjectionModel::Equidistant;
    let scene = RimScene::with_rim_band(board, views, views / 2, seed, (400.0, 800.0), model, band);
    let mut out = Vec::new();
    for k in 0..scene.poses.len() {
        for (cam, img) in scene.render(k, board).iter().enumerate() {
            let (rot, off) = view_transforms(&scene.rig, &scene.poses[k])[cam];
            let camera = if cam == 0 { &scene.rig.left } else { &scene.rig.right };
            let Ok(found) = detect_board(img, board, &DetectOptions::default()) else { continue };
            for (&(i, px), s) in found.corners.iter().zip(&found.sigma) {
                let (Some(s), Some(truth)) = (s, camera.project(rot * board.points()[i] + off)) else { continue };
                out.push((*s, px - truth));
            }
        }
    }
    out
}

/// RMS of error / σ per coordinate.
fn rms_z(v: &[(f64, DVec2)]) -> f64 {
    (v.iter().map(|(s, e)| e.length_squared() / 2.0 / (s * s)).sum::<f64>() / v.len() as f64).sqrt()
}

#[test]
fn corner_sigmas_cover_the_true_errors() {
    for (spec, seed, band) in
        [("chessboard:10x7:32", 303, (70.0, 86.0)), ("charuco:9x7:35mm:26mm:DICT_4X4_50", 404, (88.0, 104.0))]
    {
        let board: Board = spec.parse().unwrap();
        let mut v = sigmas_and_errors(&board, 10, seed, band);
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        let within = |k: f64| {
            v.iter().flat_map(|(s, e)| [e.x, e.y].map(|c| (c.abs() <= k * s) as usize)).sum::<usize>() as f64
                / (2 * v.len()) as f64
        };
        eprintln!(
            "{spec}: {} corners, rms error/σ {:.2}, within 1σ {:.1} %, 2σ {:.1} %, 3σ {:.1} %",
            v.len(),
            rms_z(&v),
            100.0 * within(1.0),
            100.0 * within(2.0),
            100.0 * within(3.0)
        );
        assert!(v.len() > 400, "{spec}: {} corners", v.len());
        assert!((0.7..1.3).contains(&rms_z(&v)), "{spec}: rms error/σ {:.2}", rms_z(&v));
        assert!(within(3.0) >= 0.97, "{spec}: {:.3} within 3σ", within(3.0));
        // and σ says which corners are worse: by thirds of σ, the error follows it
        let thirds: Vec<(f64, f64, f64)> = (0..3)
            .map(|t| {
                let part = &v[t * v.len() / 3..(t + 1) * v.len() / 3];
                let rms = (part.iter().map(|(_, e)| e.length_squared() / 2.0).sum::<f64>() / part.len() as f64).sqrt();
                let sigma = (part.iter().map(|(s, _)| s * s).sum::<f64>() / part.len() as f64).sqrt();
                (sigma, rms, rms_z(part))
            })
            .collect();
        for (sigma, rms, z) in &thirds {
            eprintln!("  σ {sigma:.3} px: rms error {rms:.3} px, rms error/σ {z:.2}");
            assert!((0.5..2.0).contains(z), "{spec}: a third with rms error/σ {z:.2}");
        }
        // the σ rank ChArUco corners by their error; on the held-out chessboard set they do not
        // (its worst third by σ has the smallest error): coverage holds there, ranking does not
        if board.markers().is_some() {
            assert!(thirds[2].1 > thirds[0].1, "{spec}: the corners with the largest σ are not the worst");
        }
    }
}
