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
fn sample(gray: &GrayImage, p: DVec2) -> Option<f64> {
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
    let n = half.ceil() as i32;
    let sigma2 = (0.5 * half).powi(2).max(0.5);
    let mut q = start;
    for _ in 0..30 {
        let (mut a, mut b) = (DMat2::ZERO, DVec2::ZERO);
        for dy in -n..=n {
            for dx in -n..=n {
                let d = DVec2::new(dx as f64, dy as f64);
                if d.length_squared() > half * half {
                    continue;
                }
                let p = q + d;
                let gx = sample(gray, p + DVec2::X)? - sample(gray, p - DVec2::X)?;
                let gy = sample(gray, p + DVec2::Y)? - sample(gray, p - DVec2::Y)?;
                let w = (-d.length_squared() / (2.0 * sigma2)).exp();
                let gg = DMat2::from_cols(DVec2::new(gx * gx, gx * gy), DVec2::new(gx * gy, gy * gy)) * w;
                a += gg;
                b += gg * p;
            }
        }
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

/// Refine every labelled corner, the window set from the distance to its nearest labelled
/// neighbour on the board; a corner whose refinement fails keeps its detector position.
pub fn refine_all(gray: &GrayImage, corners: &mut [(usize, DVec2)], board: &Board) {
    let by_index: HashMap<usize, DVec2> = corners.iter().copied().collect();
    let cols = board.cols;
    let refined: Vec<DVec2> = corners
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
                return p;
            }
            let half = (0.4 * spacing).clamp(1.5, 8.0);
            refine(gray, p, half).unwrap_or(p)
        })
        .collect();
    for (c, r) in corners.iter_mut().zip(refined) {
        c.1 = r;
    }
}
