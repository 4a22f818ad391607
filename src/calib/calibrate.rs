//! `calibrate`: observations → calibration@1, with model selection by σ̂0 (paper section 4),
//! iterative outlier rejection and the paper's quality figures.

use super::bundle::{Fit, Obs, Pose, State};
use super::init::CameraStart;
use super::model_fit::{self, common_sigma, distortion_rms_px, fit_model, start_for_model, ModelFit, Screen, Start};
use super::observations::Observations;
use super::quality::{quality_json, selection_json, skipped_json};
use crate::camera::{Camera, ProjectionModel};
use crate::error::{Error, Result};
use crate::rig::StereoRig;
use glam::{DVec2, DVec3};
use rayon::prelude::*;
use serde_json::{json, Value};

/// Which distortion terms of ERRATA.md are estimated, from the smallest set to the largest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum DistortionTerms {
    None,
    /// k1, k2, k3.
    #[default]
    Radial,
    /// k1, k2, k3, k4 (with equidistant: Kannala–Brandt, OpenCV fisheye's model).
    RadialK4,
    /// k1, k2, k3, p1, p2.
    RadTan,
    /// k1, k2, k3, k4, p1, p2.
    RadTanK4,
}

impl DistortionTerms {
    /// Every set, in the order `--distortion auto` tries them (by size).
    pub const ALL: [DistortionTerms; 5] = [
        DistortionTerms::None,
        DistortionTerms::Radial,
        DistortionTerms::RadialK4,
        DistortionTerms::RadTan,
        DistortionTerms::RadTanK4,
    ];

    /// The name on the command line and in calibration@1's `model_selection`.
    pub fn name(self) -> &'static str {
        match self {
            DistortionTerms::None => "none",
            DistortionTerms::Radial => "radial",
            DistortionTerms::RadialK4 => "radial-k4",
            DistortionTerms::RadTan => "radtan",
            DistortionTerms::RadTanK4 => "radtan-k4",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }

    /// Indices into [`Camera::intrinsics`](crate::Camera::intrinsics) that are estimated.
    pub fn free_intrinsics(self) -> Vec<usize> {
        let terms: &[usize] = match self {
            DistortionTerms::None => &[],
            DistortionTerms::Radial => &[4, 5, 6],
            DistortionTerms::RadialK4 => &[4, 5, 6, 7],
            DistortionTerms::RadTan => &[4, 5, 6, 8, 9],
            DistortionTerms::RadTanK4 => &[4, 5, 6, 7, 8, 9],
        };
        [0, 1, 2, 3].iter().chain(terms).copied().collect()
    }

    /// Number of distortion coefficients per camera.
    pub fn len(self) -> usize {
        self.free_intrinsics().len() - 4
    }

    pub fn is_empty(self) -> bool {
        self == DistortionTerms::None
    }

    /// The intrinsics estimated for a camera of `model`: these terms and the model's shape
    /// parameters (ucm ξ; eucm α, β; ds ξ, α).
    pub fn free_for(self, model: ProjectionModel) -> Vec<usize> {
        let mut free = self.free_intrinsics();
        free.extend((0..model.shape_names().len()).map(|k| crate::camera::SHAPE_START + k));
        free
    }

    /// The camera with the coefficients outside this set set to zero.
    pub fn restrict(self, camera: &Camera) -> Camera {
        let free = self.free_intrinsics();
        let mut p = camera.intrinsics();
        // the distortion coefficients only: the model's shape stays
        for (i, v) in p.iter_mut().enumerate().take(crate::camera::SHAPE_START).skip(4) {
            if !free.contains(&i) {
                *v = 0.0;
            }
        }
        camera.with_intrinsics(p)
    }
}

impl std::fmt::Display for DistortionTerms {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Options of [`calibrate`].
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationOptions {
    /// `None`: every Table 1 model that can image the observed field, the smallest σ̂0 wins.
    pub model: Option<ProjectionModel>,
    /// `None` (the default): chosen from the data for each model by an F-test at level
    /// [`significance`](Self::significance) (`select_terms`).
    pub distortion: Option<DistortionTerms>,
    /// Level α of the F-test that chooses the distortion terms: a set is rejected when the
    /// drop of Ω to the largest set has a p-value below α.
    pub significance: f64,
    /// Levenberg–Marquardt iterations a fit may take ([`DEFAULT_MAX_ITERATIONS`]).
    pub max_iterations: usize,
    /// Estimate the target points too (they are then only approximately known); the datum
    /// is the first point, the point farthest from it, and one coordinate of a third point
    /// (seven fixed coordinates: position, orientation and scale of the target frame).
    pub refine_target: bool,
    /// Observations whose residual exceeds this many σ̂0 are removed, iteratively; the
    /// limit is raised to sqrt(2 ln N) σ̂0 for N observations where that is larger, so that
    /// fewer than one good observation is expected past it.
    pub outlier_sigmas: f64,
    /// Where the outliers exceed this fraction of the observations, the residual field
    /// decides whether the model fits (`model_fit::residual_field_test`): a wrong model leaves
    /// systematic residuals across the image and is refused; corners whose noise is merely
    /// heavy-tailed leave none and fit. Within (0, 0.5].
    pub max_outlier_fraction: f64,
}

/// The default of [`CalibrationOptions::max_outlier_fraction`].
pub const DEFAULT_MAX_OUTLIER_FRACTION: f64 = 0.05;

/// Iterations a fit may take. The shape of ucm, eucm and ds trades off against the radial
/// terms along a long curved valley of Ω, which plain Levenberg–Marquardt follows in small
/// steps (about 350 for their radtan fits on the real set in ../shared/data; 100 was the cap
/// before, and they were reported as not converging); with the geodesic acceleration their
/// fits get (`Settings::geodesic_acceleration`) a quarter to a tenth of that. Table 1's models
/// take 5–30.
pub const DEFAULT_MAX_ITERATIONS: usize = 1000;

/// The default level of the F-test of `--distortion auto`.
pub const DEFAULT_SIGNIFICANCE: f64 = 0.01;

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            model: None,
            distortion: None,
            significance: DEFAULT_SIGNIFICANCE,
            refine_target: false,
            max_iterations: DEFAULT_MAX_ITERATIONS,
            outlier_sigmas: 3.4,
            max_outlier_fraction: DEFAULT_MAX_OUTLIER_FRACTION,
        }
    }
}

/// One candidate set of distortion terms of one projection model, fitted to the same
/// observations as the others.
#[derive(Debug, Clone, PartialEq)]
pub struct TermsCandidate {
    pub terms: DistortionTerms,
    /// Ω, the redundancy and σ̂0 of its fit, or why it failed.
    pub fit: std::result::Result<(f64, i64, f64), String>,
    /// F statistic and p-value of the test against the largest set that could be fitted.
    pub test: Option<(f64, f64)>,
    pub verdict: String,
}

/// What was tried for one projection model.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelCandidate {
    pub model: ProjectionModel,
    /// σ̂0 of the model's final fit, or why it failed.
    pub sigma0: std::result::Result<f64, String>,
    /// The distortion terms of its final fit.
    pub terms: Option<DistortionTerms>,
    /// RMS displacement (px) its distortion applies to the observed points.
    pub distortion_rms_px: Option<f64>,
    /// The distortion candidates (empty where the terms were given).
    pub candidates: Vec<TermsCandidate>,
}

/// A removed observation.
#[derive(Debug, Clone, PartialEq)]
pub struct Outlier {
    pub view: String,
    pub camera: &'static str,
    pub point: usize,
    pub residual_px: f64,
}

/// The result of a calibration.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// With `quality` and (for model selection) `model_selection` filled in.
    pub rig: StereoRig,
    pub fit: Fit,
    pub views_used: Vec<String>,
    /// Per used view (the order of `views_used`), the target's pose in the left camera
    /// (eq 1: X_left = R (X_target − t)), as OpenCV's rvecs/tvecs give it.
    pub view_poses: Vec<Pose>,
    pub views_skipped: Vec<(String, String)>,
    pub warnings: Vec<String>,
    pub outliers: Vec<Outlier>,
    /// (model, σ̂0 or the reason it failed), for every model tried.
    pub model_table: Vec<(ProjectionModel, std::result::Result<f64, String>)>,
    /// Every projection model tried with its distortion candidates and verdicts.
    pub selection: Vec<ModelCandidate>,
    /// The distortion terms of the final fit.
    pub distortion_terms: DistortionTerms,
    /// Per camera (left, right), the largest angle off the optical axis at which a kept
    /// target point was seen (radians): beyond it the model is extrapolated.
    pub max_observed_angle: [f64; 2],
    /// Per used view, RMS of its residuals (px).
    pub view_rms: Vec<(String, f64)>,
    /// The observations used in the final fit and their residuals (for reports).
    pub residuals: Vec<(Obs, DVec2)>,
    /// Whether observations carried their own σ (observations@1's fourth number): Ω is then
    /// weighted and σ̂0 the unitless variance factor (≈ 1 where the σ are right), else px.
    pub weighted: bool,
    /// With `weighted`: the common σ (px) added to every observation's own in quadrature,
    /// estimated from the data (0 where their own σ explain the residuals).
    pub common_sigma: f64,
}

impl Calibration {
    /// The unit σ̂0 and Ω are in: "px" (and px²) without per-observation σ, none with them.
    pub fn sigma0_unit(&self) -> &'static str {
        if self.weighted {
            "× σ"
        } else {
            "px"
        }
    }

    /// Record views that never reached the calibration (e.g. images without the board),
    /// in `views_skipped` and in `quality.views_skipped`, ahead of the calibration's own.
    pub fn add_skipped_views(&mut self, extra: &[(String, String)]) {
        let mut all = extra.to_vec();
        all.append(&mut self.views_skipped);
        self.views_skipped = all;
        if let Some(Value::Object(q)) = self.rig.quality.as_mut() {
            q.insert("views_skipped".into(), skipped_json(&self.views_skipped));
        }
    }
}

fn err(message: impl Into<String>) -> Error {
    Error::Calibration(message.into())
}

/// Per camera, per view: the observations (point, pixel) calibration uses; a camera's view
/// with fewer than 6 points is left out (empty), with a warning naming it.
type ViewLists = [Vec<Vec<(usize, DVec2)>>; 2];

/// Calibrate a stereo rig from target observations.
pub fn calibrate(obs: &Observations, options: &CalibrationOptions) -> Result<Calibration> {
    let mut warnings = Vec::new();
    let mut views_skipped = Vec::new();
    let lists = usable_views(obs, options, &mut warnings)?;
    let weighted = obs.views.iter().any(|v| v.left.iter().chain(&v.right).any(|o| o.sigma.is_some()));
    let models: Vec<ProjectionModel> = match options.model {
        Some(m) => vec![m],
        // Every model gets its own start and fit; one that cannot image the field fails there.
        None => ProjectionModel::EVERY.to_vec(),
    };
    let cameras: Vec<CameraStarts> = model_fit::every_camera_start(&models, obs, &lists);
    let mut candidates = fit_every_model(obs, options, &lists, &cameras, 0.0)?;
    // with the observations' own σ: what they leave out is estimated from the best fit and
    // added to each (a variance component), and every model fitted again with it
    let mut common = 0.0;
    if weighted {
        let best = choose_model(&candidates.fits, options);
        common = common_sigma(&candidates.fits[best].1);
        if common > 0.0 {
            candidates = fit_every_model(obs, options, &lists, &cameras, common)?;
            let mut own: Vec<f64> =
                obs.views.iter().flat_map(|v| v.left.iter().chain(&v.right)).filter_map(|o| o.sigma).collect();
            own.sort_by(f64::total_cmp);
            let median = own.get(own.len() / 2).copied().unwrap_or(0.0);
            warnings.push(format!(
                "the corners' own σ (median {median:.3} px) explain only part of the residuals: a common σ of {common:.3} px \
is added to each (a board that is not flat, image noise, or a lens its model does not fit)"
            ));
        }
    }
    let Candidates { mut fits, mut meta, table, selection } = candidates;
    let chosen = choose_model(&fits, options);
    let (chosen_model, m) = fits.swap_remove(chosen);
    let ModelFit { state, fit, kept, outliers: raw_outliers, terms, .. } = m;
    let (used, skipped) = meta.swap_remove(chosen);
    views_skipped.extend(skipped);
    let outliers = raw_outliers
        .into_iter()
        .map(|(o, residual_px)| Outlier {
            view: obs.views[used[o.view]].name.clone(),
            camera: if o.cam == 0 { "left" } else { "right" },
            point: o.point,
            residual_px,
        })
        .collect::<Vec<_>>();
    let views_used: Vec<String> = used.iter().map(|&j| obs.views[j].name.clone()).collect();
    let residuals: Vec<(Obs, DVec2)> =
        kept.iter().zip(&fit.residuals).filter_map(|(o, r)| r.map(|r| (*o, r))).collect();
    let mut view_sq = vec![(0.0, 0usize); used.len()];
    for (o, r) in &residuals {
        view_sq[o.view].0 += r.length_squared();
        view_sq[o.view].1 += 1;
    }
    let view_rms =
        view_sq.iter().zip(&views_used).map(|((s, n), name)| (name.clone(), (s / (*n).max(1) as f64).sqrt())).collect();
    let max_observed_angle = max_observed_angles(&state, &kept);
    let view_poses = state.poses.clone();
    debug_assert_eq!(view_poses.len(), views_used.len());
    let mut rig = StereoRig::new(state.cameras[0], state.cameras[1], state.relative.unwrap());
    let mut quality = quality_json(&state, &fit, terms, options, &views_used, &views_skipped, &outliers);
    quality["max_observed_angle_deg"] =
        json!({ "left": max_observed_angle[0].to_degrees(), "right": max_observed_angle[1].to_degrees() });
    quality["distortion_terms"] = json!(terms.name());
    if weighted {
        // sigma0_px is then the variance factor of the observations' own σ (FORMATS.md),
        // each combined with the common σ the data asked for
        quality["sigma0_of"] = json!("observation sigmas");
        quality["common_sigma_px"] = json!(common);
    }
    rig.quality = Some(quality);
    if options.model.is_none() || options.distortion.is_none() {
        rig.model_selection = Some(selection_json(&selection, chosen_model, options));
    }
    Ok(Calibration {
        rig,
        fit,
        views_used,
        view_poses,
        views_skipped,
        warnings,
        outliers,
        model_table: table,
        selection,
        distortion_terms: terms,
        max_observed_angle,
        view_rms,
        residuals,
        weighted,
        common_sigma: common,
    })
}

/// The input checks and the [`ViewLists`] of the observations.
fn usable_views(obs: &Observations, options: &CalibrationOptions, warnings: &mut Vec<String>) -> Result<ViewLists> {
    if !(options.max_outlier_fraction > 0.0 && options.max_outlier_fraction <= 0.5) {
        return Err(Error::InvalidArgument {
            name: "max_outlier_fraction".into(),
            message: format!("{} is not within (0, 0.5]", options.max_outlier_fraction),
        });
    }
    if obs.target.len() < 6 {
        return Err(err(format!("the target has {} points; at least 6 are needed", obs.target.len())));
    }
    if collinear(&obs.target) {
        return Err(err("the target points are collinear: they cannot fix a pose"));
    }
    // Per camera, per view: the observations kept (≥ 6 points).
    let mut lists: ViewLists = [Vec::new(), Vec::new()];
    // per camera, the views left out and why
    let mut left_out: [Vec<String>; 2] = [Vec::new(), Vec::new()];
    for v in &obs.views {
        for (c, side) in [(0, "left"), (1, "right")] {
            let list: Vec<(usize, DVec2)> = v.camera(c == 1).iter().map(|o| (o.point, o.pixel)).collect();
            if list.is_empty() {
                left_out[c].push(format!("`{}` (no points)", v.name));
                lists[c].push(Vec::new());
            } else if list.len() < 6 {
                warnings.push(format!("view `{}`: {side} camera has {} points (< 6), left out", v.name, list.len()));
                left_out[c].push(format!("`{}` ({} of the 6 points needed)", v.name, list.len()));
                lists[c].push(Vec::new());
            } else {
                lists[c].push(list);
            }
        }
    }
    let usable = |c: usize| lists[c].iter().filter(|l| !l.is_empty()).count();
    for (c, side) in [(0, "left"), (1, "right")] {
        if usable(c) < 3 {
            let why =
                if left_out[c].is_empty() { String::new() } else { format!(" (left out: {})", left_out[c].join(", ")) };
            return Err(err(format!("the {side} camera has {} usable views; at least 3 are needed{why}", usable(c))));
        }
    }
    Ok(lists)
}

/// The views a fit used (indices into the observations) and those it skipped (name, why).
type ViewsUsed = (Vec<usize>, Vec<(String, String)>);

/// Every model tried: the fits that worked (with the views each used and skipped), and per
/// model its σ̂0 or why it failed.
struct Candidates {
    fits: Vec<(ProjectionModel, ModelFit)>,
    /// Per fit: the views it used (indices into the observations) and those skipped, named.
    meta: Vec<ViewsUsed>,
    table: Vec<(ProjectionModel, std::result::Result<f64, String>)>,
    selection: Vec<ModelCandidate>,
}

/// Per model, both cameras' starts ([`model_fit::camera_starts`]) or why there are none.
type CameraStarts = (ProjectionModel, std::result::Result<[CameraStart; 2], String>);

/// Start and fit every model of `cameras` (all of them for `--model auto`), in parallel, the
/// observations weighted with their σ and `common_sigma`.
fn fit_every_model(
    obs: &Observations,
    options: &CalibrationOptions,
    lists: &ViewLists,
    cameras: &[CameraStarts],
    common_sigma: f64,
) -> Result<Candidates> {
    let starts: Vec<(ProjectionModel, std::result::Result<Start, String>)> =
        cameras.iter().map(|(m, c)| (*m, start_for_model(*m, c, obs, lists, common_sigma))).collect();
    if starts.iter().all(|(_, s)| s.is_err()) {
        return Err(err(starts[0].1.as_ref().err().cloned().unwrap_or_default()));
    }
    let mut screened: Vec<Option<Screened>> = hopeless_models(&starts, options).into_iter().map(Some).collect();
    let mut table = Vec::new();
    let mut fits: Vec<(ProjectionModel, ModelFit)> = Vec::new();
    let fit_one = |k: usize, screen: Screened| {
        let (model, st) = &starts[k];
        let r = st.as_ref().map_err(|e| e.clone()).and_then(|st| {
            fit_model(&st.state, &st.obs, options.distortion, options, screen?)
                .map(|m| (m, st.used.clone(), st.skipped.clone()))
        });
        (*model, r)
    };
    // the fits are independent: started longest first (the models with shape parameters,
    // whose Levenberg–Marquardt follows curved valleys, take the longest), each core takes
    // the next as it finishes one, and the results keep the models' order
    let mut order: Vec<usize> = (0..starts.len()).collect();
    order.sort_by_key(|&k| std::cmp::Reverse(starts[k].0.shape_names().len()));
    let slots: Vec<std::sync::Mutex<Option<_>>> = (0..starts.len()).map(|_| std::sync::Mutex::new(None)).collect();
    rayon::scope_fifo(|scope| {
        for &k in &order {
            let (slot, fit_one) = (&slots[k], &fit_one);
            let screen = screened[k].take().expect("each model fits once");
            scope.spawn_fifo(move |_| *slot.lock().unwrap_or_else(|e| e.into_inner()) = Some(fit_one(k, screen)));
        }
    });
    let results: Vec<_> = slots
        .into_iter()
        .map(|slot| slot.into_inner().unwrap_or_else(|e| e.into_inner()).expect("every fit ran"))
        .collect();
    let mut meta = Vec::new();
    let mut selection = Vec::new();
    for (model, r) in results {
        match r {
            Ok((m, mut used, mut skipped)) => {
                // views dropped by the fit: out of `used` (the fit's view indices are compacted)
                for (k, why) in m.dropped_views.iter().rev() {
                    skipped.push((obs.views[used[*k]].name.clone(), why.clone()));
                    used.remove(*k);
                }
                table.push((model, Ok(m.fit.sigma0)));
                selection.push(ModelCandidate {
                    model,
                    sigma0: Ok(m.fit.sigma0),
                    terms: Some(m.terms),
                    distortion_rms_px: Some(distortion_rms_px(&m.state, &m.kept)).filter(|b| b.is_finite()),
                    candidates: m.candidates.clone(),
                });
                fits.push((model, m));
                meta.push((used, skipped));
            }
            Err(e) => {
                table.push((model, Err(e.clone())));
                selection.push(ModelCandidate {
                    model,
                    sigma0: Err(e),
                    terms: None,
                    distortion_rms_px: None,
                    candidates: Vec::new(),
                });
            }
        }
    }
    if fits.is_empty() {
        let reasons: Vec<String> =
            table.iter().map(|(m, r)| format!("{m}: {}", r.as_ref().err().cloned().unwrap_or_default())).collect();
        return Err(err(format!("no model could be fitted ({})", reasons.join("; "))));
    }
    Ok(Candidates { fits, meta, table, selection })
}

/// With the distortion terms given, a model whose σ̂0 after 30 iterations of its first fit
/// is more than this many times the lowest first fit's is not fitted further: what is left
/// to it, outlier rejection, lowers σ̂0 by a quarter at most in the benches (3.84 → 2.89 px),
/// so it cannot come within the selection's tolerance of the winner.
/// With `--distortion auto` no model is stopped: the term selection can take a model from
/// 3.8 px to the winner's 0.1 px (ucm, ds and stereographic on the bench's set).
pub const HOPELESS_SIGMA0_RATIO: f64 = 10.0;

/// Per start, whether the model is fitted and, where it was screened, the screen its first
/// fit goes on from ([`model_fit::screen`]); or why it is not fitted further.
type Screened = std::result::Result<Option<Screen>, String>;

/// For `--model auto` with given terms: per start, [`Screened`]. Every model's first fit runs
/// [`model_fit::SCREEN_ITERATIONS`] at most, in parallel; a model is stopped where its σ̂0
/// then exceeds [`HOPELESS_SIGMA0_RATIO`] × the lowest σ̂0 of a first fit that had converged
/// by then; the others' fits go on from their screens (the same steps as unscreened). The
/// decision depends on the data alone, not on timing.
fn hopeless_models(
    starts: &[(ProjectionModel, std::result::Result<Start, String>)],
    options: &CalibrationOptions,
) -> Vec<Screened> {
    if starts.len() < 2 || options.distortion.is_none() {
        return starts.iter().map(|_| Ok(None)).collect();
    }
    let screens: Vec<Option<Screen>> = starts
        .par_iter()
        .map(|(_, st)| {
            st.as_ref().ok().and_then(|st| model_fit::screen(&st.state, &st.obs, options.distortion, options))
        })
        .collect();
    let best = screens.iter().flatten().filter(|s| s.converged).map(|s| s.sigma0).fold(f64::INFINITY, f64::min);
    screens
        .into_iter()
        .map(|s| match s {
            Some(Screen { sigma0, .. }) if sigma0 > HOPELESS_SIGMA0_RATIO * best => Err(format!(
                "not fitted further: σ̂0 {sigma0:.3} after at most {} iterations of its first fit, more than \
{HOPELESS_SIGMA0_RATIO}× the best first fit's {best:.3}",
                model_fit::SCREEN_ITERATIONS
            )),
            s => Ok(s),
        })
        .collect()
}

/// Models within this fraction of the best σ̂0 (at least; see [`choose_model`]) are a tie.
const SELECTION_TOLERANCE: f64 = 0.01;

/// The index of the winning fit.
fn choose_model(fits: &[(ProjectionModel, ModelFit)], options: &CalibrationOptions) -> usize {
    // The smallest σ̂0 wins (paper section 4). Distortion terms can bend one model into
    // another (an odd polynomial in r* turns sin(φ/2) into φ almost exactly), so among models
    // whose σ̂0 the data cannot tell from the best one's the simplest wins: within 1 % or three
    // standard errors of σ̂0 (its relative standard error is 1/sqrt(2r)), whichever is larger.
    let (best, best_sigma) = fits
        .iter()
        .enumerate()
        .map(|(i, f)| (i, f.1.fit.sigma0))
        .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
    let tolerance = SELECTION_TOLERANCE.max(3.0 / (2.0 * fits[best].1.fit.redundancy.max(1) as f64).sqrt());
    let close: Vec<usize> =
        (0..fits.len()).filter(|&i| fits[i].1.fit.sigma0 <= (1.0 + tolerance) * best_sigma).collect();
    // Tie-break: the model that needs the least distortion to fit, measured as the RMS
    // displacement (px) its distortion applies to the observed points.
    let bend: Vec<f64> = fits.iter().map(|(_, f)| distortion_rms_px(&f.state, &f.kept)).collect();
    // Among those, the model with fewer shape parameters first (ucm's ξ, eucm's and ds' two
    // can imitate Table 1's models and their distortion), then the least distortion.
    let n_shape = |i: usize| fits[i].0.shape_names().len();
    if close.len() == 1 {
        close[0]
    } else if options.distortion == Some(DistortionTerms::None) {
        *close.iter().min_by_key(|&&i| n_shape(i)).unwrap()
    } else {
        *close.iter().min_by(|&&a, &&b| n_shape(a).cmp(&n_shape(b)).then(bend[a].total_cmp(&bend[b]))).unwrap()
    }
}

/// Per camera, the largest angle φ = atan2(ρ, Z) of the kept observations' rays.
fn max_observed_angles(state: &State, kept: &[Obs]) -> [f64; 2] {
    let mut max = [0.0f64; 2];
    for o in kept {
        let (r, t) = state.poses[o.view];
        let q = r * (state.target[o.point] - t);
        let ray = match (o.cam, state.relative) {
            (0, _) => q,
            (_, Some(rel)) => rel.left_to_right(q),
            _ => continue,
        };
        let phi = (ray.x * ray.x + ray.y * ray.y).sqrt().atan2(ray.z);
        max[o.cam] = max[o.cam].max(phi);
    }
    max
}

/// The target coordinates estimated with `refine_target`: all but the datum (the first
/// point, the point farthest from it, and the coordinate of a third point — the one farthest
/// from their line — along the axis closest to the normal of the three).
pub fn free_target_coordinates(points: &[DVec3]) -> Vec<(usize, usize)> {
    let a = 0;
    let far =
        |f: &dyn Fn(DVec3) -> f64| (0..points.len()).max_by(|&i, &j| f(points[i]).total_cmp(&f(points[j]))).unwrap();
    let b = far(&|p| (p - points[a]).length());
    let dir = (points[b] - points[a]).normalize_or_zero();
    let c = far(&|p| (p - points[a]).cross(dir).length());
    let normal = (points[b] - points[a]).cross(points[c] - points[a]);
    let axis = (0..3).max_by(|&i, &j| normal[i].abs().total_cmp(&normal[j].abs())).unwrap();
    (0..points.len())
        .flat_map(|p| (0..3).map(move |k| (p, k)))
        .filter(|&(p, k)| p != a && p != b && !(p == c && k == axis))
        .collect()
}

fn collinear(points: &[DVec3]) -> bool {
    let p0 = points[0];
    let Some(p1) = points.iter().copied().find(|p| (*p - p0).length() > 0.0) else { return true };
    let d = (p1 - p0).normalize();
    let scale = points.iter().map(|p| (*p - p0).length()).fold(0.0, f64::max);
    points.iter().all(|p| (*p - p0).cross(d).length() <= 1e-9 * scale)
}
