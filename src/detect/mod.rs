//! Chessboard detection on fish-eye images: corners with sub-pixel accuracy, labelled
//! consistently with the board (so `point_index` means the same corner in both cameras),
//! image folders paired into stereo views, and observations@1 for the calibration.
//!
//! Corner finding and grid linking come from the `calib-targets` crate (ChESS corners,
//! robust on strongly curved fish-eye boards); this module adds what it lacks: the board
//! size check, the labelling ([`grid`]), a sub-pixel refinement ([`subpix`]) and the
//! folder/pairing/error handling ([`folders`]).

pub mod aprilgrid;
pub mod board;
pub mod charuco;
pub mod folders;
pub mod grid;
mod grow;
pub mod overlay;
pub mod printable;
mod quad;
pub mod subpix;

pub use board::{AprilGrid, Board, Markers, Pattern};
pub use folders::{detect_folders, pair_folders, DetectedView, FolderDetection, ImagePair};
pub use grid::{label_corners, GridCorner, LabelError};

use calib_targets::chessboard::{self, ChessboardParams};
use calib_targets::detect as ct;
use glam::DVec2;
use image::GrayImage;

/// Which sub-pixel positions to report.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Refinement {
    /// calib-targets' own ChESS positions.
    Detector,
    /// [`subpix::refine`] started from them (the default: closer to the truth on rendered
    /// fish-eye boards, see tests/detect.rs).
    #[default]
    Saddle,
}

/// Detection settings.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DetectOptions {
    pub refinement: Refinement,
}

/// The labelled inner corners found in one image: `(point_index, pixel)` sorted by index.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardCorners {
    pub corners: Vec<(usize, DVec2)>,
    /// Per corner, its σ in px per coordinate ([`subpix::corner_sigma`]) where the sub-pixel
    /// refinement gave one; `None` where it did not (its detector position is kept then).
    pub sigma: Vec<Option<f64>>,
    /// Mean spacing of neighbouring corners (px), from the detector (0 for ChArUco boards,
    /// whose corners come from several grids and the growing step).
    pub cell_size: f64,
}

impl BoardCorners {
    /// The corners as observations@1 entries (each with its σ where it has one).
    pub fn observations(&self) -> Vec<crate::calib::Observation> {
        self.corners
            .iter()
            .zip(&self.sigma)
            .map(|(&(point, pixel), &sigma)| crate::calib::Observation { point, pixel, sigma })
            .collect()
    }
}

/// Why no board was taken from an image.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Miss {
    NotFound,
    Label(LabelError),
    /// Chessboard corners were linked, but too few markers agree on where they lie on the
    /// ChArUco board.
    Markers,
    /// Corners were found, but no tag of the AprilGrid could be read.
    Tags,
}

impl std::fmt::Display for Miss {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Miss::NotFound => write!(f, "no board found"),
            Miss::Label(e) => e.fmt(f),
            Miss::Tags => write!(
                f,
                "corners found, but no tag of the grid could be read (is it the grid given: tag36h11 with a 2-bit border?)"
            ),
            Miss::Markers => write!(
                f,
                "squares found, but fewer than two of their markers could be read and agree (is it the board and dictionary given?)"
            ),
        }
    }
}

/// Find the board's inner corners in a gray image.
///
/// The corner cloud is computed once; the grid is linked with calib-targets' default
/// parameters first and, only when that grid cannot be labelled as the whole board, with its
/// tighter and looser angular tolerances and with no corner-strength floor (low-contrast or
/// defocused boards): the first grid that labels as the whole board wins.
pub fn detect_board(gray: &GrayImage, board: &Board, options: &DetectOptions) -> Result<BoardCorners, Miss> {
    if gray.width() < 16 || gray.height() < 16 {
        return Err(Miss::NotFound);
    }
    if board.labels_parts() {
        // ChESS on the image upscaled 2×: its ring (radius 5) must fit into the thin white
        // rim a marker leaves of its square (the gap and the 2-bit border of an AprilGrid),
        // and at 1× it reads the marker's bits instead.
        let config = ct::default_chess_config().with_upscale(chess_corners::UpscaleConfig::Fixed(2));
        let frame = chessboard::detect_corner_frame(&ct::gray_view(gray), &config);
        let mut corners = match board.aprilgrid() {
            Some(_) => aprilgrid::label_aprilgrid(gray, &frame.corners, board)?,
            None => charuco::label_charuco(gray, &frame.corners, board)?,
        };
        if options.refinement == Refinement::Saddle {
            // a corner the saddle cannot be found at (cut by the image circle or the frame,
            // a marker's bit taken for it) is left out rather than kept where ChESS put it
            let (refined, sigmas) = subpix::refine_all(gray, &mut corners, board);
            let mut ok = refined.iter();
            corners.retain(|_| *ok.next().unwrap_or(&false));
            let sigma = sigmas.into_iter().zip(&refined).filter(|(_, ok)| **ok).map(|(s, _)| s).collect();
            return Ok(BoardCorners { corners, sigma, cell_size: 0.0 });
        }
        let sigma = vec![None; corners.len()];
        return Ok(BoardCorners { corners, sigma, cell_size: 0.0 });
    }
    let frame = chessboard::detect_corner_frame(&ct::gray_view(gray), &ct::default_chess_config());
    let mut configs = ChessboardParams::sweep_default();
    let mut weak = ChessboardParams::default();
    weak.min_corner_strength = 0.0;
    configs.push(weak);
    let mut first_miss = None;
    for params in configs {
        let Ok(detector) = chessboard::ChessboardDetector::new(params) else { continue };
        let Some(found) = detector.detect(&frame.corners) else {
            first_miss.get_or_insert(Miss::NotFound);
            continue;
        };
        let raw: Vec<GridCorner> = found
            .corners
            .iter()
            .filter(|c| c.position.x.is_finite() && c.position.y.is_finite())
            .map(|c| GridCorner {
                u: c.grid.u,
                v: c.grid.v,
                pixel: DVec2::new(c.position.x as f64, c.position.y as f64),
            })
            .collect();
        match label_corners(&raw, board, |p| mean_around(gray, p, 1)) {
            Ok(mut corners) => {
                let sigma = match options.refinement {
                    Refinement::Saddle => subpix::refine_all(gray, &mut corners, board).1,
                    Refinement::Detector => vec![None; corners.len()],
                };
                let cell_size = found.cell_size.map(f64::from).unwrap_or(0.0);
                return Ok(BoardCorners { corners, sigma, cell_size });
            }
            Err(e) => {
                // a labelling reason says more than "not found"
                if !matches!(first_miss, Some(Miss::Label(_))) {
                    first_miss = Some(Miss::Label(e));
                }
            }
        }
    }
    Err(first_miss.unwrap_or(Miss::NotFound))
}

/// Mean grey value in the (2r+1)² pixels around `p`; None outside the image.
pub fn mean_around(gray: &GrayImage, p: DVec2, r: i64) -> Option<f64> {
    let (x, y) = (p.x.round() as i64, p.y.round() as i64);
    let (w, h) = (gray.width() as i64, gray.height() as i64);
    if x - r < 0 || y - r < 0 || x + r >= w || y + r >= h {
        return None;
    }
    let mut s = 0.0;
    for yy in y - r..=y + r {
        for xx in x - r..=x + r {
            s += gray.get_pixel(xx as u32, yy as u32).0[0] as f64;
        }
    }
    Some(s / ((2 * r + 1) * (2 * r + 1)) as f64)
}
