//! The row buffers the sweep's threads hand over: a row's path sums, the rows of paths across
//! rows, a row's inputs as the kernels read them, the consumer's scratch.

use super::*;

/// One row in flight: the sum of its ↓ ↘ ↙ → paths (w × D, u16; its costs come with its
/// [`CensusRow`]), at a 64-byte boundary of its buffer (whole cache lines, which the
/// producer's streaming stores need: [`Handover`]).
pub(super) struct RowJob {
    pub(super) y: usize,
    buffer: Vec<u16>,
    plane: usize,
}

/// The u16 a buffer has beyond its plane, for the alignment.
const ALIGN_SLACK: usize = 32;

impl RowJob {
    pub(super) fn new(plane: usize) -> Self {
        RowJob { y: 0, buffer: vec![0; plane + ALIGN_SLACK], plane }
    }

    /// The row's sums (`plane` u16 from a 64-byte boundary).
    pub(super) fn partial(&mut self) -> &mut [u16] {
        let start = self.buffer.as_ptr().align_offset(64).min(ALIGN_SLACK);
        &mut self.buffer[start..start + self.plane]
    }
}

/// A row of the downward paths across rows ([`ACROSS`]) with their minima per pixel; each
/// pixel's slot has D + 2 bytes, 255 at both ends, so that a step reads d − 1 and d + 1
/// without a copy.
pub(super) struct PathRow {
    pub(super) paths: [Vec<u8>; 3],
    pub(super) mins: [Vec<u8>; 3],
    /// The → path's slots (previous pixel, this one), in the producer.
    pub(super) forward: [Vec<u8>; 2],
    /// The row's P2 per pixel for ↓ ↘ ↙ → (the register kernels compute them for the whole
    /// row first, in vector loops).
    pub(super) penalties: Vec<[u8; 4]>,
}

impl PathRow {
    /// A row that holds nothing (where the register kernels update one row in place).
    pub(super) fn empty() -> Self {
        PathRow {
            paths: [Vec::new(), Vec::new(), Vec::new()],
            mins: [Vec::new(), Vec::new(), Vec::new()],
            forward: [Vec::new(), Vec::new()],
            penalties: Vec::new(),
        }
    }

    pub(super) fn new(width: usize, nd: usize) -> Self {
        let slots = || vec![u8::MAX; width * (nd + 2)];
        PathRow {
            paths: [slots(), slots(), slots()],
            mins: [vec![0; width], vec![0; width], vec![0; width]],
            forward: [vec![u8::MAX; nd + 2], vec![u8::MAX; nd + 2]],
            penalties: vec![[0; 4]; width],
        }
    }
}

/// Row y's inputs of the downward paths.
pub(super) struct DownwardRow<'a> {
    pub(super) left: &'a [u8],
    pub(super) left_ok: &'a [bool],
    pub(super) right: &'a [u8],
    pub(super) gray: &'a [u8],
    pub(super) width: usize,
    pub(super) y: usize,
}

/// Row y's inputs of the rest of the downward sweep.
pub(super) struct FinishRow<'a> {
    /// The whole left image, and the row.
    pub(super) image: &'a [u8],
    pub(super) y: usize,
    pub(super) gray: &'a [u8],
    pub(super) left_ok: &'a [bool],
    pub(super) tex: &'a [bool],
}

/// The consumer's buffers: the horizontal paths' two slots, S of one pixel, the row's
/// left winners and the right winners.
pub(super) struct FinishScratch {
    pub(super) h: [Vec<u8>; 2],
    /// The ↙ path, row above and this row ([`ACROSS`]`[2]`).
    pub(super) down_left: (PathRow, PathRow),
    pub(super) sum: Vec<u16>,
    pub(super) left_best: Vec<(u16, f32)>,
    pub(super) right_best: Vec<u32>,
    /// The right winners as (S << bits | d) where [`narrow_shift`] allows it.
    pub(super) right_narrow: Vec<u16>,
    /// The ← path's P2 per pixel of the row (the register kernels).
    pub(super) backward_p2: Vec<u8>,
}

impl FinishScratch {
    /// `in_place`: the register kernels, whose producer runs ↙ (no rows of it here).
    pub(super) fn new(width: usize, nd: usize, in_place: bool) -> Self {
        let down_left = if in_place {
            (PathRow::empty(), PathRow::empty())
        } else {
            (PathRow::new(width, nd), PathRow::new(width, nd))
        };
        FinishScratch {
            h: [vec![u8::MAX; nd + 2], vec![u8::MAX; nd + 2]],
            down_left,
            sum: vec![0; nd],
            left_best: vec![(0, f32::INFINITY); width],
            right_best: vec![0; SPREAD * (width + nd)],
            right_narrow: vec![0; SPREAD * (width + nd)],
            backward_p2: vec![0; width],
        }
    }
}
