//! Epipolar rectification (section 3): rectification models, the virtual stereo camera,
//! and the CPU twins of the GPU kernels.

pub mod cpu;
mod model;
mod virtual_camera;

pub use model::RectificationModel;
pub use virtual_camera::{
    stretch_at, VirtualOptions, VirtualStereo, DEFAULT_MAX_STRETCH, MAX_VIRTUAL_SIDE, RECTIFICATION_FORMAT,
};

use crate::io::pfm::FloatImage;

/// Value of both map coordinates where a virtual pixel has no source (FORMATS.md).
pub const NO_SOURCE: f32 = -1.0;

/// A rectification look-up table: for each virtual pixel the real pixel it samples,
/// interleaved (x, y), rows top to bottom; (−1, −1) where there is none.
#[derive(Debug, Clone, PartialEq)]
pub struct RectificationMap {
    pub width: u32,
    pub height: u32,
    pub xy: Vec<[f32; 2]>,
}

impl RectificationMap {
    /// Per virtual pixel (row-major), whether it has a source in the real image.
    pub fn source_mask(&self) -> Vec<bool> {
        self.xy.iter().map(|p| p[0] >= 0.0).collect()
    }

    pub fn get(&self, x: u32, y: u32) -> Option<[f32; 2]> {
        let v = self.xy[(y * self.width + x) as usize];
        (v[0] >= 0.0).then_some(v)
    }

    /// The x map as a float image (for PFM / `cv2.remap`).
    pub fn map_x(&self) -> FloatImage {
        FloatImage::new(self.width, self.height, self.xy.iter().map(|v| v[0]).collect())
    }

    /// The y map as a float image.
    pub fn map_y(&self) -> FloatImage {
        FloatImage::new(self.width, self.height, self.xy.iter().map(|v| v[1]).collect())
    }

    /// Fraction of virtual pixels with a source.
    pub fn coverage(&self) -> f64 {
        self.xy.iter().filter(|v| v[0] >= 0.0).count() as f64 / self.xy.len().max(1) as f64
    }
}
