//! The GPU side: WGSL kernels composed and validated with naga, uniform structs, a
//! headless context, and [`StereoRectifier`] for real-time use on a user's device.

mod context;
pub mod floor;
mod matcher;
pub mod params;
mod rectifier;
pub mod scene_renderer;
pub mod shaders;
pub mod trig;

pub use context::GpuContext;
pub use matcher::{StereoMatcher, MAX_DISPARITIES};
pub use rectifier::{storage_pipeline, PixelFormat, RectifierOptions, SamplingMode, StereoRectifier};
pub use shaders::Kernel;
