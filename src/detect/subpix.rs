//! Sub-pixel corner refinement: the gradient-orthogonality condition of Förstner's operator
//! (the one OpenCV's `cornerSubPix` solves), with a window that follows the local square
//! size — on a fish-eye image the squares shrink from tens of pixels at the centre to a few
//! at the rim, so one fixed window either blurs rim corners into their neighbours or wastes
//! the centre's edges.
//!
//! At a corner q every image gradient g(p) in the window is orthogonal to p − q (on an edge
//! through q) or zero (inside a square), so q solves Σ w g gᵀ q = Σ w g gᵀ p.

use super::board::Board;
use glam::{DMat2, DVec2};
use image::GrayImage;
use std::collections::HashMap;

/// Bilinear grey value at p (None when the 2×2 neighbourhood leaves the image).
pub(crate) fn sample(gray: &GrayImage, p: DVec2) -> Option<f64> {
    let (x0, y0) = (p.x.floor(), p.y.floor());
    if x0 < 0.0 || y0 < 0.0 || x0 + 1.0 >= gray.width() as f64 || y0 + 1.0 >= gray.height() as f64 {
        return None;
    }
    let (fx, fy) = (p.x - x0, p.y - y0);
    let (x, y) = (x0 as u32, y0 as u32);
    let g = |xx, yy| gray.get_pixel(xx, yy).0[0] as f64;
    Some(
        (g(x, y) * (1.0 - fx) + g(x + 1, y) * fx) * (1.0 - fy) + (g(x, y + 1) * (1.0 - fx) + g(x + 1, y + 1) * fx) * fy,
    )
}

/// Refine one corner with a window of half-size `half` px; None when it fails (flat
/// window, leaves the image, or wanders off by more than half the window).
pub fn refine(gray: &GrayImage, start: DVec2, half: f64) -> Option<DVec2> {
    refine_in(gray, start, half, None)
}

/// The part of a ChArUco corner's window that its markers cannot reach. In the local square
/// frame (`to_squares` maps a pixel offset to (a, b) squares along the board's columns and
/// rows) the two squares of one diagonal are black and hold nothing; in the two white ones
/// a marker starts `rim` squares from the edges, so only offsets within `keep` (the rim less
/// the gradient's reach of 1.5 px) of an edge line are used there.
#[derive(Debug, Clone, Copy)]
pub struct MarkerFree {
    pub to_squares: DMat2,
    /// Whether the square at (+a, +b) (and so the one at (−a, −b)) is black.
    pub black_diagonal: bool,
    pub keep: f64,
}

impl MarkerFree {
    fn keeps(&self, d: DVec2) -> bool {
        let ab = self.to_squares * d;
        // the (+a, +b) / (−a, −b) diagonal, or the other one
        let on_first_diagonal = (ab.x >= 0.0) == (ab.y >= 0.0);
        on_first_diagonal == self.black_diagonal || ab.x.abs().min(ab.y.abs()) < self.keep
    }
}

/// Calls `each(d, p, g, w)` for every pixel p = q + d of the disc of radius `half` that
/// `mask` keeps: g the central-difference gradient at p, w its Gaussian window weight. None
/// where the window leaves the image.
fn window_gradients(
    gray: &GrayImage,
    q: DVec2,
    half: f64,
    mask: Option<&MarkerFree>,
    mut each: impl FnMut(DVec2, DVec2, DVec2, f64),
) -> Option<()> {
    let n = half.ceil() as i32;
    let sigma2 = (0.5 * half).powi(2).max(0.5);
    for dy in -n..=n {
        for dx in -n..=n {
            let d = DVec2::new(dx as f64, dy as f64);
            if d.length_squared() > half * half || mask.is_some_and(|m| !m.keeps(d)) {
                continue;
            }
            let p = q + d;
            let gx = sample(gray, p + DVec2::X)? - sample(gray, p - DVec2::X)?;
            let gy = sample(gray, p + DVec2::Y)? - sample(gray, p - DVec2::Y)?;
            each(d, p, DVec2::new(gx, gy), (-d.length_squared() / (2.0 * sigma2)).exp());
        }
    }
    Some(())
}

/// [`refine`] over the window's pixels that `mask` keeps (all without one).
pub fn refine_in(gray: &GrayImage, start: DVec2, half: f64, mask: Option<&MarkerFree>) -> Option<DVec2> {
    let mut q = start;
    for _ in 0..30 {
        let (mut a, mut b) = (DMat2::ZERO, DVec2::ZERO);
        window_gradients(gray, q, half, mask, |_, p, g, w| {
            let gg = DMat2::from_cols(DVec2::new(g.x * g.x, g.x * g.y), DVec2::new(g.x * g.y, g.y * g.y)) * w;
            a += gg;
            b += gg * p;
        })?;
        let det = a.determinant();
        if !det.is_finite() || det <= 1e-9 * (a.x_axis.x + a.y_axis.y).powi(2) {
            return None;
        }
        let next = a.inverse() * b;
        let step = (next - q).length();
        q = next;
        if (q - start).length() > 0.5 * half || !q.is_finite() {
            return None;
        }
        if step < 1e-3 {
            break;
        }
    }
    Some(q)
}

/// Förstner's precision of a corner at `q` in the window of [`refine_in`]: with
/// A = Σ w g gᵀ and the residuals e = gᵀ(p − q) of the orthogonality condition,
/// s² = Σ w e² / (Σ w − 2) and Cov(q) = s² A⁻¹; returns sqrt(trace Cov / 2), the σ per
/// coordinate in px. Noise, weak or few gradients and edges that are not straight lines
/// through q (blur, a strongly curved board at the rim) all raise it. None as [`refine_in`].
pub fn precision_in(gray: &GrayImage, q: DVec2, half: f64, mask: Option<&MarkerFree>) -> Option<f64> {
    let (mut a, mut omega, mut weights) = (DMat2::ZERO, 0.0, 0.0);
    window_gradients(gray, q, half, mask, |d, _, g, w| {
        let e = g.dot(d);
        a += DMat2::from_cols(DVec2::new(g.x * g.x, g.x * g.y), DVec2::new(g.x * g.y, g.y * g.y)) * w;
        omega += w * e * e;
        weights += w;
    })?;
    let det = a.determinant();
    if !det.is_finite() || det <= 1e-9 * (a.x_axis.x + a.y_axis.y).powi(2) || weights <= 2.0 {
        return None;
    }
    let s2 = omega / (weights - 2.0);
    let cov = a.inverse() * s2;
    Some((0.5 * (cov.x_axis.x + cov.y_axis.y)).max(0.0).sqrt())
}

/// How far the window around `q` is from the point symmetry of a chessboard corner (every
/// X-junction looks the same turned by 180°): the mean |I(q + d) − I(q − d)| over the disc of
/// radius `half`, over the grey range in it. ≈ 0.02 on a clean corner, large where the
/// "corner" is a junction of the board with the image circle or a marker. None when the
/// window leaves the image or is flat.
pub fn asymmetry(gray: &GrayImage, q: DVec2, half: f64) -> Option<f64> {
    asymmetry_in(gray, q, half, None)
}

/// [`asymmetry`] over the pixels `mask` keeps (the mask is point-symmetric too).
pub fn asymmetry_in(gray: &GrayImage, q: DVec2, half: f64, mask: Option<&MarkerFree>) -> Option<f64> {
    let n = half.ceil() as i32;
    let (mut diff, mut count, mut lo, mut hi) = (0.0, 0usize, f64::INFINITY, f64::NEG_INFINITY);
    for dy in -n..=n {
        for dx in 0..=n {
            let d = DVec2::new(dx as f64, dy as f64);
            if d.length_squared() > half * half || (dx == 0 && dy <= 0) || mask.is_some_and(|m| !m.keeps(d)) {
                continue;
            }
            let (a, b) = (sample(gray, q + d)?, sample(gray, q - d)?);
            diff += (a - b).abs();
            count += 1;
            lo = lo.min(a.min(b));
            hi = hi.max(a.max(b));
        }
    }
    (count > 0 && hi - lo > 1e-9).then(|| diff / count as f64 / (hi - lo))
}

/// ChArUco corners less point-symmetric than this are dropped (see [`asymmetry`]).
pub const MAX_ASYMMETRY: f64 = 0.3;

/// ChArUco corners that move by more than this (px) when the window shrinks to 0.6× are
/// dropped.
pub const MAX_WINDOW_SHIFT: f64 = 0.4;

/// Refine every labelled corner, the window set from the distance to its nearest labelled
/// neighbour on the board; a corner whose refinement fails keeps its detector position.
/// Returns, per corner, whether its refinement succeeded, and its σ ([`corner_sigma`] of
/// [`precision_in`]) where it did and the precision could be computed.
pub fn refine_all(gray: &GrayImage, corners: &mut [(usize, DVec2)], board: &Board) -> (Vec<bool>, Vec<Option<f64>>) {
    let by_index: HashMap<usize, DVec2> = corners.iter().copied().collect();
    // The window stays inside the squares around the corner: on a ChArUco board the marker
    // starts (1 − marker/square)/2 squares from each edge, so its nearest point is
    // 0.71 (1 − marker/square) squares from the corner and its edges must stay outside.
    let window = match board.markers() {
        None => 0.4,
        Some(m) => (0.64 * (1.0 - m.size / board.square)).min(0.4),
    };
    let cols = board.cols;
    // AprilGrid: a tag corner is a clean X-junction out to the tag's 2-bit border and its
    // corner square, whichever is nearer; the window is set from the tag's local size (the
    // distance to the other corners of the same tag)
    let tag_window = board.aprilgrid().map(|g| 0.8 * g.spacing.min(0.2));
    let refined: Vec<Option<(DVec2, Option<f64>)>> = corners
        .iter()
        .map(|&(k, p)| {
            let (j, i) = (k % cols, k / cols);
            let mut neighbours = Vec::new();
            if j > 0 {
                neighbours.push(k - 1);
            }
            if j + 1 < cols {
                neighbours.push(k + 1);
            }
            if i > 0 {
                neighbours.push(k - cols);
            }
            if i + 1 < board.rows {
                neighbours.push(k + cols);
            }
            let spacing = neighbours
                .iter()
                .filter_map(|n| by_index.get(n))
                .map(|q| (*q - p).length())
                .fold(f64::INFINITY, f64::min);
            if !spacing.is_finite() {
                return None;
            }
            let tag_size = tag_window.map(|_| {
                let partners =
                    [(j ^ 1 < cols).then_some(i * cols + (j ^ 1)), (i ^ 1 < board.rows).then_some((i ^ 1) * cols + j)];
                partners
                    .into_iter()
                    .flatten()
                    .filter_map(|n| by_index.get(&n))
                    .map(|q| (*q - p).length())
                    .fold(f64::INFINITY, f64::min)
            });
            // ChArUco: where the neighbours give the local square frame, the chessboard's
            // window less what the markers reach; else a window small enough to stay off them
            let mask = board.markers().and_then(|m| {
                let axis = |step: usize, fwd: bool, back: bool| {
                    let ahead = if fwd { by_index.get(&(k + step)).map(|q| *q - p) } else { None };
                    let behind = if back { by_index.get(&(k - step)).map(|q| p - *q) } else { None };
                    match (ahead, behind) {
                        (Some(a), Some(b)) => Some(0.5 * (a + b)),
                        (a, b) => a.or(b),
                    }
                };
                let (ej, ei) = (axis(1, j + 1 < cols, j > 0)?, axis(cols, i + 1 < board.rows, i > 0)?);
                let frame = DMat2::from_cols(ej, ei);
                let rim = 0.5 * (1.0 - m.size / board.square);
                // square (j + 1, i + 1) lies at (+a, +b): black when j + i is even
                (frame.determinant().abs() > 1e-6).then(|| MarkerFree {
                    to_squares: frame.inverse(),
                    black_diagonal: (j + i) % 2 == 0,
                    keep: rim - 1.5 / spacing,
                })
            });
            let half = match (tag_window, tag_size) {
                (Some(w), Some(t)) if t.is_finite() => (w * t).clamp(1.5, 8.0),
                (Some(_), _) => return None,
                _ => (if mask.is_some() { 0.4 } else { window } * spacing).clamp(1.5, 8.0),
            };
            let q = refine_in(gray, p, half, mask.as_ref())?;
            if board.labels_parts() {
                if asymmetry_in(gray, q, half, mask.as_ref())? > MAX_ASYMMETRY {
                    return None;
                }
                // a saddle that moves with the window is pulled by something else in it (the
                // image circle's edge, a marker): dropped
                // (below 2 px the smaller window itself is too noisy to tell)
                let small = 0.6 * half;
                if small >= 2.0
                    && refine_in(gray, q, small, mask.as_ref()).is_none_or(|r| (r - q).length() > MAX_WINDOW_SHIFT)
                {
                    return None;
                }
            }
            Some((q, precision_in(gray, q, half, mask.as_ref()).map(corner_sigma)))
        })
        .collect();
    for (c, r) in corners.iter_mut().zip(&refined) {
        if let Some((q, _)) = r {
            c.1 = *q;
        }
    }
    (refined.iter().map(Option::is_some).collect(), refined.iter().map(|r| r.and_then(|(_, s)| s)).collect())
}

/// The σ model of a refined corner (px per coordinate) from its Förstner precision
/// `raw` ([`precision_in`]): `sqrt((SIGMA_SCALE · raw)² + SIGMA_FLOOR²)`, fitted on the
/// rendered boards of tests/corner_sigma.rs, where the true errors are known.
pub fn corner_sigma(raw: f64) -> f64 {
    ((SIGMA_SCALE * raw).powi(2) + SIGMA_FLOOR * SIGMA_FLOOR).sqrt()
}

/// See [`corner_sigma`].
pub const SIGMA_SCALE: f64 = 0.38;
/// See [`corner_sigma`].
pub const SIGMA_FLOOR: f64 = 0.01;
