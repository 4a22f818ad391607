//! Uniform structs shared with WGSL: `#[repr(C)]` + bytemuck, laid out exactly as the
//! structs of `shaders/camera.wgsl`, `virtual.wgsl` and the kernels (a test checks the
//! offsets against naga's reflection). The models are not here: they are the pipeline
//! constants `CAMERA_MODEL` and `VIRTUAL_MODEL` ([`pipeline_constants`]).

/// The override constants that specialise a kernel for one camera and one rectification model.
pub fn pipeline_constants(cam: &Camera, rect: &VirtualStereo) -> [(&'static str, f64); 2] {
    [("CAMERA_MODEL", cam.model.gpu_id() as f64), ("VIRTUAL_MODEL", rect.model.gpu_id() as f64)]
}

use crate::camera::Camera;
use crate::rectify::VirtualStereo;
use crate::rig::Side;
use bytemuck::{Pod, Zeroable};

/// `struct RealCamera` of `shaders/camera.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct RealCameraParams {
    pub width: u32,
    pub height: u32,
    pub _pad0: [u32; 2],
    pub c: [f32; 2],
    pub h: [f32; 2],
    /// k1, k2, k3, p1.
    pub k: [f32; 4],
    pub p2: f32,
    pub k4: f32,
    /// cos of the trusted field's half angle ([`Camera::max_angle`]): rays with
    /// Z < |X| · cos_max_angle have no image; −2 where the model's own domain is the limit.
    pub cos_max_angle: f32,
    pub _pad1: f32,
    /// The model's shape (ucm ξ; eucm α, β; ds ξ, α).
    pub shape: [f32; 2],
    pub _pad2: [f32; 2],
}

/// `struct VirtualCamera` of `shaders/virtual.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct VirtualCameraParams {
    pub width: u32,
    pub height: u32,
    pub _pad0: [u32; 2],
    pub c: [f32; 2],
    pub h: [f32; 2],
    /// Rows of R_{C,V}, padded to vec4.
    pub rot: [[f32; 4]; 3],
}

/// `struct MapParams` of `shaders/rectify_map.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct MapParams {
    pub virt: VirtualCameraParams,
    pub real: RealCameraParams,
}

/// `struct RemapParams` of `shaders/remap.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct RemapParams {
    pub virt: VirtualCameraParams,
    pub real: RealCameraParams,
    /// Output row stride in u32 words.
    pub stride: u32,
    pub _pad: [u32; 3],
}

impl RealCameraParams {
    pub fn new(cam: &Camera) -> Self {
        let d = &cam.distortion;
        RealCameraParams {
            width: cam.image_size[0],
            height: cam.image_size[1],
            _pad0: [0; 2],
            c: [cam.cx as f32, cam.cy as f32],
            h: [cam.xh as f32, cam.yh as f32],
            k: [d.k1 as f32, d.k2 as f32, d.k3 as f32, d.p1 as f32],
            p2: d.p2 as f32,
            k4: d.k4 as f32,
            cos_max_angle: cam.cos_max_angle().map_or(-2.0, |c| c as f32),
            _pad1: 0.0,
            shape: [cam.shape[0] as f32, cam.shape[1] as f32],
            _pad2: [0.0; 2],
        }
    }
}

impl VirtualCameraParams {
    pub fn new(rect: &VirtualStereo, side: Side) -> Self {
        let r = rect.rotation(side);
        let row = |i: usize| [r.x_axis[i] as f32, r.y_axis[i] as f32, r.z_axis[i] as f32, 0.0];
        VirtualCameraParams {
            width: rect.size[0],
            height: rect.size[1],
            _pad0: [0; 2],
            c: [rect.cx as f32, rect.cy as f32],
            h: [rect.xh as f32, rect.yh as f32],
            rot: [row(0), row(1), row(2)],
        }
    }
}

/// `FloorParams` of `shaders/bench_floor.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct FloorParams {
    pub width: u32,
    pub height: u32,
    pub src_width: u32,
    pub src_height: u32,
}

/// `SgmUniform` of `shaders/sgm.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct SgmUniform {
    pub width: u32,
    pub height: u32,
    pub nd: u32,
    pub ndp: u32,
    pub split: u32,
    pub p1: u32,
    pub p2: u32,
    pub lr_tolerance: f32,
    /// Percent; 0 off (SgmParams::uniqueness).
    pub uniqueness: u32,
    /// 0 off (SgmParams::texture_threshold).
    pub texture_threshold: u32,
    pub _pad: [u32; 2],
}

/// `RenderParams` of `shaders/render_scene.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct RenderParams {
    pub cam: RealCameraParams,
    /// Rows of cam_to_world (xyz, w unused).
    pub rot: [[f32; 4]; 3],
    pub centre: [f32; 4],
    pub n_shapes: u32,
    pub _pad: [u32; 3],
}

/// `Shape` of `shaders/render_scene.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ShapeParams {
    /// 0 sphere, 1 box, 2 room (box seen from inside).
    pub kind: u32,
    pub _pad: [u32; 3],
    /// Sphere: centre and radius; box/room: min corner.
    pub a: [f32; 4],
    /// Box/room: max corner.
    pub b: [f32; 4],
    pub colour: [f32; 4],
}
