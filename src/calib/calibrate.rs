//! `calibrate`: observations → calibration@1, with model selection by σ̂0 (paper section 4),
//! iterative outlier rejection and the paper's quality figures.

use super::bundle::{adjust, Fit, Obs, Pose, Settings, State};
use super::init::{init_camera, relative_from_poses};
use super::linalg::log_so3;
use super::observations::Observations;
use super::stats;
use crate::camera::{Camera, ProjectionModel, INTRINSIC_NAMES};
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
    /// A model whose outliers exceed this fraction of the observations does not fit. 5 %:
    /// a wrong model loses its periphery; the corners of small boards seen at the rim can
    /// be that heavy-tailed too (their precision varies with the square size), where a
    /// larger fraction lets the fit through.
    pub max_outlier_fraction: f64,
}

/// The default of [`CalibrationOptions::max_outlier_fraction`].
pub const DEFAULT_MAX_OUTLIER_FRACTION: f64 = 0.05;

/// Iterations a fit may take. The shape of ucm, eucm and ds trades off against the radial
/// terms along a long curved valley of Ω, which Levenberg–Marquardt follows in small steps:
/// on the real set in ../shared/data their radtan fits need about 350 (100 was the cap
/// before, and they were reported as not converging); Table 1's models take 5–30.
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
}

impl Calibration {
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

/// `quality.views_skipped` (FORMATS.md): `[{name, reason}, …]`.
fn skipped_json(skipped: &[(String, String)]) -> Value {
    Value::Array(skipped.iter().map(|(n, r)| json!({ "name": n, "reason": r })).collect())
}

/// One model's adjusted state and fit, the observations kept, the outliers removed, the
/// views dropped as a whole (index into the start's `used`, reason), the distortion terms
/// and the candidates tried for them.
struct ModelFit {
    state: State,
    fit: Fit,
    kept: Vec<Obs>,
    outliers: Vec<(Obs, f64)>,
    dropped_views: Vec<(usize, String)>,
    terms: DistortionTerms,
    candidates: Vec<TermsCandidate>,
}

/// A view whose median residual exceeds this many times the median over all views is left
/// out as a whole (its board moved between the two exposures, bent, or was mislabelled):
/// point-wise rejection would otherwise eat into it and still leave it biased.
const VIEW_MEDIAN_FACTOR: f64 = 3.0;

fn err(message: impl Into<String>) -> Error {
    Error::Calibration(message.into())
}

/// Calibrate a stereo rig from target observations.
pub fn calibrate(obs: &Observations, options: &CalibrationOptions) -> Result<Calibration> {
    let mut warnings = Vec::new();
    let mut views_skipped = Vec::new();
    if !(options.max_outlier_fraction > 0.0 && options.max_outlier_fraction <= 0.5) {
        return Err(Error::InvalidArgument {
            name: "--max-outlier-fraction".into(),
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
    let mut lists: [Vec<Vec<(usize, DVec2)>>; 2] = [Vec::new(), Vec::new()];
    for v in &obs.views {
        for (c, side) in [(0, "left"), (1, "right")] {
            let list: Vec<(usize, DVec2)> = v.camera(c == 1).iter().map(|o| (o.point, o.pixel)).collect();
            if !list.is_empty() && list.len() < 6 {
                warnings.push(format!("view `{}`: {side} camera has {} points (< 6), left out", v.name, list.len()));
                lists[c].push(Vec::new());
            } else {
                lists[c].push(list);
            }
        }
    }
    let usable = |c: usize| lists[c].iter().filter(|l| !l.is_empty()).count();
    for (c, side) in [(0, "left"), (1, "right")] {
        if usable(c) < 3 {
            return Err(err(format!("the {side} camera has {} usable views; at least 3 are needed", usable(c))));
        }
    }
    let models: Vec<ProjectionModel> = match options.model {
        Some(m) => vec![m],
        // Every model gets its own start and fit; one that cannot image the field fails there.
        None => ProjectionModel::EVERY.to_vec(),
    };
    let starts: Vec<(ProjectionModel, std::result::Result<Start, String>)> =
        models.par_iter().map(|&m| (m, start_for_model(m, obs, &lists))).collect();
    if starts.iter().all(|(_, s)| s.is_err()) {
        return Err(err(starts[0].1.as_ref().err().cloned().unwrap_or_default()));
    }
    let mut table = Vec::new();
    let mut fits: Vec<(ProjectionModel, ModelFit)> = Vec::new();
    let results: Vec<_> = starts
        .par_iter()
        .map(|(model, st)| {
            let r = st.as_ref().map_err(|e| e.clone()).and_then(|st| {
                fit_model(&st.state, &st.obs, options.distortion, options)
                    .map(|m| (m, st.used.clone(), st.skipped.clone()))
            });
            (*model, r)
        })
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
    // The smallest σ̂0 wins (paper section 4). Distortion terms can bend one model into
    // another (an odd polynomial in r* turns sin(φ/2) into φ almost exactly), so among models
    // within 1 % of the best σ̂0 the one whose distortion moves the points least wins.
    let best_sigma = fits.iter().map(|f| f.1.fit.sigma0).fold(f64::INFINITY, f64::min);
    let close: Vec<usize> = (0..fits.len()).filter(|&i| fits[i].1.fit.sigma0 <= 1.01 * best_sigma).collect();
    // Tie-break: the model that needs the least distortion to fit, measured as the RMS
    // displacement (px) its distortion applies to the observed points.
    let bend: Vec<f64> = fits.iter().map(|(_, f)| distortion_rms_px(&f.state, &f.kept)).collect();
    // Among those, the model with fewer shape parameters first (ucm's ξ, eucm's and ds' two
    // can imitate Table 1's models and their distortion), then the least distortion.
    let n_shape = |i: usize| fits[i].0.shape_names().len();
    let chosen = if close.len() == 1 {
        close[0]
    } else if options.distortion == Some(DistortionTerms::None) {
        *close.iter().min_by_key(|&&i| n_shape(i)).unwrap()
    } else {
        *close.iter().min_by(|&&a, &&b| n_shape(a).cmp(&n_shape(b)).then(bend[a].total_cmp(&bend[b]))).unwrap()
    };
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
    let mut rig = StereoRig::new(state.cameras[0], state.cameras[1], state.relative.unwrap());
    let mut quality = quality_json(&state, &fit, terms, options, &views_used, &views_skipped, &outliers);
    quality["max_observed_angle_deg"] =
        json!({ "left": max_observed_angle[0].to_degrees(), "right": max_observed_angle[1].to_degrees() });
    quality["distortion_terms"] = json!(terms.name());
    rig.quality = Some(quality);
    if options.model.is_none() || options.distortion.is_none() {
        rig.model_selection = Some(selection_json(&selection, chosen_model, options));
    }
    Ok(Calibration {
        rig,
        fit,
        views_used,
        views_skipped,
        warnings,
        outliers,
        model_table: table,
        selection,
        distortion_terms: terms,
        max_observed_angle,
        view_rms,
        residuals,
    })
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

/// calibration@1's `model_selection`: per projection model its σ̂0, its distortion terms and
/// every distortion candidate with Ω, redundancy, σ̂0, the F-test and the verdict.
fn selection_json(selection: &[ModelCandidate], chosen: ProjectionModel, options: &CalibrationOptions) -> Value {
    Value::Array(
        selection
            .iter()
            .map(|m| {
                let mut v = match &m.sigma0 {
                    Ok(s) => json!({ "model": m.model.name(), "sigma0_px": s }),
                    Err(e) => json!({ "model": m.model.name(), "error": e }),
                };
                if let Some(t) = m.terms {
                    v["distortion"] = json!(t.name());
                }
                if let Some(b) = m.distortion_rms_px {
                    v["distortion_rms_px"] = json!(b);
                }
                v["selected"] = json!(m.model == chosen && m.sigma0.is_ok());
                if !m.candidates.is_empty() {
                    v["significance"] = json!(options.significance);
                    v["candidates"] = Value::Array(
                        m.candidates
                            .iter()
                            .map(|c| {
                                let mut e = json!({ "distortion": c.terms.name(), "verdict": c.verdict });
                                match &c.fit {
                                    Ok((omega, r, s0)) => {
                                        e["omega_px2"] = json!(omega);
                                        e["redundancy"] = json!(r);
                                        e["sigma0_px"] = json!(s0);
                                    }
                                    Err(why) => e["error"] = json!(why),
                                }
                                if let Some((f, p)) = c.test {
                                    e["f_statistic"] = json!(f);
                                    e["p_value"] = json!(p);
                                }
                                e
                            })
                            .collect(),
                    );
                }
                v
            })
            .collect(),
    )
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

/// RMS over the observations of how far the distortion moves them, in pixels:
/// |c · (x_d − x*)| with x* the ideal point of the observed x_d.
fn distortion_rms_px(state: &State, obs: &[Obs]) -> f64 {
    let mut sum = 0.0;
    let mut n = 0usize;
    for o in obs {
        let cam = &state.cameras[o.cam];
        let xd = DVec2::new((o.pixel.x - cam.xh) / cam.cx, (o.pixel.y - cam.yh) / cam.cy);
        if let Some(ideal) = cam.distortion.remove(xd) {
            let d = (xd - ideal) * DVec2::new(cam.cx, cam.cy);
            sum += d.length_squared();
            n += 1;
        }
    }
    if n == 0 {
        f64::INFINITY
    } else {
        (sum / n as f64).sqrt()
    }
}

/// A model's start: the state and the observations of the views that could be started.
struct Start {
    state: State,
    obs: Vec<Obs>,
    used: Vec<usize>,
    skipped: Vec<(String, String)>,
}

/// The start for `model` (paper section 4: a DLT-like start): each camera on its own
/// ([`init_camera`]), then the relative orientation from the views both cameras saw.
fn start_for_model(
    model: ProjectionModel,
    obs: &Observations,
    lists: &[Vec<Vec<(usize, DVec2)>>; 2],
) -> std::result::Result<Start, String> {
    let (l, r) = rayon::join(
        || init_camera(model, obs.image_size[0], &obs.target, &lists[0]),
        || init_camera(model, obs.image_size[1], &obs.target, &lists[1]),
    );
    let (cam_l, poses_l, _) = l.ok_or_else(|| format!("no {model} start found for the left camera"))?;
    let (cam_r, poses_r, _) = r.ok_or_else(|| format!("no {model} start found for the right camera"))?;
    let cams = [cam_l, cam_r];
    let poses: Vec<[Option<Pose>; 2]> = (0..obs.views.len())
        .map(|j| {
            let has = |c: usize| !lists[c][j].is_empty();
            [poses_l[j].filter(|_| has(0)), poses_r[j].filter(|_| has(1))]
        })
        .collect();
    let both: Vec<(Pose, Pose)> = poses.iter().filter_map(|p| Some((p[0]?, p[1]?))).collect();
    let relative = relative_from_poses(&both).ok_or_else(|| "no view is seen by both cameras".to_string())?;
    let mut used = Vec::new();
    let mut state_poses = Vec::new();
    let mut skipped = Vec::new();
    for (j, v) in obs.views.iter().enumerate() {
        let pose = match poses[j] {
            [Some(p), _] => Some(p),
            [None, Some((rr, tr))] => {
                let rl = relative.rotation.transpose() * rr;
                Some((rl, tr - rl.transpose() * relative.translation))
            }
            [None, None] => None,
        };
        match pose {
            Some(p) => {
                used.push(j);
                state_poses.push(p);
            }
            None if !lists[0][j].is_empty() || !lists[1][j].is_empty() => {
                skipped.push((v.name.clone(), format!("no start pose found ({model} start)")))
            }
            None => skipped.push((v.name.clone(), "no camera has ≥ 6 points".to_string())),
        }
    }
    if used.len() < 3 {
        return Err(format!("only {} views could be started; at least 3 are needed", used.len()));
    }
    let mut all_obs = Vec::new();
    for (k, &j) in used.iter().enumerate() {
        for (c, list) in lists.iter().enumerate() {
            for &(p, px) in &list[j] {
                all_obs.push(Obs { view: k, cam: c, point: p, pixel: px });
            }
        }
    }
    let state =
        State { cameras: cams.to_vec(), relative: Some(relative), poses: state_poses, target: obs.target.clone() };
    Ok(Start { state, obs: all_obs, used, skipped })
}

/// What every fit of one model shares: the options and the free target coordinates (their
/// datum chosen once, on the given target).
struct FitContext<'a> {
    options: &'a CalibrationOptions,
    free_target: Vec<(usize, usize)>,
}

/// Adjust `state` on `obs` with `terms` free; an error where it fails or does not converge.
fn adjust_terms(
    state: &mut State,
    obs: &[Obs],
    terms: DistortionTerms,
    ctx: &FitContext,
) -> std::result::Result<Fit, String> {
    let free = terms.free_for(state.cameras[0].model);
    let settings = Settings {
        free_intrinsics: vec![free.clone(), free],
        free_target: ctx.free_target.clone(),
        max_iterations: ctx.options.max_iterations,
    };
    let fit = adjust(state, obs, &settings)
        .ok_or_else(|| "the adjustment failed (a point left the model's field)".to_string())?;
    if !fit.converged {
        return Err(format!("did not converge in {} iterations (last σ̂0 = {:.3} px)", fit.iterations, fit.sigma0));
    }
    if !fit.sigma0.is_finite() {
        return Err("no redundancy: too few observations for the parameters".into());
    }
    Ok(fit)
}

/// Fit one projection model: the first fit drops whole views that do not fit
/// ([`bad_views`]), then outliers are removed until none is left. With `terms` = `None` the
/// outlier rejection runs with the radial terms, then every set of [`DistortionTerms::ALL`]
/// is fitted to the same observations and [`select_terms`] chooses; the rejection then goes
/// on with the chosen terms.
fn fit_model(
    start: &State,
    obs: &[Obs],
    terms: Option<DistortionTerms>,
    options: &CalibrationOptions,
) -> std::result::Result<ModelFit, String> {
    // the models of other tools start without distortion terms (as their tools use them):
    // their shape would be nearly degenerate with the radial terms in a first fit
    let shaped = !start.cameras[0].model.shape_names().is_empty();
    let base = terms.unwrap_or(if shaped { DistortionTerms::None } else { DistortionTerms::Radial });
    let ctx = FitContext {
        options,
        free_target: if options.refine_target { free_target_coordinates(&start.target) } else { Vec::new() },
    };
    let ctx = &ctx;
    let mut state = start.clone();
    for c in state.cameras.iter_mut() {
        // fit the full model's domain; the trusted field is cut once the fit is done
        *c = Camera { max_angle: c.domain_angle(), ..base.restrict(c) };
    }
    let mut kept = obs.to_vec();
    let mut outliers = Vec::new();
    let mut fit = adjust_terms(&mut state, &kept, base, ctx)?;
    let bad = bad_views(&kept, &fit, state.poses.len());
    let mut dropped_views: Vec<(usize, String)> = Vec::new();
    if !bad.is_empty() && state.poses.len() - bad.len() >= 3 {
        for &(k, _) in bad.iter().rev() {
            state.poses.remove(k);
        }
        let drop: Vec<usize> = bad.iter().map(|b| b.0).collect();
        kept = kept
            .into_iter()
            .filter(|o| !drop.contains(&o.view))
            .map(|mut o| {
                o.view -= drop.iter().filter(|&&d| d < o.view).count();
                o
            })
            .collect();
        dropped_views = bad;
        fit = adjust_terms(&mut state, &kept, base, ctx)?;
    }
    reject_outliers(&mut state, &mut kept, &mut fit, base, &mut outliers, obs.len(), ctx)?;
    let (terms, candidates) = match terms {
        Some(t) => (t, Vec::new()),
        None => {
            let (chosen, candidates, fitted) = select_terms(&state, &fit, &kept, base, ctx);
            if let Some((s, f)) = fitted {
                state = s;
                fit = f;
                reject_outliers(&mut state, &mut kept, &mut fit, chosen, &mut outliers, obs.len(), ctx)?;
            }
            (chosen, candidates)
        }
    };
    Ok(ModelFit { state, fit, kept, outliers, dropped_views, terms, candidates })
}

/// Remove observations beyond the outlier limit and refit, until none is beyond it.
fn reject_outliers(
    state: &mut State,
    kept: &mut Vec<Obs>,
    fit: &mut Fit,
    terms: DistortionTerms,
    outliers: &mut Vec<(Obs, f64)>,
    n_total: usize,
    ctx: &FitContext,
) -> std::result::Result<(), String> {
    for _ in 0..10 {
        let limit = ctx.options.outlier_sigmas.max((2.0 * (kept.len() as f64).ln()).sqrt()) * fit.sigma0;
        let mut next = Vec::with_capacity(kept.len());
        let mut removed = 0;
        for (o, r) in kept.iter().zip(&fit.residuals) {
            match r {
                Some(r) if r.length() > limit && fit.sigma0 > 0.0 => {
                    outliers.push((*o, r.length()));
                    removed += 1;
                }
                _ => next.push(*o),
            }
        }
        if removed == 0 {
            return Ok(());
        }
        if outliers.len() as f64 > ctx.options.max_outlier_fraction * n_total as f64 {
            return Err(format!(
                "does not fit: {} of {} observations lie beyond {:.2} px (σ̂0 = {:.3} px), more than {:.0} % \
(--max-outlier-fraction; corners whose precision varies, e.g. small board squares at the rim, can be that \
heavy-tailed)",
                outliers.len(),
                n_total,
                limit,
                fit.sigma0,
                100.0 * ctx.options.max_outlier_fraction
            ));
        }
        *kept = next;
        *fit = adjust_terms(state, kept, terms, ctx)?;
    }
    Err("outlier rejection did not settle in 10 rounds".into())
}

/// `--distortion auto`: fit every set of [`DistortionTerms::ALL`] to the same observations
/// (each started from the `base` fit, so the richer sets need a few iterations only) and take
/// the smallest set the data cannot reject. A set with p parameters is tested against the
/// largest set that could be fitted (q > p parameters, both cameras counted) by
/// F = ((Ω_p − Ω_q) / (q − p)) / (Ω_q / r_q), which is F(q − p, r_q)-distributed when the
/// smaller set is the true model and the noise Gaussian; it is rejected when P(F' > F) < α.
/// Returns the chosen terms, every candidate with its verdict, and the chosen fit where it is
/// not the base's.
fn select_terms(
    state: &State,
    fit: &Fit,
    kept: &[Obs],
    base: DistortionTerms,
    ctx: &FitContext,
) -> (DistortionTerms, Vec<TermsCandidate>, Option<(State, Fit)>) {
    type Fitted = std::result::Result<(State, Fit), String>;
    // the models of other tools: none or radtan (Kalibr omni + radtan; eucm and ds are used
    // without distortion); Table 1's: every set
    let candidates: &[DistortionTerms] = if state.cameras[0].model.shape_names().is_empty() {
        &DistortionTerms::ALL
    } else {
        &[DistortionTerms::None, DistortionTerms::RadTan]
    };
    let mut fits: Vec<(DistortionTerms, Fitted)> = candidates
        .par_iter()
        .map(|&t| {
            if t == base {
                return (t, Ok((state.clone(), fit.clone())));
            }
            let mut s = state.clone();
            for c in s.cameras.iter_mut() {
                *c = t.restrict(c);
            }
            (t, adjust_terms(&mut s, kept, t, ctx).map(|f| (s, f)))
        })
        .collect();
    let n_params = |t: DistortionTerms| 2 * t.len();
    // the reference: the largest set that could be fitted (the base always was)
    let reference = fits.iter().rev().find(|(_, r)| r.is_ok()).map(|(t, _)| *t).unwrap_or(base);
    let (ref_omega, ref_r) = match &fits.iter().find(|(t, _)| *t == reference).unwrap().1 {
        Ok((_, f)) => (f.omega, f.redundancy),
        Err(_) => unreachable!("the reference was fitted"),
    };
    let mut chosen = None;
    let mut candidates = Vec::new();
    for (t, r) in &fits {
        let candidate = match r {
            Err(why) => TermsCandidate { terms: *t, fit: Err(why.clone()), test: None, verdict: "failed".into() },
            Ok((_, f)) => {
                let stats = Ok((f.omega, f.redundancy, f.sigma0));
                if *t == reference {
                    let verdict = if chosen.is_none() { "chosen (largest set)" } else { "reference (largest set)" };
                    chosen.get_or_insert(*t);
                    TermsCandidate { terms: *t, fit: stats, test: None, verdict: verdict.into() }
                } else {
                    let d1 = (n_params(reference) - n_params(*t)) as f64;
                    let d2 = ref_r as f64;
                    let f_stat = ((f.omega - ref_omega).max(0.0) / d1) / (ref_omega / d2);
                    let p = stats::f_upper_tail(f_stat, d1, d2);
                    let alpha = ctx.options.significance;
                    let verdict = if p < alpha {
                        format!("rejected: p < {alpha} against {reference}")
                    } else if chosen.is_none() {
                        chosen = Some(*t);
                        "chosen: the smallest set not rejected".to_string()
                    } else {
                        "not rejected, larger than the chosen set".to_string()
                    };
                    TermsCandidate { terms: *t, fit: stats, test: Some((f_stat, p)), verdict }
                }
            }
        };
        candidates.push(candidate);
    }
    let chosen = chosen.unwrap_or(reference);
    let fitted = if chosen == base {
        None
    } else {
        let k = fits.iter().position(|(t, _)| *t == chosen).unwrap();
        fits.swap_remove(k).1.ok()
    };
    (chosen, candidates, fitted)
}

/// Views (ascending index) whose median residual length exceeds [`VIEW_MEDIAN_FACTOR`] times
/// the median of the views' medians, with the reason.
fn bad_views(obs: &[Obs], fit: &Fit, n_views: usize) -> Vec<(usize, String)> {
    let mut per_view: Vec<Vec<f64>> = vec![Vec::new(); n_views];
    for (o, r) in obs.iter().zip(&fit.residuals) {
        if let Some(r) = r {
            per_view[o.view].push(r.length());
        }
    }
    let median = |v: &mut Vec<f64>| -> Option<f64> {
        v.sort_by(|a, b| a.total_cmp(b));
        (!v.is_empty()).then(|| v[v.len() / 2])
    };
    let medians: Vec<Option<f64>> = per_view.iter_mut().map(median).collect();
    let Some(overall) = median(&mut medians.iter().flatten().copied().collect()) else { return Vec::new() };
    medians
        .iter()
        .enumerate()
        .filter_map(|(k, m)| {
            let m = (*m)?;
            (m > VIEW_MEDIAN_FACTOR * overall && overall > 0.0).then(|| {
                (k, format!("its median residual {m:.2} px is {:.1}× the median over all views ({overall:.2} px): the board moved between the two exposures, bent or was misdetected", m / overall))
            })
        })
        .collect()
}

fn quality_json(
    state: &State,
    fit: &Fit,
    terms: DistortionTerms,
    options: &CalibrationOptions,
    views_used: &[String],
    views_skipped: &[(String, String)],
    outliers: &[Outlier],
) -> Value {
    let sd = |i: usize| fit.covariance.at(i, i).max(0.0).sqrt();
    let model = state.cameras[0].model;
    let free = terms.free_for(model);
    let mut std = serde_json::Map::new();
    for (c, side) in ["left", "right"].iter().enumerate() {
        let mut m = serde_json::Map::new();
        for (k, &p) in free.iter().enumerate() {
            // the shape parameters under their calibration@1 names (xi, alpha, beta)
            let name = match p.checked_sub(crate::camera::SHAPE_START) {
                Some(s) => model.shape_names()[s],
                None => INTRINSIC_NAMES[p],
            };
            m.insert(name.to_string(), json!(sd(fit.layout.camera_start[c] + k)));
        }
        std.insert(side.to_string(), Value::Object(m));
    }
    if let Some(s) = fit.layout.relative_start {
        std.insert(
            "relative".into(),
            json!({
                "rotation_vector_deg": [sd(s).to_degrees(), sd(s + 1).to_degrees(), sd(s + 2).to_degrees()],
                "translation": [sd(s + 3), sd(s + 4), sd(s + 5)],
            }),
        );
    }
    let rv = state.relative.map(|r| log_so3(r.rotation)).unwrap_or(DVec3::ZERO);
    let mut q = json!({
        "sigma0_px": fit.sigma0,
        "redundancy": fit.redundancy,
        "rms_px": fit.rms,
        "iterations": fit.iterations,
        "relative_rotation_vector_deg": [rv.x.to_degrees(), rv.y.to_degrees(), rv.z.to_degrees()],
        "std": std,
        "views_used": views_used.len(),
        "views_skipped": skipped_json(views_skipped),
        "outliers": outliers.iter().map(|o| json!({ "view": o.view, "camera": o.camera, "point": o.point, "residual_px": o.residual_px })).collect::<Vec<_>>(),
    });
    if options.refine_target {
        q["target"] = Value::Array(state.target.iter().map(|p| json!([p.x, p.y, p.z])).collect());
    }
    q
}
