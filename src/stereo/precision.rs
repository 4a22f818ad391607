//! How precisely a matched disparity is known at each virtual pixel, in source pixels.
//!
//! Where the virtual image samples a real camera no finer than its pixels, the matcher
//! resolves a disparity to about [`DISPARITY_SIGMA_PX`] virtual pixels. Where it upsamples
//! (one source pixel spread over several virtual ones), the matcher's precision is a
//! fraction of a *source* pixel: [`SOURCE_SIGMA_PX`] source pixels along the row, i.e. that
//! times the row stretch in virtual pixels, and it grows with the square root of the column
//! stretch as the 7-row census window covers fewer source rows. The stretch (virtual pixels
//! per source pixel) comes from the rectification maps by central differences, in both
//! cameras (the left at the pixel, the right at the matched column); the larger counts.

use super::triangulate::DISPARITY_SIGMA_PX;
use crate::error::{Error, Result};
use crate::rectify::RectificationMap;
use glam::DVec2;

/// The disparity standard deviation where the virtual image upsamples, in source pixels
/// along the row (before the column stretch's square root); fitted on rendered > 180°
/// rooms through every rectification model (README, "Dense stereo and 3D").
pub const SOURCE_SIGMA_PX: f64 = 0.04;

/// Virtual pixels per source pixel of `map` at virtual pixel (x, y): along the row (x) and
/// along the column (y), from central differences of the map (one-sided at a mask or image
/// edge). `None` where the pixel or both neighbours along an axis have no source.
pub fn stretch(map: &RectificationMap, x: u32, y: u32) -> Option<DVec2> {
    let at = |x: i64, y: i64| -> Option<DVec2> {
        if x < 0 || y < 0 || x >= map.width as i64 || y >= map.height as i64 {
            return None;
        }
        map.get(x as u32, y as u32).map(|p| DVec2::new(p[0] as f64, p[1] as f64))
    };
    let (x, y) = (x as i64, y as i64);
    let centre = at(x, y)?;
    let along = |dx: i64, dy: i64| -> Option<f64> {
        let moved = match (at(x + dx, y + dy), at(x - dx, y - dy)) {
            (Some(a), Some(b)) => 0.5 * a.distance(b),
            (Some(a), None) | (None, Some(a)) => a.distance(centre),
            (None, None) => return None,
        };
        Some(1.0 / moved)
    };
    Some(DVec2::new(along(1, 0)?, along(0, 1)?))
}

/// The disparity σ of each matched pixel (virtual pixels): uniform, or from the source
/// stretch of a rectified pair's maps (what `stereo` and [`crate::matcher::match_pair`] use).
#[derive(Debug, Clone, Copy)]
pub struct DisparitySigma<'a> {
    floor_px: f64,
    maps: Option<&'a [RectificationMap; 2]>,
}

impl<'a> DisparitySigma<'a> {
    /// The same σ (virtual pixels) at every pixel; an error unless positive and finite.
    pub fn uniform(sigma_px: f64) -> Result<Self> {
        if !(sigma_px.is_finite() && sigma_px > 0.0) {
            return Err(Error::InvalidArgument {
                name: "disparity_sigma".into(),
                message: format!("must be a positive number of pixels, got {sigma_px}"),
            });
        }
        Ok(DisparitySigma { floor_px: sigma_px, maps: None })
    }

    /// The measured model: max([`DISPARITY_SIGMA_PX`], [`SOURCE_SIGMA_PX`] · s_row · √max(1, s_col)),
    /// with the row and column stretch s of the two maps (the larger of each).
    pub fn of_maps(maps: &'a [RectificationMap; 2]) -> Self {
        DisparitySigma { floor_px: DISPARITY_SIGMA_PX, maps: Some(maps) }
    }

    /// σ of the disparity `d` matched at left virtual pixel (x, y).
    pub fn at(&self, x: u32, y: u32, d: f64) -> f64 {
        let Some(maps) = self.maps else { return self.floor_px };
        let xr = (x as f64 - d).round().clamp(0.0, (maps[1].width.max(1) - 1) as f64) as u32;
        let stretched = [stretch(&maps[0], x, y), stretch(&maps[1], xr, y)]
            .into_iter()
            .flatten()
            .fold(DVec2::ZERO, |a, b| a.max(b));
        self.floor_px.max(SOURCE_SIGMA_PX * stretched.x * stretched.y.max(1.0).sqrt())
    }
}
