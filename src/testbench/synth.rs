//! Synthetic calibration data with known truth: a rig, a planar or three-plane target,
//! board poses across the field of view (past 90° for wide lenses), Gaussian noise,
//! missing points and outliers. Used by the tests and by `fisheye-stereo synth`.

pub use super::rng::Rng;
use crate::calib::{Observation, Observations, View};
use crate::camera::{Camera, Distortion, ProjectionModel, Shape};
use crate::rig::{RelativeOrientation, StereoRig};
use glam::{DMat3, DVec2, DVec3};

/// The calibration target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Board {
    /// A chessboard's inner corners: `cols × rows` at `square` spacing, in the plane z = 0.
    Planar { cols: usize, rows: usize, square: f64 },
    /// The paper's board: three mutually orthogonal planes (z = 0, x = 0, y = 0), each a
    /// `n × n` grid at `square` spacing.
    ThreePlane { n: usize, square: f64 },
}

impl Board {
    pub fn points(&self) -> Vec<DVec3> {
        match *self {
            Board::Planar { cols, rows, square } => (0..rows)
                .flat_map(|r| (0..cols).map(move |c| DVec3::new(c as f64 * square, r as f64 * square, 0.0)))
                .collect(),
            Board::ThreePlane { n, square } => {
                let mut p = Vec::new();
                for i in 1..=n {
                    for j in 1..=n {
                        let (a, b) = (i as f64 * square, j as f64 * square);
                        p.push(DVec3::new(a, b, 0.0));
                        p.push(DVec3::new(0.0, a, b));
                        p.push(DVec3::new(a, 0.0, b));
                    }
                }
                p
            }
        }
    }
}

/// What to generate.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthConfig {
    pub model: ProjectionModel,
    /// Half field of view across the image width, degrees (e.g. 95 for a 190° lens).
    pub half_fov_deg: f64,
    pub image_size: [u32; 2],
    pub distortion: Distortion,
    pub baseline: f64,
    pub views: usize,
    pub board: Board,
    /// Gaussian noise per image coordinate, pixels.
    pub noise_px: f64,
    /// Fraction of observations dropped at random.
    pub missing: f64,
    /// Number of observations displaced by 8–30 px.
    pub outliers: usize,
    pub seed: u64,
    /// The projection model's shape (ucm, eucm, ds); `None`: the model's default.
    pub shape: Option<Shape>,
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig {
            model: ProjectionModel::Equisolid,
            half_fov_deg: 95.0,
            image_size: [1280, 960],
            distortion: Distortion { k1: 0.01, k2: -0.003, k3: 0.0, k4: 0.0, p1: 2e-4, p2: -1e-4 },
            baseline: 120.0,
            views: 30,
            board: Board::Planar { cols: 11, rows: 8, square: 30.0 },
            noise_px: 0.1,
            missing: 0.0,
            outliers: 0,
            seed: 1,
            shape: None,
        }
    }
}

/// The rotation R of a board seen in direction `dir` (unit, camera frame): facing the
/// camera, tilted by up to `max_tilt_deg` about a random axis, spun about its normal at
/// random; a proper rotation (det +1) whose z axis points away from the camera.
pub fn facing_board(rng: &mut Rng, dir: DVec3, max_tilt_deg: f64) -> DMat3 {
    let tilt = DMat3::from_axis_angle(
        DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)).normalize(),
        rng.range(0.0, max_tilt_deg).to_radians(),
    );
    let n = tilt * -dir;
    let up = if n.y.abs() < 0.9 { DVec3::Y } else { DVec3::X };
    let bx = up.cross(n).normalize();
    let by = n.cross(bx);
    let spin = rng.range(0.0, std::f64::consts::TAU);
    let (ex, ey) = (bx * spin.cos() + by * spin.sin(), by * spin.cos() - bx * spin.sin());
    let board = DMat3::from_cols(ey, ex, -n);
    debug_assert!((board.determinant() - 1.0).abs() < 1e-9);
    board
}

/// A generated data set with its truth.
#[derive(Debug, Clone)]
pub struct SynthData {
    pub observations: Observations,
    pub rig: StereoRig,
    /// Per view, (R, t) of eq 1: X_CL = R (X_target − t).
    pub poses: Vec<(DMat3, DVec3)>,
    /// (view, right camera?, point) of each injected outlier.
    pub outliers: Vec<(usize, bool, usize)>,
}

/// The principal distance that puts `half_fov` at the left/right edge of the image.
fn principal_distance(model: ProjectionModel, shape: Shape, half_fov: f64, width: u32) -> f64 {
    let phi = half_fov.min(model.max_angle(shape) - 1e-3);
    (0.5 * width as f64 - 4.0) / model.radius(phi, shape)
}

pub fn generate(cfg: &SynthConfig) -> SynthData {
    let mut rng = Rng::new(cfg.seed);
    let half_fov = cfg.half_fov_deg.to_radians();
    let shape = cfg.shape.unwrap_or(cfg.model.default_shape());
    let c = principal_distance(cfg.model, shape, half_fov, cfg.image_size[0]);
    let [w, h] = cfg.image_size;
    let mut cam = |k: f64| {
        let mut d = cfg.distortion;
        d.k1 *= k;
        d.p1 *= k;
        Camera::new(
            cfg.model,
            cfg.image_size,
            c * rng.range(0.99, 1.01),
            c * rng.range(0.99, 1.01),
            0.5 * (w as f64 - 1.0) + rng.range(-8.0, 8.0),
            0.5 * (h as f64 - 1.0) + rng.range(-8.0, 8.0),
            d,
        )
        .with_shape(shape)
    };
    let left = cam(1.0);
    let right = cam(0.9);
    let axis = DVec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)).normalize();
    let rotation = DMat3::from_axis_angle(axis, rng.range(1.0, 3.0).to_radians());
    let translation = DVec3::new(cfg.baseline, rng.range(-2.0, 2.0), rng.range(-3.0, 3.0));
    let rig = StereoRig::new(left, right, RelativeOrientation { rotation, translation });

    let target = cfg.board.points();
    let centroid = target.iter().copied().sum::<DVec3>() / target.len() as f64;
    let extent = target.iter().map(|p| (*p - centroid).length()).fold(0.0, f64::max);
    let mut views = Vec::new();
    let mut poses = Vec::new();
    let mut attempts = 0;
    while views.len() < cfg.views && attempts < cfg.views * 200 {
        attempts += 1;
        // A direction within the field, biased towards the edge so the periphery is covered.
        let phi = half_fov.min(cfg.model.max_angle(shape) * 0.98) * rng.uniform().sqrt() * 0.92;
        let alpha = rng.range(0.0, std::f64::consts::TAU);
        let dir = DVec3::new(phi.sin() * alpha.cos(), phi.sin() * alpha.sin(), phi.cos());
        let distance = extent * rng.range(2.0, 5.0);
        let centre = dir * distance;
        let r = facing_board(&mut rng, dir, 35.0); // X_CL = R (X_T − t), t = centroid − Rᵀ centre
        let t = centroid - r.transpose() * centre;
        let mut sides = [Vec::new(), Vec::new()];
        for (i, p) in target.iter().enumerate() {
            let pl = r * (*p - t);
            let pr = rig.relative.left_to_right(pl);
            for (si, (camera, q)) in [(&rig.left, pl), (&rig.right, pr)].into_iter().enumerate() {
                let Some(px) = camera.project(q) else { continue };
                if !camera.contains(px) || rng.uniform() < cfg.missing {
                    continue;
                }
                let noisy = px + DVec2::new(rng.normal(), rng.normal()) * cfg.noise_px;
                if camera.contains(noisy) {
                    sides[si].push(Observation { point: i, pixel: noisy, sigma: None });
                }
            }
        }
        // Keep views that show most of the target in at least one camera.
        let need = target.len() * 2 / 3;
        if sides[0].len().max(sides[1].len()) < need || sides[0].len().min(sides[1].len()) < target.len() / 3 {
            continue;
        }
        let [l, rr] = sides;
        views.push(View { name: format!("view{:02}", views.len()), left: l, right: rr });
        poses.push((r, t));
    }
    let mut outliers = Vec::new();
    for _ in 0..cfg.outliers {
        let vi = (rng.uniform() * views.len() as f64) as usize % views.len().max(1);
        let right = rng.uniform() < 0.5;
        let list = if right { &mut views[vi].right } else { &mut views[vi].left };
        if list.is_empty() {
            continue;
        }
        let k = (rng.uniform() * list.len() as f64) as usize % list.len();
        let a = rng.range(0.0, std::f64::consts::TAU);
        list[k].pixel += DVec2::new(a.cos(), a.sin()) * rng.range(8.0, 30.0);
        outliers.push((vi, right, list[k].point));
    }
    let observations = Observations { image_size: [cfg.image_size; 2], units: "mm".into(), target, views };
    SynthData { observations, rig, poses, outliers }
}
