//! The calibration sweep: synthetic rigs of every projection model, half fields of view,
//! targets and lenses with and without decentering, each calibrated with the defaults
//! (`--model auto --distortion auto`) and, as the reference, by a maximum-likelihood fit of
//! the true model (the true projection model with the distortion terms that contain the
//! truth). `bench --calibration-sweep` prints the table; the tests run a part of it.

use super::synth::{generate, Board, SynthConfig, SynthData};
use crate::calib::calibrate::{calibrate, Calibration, CalibrationOptions, DistortionTerms};
use crate::calib::linalg::log_so3;
use crate::camera::{Distortion, ProjectionModel, INTRINSIC_NAMES};
use crate::error::Result;

/// One rig of the sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepCase {
    pub model: ProjectionModel,
    pub half_fov_deg: f64,
    pub three_plane: bool,
    pub decentred: bool,
    pub seed: u64,
}

/// What the sweep measured on one rig.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    pub case: SweepCase,
    pub selected_model: ProjectionModel,
    pub selected_terms: DistortionTerms,
    /// Relative rotation error (degrees) and translation error (mm) of the default calibration.
    pub rotation_error_deg: f64,
    pub translation_error: f64,
    /// The same of the maximum-likelihood fit of the true model, with its standard deviations
    /// (the length of the σ vector of the rotation vector and of the translation).
    pub reference_rotation_error_deg: f64,
    pub reference_translation_error: f64,
    pub reference_rotation_sigma_deg: f64,
    pub reference_translation_sigma: f64,
    /// Rotation and translation errors of the old default, `--distortion radial` (auto model).
    pub radial_rotation_error_deg: f64,
    pub radial_translation_error: f64,
    /// Of the default calibration's free parameters (intrinsics of both cameras, relative
    /// orientation): how many lie within 3 reported σ of the truth, and how many there are.
    pub within_3_sigma: usize,
    pub parameters: usize,
    /// Seconds of the default calibration.
    pub seconds: f64,
}

impl SweepRow {
    /// The default calibration's relative orientation is within max(1.5 × the reference's
    /// error, the reference's σ), for rotation and translation.
    pub fn orientation_ok(&self) -> bool {
        let ok = |e: f64, r: f64, s: f64| e <= (1.5 * r).max(s);
        ok(self.rotation_error_deg, self.reference_rotation_error_deg, self.reference_rotation_sigma_deg)
            && ok(self.translation_error, self.reference_translation_error, self.reference_translation_sigma)
    }

    /// The true projection model was selected, and the distortion terms contain the truth's.
    pub fn selection_ok(&self) -> bool {
        let needs_tangential = self.case.decentred;
        self.selected_model == self.case.model
            && (!needs_tangential || matches!(self.selected_terms, DistortionTerms::RadTan | DistortionTerms::RadTanK4))
    }
}

/// The half fields of view of the sweep for a model: 70°, 90°, 110° where the model images
/// them; the perspective and orthogonal models end at 90°, so 55°–75° and 70°–89° for them.
pub fn sweep_fovs(model: ProjectionModel) -> [f64; 3] {
    match model {
        ProjectionModel::Perspective => [55.0, 65.0, 75.0],
        ProjectionModel::Orthogonal => [70.0, 80.0, 89.0],
        _ => [70.0, 90.0, 110.0],
    }
}

/// Every case: 5 models × 3 fields × planar/three-plane × with/without decentering.
pub fn all_cases() -> Vec<SweepCase> {
    let mut cases = Vec::new();
    let mut seed = 1000;
    for model in ProjectionModel::TABLE_1 {
        for half_fov_deg in sweep_fovs(model) {
            for three_plane in [false, true] {
                for decentred in [false, true] {
                    seed += 1;
                    cases.push(SweepCase { model, half_fov_deg, three_plane, decentred, seed });
                }
            }
        }
    }
    cases
}

/// The synthetic rig of a case: 30 views, 0.1 px noise, 1280×960, radial distortion
/// k1 = 0.01, k2 = −0.003 and, decentred, p1 = 3e-4, p2 = −2e-4 (a few 1e-4, as real
/// lenses have).
pub fn case_data(case: &SweepCase) -> SynthData {
    let (p1, p2) = if case.decentred { (3e-4, -2e-4) } else { (0.0, 0.0) };
    let board = if case.three_plane {
        Board::ThreePlane { n: 5, square: 40.0 }
    } else {
        Board::Planar { cols: 11, rows: 8, square: 30.0 }
    };
    generate(&SynthConfig {
        model: case.model,
        half_fov_deg: case.half_fov_deg,
        distortion: Distortion { k1: 0.01, k2: -0.003, k3: 0.0, k4: 0.0, p1, p2 },
        board,
        seed: case.seed,
        ..Default::default()
    })
}

fn orientation_errors(cal: &Calibration, truth: &SynthData) -> (f64, f64) {
    let rot = log_so3(cal.rig.relative.rotation * truth.rig.relative.rotation.transpose()).length().to_degrees();
    let t = (cal.rig.relative.translation - truth.rig.relative.translation).length();
    (rot, t)
}

fn orientation_sigmas(cal: &Calibration) -> (f64, f64) {
    let q = cal.rig.quality.as_ref().and_then(|q| q.get("std")?.get("relative").cloned());
    let norm = |key: &str| {
        q.as_ref()
            .and_then(|r| {
                r.get(key)?.as_array().map(|a| a.iter().filter_map(|v| v.as_f64()).map(|v| v * v).sum::<f64>())
            })
            .map_or(f64::NAN, f64::sqrt)
    };
    (norm("rotation_vector_deg"), norm("translation"))
}

/// (within 3σ, count) over the calibration's free parameters against the true rig.
pub fn parameters_within_3_sigma(cal: &Calibration, truth: &crate::StereoRig) -> (usize, usize) {
    let Some(q) = cal.rig.quality.as_ref() else { return (0, 0) };
    let mut within = 0;
    let mut total = 0;
    let mut count = |e: f64, sd: Option<f64>| {
        if let Some(sd) = sd {
            total += 1;
            within += (e.abs() <= 3.0 * sd) as usize;
        }
    };
    for (side, est, tru) in [("left", cal.rig.left, truth.left), ("right", cal.rig.right, truth.right)] {
        for (i, name) in INTRINSIC_NAMES.iter().enumerate() {
            count(est.intrinsics()[i] - tru.intrinsics()[i], q["std"][side][name].as_f64());
        }
    }
    let rv = log_so3(cal.rig.relative.rotation * truth.relative.rotation.transpose());
    let dt = cal.rig.relative.translation - truth.relative.translation;
    for k in 0..3 {
        count(rv[k].to_degrees(), q["std"]["relative"]["rotation_vector_deg"][k].as_f64());
        count(dt[k], q["std"]["relative"]["translation"][k].as_f64());
    }
    (within, total)
}

/// Calibrate one case with the defaults and with the true model.
pub fn run_case(case: &SweepCase) -> Result<SweepRow> {
    let data = case_data(case);
    let t = std::time::Instant::now();
    let cal = calibrate(&data.observations, &CalibrationOptions::default())?;
    let seconds = t.elapsed().as_secs_f64();
    let true_terms = if case.decentred { DistortionTerms::RadTan } else { DistortionTerms::Radial };
    let reference = calibrate(
        &data.observations,
        &CalibrationOptions { model: Some(case.model), distortion: Some(true_terms), ..Default::default() },
    )?;
    let radial = calibrate(
        &data.observations,
        &CalibrationOptions { distortion: Some(DistortionTerms::Radial), ..Default::default() },
    )?;
    let (radial_rotation_error_deg, radial_translation_error) = orientation_errors(&radial, &data);
    let (rotation_error_deg, translation_error) = orientation_errors(&cal, &data);
    let (reference_rotation_error_deg, reference_translation_error) = orientation_errors(&reference, &data);
    let (reference_rotation_sigma_deg, reference_translation_sigma) = orientation_sigmas(&reference);
    let (within_3_sigma, parameters) = parameters_within_3_sigma(&cal, &data.rig);
    Ok(SweepRow {
        case: *case,
        selected_model: cal.rig.left.model,
        selected_terms: cal.distortion_terms,
        rotation_error_deg,
        translation_error,
        reference_rotation_error_deg,
        reference_translation_error,
        reference_rotation_sigma_deg,
        reference_translation_sigma,
        radial_rotation_error_deg,
        radial_translation_error,
        within_3_sigma,
        parameters,
        seconds,
    })
}

/// The rows as a Markdown table, with a summary line.
pub fn sweep_table(rows: &[SweepRow]) -> String {
    let mut s = String::from(
        "| model | half FOV | target | decentred | selected | terms | rot. err (°) | ML rot. err (°) | ML σ rot (°) | radial-only rot. err (°) | t err (mm) | ML t err (mm) | ML σ t (mm) | radial-only t err (mm) | within 3σ | ok | s |\n\
         |---|---:|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {:.0}° | {} | {} | {} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.3} | {:.3} | {:.3} | {:.3} | {}/{} | {} | {:.2} |\n",
            r.case.model,
            r.case.half_fov_deg,
            if r.case.three_plane { "three-plane" } else { "planar" },
            if r.case.decentred { "yes" } else { "no" },
            r.selected_model,
            r.selected_terms,
            r.rotation_error_deg,
            r.reference_rotation_error_deg,
            r.reference_rotation_sigma_deg,
            r.radial_rotation_error_deg,
            r.translation_error,
            r.reference_translation_error,
            r.reference_translation_sigma,
            r.radial_translation_error,
            r.within_3_sigma,
            r.parameters,
            if r.selection_ok() && r.orientation_ok() { "yes" } else { "**no**" },
            r.seconds
        ));
    }
    let n = rows.len();
    let sel = rows.iter().filter(|r| r.selection_ok()).count();
    let ori = rows.iter().filter(|r| r.orientation_ok()).count();
    let (w, t) = rows.iter().fold((0, 0), |a, r| (a.0 + r.within_3_sigma, a.1 + r.parameters));
    let radial_ok = rows
        .iter()
        .filter(|r| {
            let e = |x: f64, ml: f64, sd: f64| x <= (1.5 * ml).max(sd);
            e(r.radial_rotation_error_deg, r.reference_rotation_error_deg, r.reference_rotation_sigma_deg)
                && e(r.radial_translation_error, r.reference_translation_error, r.reference_translation_sigma)
        })
        .count();
    // lenses without decentering: what `auto` costs against the radial-only fit
    let worst_ratio = rows
        .iter()
        .filter(|r| !r.case.decentred)
        .map(|r| r.rotation_error_deg / r.radial_rotation_error_deg.max(1e-12))
        .fold(0.0, f64::max);
    let mut times: Vec<f64> = rows.iter().map(|r| r.seconds).collect();
    times.sort_by(f64::total_cmp);
    s.push_str(&format!(
        "\n{sel}/{n} rigs: true model selected (and tangential terms where decentred); {ori}/{n}: relative orientation within max(1.5 × ML error, ML σ) \
         (the old radial-only default: {radial_ok}/{n}); without decentering the rotation error is at most {worst_ratio:.2}× the radial-only fit's; \
         {w}/{t} parameters ({:.1} %) within 3σ; calibration time median {:.2} s, max {:.2} s\n",
        100.0 * w as f64 / t.max(1) as f64,
        times.get(n / 2).copied().unwrap_or(0.0),
        times.last().copied().unwrap_or(0.0),
    ));
    s
}
