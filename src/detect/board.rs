//! The calibration board: a plain chessboard given by its inner corners, or a ChArUco board
//! (a chessboard with an ArUco marker in every white square, OpenCV ≥ 4.6 layout) given by
//! its squares.

use crate::error::{Error, Result};
use calib_targets::aruco::Dictionary;
use glam::DVec3;
use std::fmt;
use std::str::FromStr;

/// The markers of a ChArUco board.
#[derive(Debug, Clone, Copy)]
pub struct Markers {
    /// Side of one marker (its black border included), target units (mm).
    pub size: f64,
    /// The ArUco dictionary the markers come from; marker `k` is the `k`-th white square in
    /// row-major order (OpenCV's `CharucoBoard` since 4.6).
    pub dictionary: Dictionary,
}

impl PartialEq for Markers {
    fn eq(&self, other: &Markers) -> bool {
        self.size == other.size && self.dictionary.name() == other.dictionary.name()
    }
}

/// A board with `cols × rows` inner corners at `square` spacing (target units, mm).
///
/// Point `i * cols + j` is the inner corner at column `j` (along the `cols` direction, fastest)
/// and row `i`, as OpenCV orders `findChessboardCorners` and numbers ChArUco corners. The
/// cell whose top-left corner is inner corner (0, 0) is black, so the labelling of a plain
/// chessboard is unique when `cols + rows` is odd (the board then looks different turned by
/// 180°); a ChArUco board's markers label any part of it.
///
/// Target points: a plain chessboard's inner corner (j, i) lies at (j·square, i·square, 0);
/// a ChArUco board's at ((j + 1)·square, (i + 1)·square, 0), from the board's outer corner,
/// as OpenCV's `CharucoBoard::getChessboardCorners()` has them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Board {
    pub cols: usize,
    pub rows: usize,
    /// Side of one square in the target units (mm).
    pub square: f64,
    /// `Some` for a ChArUco board.
    pub markers: Option<Markers>,
}

fn invalid(message: String) -> Error {
    Error::InvalidArgument { name: "board".into(), message }
}

/// The dictionary of that OpenCV name (`DICT_4X4_50`, `DICT_APRILTAG_36h11`, …; case and
/// the `DICT_` prefix optional).
pub fn dictionary(name: &str) -> Result<Dictionary> {
    use calib_targets::aruco::builtins::{builtin_dictionary, BUILTIN_DICTIONARY_NAMES};
    let wanted = name.trim();
    let found = BUILTIN_DICTIONARY_NAMES.iter().find(|n| {
        n.eq_ignore_ascii_case(wanted) || n.strip_prefix("DICT_").is_some_and(|s| s.eq_ignore_ascii_case(wanted))
    });
    found.and_then(|n| builtin_dictionary(n)).ok_or_else(|| {
        invalid(format!("unknown marker dictionary `{wanted}`; known: {}", BUILTIN_DICTIONARY_NAMES.join(", ")))
    })
}

impl Board {
    /// Whether (fx, fy) ∈ [0, 1)² of white board square (bx, by) falls on a black cell of its
    /// marker (its border or a 1 bit; bit y·n + x of a code is cell (x, y), black = 1, as OpenCV
    /// draws them), centred in the square as OpenCV's `CharucoBoard::generateImage` puts it.
    pub fn marker_is_black(&self, bx: i64, by: i64, fx: f64, fy: f64) -> bool {
        let Some(m) = &self.markers else { return false };
        let Some(id) = self.marker_id(bx as usize, by as usize) else { return false };
        let rel = m.size / self.square;
        let (mx, my) = ((fx - 0.5) / rel + 0.5, (fy - 0.5) / rel + 0.5);
        if !(0.0..1.0).contains(&mx) || !(0.0..1.0).contains(&my) {
            return false;
        }
        let n = m.dictionary.marker_size();
        let cells = n + 2;
        let (cx, cy) = ((mx * cells as f64) as usize, (my * cells as f64) as usize);
        if cx == 0 || cy == 0 || cx == cells - 1 || cy == cells - 1 {
            return true;
        }
        (m.dictionary.codes()[id] >> ((cy - 1) * n + cx - 1)) & 1 == 1
    }

    /// A plain chessboard of `cols × rows` inner corners.
    pub fn new(cols: usize, rows: usize, square: f64) -> Result<Board> {
        if cols < 3 || rows < 3 {
            return Err(invalid(format!("{cols}x{rows} inner corners: at least 3x3 are needed")));
        }
        Board::checked(cols, rows, square, None)
    }

    /// A ChArUco board of `squares_x × squares_y` squares (OpenCV's `CharucoBoard((SX, SY),
    /// square, marker, dictionary)`), its markers from the dictionary named `dictionary`.
    pub fn charuco(
        squares_x: usize,
        squares_y: usize,
        square: f64,
        marker: f64,
        dictionary_name: &str,
    ) -> Result<Board> {
        if squares_x < 3 || squares_y < 3 {
            return Err(invalid(format!("{squares_x}x{squares_y} squares: at least 3x3 are needed")));
        }
        if !(marker.is_finite() && marker > 0.0 && marker < square) {
            return Err(invalid(format!("marker size {marker} must be positive and smaller than the square {square}")));
        }
        let dictionary = dictionary(dictionary_name)?;
        let needed = squares_x * squares_y / 2;
        if dictionary.codes().len() < needed {
            return Err(invalid(format!(
                "{squares_x}x{squares_y} squares need {needed} markers; {} has {}",
                dictionary.name(),
                dictionary.codes().len()
            )));
        }
        Board::checked(squares_x - 1, squares_y - 1, square, Some(Markers { size: marker, dictionary }))
    }

    fn checked(cols: usize, rows: usize, square: f64, markers: Option<Markers>) -> Result<Board> {
        if cols * rows > 100_000 {
            return Err(invalid(format!("{cols}x{rows} inner corners is more than any detector can label")));
        }
        if !(square.is_finite() && square > 0.0) {
            return Err(invalid(format!("square size {square} must be a positive number")));
        }
        Ok(Board { cols, rows, square, markers })
    }

    /// Number of inner corners.
    pub fn len(&self) -> usize {
        self.cols * self.rows
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Squares along the columns and the rows.
    pub fn squares(&self) -> (usize, usize) {
        (self.cols + 1, self.rows + 1)
    }

    /// Position of inner corner (0, 0) on the board (mm): 0 for a chessboard, one square for
    /// a ChArUco board (whose origin is the board's outer corner, as in OpenCV).
    pub fn origin_offset(&self) -> f64 {
        if self.markers.is_some() {
            self.square
        } else {
            0.0
        }
    }

    /// The target points of observations@1, in point-index order.
    pub fn points(&self) -> Vec<DVec3> {
        let o = self.origin_offset();
        (0..self.rows)
            .flat_map(|i| {
                (0..self.cols).map(move |j| DVec3::new(o + j as f64 * self.square, o + i as f64 * self.square, 0.0))
            })
            .collect()
    }

    /// Whether the labelling is unique from the colours alone (`cols + rows` odd and the
    /// board not square).
    pub fn orientation_from_colour(&self) -> bool {
        (self.cols + self.rows) % 2 == 1
    }

    /// The marker in board square (sx, sy) (squares counted from the board's outer corner):
    /// its id, or None on a black square or a plain chessboard.
    pub fn marker_id(&self, sx: usize, sy: usize) -> Option<usize> {
        let (nx, ny) = self.squares();
        (self.markers.is_some() && sx < nx && sy < ny && (sx + sy) % 2 == 1).then_some((sy * nx + sx) / 2)
    }

    /// The board square (sx, sy) of marker `id`.
    pub fn marker_square(&self, id: usize) -> Option<(usize, usize)> {
        let (nx, ny) = self.squares();
        // ids count the white squares in row-major order: square L = sy·nx + sx has id ⌊L/2⌋
        [2 * id, 2 * id + 1]
            .into_iter()
            .map(|l| (l % nx, l / nx))
            .find(|&(sx, sy)| self.markers.is_some() && sy < ny && (sx + sy) % 2 == 1)
    }
}

fn trim_mm(v: f64) -> String {
    let s = format!("{v:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

impl fmt::Display for Board {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.markers {
            None => write!(f, "chessboard:{}x{}:{}", self.cols, self.rows, self.square),
            Some(m) => {
                let (nx, ny) = self.squares();
                write!(f, "charuco:{nx}x{ny}:{}:{}:{}", trim_mm(self.square), trim_mm(m.size), m.dictionary.name())
            }
        }
    }
}

/// A length in mm, or with a unit suffix (`mm`, `cm`, `m`).
fn length_mm(text: &str) -> Option<f64> {
    let t = text.trim().to_ascii_lowercase();
    let (num, scale) = if let Some(n) = t.strip_suffix("mm") {
        (n, 1.0)
    } else if let Some(n) = t.strip_suffix("cm") {
        (n, 10.0)
    } else if let Some(n) = t.strip_suffix('m') {
        (n, 1000.0)
    } else {
        (t.as_str(), 1.0)
    };
    num.trim().parse::<f64>().ok().map(|v| v * scale)
}

/// `AxB` as two whole numbers.
fn size_pair(text: &str) -> Option<(usize, usize)> {
    let t = text.to_ascii_lowercase();
    let (a, b) = t.split_once('x')?;
    Some((a.trim().parse().ok()?, b.trim().parse().ok()?))
}

/// `chessboard:COLSxROWS:SQUARE` (inner corners) or `charuco:SXxSY:SQUARE:MARKER:DICT`
/// (squares), lengths in mm or with a unit suffix (`mm`, `cm`, `m`), e.g.
/// `chessboard:9x6:24.23`, `charuco:11x8:30mm:22mm:DICT_5X5_100`.
impl FromStr for Board {
    type Err = Error;

    fn from_str(s: &str) -> Result<Board> {
        const EXPECTED: &str = "expected chessboard:COLSxROWS:SQUARE, e.g. chessboard:9x6:24.23 for 9×6 inner corners \
of 24.23 mm, or charuco:SXxSY:SQUARE:MARKER:DICT, e.g. charuco:11x8:30:22:DICT_5X5_100 for 11×8 squares of 30 mm \
with 22 mm markers";
        let bad = |m: &str| invalid(format!("`{s}`: {m} ({EXPECTED})"));
        let parts: Vec<&str> = s.trim().split(':').collect();
        let kind = parts[0].trim().to_ascii_lowercase();
        let rewrap = |e: Error| match e {
            Error::InvalidArgument { message, .. } => bad(&message),
            other => other,
        };
        match kind.as_str() {
            "chessboard" => {
                if parts.len() != 3 {
                    return Err(bad("a chessboard has three fields separated by `:`"));
                }
                let (cols, rows) = size_pair(parts[1]).ok_or_else(|| bad("the size must be COLSxROWS"))?;
                let square = length_mm(parts[2]).ok_or_else(|| bad("SQUARE is not a length"))?;
                Board::new(cols, rows, square).map_err(rewrap)
            }
            "charuco" => {
                if parts.len() != 5 {
                    return Err(bad("a ChArUco board has five fields separated by `:`"));
                }
                let (sx, sy) = size_pair(parts[1]).ok_or_else(|| bad("the size must be SXxSY squares"))?;
                let square = length_mm(parts[2]).ok_or_else(|| bad("SQUARE is not a length"))?;
                let marker = length_mm(parts[3]).ok_or_else(|| bad("MARKER is not a length"))?;
                Board::charuco(sx, sy, square, marker, parts[4]).map_err(rewrap)
            }
            "charuco-legacy" | "charuco_legacy" | "legacy-charuco" => Err(bad(
                "the legacy ChArUco layout (OpenCV < 4.6, setLegacyPattern(true): a white square with marker 0 at \
the origin) is not supported; print the board anew with `fisheye-stereo board`",
            )),
            other => Err(bad(&format!("unknown board kind `{other}`; `chessboard` and `charuco` are supported"))),
        }
    }
}
