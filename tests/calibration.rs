//! The self-calibrating bundle adjustment on synthetic rigs with known truth: analytic
//! Jacobians against central differences, recovery of the truth within the reported σ,
//! model selection, outliers, and the errors of degenerate input.

use fisheye_stereo::calib::bundle::{jacobian, perturbed, predict, Obs, Settings, State, ALL_INTRINSICS};
use fisheye_stereo::calib::calibrate::{calibrate, CalibrationOptions, DistortionTerms};
use fisheye_stereo::calib::log_so3;
use fisheye_stereo::calib::Observations;
use fisheye_stereo::camera::INTRINSIC_NAMES;
use fisheye_stereo::testbench::synth::{generate, Board, SynthConfig};
use fisheye_stereo::{Distortion, ProjectionModel};
use glam::DVec2;

fn truth_state(cfg: &SynthConfig) -> (State, Vec<Obs>) {
    let d = generate(cfg);
    let state = State {
        cameras: vec![d.rig.left, d.rig.right],
        relative: Some(d.rig.relative),
        poses: d.poses.clone(),
        target: d.observations.target.clone(),
    };
    let mut obs = Vec::new();
    for (j, v) in d.observations.views.iter().enumerate() {
        for (c, list) in [&v.left, &v.right].into_iter().enumerate() {
            obs.extend(list.iter().map(|o| Obs { view: j, cam: c, point: o.point, pixel: o.pixel, weight: 1.0 }));
        }
    }
    (state, obs)
}

#[test]
fn jacobians_match_central_differences() {
    for model in [ProjectionModel::Equisolid, ProjectionModel::Stereographic, ProjectionModel::Perspective] {
        let cfg = SynthConfig {
            model,
            half_fov_deg: if model == ProjectionModel::Perspective { 50.0 } else { 100.0 },
            views: 4,
            ..Default::default()
        };
        let (state, obs) = truth_state(&cfg);
        // everything free, target too (one coordinate fixed is not needed for a Jacobian)
        let free_target: Vec<(usize, usize)> =
            (0..state.target.len()).flat_map(|p| (0..3).map(move |a| (p, a))).collect();
        let settings = Settings {
            free_intrinsics: vec![ALL_INTRINSICS.to_vec(); 2],
            free_target,
            max_iterations: 1,
            geodesic_acceleration: false,
        };
        for o in obs.iter().step_by(37) {
            let (px, jg, jp) = jacobian(&state, &settings, o).unwrap();
            assert!((px - predict(&state, o).unwrap()).length() < 1e-9);
            let n = jg.len();
            let zero_poses = vec![[0.0; 6]; state.poses.len()];
            for i in 0..n {
                let h = 1e-6;
                let mut dg = vec![0.0; n];
                dg[i] = h;
                let plus = predict(&perturbed(&state, &settings, &dg, &zero_poses), o).unwrap();
                dg[i] = -h;
                let minus = predict(&perturbed(&state, &settings, &dg, &zero_poses), o).unwrap();
                let num = (plus - minus) / (2.0 * h);
                for r in 0..2 {
                    assert!(
                        (jg[i][r] - num[r]).abs() <= 1e-4 * (1.0 + num[r].abs()),
                        "{model} global {i} row {r}: {} vs {}",
                        jg[i][r],
                        num[r]
                    );
                }
            }
            for k in 0..6 {
                let h = 1e-7;
                let mut dp = vec![[0.0; 6]; state.poses.len()];
                dp[o.view][k] = h;
                let plus = predict(&perturbed(&state, &settings, &vec![0.0; n], &dp), o).unwrap();
                dp[o.view][k] = -h;
                let minus = predict(&perturbed(&state, &settings, &vec![0.0; n], &dp), o).unwrap();
                let num: DVec2 = (plus - minus) / (2.0 * h);
                for r in 0..2 {
                    assert!(
                        (jp[r][k] - num[r]).abs() <= 1e-4 * (1.0 + num[r].abs()),
                        "{model} pose {k} row {r}: {} vs {}",
                        jp[r][k],
                        num[r]
                    );
                }
            }
        }
    }
}

/// Rigs of the issue: 0.1 px noise, 30 views, half fields of view 70°, 95°, 100°.
fn rigs() -> Vec<SynthConfig> {
    let radial = Distortion { k1: 0.012, k2: -0.004, k3: 0.0005, k4: 0.0, p1: 0.0, p2: 0.0 };
    vec![
        SynthConfig {
            model: ProjectionModel::Stereographic,
            half_fov_deg: 70.0,
            distortion: radial,
            baseline: 100.0,
            seed: 11,
            ..Default::default()
        },
        SynthConfig {
            model: ProjectionModel::Equisolid,
            half_fov_deg: 95.0,
            distortion: radial,
            baseline: 130.0,
            seed: 12,
            ..Default::default()
        },
        SynthConfig {
            model: ProjectionModel::Equidistant,
            half_fov_deg: 100.0,
            distortion: radial,
            baseline: 160.0,
            seed: 13,
            ..Default::default()
        },
    ]
}

#[test]
fn recovers_the_truth_within_reported_sigma_and_selects_the_model() {
    let mut within = 0;
    let mut total = 0;
    for cfg in rigs() {
        let data = generate(&cfg);
        let cal = calibrate(&data.observations, &CalibrationOptions::default()).unwrap();
        assert_eq!(cal.rig.left.model, cfg.model, "model selection: {:?}", cal.model_table);
        assert!((cal.fit.sigma0 - 0.1).abs() < 0.01, "σ̂0 = {}", cal.fit.sigma0);
        let rot_err = log_so3(cal.rig.relative.rotation * data.rig.relative.rotation.transpose()).length().to_degrees();
        let t_err = (cal.rig.relative.translation - data.rig.relative.translation).length();
        eprintln!(
            "{} {}°: σ̂0 {:.4}, rotation error {rot_err:.4}°, translation error {t_err:.4} mm",
            cfg.model, cfg.half_fov_deg, cal.fit.sigma0
        );
        assert!(rot_err < 0.02, "rotation error {rot_err}°");
        assert!(t_err < 0.1, "translation error {t_err} mm");
        let q = cal.rig.quality.as_ref().unwrap();
        for (side, est, truth) in [("left", cal.rig.left, data.rig.left), ("right", cal.rig.right, data.rig.right)] {
            for (i, name) in INTRINSIC_NAMES.iter().enumerate().take(7) {
                let sd = q["std"][side][name].as_f64().unwrap();
                let e = (est.intrinsics()[i] - truth.intrinsics()[i]).abs();
                within += (e <= 3.0 * sd) as usize;
                total += 1;
            }
        }
        let rv = log_so3(cal.rig.relative.rotation * data.rig.relative.rotation.transpose());
        for k in 0..3 {
            let sd_r = q["std"]["relative"]["rotation_vector_deg"][k].as_f64().unwrap().to_radians();
            let sd_t = q["std"]["relative"]["translation"][k].as_f64().unwrap();
            within += (rv[k].abs() <= 3.0 * sd_r) as usize;
            within += ((cal.rig.relative.translation - data.rig.relative.translation)[k].abs() <= 3.0 * sd_t) as usize;
            total += 2;
        }
    }
    eprintln!("{within} of {total} estimated parameters within 3σ of the truth");
    // about 99 % expected within 3σ; allow for the small sample
    assert!(within * 100 >= total * 93, "{within} of {total} parameters within 3σ");
}

#[test]
fn outliers_are_removed_and_named() {
    let cfg = SynthConfig {
        outliers: 8,
        missing: 0.1,
        seed: 21,
        distortion: Distortion { p1: 0.0, p2: 0.0, ..SynthConfig::default().distortion },
        ..Default::default()
    };
    let data = generate(&cfg);
    let options = CalibrationOptions { model: Some(cfg.model), ..Default::default() };
    let cal = calibrate(&data.observations, &options).unwrap();
    for (v, right, p) in &data.outliers {
        let name = &data.observations.views[*v].name;
        let cam = if *right { "right" } else { "left" };
        assert!(
            cal.outliers.iter().any(|o| &o.view == name && o.camera == cam && o.point == *p),
            "outlier {name}/{cam}/{p} not removed"
        );
    }
    assert!(
        cal.outliers.len() <= data.outliers.len() + 2,
        "{} removed for {} injected",
        cal.outliers.len(),
        data.outliers.len()
    );
    assert!((cal.fit.sigma0 - 0.1).abs() < 0.01);
    let q = cal.rig.quality.unwrap();
    assert_eq!(q["outliers"].as_array().unwrap().len(), cal.outliers.len());
}

#[test]
fn three_plane_target_and_radtan() {
    let cfg = SynthConfig { board: Board::ThreePlane { n: 6, square: 40.0 }, seed: 31, ..Default::default() };
    let data = generate(&cfg);
    let options =
        CalibrationOptions { model: Some(cfg.model), distortion: Some(DistortionTerms::RadTan), ..Default::default() };
    let cal = calibrate(&data.observations, &options).unwrap();
    assert!((cal.fit.sigma0 - 0.1).abs() < 0.01, "σ̂0 = {}", cal.fit.sigma0);
    assert!((cal.rig.left.distortion.p1 - data.rig.left.distortion.p1).abs() < 1e-4);
}

fn small() -> Observations {
    generate(&SynthConfig { views: 6, seed: 41, ..Default::default() }).observations
}

#[test]
fn degenerate_input_gives_clear_errors() {
    let opts = CalibrationOptions { model: Some(ProjectionModel::Equisolid), ..Default::default() };
    let mut two = small();
    two.views.truncate(2);
    let e = calibrate(&two, &opts).unwrap_err().to_string();
    assert!(e.contains("left camera has 2 usable views") && e.contains("at least 3"), "{e}");
    // a view left out is named, with why
    let mut thin = small();
    thin.views.truncate(3);
    thin.views[1].left.truncate(1);
    let e = calibrate(&thin, &opts).unwrap_err().to_string();
    let name = &thin.views[1].name;
    assert!(
        e.contains("left camera has 2 usable views") && e.contains(&format!("`{name}` (1 of the 6 points needed)")),
        "{e}"
    );

    let mut line = small();
    for p in line.target.iter_mut() {
        p.y = 0.0;
        p.z = 0.0;
    }
    let e = calibrate(&line, &opts).unwrap_err().to_string();
    assert!(e.contains("collinear"), "{e}");

    let mut few = small();
    few.views[0].left.truncate(4);
    let cal = calibrate(&few, &opts).unwrap();
    assert!(
        cal.warnings.iter().any(|w| w.contains(&few.views[0].name) && w.contains("4 points")),
        "{:?}",
        cal.warnings
    );

    let mut apart = small();
    for (j, v) in apart.views.iter_mut().enumerate() {
        if j % 2 == 0 {
            v.right.clear()
        } else {
            v.left.clear()
        }
    }
    let e = calibrate(&apart, &opts).unwrap_err().to_string();
    assert!(e.contains("no view is seen by both cameras") || e.contains("usable views"), "{e}");

    let text = small().to_json().to_string().replacen("[0,", "[0.5,", 1);
    let e = Observations::from_json_str(&text, "obs.json").unwrap_err().to_string();
    assert!(e.starts_with("obs.json: key `views[0].left[0]`"), "{e}");
    let mut v = small().to_json();
    v["views"][1]["right"][0][1] = serde_json::json!(f64::NAN);
    let e = Observations::from_json_str(&v.to_string(), "obs.json").unwrap_err().to_string();
    assert!(e.contains("views[1].right[0]"), "{e}");
    let mut v = small().to_json();
    v["views"][0]["left"][0][0] = serde_json::json!(999);
    let e = Observations::from_json_str(&v.to_string(), "obs.json").unwrap_err().to_string();
    assert!(e.contains("point_index 999"), "{e}");
}

#[test]
fn calibration_file_has_no_nan_and_round_trips() {
    let data = generate(&SynthConfig { seed: 51, ..Default::default() });
    let cal = calibrate(&data.observations, &CalibrationOptions::default()).unwrap();
    let text = cal.rig.to_json().to_string();
    assert!(!text.contains("NaN") && !text.contains("null"), "{text}");
    let back = fisheye_stereo::StereoRig::from_json_str(&text, "cal.json").unwrap();
    assert_eq!(back.left, cal.rig.left);
    let sel = back.model_selection.unwrap();
    assert!(sel.as_array().unwrap().len() >= 3);
}

#[test]
fn refine_target_recovers_an_approximately_known_board() {
    let data = generate(&SynthConfig {
        seed: 61,
        distortion: Distortion { p1: 0.0, p2: 0.0, ..SynthConfig::default().distortion },
        ..Default::default()
    });
    let mut obs = data.observations.clone();
    let mut rng = fisheye_stereo::testbench::synth::Rng::new(5);
    for p in obs.target.iter_mut() {
        *p += glam::DVec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.3;
    }
    let fixed = CalibrationOptions { model: Some(ProjectionModel::Equisolid), ..Default::default() };
    let refined = CalibrationOptions { refine_target: true, ..fixed.clone() };
    let a = calibrate(&obs, &fixed).unwrap();
    let b = calibrate(&obs, &refined).unwrap();
    eprintln!("σ̂0 with the board as given {:.4}, refined {:.4}", a.fit.sigma0, b.fit.sigma0);
    assert!(a.fit.sigma0 > 0.15, "a 0.3 mm board error should show: {}", a.fit.sigma0);
    assert!((b.fit.sigma0 - 0.1).abs() < 0.01, "refined σ̂0 {}", b.fit.sigma0);
    // distances between board points (frame-free) are closer to the truth after refinement
    let pts: Vec<glam::DVec3> = b.rig.quality.as_ref().unwrap()["target"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| glam::DVec3::new(p[0].as_f64().unwrap(), p[1].as_f64().unwrap(), p[2].as_f64().unwrap()))
        .collect();
    let err = |set: &[glam::DVec3]| {
        let t = &data.observations.target;
        let mut s = 0.0;
        for i in (0..t.len()).step_by(7) {
            for j in (1..t.len()).step_by(11) {
                s += ((set[i] - set[j]).length() - (t[i] - t[j]).length()).powi(2);
            }
        }
        s.sqrt()
    };
    assert!(err(&pts) < 0.5 * err(&obs.target), "refined {:.3} vs given {:.3}", err(&pts), err(&obs.target));
}

#[test]
fn report_has_tables_and_plots() {
    let data = generate(&SynthConfig { views: 8, seed: 71, ..Default::default() });
    let cal = calibrate(&data.observations, &CalibrationOptions::default()).unwrap();
    let dir = std::env::temp_dir().join(format!("fisheye-stereo-report-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let files = fisheye_stereo::calib::report::write_report(&dir, &cal, &data.observations, false).unwrap();
    let md = std::fs::read_to_string(&files[0]).unwrap();
    for needle in [
        "| model | distortion | σ̂0 (px) |",
        "(selected)",
        "| model | terms | Ω (px²) |",
        "chosen",
        "| cx |",
        "±",
        "| view | RMS (px) |",
        "residuals.png",
        "radius.png",
        "histogram.png",
        "magnified",
        "trusted field",
    ] {
        assert!(md.contains(needle), "report lacks {needle}");
    }
    for png in &files[1..] {
        let img = fisheye_stereo::Image8::load(png).unwrap();
        assert!(img.width >= 320 && img.data.iter().any(|&v| v < 200), "{} is blank", png.display());
    }
    // a second write without overwrite refuses
    assert!(fisheye_stereo::calib::report::write_report(&dir, &cal, &data.observations, false).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn model_selection_across_models_sensors_and_distortion() {
    // one rig per model, different sensors and distortion strengths (a wider sweep of 60 rigs
    // is in the closing note of the calibration work)
    let cases = [
        (ProjectionModel::Orthogonal, 75.0, [1280, 960], 1.0, 201),
        (ProjectionModel::Perspective, 45.0, [960, 600], 0.5, 202),
        (ProjectionModel::Equidistant, 100.0, [960, 600], 1.0, 204),
        (ProjectionModel::Equisolid, 95.0, [1280, 960], 0.0, 205),
        (ProjectionModel::Stereographic, 80.0, [960, 600], 1.0, 207),
    ];
    for (model, fov, size, k, seed) in cases {
        let distortion = Distortion { k1: 0.01 * k, k2: -0.003 * k, k3: 0.0, k4: 0.0, p1: 0.0, p2: 0.0 };
        let cfg = SynthConfig {
            model,
            half_fov_deg: fov,
            image_size: size,
            distortion,
            missing: 0.05,
            seed,
            ..Default::default()
        };
        let data = generate(&cfg);
        let cal = calibrate(&data.observations, &CalibrationOptions::default()).unwrap();
        assert_eq!(cal.rig.left.model, model, "{model} {fov}° {size:?}: {:?}", cal.model_table);
    }
}

#[test]
fn views_may_miss_a_whole_camera() {
    let data = generate(&SynthConfig {
        seed: 81,
        distortion: Distortion { p1: 0.0, p2: 0.0, ..SynthConfig::default().distortion },
        ..Default::default()
    });
    let mut obs = data.observations.clone();
    for v in obs.views.iter_mut().take(5) {
        v.right.clear();
    }
    for v in obs.views.iter_mut().skip(5).take(5) {
        v.left.clear();
    }
    let cal =
        calibrate(&obs, &CalibrationOptions { model: Some(ProjectionModel::Equisolid), ..Default::default() }).unwrap();
    assert_eq!(cal.views_used.len(), obs.views.len(), "skipped: {:?}", cal.views_skipped);
    let rot_err = log_so3(cal.rig.relative.rotation * data.rig.relative.rotation.transpose()).length().to_degrees();
    assert!(rot_err < 0.02 && (cal.rig.relative.translation - data.rig.relative.translation).length() < 0.1);
}

#[test]
fn starts_from_targets_that_fill_only_a_corner() {
    let data = generate(&SynthConfig {
        views: 300,
        seed: 3,
        distortion: Distortion { p1: 0.0, p2: 0.0, ..SynthConfig::default().distortion },
        ..Default::default()
    });
    let mut obs = data.observations.clone();
    // keep the views whose points all lie in the top-left quarter of both images
    obs.views.retain(|v| v.left.iter().chain(&v.right).all(|o| o.pixel.x < 700.0 && o.pixel.y < 520.0));
    obs.views.truncate(30);
    assert!(obs.views.len() >= 20, "only {} corner views", obs.views.len());
    let cal = calibrate(&obs, &CalibrationOptions::default()).unwrap();
    assert_eq!(cal.rig.left.model, ProjectionModel::Equisolid);
    let rot_err = log_so3(cal.rig.relative.rotation * data.rig.relative.rotation.transpose()).length().to_degrees();
    assert!(rot_err < 0.02, "{rot_err}°");
    assert!((cal.rig.relative.translation - data.rig.relative.translation).length() < 0.1);
}

/// `--model auto` with the terms given stops the models whose first fit is hopeless (more
/// than 10× the best σ̂0 after 30 iterations) and still returns what fitting them all did:
/// the winner's fit goes on from its screen with the same steps as a fit from its start, so
/// the rig equals the winner's fit alone (never screened) bit for bit; the stopped ones are
/// named in the selection with their reason, and fitted fully each is far from the winner.
#[test]
fn auto_with_given_terms_stops_hopeless_models_without_changing_the_result() {
    let data = generate(&SynthConfig { views: 12, seed: 7, ..Default::default() });
    let radial = Some(DistortionTerms::Radial);
    let auto =
        calibrate(&data.observations, &CalibrationOptions { model: None, distortion: radial, ..Default::default() })
            .unwrap();
    let winner = auto.rig.left.model;
    let alone = calibrate(
        &data.observations,
        &CalibrationOptions { model: Some(winner), distortion: radial, ..Default::default() },
    )
    .unwrap();
    assert_eq!(auto.fit.sigma0.to_bits(), alone.fit.sigma0.to_bits(), "{winner}: σ̂0 differs from its fit alone");
    assert_eq!(auto.rig.left, alone.rig.left);
    assert_eq!(auto.rig.right, alone.rig.right);
    assert_eq!(auto.rig.relative, alone.rig.relative);
    let stopped: Vec<_> = auto
        .selection
        .iter()
        .filter(|c| c.sigma0.as_ref().is_err_and(|e| e.starts_with("not fitted further")))
        .map(|c| c.model)
        .collect();
    println!("winner {winner} σ̂0 {:.6}; stopped: {stopped:?}", auto.fit.sigma0);
    assert!(!stopped.is_empty() && !stopped.contains(&winner), "stopped {stopped:?}");
    // each stopped model, fitted fully, is indeed far from the winner
    for &m in &stopped {
        let full = calibrate(
            &data.observations,
            &CalibrationOptions { model: Some(m), distortion: radial, ..Default::default() },
        );
        if let Ok(full) = full {
            assert!(full.fit.sigma0 > 5.0 * auto.fit.sigma0, "{m}: fully fitted σ̂0 {}", full.fit.sigma0);
        }
    }
}

#[test]
fn the_shaped_models_start_as_the_stereographic_model() {
    use fisheye_stereo::calib::init::{stereographic_scale, stereographic_start_as};
    use fisheye_stereo::Camera;
    let stereographic =
        Camera::new(ProjectionModel::Stereographic, [1280, 960], 301.5, 303.25, 641.0, 478.5, Distortion::NONE);
    for (model, k) in [(ProjectionModel::Ucm, 1.0), (ProjectionModel::Eucm, 2.0), (ProjectionModel::Ds, 2.0)] {
        let scale = stereographic_scale(model).unwrap_or_else(|| panic!("{model}"));
        assert!((scale - k).abs() < 1e-12, "{model}: {scale}");
        let poses = vec![None, Some((glam::DMat3::IDENTITY, glam::DVec3::new(1.0, 2.0, 3.0)))];
        let (camera, same_poses, score) = stereographic_start_as(&(stereographic, poses.clone(), 0.25), model, scale);
        assert_eq!((camera.model, camera.shape), (model, model.default_shape()));
        assert_eq!((same_poses, score), (poses, 0.25));
        // every ray in front and behind, to 170° off the axis: the same pixel
        let mut worst = 0.0f64;
        for i in 0..=34 {
            for j in 0..24 {
                let (phi, azimuth) = ((5.0 * i as f64).to_radians(), (15.0 * j as f64).to_radians());
                let ray = glam::DVec3::new(phi.sin() * azimuth.cos(), phi.sin() * azimuth.sin(), phi.cos())
                    * (0.5 + j as f64);
                let (a, b) = (stereographic.project(ray).unwrap(), camera.project(ray).unwrap());
                worst = worst.max((a - b).length());
            }
        }
        assert!(worst < 1e-9, "{model}: {worst:e} px apart");
    }
    for model in ProjectionModel::EVERY.into_iter().filter(|m| m.shape_names().is_empty()) {
        assert_eq!(stereographic_scale(model), None, "{model}");
    }
}
