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
use super::subpix::sample;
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

/// The projective map of the unit square onto a quadrilateral: (0, 0), (1, 0), (1, 1),
/// (0, 1) → q[0..4] (Heckbert's closed form).
#[derive(Debug, Clone, Copy)]
struct SquareToQuad {
    a: f64,
    b: f64,
    c: f64,
    d: f64,
    e: f64,
    f: f64,
    g: f64,
    h: f64,
}

impl SquareToQuad {
    fn new(q: [DVec2; 4]) -> Option<SquareToQuad> {
        let (d1, d2, d3) = (q[1] - q[2], q[3] - q[2], q[0] - q[1] + q[2] - q[3]);
        let den = d1.perp_dot(d2);
        if den.abs() < 1e-12 {
            return None;
        }
        let g = d3.perp_dot(d2) / den;
        let h = d1.perp_dot(d3) / den;
        Some(SquareToQuad {
            a: q[1].x - q[0].x + g * q[1].x,
            b: q[3].x - q[0].x + h * q[3].x,
            c: q[0].x,
            d: q[1].y - q[0].y + g * q[1].y,
            e: q[3].y - q[0].y + h * q[3].y,
            f: q[0].y,
            g,
            h,
        })
    }

    fn apply(&self, u: f64, v: f64) -> DVec2 {
        let w = self.g * u + self.h * v + 1.0;
        DVec2::new((self.a * u + self.b * v + self.c) / w, (self.d * u + self.e * v + self.f) / w)
    }
}

/// Read the marker of one grid cell (its corners TL, TR, BR, BL in the image): each of the
/// (n + 2)² marker cells is the mean of 3 × 3 bilinear samples over its middle half, the
/// threshold halfway between the marker's black border and the square's white rim; the
/// border must read black. None when the cell holds no readable marker.
fn read_marker(gray: &GrayImage, quad: [DVec2; 4], rel: f64, bits: usize, matcher: &Matcher) -> Option<Match> {
    let map = SquareToQuad::new(quad)?;
    let cells = bits + 2;
    let offset = 0.5 * (1.0 - rel);
    let at = |u: f64, v: f64| sample(gray, map.apply(u, v));
    let mut values = vec![0.0; cells * cells];
    for cy in 0..cells {
        for cx in 0..cells {
            let mut sum = 0.0;
            for sy in [-1.0, 0.0, 1.0] {
                for sx in [-1.0, 0.0, 1.0] {
                    let mx = (cx as f64 + 0.5 + 0.25 * sx) / cells as f64;
                    let my = (cy as f64 + 0.5 + 0.25 * sy) / cells as f64;
                    sum += at(offset + rel * mx, offset + rel * my)?;
                }
            }
            values[cy * cells + cx] = sum / 9.0;
        }
    }
    let is_border = |k: usize| {
        let (cx, cy) = (k % cells, k / cells);
        cx == 0 || cy == 0 || cx == cells - 1 || cy == cells - 1
    };
    let border: Vec<f64> = (0..values.len()).filter(|&k| is_border(k)).map(|k| values[k]).collect();
    let black = border.iter().sum::<f64>() / border.len() as f64;
    // the white rim between the marker and the square's edges, sampled at its middle
    let m = 0.5 * offset;
    let mut rim = Vec::new();
    for t in [0.2, 0.35, 0.5, 0.65, 0.8] {
        for (u, v) in [(t, m), (t, 1.0 - m), (m, t), (1.0 - m, t)] {
            rim.push(at(u, v)?);
        }
    }
    let white = rim.iter().sum::<f64>() / rim.len() as f64;
    if white - black < 20.0 {
        return None;
    }
    let threshold = 0.5 * (white + black);
    let black_border = border.iter().filter(|v| **v < threshold).count();
    if black_border * 10 < border.len() * 9 {
        return None;
    }
    let mut code = 0u64;
    for y in 0..bits {
        for x in 0..bits {
            if values[(y + 1) * cells + x + 1] < threshold {
                code |= 1 << (y * bits + x);
            }
        }
    }
    matcher.match_code(code)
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
    let Some(markers) = &board.markers else { return Err(Miss::NotFound) };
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
    let candidates: Vec<DVec2> = corners
        .iter()
        .filter(|c| c.position.x.is_finite() && c.position.y.is_finite())
        .map(|c| DVec2::new(c.position.x as f64, c.position.y as f64))
        .collect();
    Ok(grow(best, &candidates, board))
}

/// Where corner (j, i) should be, from its labelled neighbours: the parallelogram of three
/// labelled corners around it where there is one (exact for a projective image of a square,
/// and the lens bends it little over one square), else the straight continuation of a row
/// or column; with the local square size.
fn predict(labelled: &HashMap<(i32, i32), DVec2>, (j, i): (i32, i32)) -> Option<(DVec2, f64)> {
    let at = |dj: i32, di: i32| labelled.get(&(j + dj, i + di)).copied();
    let (mut sum, mut n, mut spacing) = (DVec2::ZERO, 0.0, f64::INFINITY);
    for (dj, di) in [(1, 1), (1, -1), (-1, 1), (-1, -1)] {
        if let (Some(a), Some(b), Some(c)) = (at(dj, 0), at(0, di), at(dj, di)) {
            sum += a + b - c;
            n += 1.0;
            spacing = spacing.min((a - c).length()).min((b - c).length());
        }
    }
    if n == 0.0 {
        for (dj, di) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
            if let (Some(a), Some(b)) = (at(dj, di), at(2 * dj, 2 * di)) {
                sum += 2.0 * a - b;
                n += 1.0;
                spacing = spacing.min((a - b).length());
            }
        }
    }
    (n > 0.0).then(|| (sum / n, spacing))
}

/// Grow the labelled corners over the board: a missing corner next to labelled ones takes
/// the ChESS corner nearest its prediction within a fifth of a square, in waves until none
/// is added. This joins the pieces the grid linking broke into at the rim or at a cut
/// marker, with the labels the markers gave the rest. Then every corner more than 0.35
/// squares from where its neighbours predict it is dropped.
fn grow(corners: Vec<(usize, DVec2)>, candidates: &[DVec2], board: &Board) -> Vec<(usize, DVec2)> {
    let cols = board.cols as i32;
    let mut labelled: HashMap<(i32, i32), DVec2> =
        corners.iter().map(|&(k, p)| (((k as i32) % cols, (k as i32) / cols), p)).collect();
    let mut used: std::collections::HashSet<(i64, i64)> =
        corners.iter().map(|(_, p)| ((p.x * 16.0) as i64, (p.y * 16.0) as i64)).collect();
    loop {
        let mut added = Vec::new();
        for i in 0..board.rows as i32 {
            for j in 0..cols {
                if labelled.contains_key(&(j, i)) {
                    continue;
                }
                let Some((guess, spacing)) = predict(&labelled, (j, i)) else { continue };
                let nearest = candidates
                    .iter()
                    .map(|c| (c, (*c - guess).length()))
                    .filter(|(_, d)| *d < 0.2 * spacing)
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                if let Some((c, _)) = nearest {
                    if used.insert(((c.x * 16.0) as i64, (c.y * 16.0) as i64)) {
                        added.push(((j, i), *c));
                    }
                }
            }
        }
        if added.is_empty() {
            break;
        }
        labelled.extend(added);
    }
    // the neighbourhood check: a corner far from where its neighbours put it is linked to
    // the wrong place (or its neighbours are); either way its id is not to be trusted
    let doubtful: Vec<(i32, i32)> = labelled
        .keys()
        .copied()
        .filter(|&ji| {
            let mut others = labelled.clone();
            others.remove(&ji);
            predict(&others, ji).is_some_and(|(guess, spacing)| (labelled[&ji] - guess).length() > 0.35 * spacing)
        })
        .collect();
    for ji in doubtful {
        labelled.remove(&ji);
    }
    let mut out: Vec<(usize, DVec2)> = labelled.into_iter().map(|((j, i), p)| ((i * cols + j) as usize, p)).collect();
    out.sort_by_key(|c| c.0);
    out
}
