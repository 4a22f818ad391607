//! Growing labelled corners over the board: a missing corner next to labelled ones takes the
//! detector corner nearest to where its neighbours put it. Shared by the ChArUco and the
//! AprilGrid labelling, which both label pieces of the board from markers or tags and then
//! reach the corners the markers cannot (cut by the image circle, too small to decode).

use super::board::Board;
use calib_targets::ChessCorner;
use glam::DVec2;
use std::collections::HashMap;

/// The detector corners' positions (those with finite coordinates): what [`grow`] may take.
pub(super) fn positions(corners: &[ChessCorner]) -> Vec<DVec2> {
    corners
        .iter()
        .filter(|c| c.position.x.is_finite() && c.position.y.is_finite())
        .map(|c| DVec2::new(c.position.x as f64, c.position.y as f64))
        .collect()
}

/// The board's column and row coordinates (target units): corner (j, i) lies at (x[j], y[i]).
struct Lattice {
    x: Vec<f64>,
    y: Vec<f64>,
    uniform: bool,
}

impl Lattice {
    fn of(board: &Board) -> Lattice {
        let points = board.points();
        let x: Vec<f64> = (0..board.cols).map(|j| points[j].x).collect();
        let y: Vec<f64> = (0..board.rows).map(|i| points[i * board.cols].y).collect();
        Lattice { x, y, uniform: board.aprilgrid().is_none() }
    }

    /// The continuation of the row or column through a (one step from the wanted corner)
    /// and b (two steps): 2a − b on an evenly spaced board, else scaled by the spacings.
    fn continue_from(&self, (j, i): (i32, i32), (dj, di): (i32, i32), a: DVec2, b: DVec2) -> DVec2 {
        if self.uniform {
            return 2.0 * a - b;
        }
        let coord = |k: i32, v: &[f64]| v[k as usize];
        let ratio = if dj != 0 {
            (coord(j, &self.x) - coord(j + dj, &self.x)) / (coord(j + dj, &self.x) - coord(j + 2 * dj, &self.x))
        } else {
            (coord(i, &self.y) - coord(i + di, &self.y)) / (coord(i + di, &self.y) - coord(i + 2 * di, &self.y))
        };
        a + (a - b) * ratio
    }
}

/// Where corner (j, i) should be, from its labelled neighbours: the parallelogram of three
/// labelled corners around it where there is one (exact for a projective image of a square,
/// and the lens bends it little over one square), else the straight continuation of a row
/// or column; with the local square size.
fn predict(labelled: &HashMap<(i32, i32), DVec2>, lattice: &Lattice, (j, i): (i32, i32)) -> Option<(DVec2, f64)> {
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
                sum += lattice.continue_from((j, i), (dj, di), a, b);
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
pub(super) fn grow(corners: Vec<(usize, DVec2)>, candidates: &[DVec2], board: &Board) -> Vec<(usize, DVec2)> {
    let cols = board.cols as i32;
    let lattice = Lattice::of(board);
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
                let Some((guess, spacing)) = predict(&labelled, &lattice, (j, i)) else { continue };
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
            predict(&others, &lattice, ji)
                .is_some_and(|(guess, spacing)| (labelled[&ji] - guess).length() > 0.35 * spacing)
        })
        .collect();
    for ji in doubtful {
        labelled.remove(&ji);
    }
    let mut out: Vec<(usize, DVec2)> = labelled.into_iter().map(|((j, i), p)| ((i * cols + j) as usize, p)).collect();
    out.sort_by_key(|c| c.0);
    out
}
