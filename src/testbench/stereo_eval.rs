//! Accuracy of a stereo result against the rendered scene's truth.

use super::render_scene::Scene;
use crate::rectify::{RectificationMap, VirtualStereo};
use crate::rig::{Side, StereoRig};
use crate::stereo::StereoResult;
use glam::{DVec2, DVec3};

/// How well a disparity map matches the scene (pixels within `max_range` of the left centre).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accuracy {
    /// Left virtual pixels whose scene point the right virtual camera sees (not occluded,
    /// inside its image and the disparity range).
    pub visible: usize,
    /// Fraction of those with a depth.
    pub coverage: f64,
    /// Median and 90th percentile of |λ − λ_true| / λ_true over them.
    pub median_rel_error: f64,
    pub p90_rel_error: f64,
    /// Left pixels whose point is hidden from the right camera, and the fraction kept.
    pub occluded: usize,
    pub occluded_kept: f64,
    /// Every point kept (any range), and the fraction of them more than 5 % of their true
    /// range off the scene along their ray (a point whose ray meets nothing counts as off).
    pub kept: usize,
    pub kept_off_5pct: f64,
}

/// The truth at one left virtual pixel whose scene point lies within range, inside the
/// right virtual image and the disparity range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelTruth {
    pub x: u32,
    pub y: u32,
    /// Distance from the left centre.
    pub range: f64,
    /// x_L − x_R of the scene point (virtual pixels).
    pub disparity: f64,
    /// Whether the right camera sees the point (false: occluded).
    pub seen: bool,
}

/// The truth of `scene` at every left virtual pixel with a source whose point lies within
/// `max_range`, projects into the right virtual image with a source, and has a disparity in
/// 0..max_disparity − 1.
pub fn truth(
    scene: &Scene,
    rig: &StereoRig,
    rect: &VirtualStereo,
    maps: &[RectificationMap; 2],
    max_disparity: f64,
    max_range: f64,
) -> Vec<PixelTruth> {
    let [w, h] = rect.size;
    let t = rig.relative.translation;
    let mut out = Vec::new();
    for y in 0..h {
        for x in 0..w {
            if maps[0].get(x, y).is_none() {
                continue;
            }
            let Some(ray) = rect.camera_ray(Side::Left, DVec2::new(x as f64, y as f64)) else { continue };
            let Some((range, _)) = scene.trace(DVec3::ZERO, ray) else { continue };
            if range > max_range {
                continue;
            }
            let p = ray * range;
            let Some(xr) = rect.project_camera_point(Side::Right, rig.relative.left_to_right(p)) else { continue };
            let (xi, yi) = (xr.x.round(), xr.y.round());
            let disparity = x as f64 - xr.x;
            let inside = xi >= 0.0 && yi >= 0.0 && xi < w as f64 && yi < h as f64;
            if !inside
                || !(0.0..max_disparity - 1.0).contains(&disparity)
                || maps[1].get(xi as u32, yi as u32).is_none()
            {
                continue;
            }
            let to_point = p - t;
            let seen = scene.trace(t, to_point.normalize()).is_some_and(|(tr, _)| (tr - to_point.length()).abs() < 5.0);
            out.push(PixelTruth { x, y, range, disparity, seen });
        }
    }
    out
}

/// Compare `result` (of `rect` over `rig`) with the truth of `scene`.
pub fn evaluate(
    scene: &Scene,
    rig: &StereoRig,
    rect: &VirtualStereo,
    maps: &[RectificationMap; 2],
    result: &StereoResult,
    max_disparity: f64,
    max_range: f64,
) -> Accuracy {
    let (mut visible, mut occluded, mut occluded_kept) = (0usize, 0usize, 0usize);
    let mut rel = Vec::new();
    for t in truth(scene, rig, rect, maps, max_disparity, max_range) {
        let z = result.depth.get(t.x, t.y);
        if !t.seen {
            occluded += 1;
            occluded_kept += z.is_finite() as usize;
            continue;
        }
        visible += 1;
        rel.push(if z.is_finite() { ((z as f64 - t.range) / t.range).abs() } else { f64::INFINITY });
    }
    // all kept points, at any range
    let (mut kept, mut off) = (0usize, 0usize);
    let [w, h] = rect.size;
    for y in 0..h {
        for x in 0..w {
            let z = result.depth.get(x, y);
            if !z.is_finite() {
                continue;
            }
            kept += 1;
            let truth =
                rect.camera_ray(Side::Left, DVec2::new(x as f64, y as f64)).and_then(|r| scene.trace(DVec3::ZERO, r));
            if truth.is_none_or(|(range, _)| ((z as f64 - range) / range).abs() > 0.05) {
                off += 1;
            }
        }
    }
    let matched: Vec<f64> = {
        let mut m: Vec<f64> = rel.iter().copied().filter(|e| e.is_finite()).collect();
        m.sort_by(|a, b| a.total_cmp(b));
        m
    };
    let q = |f: f64| matched.get((matched.len() as f64 * f) as usize).copied().unwrap_or(f64::INFINITY);
    Accuracy {
        visible,
        coverage: matched.len() as f64 / visible.max(1) as f64,
        median_rel_error: q(0.5),
        p90_rel_error: q(0.9),
        occluded,
        occluded_kept: occluded_kept as f64 / occluded.max(1) as f64,
        kept,
        kept_off_5pct: off as f64 / kept.max(1) as f64,
    }
}

/// How honest the per-point depth σ is in one band of the epipolar-plane angle |β|.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BandHonesty {
    /// The band, |β| in degrees from..to.
    pub beta_deg: [f64; 2],
    /// Points kept in the band whose ray meets the scene.
    pub points: usize,
    /// median(|λ − λ_true| / σ) / 0.6745: 1 where σ is the errors' standard deviation
    /// (Gaussian), above 1 where σ is too small.
    pub honesty: f64,
    /// Fraction of the band's points more than 5 % of their true range off.
    pub off_5pct: f64,
}

/// [`BandHonesty`] of `result` (of `rect`) against `scene` in the bands between
/// consecutive `edges_deg` of |β| (β of the left virtual ray); bands without points left out.
pub fn sigma_honesty(
    scene: &Scene,
    rect: &VirtualStereo,
    result: &StereoResult,
    edges_deg: &[f64],
) -> Vec<BandHonesty> {
    let mut bands: Vec<(Vec<f64>, usize)> = vec![(Vec::new(), 0); edges_deg.len().saturating_sub(1)];
    let [w, h] = rect.size;
    for y in 0..h {
        for x in 0..w {
            let (z, s) = (result.depth.get(x, y), result.depth_sigma.get(x, y));
            if !(z.is_finite() && s.is_finite() && s > 0.0) {
                continue;
            }
            let px = DVec2::new(x as f64, y as f64);
            let (Some(ray), Some(cam_ray)) = (rect.ray(px), rect.camera_ray(Side::Left, px)) else { continue };
            let beta = crate::stereo::triangulate::psi_beta(ray).1.abs().to_degrees();
            let Some(k) = edges_deg.windows(2).position(|e| beta >= e[0] && beta < e[1]) else { continue };
            let Some((range, _)) = scene.trace(DVec3::ZERO, cam_ray) else { continue };
            let e = (z as f64 - range).abs();
            bands[k].0.push(e / s as f64);
            bands[k].1 += (e / range > 0.05) as usize;
        }
    }
    bands
        .into_iter()
        .enumerate()
        .filter(|(_, (r, _))| !r.is_empty())
        .map(|(k, (mut r, off))| {
            r.sort_by(|a, b| a.total_cmp(b));
            BandHonesty {
                beta_deg: [edges_deg[k], edges_deg[k + 1]],
                points: r.len(),
                honesty: r[r.len() / 2] / 0.6745,
                off_5pct: off as f64 / r.len() as f64,
            }
        })
        .collect()
}

/// Pixel locking of a matcher's sub-pixel step: how the disparity error depends on the true
/// disparity's fraction, from (true, matched) pairs within 1 px of each other.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubpixelBias {
    /// Pairs counted (|error| < 1 px).
    pub pairs: usize,
    /// Median error (matched − true) over all of them.
    pub median_error: f64,
    /// Median error per tenth of the true fraction (0.0–0.1, …, 0.9–1.0), less `median_error`:
    /// 0 everywhere for an estimator unbiased in the fraction.
    pub bias_by_fraction: [f64; 10],
    /// Share of the matched disparities per tenth of their fraction, relative to the mean
    /// (1 everywhere without locking; pixel locking piles them up near 0 and 1).
    pub fraction_histogram: [f64; 10],
}

impl SubpixelBias {
    pub fn of(pairs: &[(f64, f64)]) -> Self {
        let near: Vec<(f64, f64)> = pairs.iter().copied().filter(|(t, d)| (d - t).abs() < 1.0).collect();
        let median = |mut v: Vec<f64>| {
            v.sort_by(|a, b| a.total_cmp(b));
            v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
        };
        let tenth = |v: f64| (((v - v.floor()) * 10.0) as usize).min(9);
        let median_error = median(near.iter().map(|(t, d)| d - t).collect());
        let mut bins = vec![Vec::new(); 10];
        let mut histogram = [0.0; 10];
        for (t, d) in &near {
            bins[tenth(*t)].push(d - t);
            histogram[tenth(*d)] += 10.0 / near.len() as f64;
        }
        let mut bias_by_fraction = [0.0; 10];
        for (b, v) in bias_by_fraction.iter_mut().zip(bins) {
            *b = median(v) - median_error;
        }
        SubpixelBias { pairs: near.len(), median_error, bias_by_fraction, fraction_histogram: histogram }
    }
}
