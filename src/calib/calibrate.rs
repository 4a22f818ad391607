//! `calibrate`: observations → calibration@1, with model selection by σ̂0 (paper section 4),
//! iterative outlier rejection and the paper's quality figures.

use super::bundle::{adjust, Fit, Obs, Pose, Settings, State};
use super::init::{init_camera, relative_from_poses};
use super::linalg::log_so3;
use super::observations::Observations;
use crate::camera::{ProjectionModel, INTRINSIC_NAMES};
use crate::error::{Error, Result};
use crate::rig::StereoRig;
use glam::{DVec2, DVec3};
use rayon::prelude::*;
use serde_json::{json, Value};

/// Which distortion terms are estimated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DistortionTerms {
    None,
    /// k1, k2, k3.
    #[default]
    Radial,
    /// k1, k2, k3, p1, p2.
    RadTan,
}

impl DistortionTerms {
    pub fn free_intrinsics(self) -> Vec<usize> {
        match self {
            DistortionTerms::None => vec![0, 1, 2, 3],
            DistortionTerms::Radial => vec![0, 1, 2, 3, 4, 5, 6],
            DistortionTerms::RadTan => vec![0, 1, 2, 3, 4, 5, 6, 7, 8],
        }
    }
}

/// Options of [`calibrate`].
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationOptions {
    /// `None`: every Table 1 model that can image the observed field, the smallest σ̂0 wins.
    pub model: Option<ProjectionModel>,
    pub distortion: DistortionTerms,
    pub max_iterations: usize,
    /// Estimate the target points too (they are then only approximately known); the datum
    /// is the first point, the point farthest from it, and one coordinate of a third point
    /// (seven fixed coordinates: position, orientation and scale of the target frame).
    pub refine_target: bool,
    /// Observations whose residual exceeds this many σ̂0 are removed, iteratively; the
    /// limit is raised to sqrt(2 ln N) σ̂0 for N observations where that is larger, so that
    /// fewer than one good observation is expected past it.
    pub outlier_sigmas: f64,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            model: None,
            distortion: DistortionTerms::Radial,
            refine_target: false,
            max_iterations: 100,
            outlier_sigmas: 3.4,
        }
    }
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

/// One model's adjusted state, fit, the observations kept, the outliers removed and the
/// views dropped as a whole (index into the start's `used`, reason).
type ModelFit = (State, Fit, Vec<Obs>, Vec<(Obs, f64)>, Vec<(usize, String)>);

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
        None => ProjectionModel::ALL.to_vec(),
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
    for (model, r) in results {
        match r {
            Ok((m, mut used, mut skipped)) => {
                // views dropped by the fit: out of `used` (the fit's view indices are compacted)
                for (k, why) in m.4.iter().rev() {
                    skipped.push((obs.views[used[*k]].name.clone(), why.clone()));
                    used.remove(*k);
                }
                table.push((model, Ok(m.1.sigma0)));
                fits.push((model, m));
                meta.push((used, skipped));
            }
            Err(e) => table.push((model, Err(e))),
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
    let best_sigma = fits.iter().map(|f| f.1 .1.sigma0).fold(f64::INFINITY, f64::min);
    let close: Vec<usize> = (0..fits.len()).filter(|&i| fits[i].1 .1.sigma0 <= 1.01 * best_sigma).collect();
    // Tie-break: the model that needs the least distortion to fit, measured as the RMS
    // displacement (px) its distortion applies to the observed points.
    let bend: Vec<(ProjectionModel, f64)> = fits.iter().map(|(m, f)| (*m, distortion_rms_px(&f.0, &f.2))).collect();
    let chosen = if close.len() == 1 || options.distortion == DistortionTerms::None {
        close[0]
    } else {
        *close.iter().min_by(|&&a, &&b| bend[a].1.total_cmp(&bend[b].1)).unwrap()
    };
    let (_, (state, fit, kept, raw_outliers, _)) = fits.swap_remove(chosen);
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
    let mut rig = StereoRig::new(state.cameras[0], state.cameras[1], state.relative.unwrap());
    rig.quality = Some(quality_json(&state, &fit, options, &views_used, &views_skipped, &outliers));
    if options.model.is_none() {
        rig.model_selection = Some(Value::Array(
            table
                .iter()
                .map(|(m, r)| {
                    let mut v = match r {
                        Ok(s) => json!({ "model": m.name(), "sigma0_px": s }),
                        Err(e) => json!({ "model": m.name(), "error": e }),
                    };
                    if let Some((_, b)) = bend.iter().find(|(bm, _)| bm == m).filter(|(_, b)| b.is_finite()) {
                        v["distortion_rms_px"] = json!(b);
                    }
                    v
                })
                .collect(),
        ));
    }
    Ok(Calibration { rig, fit, views_used, views_skipped, warnings, outliers, model_table: table, view_rms, residuals })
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

fn fit_model(
    start: &State,
    obs: &[Obs],
    distortion: DistortionTerms,
    options: &CalibrationOptions,
) -> std::result::Result<ModelFit, String> {
    let mut state = start.clone();
    let mut kept = obs.to_vec();
    let mut outliers = Vec::new();
    let free = distortion.free_intrinsics();
    let settings = Settings {
        free_intrinsics: vec![free.clone(), free],
        free_target: if options.refine_target { free_target_coordinates(&start.target) } else { Vec::new() },
        max_iterations: options.max_iterations,
    };
    let mut dropped_views: Vec<(usize, String)> = Vec::new();
    for round in 0..10 {
        let fit = adjust(&mut state, &kept, &settings)
            .ok_or_else(|| "the adjustment failed (a point left the model's field)".to_string())?;
        if !fit.converged {
            return Err(format!("did not converge in {} iterations (last σ̂0 = {:.3} px)", fit.iterations, fit.sigma0));
        }
        if !fit.sigma0.is_finite() {
            return Err("no redundancy: too few observations for the parameters".into());
        }
        if round == 0 {
            let bad = bad_views(&kept, &fit, state.poses.len());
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
                continue;
            }
        }
        let limit = options.outlier_sigmas.max((2.0 * (kept.len() as f64).ln()).sqrt()) * fit.sigma0;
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
            return Ok((state, fit, kept, outliers, dropped_views));
        }
        if outliers.len() * 20 > obs.len() {
            return Err(format!(
                "does not fit: {} of {} observations lie beyond {:.2} px (σ̂0 = {:.3} px)",
                outliers.len(),
                obs.len(),
                limit,
                fit.sigma0
            ));
        }
        kept = next;
    }
    Err("outlier rejection did not settle in 10 rounds".into())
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
    options: &CalibrationOptions,
    views_used: &[String],
    views_skipped: &[(String, String)],
    outliers: &[Outlier],
) -> Value {
    let sd = |i: usize| fit.covariance.at(i, i).max(0.0).sqrt();
    let free = options.distortion.free_intrinsics();
    let mut std = serde_json::Map::new();
    for (c, side) in ["left", "right"].iter().enumerate() {
        let mut m = serde_json::Map::new();
        for (k, &p) in free.iter().enumerate() {
            m.insert(INTRINSIC_NAMES[p].to_string(), json!(sd(fit.layout.camera_start[c] + k)));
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
