//! The calibration board: a plain chessboard given by its inner corners, a ChArUco board
//! (a chessboard with an ArUco marker in every white square, OpenCV ≥ 4.6 layout) given by
//! its squares, or Kalibr's AprilGrid (tag36h11 tags with black corner squares) given by its
//! tags.

use crate::error::{Error, Result};
use calib_targets::aruco::Dictionary;
use glam::DVec3;
use std::fmt;
use std::path::Path;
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

/// Kalibr's AprilGrid (`kalibr_create_target_pdf --type apriltag`): `tag_cols × tag_rows`
/// tags of tag36h11 with a black border of 2 bits, `tag_size` edge to edge of that border,
/// `spacing · tag_size` apart, and a black square of the gap's size at every tag corner (so
/// that every tag corner is an X-junction, as on a chessboard).
///
/// Kalibr's frame and numbering: the board's y axis up as printed, the origin at tag 0's
/// bottom-left corner; tag `ty · tag_cols + tx` is the `tx`-th from the left in the `ty`-th
/// row from the bottom; its corner (c, r) (c = 0 left / 1 right, r = 0 bottom / 1 top) is
/// point `(2·ty + r)·(2·tag_cols) + 2·tx + c` at (tx·(1 + ρ)·s + c·s, ty·(1 + ρ)·s + r·s, 0)
/// with s = `tag_size` and ρ = `spacing`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AprilGrid {
    pub tag_cols: usize,
    pub tag_rows: usize,
    /// Edge to edge of a tag's black border, target units (mm).
    pub tag_size: f64,
    /// The gap between tags as a fraction of `tag_size` (Kalibr's `tagSpacing`).
    pub spacing: f64,
}

/// The kalibr tag36h11 codes are the complements of calib-targets' `DICT_APRILTAG_36h11`
/// codes, whose bit y·6 + x is black cell (x, y); Kalibr draws cell (x, y) of the upright tag
/// black where its code's bit 35 − (6y + x) is 0, i.e. the dictionary's marker turned by 180°.
const TAG_BITS: usize = 6;
/// Black border cells on each side of a tag's bits (Kalibr's default `--border-bits 2`).
pub const APRILGRID_BORDER_BITS: usize = 2;

impl AprilGrid {
    /// The tag family's dictionary (calib-targets' copy of OpenCV's `DICT_APRILTAG_36h11`).
    pub fn dictionary() -> Dictionary {
        calib_targets::aruco::builtins::DICT_APRILTAG_36h11 // a static: no look-up by name per bit drawn
    }

    /// Whether bit cell (x, y) (from the top-left of the upright tag, 0..6) of tag `id` is black.
    pub fn bit_is_black(id: usize, x: usize, y: usize) -> bool {
        let code = AprilGrid::dictionary().codes()[id];
        (code >> (TAG_BITS * TAG_BITS - 1 - (TAG_BITS * y + x))) & 1 == 1
    }

    /// Tag pitch (tag plus gap), target units.
    pub fn pitch(&self) -> f64 {
        (1.0 + self.spacing) * self.tag_size
    }

    /// The printed pattern's extent in target coordinates: (x_min, y_min, x_max, y_max),
    /// corner squares included.
    pub fn extent(&self) -> (f64, f64, f64, f64) {
        let gap = self.spacing * self.tag_size;
        (-gap, -gap, self.tag_cols as f64 * self.pitch(), self.tag_rows as f64 * self.pitch())
    }

    /// Whether the pattern is black at target point (x, y) (y up as printed; None outside
    /// [`AprilGrid::extent`]).
    pub fn is_black(&self, x: f64, y: f64) -> Option<bool> {
        let (x0, y0, x1, y1) = self.extent();
        if !(x >= x0 && y >= y0 && x < x1 && y < y1) {
            return None;
        }
        let (s, p) = (self.tag_size, self.pitch());
        // cell (tx, ty) of the pitch grid starts at tag (tx, ty); the gap beyond it holds the
        // corner square of tag corner (tx + 1, ty + 1)
        let (tx, ty) = ((x / p).floor(), (y / p).floor());
        let (u, v) = ((x - tx * p) / s, (y - ty * p) / s);
        let in_gap_x = !(0.0..1.0).contains(&u);
        let in_gap_y = !(0.0..1.0).contains(&v);
        if in_gap_x || in_gap_y {
            return Some(in_gap_x && in_gap_y);
        }
        let (tx, ty) = (tx as usize, ty as usize);
        if tx >= self.tag_cols || ty >= self.tag_rows {
            return Some(false);
        }
        let cells = TAG_BITS + 2 * APRILGRID_BORDER_BITS;
        let col = ((u * cells as f64) as usize).min(cells - 1);
        let row = (((1.0 - v) * cells as f64) as usize).min(cells - 1); // from the top
        let b = APRILGRID_BORDER_BITS;
        if col < b || row < b || col >= cells - b || row >= cells - b {
            return Some(true);
        }
        Some(AprilGrid::bit_is_black(ty * self.tag_cols + tx, col - b, row - b))
    }
}

/// What is printed on the board.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pattern {
    /// A plain chessboard.
    Chessboard,
    /// A ChArUco board.
    Charuco(Markers),
    /// Kalibr's AprilGrid.
    AprilGrid(AprilGrid),
}

/// A board with `cols × rows` corners at `square` spacing (target units, mm).
///
/// Point `i * cols + j` is the corner at column `j` (along the `cols` direction, fastest)
/// and row `i`, as OpenCV orders `findChessboardCorners` and numbers ChArUco corners. The
/// cell whose top-left corner is inner corner (0, 0) is black, so the labelling of a plain
/// chessboard is unique when `cols + rows` is odd (the board then looks different turned by
/// 180°); a ChArUco board's markers label any part of it.
///
/// Target points: a plain chessboard's inner corner (j, i) lies at (j·square, i·square, 0);
/// a ChArUco board's at ((j + 1)·square, (i + 1)·square, 0), from the board's outer corner,
/// as OpenCV's `CharucoBoard::getChessboardCorners()` has them. An AprilGrid's
/// `2·tag_cols × 2·tag_rows` tag corners are numbered and placed as Kalibr does
/// ([`AprilGrid`]); its `square` is the tag size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Board {
    pub cols: usize,
    pub rows: usize,
    /// Side of one square (an AprilGrid's tag size) in the target units (mm).
    pub square: f64,
    pub pattern: Pattern,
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
        let Some(m) = self.markers() else { return false };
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

    /// The markers of a ChArUco board.
    pub fn markers(&self) -> Option<&Markers> {
        match &self.pattern {
            Pattern::Charuco(m) => Some(m),
            _ => None,
        }
    }

    /// The grid of an AprilGrid.
    pub fn aprilgrid(&self) -> Option<&AprilGrid> {
        match &self.pattern {
            Pattern::AprilGrid(g) => Some(g),
            _ => None,
        }
    }

    /// Whether any part of the board labels itself (ChArUco markers, AprilGrid tags), so that
    /// views showing part of it count.
    pub fn labels_parts(&self) -> bool {
        !matches!(self.pattern, Pattern::Chessboard)
    }

    /// A plain chessboard of `cols × rows` inner corners.
    pub fn new(cols: usize, rows: usize, square: f64) -> Result<Board> {
        if cols < 3 || rows < 3 {
            return Err(invalid(format!("{cols}x{rows} inner corners: at least 3x3 are needed")));
        }
        Board::checked(cols, rows, square, Pattern::Chessboard)
    }

    /// Kalibr's AprilGrid of `tag_cols × tag_rows` tag36h11 tags of `tag_size` (mm), `spacing`
    /// the gap as a fraction of the tag size (see [`AprilGrid`]).
    pub fn aprilgrid_of(tag_cols: usize, tag_rows: usize, tag_size: f64, spacing: f64) -> Result<Board> {
        if tag_cols < 1 || tag_rows < 1 || tag_cols * tag_rows < 2 {
            return Err(invalid(format!("{tag_cols}x{tag_rows} tags: at least two are needed")));
        }
        let codes = AprilGrid::dictionary().codes().len();
        if tag_cols * tag_rows > codes {
            return Err(invalid(format!(
                "{tag_cols}x{tag_rows} tags need {} ids; tag36h11 has {codes}",
                tag_cols * tag_rows
            )));
        }
        if !(spacing.is_finite() && spacing > 0.0 && spacing <= 1.0) {
            return Err(invalid(format!(
                "tag spacing {spacing} must be a fraction of the tag size in (0, 1] (Kalibr's default is 0.3); \
without corner squares the tag corners are not X-junctions"
            )));
        }
        let grid = AprilGrid { tag_cols, tag_rows, tag_size, spacing };
        Board::checked(2 * tag_cols, 2 * tag_rows, tag_size, Pattern::AprilGrid(grid))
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
        Board::checked(squares_x - 1, squares_y - 1, square, Pattern::Charuco(Markers { size: marker, dictionary }))
    }

    fn checked(cols: usize, rows: usize, square: f64, pattern: Pattern) -> Result<Board> {
        if cols * rows > 100_000 {
            return Err(invalid(format!("{cols}x{rows} inner corners is more than any detector can label")));
        }
        if !(square.is_finite() && square > 0.0) {
            return Err(invalid(format!("square size {square} must be a positive number")));
        }
        Ok(Board { cols, rows, square, pattern })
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
        if self.markers().is_some() {
            self.square
        } else {
            0.0
        }
    }

    /// The target points of observations@1, in point-index order.
    pub fn points(&self) -> Vec<DVec3> {
        if let Some(g) = self.aprilgrid() {
            // corner (j, i) = (2·tx + c, 2·ty + r)
            let at = |k: usize| (k / 2) as f64 * g.pitch() + (k % 2) as f64 * g.tag_size;
            return (0..self.rows).flat_map(|i| (0..self.cols).map(move |j| DVec3::new(at(j), at(i), 0.0))).collect();
        }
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
        (self.markers().is_some() && sx < nx && sy < ny && (sx + sy) % 2 == 1).then_some((sy * nx + sx) / 2)
    }

    /// The board square (sx, sy) of marker `id`.
    pub fn marker_square(&self, id: usize) -> Option<(usize, usize)> {
        let (nx, ny) = self.squares();
        // ids count the white squares in row-major order: square L = sy·nx + sx has id ⌊L/2⌋
        [2 * id, 2 * id + 1]
            .into_iter()
            .map(|l| (l % nx, l / nx))
            .find(|&(sx, sy)| self.markers().is_some() && sy < ny && (sx + sy) % 2 == 1)
    }
}

fn trim_mm(v: f64) -> String {
    let s = format!("{v:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

impl fmt::Display for Board {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.pattern {
            Pattern::Chessboard => write!(f, "chessboard:{}x{}:{}", self.cols, self.rows, self.square),
            Pattern::Charuco(m) => {
                let (nx, ny) = self.squares();
                write!(f, "charuco:{nx}x{ny}:{}:{}:{}", trim_mm(self.square), trim_mm(m.size), m.dictionary.name())
            }
            Pattern::AprilGrid(g) => {
                write!(f, "aprilgrid:{}x{}:{}:{}", g.tag_cols, g.tag_rows, trim_mm(g.tag_size), trim_mm(g.spacing))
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
of 24.23 mm, charuco:SXxSY:SQUARE:MARKER:DICT, e.g. charuco:11x8:30:22:DICT_5X5_100 for 11×8 squares of 30 mm \
with 22 mm markers, aprilgrid:COLSxROWS:TAGSIZE:SPACING, e.g. aprilgrid:6x6:88mm:0.3 for Kalibr's 6×6 tags of 88 mm, \
or the path of a Kalibr target .yaml";
        let trimmed = s.trim();
        if trimmed.ends_with(".yaml") || trimmed.ends_with(".yml") {
            return Board::from_kalibr_yaml_file(Path::new(trimmed));
        }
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
            "aprilgrid" => {
                if parts.len() != 4 {
                    return Err(bad("an AprilGrid has four fields separated by `:`"));
                }
                let (cols, rows) = size_pair(parts[1]).ok_or_else(|| bad("the size must be COLSxROWS tags"))?;
                let size = length_mm(parts[2]).ok_or_else(|| bad("TAGSIZE is not a length"))?;
                let spacing: f64 = parts[3].trim().parse().map_err(|_| bad("SPACING is not a number"))?;
                Board::aprilgrid_of(cols, rows, size, spacing).map_err(rewrap)
            }
            "charuco-legacy" | "charuco_legacy" | "legacy-charuco" => Err(bad(
                "the legacy ChArUco layout (OpenCV < 4.6, setLegacyPattern(true): a white square with marker 0 at \
the origin) is not supported; print the board anew with `fisheye-stereo board`",
            )),
            other => Err(bad(&format!(
                "unknown board kind `{other}`; `chessboard`, `charuco` and `aprilgrid` are supported"
            ))),
        }
    }
}

impl Board {
    /// A Kalibr target file: `target_type: 'aprilgrid'` with `tagCols`, `tagRows`, `tagSize`
    /// (metres) and `tagSpacing`, or `target_type: 'checkerboard'` with `targetCols`,
    /// `targetRows` (inner corners) and `rowSpacingMeters` = `colSpacingMeters`.
    pub fn from_kalibr_yaml(text: &str, path: &str) -> Result<Board> {
        let bad = |m: String| Error::Format { path: path.into(), message: m };
        let docs = yaml_rust2::YamlLoader::load_from_str(text).map_err(|e| bad(format!("not YAML: {e}")))?;
        let doc = docs.first().ok_or_else(|| bad("empty file".into()))?;
        let number = |key: &str| -> Result<f64> {
            let v = &doc[key];
            v.as_f64()
                .or_else(|| v.as_i64().map(|i| i as f64))
                .filter(|x| x.is_finite())
                .ok_or_else(|| bad(format!("`{key}` is missing or not a number")))
        };
        let count = |key: &str| -> Result<usize> {
            let v = number(key)?;
            (v >= 1.0 && v.fract() == 0.0 && v < 1e6)
                .then_some(v as usize)
                .ok_or_else(|| bad(format!("`{key}` must be a whole number ≥ 1, not {v}")))
        };
        let rewrap = |e: Error| match e {
            Error::InvalidArgument { message, .. } => bad(message),
            other => other,
        };
        match doc["target_type"].as_str().map(str::trim) {
            Some("aprilgrid") => {
                let size_m = number("tagSize")?;
                if !(size_m > 0.0 && size_m < 5.0) {
                    return Err(bad(format!("`tagSize` is in metres: {size_m} is not a tag size")));
                }
                Board::aprilgrid_of(count("tagCols")?, count("tagRows")?, size_m * 1000.0, number("tagSpacing")?)
                    .map_err(rewrap)
            }
            Some("checkerboard") => {
                let (row, col) = (number("rowSpacingMeters")?, number("colSpacingMeters")?);
                if (row - col).abs() > 1e-9 * row.abs().max(col.abs()) {
                    return Err(bad(format!("rectangular squares ({row} × {col} m) are not supported")));
                }
                Board::new(count("targetCols")?, count("targetRows")?, row * 1000.0).map_err(rewrap)
            }
            Some(other) => Err(bad(format!("target_type `{other}`: `aprilgrid` and `checkerboard` are supported"))),
            None => Err(bad("no `target_type` (a Kalibr target file has `target_type: 'aprilgrid'`)".into())),
        }
    }

    /// [`Board::from_kalibr_yaml`] of a file.
    pub fn from_kalibr_yaml_file(path: &Path) -> Result<Board> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
        Board::from_kalibr_yaml(&text, &path.display().to_string())
    }
}
