//! Census transform (CPU twin): for each pixel a 48-bit signature of which of its 7×7
//! neighbours are darker than it; pixels without a source (outside the lens's field) and
//! those whose window leaves the image or the field get [`INVALID`].

/// Marks a pixel that cannot be matched.
pub const INVALID: u64 = u64::MAX;

/// Census of a gray image; `valid` marks pixels with a source.
pub fn census(gray: &[u8], valid: &[bool], width: usize, height: usize) -> Vec<u64> {
    let mut out = vec![INVALID; width * height];
    for y in 3..height.saturating_sub(3) {
        for x in 3..width.saturating_sub(3) {
            let c = gray[y * width + x];
            let mut bits = 0u64;
            let mut ok = true;
            for dy in -3i64..=3 {
                for dx in -3i64..=3 {
                    if dx == 0 && dy == 0 {
                        continue;
                    }
                    let k = (y as i64 + dy) as usize * width + (x as i64 + dx) as usize;
                    ok &= valid[k];
                    bits = (bits << 1) | u64::from(gray[k] < c);
                }
            }
            if ok {
                out[y * width + x] = bits;
            }
        }
    }
    out
}
