//! Depth on real images against board planes: a calibration estimates each view's target
//! pose in the left camera (eq 1), which puts the board's plane there; the points a matcher
//! triangulates inside the board (its inner-corner rectangle as the rectified left image
//! sees it) are compared with that plane along their own rays. The plane comes from the
//! corners of all views together, so it is far more precise than a dense match.

use crate::calib::bundle::Pose;
use crate::calib::calibrate::{Calibration, CalibrationOptions};
use crate::detect::{folders, Board, DetectOptions};
use crate::error::Result;
use crate::io::image_io::Image8;
use crate::rectify::cpu::{rectify_map, CpuLut};
use crate::rectify::{RectificationMap, RectificationModel, VirtualOptions, VirtualStereo};
use crate::rig::Side;
use crate::stereo::cpu::sgm::SgmParams;
use crate::stereo::triangulate_all;
use glam::{DVec2, DVec3};
use rayon::prelude::*;
use std::path::Path;

/// The disparity range (px) that reaches the nearest board of the real set in
/// ../shared/data (156 mm; 160 px of its default epipolar-equidistant virtual camera reach
/// 152 mm, and are a multiple of 16 as OpenCV's SGBM needs).
pub const REAL_SET_DISPARITIES: usize = 160;

/// One board's plane and outline in the left camera's coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardPlane {
    /// Unit normal n of the plane n · X = `offset`.
    pub normal: DVec3,
    pub offset: f64,
    /// The inner-corner rectangle's border, finely sampled (left-camera coordinates).
    pub outline: Vec<DVec3>,
}

/// Samples per edge of the outline (the rectangle's edges are curves in a fish-eye image).
const OUTLINE_SAMPLES: usize = 32;

impl BoardPlane {
    /// The plane of a planar target (z = 0 in its frame) at `pose` (X_left = R (X − t)),
    /// outlined by the bounding rectangle of its points.
    pub fn from_pose(pose: &Pose, target: &[DVec3]) -> Self {
        let (r, t) = *pose;
        let to_left = |x: DVec3| r * (x - t);
        let (lo, hi) =
            target.iter().fold((DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)), |(lo, hi), p| {
                (lo.min(p.truncate()), hi.max(p.truncate()))
            });
        let corners = [lo, DVec2::new(hi.x, lo.y), hi, DVec2::new(lo.x, hi.y)];
        let mut outline = Vec::with_capacity(4 * OUTLINE_SAMPLES);
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            for i in 0..OUTLINE_SAMPLES {
                let p = a.lerp(b, i as f64 / OUTLINE_SAMPLES as f64);
                outline.push(to_left(p.extend(0.0)));
            }
        }
        let normal = r * DVec3::Z;
        BoardPlane { normal, offset: normal.dot(to_left(DVec3::ZERO)), outline }
    }

    /// The distance from the left centre along `ray` (any length) to the plane, where the
    /// ray meets it in front of the camera.
    pub fn distance_along(&self, ray: DVec3) -> Option<f64> {
        let v = ray.try_normalize()?;
        let l = self.offset / self.normal.dot(v);
        (l.is_finite() && l > 0.0).then_some(l)
    }
}

/// The left virtual pixels of `rect` inside the board's outline whose ray meets its plane:
/// (column, row, distance from the left centre). Empty where the outline leaves the virtual
/// image's model.
pub fn board_pixels(rect: &VirtualStereo, plane: &BoardPlane) -> Vec<(u32, u32, f64)> {
    let [w, h] = rect.size.map(|v| v as usize);
    let Some(polygon) =
        plane.outline.iter().map(|p| rect.project_camera_point(Side::Left, *p)).collect::<Option<Vec<DVec2>>>()
    else {
        return Vec::new();
    };
    let (lo, hi) = polygon
        .iter()
        .fold((DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    let x_range = (lo.x.ceil().max(0.0) as usize)..=(hi.x.floor().min(w as f64 - 1.0).max(0.0) as usize);
    let y_range = (lo.y.ceil().max(0.0) as usize)..=(hi.y.floor().min(h as f64 - 1.0).max(0.0) as usize);
    let mut out = Vec::new();
    for y in y_range {
        for x in x_range.clone() {
            let px = DVec2::new(x as f64, y as f64);
            if !inside(&polygon, px) {
                continue;
            }
            if let Some(truth) = rect.camera_ray(Side::Left, px).and_then(|v| plane.distance_along(v)) {
                out.push((x as u32, y as u32, truth));
            }
        }
    }
    out
}

/// What [`BoardSet::match_all`] gives.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BoardMatches {
    /// Each pair's depth on its board, in the set's order.
    pub per_pair: Vec<BoardDepth>,
    /// All boards together.
    pub all: BoardDepth,
    /// (true, matched) disparity of every matched pixel inside a board
    /// ([`BoardSet::disparity_errors`]).
    pub disparities: Vec<(f64, f64)>,
    /// |λ − λ_plane| / σ_λ of every pixel inside a board with a depth (σ as `stereo` writes
    /// it): median / 0.6745 is 1 where σ is honest.
    pub sigma_ratios: Vec<f64>,
}

/// A matcher's depth on one or more boards.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BoardDepth {
    /// Virtual pixels inside the boards.
    pub board_pixels: usize,
    /// |λ − λ_plane| / λ_plane of every pixel inside a board that has a depth.
    pub relative_errors: Vec<f64>,
}

impl BoardDepth {
    /// Compare `depth` (distances from the left centre, virtual pixels of `rect`, ∞ where
    /// unknown: [`crate::stereo::StereoResult::depth`]) with the plane inside the board's
    /// outline. Empty where the outline leaves the virtual image's model.
    pub fn of_board(rect: &VirtualStereo, plane: &BoardPlane, depth: &[f32]) -> Self {
        Self::of_pixels(&board_pixels(rect, plane), rect.size[0], depth)
    }

    /// [`of_board`](Self::of_board) over a board's [`board_pixels`] in an image `width` wide.
    pub fn of_pixels(pixels: &[(u32, u32, f64)], width: u32, depth: &[f32]) -> Self {
        let w = width as usize;
        let mut out = BoardDepth::default();
        for &(x, y, truth) in pixels {
            out.board_pixels += 1;
            let d = depth[y as usize * w + x as usize];
            if d.is_finite() {
                out.relative_errors.push((d as f64 - truth).abs() / truth);
            }
        }
        out
    }
    /// Both boards' pixels and errors together.
    pub fn add(&mut self, other: BoardDepth) {
        self.board_pixels += other.board_pixels;
        self.relative_errors.extend(other.relative_errors);
    }

    /// The fraction of the boards' pixels that have a depth.
    pub fn coverage(&self) -> f64 {
        self.relative_errors.len() as f64 / self.board_pixels.max(1) as f64
    }

    /// The median relative error (NaN without points).
    pub fn median(&self) -> f64 {
        let mut e = self.relative_errors.clone();
        e.sort_by(f64::total_cmp);
        e.get(e.len() / 2).copied().unwrap_or(f64::NAN)
    }

    /// The fraction of the points more than `limit` (relative) off.
    pub fn fraction_beyond(&self, limit: f64) -> f64 {
        self.relative_errors.iter().filter(|&&e| e > limit).count() as f64 / self.relative_errors.len().max(1) as f64
    }
}

/// One calibrated pair of a real board set, rectified, with its board's plane.
#[derive(Debug, Clone)]
pub struct BoardPair {
    /// The view's name (its left image's file name).
    pub name: String,
    /// The rectified pair (the source's channels).
    pub images: [Image8; 2],
    pub plane: BoardPlane,
}

/// A real board set as a user has it: calibrated from its folders with the defaults, each
/// pair the calibration used rectified into the default virtual camera of `model`.
#[derive(Debug, Clone)]
pub struct BoardSet {
    pub calibration: Calibration,
    pub rect: VirtualStereo,
    /// The two cameras' maps (their source masks tell the matcher where no pixel is).
    pub maps: [RectificationMap; 2],
    pub pairs: Vec<BoardPair>,
}

impl BoardSet {
    /// Detect `board` in the pairs of the two folders, calibrate, rectify every used pair.
    pub fn load(left_dir: &Path, right_dir: &Path, board: &Board, model: RectificationModel) -> Result<Self> {
        let (pairs, _) = folders::pair_folders(left_dir, right_dir)?;
        let detection = folders::detect_folders(&pairs, board, &DetectOptions::default(), &|| {})?;
        let calibration = crate::calib::calibrate::calibrate(&detection.observations, &CalibrationOptions::default())?;
        let rig = &calibration.rig;
        let rect = VirtualStereo::for_rig(rig, model, &VirtualOptions::default())?;
        let maps = Side::BOTH.map(|s| rectify_map(rig.camera(s), &rect, s));
        let luts = Side::BOTH.map(|s| CpuLut::new(&maps[s as usize], rig.camera(s).image_size));
        let target = &detection.observations.target;
        let pairs = calibration
            .views_used
            .par_iter()
            .zip(&calibration.view_poses)
            .map(|(name, pose)| {
                let pair = pairs.iter().find(|p| &p.name == name).expect("a used view is one of the pairs");
                let images = [&pair.left, &pair.right].map(|f| Image8::load(f));
                let [l, r] = images;
                let (l, r) = (l?, r?);
                Ok(BoardPair {
                    name: name.clone(),
                    images: [luts[0].remap(&l), luts[1].remap(&r)],
                    plane: BoardPlane::from_pose(pose, target),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(BoardSet { calibration, rect, maps, pairs })
    }

    /// The depth of a disparity map of pair `k` (x_L − x_R in virtual pixels, ∞ unknown:
    /// this project's or another matcher's) on its board: triangulated exactly, points whose
    /// relative depth σ exceeds `max_depth_error` dropped (∞ keeps all).
    pub fn board_depth(&self, k: usize, disparity: &[f32], max_depth_error: f64) -> BoardDepth {
        let sigma = crate::stereo::DisparitySigma::of_maps(&self.maps);
        let result = triangulate_all(&self.rect, disparity, &self.pairs[k].images[0], &sigma, max_depth_error);
        BoardDepth::of_board(&self.rect, &self.pairs[k].plane, &result.depth.data)
    }

    /// (true, matched) disparity of every pixel of `pixels` (pair `k`'s [`board_pixels`])
    /// where `disparity` (x_L − x_R in virtual pixels, ∞ unknown) has a value: the truth from
    /// the board's plane, through the calibration's relative orientation into the right
    /// virtual camera.
    pub fn disparity_errors(&self, pixels: &[(u32, u32, f64)], disparity: &[f32]) -> Vec<(f64, f64)> {
        let w = self.rect.size[0] as usize;
        let relative = &self.calibration.rig.relative;
        pixels
            .iter()
            .filter_map(|&(x, y, range)| {
                let d = disparity[y as usize * w + x as usize];
                let ray = self.rect.camera_ray(Side::Left, DVec2::new(x as f64, y as f64))?;
                let right =
                    self.rect.project_camera_point(Side::Right, relative.left_to_right(ray.normalize() * range))?;
                d.is_finite().then_some((x as f64 - right.x, d as f64))
            })
            .collect()
    }

    /// This project's matcher with `params` on every pair (CPU): each pair's depth on its
    /// board, all together, the (true, matched) disparities of the boards' pixels and the
    /// depth σ's ratios.
    pub fn match_all(&self, params: &SgmParams) -> Result<BoardMatches> {
        let mut out = BoardMatches::default();
        let w = self.rect.size[0];
        for pair in &self.pairs {
            let [l, r] = &pair.images;
            let result = crate::matcher::match_pair(&self.rect, l, r, &self.maps, params)?;
            let pixels = board_pixels(&self.rect, &pair.plane);
            for &(x, y, range) in &pixels {
                let i = y as usize * w as usize + x as usize;
                let (z, s) = (result.depth.data[i], result.depth_sigma.data[i]);
                if z.is_finite() && s > 0.0 {
                    out.sigma_ratios.push((z as f64 - range).abs() / s as f64);
                }
            }
            out.disparities.extend(self.disparity_errors(&pixels, &result.disparity.data));
            let d = BoardDepth::of_pixels(&pixels, w, &result.depth.data);
            out.all.add(d.clone());
            out.per_pair.push(d);
        }
        Ok(out)
    }
}

/// Whether `p` lies inside the closed polygon (even-odd rule).
fn inside(polygon: &[DVec2], p: DVec2) -> bool {
    let mut inside = false;
    let mut j = polygon.len() - 1;
    for i in 0..polygon.len() {
        let (a, b) = (polygon[i], polygon[j]);
        if (a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x {
            inside = !inside;
        }
        j = i;
    }
    inside
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DMat3;

    /// A board straight ahead at 500 mm: the plane's distance along the axis is 500, along a
    /// ray 30° off in the board's x direction 500 / cos 30°.
    #[test]
    fn plane_distances_are_the_closed_form() {
        let target: Vec<DVec3> =
            (0..6).flat_map(|r| (0..9).map(move |c| DVec3::new(c as f64 * 24.0, r as f64 * 24.0, 0.0))).collect();
        // X_left = R (X − t) with R = I and t = (96, 60, −500): the board's centre on the axis
        let pose = (DMat3::IDENTITY, DVec3::new(96.0, 60.0, -500.0));
        let plane = BoardPlane::from_pose(&pose, &target);
        assert!((plane.distance_along(DVec3::Z).unwrap() - 500.0).abs() < 1e-9);
        let off = DVec3::new(30f64.to_radians().sin(), 0.0, 30f64.to_radians().cos());
        assert!((plane.distance_along(off).unwrap() - 500.0 / 30f64.to_radians().cos()).abs() < 1e-9);
        assert!(plane.distance_along(-DVec3::Z).is_none());
        assert_eq!(plane.outline.len(), 4 * OUTLINE_SAMPLES);
        assert!(plane.outline.iter().all(|p| (p.z - 500.0).abs() < 1e-9 && p.x.abs() <= 96.0 + 1e-9));
        let square = [DVec2::ZERO, DVec2::X, DVec2::ONE, DVec2::Y];
        assert!(inside(&square, DVec2::splat(0.5)) && !inside(&square, DVec2::new(1.5, 0.5)));
    }
}
