//! The self-calibrating bundle adjustment (paper section 4): Levenberg–Marquardt over the
//! cameras' intrinsics, the relative orientation (eq 2), one pose per view (eq 1) and,
//! optionally, the target points, with analytic Jacobians and the normal equations reduced
//! by the Schur complement over the per-view poses (so the cost grows linearly with the
//! number of views).

// Index loops read like the matrix algebra they implement.
#![allow(clippy::needless_range_loop)]

mod normal_equations;

use super::linalg::{exp_so3, spd_inverse6, Mat};
use crate::camera::{Camera, N_INTRINSICS};
use crate::rig::RelativeOrientation;
use glam::{DMat3, DVec2, DVec3};
use normal_equations::{build, linearise, Linearised, Normal, Problem};

/// A view's pose (R, t) of eq 1: X_C = R (X − t).
pub type Pose = (DMat3, DVec3);

/// One measured image point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obs {
    pub view: usize,
    /// 0 = the reference (left) camera, 1 = the second (right) camera.
    pub cam: usize,
    pub point: usize,
    pub pixel: DVec2,
    /// 1/σ of the observation (σ in pixels per coordinate; 1 where none is known): its
    /// residual enters Ω as (weight · e)².
    pub weight: f64,
}

/// Everything being estimated.
#[derive(Debug, Clone, PartialEq)]
pub struct State {
    /// One or two cameras; the first is the reference of the poses.
    pub cameras: Vec<Camera>,
    /// Eq 2, present with two cameras.
    pub relative: Option<RelativeOrientation>,
    /// Per view (R, t) of eq 1: X_C0 = R (X − t).
    pub poses: Vec<Pose>,
    pub target: Vec<DVec3>,
}

/// What is free.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// Per camera, the indices (into `Camera::intrinsics`) that are estimated.
    pub free_intrinsics: Vec<Vec<usize>>,
    /// Target coordinates (point, axis) that are estimated (empty: the target is fixed).
    pub free_target: Vec<(usize, usize)>,
    pub max_iterations: usize,
    /// Add the geodesic acceleration (Transtrum and Sethna 2012) to each Levenberg–Marquardt
    /// step: for models whose shape parameters trade off against the distortion terms along
    /// a curved valley of Ω, which the plain steps follow in hundreds of small steps.
    pub geodesic_acceleration: bool,
}

/// The outcome of an adjustment.
#[derive(Debug, Clone)]
pub struct Fit {
    /// Ω, the sum of squared weighted residuals over all coordinates (each divided by its
    /// observation's σ; in px² where no σ is known).
    pub omega: f64,
    pub redundancy: i64,
    /// sqrt(Ω / r): the noise of one coordinate in px without per-observation σ, the
    /// unitless variance factor (≈ 1 when the σ are right) with them.
    pub sigma0: f64,
    /// RMS of the residual vector length per observed point, in pixels (unweighted).
    pub rms: f64,
    pub iterations: usize,
    pub converged: bool,
    /// Residual (observed − predicted) per observation; `None` where the point has no image.
    pub residuals: Vec<Option<DVec2>>,
    /// σ̂0² (JᵀJ)⁻¹ of the global parameters (intrinsics, relative, target), in layout order.
    pub covariance: Mat,
    pub layout: Layout,
}

/// Where each global parameter sits.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Start of each camera's free intrinsics.
    pub camera_start: Vec<usize>,
    /// Start of the relative orientation (δ rotation 3, translation 3), if any.
    pub relative_start: Option<usize>,
    pub target_start: usize,
    pub n_global: usize,
}

impl Layout {
    fn new(state: &State, settings: &Settings) -> Self {
        let mut k = 0;
        let mut camera_start = Vec::new();
        for f in &settings.free_intrinsics {
            camera_start.push(k);
            k += f.len();
        }
        let relative_start = state.relative.map(|_| {
            let s = k;
            k += 6;
            s
        });
        let target_start = k;
        k += settings.free_target.len();
        Layout { camera_start, relative_start, target_start, n_global: k }
    }
}

fn cost(state: &State, obs: &[Obs]) -> Option<f64> {
    obs.iter().map(|o| predict(state, o).map(|p| (o.pixel - p).length_squared() * (o.weight * o.weight))).sum()
}

/// Which global slot each (point, axis) of the target has, if it is free.
fn target_slots(state: &State, settings: &Settings) -> Vec<[Option<usize>; 3]> {
    let mut slots = vec![[None; 3]; state.target.len()];
    for (k, &(p, a)) in settings.free_target.iter().enumerate() {
        slots[p][a] = Some(k);
    }
    slots
}

/// The damped normal equations reduced by the Schur complement over the per-view poses,
/// factored once for any number of right-hand sides ([`Reduced::solve`]).
struct Reduced<'a> {
    n: &'a Normal,
    /// S = U + λ diag U − Σ W V⁻¹ Wᵀ, the reduced camera system.
    s: Mat,
    /// Its Cholesky factor (`None` without global parameters).
    factor: Option<Mat>,
    /// Per view, (V + λ diag V)⁻¹ and Y = W V⁻¹ (g × 6).
    vinv: Vec<[[f64; 6]; 6]>,
    y: Vec<Vec<[f64; 6]>>,
}

/// Reduce and factor the normal equations damped by `lambda`; `None` where they are not
/// positive definite.
fn reduce(n: &Normal, lambda: f64) -> Option<Reduced<'_>> {
    let g = n.u.n;
    let mut s = n.u.clone();
    for i in 0..g {
        s.a[i * g + i] += lambda * n.u.at(i, i) + 1e-12;
    }
    let mut vinv_all = Vec::with_capacity(n.v.len());
    let mut y_all = Vec::with_capacity(n.v.len());
    for (j, v) in n.v.iter().enumerate() {
        let mut m = *v;
        for a in 0..6 {
            m[a][a] += lambda * v[a][a] + 1e-12;
        }
        let vinv = spd_inverse6(&m)?;
        // Y = W V⁻¹ (g × 6)
        let w = &n.w[j];
        let y: Vec<[f64; 6]> = w
            .iter()
            .map(|wi| {
                let mut r = [0.0; 6];
                for (b, rb) in r.iter_mut().enumerate() {
                    *rb = (0..6).map(|a| wi[a] * vinv[a][b]).sum();
                }
                r
            })
            .collect();
        for i in 0..g {
            if y[i].iter().all(|v| *v == 0.0) {
                continue;
            }
            for k in 0..g {
                let d: f64 = (0..6).map(|a| y[i][a] * w[k][a]).sum();
                s.a[i * g + k] -= d;
            }
        }
        vinv_all.push(vinv);
        y_all.push(y);
    }
    let factor = if g > 0 { Some(s.cholesky()?) } else { None };
    Some(Reduced { n, s, factor, vinv: vinv_all, y: y_all })
}

/// [`reduce`] undamped; a nearly degenerate system (a model's shape against its distortion)
/// gets the smallest damping that makes it positive definite.
fn reduce_undamped(n: &Normal) -> Option<Reduced<'_>> {
    reduce(n, 0.0).or_else(|| reduce(n, 1e-9))
}

impl Reduced<'_> {
    /// The step for the right-hand side (`bg`, `bp`): (Δglobal, Δposes).
    fn solve(&self, bg: &[f64], bp: &[[f64; 6]]) -> (Vec<f64>, Vec<[f64; 6]>) {
        let (n, g) = (self.n, self.n.u.n);
        let mut rhs = bg.to_vec();
        for (y, bp) in self.y.iter().zip(bp) {
            for i in 0..g {
                if y[i].iter().all(|v| *v == 0.0) {
                    continue;
                }
                rhs[i] -= (0..6).map(|a| y[i][a] * bp[a]).sum::<f64>();
            }
        }
        let dg = match &self.factor {
            Some(factor) => factor.cholesky_solve(&rhs),
            None => Vec::new(),
        };
        let dp = (0..n.v.len())
            .map(|j| {
                let mut r = [0.0; 6];
                let mut b = bp[j];
                for (a, ba) in b.iter_mut().enumerate() {
                    *ba -= (0..g).map(|i| n.w[j][i][a] * dg[i]).sum::<f64>();
                }
                for (a, ra) in r.iter_mut().enumerate() {
                    *ra = (0..6).map(|c| self.vinv[j][a][c] * b[c]).sum();
                }
                r
            })
            .collect();
        (dg, dp)
    }
}

fn apply(state: &State, settings: &Settings, layout: &Layout, dg: &[f64], dp: &[[f64; 6]]) -> State {
    let mut s = state.clone();
    for (c, free) in settings.free_intrinsics.iter().enumerate() {
        let mut p = s.cameras[c].intrinsics();
        for (k, &idx) in free.iter().enumerate() {
            p[idx] += dg[layout.camera_start[c] + k];
        }
        s.cameras[c] = s.cameras[c].with_intrinsics(p);
    }
    if let (Some(rel), Some(st)) = (s.relative.as_mut(), layout.relative_start) {
        rel.rotation = exp_so3(DVec3::new(dg[st], dg[st + 1], dg[st + 2])) * rel.rotation;
        rel.translation += DVec3::new(dg[st + 3], dg[st + 4], dg[st + 5]);
    }
    for (k, &(pt, axis)) in settings.free_target.iter().enumerate() {
        s.target[pt][axis] += dg[layout.target_start + k];
    }
    for (j, d) in dp.iter().enumerate() {
        let (r, t) = s.poses[j];
        s.poses[j] = (exp_so3(DVec3::new(d[0], d[1], d[2])) * r, t + DVec3::new(d[3], d[4], d[5]));
    }
    s
}

/// The finite-difference step (a fraction of the velocity) of [`geodesic_step`].
const GEODESIC_H: f64 = 0.1;
/// [`geodesic_step`] keeps the acceleration only where 2 |a| / |v| is below this (Transtrum and
/// Sethna's α): beyond it the second-order model of the path does not hold.
const GEODESIC_MAX_RATIO: f64 = 0.75;

/// The Levenberg–Marquardt step `v` = (`dg`, `dp`) with geodesic acceleration (Transtrum and
/// Sethna 2012): the predictions' second directional derivative along v, f_vv ≈ (2/h)
/// ((f(x + h v) − f(x)) / h − J v), gives a = −(N + λ D)⁻¹ Jᵀ W f_vv and the step v + a/2,
/// which bends with the valley instead of leaving it along its tangent. `None` (take v as it
/// is) where a point has no image at x + h v or the acceleration is too large to trust.
fn geodesic_step(
    problem: Problem,
    reduced: &Reduced,
    dg: &[f64],
    dp: &[[f64; 6]],
) -> Option<(Vec<f64>, Vec<[f64; 6]>)> {
    let Problem { state, settings, layout, obs, .. } = problem;
    let n = reduced.n;
    let h = GEODESIC_H;
    let scaled_g: Vec<f64> = dg.iter().map(|v| h * v).collect();
    let scaled_p: Vec<[f64; 6]> = dp.iter().map(|d| d.map(|v| h * v)).collect();
    let moved = apply(state, settings, layout, &scaled_g, &scaled_p);
    let mut bg = vec![0.0; layout.n_global];
    let mut bp = vec![[0.0; 6]; state.poses.len()];
    for (o, l) in obs.iter().zip(&n.rows) {
        let f_h = predict(&moved, o)?;
        // J v, row by row
        let mut jv = [0.0; 2];
        for (row, out) in jv.iter_mut().enumerate() {
            let block = &l.block[row][..l.n_block];
            *out = block.iter().zip(&dg[l.block_start..]).map(|(j, d)| j * d).sum::<f64>()
                + l.target[..l.n_target].iter().map(|(i, j)| j[row] * dg[*i]).sum::<f64>()
                + l.pose[row].iter().zip(&dp[o.view]).map(|(j, d)| j * d).sum::<f64>();
        }
        // the rows are weighted: w f_vv from w J
        let w = o.weight;
        let f_vv =
            [(2.0 / h) * (w * (f_h.x - l.pixel.x) / h - jv[0]), (2.0 / h) * (w * (f_h.y - l.pixel.y) / h - jv[1])];
        for a in 0..l.n_block {
            bg[l.block_start + a] += l.block[0][a] * f_vv[0] + l.block[1][a] * f_vv[1];
        }
        for (i, j) in &l.target[..l.n_target] {
            bg[*i] += j[0] * f_vv[0] + j[1] * f_vv[1];
        }
        for a in 0..6 {
            bp[o.view][a] += l.pose[0][a] * f_vv[0] + l.pose[1][a] * f_vv[1];
        }
    }
    let (ag, ap) = reduced.solve(&bg, &bp);
    // |a| and |v| in the scale of the normal equations' diagonal
    let norm2 = |g: &[f64], p: &[[f64; 6]]| {
        let global: f64 = g.iter().enumerate().map(|(i, v)| n.u.at(i, i) * v * v).sum();
        let poses: f64 = p.iter().zip(&n.v).map(|(d, v)| (0..6).map(|a| v[a][a] * d[a] * d[a]).sum::<f64>()).sum();
        global + poses
    };
    let ratio = 2.0 * (norm2(&ag, &ap) / norm2(dg, dp)).sqrt();
    // (a NaN ratio, from a zero step, keeps v too)
    if ratio.is_nan() || ratio > GEODESIC_MAX_RATIO {
        return None;
    }
    // a = −(N + λD)⁻¹ Jᵀ W f_vv: the step v + a/2
    let g = dg.iter().zip(&ag).map(|(v, a)| v - 0.5 * a).collect();
    let p = dp.iter().zip(&ap).map(|(v, a)| std::array::from_fn(|k| v[k] - 0.5 * a[k])).collect();
    Some((g, p))
}

/// Run Levenberg–Marquardt from `state` (updated in place).
pub fn adjust(state: &mut State, obs: &[Obs], settings: &Settings) -> Option<Fit> {
    adjust_from(state, obs, settings, None).map(|(fit, _)| fit)
}

/// Where a Levenberg–Marquardt run ([`adjust_from`]) stopped: its damping, Ω, iterations and
/// whether it had converged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Progress {
    lambda: f64,
    omega: f64,
    iterations: usize,
    converged: bool,
}

/// [`adjust`], or where `from` is the progress of a run on the same `state`, observations and
/// settings that `max_iterations` cut short, the rest of that run: the same steps, bit for
/// bit, as one run with the larger limit. Returns the fit and where the run stopped.
pub(crate) fn adjust_from(
    state: &mut State,
    obs: &[Obs],
    settings: &Settings,
    from: Option<Progress>,
) -> Option<(Fit, Progress)> {
    assert_eq!(settings.free_intrinsics.len(), state.cameras.len());
    let layout = Layout::new(state, settings);
    let target_index = target_slots(state, settings);
    let Progress { mut lambda, omega: mut current, mut iterations, mut converged } = match from {
        Some(progress) => progress,
        None => Progress { lambda: 1e-3, omega: cost(state, obs)?, iterations: 0, converged: false },
    };
    while !converged && iterations < settings.max_iterations {
        iterations += 1;
        let n = build(Problem { state, settings, layout: &layout, target_index: &target_index, obs }, false)?;
        let mut improved = false;
        for _ in 0..12 {
            let Some(reduced) = reduce(&n, lambda) else {
                lambda *= 10.0;
                continue;
            };
            let (mut dg, mut dp) = reduced.solve(&n.bg, &n.bp);
            if settings.geodesic_acceleration {
                let problem = Problem { state, settings, layout: &layout, target_index: &target_index, obs };
                if let Some(step) = geodesic_step(problem, &reduced, &dg, &dp) {
                    (dg, dp) = step;
                }
            }
            let candidate = apply(state, settings, &layout, &dg, &dp);
            match cost(&candidate, obs) {
                Some(c) if c < current => {
                    let relative_drop = (current - c) / current.max(1e-300);
                    *state = candidate;
                    current = c;
                    lambda = (lambda / 3.0).max(1e-12);
                    improved = true;
                    if relative_drop < 1e-10 {
                        converged = true;
                    }
                    break;
                }
                _ => lambda *= 4.0,
            }
        }
        if !improved {
            // No step lowers the cost: at a minimum up to round-off.
            converged = true;
        }
    }
    let progress = Progress { lambda, omega: current, iterations, converged };
    // at the final state, with every observation's residual (each has an image: else the
    // build fails)
    let mut n = build(Problem { state, settings, layout: &layout, target_index: &target_index, obs }, true)?;
    let n_params = layout.n_global + 6 * state.poses.len();
    let redundancy = 2 * obs.len() as i64 - n_params as i64;
    let sigma0 = if redundancy > 0 { (n.omega / redundancy as f64).sqrt() } else { f64::NAN };
    // the covariance (large σ where the system is nearly degenerate)
    let s = reduce_undamped(&n)?.s;
    let mut covariance = if layout.n_global > 0 { s.cholesky()?.cholesky_inverse() } else { Mat::zeros(0) };
    covariance.a.iter_mut().for_each(|v| *v *= sigma0 * sigma0);
    let residuals: Vec<Option<DVec2>> = std::mem::take(&mut n.residuals).into_iter().map(Some).collect();
    // in pixels, unweighted (what OpenCV's calibration functions return)
    let sum_sq: f64 = residuals.iter().flatten().map(|r| r.x * r.x + r.y * r.y).sum();
    let rms = (sum_sq / obs.len().max(1) as f64).sqrt();
    let fit = Fit { omega: n.omega, redundancy, sigma0, rms, iterations, converged, residuals, covariance, layout };
    Some((fit, progress))
}

/// Ω after one Gauss–Newton step from `state` with `settings`' parameters free, as the
/// linearisation predicts it (Ω − δᵀb, δ the undamped step; not below 0): what freeing more
/// terms at a fitted state would gain, for the price of one iteration. `None` where a point
/// has no image or the normal equations are singular.
pub fn gauss_newton_omega(state: &State, obs: &[Obs], settings: &Settings) -> Option<f64> {
    let layout = Layout::new(state, settings);
    let target_index = target_slots(state, settings);
    let n = build(Problem { state, settings, layout: &layout, target_index: &target_index, obs }, false)?;
    let (dg, dp) = reduce_undamped(&n)?.solve(&n.bg, &n.bp);
    let gain = dg.iter().zip(&n.bg).map(|(d, b)| d * b).sum::<f64>()
        + dp.iter().zip(&n.bp).map(|(d, b)| d.iter().zip(b).map(|(d, b)| d * b).sum::<f64>()).sum::<f64>();
    Some((n.omega - gain).max(0.0))
}

/// (predicted pixel, ∂pixel/∂global as (u, v) per parameter, ∂pixel/∂pose as two rows).
pub type ObservationJacobian = (DVec2, Vec<[f64; 2]>, [[f64; 6]; 2]);

/// The prediction of one observation and its Jacobians, dense: w.r.t. the global
/// parameters (in [`Layout`] order) and the view's pose (δ rotation, translation). For tests
/// against finite differences and for diagnostics.
pub fn jacobian(state: &State, settings: &Settings, o: &Obs) -> Option<ObservationJacobian> {
    let layout = Layout::new(state, settings);
    let target_index = target_slots(state, settings);
    let mut l = Linearised::new();
    if !linearise(state, settings, &layout, &target_index, o, &mut l) {
        return None;
    }
    let mut dense = vec![[0.0; 2]; layout.n_global];
    for (i, j) in l.global() {
        dense[i][0] += j[0];
        dense[i][1] += j[1];
    }
    Some((l.pixel, dense, l.pose))
}

/// `state` moved by `global` (in [`Layout`] order) and per-view pose steps.
pub fn perturbed(state: &State, settings: &Settings, global: &[f64], poses: &[[f64; 6]]) -> State {
    apply(state, settings, &Layout::new(state, settings), global, poses)
}

/// The predicted pixel of an observation.
pub fn predict(state: &State, o: &Obs) -> Option<DVec2> {
    let (r, t) = state.poses[o.view];
    let q = r * (state.target[o.point] - t);
    let ray = match (o.cam, state.relative) {
        (0, _) => q,
        (_, Some(rel)) => rel.rotation * (q - rel.translation),
        _ => return None,
    };
    state.cameras[o.cam].project(ray)
}

/// All intrinsics free.
pub const ALL_INTRINSICS: [usize; N_INTRINSICS] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11];

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "x86_64")]
    use super::normal_equations::build_avx2;
    use super::normal_equations::{build_body, BATCH};
    use super::*;
    use crate::calib::calibrate::DistortionTerms;
    use crate::camera::{Distortion, ProjectionModel};

    /// A two-camera board problem with weights ≠ 1 on some observations.
    fn problem(model: ProjectionModel) -> (State, Vec<Obs>) {
        let distortion = Distortion { k1: 0.02, k2: -0.003, k3: 0.0004, k4: 0.0, p1: 3e-4, p2: -2e-4 };
        let camera = Camera::new(model, [1280, 960], 330.0, 331.0, 641.5, 480.5, distortion);
        let target: Vec<DVec3> =
            (0..48).map(|k| DVec3::new((k % 8) as f64 * 0.03, (k / 8) as f64 * 0.03, 0.0)).collect();
        let poses: Vec<Pose> = (0..5)
            .map(|j| {
                let a = 0.15 * j as f64;
                (
                    DMat3::from_rotation_y(a - 0.3) * DMat3::from_rotation_x(0.1 * a),
                    DVec3::new(0.1 - 0.05 * a, 0.1, -0.6),
                )
            })
            .collect();
        let relative =
            RelativeOrientation { rotation: DMat3::from_rotation_y(0.02), translation: DVec3::new(0.12, 0.0, 0.0) };
        let state = State { cameras: vec![camera, camera], relative: Some(relative), poses, target };
        let mut obs = Vec::new();
        for view in 0..state.poses.len() {
            for cam in 0..2 {
                for point in 0..state.target.len() {
                    let o = Obs { view, cam, point, pixel: DVec2::ZERO, weight: 1.0 };
                    if let Some(p) = predict(&state, &o) {
                        let noise = DVec2::new(((point * 7 + view) % 5) as f64 * 0.1, ((point + cam) % 3) as f64 * 0.1);
                        obs.push(Obs { pixel: p + noise, weight: if point % 4 == 0 { 0.5 } else { 1.0 }, ..o });
                    }
                }
            }
        }
        (state, obs)
    }

    /// `terms` free in both cameras of a `model` problem.
    fn both_cameras(
        model: ProjectionModel,
        terms: DistortionTerms,
        free_target: Vec<(usize, usize)>,
        max_iterations: usize,
        geodesic_acceleration: bool,
    ) -> Settings {
        let free = terms.free_for(model);
        Settings { free_intrinsics: vec![free.clone(), free], free_target, max_iterations, geodesic_acceleration }
    }

    /// `state` with its cameras' distortion terms zeroed.
    fn without_distortion(state: &State) -> State {
        let mut s = state.clone();
        for c in s.cameras.iter_mut() {
            *c = DistortionTerms::None.restrict(c);
        }
        s
    }

    fn bits(n: &Normal) -> Vec<u64> {
        let flat = n.v.iter().flatten().flatten().chain(n.w.iter().flatten().flatten()).chain(n.bp.iter().flatten());
        n.u.a.iter().chain(&n.bg).chain(flat).chain([&n.omega]).map(|v| v.to_bits()).collect()
    }

    #[test]
    fn the_avx2_build_gives_the_portable_sums_bit_for_bit() {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            for model in [ProjectionModel::Equidistant, ProjectionModel::Ucm] {
                let (state, obs) = problem(model);
                assert!(obs.len() > 300, "{} observations", obs.len());
                for free_target in [Vec::new(), vec![(3, 0), (3, 2), (17, 1), (40, 2)]] {
                    let settings = both_cameras(model, DistortionTerms::RadTanK4, free_target, 1, false);
                    let layout = Layout::new(&state, &settings);
                    let slots = target_slots(&state, &settings);
                    let problem = Problem {
                        state: &state,
                        settings: &settings,
                        layout: &layout,
                        target_index: &slots,
                        obs: &obs,
                    };
                    let portable = build_body(problem, true, BATCH).unwrap();
                    // SAFETY: the CPU runs AVX2 (just checked)
                    #[allow(unsafe_code)]
                    let avx2 = unsafe { build_avx2(problem, true, BATCH) }.unwrap();
                    assert_eq!(bits(&portable), bits(&avx2), "{model}");
                    assert_eq!(portable.residuals, avx2.residuals);
                    assert!(portable.omega > 0.0 && portable.u.a.iter().any(|v| *v != 0.0));
                }
            }
            return;
        }
        eprintln!("this CPU has no AVX2: only the portable build runs here");
    }

    #[test]
    fn batched_sums_equal_one_observation_at_a_time_bit_for_bit() {
        for model in [ProjectionModel::Equisolid, ProjectionModel::Eucm] {
            let (state, in_order) = problem(model);
            // the cameras interleaved and the views out of order too: batches of one and of many
            let mut shuffled = in_order.clone();
            shuffled.sort_by_key(|o| (o.point % 3, o.cam, (o.view * 7) % 5));
            for (obs, free_target) in
                [(&in_order, Vec::new()), (&shuffled, Vec::new()), (&in_order, vec![(3, 0), (3, 2), (17, 1), (40, 2)])]
            {
                let settings = both_cameras(model, DistortionTerms::RadTan, free_target, 1, false);
                let layout = Layout::new(&state, &settings);
                let slots = target_slots(&state, &settings);
                let problem =
                    Problem { state: &state, settings: &settings, layout: &layout, target_index: &slots, obs };
                let one_at_a_time = build_body(problem, true, 1).unwrap();
                for batch in [2, 7, BATCH] {
                    let batched = build_body(problem, true, batch).unwrap();
                    assert_eq!(bits(&one_at_a_time), bits(&batched), "{model}, batches of {batch}");
                }
                assert!(one_at_a_time.u.a.iter().filter(|v| **v != 0.0).count() > 100);
                // the pose blocks, every cell summed in full, observation by observation
                let mut v = vec![[[0.0; 6]; 6]; state.poses.len()];
                for o in obs.iter() {
                    let (_, _, mut p) = jacobian(&state, &settings, o).unwrap();
                    if o.weight != 1.0 {
                        p.iter_mut().flatten().for_each(|x| *x *= o.weight);
                    }
                    for a in 0..6 {
                        for b in 0..6 {
                            v[o.view][a][b] += p[0][a] * p[0][b] + p[1][a] * p[1][b];
                        }
                    }
                }
                let flat = |v: &[[[f64; 6]; 6]]| v.iter().flatten().flatten().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(flat(&one_at_a_time.v), flat(&v), "{model}: the pose blocks");
            }
        }
    }

    #[test]
    fn geodesic_acceleration_reaches_the_same_minimum_in_fewer_iterations() {
        for model in [ProjectionModel::Ucm, ProjectionModel::Eucm, ProjectionModel::Ds] {
            let (truth, obs) = problem(model);
            let start = without_distortion(&truth);
            let fit = |geodesic_acceleration: bool| {
                let settings = both_cameras(model, DistortionTerms::RadTan, Vec::new(), 2000, geodesic_acceleration);
                let mut state = start.clone();
                let fit = adjust(&mut state, &obs, &settings).unwrap();
                eprintln!(
                    "{model} geodesic {geodesic_acceleration}: {} iterations, Ω {:.12}",
                    fit.iterations, fit.omega
                );
                fit
            };
            let (plain, accelerated) = (fit(false), fit(true));
            assert!(plain.converged && accelerated.converged, "{model}");
            // the same minimum (the plain steps stop a little short of the valley's end)
            assert!(
                accelerated.omega <= plain.omega * (1.0 + 1e-12),
                "{model}: Ω {} vs {}",
                accelerated.omega,
                plain.omega
            );
            assert!(
                accelerated.omega >= plain.omega * (1.0 - 1e-8),
                "{model}: Ω {} vs {}",
                accelerated.omega,
                plain.omega
            );
            let moved =
                plain.residuals.iter().zip(&accelerated.residuals).map(|(a, b)| (a.unwrap() - b.unwrap()).length());
            let moved = moved.fold(0.0, f64::max);
            assert!(moved < 1e-3, "{model}: the residuals differ by up to {moved:.2e} px");
            assert!(
                3 * accelerated.iterations <= plain.iterations,
                "{model}: {} vs {} iterations",
                accelerated.iterations,
                plain.iterations
            );
        }
    }

    #[test]
    fn a_run_cut_short_goes_on_to_the_same_fit_bit_for_bit() {
        // Table 1's plain steps and a shaped model's accelerated ones, without and with
        // free target coordinates
        for (model, geodesic) in [(ProjectionModel::Equisolid, false), (ProjectionModel::Eucm, true)] {
            let (truth, obs) = problem(model);
            let start = without_distortion(&truth);
            for free_target in [Vec::new(), vec![(3, 0), (17, 1), (40, 2)]] {
                let settings = |max| both_cameras(model, DistortionTerms::RadTan, free_target.clone(), max, geodesic);
                let mut whole = start.clone();
                let (one_run, _) = adjust_from(&mut whole, &obs, &settings(500), None).unwrap();
                assert!(one_run.converged && one_run.iterations > 4, "{model}: {} iterations", one_run.iterations);
                let mut resumed = start.clone();
                let (short, progress) = adjust_from(&mut resumed, &obs, &settings(3), None).unwrap();
                assert!(!short.converged && short.iterations == 3, "{model}");
                let (rest, end) = adjust_from(&mut resumed, &obs, &settings(500), Some(progress)).unwrap();
                let state_bits = |s: &State| {
                    let poses = s.poses.iter().flat_map(|(r, t)| r.to_cols_array().into_iter().chain(t.to_array()));
                    let cams = s.cameras.iter().flat_map(|c| c.intrinsics());
                    let target = s.target.iter().flat_map(|p| p.to_array());
                    poses.chain(cams).chain(target).map(f64::to_bits).collect::<Vec<_>>()
                };
                assert_eq!(state_bits(&whole), state_bits(&resumed), "{model}");
                assert_eq!(rest.omega.to_bits(), one_run.omega.to_bits(), "{model}");
                assert_eq!((rest.iterations, rest.converged), (one_run.iterations, true), "{model}");
                assert_eq!(rest.residuals, one_run.residuals, "{model}");
                // a converged run goes no further
                let mut again = resumed.clone();
                let (same, _) = adjust_from(&mut again, &obs, &settings(500), Some(end)).unwrap();
                assert_eq!((same.iterations, same.omega.to_bits()), (rest.iterations, rest.omega.to_bits()));
            }
        }
    }

    #[test]
    fn gauss_newton_omega_predicts_the_drop_of_a_fit() {
        let model = ProjectionModel::Equisolid;
        let (truth, obs) = problem(model);
        let settings = both_cameras(model, DistortionTerms::RadTan, Vec::new(), 100, false);
        // at a fitted state: no gain
        let mut fitted = truth.clone();
        let fit = adjust(&mut fitted, &obs, &settings).unwrap();
        let at_minimum = gauss_newton_omega(&fitted, &obs, &settings).unwrap();
        assert!((at_minimum - fit.omega).abs() <= 1e-9 * fit.omega, "{at_minimum} vs {}", fit.omega);
        // from the fit with its distortion removed: the step nearly reaches the minimum (the
        // pixels are nearly linear in the coefficients)
        let start = without_distortion(&fitted);
        let before = cost(&start, &obs).unwrap();
        let predicted = gauss_newton_omega(&start, &obs, &settings).unwrap();
        eprintln!("Ω {before:.3} → predicted {predicted:.9}, fitted {:.9}", fit.omega);
        assert!(before > 1.5 * fit.omega);
        // (the linear model a little optimistic: 4e-6 below the minimum here)
        assert!((predicted - fit.omega).abs() < 1e-3 * fit.omega, "{predicted}");
    }
}
