//! CPU twins of the WGSL kernels, one file per kernel, under the kernel's name.
//! `rectify_map` is the f64 reference of `shaders/rectify_map.wgsl`; `remap` is the
//! twin of `shaders/remap.wgsl`; `lut` is the CPU backend's fixed-point table, tested
//! against `remap`.

pub mod lut;
pub mod rectify_map;
pub mod remap;

pub use lut::{CpuLut, RemapKernel};
pub use rectify_map::{rectify_map, rectify_map_pixel};
pub use remap::{remap, remap_on_the_fly};
