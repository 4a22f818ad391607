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
    let TextureRows { columns, row, at } = texture;
    row.fill(threshold == 0);
    if threshold == 0 || width < 7 || height < 7 || y < 3 || y + 3 >= height {
        *at = None;
        return;
    }
    let differences = |r: usize| {
        let g = &gray[r * width..(r + 1) * width];
        g.iter().zip(&g[1..]).map(|(&a, &b)| a.abs_diff(b) as u16)
    };
    let columns = &mut columns[..width];
    if *at == Some(y - 1) {
        // exact integers (≤ 7·255): one row leaves the window, one comes in
        for ((c, out), new) in columns.iter_mut().zip(differences(y - 4)).zip(differences(y + 3)) {
            *c = c.wrapping_sub(out).wrapping_add(new);
        }
    } else {
        columns.fill(0);
        for r in y - 3..=y + 3 {
            for (c, d) in columns.iter_mut().zip(differences(r)) {
                *c += d;
            }
        }
    }
    *at = Some(y);
    // window of pixel x: columns x − 3..=x + 2, ≤ 6·7·255 < 2¹⁶
    let n = width - 6;
    let c = &columns[..width];
    let sums = c[..n].iter().zip(&c[1..]).zip(&c[2..]).zip(&c[3..]).zip(&c[4..]).zip(&c[5..]);
    for (t, (((((&a, &b), &c), &d), &e), &f)) in row[3..3 + n].iter_mut().zip(sums) {
        *t = a.wrapping_add(b).wrapping_add(c).wrapping_add(d).wrapping_add(e).wrapping_add(f) as u32 >= threshold;
    }
}
