//! The GPU side: WGSL kernels composed and validated with naga, uniform structs, a
//! headless context, and [`StereoRectifier`] for real-time use on a user's device.

pub(crate) mod context;
mod matcher;
pub mod params;
pub(crate) mod rectifier;
pub mod shaders;

pub use context::GpuContext;
pub use matcher::{StereoMatcher, MAX_DISPARITIES};
pub use rectifier::{storage_pipeline, PixelFormat, RectifierOptions, SamplingMode, StereoRectifier};
pub use shaders::Kernel;
