//! Rendered chessboard views through a fish-eye camera, with their exact corner positions:
//! the test bed of the detector (the truth of a real image is never known).

use super::board::Board;
use crate::calib::synth::Rng;
use crate::camera::Camera;
use glam::{DMat3, DVec2, DVec3};
use image::GrayImage;
use rayon::prelude::*;

/// How a board view is rendered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Sub-samples per pixel along each axis (area-averaged: the sensor integrates).
    pub supersample: usize,
    /// Gaussian noise of the grey values (0–255).
    pub noise: f64,
    /// Grey values of the black and white squares and of the background.
    pub black: f64,
    pub white: f64,
    pub background: f64,
    pub seed: u64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions { supersample: 4, noise: 2.0, black: 30.0, white: 220.0, background: 120.0, seed: 1 }
    }
}

/// Grey value of the board plane at (x, y) (target units); cell (0, 0) is black.
fn board_value(board: &Board, x: f64, y: f64, o: &RenderOptions) -> f64 {
    let s = board.square;
    let (sx, sy) = ((x / s).floor(), (y / s).floor());
    let inside_squares = sx >= -1.0 && sy >= -1.0 && sx <= board.cols as f64 - 1.0 && sy <= board.rows as f64 - 1.0;
    if inside_squares {
        if (sx as i64 + sy as i64).rem_euclid(2) == 0 {
            o.black
        } else {
            o.white
        }
    } else {
        // a white margin of 0.6 squares, as on a printed board
        let margin = 1.6 * s;
        if x >= -margin
            && y >= -margin
            && x <= (board.cols as f64 - 1.0) * s + margin
            && y <= (board.rows as f64 - 1.0) * s + margin
        {
            o.white
        } else {
            o.background
        }
    }
}

/// Render the board seen by `camera` with X_C = rotation · X_board + offset; pixels whose ray
/// misses the lens's field stay 0. Pixel centres sit at integer coordinates (ERRATA.md).
pub fn render_board(camera: &Camera, rotation: DMat3, offset: DVec3, board: &Board, o: &RenderOptions) -> GrayImage {
    let [w, h] = camera.image_size;
    let n = o.supersample.max(1);
    // Rays at the pixel corners; sub-sample rays are interpolated between them (the ray
    // field is smooth at the pixel scale, and this is 16× fewer Newton inversions).
    let (gw, gh) = (w as usize + 1, h as usize + 1);
    let rays: Vec<Option<DVec3>> = (0..gw * gh)
        .into_par_iter()
        .map(|k| camera.unproject(DVec2::new((k % gw) as f64 - 0.5, (k / gw) as f64 - 0.5)))
        .collect();
    let rt = rotation.transpose();
    let centre = -(rt * offset); // camera centre in board coordinates
    let mut values = vec![0u8; (w * h) as usize];
    values.par_chunks_mut(w as usize).enumerate().for_each(|(y, row)| {
        let mut rng = Rng::new(o.seed ^ ((y as u64 + 1) * 0x9E37_79B9));
        for (x, out) in row.iter_mut().enumerate() {
            let corners = [rays[y * gw + x], rays[y * gw + x + 1], rays[(y + 1) * gw + x], rays[(y + 1) * gw + x + 1]];
            let [Some(a), Some(b), Some(c), Some(d)] = corners else { continue };
            let mut sum = 0.0;
            for sy in 0..n {
                let fy = (sy as f64 + 0.5) / n as f64;
                for sx in 0..n {
                    let fx = (sx as f64 + 0.5) / n as f64;
                    let ray = (a * (1.0 - fx) + b * fx) * (1.0 - fy) + (c * (1.0 - fx) + d * fx) * fy;
                    let dir = rt * ray;
                    let lambda = -centre.z / dir.z;
                    sum += if lambda.is_finite() && lambda > 0.0 {
                        let p = centre + dir * lambda;
                        board_value(board, p.x, p.y, o)
                    } else {
                        o.background
                    };
                }
            }
            let v = sum / (n * n) as f64 + o.noise * rng.normal();
            *out = v.round().clamp(0.0, 255.0) as u8;
        }
    });
    GrayImage::from_raw(w, h, values).expect("buffer size matches")
}

/// The exact image positions of the board's inner corners (None where not imaged).
pub fn corner_truth(camera: &Camera, rotation: DMat3, offset: DVec3, board: &Board) -> Vec<Option<DVec2>> {
    board.points().iter().map(|p| camera.project(rotation * *p + offset).filter(|px| camera.contains(*px))).collect()
}

/// Render both cameras' images of every pose (X_CL = R (X − t), as in
/// [`crate::calib::synth::SynthData::poses`]); image `2k + c` gets noise seed `seed + 2k + c`.
pub fn render_stereo_views(
    rig: &crate::StereoRig,
    poses: &[(DMat3, DVec3)],
    board: &Board,
    options: &RenderOptions,
) -> Vec<[GrayImage; 2]> {
    poses
        .iter()
        .enumerate()
        .map(|(k, pose)| {
            let [(rl, ol), (rr, or)] = view_transforms(rig, pose);
            let opts = |c: u64| RenderOptions { seed: options.seed + 2 * k as u64 + c, ..*options };
            [render_board(&rig.left, rl, ol, board, &opts(0)), render_board(&rig.right, rr, or, board, &opts(1))]
        })
        .collect()
}

/// (rotation, offset) with X_C = rotation · X_board + offset for the left and the right
/// camera of a view whose pose is X_CL = R (X − t) (eq 1), the right camera by eq 2.
pub fn view_transforms(rig: &crate::StereoRig, pose: &(DMat3, DVec3)) -> [(DMat3, DVec3); 2] {
    let (r, t) = *pose;
    let (rl, ol) = (r, -(r * t));
    let rr = rig.relative.rotation;
    [(rl, ol), (rr * rl, rr * (ol - rig.relative.translation))]
}
