//! The WGSL sources and their composition. WGSL has no `#include`, so each kernel is
//! the concatenation of the library files it needs, in dependency order.

use crate::error::{Error, Result};

/// Library files (functions and structs, no entry points), in dependency order.
pub const TRIG_WGSL: &str = include_str!("../../shaders/trig.wgsl");
pub const CAMERA_WGSL: &str = include_str!("../../shaders/camera.wgsl");
pub const VIRTUAL_WGSL: &str = include_str!("../../shaders/virtual.wgsl");
/// Kernel files.
pub const RECTIFY_MAP_WGSL: &str = include_str!("../../shaders/rectify_map.wgsl");
pub const REMAP_WGSL: &str = include_str!("../../shaders/remap.wgsl");
pub const TRIG_TEST_WGSL: &str = include_str!("../../shaders/trig_test.wgsl");
pub const SGM_WGSL: &str = include_str!("../../shaders/sgm.wgsl");
pub const RENDER_SCENE_WGSL: &str = include_str!("../../shaders/render_scene.wgsl");
pub const BENCH_FLOOR_WGSL: &str = include_str!("../../shaders/bench_floor.wgsl");

/// The compute kernels of this crate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kernel {
    /// `shaders/rectify_map.wgsl`: the look-up table (CPU twin: `rectify::cpu::rectify_map`).
    RectifyMap,
    /// `shaders/remap.wgsl`: bilinear sampling (CPU twin: `rectify::cpu::remap`).
    Remap,
    /// `shaders/trig_test.wgsl`: evaluates the WGSL trigonometry for tests.
    TrigTest,
    /// `shaders/sgm.wgsl`: census and semi-global matching (CPU twin: `stereo::cpu`).
    Sgm,
    /// `shaders/render_scene.wgsl`: forward fish-eye rendering of the stereo test scene
    /// (CPU twin: `testbench::render_scene::Scene::render`).
    RenderScene,
    /// `shaders/bench_floor.wgsl`: lower bounds of the sampling kernel for `bench` (no twin:
    /// it measures, its output is not used).
    BenchFloor,
}

impl Kernel {
    pub const ALL: [Kernel; 6] =
        [Kernel::RectifyMap, Kernel::Remap, Kernel::TrigTest, Kernel::Sgm, Kernel::RenderScene, Kernel::BenchFloor];

    pub fn name(self) -> &'static str {
        match self {
            Kernel::RectifyMap => "rectify_map",
            Kernel::Remap => "remap",
            Kernel::TrigTest => "trig_test",
            Kernel::Sgm => "sgm",
            Kernel::RenderScene => "render_scene",
            Kernel::BenchFloor => "bench_floor",
        }
    }

    /// The files composed into this kernel, in order (file name, text).
    pub fn parts(self) -> Vec<(&'static str, &'static str)> {
        let library = vec![("trig.wgsl", TRIG_WGSL), ("camera.wgsl", CAMERA_WGSL), ("virtual.wgsl", VIRTUAL_WGSL)];
        match self {
            Kernel::RectifyMap => [library, vec![("rectify_map.wgsl", RECTIFY_MAP_WGSL)]].concat(),
            Kernel::Remap => [library, vec![("remap.wgsl", REMAP_WGSL)]].concat(),
            Kernel::TrigTest => vec![("trig.wgsl", TRIG_WGSL), ("trig_test.wgsl", TRIG_TEST_WGSL)],
            Kernel::Sgm => vec![("sgm.wgsl", SGM_WGSL)],
            Kernel::BenchFloor => vec![("bench_floor.wgsl", BENCH_FLOOR_WGSL)],
            Kernel::RenderScene => {
                vec![("trig.wgsl", TRIG_WGSL), ("camera.wgsl", CAMERA_WGSL), ("render_scene.wgsl", RENDER_SCENE_WGSL)]
            }
        }
    }

    /// The composed WGSL source.
    pub fn source(self) -> String {
        self.parts().iter().map(|(_, text)| *text).collect::<Vec<_>>().join("\n")
    }
}

/// Parse and validate WGSL with naga, as wgpu will; the error names the kernel.
pub fn validate(name: &str, source: &str) -> Result<(naga::Module, naga::valid::ModuleInfo)> {
    let module = naga::front::wgsl::parse_str(source)
        .map_err(|e| Error::Gpu(format!("{name}: WGSL parse error: {}", e.emit_to_string(source))))?;
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::default())
        .validate(&module)
        .map_err(|e| Error::Gpu(format!("{name}: WGSL validation error: {}", e.emit_to_string(source))))?;
    Ok((module, info))
}
