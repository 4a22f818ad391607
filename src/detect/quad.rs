//! Reading a marker's code through the homography of its own four corners: over one square
//! or one tag the lens is close to projective, so the marker's cells are sampled where the
//! unit square's projective map puts them. Shared by the ChArUco and the AprilGrid labelling.

use super::subpix::sample;
use glam::DVec2;
use image::GrayImage;

/// The projective map of the unit square onto a quadrilateral: (0, 0), (1, 0), (1, 1),
/// (0, 1) → q[0..4] (Heckbert's closed form).
#[derive(Debug, Clone, Copy)]
pub(super) struct SquareToQuad {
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
    pub(super) fn new(q: [DVec2; 4]) -> Option<SquareToQuad> {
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

    pub(super) fn apply(&self, u: f64, v: f64) -> DVec2 {
        let w = self.g * u + self.h * v + 1.0;
        DVec2::new((self.a * u + self.b * v + self.c) / w, (self.d * u + self.e * v + self.f) / w)
    }
}

/// Where a marker lies in the quadrilateral's unit square: from `offset` to `offset + extent`
/// along both axes, `bits × bits` code cells inside `border` black cells on each side.
pub(super) struct CodeLayout {
    pub offset: f64,
    pub extent: f64,
    pub bits: usize,
    pub border: usize,
}

/// The code of the marker in quadrilateral `quad` (TL, TR, BR, BL in the image): bit y·bits + x
/// set where code cell (x, y) is black. Each cell is the mean of 3 × 3 bilinear samples over
/// its middle half, the threshold halfway between the mean of the border cells and that of
/// the `white` reference points (unit-square coordinates; at least `min_white` of them inside
/// the image); ≥ 90 % of the border cells must read black. None when the quadrilateral holds
/// no readable marker.
pub(super) fn read_code(
    gray: &GrayImage,
    quad: [DVec2; 4],
    layout: &CodeLayout,
    white: &[(f64, f64)],
    min_white: usize,
) -> Option<u64> {
    let map = SquareToQuad::new(quad)?;
    let CodeLayout { offset, extent, bits, border: b } = *layout;
    let cells = bits + 2 * b;
    let at = |u: f64, v: f64| sample(gray, map.apply(u, v));
    let mut values = vec![0.0; cells * cells];
    for cy in 0..cells {
        for cx in 0..cells {
            let mut sum = 0.0;
            for sy in [-1.0, 0.0, 1.0] {
                for sx in [-1.0, 0.0, 1.0] {
                    let mx = (cx as f64 + 0.5 + 0.25 * sx) / cells as f64;
                    let my = (cy as f64 + 0.5 + 0.25 * sy) / cells as f64;
                    sum += at(offset + extent * mx, offset + extent * my)?;
                }
            }
            values[cy * cells + cx] = sum / 9.0;
        }
    }
    let is_border = |k: usize| {
        let (cx, cy) = (k % cells, k / cells);
        cx < b || cy < b || cx >= cells - b || cy >= cells - b
    };
    let border: Vec<f64> = (0..values.len()).filter(|&k| is_border(k)).map(|k| values[k]).collect();
    let black = border.iter().sum::<f64>() / border.len() as f64;
    let reference: Vec<f64> = white.iter().filter_map(|&(u, v)| at(u, v)).collect();
    if reference.len() < min_white.max(1) {
        return None;
    }
    let white = reference.iter().sum::<f64>() / reference.len() as f64;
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
            if values[(y + b) * cells + x + b] < threshold {
                code |= 1 << (y * bits + x);
            }
        }
    }
    Some(code)
}
