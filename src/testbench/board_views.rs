//! Rendered chessboard views through a fish-eye camera, with their exact corner positions:
//! the test bed of the detector (the truth of a real image is never known).

use super::Rng;
use crate::camera::Camera;
use crate::detect::Board;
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
    /// The lens' field: rays further than this off the optical axis (degrees) miss it and
    /// stay 0, the black outside the image circle.
    pub field_deg: f64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            supersample: 4,
            noise: 2.0,
            black: 30.0,
            white: 220.0,
            background: 120.0,
            seed: 1,
            field_deg: 180.0,
        }
    }
}

/// Grey value of the board plane at (x, y) (target units); cell (0, 0) is black.
fn board_value(board: &Board, x: f64, y: f64, o: &RenderOptions) -> f64 {
    let s = board.square;
    let (sx, sy) = ((x / s).floor(), (y / s).floor());
    let inside_squares = sx >= -1.0 && sy >= -1.0 && sx <= board.cols as f64 - 1.0 && sy <= board.rows as f64 - 1.0;
    if inside_squares {
        let black_square = (sx as i64 + sy as i64).rem_euclid(2) == 0;
        if black_square || board.marker_is_black(sx as i64 + 1, sy as i64 + 1, x / s - sx, y / s - sy) {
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

/// Grey value of the board plane at target point (x, y): an AprilGrid's pattern in its own
/// frame ([`crate::detect::AprilGrid::is_black`]) on a white margin of 0.6 tags, else
/// [`board_value`] in the squares' frame.
fn target_value(board: &Board, x: f64, y: f64, o: &RenderOptions) -> f64 {
    let Some(g) = board.aprilgrid() else {
        return board_value(board, x - board.origin_offset(), y - board.origin_offset(), o);
    };
    match g.is_black(x, y) {
        Some(true) => o.black,
        Some(false) => o.white,
        None => {
            let (x0, y0, x1, y1) = g.extent();
            let margin = 0.6 * g.tag_size;
            let on_paper = x >= x0 - margin && y >= y0 - margin && x <= x1 + margin && y <= y1 + margin;
            if on_paper {
                o.white
            } else {
                o.background
            }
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
        .map(|k| {
            let ray = camera.unproject(DVec2::new((k % gw) as f64 - 0.5, (k / gw) as f64 - 0.5))?;
            (ray.z.clamp(-1.0, 1.0).acos() <= o.field_deg.to_radians()).then_some(ray)
        })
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
                        target_value(board, p.x, p.y, o)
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
/// [`crate::testbench::synth::SynthData::poses`]); image `2k + c` gets noise seed `seed + 2k + c`.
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

/// A test bed of partial views: a 1280×960 equidistant stereo rig (110 mm baseline, mild
/// radial distortion) whose 200° image circle (radius 560 px) the frame cuts at the top
/// and the bottom, and board poses X_CL = R (X − t): the first `cut` centred 88–104° off the
/// axis, so that the image circle cuts them, the others within 60°, 0.4–0.8 m away, facing
/// the camera within 30°.
#[derive(Debug, Clone)]
pub struct RimScene {
    pub rig: crate::StereoRig,
    pub poses: Vec<(DMat3, DVec3)>,
    /// The lens' field, degrees off the axis (render with it as [`RenderOptions::field_deg`]).
    pub field_deg: f64,
}

impl RimScene {
    pub fn new(board: &Board, views: usize, cut: usize, seed: u64) -> RimScene {
        RimScene::at_distances(board, views, cut, seed, (400.0, 800.0))
    }

    /// [`RimScene::new`] with the boards' distances (mm) drawn from `near..far`.
    pub fn at_distances(board: &Board, views: usize, cut: usize, seed: u64, distances: (f64, f64)) -> RimScene {
        RimScene::with_model(board, views, cut, seed, distances, crate::ProjectionModel::Equidistant)
    }

    /// [`RimScene::at_distances`] with lenses of another model (its default shape), the
    /// 200° circle again 560 px in radius.
    pub fn with_model(
        board: &Board,
        views: usize,
        cut: usize,
        seed: u64,
        distances: (f64, f64),
        model: crate::ProjectionModel,
    ) -> RimScene {
        RimScene::with_rim_band(board, views, cut, seed, distances, model, (88.0, 104.0))
    }

    /// [`RimScene::with_model`] with the first `cut` boards centred `band` degrees off the
    /// axis (e.g. 70–88°: at the rim, but inside the field, as a plain chessboard must be).
    pub fn with_rim_band(
        board: &Board,
        views: usize,
        cut: usize,
        seed: u64,
        (near, far): (f64, f64),
        model: crate::ProjectionModel,
        band: (f64, f64),
    ) -> RimScene {
        use crate::{Distortion, RelativeOrientation, StereoRig};
        let field_deg: f64 = 100.0;
        let c = 560.0 / model.radius(field_deg.to_radians(), model.default_shape());
        let d = Distortion { k1: 0.01, k2: -0.003, k3: 0.0, k4: 0.0, p1: 0.0, p2: 0.0 };
        let camera = |cx: f64, cy: f64, xh: f64, yh: f64| {
            Camera::new(model, [1280, 960], cx, cy, xh, yh, d).with_shape(model.default_shape())
        };
        let (left, right) = (camera(c, c * 1.002, 641.3, 478.2), camera(c * 0.997, c, 636.1, 482.9));
        let rotation = DMat3::from_axis_angle(DVec3::new(0.3, -1.0, 0.2).normalize(), 1.5f64.to_radians());
        let relative = RelativeOrientation { rotation, translation: DVec3::new(110.0, 1.5, -2.0) };
        let rig = StereoRig::new(left, right, relative);
        let points = board.points();
        let centroid = points.iter().copied().sum::<DVec3>() / points.len() as f64;
        let mut rng = Rng::new(seed);
        let poses = (0..views)
            .map(|k| {
                let phi = if k < cut { rng.range(band.0, band.1) } else { rng.range(0.0, 60.0) }.to_radians();
                let alpha = rng.range(0.0, std::f64::consts::TAU);
                let dir = DVec3::new(phi.sin() * alpha.cos(), phi.sin() * alpha.sin(), phi.cos());
                let centre = dir * rng.range(near, far);
                let mut r = crate::testbench::synth::facing_board(&mut rng, dir, 30.0);
                if board.aprilgrid().is_some() {
                    // Kalibr's frame has y up as printed, so the printed side faces +z: turn
                    // the board about its x axis to show the camera that side, not its mirror
                    r *= DMat3::from_diagonal(DVec3::new(1.0, -1.0, -1.0));
                }
                (r, centroid - r.transpose() * centre)
            })
            .collect();
        RimScene { rig, poses, field_deg }
    }

    /// Both images of view `k` (noise seeds 2k and 2k + 1).
    pub fn render(&self, k: usize, board: &Board) -> [GrayImage; 2] {
        let [(rl, ol), (rr, or)] = view_transforms(&self.rig, &self.poses[k]);
        let o = |c: u64| RenderOptions { seed: 2 * k as u64 + c, field_deg: self.field_deg, ..Default::default() };
        [render_board(&self.rig.left, rl, ol, board, &o(0)), render_board(&self.rig.right, rr, or, board, &o(1))]
    }

    /// The exact image positions of the board's inner corners in view `k`, camera `cam`
    /// (0 left, 1 right), where they lie in the frame and inside the lens' field.
    pub fn visible_corners(&self, k: usize, cam: usize, board: &Board) -> Vec<Option<DVec2>> {
        let (rotation, offset) = view_transforms(&self.rig, &self.poses[k])[cam];
        let camera = if cam == 0 { &self.rig.left } else { &self.rig.right };
        board
            .points()
            .iter()
            .map(|p| {
                let x = rotation * *p + offset;
                let angle = (x.z / x.length()).clamp(-1.0, 1.0).acos().to_degrees();
                camera.project(x).filter(|px| camera.contains(*px) && angle < self.field_deg)
            })
            .collect()
    }
}
