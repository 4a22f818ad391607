//! Fitting one projection model (paper section 4): its start without a guess, the bundle
//! adjustment, whole views and single observations that do not fit left out, and the choice
//! of distortion terms by the F-test (`--distortion auto`).

use super::bundle::{adjust_from, gauss_newton_omega, Fit, Obs, Pose, Progress, Settings, State};
use super::calibrate::{free_target_coordinates, CalibrationOptions, DistortionTerms, TermsCandidate};
use super::init::{init_camera, relative_from_poses, stereographic_scale, stereographic_start_as, CameraStart};
use super::observations::Observations;
use super::stats;
use crate::camera::{Camera, ProjectionModel};
use glam::DVec2;
use rayon::prelude::*;

/// One model's adjusted state and fit, the observations kept, the outliers removed, the
/// views dropped as a whole (index into the start's `used`, reason), the distortion terms
/// and the candidates tried for them.
pub(super) struct ModelFit {
    pub(super) state: State,
    pub(super) fit: Fit,
    pub(super) kept: Vec<Obs>,
    pub(super) outliers: Vec<(Obs, f64)>,
    pub(super) dropped_views: Vec<(usize, String)>,
    pub(super) terms: DistortionTerms,
    pub(super) candidates: Vec<TermsCandidate>,
}

/// A view whose median residual exceeds this many times the median over all views is left
/// out as a whole (its board moved between the two exposures, bent, or was mislabelled):
/// point-wise rejection would otherwise eat into it and still leave it biased.
pub(super) const VIEW_MEDIAN_FACTOR: f64 = 3.0;

/// RMS over the observations of how far the distortion moves them, in pixels:
/// |c · (x_d − x*)| with x* the ideal point of the observed x_d.
pub(super) fn distortion_rms_px(state: &State, obs: &[Obs]) -> f64 {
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
pub(super) struct Start {
    pub(super) state: State,
    pub(super) obs: Vec<Obs>,
    pub(super) used: Vec<usize>,
    pub(super) skipped: Vec<(String, String)>,
}

/// Each camera's start for `model` on its own ([`init_camera`], the two at once): what
/// [`start_for_model`] begins with. It does not depend on the observations' weights, so a
/// second fit of every model with other weights starts from the same.
pub(super) fn camera_starts(
    model: ProjectionModel,
    obs: &Observations,
    lists: &[Vec<Vec<(usize, DVec2)>>; 2],
) -> std::result::Result<[CameraStart; 2], String> {
    let (l, r) = rayon::join(
        || init_camera(model, obs.image_size[0], &obs.target, &lists[0]),
        || init_camera(model, obs.image_size[1], &obs.target, &lists[1]),
    );
    let l = l.ok_or_else(|| format!("no {model} start found for the left camera"))?;
    let r = r.ok_or_else(|| format!("no {model} start found for the right camera"))?;
    Ok([l, r])
}

/// Per model, [`camera_starts`] (in parallel): once for the stereographic model and the
/// models that image as it at their default shape (ucm, eucm, ds: [`stereographic_scale`]),
/// whose starts would be the same search.
pub(super) fn every_camera_start(
    models: &[ProjectionModel],
    obs: &Observations,
    lists: &[Vec<Vec<(usize, DVec2)>>; 2],
) -> Vec<(ProjectionModel, std::result::Result<[CameraStart; 2], String>)> {
    let stereographic = ProjectionModel::Stereographic;
    let shared = |m: ProjectionModel| stereographic_scale(m).is_some();
    let mut searched: Vec<ProjectionModel> = models.iter().copied().filter(|&m| !shared(m)).collect();
    if models.iter().any(|&m| shared(m)) && !searched.contains(&stereographic) {
        searched.push(stereographic);
    }
    let starts: Vec<_> = searched.par_iter().map(|&m| (m, camera_starts(m, obs, lists))).collect();
    let of = |m: ProjectionModel| &starts.iter().find(|(s, _)| *s == m).expect("searched").1;
    models
        .iter()
        .map(|&m| match stereographic_scale(m) {
            None => (m, of(m).clone()),
            Some(k) => (
                m,
                of(stereographic)
                    .as_ref()
                    .map(|[l, r]| [stereographic_start_as(l, m, k), stereographic_start_as(r, m, k)])
                    .map_err(|_| format!("no {m} start found (none for the stereographic model it starts as)")),
            ),
        })
        .collect()
}

/// The start for `model` (paper section 4: a DLT-like start): each camera on its own
/// (`cameras`, from [`camera_starts`]), then the relative orientation from the views both
/// cameras saw; the observations weighted with their σ and `common_sigma`.
pub(super) fn start_for_model(
    model: ProjectionModel,
    cameras: &std::result::Result<[CameraStart; 2], String>,
    obs: &Observations,
    lists: &[Vec<Vec<(usize, DVec2)>>; 2],
    common_sigma: f64,
) -> std::result::Result<Start, String> {
    let [(cam_l, poses_l, _), (cam_r, poses_r, _)] = cameras.as_ref().map_err(|e| e.clone())?;
    let (cam_l, cam_r) = (*cam_l, *cam_r);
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
            // the list holds the view's observations in their order (or none)
            let measured = obs.views[j].camera(c == 1);
            for (&(p, px), m) in list[j].iter().zip(measured) {
                let weight = match m.sigma {
                    None => 1.0,
                    Some(s) if common_sigma == 0.0 => 1.0 / s,
                    Some(s) => 1.0 / (s * s + common_sigma * common_sigma).sqrt(),
                };
                all_obs.push(Obs { view: k, cam: c, point: p, pixel: px, weight });
            }
        }
    }
    let state =
        State { cameras: cams.to_vec(), relative: Some(relative), poses: state_poses, target: obs.target.clone() };
    Ok(Start { state, obs: all_obs, used, skipped })
}

/// The variance component the observations' own σ leave out (a board that is not quite
/// flat, a lens that is not quite its model, image noise the renders did not have): the
/// τ ≥ 0 (px) with Σ |e|² / (σ² + τ²) = r, the redundancy: σ̂0 = 1 with the weights
/// 1/sqrt(σ² + τ²), from the residuals e of `fit` (0 where σ̂0 ≤ 1 already).
pub(super) fn common_sigma(fit: &ModelFit) -> f64 {
    let pairs: Vec<(f64, f64)> = fit
        .kept
        .iter()
        .zip(&fit.fit.residuals)
        .filter_map(|(o, r)| r.map(|r| (r.length_squared(), 1.0 / (o.weight * o.weight))))
        .collect();
    let redundancy = fit.fit.redundancy as f64;
    let excess = |tau: f64| pairs.iter().map(|(e2, s2)| e2 / (s2 + tau * tau)).sum::<f64>() - redundancy;
    if redundancy <= 0.0 || excess(0.0) <= 0.0 {
        return 0.0;
    }
    let mut hi = pairs.iter().map(|(e2, _)| e2.sqrt()).fold(0.0, f64::max).max(1e-6);
    while excess(hi) > 0.0 {
        hi *= 2.0;
    }
    let mut lo = 0.0;
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if excess(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// What every fit of one model shares: the options and the free target coordinates (their
/// datum chosen once, on the given target).
pub(super) struct FitContext<'a> {
    pub(super) options: &'a CalibrationOptions,
    pub(super) free_target: Vec<(usize, usize)>,
}

/// The adjustment's settings for `terms` free in both cameras.
fn settings(state: &State, terms: DistortionTerms, ctx: &FitContext, max_iterations: usize) -> Settings {
    let model = state.cameras[0].model;
    let free = terms.free_for(model);
    Settings {
        free_intrinsics: vec![free.clone(), free],
        free_target: ctx.free_target.clone(),
        max_iterations,
        geodesic_acceleration: !model.shape_names().is_empty(),
    }
}

/// Adjust `state` on `obs` with `terms` free; an error where it fails or does not converge.
pub(super) fn adjust_terms(
    state: &mut State,
    obs: &[Obs],
    terms: DistortionTerms,
    ctx: &FitContext,
) -> std::result::Result<Fit, String> {
    adjust_terms_from(state, obs, terms, ctx, None)
}

/// [`adjust_terms`], going on from `from` where that is the progress of the same adjustment
/// cut short ([`adjust_from`]).
fn adjust_terms_from(
    state: &mut State,
    obs: &[Obs],
    terms: DistortionTerms,
    ctx: &FitContext,
    from: Option<Progress>,
) -> std::result::Result<Fit, String> {
    let (fit, _) = adjust_from(state, obs, &settings(state, terms, ctx, ctx.options.max_iterations), from)
        .ok_or_else(|| "the adjustment failed (a point left the model's field)".to_string())?;
    if !fit.converged {
        return Err(format!("did not converge in {} iterations (last σ̂0 = {:.3} px)", fit.iterations, fit.sigma0));
    }
    if !fit.sigma0.is_finite() {
        return Err("no redundancy: too few observations for the parameters".into());
    }
    Ok(fit)
}

/// The state, terms and context of a model's first fit.
fn first_fit_setup<'a>(
    start: &State,
    terms: Option<DistortionTerms>,
    options: &'a CalibrationOptions,
) -> (State, DistortionTerms, FitContext<'a>) {
    // the models of other tools start without distortion terms (as their tools use them):
    // their shape would be nearly degenerate with the radial terms in a first fit
    let shaped = !start.cameras[0].model.shape_names().is_empty();
    let base = terms.unwrap_or(if shaped { DistortionTerms::None } else { DistortionTerms::Radial });
    let ctx = FitContext {
        options,
        free_target: if options.refine_target { free_target_coordinates(&start.target) } else { Vec::new() },
    };
    let mut state = start.clone();
    for c in state.cameras.iter_mut() {
        // fit the full model's domain; the trusted field is cut once the fit is done
        *c = Camera { max_angle: c.domain_angle(), ..base.restrict(c) };
    }
    (state, base, ctx)
}

/// The first [`SCREEN_ITERATIONS`] of a model's first fit: its σ̂0 then, whether it had
/// converged, and where it stopped, from which [`fit_model`] goes on (the same steps as a fit
/// that had not been screened). `None` where the adjustment failed.
pub(super) fn screen(
    start: &State,
    obs: &[Obs],
    terms: Option<DistortionTerms>,
    options: &CalibrationOptions,
) -> Option<Screen> {
    let (mut state, base, ctx) = first_fit_setup(start, terms, options);
    let settings = settings(&state, base, &ctx, options.max_iterations.min(SCREEN_ITERATIONS));
    let (fit, progress) = adjust_from(&mut state, obs, &settings, None)?;
    fit.sigma0.is_finite().then_some(Screen { sigma0: fit.sigma0, converged: fit.converged, state, progress })
}

/// What [`screen`] found of a model's first fit.
pub(super) struct Screen {
    pub(super) sigma0: f64,
    pub(super) converged: bool,
    /// The state and progress the first fit goes on from.
    state: State,
    progress: Progress,
}

/// How far [`screen`] runs a model's first fit.
pub(super) const SCREEN_ITERATIONS: usize = 30;

/// Fit one projection model: the first fit drops whole views that do not fit
/// ([`bad_views`]), then outliers are removed until none is left. With `terms` = `None` the
/// outlier rejection runs with the base terms (radial; none for the models of other tools)
/// unless they misfit the lens ([`base_misfits`]), then every set of [`term_candidates`] is
/// fitted to the same observations and [`select_terms`] chooses; the rejection then goes on
/// with the chosen terms.
/// `screened`: [`screen`]'s run of this fit's first iterations, which it goes on from.
pub(super) fn fit_model(
    start: &State,
    obs: &[Obs],
    terms: Option<DistortionTerms>,
    options: &CalibrationOptions,
    screened: Option<Screen>,
) -> std::result::Result<ModelFit, String> {
    let (mut state, base, ctx) = first_fit_setup(start, terms, options);
    let ctx = &ctx;
    let mut kept = obs.to_vec();
    let mut outliers = Vec::new();
    let from = screened.map(|screen| {
        state = screen.state;
        screen.progress
    });
    let mut fit = adjust_terms_from(&mut state, &kept, base, ctx, from)?;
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
    // with the terms to choose, outliers are rejected with the base terms only where they
    // describe the lens: else the base's largest residuals are its misfit (the rim that its
    // terms cannot bend), and the terms are chosen first
    if terms.is_some() || !base_misfits(&state, &kept, &fit, base, ctx) {
        reject_outliers(&mut state, &mut kept, &mut fit, base, &mut outliers, obs.len(), ctx)?;
    }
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

/// The base terms misfit the lens where freeing the largest set of [`term_candidates`] is
/// predicted to bring σ̂0 below 1 / this of the base fit's.
pub(super) const MISFIT_SIGMA0_RATIO: f64 = 1.25;

/// The sets of distortion terms `--distortion auto` chooses from for `model`, smallest first:
/// every set for Table 1's models; none or radtan for the models of other tools (Kalibr omni
/// + radtan; eucm and ds are used without distortion).
pub(super) fn term_candidates(model: ProjectionModel) -> &'static [DistortionTerms] {
    if model.shape_names().is_empty() {
        &DistortionTerms::ALL
    } else {
        &[DistortionTerms::None, DistortionTerms::RadTan]
    }
}

/// Whether the base terms of `fit` misfit the lens: one Gauss–Newton step from the fitted
/// `state` with the largest set of terms free predicts σ̂0 below 1 / [`MISFIT_SIGMA0_RATIO`]
/// of the fit's (where the base is the lens' model, freeing k more terms lowers Ω by about
/// k σ², nothing). Outliers rejected with such terms would be good points at the rim that
/// its terms cannot reach.
fn base_misfits(state: &State, kept: &[Obs], fit: &Fit, base: DistortionTerms, ctx: &FitContext) -> bool {
    let largest = *term_candidates(state.cameras[0].model).last().unwrap();
    let settings = settings(state, largest, ctx, 1);
    // both cameras get the terms
    let redundancy = fit.redundancy - 2 * (largest.len() as i64 - base.len() as i64);
    let Some(omega) = gauss_newton_omega(state, kept, &settings) else { return false };
    redundancy > 0 && MISFIT_SIGMA0_RATIO * (omega / redundancy as f64).sqrt() < fit.sigma0
}

/// The image of each camera is cut into `FIELD_CELLS` for the residual field test.
const FIELD_CELLS: [usize; 2] = [8, 6];
/// A cell counts in the field test with at least this many observations.
const FIELD_MIN_PER_CELL: usize = 8;
/// The field test's level: a model whose residual field has a smaller p-value leaves
/// systematic residuals, as a wrong model does; noisy corners, however heavy-tailed, do not.
pub(super) const FIELD_ALPHA: f64 = 1e-6;

/// The test of the binned mean-residual field (the report's residual plot): per camera the
/// image is cut into [`FIELD_CELLS`]; each cell with ≥ [`FIELD_MIN_PER_CELL`] observations
/// gives the mean m of its weighted residuals and their spread S, and T² = n mᵀ S⁻¹ m, which
/// is about χ²(2) where the residuals are zero-mean noise of any spread or tail (S is the
/// cell's own). Returns (Σ T², its degrees of freedom 2K, the p-value), `None` without cells.
pub(super) fn residual_field_test(state: &State, obs: &[Obs], fit: &Fit) -> Option<(f64, usize, f64)> {
    let [nx, ny] = FIELD_CELLS;
    let mut cells = vec![Vec::new(); 2 * nx * ny];
    for (o, r) in obs.iter().zip(&fit.residuals) {
        let Some(r) = r else { continue };
        let [w, h] = state.cameras[o.cam].image_size;
        let cx = ((o.pixel.x + 0.5) / w as f64 * nx as f64).clamp(0.0, nx as f64 - 1.0) as usize;
        let cy = ((o.pixel.y + 0.5) / h as f64 * ny as f64).clamp(0.0, ny as f64 - 1.0) as usize;
        cells[(o.cam * ny + cy) * nx + cx].push(*r * o.weight);
    }
    let (mut t2, mut k) = (0.0, 0usize);
    for cell in cells.iter().filter(|c| c.len() >= FIELD_MIN_PER_CELL) {
        let n = cell.len() as f64;
        let m = cell.iter().copied().sum::<DVec2>() / n;
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for r in cell {
            let d = *r - m;
            sxx += d.x * d.x;
            sxy += d.x * d.y;
            syy += d.y * d.y;
        }
        let (sxx, sxy, syy) = (sxx / (n - 1.0), sxy / (n - 1.0), syy / (n - 1.0));
        let det = sxx * syy - sxy * sxy;
        if det.is_nan() || det <= 0.0 {
            continue;
        }
        // n mᵀ S⁻¹ m
        t2 += n * (syy * m.x * m.x - 2.0 * sxy * m.x * m.y + sxx * m.y * m.y) / det;
        k += 2;
    }
    (k > 0).then(|| (t2, k, super::stats::chi2_upper_tail(t2, k as f64)))
}

/// Remove observations beyond the outlier limit and refit, until none is beyond it. Where
/// more than [`CalibrationOptions::max_outlier_fraction`] of the observations went, the
/// residual field decides ([`residual_field_test`]): systematic, the model does not fit;
/// noise, the heavy tail is the corners' (rejection stops at half the observations).
pub(super) fn reject_outliers(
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
                Some(r) if r.length() * o.weight > limit && fit.sigma0 > 0.0 => {
                    outliers.push((*o, r.length()));
                    removed += 1;
                }
                _ => next.push(*o),
            }
        }
        if removed == 0 {
            return Ok(());
        }
        if 2 * outliers.len() > n_total {
            return Err(format!(
                "does not fit: more than half of the {n_total} observations lie beyond the outlier limit {limit:.3} (σ̂0 = {:.3})",
                fit.sigma0
            ));
        }
        *kept = next;
        *fit = adjust_terms(state, kept, terms, ctx)?;
        if outliers.len() as f64 > ctx.options.max_outlier_fraction * n_total as f64 {
            if let Some((t2, dof, p)) = residual_field_test(state, kept, fit).filter(|t| t.2 < FIELD_ALPHA) {
                return Err(format!(
                    "does not fit: {} of {} observations lie beyond the outlier limit, more than {:.0} % \
(option `max_outlier_fraction`), and the residuals left form a systematic field (χ² = {t2:.0} over {} image \
cells, p = {p:.1e}): the model, not the corners' noise",
                    outliers.len(),
                    n_total,
                    100.0 * ctx.options.max_outlier_fraction,
                    dof / 2
                ));
            }
        }
    }
    // still points beyond the limit after 10 rounds: a heavy tail that each refit moves a
    // little (a fit that does not fit was refused above, by its field); what is left stays
    Ok(())
}

/// `--distortion auto`: fit every set of [`DistortionTerms::ALL`] to the same observations
/// (each started from the `base` fit, so the richer sets need a few iterations only) and take
/// the smallest set the data cannot reject. A set with p parameters is tested against the
/// largest set that could be fitted (q > p parameters, both cameras counted) by
/// F = ((Ω_p − Ω_q) / (q − p)) / (Ω_q / r_q), which is F(q − p, r_q)-distributed when the
/// smaller set is the true model and the noise Gaussian; it is rejected when P(F' > F) < α.
/// Returns the chosen terms, every candidate with its verdict, and the chosen fit where it is
/// not the base's.
pub(super) fn select_terms(
    state: &State,
    fit: &Fit,
    kept: &[Obs],
    base: DistortionTerms,
    ctx: &FitContext,
) -> (DistortionTerms, Vec<TermsCandidate>, Option<(State, Fit)>) {
    type Fitted = std::result::Result<(State, Fit), String>;
    let candidates = term_candidates(state.cameras[0].model);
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
pub(super) fn bad_views(obs: &[Obs], fit: &Fit, n_views: usize) -> Vec<(usize, String)> {
    let mut per_view: Vec<Vec<f64>> = vec![Vec::new(); n_views];
    let mut weighted = false;
    for (o, r) in obs.iter().zip(&fit.residuals) {
        if let Some(r) = r {
            per_view[o.view].push(r.length() * o.weight);
            weighted |= o.weight != 1.0;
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
                let unit = if weighted { " σ" } else { " px" };
                (k, format!("its median residual {m:.2}{unit} is {:.1}× the median over all views ({overall:.2}{unit}): the board moved between the two exposures, bent or was misdetected", m / overall))
            })
        })
        .collect()
}
