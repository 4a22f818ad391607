//! The census 7×7 of a row as 6 byte planes (the right one reversed and padded), with an AVX2
//! build that keeps each plane in a register.

#[cfg(target_arch = "x86_64")]
pub(super) mod avx2_census {
    use super::census_planes_range;
    use std::arch::x86_64::*;

    #[inline]
    #[target_feature(enable = "avx2")]
    fn load(v: &[u8]) -> __m256i {
        bytemuck::pod_read_unaligned(&v[..32])
    }

    /// Eight comparisons of a block shifted into one plane register, first in the top bit:
    /// all ones (−1) where the neighbour is below the centre, subtracted after doubling.
    macro_rules! bits {
        ($window:ident, $c:ident, $bias:ident, $(($dy:literal, $dx:literal)),*) => {{
            let mut plane = _mm256_setzero_si256();
            $(
                let s = _mm256_xor_si256(load(&$window[$dy][$dx..]), $bias);
                plane = _mm256_sub_epi8(_mm256_add_epi8(plane, plane), _mm256_cmpgt_epi8($c, s));
            )*
            plane
        }};
    }

    /// [`super::census_planes_row_body`] in blocks of 32 pixels, each plane and the
    /// validity held in a register across its comparisons, the 48 window offsets constants
    /// (the generic body passes over the row once per comparison, loading and storing the
    /// plane each time: 71 M → 31 M instructions a frame for both images). The last block
    /// overlaps the one before; rows narrower than 38 pixels go as in the generic body.
    /// Where rows y − 3..=y + 3 are valid throughout (a pair without masks), the validity
    /// is not gathered.
    #[target_feature(enable = "avx2")]
    pub(in crate::stereo::fast) fn census_planes_row(
        gray: &[u8],
        valid: &[bool],
        width: usize,
        height: usize,
        y: usize,
        planes: &mut [u8],
        ok: &mut [bool],
    ) {
        let Some(n) = super::census_row_cleared(width, height, y, planes, ok) else { return };
        if n < 32 {
            return census_planes_range(gray, valid, width, y, planes, ok, 0..n);
        }
        let blocks = n.div_ceil(32);
        let bytes: &[u8] = bytemuck::cast_slice(valid);
        // bools are bytes 0 or 1: their AND over blocks of 256 (vector lanes, not memchr's words)
        let all_valid =
            bytes[(y - 3) * width..(y + 4) * width].chunks(256).all(|b| b.iter().fold(1, |a, &v| a & v) == 1);
        // unsigned s < c as a signed comparison of both with the top bit flipped
        let bias = _mm256_set1_epi8(i8::MIN);
        let centre = &gray[y * width + 3..][..n];
        let rows: [&[u8]; 7] = std::array::from_fn(|dy| &gray[(y + dy - 3) * width..][..width]);
        let valid_rows: [&[u8]; 7] = std::array::from_fn(|dy| &bytes[(y + dy - 3) * width..][..width]);
        for b in 0..blocks {
            // the last block ends at the row's end, overlapping the one before: each pixel's
            // planes depend on its window only
            let x = (32 * b).min(n - 32);
            let c = _mm256_xor_si256(load(&centre[x..]), bias);
            // the block's window: 32 + 6 bytes of each row (x + 38 ≤ width)
            let window: [&[u8; 38]; 7] = rows.map(|r| r[x..x + 38].try_into().expect("38 bytes"));
            let mut good = _mm256_set1_epi8(1);
            if !all_valid {
                for (dy, v) in valid_rows.iter().enumerate() {
                    let v: &[u8; 38] = v[x..x + 38].try_into().expect("38 bytes");
                    for dx in (0..7).filter(|&dx| (dy, dx) != (3, 3)) {
                        good = _mm256_and_si256(good, load(&v[dx..]));
                    }
                }
            }
            // the 48 comparisons written out (constant offsets: no bounds checks, the
            // planes in registers)
            let plane: [__m256i; 6] = [
                bits!(window, c, bias, (0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (0, 5), (0, 6), (1, 0)),
                bits!(window, c, bias, (1, 1), (1, 2), (1, 3), (1, 4), (1, 5), (1, 6), (2, 0), (2, 1)),
                bits!(window, c, bias, (2, 2), (2, 3), (2, 4), (2, 5), (2, 6), (3, 0), (3, 1), (3, 2)),
                bits!(window, c, bias, (3, 4), (3, 5), (3, 6), (4, 0), (4, 1), (4, 2), (4, 3), (4, 4)),
                bits!(window, c, bias, (4, 5), (4, 6), (5, 0), (5, 1), (5, 2), (5, 3), (5, 4), (5, 5)),
                bits!(window, c, bias, (5, 6), (6, 0), (6, 1), (6, 2), (6, 3), (6, 4), (6, 5), (6, 6)),
            ];
            for (j, p) in plane.iter().enumerate() {
                planes[j * width + 3 + x..][..32].copy_from_slice(bytemuck::bytes_of(p));
            }
            let good: [u8; 32] = bytemuck::cast(good);
            for (o, &g) in ok[3 + x..][..32].iter_mut().zip(&good) {
                *o = g != 0;
            }
        }
    }
}

/// Row y of census::census as 6 byte planes (`planes`, 6 × width: plane j holds
/// comparisons 8j..8j + 7, the first in the top bit) and whether it is valid (`ok`); the
/// comparisons run across the row in bytes, 32 pixels per AVX2 instruction.
#[inline(always)]
pub(super) fn census_planes_row_body(
    gray: &[u8],
    valid: &[bool],
    width: usize,
    height: usize,
    y: usize,
    planes: &mut [u8],
    ok: &mut [bool],
) {
    if let Some(n) = census_row_cleared(width, height, y, planes, ok) {
        census_planes_range(gray, valid, width, y, planes, ok, 0..n);
    }
}

/// Row y's planes and validity cleared (a border row stays so); the number of pixels
/// whose 7×7 window lies inside the image (x = 3..3 + n), `None` on a border row.
pub(super) fn census_row_cleared(
    width: usize,
    height: usize,
    y: usize,
    planes: &mut [u8],
    ok: &mut [bool],
) -> Option<usize> {
    planes.fill(0);
    ok.fill(false);
    (width >= 7 && y >= 3 && y + 3 < height).then(|| width - 6)
}

/// Pixels x + 3 for x in `range` of [`census_planes_row_body`] (planes and `ok` cleared
/// there), one comparison at a time across the range.
#[inline(always)]
pub(super) fn census_planes_range(
    gray: &[u8],
    valid: &[bool],
    width: usize,
    y: usize,
    planes: &mut [u8],
    ok: &mut [bool],
    range: std::ops::Range<usize>,
) {
    let centre = &gray[y * width + 3 + range.start..y * width + 3 + range.end];
    let good = &mut ok[3 + range.start..3 + range.end];
    good.fill(true);
    for (bit, &(dy, dx)) in NEIGHBOURS.iter().enumerate() {
        let start = (y + dy - 3) * width + dx;
        let (src, val) =
            (&gray[start + range.start..start + range.end], &valid[start + range.start..start + range.end]);
        let plane = &mut planes[(bit / 8) * width + 3 + range.start..(bit / 8) * width + 3 + range.end];
        for ((b, &s), &c) in plane.iter_mut().zip(src).zip(centre) {
            *b = (*b << 1) | u8::from(s < c);
        }
        for (g, &v) in good.iter_mut().zip(val) {
            *g &= v;
        }
    }
}

/// The census's 48 comparisons (dy, dx) in the order of its bits: raster order over the
/// 7×7 window without its centre.
pub(super) const NEIGHBOURS: [(usize, usize); 48] = {
    let mut out = [(0, 0); 48];
    let (mut k, mut i) = (0, 0);
    while i < 49 {
        if i != 24 {
            out[k] = (i / 7, i % 7);
            k += 1;
        }
        i += 1;
    }
    out
};

/// The right census planes of a row reversed (k = w − 1 − x) and padded by D invalid
/// pixels, with plane 6 = 48 where invalid ([`Buffers::Downward`]).
pub(super) fn reverse_padded(planes: &[u8], ok: &[bool], width: usize, nd: usize, out: &mut [u8]) {
    let stride = width + nd;
    for j in 0..6 {
        let (src, dst) = (&planes[j * width..(j + 1) * width], &mut out[j * stride..(j + 1) * stride]);
        for (a, &b) in dst.iter_mut().zip(src.iter().rev()) {
            *a = b;
        }
        dst[width..].fill(0);
    }
    let inv = &mut out[6 * stride..7 * stride];
    for (a, &b) in inv.iter_mut().zip(ok.iter().rev()) {
        *a = if b { 0 } else { 48 };
    }
    inv[width..].fill(48);
}
