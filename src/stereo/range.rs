//! How far the disparity search reaches, said in the user's terms: pixels of the virtual
//! camera, an angle of parallax, or the nearest distance the scene comes to; and how many
//! matches sit at the limit of the range (a scene closer than it reaches).

use crate::error::{Error, Result};
use crate::io::pfm::FloatImage;
use crate::rectify::VirtualStereo;
use std::str::FromStr;

/// The largest disparity searched, as given: `64` (virtual pixels), `8deg` (the parallax
/// angle ψ_L − ψ_R) or `300mm` / `30cm` / `0.3m` (the nearest distance to reach, in the
/// calibration's target units read as mm, which every import and `calibrate` use).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DisparityRange {
    Pixels(f64),
    Degrees(f64),
    NearestMm(f64),
}

fn invalid(message: String) -> Error {
    Error::InvalidArgument { name: "max_disparity".into(), message }
}

impl FromStr for DisparityRange {
    type Err = Error;

    fn from_str(s: &str) -> Result<DisparityRange> {
        let text = s.trim().to_ascii_lowercase();
        let number = |t: &str, what: &str| -> Result<f64> {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v > 0.0)
                .ok_or_else(|| invalid(format!("`{s}` is not {what} (e.g. 64, 8deg or 300mm)")))
        };
        if let Some(deg) = text.strip_suffix("deg") {
            return Ok(DisparityRange::Degrees(number(deg, "an angle")?));
        }
        for (suffix, scale) in [("mm", 1.0), ("cm", 10.0), ("m", 1000.0)] {
            if let Some(d) = text.strip_suffix(suffix) {
                return Ok(DisparityRange::NearestMm(number(d, "a distance")? * scale));
            }
        }
        Ok(DisparityRange::Pixels(number(&text, "a number of pixels")?))
    }
}

/// Pixels of parallax per radian in `rect` (along its rows).
fn px_per_radian(rect: &VirtualStereo) -> f64 {
    rect.cx * rect.model.angular_scale().x
}

impl DisparityRange {
    /// The largest disparity in virtual pixels of `rect`: an angle at its row scale, a
    /// distance D by the parallax 2·atan(B / 2D) of a point D away at right angles to the
    /// baseline B (points elsewhere have less parallax at that distance), rounded up; 2 to
    /// 1024.
    pub fn pixels(&self, rect: &VirtualStereo) -> Result<usize> {
        let px = match *self {
            DisparityRange::Pixels(px) => px,
            DisparityRange::Degrees(deg) => (deg.to_radians() * px_per_radian(rect)).ceil(),
            DisparityRange::NearestMm(d) => (parallax(rect.baseline, d) * px_per_radian(rect)).ceil(),
        };
        if !(2.0..=1024.0).contains(&px) {
            return Err(invalid(format!("{px} pixels: use 2 to 1024")));
        }
        Ok(px as usize)
    }
}

/// The parallax angle (radians) of a point `distance` away at right angles to the baseline.
fn parallax(baseline: f64, distance: f64) -> f64 {
    2.0 * (0.5 * baseline / distance).atan()
}

/// The nearest distance (target units) that `pixels` disparities of `rect` reach at right
/// angles to the baseline: B / (2 tan(δ / 2)), δ the parallax of that many pixels.
pub fn nearest_distance(rect: &VirtualStereo, pixels: usize) -> f64 {
    let delta = pixels as f64 / px_per_radian(rect);
    0.5 * rect.baseline / (0.5 * delta).tan()
}

/// The fraction of the matched pixels of `disparity` at the limit of a search up to
/// `max_disparity` (within one pixel of it): where it is large, the scene comes closer than
/// the range reaches and those matches are the nearest the search could give, not the truth.
pub fn at_range_limit(disparity: &FloatImage, max_disparity: usize) -> f64 {
    let limit = max_disparity as f32 - 1.0;
    let (mut matched, mut at_limit) = (0usize, 0usize);
    for d in disparity.data.iter().filter(|d| d.is_finite()) {
        matched += 1;
        at_limit += usize::from(*d >= limit - 0.5);
    }
    at_limit as f64 / matched.max(1) as f64
}

/// Above this fraction of the matches at the range's limit, `stereo` and `match` say so.
pub const RANGE_LIMIT_NOTE: f64 = 0.01;
