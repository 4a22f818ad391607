//! `--distortion auto`: the distortion terms chosen from the data by an F-test on Ω. On
//! synthetic rigs with known truth: the true terms are chosen, the relative orientation
//! reaches a maximum-likelihood fit of the true model, the reported σ are honest, and under
//! pure noise terms are added about as often as the test's level says.

use fisheye_stereo::calib::calibrate::{calibrate, CalibrationOptions, DistortionTerms};
use fisheye_stereo::testbench::sweep::{all_cases, run_case, sweep_table, SweepCase};
use fisheye_stereo::testbench::synth::{generate, Board, SynthConfig};
use fisheye_stereo::{Distortion, ProjectionModel};

#[test]
fn sweep_part_selects_the_true_terms_and_reaches_the_reference_fit() {
    // a CI-sized part of the README's sweep (`bench --calibration-sweep`, 60 rigs, every one
    // selected right there): four of its own cases, four models, both targets, decentred
    // and not (perspective 3-plane decentred, stereographic 3-plane, equidistant and
    // orthogonal planar decentred)
    let every = all_cases();
    assert_eq!(every.len(), 60, "the README's sweep has 60 rigs");
    let cases: Vec<SweepCase> = [7, 22, 33, 41].map(|i| every[i]).to_vec();
    let rows: Vec<_> = cases.iter().map(|c| run_case(c).unwrap()).collect();
    eprintln!("{}", sweep_table(&rows));
    let (mut within, mut total) = (0, 0);
    for r in &rows {
        let what = format!("{} {}° decentred {}", r.case.model, r.case.half_fov_deg, r.case.decentred);
        assert!(r.selection_ok(), "{what}: selected {} {}", r.selected_model, r.selected_terms);
        if !r.case.decentred {
            // a lens without decentering gets no tangential terms
            assert!(
                matches!(r.selected_terms, DistortionTerms::Radial | DistortionTerms::RadialK4),
                "{what}: {}",
                r.selected_terms
            );
        }
        assert!(
            r.orientation_ok(),
            "{what}: rotation {:.4}° (ML {:.4}° ± {:.4}°), translation {:.3} mm (ML {:.3} ± {:.3})",
            r.rotation_error_deg,
            r.reference_rotation_error_deg,
            r.reference_rotation_sigma_deg,
            r.translation_error,
            r.reference_translation_error,
            r.reference_translation_sigma
        );
        within += r.within_3_sigma;
        total += r.parameters;
    }
    assert!(within * 10 >= total * 9, "{within}/{total} parameters within 3σ");
}

#[test]
fn terms_are_added_under_pure_noise_about_as_often_as_the_level() {
    // Radial lenses (the radial set holds the truth): the F statistic of radial against the
    // largest set is F(6, r)-distributed, so its mean is ≈ 1, P(p < 0.1) ≈ 0.1, and a set
    // larger than radial is chosen with probability α = 0.01.
    let seeds = 50;
    let (mut added, mut below_tenth, mut f_sum) = (0, 0, 0.0);
    for seed in 0..seeds {
        let data = generate(&SynthConfig {
            model: ProjectionModel::Equisolid,
            half_fov_deg: 90.0,
            image_size: [800, 600],
            distortion: Distortion { k1: 0.05, k2: -0.01, ..Distortion::NONE },
            views: 8,
            board: Board::Planar { cols: 8, rows: 6, square: 40.0 },
            seed: 5000 + seed,
            ..Default::default()
        });
        let options = CalibrationOptions { model: Some(ProjectionModel::Equisolid), ..Default::default() };
        let cal = calibrate(&data.observations, &options).unwrap();
        let radial = cal.selection[0].candidates.iter().find(|c| c.terms == DistortionTerms::Radial).unwrap();
        let (f, p) = radial.test.expect("radial is tested against the largest set");
        f_sum += f;
        below_tenth += (p < 0.1) as usize;
        added += (cal.distortion_terms != DistortionTerms::Radial) as usize;
        // none is always rejected: the lens is clearly distorted
        assert_ne!(cal.distortion_terms, DistortionTerms::None, "seed {seed}: {:#?}", cal.selection[0].candidates);
    }
    let mean_f = f_sum / seeds as f64;
    eprintln!("{seeds} rigs: terms added {added} times (α = 0.01), p < 0.1 in {below_tenth}, mean F = {mean_f:.3}");
    // mean of 50 F(6, ∞) values: 1 ± 0.082 (1σ); P(p < 0.1) = 0.1: 5 ± 2.1 of 50
    assert!((0.75..=1.25).contains(&mean_f), "mean F {mean_f}");
    assert!((1..=11).contains(&below_tenth), "{below_tenth} of {seeds} with p < 0.1");
    assert!(added <= 3, "{added} of {seeds} rigs got terms they do not have (α = 0.01)");
}

#[test]
fn k4_is_selected_when_the_lens_has_it() {
    // an equidistant (Kannala–Brandt) lens whose r⁸ term matters at the rim: radial-k4 chosen
    let data = generate(&SynthConfig {
        model: ProjectionModel::Equidistant,
        half_fov_deg: 110.0,
        distortion: Distortion { k1: -0.02, k2: 0.01, k3: -0.004, k4: 0.0015, ..Distortion::NONE },
        seed: 6001,
        ..Default::default()
    });
    let options = CalibrationOptions { model: Some(ProjectionModel::Equidistant), ..Default::default() };
    let cal = calibrate(&data.observations, &options).unwrap();
    let rows: Vec<String> =
        cal.selection[0].candidates.iter().map(|c| format!("{} {:?} {}", c.terms, c.test, c.verdict)).collect();
    assert_eq!(cal.distortion_terms, DistortionTerms::RadialK4, "{rows:#?}");
    assert!((cal.rig.left.distortion.k4 - 0.0015).abs() < 5e-4, "k4 = {}", cal.rig.left.distortion.k4);
    // the selection is written to calibration@1
    let ms = cal.rig.model_selection.as_ref().unwrap();
    assert_eq!(ms[0]["distortion"], "radial-k4");
    assert_eq!(ms[0]["candidates"].as_array().unwrap().len(), 5);
    assert!(ms[0]["candidates"][1]["p_value"].as_f64().unwrap() < 0.01);
}

#[test]
fn the_models_of_other_tools_calibrate() {
    use fisheye_stereo::calib::log_so3;
    // ucm with radtan (Kalibr omni-radtan), eucm and ds without distortion (as basalt uses them)
    let cases = [
        (
            ProjectionModel::Ucm,
            [0.9, 0.0],
            Distortion { k1: -0.02, k2: 0.003, p1: 2e-4, p2: -1e-4, ..Distortion::NONE },
        ),
        (ProjectionModel::Eucm, [0.62, 1.1], Distortion::NONE),
        (ProjectionModel::Ds, [-0.2, 0.58], Distortion::NONE),
    ];
    for (k, (model, shape, distortion)) in cases.into_iter().enumerate() {
        let data = generate(&SynthConfig {
            model,
            shape: Some(shape),
            half_fov_deg: 100.0,
            distortion,
            seed: 8100 + k as u64,
            ..Default::default()
        });
        let t = std::time::Instant::now();
        let cal =
            calibrate(&data.observations, &CalibrationOptions { model: Some(model), ..Default::default() }).unwrap();
        let secs = t.elapsed().as_secs_f64();
        let rot = log_so3(cal.rig.relative.rotation * data.rig.relative.rotation.transpose()).length().to_degrees();
        let dt = (cal.rig.relative.translation - data.rig.relative.translation).length();
        let q = cal.rig.quality.as_ref().unwrap();
        let names = model.shape_names();
        let mut report = Vec::new();
        for (i, name) in names.iter().enumerate() {
            let sd = q["std"]["left"][*name].as_f64().unwrap();
            let err = cal.rig.left.shape[i] - shape[i];
            report.push(format!("{name} {:.5} (truth {}, σ {sd:.1e})", cal.rig.left.shape[i], shape[i]));
            assert!(
                err.abs() <= 4.0 * sd.max(1e-6),
                "{model} {name}: {} vs {} (σ {sd})",
                cal.rig.left.shape[i],
                shape[i]
            );
        }
        eprintln!(
            "{model}: terms {}, σ̂0 {:.4}, {}, rotation error {rot:.4}°, translation error {dt:.3} mm, {secs:.2} s",
            cal.distortion_terms,
            cal.fit.sigma0,
            report.join(", ")
        );
        assert!((cal.fit.sigma0 - 0.1).abs() < 0.01, "{model}: σ̂0 {}", cal.fit.sigma0);
        assert!(rot < 0.02 && dt < 0.2, "{model}: {rot}° {dt} mm");
        if distortion.is_none() {
            assert_eq!(cal.distortion_terms, DistortionTerms::None, "{model}: {:?}", cal.selection[0].candidates);
        }
    }
}

#[test]
fn a_base_that_misfits_the_lens_rejects_no_good_points() {
    // A 190° equisolid lens with Gaussian noise and no outliers: stereographic with radial
    // terms, and ucm without, cannot bend to it at the rim. Rejecting outliers with those base
    // terms removed 218 and 169 of its good points; now the terms are chosen first.
    let data = generate(&SynthConfig { seed: 7, ..Default::default() });
    let n: usize = data.observations.views.iter().map(|v| v.left.len() + v.right.len()).sum();
    for model in [ProjectionModel::Stereographic, ProjectionModel::Ucm] {
        let cal =
            calibrate(&data.observations, &CalibrationOptions { model: Some(model), ..Default::default() }).unwrap();
        let base_sigma0 = cal.selection[0].candidates[0].fit.as_ref().map(|f| f.2).unwrap();
        eprintln!(
            "{model}: terms {}, σ̂0 {:.4} (no terms: {base_sigma0:.3}), {} of {n} observations rejected",
            cal.distortion_terms,
            cal.fit.sigma0,
            cal.outliers.len()
        );
        assert!(base_sigma0 > 2.0, "{model}: the smallest set fits ({base_sigma0})");
        // at most what Gaussian noise puts past the limit of sqrt(2 ln N) σ̂0
        assert!(cal.outliers.len() <= n / 200, "{model}: {} outliers", cal.outliers.len());
        assert!((cal.fit.sigma0 - 0.1).abs() < 0.002, "{model}: σ̂0 {}", cal.fit.sigma0);
    }
}
