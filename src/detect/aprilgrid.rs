//! Kalibr's AprilGrid through fish-eye lenses: every tag is read through its own four
//! corners, and the tags' corners then grow over the board to the tags that cannot be read.
//!
//! The corner squares make every tag corner an X-junction, so the ChESS corners (the
//! detector the chessboards use, which knows each corner's two edge directions) find them
//! where the tags are strongly curved, small and oblique. A tag is a quadrilateral of four
//! such corners: from a corner, the nearest corner along each edge direction is the next
//! corner of the same tag (its outer border has no junction on it) or the next across a
//! corner square; two neighbours along two edges predict the fourth corner. Each candidate
//! is decoded through the homography of its own four corners (over one tag the lens is close
//! to projective): the 2-bit black border must read black and the 6 × 6 bits a tag36h11 code
//! within two bits. A decoded tag labels its four corners (its id and turn give Kalibr's
//! numbering); corners whose tags cannot be read (cut by the image circle, too small) are
//! then reached by growing from labelled neighbours, as on a ChArUco board.
//!
//! A wrong id is worse than a missing corner: an id read at two places, and a corner that
//! two tags claim, are dropped; the growing step drops corners far from where their
//! neighbours put them; the sub-pixel step drops corners that are not point-symmetric.

use super::board::{AprilGrid, Board, APRILGRID_BORDER_BITS};
use super::quad::{read_code, CodeLayout};
use super::Miss;
use calib_targets::aruco::Matcher;
use calib_targets::ChessCorner;
use glam::DVec2;
use image::GrayImage;
use std::collections::HashMap;

/// The smallest bit cell worth decoding, in pixels.
const MIN_BIT_PX: f64 = 1.0;
/// Most bit errors accepted in a tag36h11 code (its codes differ in 11 bits at least).
const MAX_BIT_ERRORS: u8 = 2;

/// A ChESS corner with its two edge directions (unit vectors).
struct Junction {
    at: DVec2,
    edges: [DVec2; 2],
}

/// The nearest junction along direction `dir` from junction `from` (within a narrow cone
/// around the edge line), if any.
fn along(junctions: &[Junction], from: usize, dir: DVec2) -> Option<usize> {
    let c = junctions[from].at;
    junctions
        .iter()
        .enumerate()
        .filter(|&(k, _)| k != from)
        .filter_map(|(k, j)| {
            let d = j.at - c;
            let ahead = d.dot(dir);
            let aside = d.perp_dot(dir).abs();
            (ahead > 1.5 && aside < 0.12 * ahead + 0.75).then_some((k, ahead))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(k, _)| k)
}

/// The junction nearest to `p` within `radius`.
fn nearest(junctions: &[Junction], p: DVec2, radius: f64) -> Option<usize> {
    junctions
        .iter()
        .enumerate()
        .map(|(k, j)| (k, (j.at - p).length()))
        .filter(|(_, d)| *d < radius)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(k, _)| k)
}

/// Read the tag inside quad (q0, q1, q2, q3) (the unit square's (0,0), (1,0), (1,1), (0,1),
/// clockwise on the image): its code with bit y·6 + x set where bit cell (x, y) of the
/// quad's frame is black; the white reference is the gap along each side, halfway across it
/// and clear of the corner squares.
fn read_tag(gray: &GrayImage, quad: [DVec2; 4], spacing: f64) -> Option<u64> {
    let m = 0.5 * spacing;
    let mut gap = Vec::new();
    for t in [0.2, 0.35, 0.5, 0.65, 0.8] {
        gap.extend([(t, -m), (t, 1.0 + m), (-m, t), (1.0 + m, t)]);
    }
    let layout = CodeLayout { offset: 0.0, extent: 1.0, bits: 6, border: APRILGRID_BORDER_BITS };
    read_code(gray, quad, &layout, &gap, gap.len() / 2)
}

/// The upright tag's (U, V) (V down as printed) of quad corner (u, v), from the matcher's
/// rotation r (`observed == rotate(code, r)`, rotate(code, 1)(x, y) = code(y, 5 − x)); the
/// upright tag is the dictionary's marker turned by 180° ([`AprilGrid::bit_is_black`]),
/// which the matcher reports as r = 2.
fn upright(rotation: u8, (u, v): (f64, f64)) -> (f64, f64) {
    match rotation % 4 {
        2 => (u, v),
        1 => (1.0 - v, u),
        3 => (v, 1.0 - u),
        _ => (1.0 - u, 1.0 - v),
    }
}

/// The point index of corner (U, V) ∈ {0, 1}² (V down as printed) of tag `id`.
fn corner_index(grid: &AprilGrid, id: usize, (u, v): (f64, f64)) -> usize {
    let (tx, ty) = (id % grid.tag_cols, id / grid.tag_cols);
    let (c, r) = (u.round() as usize, 1 - v.round() as usize);
    (2 * ty + r) * (2 * grid.tag_cols) + 2 * tx + c
}

/// Label the AprilGrid corners of an image from its ChESS corner cloud: `(point_index,
/// pixel)` sorted by index, before the sub-pixel refinement.
pub fn label_aprilgrid(gray: &GrayImage, corners: &[ChessCorner], board: &Board) -> Result<Vec<(usize, DVec2)>, Miss> {
    let Some(grid) = board.aprilgrid() else { return Err(Miss::NotFound) };
    let junctions: Vec<Junction> = corners
        .iter()
        .filter(|c| c.position.x.is_finite() && c.position.y.is_finite())
        .filter(|c| c.axes.iter().all(|a| a.fit_std_error < 0.5))
        .map(|c| Junction {
            at: DVec2::new(c.position.x as f64, c.position.y as f64),
            edges: c.axes.map(|a| DVec2::from_angle(a.angle as f64)),
        })
        .collect();
    let matcher = Matcher::new(AprilGrid::dictionary(), MAX_BIT_ERRORS);
    let tags = grid.tag_cols * grid.tag_rows;
    // every reading of every tag: id → its labelled corners (the junction indices)
    let mut readings: HashMap<usize, Vec<[(usize, usize); 4]>> = HashMap::new();
    for (k, j) in junctions.iter().enumerate() {
        let rays = [j.edges[0], j.edges[1], -j.edges[0], -j.edges[1]];
        let next: Vec<Option<usize>> = rays.iter().map(|&d| along(&junctions, k, d)).collect();
        for r in 0..4 {
            let (Some(a), Some(b)) = (next[r], next[(r + 1) % 4]) else { continue };
            let (pa, pb) = (junctions[a].at - j.at, junctions[b].at - j.at);
            let (la, lb) = (pa.length(), pb.length());
            if la.max(lb) > 3.0 * la.min(lb) {
                continue;
            }
            let Some(c) = nearest(&junctions, j.at + pa + pb, 0.25 * la.min(lb)) else { continue };
            if c == k || c == a || c == b {
                continue;
            }
            // clockwise on the image (x right, y down): q0, q1 along one edge, q3 the other
            let (q1, q3) = if pa.perp_dot(pb) > 0.0 { (a, b) } else { (b, a) };
            let quad = [k, q1, c, q3];
            let pixels = quad.map(|q| junctions[q].at);
            let side = 0.25 * (0..4).map(|e| (pixels[(e + 1) % 4] - pixels[e]).length()).sum::<f64>();
            if side / (6 + 2 * APRILGRID_BORDER_BITS) as f64 <= MIN_BIT_PX {
                continue;
            }
            let Some(code) = read_tag(gray, pixels, grid.spacing) else { continue };
            let Some(m) = matcher.match_code(code) else { continue };
            let id = m.id as usize;
            if id >= tags {
                continue; // a tag that is not this board's
            }
            let unit = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)];
            let labelled = std::array::from_fn(|e| (corner_index(grid, id, upright(m.rotation, unit[e])), quad[e]));
            readings.entry(id).or_default().push(labelled);
        }
    }
    // a tag read at two places (or in two turns) is not trusted; nor is a corner two tags claim
    let mut claims: HashMap<usize, Vec<usize>> = HashMap::new(); // junction → point indices
    let mut labelled: HashMap<usize, usize> = HashMap::new(); // point index → junction
    for reads in readings.values() {
        let mut first = reads[0];
        first.sort();
        let agree = reads.iter().all(|r| {
            let mut r = *r;
            r.sort();
            r == first
        });
        if !agree {
            continue;
        }
        for (point, junction) in first {
            claims.entry(junction).or_default().push(point);
            labelled.insert(point, junction);
        }
    }
    labelled.retain(|_, junction| claims[junction].len() == 1);
    if labelled.len() < 4 {
        return Err(if junctions.len() >= 4 { Miss::Tags } else { Miss::NotFound });
    }
    let mut found: Vec<(usize, DVec2)> = labelled.into_iter().map(|(p, j)| (p, junctions[j].at)).collect();
    found.sort_by_key(|c| c.0);
    Ok(super::grow::grow(found, &super::grow::positions(corners), board))
}
