//! PNG encoded on all cores, for images made row by row (the disparity preview): the rows are
//! cut into strips, and each strip is made, filtered and deflated by one thread into an IDAT
//! chunk of its own — the zlib stream of a PNG may be split across IDAT chunks anywhere, and a
//! deflate stream may be cut wherever a block ends on a byte boundary. No whole-image buffer
//! is written: a strip's rows are made into a buffer of two rows, its filtered bytes into one
//! of the strip's size.
//!
//! The compression is deliberately simple (what a preview on the critical path wants): every
//! row is Up-filtered, runs of zero words become copies at distance 1, and each strip is one
//! deflate block with Huffman codes of its own (from a sample of its rows; RFC 1951). Decoders
//! see an ordinary 8-bit PNG.

use rayon::prelude::*;

/// Rows per strip (the last may be shorter): enough to make a strip's few bytes of framing
/// (an IDAT chunk, an empty stored block) negligible, few enough that both cores stay busy.
const STRIP_ROWS: usize = 32;

/// The PNG row filter written before every row: Up (each byte minus the one above it).
const FILTER_UP: u8 = 2;

/// Encode a `width` × `height` image of `channels` 8-bit channels (1 gray, 2 gray + alpha,
/// 3 RGB, 4 RGBA) whose row `y` `fill(y, row)` writes (`row` has `width · channels` bytes and
/// arrives zeroed or holding an earlier row: `fill` writes all of it). `fill` runs on the
/// threads of rayon's pool, for each row once or twice (a strip's first row is also made as
/// the row above the next strip's).
pub fn encode(width: u32, height: u32, channels: u8, fill: impl Fn(usize, &mut [u8]) + Sync) -> Vec<u8> {
    assert!((1..=4).contains(&channels), "1 to 4 channels");
    assert!(width > 0 && height > 0, "a PNG has at least one pixel");
    let row_bytes = width as usize * channels as usize;
    let h = height as usize;
    let strips: Vec<(Vec<u8>, Adler)> = (0..h.div_ceil(STRIP_ROWS))
        .into_par_iter()
        .map(|s| strip(s * STRIP_ROWS..((s + 1) * STRIP_ROWS).min(h), row_bytes, &fill))
        .collect();
    let mut data_len = 0;
    let mut checksum = Adler::default();
    for (_, a) in &strips {
        checksum = checksum.then(a);
        data_len += a.len;
    }
    debug_assert_eq!(data_len, h * (row_bytes + 1));
    let colour_type = [0u8, 4, 2, 6][channels as usize - 1];
    let mut ihdr = Vec::with_capacity(13);
    ihdr.extend_from_slice(&width.to_be_bytes());
    ihdr.extend_from_slice(&height.to_be_bytes());
    // bit depth 8, the colour type, deflate, adaptive filtering (per row), no interlace
    ihdr.extend_from_slice(&[8, colour_type, 0, 0, 0]);
    let mut out = Vec::with_capacity(64 + strips.iter().map(|(c, _)| c.len() + 12).sum::<usize>());
    out.extend_from_slice(b"\x89PNG\r\n\x1a\n");
    chunk(&mut out, b"IHDR", &ihdr);
    // the zlib header (deflate, 32 KiB window, no dictionary, check bits), then the strips
    chunk(&mut out, b"IDAT", &[0x78, 0x01]);
    for (data, _) in &strips {
        chunk(&mut out, b"IDAT", data);
    }
    // the last block (final, fixed codes, just its end) and the stream's Adler-32
    let mut end = Vec::with_capacity(6);
    let mut bits = Bits::new(&mut end);
    bits.put(0b011, 3);
    bits.put(0, 7);
    bits.align();
    end.extend_from_slice(&checksum.value().to_be_bytes());
    chunk(&mut out, b"IDAT", &end);
    chunk(&mut out, b"IEND", &[]);
    out
}

/// One strip's deflate blocks (a block with its own Huffman codes, then an empty stored block
/// that ends it on a byte boundary) and the Adler-32 of its filtered bytes.
fn strip(
    rows: std::ops::Range<usize>,
    row_bytes: usize,
    fill: &(impl Fn(usize, &mut [u8]) + Sync),
) -> (Vec<u8>, Adler) {
    let stride = row_bytes + 1;
    let mut above = vec![0u8; row_bytes];
    let mut row = vec![0u8; row_bytes];
    if rows.start > 0 {
        fill(rows.start - 1, &mut above);
    }
    // the strip's filtered bytes (each row its filter type, then its bytes)
    let mut filtered = vec![0u8; rows.len() * stride];
    for (y, f) in rows.zip(filtered.chunks_exact_mut(stride)) {
        fill(y, &mut row);
        f[0] = FILTER_UP;
        for ((f, &b), &a) in f[1..].iter_mut().zip(&row).zip(&above) {
            *f = b.wrapping_sub(a);
        }
        std::mem::swap(&mut row, &mut above);
    }
    let checksum = Adler::of(&filtered);
    let mut out = Vec::with_capacity(filtered.len() / 3 + 256);
    let mut bits = Bits::new(&mut out);
    // not final, dynamic Huffman codes
    bits.put(0b100, 3);
    bits.block(&filtered, stride);
    // an empty stored block: byte aligned, LEN 0, NLEN 0xFFFF
    bits.put(0b000, 3);
    bits.align();
    out.extend_from_slice(&[0, 0, 0xFF, 0xFF]);
    (out, checksum)
}

/// What [`scan`] finds in the filtered bytes, in order.
trait Symbols {
    /// Eight bytes sent as they are (the first in the lowest bits).
    fn word(&mut self, word: u64);
    /// Bytes sent as they are.
    fn literals(&mut self, bytes: &[u8]);
    /// A copy of the byte before, `len` (3..=258) times.
    fn copy(&mut self, len: usize);
}

/// `data` as literals and runs of zero words (what Up-filtering leaves of flat areas), read
/// a word of 8 bytes at a time: a nonzero word as 8 literals, a run of zero words as copies
/// at distance 1 of the zero before it (a literal zero first where the byte before is not 0).
#[inline(always)]
fn scan(data: &[u8], out: &mut impl Symbols) {
    let (mut zeros, mut zero_before) = (0usize, false);
    let mut words = data.chunks_exact(8);
    for chunk in &mut words {
        let word = u64::from_le_bytes(chunk.try_into().unwrap());
        if word == 0 {
            zeros += 8;
            continue;
        }
        if zeros > 0 {
            zero_run(zeros, zero_before, out);
            zeros = 0;
        }
        out.word(word);
        zero_before = word >> 56 == 0;
    }
    if zeros > 0 {
        zero_run(zeros, zero_before, out);
    }
    out.literals(words.remainder());
}

/// A run of `n` zeros after a zero (`zero_before`) or not: copies of 258 at most (never
/// leaving 1 or 2 behind, too short for a copy), a literal zero first where there is no zero
/// to copy, literals for what is left.
#[inline(always)]
fn zero_run(n: usize, zero_before: bool, out: &mut impl Symbols) {
    let mut left = n;
    if !zero_before {
        out.literals(&[0]);
        left -= 1;
    }
    while left >= 3 {
        let mut len = left.min(258);
        if (1..3).contains(&(left - len)) {
            len = left - 3;
        }
        out.copy(len);
        left -= len;
    }
    out.literals(&[0, 0][..left]);
}

/// The rows [`Frequencies::sampled`] counts: every fourth.
const SAMPLED_ROW: usize = 4;

/// The symbols' frequencies (literal/length alphabet), the literals counted in four tables
/// by position (a run of one value does not wait on one counter).
struct Frequencies {
    literals: [[u32; 256]; 4],
    symbols: [u32; 286],
}

impl Frequencies {
    /// Estimated from every [`SAMPLED_ROW`]-th of the rows of `stride` bytes (a strip's rows
    /// are alike), every symbol counted at least once: the codes fit the data nearly as well,
    /// and a symbol the sample missed still has one.
    fn sampled(data: &[u8], stride: usize) -> [u32; 286] {
        let mut f = Frequencies { literals: [[0; 256]; 4], symbols: [1; 286] };
        for row in data.chunks(stride).step_by(SAMPLED_ROW) {
            scan(row, &mut f);
        }
        for table in &f.literals {
            f.symbols.iter_mut().zip(table).for_each(|(s, t)| *s += t);
        }
        f.symbols
    }
}

impl Symbols for Frequencies {
    #[inline(always)]
    fn word(&mut self, word: u64) {
        for (k, b) in word.to_le_bytes().into_iter().enumerate() {
            self.literals[k & 3][b as usize] += 1;
        }
    }
    #[inline(always)]
    fn literals(&mut self, bytes: &[u8]) {
        for (k, &b) in bytes.iter().enumerate() {
            self.literals[k & 3][b as usize] += 1;
        }
    }
    #[inline(always)]
    fn copy(&mut self, len: usize) {
        self.symbols[LENGTHS[len].0 as usize] += 1;
    }
}

/// The symbols written with a block's codes.
struct Coder<'b, 'a> {
    bits: &'b mut Bits<'a>,
    /// Per byte, its literal code (reversed) and length.
    literals: Vec<(u64, u32)>,
    /// Per copy length, its length code, extra bits and distance 1's code, and their length.
    copies: Vec<(u64, u32)>,
}

impl Symbols for Coder<'_, '_> {
    #[inline(always)]
    fn word(&mut self, word: u64) {
        // four codes of at most 15 bits at a time
        for half in [word as u32, (word >> 32) as u32] {
            let (mut code, mut n) = (0u64, 0u32);
            for b in half.to_le_bytes() {
                let (c, l) = self.literals[b as usize];
                code |= c << n;
                n += l;
            }
            self.bits.put(code, n);
        }
    }
    #[inline(always)]
    fn literals(&mut self, bytes: &[u8]) {
        for four in bytes.chunks(4) {
            let (mut code, mut n) = (0u64, 0u32);
            for &b in four {
                let (c, l) = self.literals[b as usize];
                code |= c << n;
                n += l;
            }
            self.bits.put(code, n);
        }
    }
    #[inline(always)]
    fn copy(&mut self, len: usize) {
        let (code, n) = self.copies[len];
        self.bits.put(code, n);
    }
}

/// Per copy length 3..=258: its length symbol (257..=285), extra bits and their value.
const LENGTHS: [(u16, u32, u32); 259] = {
    // the first length of each length symbol and its extra bits (RFC 1951, 3.2.5)
    const BASE: [u32; 29] = [
        3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227,
        258,
    ];
    const EXTRA: [u32; 29] = [0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0];
    let mut t = [(0, 0, 0); 259];
    let mut len = 3;
    while len <= 258 {
        let mut k = 28;
        while BASE[k] > len as u32 {
            k -= 1;
        }
        t[len] = (257 + k as u16, EXTRA[k], len as u32 - BASE[k]);
        len += 1;
    }
    t
};

/// The order in which a dynamic block's header gives the code-length code's lengths.
const CODE_LENGTH_ORDER: [usize; 19] = [16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15];

/// Huffman code lengths for `freq`, none longer than `limit`: Huffman's tree; where it is
/// too deep, again on the frequencies halved (rounded up), which flattens it. Symbols of
/// frequency 0 get length 0; a single used symbol gets length 1.
fn code_lengths(freq: &[u32], limit: u8) -> Vec<u8> {
    let mut f: Vec<u64> = freq.iter().map(|&v| v as u64).collect();
    loop {
        let mut lengths = vec![0u8; f.len()];
        let used: Vec<usize> = (0..f.len()).filter(|&s| f[s] > 0).collect();
        if used.len() <= 1 {
            used.iter().for_each(|&s| lengths[s] = 1);
            return lengths;
        }
        // the two-queue construction over the leaves sorted by frequency; nodes: (weight,
        // parent), leaves first
        let mut leaves = used.clone();
        leaves.sort_by_key(|&s| (f[s], s));
        let n = leaves.len();
        let mut weight: Vec<u64> = leaves.iter().map(|&s| f[s]).collect();
        let mut parent = vec![usize::MAX; 2 * n - 1];
        let (mut next_leaf, mut next_inner) = (0, n);
        for node in n..2 * n - 1 {
            let mut pick = || {
                let take_leaf = next_leaf < n && (next_inner >= node || weight[next_leaf] <= weight[next_inner]);
                let k = if take_leaf { &mut next_leaf } else { &mut next_inner };
                *k += 1;
                *k - 1
            };
            let (a, b) = (pick(), pick());
            weight.push(weight[a] + weight[b]);
            parent[a] = node;
            parent[b] = node;
        }
        // depths from the root (the last node) down: parents come after their children
        let mut depth = vec![0u8; 2 * n - 1];
        for node in (0..2 * n - 2).rev() {
            depth[node] = depth[parent[node]] + 1;
        }
        if depth[..n].iter().all(|&d| d <= limit) {
            for (k, &s) in leaves.iter().enumerate() {
                lengths[s] = depth[k];
            }
            return lengths;
        }
        f.iter_mut().filter(|v| **v > 0).for_each(|v| *v = v.div_ceil(2));
    }
}

/// The canonical codes of `lengths` (RFC 1951, 3.2.2), reversed for deflate's bit order, with
/// their lengths.
fn canonical_codes(lengths: &[u8]) -> Vec<(u32, u32)> {
    let mut count = [0u32; 16];
    lengths.iter().filter(|&&l| l > 0).for_each(|&l| count[l as usize] += 1);
    let mut next = [0u32; 16];
    let mut code = 0;
    for bits in 1..16 {
        code = (code + count[bits - 1]) << 1;
        next[bits] = code;
    }
    lengths
        .iter()
        .map(|&l| {
            if l == 0 {
                return (0, 0);
            }
            let c = next[l as usize];
            next[l as usize] += 1;
            (reverse(c, l as u32), l as u32)
        })
        .collect()
}

/// Append a PNG chunk: length, type, data, CRC-32 of type and data.
fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    let mut crc = crc32fast::Hasher::new();
    crc.update(kind);
    crc.update(data);
    out.extend_from_slice(&crc.finalize().to_be_bytes());
}

/// Adler-32 of a piece of the stream: (A, B) as zlib defines them, and the piece's length,
/// so that pieces can be joined in order.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Adler {
    a: u32,
    b: u32,
    len: usize,
}

const ADLER_MOD: u64 = 65521;

impl Default for Adler {
    fn default() -> Self {
        Adler { a: 1, b: 0, len: 0 }
    }
}

impl Adler {
    fn of(bytes: &[u8]) -> Adler {
        let mut h = simd_adler32::Adler32::new();
        h.write(bytes);
        let v = h.finish();
        Adler { a: v & 0xFFFF, b: v >> 16, len: bytes.len() }
    }

    /// The checksum of `self`'s bytes followed by `next`'s: A = A₁ + A₂ − 1,
    /// B = B₁ + B₂ + len₂ · (A₁ − 1) (mod 65521).
    fn then(self, next: &Adler) -> Adler {
        let m = ADLER_MOD;
        let (a1, b1, a2, b2) = (self.a as u64, self.b as u64, next.a as u64, next.b as u64);
        let a = (a1 + a2 + m - 1) % m;
        let b = (b1 + b2 + (next.len as u64 % m) * ((a1 + m - 1) % m)) % m;
        Adler { a: a as u32, b: b as u32, len: self.len + next.len }
    }

    fn value(self) -> u32 {
        (self.b << 16) | self.a
    }
}

/// Deflate's bit order: codes packed from the least significant bit, Huffman codes with
/// their first bit first (hence reversed here).
struct Bits<'a> {
    out: &'a mut Vec<u8>,
    /// Bits not yet written, the first in the lowest; `n` < 64 of them.
    acc: u64,
    n: u32,
}

/// The `n` low bits of `code` in reverse order.
const fn reverse(code: u32, n: u32) -> u32 {
    code.reverse_bits() >> (32 - n)
}

impl<'a> Bits<'a> {
    fn new(out: &'a mut Vec<u8>) -> Self {
        Bits { out, acc: 0, n: 0 }
    }

    /// Append the `n` ≤ 64 low bits of `bits` (the bits above them 0).
    #[inline(always)]
    fn put(&mut self, bits: u64, n: u32) {
        self.acc |= bits << self.n;
        self.n += n;
        if self.n >= 64 {
            self.out.extend_from_slice(&self.acc.to_le_bytes());
            self.n -= 64;
            // the bits of `bits` that did not fit (none where it ended exactly at 64)
            self.acc = bits.checked_shr(n - self.n).unwrap_or(0);
        }
    }

    /// Pad with zero bits to a byte boundary and write what is left.
    fn align(&mut self) {
        let bytes = self.n.div_ceil(8) as usize;
        self.out.extend_from_slice(&self.acc.to_le_bytes()[..bytes]);
        self.acc = 0;
        self.n = 0;
    }

    /// A dynamic-Huffman block of `data` (rows of `stride` bytes; [`scan`]'s symbols) with its
    /// header and its end (the block header's three bits already written): literal/length
    /// codes from the symbols' frequencies in a sample of the rows, two distance codes
    /// (distance 1 is the only one used; a complete code of two is what every inflater
    /// takes), the code lengths run-length coded with zeros' symbols 17 and 18.
    fn block(&mut self, data: &[u8], stride: usize) {
        let mut freq = Frequencies::sampled(data, stride);
        freq[256] = 1;
        let lit_lengths = code_lengths(&freq, 15);
        let n_lit = 257 + lit_lengths[257..].iter().rposition(|&l| l > 0).map_or(0, |k| k + 1);
        let dist_lengths = [1u8, 1];
        // the code lengths, as symbols of the code-length code: (symbol, extra bits, value)
        let all: Vec<u8> = lit_lengths[..n_lit].iter().chain(&dist_lengths).copied().collect();
        let mut cl_symbols: Vec<(usize, u32, u32)> = Vec::new();
        let mut i = 0;
        while i < all.len() {
            let zeros = all[i..].iter().take_while(|&&l| l == 0).count().min(138);
            if zeros >= 11 {
                cl_symbols.push((18, 7, zeros as u32 - 11));
                i += zeros;
            } else if zeros >= 3 {
                cl_symbols.push((17, 3, zeros as u32 - 3));
                i += zeros;
            } else {
                cl_symbols.push((all[i] as usize, 0, 0));
                i += 1;
            }
        }
        let mut cl_freq = [0u32; 19];
        cl_symbols.iter().for_each(|&(s, _, _)| cl_freq[s] += 1);
        let cl_lengths = code_lengths(&cl_freq, 7);
        let n_cl = 4.max(CODE_LENGTH_ORDER.iter().rposition(|&s| cl_lengths[s] > 0).map_or(0, |k| k + 1));
        self.put(n_lit as u64 - 257, 5);
        self.put(dist_lengths.len() as u64 - 1, 5);
        self.put(n_cl as u64 - 4, 4);
        for &s in &CODE_LENGTH_ORDER[..n_cl] {
            self.put(cl_lengths[s] as u64, 3);
        }
        let cl_codes = canonical_codes(&cl_lengths);
        for &(s, extra_bits, extra) in &cl_symbols {
            let (code, n) = cl_codes[s];
            self.put(code as u64 | (extra as u64) << n, n + extra_bits);
        }
        // the symbols: a literal's code, or a length's code, its extra bits and distance 1's
        // code (0, one bit)
        let lit_codes = canonical_codes(&lit_lengths);
        let dist_code = canonical_codes(&dist_lengths)[0];
        let copies = (0..259)
            .map(|len| {
                let (symbol, extra_bits, extra) = LENGTHS[len];
                let (code, n) = lit_codes[symbol as usize];
                let bits = code | extra << n | dist_code.0 << (n + extra_bits);
                (bits as u64, n + extra_bits + dist_code.1)
            })
            .collect();
        let literals = lit_codes[..256].iter().map(|&(c, n)| (c as u64, n)).collect();
        scan(data, &mut Coder { bits: self, literals, copies });
        let (code, n) = lit_codes[256];
        self.put(code as u64, n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The image's rows as `fill` makes them.
    fn rows(w: u32, h: u32, ch: u8, fill: &dyn Fn(usize, &mut [u8])) -> Vec<u8> {
        let rb = w as usize * ch as usize;
        let mut all = vec![0u8; rb * h as usize];
        for (y, row) in all.chunks_mut(rb).enumerate() {
            fill(y, row);
        }
        all
    }

    fn decoded(bytes: &[u8]) -> (u32, u32, png::ColorType, Vec<u8>) {
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().expect("a PNG");
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).expect("its pixels");
        buf.truncate(info.buffer_size());
        (info.width, info.height, info.color_type, buf)
    }

    #[test]
    fn the_png_crate_decodes_the_pixels_that_were_made() {
        // noise, flat areas, runs longer than one copy (258) and of every remainder, one row,
        // one column, sizes on and off the strip boundary, every channel count
        let noise = |y: usize, row: &mut [u8]| {
            for (x, v) in row.iter_mut().enumerate() {
                let h = (x as u64 * 2654435761 + y as u64 * 40503).wrapping_mul(0x9E3779B97F4A7C15);
                *v = (h >> 56) as u8;
            }
        };
        let runs = |y: usize, row: &mut [u8]| {
            for (x, v) in row.iter_mut().enumerate() {
                // run lengths 1, 2, …: a new value where x crosses a triangular number
                let k = ((((8 * x + 1) as f64).sqrt() - 1.0) / 2.0) as usize;
                *v = if y.is_multiple_of(3) { 7 } else { (k * 37 + y / 5) as u8 };
            }
        };
        let flat = |_: usize, row: &mut [u8]| row.fill(0);
        // zero runs of every length up to a few hundred, at every offset within a word: ones
        // at three times the triangular numbers (so that a decoded copy of the wrong length or
        // from the wrong place shows)
        let sparse = |y: usize, row: &mut [u8]| {
            for (x, v) in row.iter_mut().enumerate() {
                let t = x / 3;
                let k = ((((8 * t + 1) as f64).sqrt() - 1.0) / 2.0) as usize;
                *v = u8::from(x % 3 == 0 && k * (k + 1) / 2 == t) * (1 + (y % 2) as u8);
            }
        };
        for (w, h, ch) in
            [(1, 1, 1), (1, 70, 3), (700, 1, 3), (300, 33, 1), (1184, 64, 3), (517, 97, 4), (61, 40, 2), (20000, 3, 1)]
        {
            let fills = [
                ("noise", &noise as &(dyn Fn(usize, &mut [u8]) + Sync)),
                ("runs", &runs),
                ("flat", &flat),
                ("sparse", &sparse),
            ];
            for (name, fill) in fills {
                let bytes = encode(w, h, ch, fill);
                let (dw, dh, colour, pixels) = decoded(&bytes);
                assert_eq!((dw, dh), (w, h), "{name} {w}×{h}×{ch}");
                let expected_colour = [
                    png::ColorType::Grayscale,
                    png::ColorType::GrayscaleAlpha,
                    png::ColorType::Rgb,
                    png::ColorType::Rgba,
                ];
                assert_eq!(colour, expected_colour[ch as usize - 1]);
                assert!(pixels == rows(w, h, ch, fill), "{name} {w}×{h}×{ch}: decoded pixels differ");
            }
        }
    }

    #[test]
    fn adler_pieces_join_to_the_whole_streams_checksum() {
        let data: Vec<u8> = (0..200_000u32).map(|i| (i.wrapping_mul(2654435761) >> 13) as u8).collect();
        for cut in [0, 1, 5552, 99_999, 200_000] {
            let joined = Adler::of(&data[..cut]).then(&Adler::of(&data[cut..]));
            assert_eq!(joined, Adler::of(&data), "cut at {cut}");
        }
        // zlib's value of "Wikipedia"
        assert_eq!(Adler::of(b"Wikipedia").value(), 0x11E6_0398);
    }

    #[test]
    fn code_lengths_are_a_complete_prefix_code_within_the_limit() {
        // Kraft's sum of a complete code is 1; Fibonacci frequencies make Huffman's tree as
        // deep as it gets (one level per symbol), so the limit has to act
        let fib: Vec<u32> = (0..30)
            .scan((1u32, 1u32), |s, _| {
                let v = s.0;
                *s = (s.1, s.0 + s.1);
                Some(v)
            })
            .collect();
        for (freq, limit) in [(fib.clone(), 15u8), (fib, 7), (vec![5, 0, 0, 9, 1, 1, 0, 30], 15), (vec![0, 3, 0], 15)] {
            let lengths = code_lengths(&freq, limit);
            assert!(lengths.iter().all(|&l| l <= limit));
            assert!(freq.iter().zip(&lengths).all(|(&f, &l)| (f > 0) == (l > 0)));
            let used = lengths.iter().filter(|&&l| l > 0).count();
            let kraft: f64 = lengths.iter().filter(|&&l| l > 0).map(|&l| 0.5f64.powi(l as i32)).sum();
            assert!(used == 1 || (kraft - 1.0).abs() < 1e-12, "{lengths:?}: Kraft sum {kraft}");
        }
        // a frequent symbol never gets a longer code than a rarer one
        let lengths = code_lengths(&[100, 1, 50, 2, 25], 15);
        assert!(lengths[0] <= lengths[2] && lengths[2] <= lengths[4] && lengths[4] <= lengths[3]);
    }

    #[test]
    fn canonical_codes_are_rfc_1951s_example() {
        // RFC 1951 3.2.2: lengths (3, 3, 3, 3, 3, 2, 4, 4) give 010 011 100 101 110 00 1110 1111
        let codes = canonical_codes(&[3, 3, 3, 3, 3, 2, 4, 4]);
        let expected =
            [(0b010, 3), (0b011, 3), (0b100, 3), (0b101, 3), (0b110, 3), (0b00, 2), (0b1110, 4), (0b1111, 4)];
        for ((code, n), (want, wn)) in codes.into_iter().zip(expected) {
            assert_eq!((code, n), (reverse(want, wn), wn));
        }
        // copy lengths: 3 is symbol 257, 12 is 265 with extra bit 1, 257 is 284 with 30, 258 is 285
        assert_eq!(
            [LENGTHS[3], LENGTHS[12], LENGTHS[257], LENGTHS[258]],
            [(257, 0, 0), (265, 1, 1), (284, 5, 30), (285, 0, 0)]
        );
    }
}
