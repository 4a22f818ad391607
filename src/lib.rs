//! # fisheye-stereo
//!
//! Calibration and epipolar rectification of fish-eye stereo rigs after Abraham &
//! Förstner, *Fish-Eye-Stereo Calibration and Epipolar Rectification*, with the
//! rectification maps evaluated by WGSL compute shaders on any wgpu device (lavapipe
//! included) and a CPU twin in f64 for every kernel.
// unsafe only in stereo::fast, rectify::cpu::lut and calib::bundle: calling their AVX2 builds
// after the CPU check, the table's gathers (whose offsets are checked against the image
// first) and the sums' streaming stores (at a checked 32-byte boundary)
#![deny(unsafe_code)]

pub mod camera;
pub mod error;
pub mod interop;
pub mod io;
pub mod rectify;
pub mod rig;

pub use camera::{Camera, Distortion, ProjectionModel};
pub use error::{Error, Result};
pub use io::image_io::Image8;
pub use rectify::{RectificationMap, RectificationModel, VirtualOptions, VirtualStereo};
pub use rig::{RelativeOrientation, Side, StereoRig};
pub mod backend;
pub mod calib;
pub mod detect;
pub mod gpu;
pub mod matcher;
pub mod pipeline;
pub mod stereo;
#[cfg(feature = "testbench")]
pub mod testbench;
