//! The consumer's texture test of its row (`sgm::textured_row`, the same booleans): the
//! column sums carried from the row above (one row out, one in, instead of seven rows
//! summed) and the window sums in u16 lanes.

/// The column sums of the row the consumer tested last, and its result.
pub(super) struct TextureRows {
    /// Per column x, Σ |I(x) − I(x + 1)| over the rows y − 3..=y + 3 of [`Self::at`].
    columns: Vec<u16>,
    pub(super) row: Vec<bool>,
    /// The row `columns` holds, `None` before the first row of a frame.
    at: Option<usize>,
}

impl TextureRows {
    pub(super) fn new(width: usize) -> Self {
        TextureRows { columns: vec![0; width], row: vec![false; width], at: None }
    }

    /// A new frame: the sums held are of another image.
    pub(super) fn start_frame(&mut self) {
        self.at = None;
    }
}

/// Row y of `sgm::textured_row` into `texture.row`: from the sums of row y − 1 where
/// `texture` holds them, else from the seven rows.
#[inline(always)]
pub(super) fn textured_row_body(
    gray: &[u8],
    width: usize,
    height: usize,
    threshold: u32,
    y: usize,
    texture: &mut TextureRows,
) {
    use crate::stereo::cpu::sgm::{texture_columns, texture_differences, texture_of_columns, texture_tested};
    let TextureRows { columns, row, at } = texture;
    if !texture_tested(width, height, threshold, y, row) {
        *at = None;
        return;
    }
    if *at == Some(y - 1) {
        // exact integers (≤ 7·255): one row leaves the window, one comes in
        let (out, new) = (texture_differences(gray, width, y - 4), texture_differences(gray, width, y + 3));
        for ((c, out), new) in columns[..width].iter_mut().zip(out).zip(new) {
            *c = c.wrapping_sub(out).wrapping_add(new);
        }
    } else {
        texture_columns(gray, width, y, columns);
    }
    *at = Some(y);
    texture_of_columns(columns, threshold, row);
}
