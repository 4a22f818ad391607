//! From a detector's relative grid labels to board point indices.
//!
//! Chessboard detectors label the corners they link into a grid from an arbitrary origin
//! (calib-targets starts at the visual top-left): the same board comes back as 9×6 or 6×9,
//! turned by 90° or 180°, and sometimes one column too wide where a false corner on the
//! board's outer edge joined the grid. This module trims such lines, fixes the handedness,
//! takes the turn that fits the board, and decides between a turn and its 180° twin by the
//! colours of the cells (cell (0, 0) is black, see [`Board`]), so that `point_index`
//! means the same physical corner in both cameras and in every view.

use super::board::Board;
use glam::DVec2;
use std::collections::HashMap;

/// A detected corner with the detector's grid label.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridCorner {
    pub u: i32,
    pub v: i32,
    pub pixel: DVec2,
}

/// Why a detected grid cannot be labelled.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LabelError {
    /// Fewer rows or columns than the board: the offset of a plain chessboard is ambiguous.
    Partial { found: (usize, usize) },
    /// More rows or columns than the board even after trimming sparse outer lines.
    TooLarge { found: (usize, usize) },
    /// The colours of the cells do not tell the board's 180° turn apart.
    Orientation,
    /// Too few corners.
    TooFew { found: usize },
}

impl std::fmt::Display for LabelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LabelError::Partial { found: (w, h) } => {
                write!(f, "partial board: a {w}×{h} grid of corners, which a plain chessboard cannot place")
            }
            LabelError::TooLarge { found: (w, h) } => write!(f, "a {w}×{h} grid of corners is larger than the board"),
            LabelError::Orientation => {
                write!(f, "the colours of the squares do not tell which way the board is turned")
            }
            LabelError::TooFew { found } => write!(f, "only {found} corners linked into a grid"),
        }
    }
}

/// A rotation of the label grid by a multiple of 90°, then a shift: (u, v) → (j, i).
#[derive(Debug, Clone, Copy)]
struct Turn {
    quarter: u8,
    w: i32,
    h: i32,
}

impl Turn {
    /// Board (j, i) of label (u, v) in a `w × h` label grid starting at (0, 0).
    fn apply(&self, u: i32, v: i32) -> (i32, i32) {
        match self.quarter % 4 {
            0 => (u, v),
            1 => (v, self.w - 1 - u),
            2 => (self.w - 1 - u, self.h - 1 - v),
            _ => (self.h - 1 - v, u),
        }
    }

    /// Size of the turned grid (columns, rows).
    fn size(&self) -> (i32, i32) {
        if self.quarter.is_multiple_of(2) {
            (self.w, self.h)
        } else {
            (self.h, self.w)
        }
    }
}

/// Label the corners: `(point_index, pixel)` sorted by index. `cell_value` returns the mean
/// grey value of the image near a point (None outside the image).
pub fn label_corners(
    corners: &[GridCorner],
    board: &Board,
    cell_value: impl Fn(DVec2) -> Option<f64>,
) -> Result<Vec<(usize, DVec2)>, LabelError> {
    if corners.len() < 6 {
        return Err(LabelError::TooFew { found: corners.len() });
    }
    let mut grid: HashMap<(i32, i32), DVec2> = corners.iter().map(|c| ((c.u, c.v), c.pixel)).collect();
    // Handedness: the board seen from its printed side has its columns then rows turning
    // like the image's x then y. A detector that labels the other way round is transposed.
    if handedness(&grid) < 0.0 {
        grid = grid.into_iter().map(|((u, v), p)| ((v, u), p)).collect();
    }
    let (cols, rows) = (board.cols as i32, board.rows as i32);
    let fits = |w: i32, h: i32| (w == cols && h == rows) || (w == rows && h == cols);
    loop {
        let (u0, v0, w, h) = extent(&grid);
        if fits(w, h) || (w <= cols.max(rows) && h <= cols.max(rows) && w * h <= cols * rows) {
            break;
        }
        // Drop the sparsest outer line if it is sparse (a false corner or two on the edge).
        let lines = [(true, u0), (true, u0 + w - 1), (false, v0), (false, v0 + h - 1)];
        let count =
            |(is_col, k): (bool, i32)| grid.keys().filter(|(u, v)| if is_col { *u == k } else { *v == k }).count();
        let best = lines
            .iter()
            .copied()
            .filter(|&(is_col, _)| if is_col { w > cols.min(rows) } else { h > cols.min(rows) })
            .min_by_key(|&l| count(l));
        match best {
            Some(l) if count(l) as i32 <= (if l.0 { h } else { w } / 3).max(2) => {
                grid.retain(|(u, v), _| if l.0 { *u != l.1 } else { *v != l.1 });
            }
            _ => return Err(LabelError::TooLarge { found: (w as usize, h as usize) }),
        }
    }
    let (u0, v0, w, h) = extent(&grid);
    if !fits(w, h) {
        return Err(LabelError::Partial { found: (w as usize, h as usize) });
    }
    let shifted: Vec<((i32, i32), DVec2)> = grid.iter().map(|(&(u, v), &p)| ((u - u0, v - v0), p)).collect();
    let candidates: Vec<Turn> =
        (0..4u8).map(|q| Turn { quarter: q, w, h }).filter(|t| t.size() == (cols, rows)).collect();
    // Colour score of each candidate: mean grey of the cells that should be black minus that
    // of the cells that should be white (negative for the right labelling).
    let labelled =
        |t: &Turn| -> HashMap<(i32, i32), DVec2> { shifted.iter().map(|&((u, v), p)| (t.apply(u, v), p)).collect() };
    let scores: Vec<Option<f64>> = candidates.iter().map(|t| colour_score(&labelled(t), board, &cell_value)).collect();
    let chosen = if board.orientation_from_colour() && board.cols != board.rows {
        let best = (0..candidates.len()).filter_map(|k| scores[k].map(|s| (k, s))).min_by(|a, b| a.1.total_cmp(&b.1));
        match best {
            Some((k, s)) if s < 0.0 => k,
            _ => return Err(LabelError::Orientation),
        }
    } else {
        // No colour cue: the turn whose columns run most along +x in the image (a stereo
        // pair's two cameras see the board turned alike).
        (0..candidates.len())
            .max_by(|&a, &b| {
                column_direction(&labelled(&candidates[a])).total_cmp(&column_direction(&labelled(&candidates[b])))
            })
            .expect("at least one turn fits")
    };
    let mut out: Vec<(usize, DVec2)> =
        labelled(&candidates[chosen]).into_iter().map(|((j, i), p)| ((i * cols + j) as usize, p)).collect();
    out.sort_by_key(|o| o.0);
    Ok(out)
}

/// (min u, min v, width, height) of the labels.
fn extent(grid: &HashMap<(i32, i32), DVec2>) -> (i32, i32, i32, i32) {
    let (mut u0, mut v0, mut u1, mut v1) = (i32::MAX, i32::MAX, i32::MIN, i32::MIN);
    for &(u, v) in grid.keys() {
        (u0, v0, u1, v1) = (u0.min(u), v0.min(v), u1.max(u), v1.max(v));
    }
    (u0, v0, u1 - u0 + 1, v1 - v0 + 1)
}

/// Sum over labelled cells of cross(p(u+1, v) − p(u, v), p(u, v+1) − p(u, v)): positive when
/// the labels turn like the image axes.
pub(crate) fn handedness(grid: &HashMap<(i32, i32), DVec2>) -> f64 {
    let mut s = 0.0;
    for (&(u, v), &p) in grid {
        if let (Some(a), Some(b)) = (grid.get(&(u + 1, v)), grid.get(&(u, v + 1))) {
            s += (*a - p).perp_dot(*b - p).signum();
        }
    }
    s
}

/// Mean grey of the should-be-black cells minus the should-be-white ones, over the cells
/// whose four corners are all present.
fn colour_score(
    grid: &HashMap<(i32, i32), DVec2>,
    board: &Board,
    cell_value: &impl Fn(DVec2) -> Option<f64>,
) -> Option<f64> {
    let (mut sum, mut n) = ([0.0f64; 2], [0usize; 2]);
    for i in 0..board.rows as i32 - 1 {
        for j in 0..board.cols as i32 - 1 {
            let c = [(j, i), (j + 1, i), (j, i + 1), (j + 1, i + 1)].map(|k| grid.get(&k).copied());
            let [Some(a), Some(b), Some(c), Some(d)] = c else { continue };
            if let Some(g) = cell_value((a + b + c + d) * 0.25) {
                let parity = ((i + j) % 2) as usize;
                sum[parity] += g;
                n[parity] += 1;
            }
        }
    }
    (n[0] > 0 && n[1] > 0).then(|| sum[0] / n[0] as f64 - sum[1] / n[1] as f64)
}

/// Mean x component of the unit image direction from corner (j, i) to (j + 1, i).
fn column_direction(grid: &HashMap<(i32, i32), DVec2>) -> f64 {
    let (mut s, mut n) = (0.0, 0);
    for (&(j, i), &p) in grid {
        if let Some(q) = grid.get(&(j + 1, i)) {
            s += (*q - p).normalize_or_zero().x;
            n += 1;
        }
    }
    if n == 0 {
        0.0
    } else {
        s / n as f64
    }
}
