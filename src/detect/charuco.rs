//! ChArUco boards through fish-eye lenses: any part of the board is placed by its markers.
//!
//! OpenCV's ChArUco detector finds the markers first and interpolates corners with a
//! homography between them, which ignores the lens: on a strongly curved rim the
//! homography is wrong by pixels and the markers are too small to decode. Here the order is
//! the other way round: the chessboard corners are linked into grids first (calib-targets'
//! ChESS corners and topological grid, which follow the curvature because they only ever
//! look one square ahead), then each grid cell's marker is decoded on that cell alone —
//! a homography over one square, where the lens is close to projective — and the markers
//! vote for one placement of the whole grid on the board (a turn and a shift). Every corner
//! of the grid is then labelled, also at the rim where no marker can be read any more.
//!
//! The placed corners then grow over the board one square at a time (each missing corner
//! takes the ChESS corner nearest to where three labelled neighbours put it), which joins the
//! pieces the grid linking broke into at the rim and labels corners whose markers are too
//! small or cut. ChESS runs on the image upscaled 2× (see [`super::detect_board`]).
//!
//! A wrong id is worse than a missing corner, so: a grid needs two markers that agree on its
//! placement and three times as many agreeing as disagreeing ones; the corners of a cell
//! whose marker disagrees are dropped; corners that would fall outside the board, ids that
//! two grids both claim, and corners far from where their neighbours put them are dropped
//! too; the sub-pixel step then drops corners it cannot refine or that are not
//! point-symmetric (see [`super::subpix::asymmetry`]).

use super::board::{Board, Markers};
use super::grid::handedness;
use super::quad::{read_code, CodeLayout};
use super::Miss;
use calib_targets::aruco::{Match, Matcher};
use calib_targets::chessboard::{ChessboardDetection, ChessboardDetector, ChessboardParams};
use calib_targets::ChessCorner;
use glam::DVec2;
use image::GrayImage;
use std::collections::HashMap;

/// The smallest marker cell (one bit of the code) that is worth decoding, in pixels.
const MIN_BIT_PX: f64 = 1.0;

/// The grid → board placement: (j, i) = turn(u, v) + shift.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct Placement {
    quarter: u8,
    shift: (i32, i32),
}

/// (u, v) turned by `quarter` × 90° (image axes: x right, y down).
fn turn(quarter: u8, (u, v): (i32, i32)) -> (i32, i32) {
    match quarter % 4 {
        0 => (u, v),
        1 => (-v, u),
        2 => (-u, -v),
        _ => (v, -u),
    }
}

impl Placement {
    fn apply(&self, uv: (i32, i32)) -> (i32, i32) {
        let (a, b) = turn(self.quarter, uv);
        (a + self.shift.0, b + self.shift.1)
    }

    /// The placement that puts grid cell (u, v) (corners (u, v)…(u + 1, v + 1)) on board
    /// square (sx, sy), whose inner corners are (sx − 1, sy − 1)…(sx, sy).
    fn of_cell(quarter: u8, (u, v): (i32, i32), (sx, sy): (usize, usize)) -> Placement {
        let corners = [(u, v), (u + 1, v), (u, v + 1), (u + 1, v + 1)].map(|c| turn(quarter, c));
        let min_j = corners.iter().map(|c| c.0).min().expect("four corners");
        let min_i = corners.iter().map(|c| c.1).min().expect("four corners");
        Placement { quarter, shift: (sx as i32 - 1 - min_j, sy as i32 - 1 - min_i) }
    }
}

/// The grid's turn from a decoded marker's rotation: the matcher reports `observed ==
/// rotate(code, r)` with rotate(code, 1)(x, y) = code(y, n − 1 − x), i.e. board axes
/// (X, Y) = (v, −u) for r = 1; that is turn 3 (checked on rendered boards in the tests).
fn quarter_of_rotation(rotation: u8) -> u8 {
    (4 - rotation % 4) % 4
}

/// Read the marker of one grid cell (its corners TL, TR, BR, BL in the image), centred in the
/// square at `rel` of its side, one black border cell around its bits; the white reference
/// is the rim between the marker and the square's edges, sampled at its middle.
fn read_marker(gray: &GrayImage, quad: [DVec2; 4], rel: f64, bits: usize, matcher: &Matcher) -> Option<Match> {
    let offset = 0.5 * (1.0 - rel);
    let m = 0.5 * offset;
    let mut rim = Vec::new();
    for t in [0.2, 0.35, 0.5, 0.65, 0.8] {
        rim.extend([(t, m), (t, 1.0 - m), (m, t), (1.0 - m, t)]);
    }
    let layout = CodeLayout { offset, extent: rel, bits, border: 1 };
    matcher.match_code(read_code(gray, quad, &layout, &rim, rim.len())?)
}

/// Place one linked grid on the board: `(point_index, pixel)` of its labelled corners, or
/// None when the markers do not place it safely.
fn place_grid(
    gray: &GrayImage,
    found: &ChessboardDetection,
    board: &Board,
    markers: &Markers,
    matcher: &Matcher,
) -> Option<Vec<(usize, DVec2)>> {
    let mut grid: HashMap<(i32, i32), DVec2> = found
        .corners
        .iter()
        .filter(|c| c.position.x.is_finite() && c.position.y.is_finite())
        .map(|c| ((c.grid.u, c.grid.v), DVec2::new(c.position.x as f64, c.position.y as f64)))
        .collect();
    if grid.len() < 4 {
        return None;
    }
    if handedness(&grid) < 0.0 {
        grid = grid.into_iter().map(|((u, v), p)| ((v, u), p)).collect();
    }
    let bits = markers.dictionary.marker_size();
    let rel = markers.size / board.square;
    // every complete cell's marker, with the placement it votes for
    let mut votes: Vec<((i32, i32), Placement)> = Vec::new();
    for (&(u, v), &tl) in &grid {
        let (Some(&tr), Some(&br), Some(&bl)) =
            (grid.get(&(u + 1, v)), grid.get(&(u + 1, v + 1)), grid.get(&(u, v + 1)))
        else {
            continue;
        };
        let side = 0.25 * ((tr - tl).length() + (br - tr).length() + (bl - br).length() + (tl - bl).length());
        if side * rel / (bits + 2) as f64 >= MIN_BIT_PX {
            if let Some(m) = read_marker(gray, [tl, tr, br, bl], rel, bits, matcher) {
                if let Some(square) = board.marker_square(m.id as usize) {
                    votes.push(((u, v), Placement::of_cell(quarter_of_rotation(m.rotation), (u, v), square)));
                }
            }
        }
    }
    let mut tally: HashMap<Placement, usize> = HashMap::new();
    for (_, p) in &votes {
        *tally.entry(*p).or_default() += 1;
    }
    let (&best, &agreeing) = tally.iter().max_by_key(|(p, n)| (**n, p.quarter, p.shift))?;
    let disagreeing = votes.len() - agreeing;
    // two agreeing markers at least, and three times as many as the others
    if agreeing < 2 || agreeing < 3 * disagreeing {
        return None;
    }
    let mut doubtful: std::collections::HashSet<(i32, i32)> = std::collections::HashSet::new();
    for ((u, v), p) in &votes {
        if *p != best {
            doubtful.extend([(*u, *v), (u + 1, *v), (*u, v + 1), (u + 1, v + 1)]);
        }
    }
    let (cols, rows) = (board.cols as i32, board.rows as i32);
    let mut corners = Vec::with_capacity(grid.len());
    let mut outside = 0;
    for (&uv, &p) in &grid {
        if doubtful.contains(&uv) {
            continue;
        }
        let (j, i) = best.apply(uv);
        if (0..cols).contains(&j) && (0..rows).contains(&i) {
            corners.push(((i * cols + j) as usize, p));
        } else {
            outside += 1;
        }
    }
    // a grid that reaches far past the board is linked wrongly somewhere
    if outside > 2 + grid.len() / 10 {
        return None;
    }
    Some(corners)
}

/// Label the ChArUco corners of an image from its ChESS corner cloud: `(point_index,
/// pixel)` sorted by index, before the sub-pixel refinement. The grids are linked with
/// calib-targets' parameter sweep; the sweep's set that labels the most corners wins.
pub fn label_charuco(gray: &GrayImage, corners: &[ChessCorner], board: &Board) -> Result<Vec<(usize, DVec2)>, Miss> {
    let Some(markers) = board.markers() else { return Err(Miss::NotFound) };
    let max_hamming = markers.dictionary.max_correction_bits().min(2);
    let matcher = Matcher::new(markers.dictionary, max_hamming);
    let mut configs = ChessboardParams::sweep_default();
    let mut weak = ChessboardParams::default();
    weak.min_corner_strength = 0.0;
    configs.push(weak);
    let mut best: Vec<(usize, DVec2)> = Vec::new();
    let mut any_grid = false;
    for params in configs {
        let Ok(detector) = ChessboardDetector::new(params) else { continue };
        let grids = detector.detect_all(corners);
        any_grid |= !grids.is_empty();
        let placed: Vec<Vec<(usize, DVec2)>> =
            grids.iter().filter_map(|g| place_grid(gray, g, board, markers, &matcher)).collect();
        // ids claimed by two grids are dropped from both
        let mut count: HashMap<usize, usize> = HashMap::new();
        for g in &placed {
            for (k, _) in g {
                *count.entry(*k).or_default() += 1;
            }
        }
        let mut labelled: Vec<(usize, DVec2)> =
            placed.iter().flatten().copied().filter(|(k, _)| count[k] == 1).collect();
        if labelled.len() > best.len() {
            labelled.sort_by_key(|c| c.0);
            best = labelled;
        }
    }
    if best.len() < 4 {
        return Err(if any_grid { Miss::Markers } else { Miss::NotFound });
    }
    Ok(super::grow::grow(best, &super::grow::positions(corners), board))
}
