//! The calibration board: a plain chessboard given by its inner corners.

use crate::error::{Error, Result};
use glam::DVec3;
use std::fmt;
use std::str::FromStr;

/// A chessboard with `cols × rows` inner corners at `square` spacing (target units, mm).
///
/// Point `i * cols + j` is the inner corner at column `j` (along the `cols` direction, fastest)
/// and row `i`, at (j·square, i·square, 0), as OpenCV orders `findChessboardCorners`.
/// Point 0 is the inner corner whose cell (j, i) = (0, 0) is black, so the labelling is
/// unique when `cols + rows` is odd (the board then looks different turned by 180°).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Board {
    pub cols: usize,
    pub rows: usize,
    /// Side of one square in the target units (mm).
    pub square: f64,
}

impl Board {
    pub fn new(cols: usize, rows: usize, square: f64) -> Result<Board> {
        let bad = |m: String| Error::InvalidArgument { name: "board".into(), message: m };
        if cols < 3 || rows < 3 {
            return Err(bad(format!("{cols}x{rows} inner corners: at least 3x3 are needed")));
        }
        if cols * rows > 100_000 {
            return Err(bad(format!("{cols}x{rows} inner corners is more than any detector can label")));
        }
        if !(square.is_finite() && square > 0.0) {
            return Err(bad(format!("square size {square} must be a positive number")));
        }
        Ok(Board { cols, rows, square })
    }

    /// Number of inner corners.
    pub fn len(&self) -> usize {
        self.cols * self.rows
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The target points of observations@1, in point-index order.
    pub fn points(&self) -> Vec<DVec3> {
        (0..self.rows)
            .flat_map(|i| (0..self.cols).map(move |j| DVec3::new(j as f64 * self.square, i as f64 * self.square, 0.0)))
            .collect()
    }

    /// Whether the labelling is unique from the colours alone (`cols + rows` odd and the
    /// board not square).
    pub fn orientation_from_colour(&self) -> bool {
        (self.cols + self.rows) % 2 == 1
    }
}

impl fmt::Display for Board {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "chessboard:{}x{}:{}", self.cols, self.rows, self.square)
    }
}

/// `chessboard:COLSxROWS:SQUARE`, SQUARE in mm or with a unit suffix (`mm`, `cm`, `m`),
/// e.g. `chessboard:9x6:24.23` or `chessboard:9x6:0.02423m`.
impl FromStr for Board {
    type Err = Error;

    fn from_str(s: &str) -> Result<Board> {
        let bad = |m: &str| {
            Error::InvalidArgument {
            name: "board".into(),
            message: format!("`{s}`: {m} (expected chessboard:COLSxROWS:SQUARE, e.g. chessboard:9x6:24.23 for 9×6 inner corners of 24.23 mm)"),
        }
        };
        let parts: Vec<&str> = s.trim().split(':').collect();
        if parts.len() != 3 {
            return Err(bad("three fields separated by `:` are needed"));
        }
        if !parts[0].eq_ignore_ascii_case("chessboard") {
            return Err(bad(&format!("unknown board kind `{}`; only `chessboard` is supported", parts[0])));
        }
        let (c, r) = parts[1]
            .to_ascii_lowercase()
            .split_once('x')
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .ok_or_else(|| bad("the size must be COLSxROWS"))?;
        let cols: usize = c.trim().parse().map_err(|_| bad("COLS is not a whole number"))?;
        let rows: usize = r.trim().parse().map_err(|_| bad("ROWS is not a whole number"))?;
        let sq = parts[2].trim().to_ascii_lowercase();
        let (num, scale) = if let Some(n) = sq.strip_suffix("mm") {
            (n, 1.0)
        } else if let Some(n) = sq.strip_suffix("cm") {
            (n, 10.0)
        } else if let Some(n) = sq.strip_suffix('m') {
            (n, 1000.0)
        } else {
            (sq.as_str(), 1.0)
        };
        let square: f64 = num.trim().parse().map_err(|_| bad("SQUARE is not a number"))?;
        Board::new(cols, rows, square * scale).map_err(|e| match e {
            Error::InvalidArgument { message, .. } => bad(&message),
            other => other,
        })
    }
}
