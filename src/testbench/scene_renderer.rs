//! Forward fish-eye rendering of [`Scene`] on the GPU (`shaders/render_scene.wgsl`; CPU twin
//! [`Scene::render`]): the stereo test bed and the demo's input.

use crate::camera::Camera;
use crate::error::Result;
use crate::gpu::context::{read_buffer, GpuContext};
use crate::gpu::params::{RealCameraParams, RenderParams, ShapeParams};
use crate::gpu::rectifier::{pipeline, storage_entry, uniform_entry};
use crate::gpu::shaders::Kernel;
use crate::io::image_io::Image8;
use crate::rig::StereoRig;
use crate::testbench::render_scene::{Scene, Shape};
use glam::{DMat3, DVec3};
use wgpu::util::DeviceExt;

fn shapes(scene: &Scene) -> Vec<ShapeParams> {
    let v4 = |v: DVec3, w: f64| [v.x as f32, v.y as f32, v.z as f32, w as f32];
    scene
        .shapes
        .iter()
        .enumerate()
        .map(|(i, (s, c))| {
            let (kind, a, b) = match *s {
                Shape::Sphere { centre, radius } => (0, v4(centre, radius), [0.0; 4]),
                Shape::Cuboid { min, max } => (1, v4(min, 0.0), v4(max, 0.0)),
                Shape::Room { min, max } => (2, v4(min, 0.0), v4(max, 0.0)),
            };
            ShapeParams {
                kind,
                _pad: [0; 3],
                a,
                b,
                // w: 1 for a plain surface (Scene::plain)
                colour: [c[0] as f32, c[1] as f32, c[2] as f32, if scene.is_plain(i) { 1.0 } else { 0.0 }],
            }
        })
        .collect()
}

/// Render `scene` through `cam` (axes `cam_to_world`, centre `centre`) on `ctx`: the RGB
/// image and the distance along each pixel-centre ray (∞ without a hit), as
/// [`Scene::render`] does in f64.
pub fn render_scene(
    ctx: &GpuContext,
    scene: &Scene,
    cam: &Camera,
    cam_to_world: DMat3,
    centre: DVec3,
) -> Result<(Image8, Vec<f32>)> {
    let device = &ctx.device;
    let [w, h] = cam.image_size;
    let n = (w * h) as u64;
    let row =
        |i: usize| [cam_to_world.x_axis[i] as f32, cam_to_world.y_axis[i] as f32, cam_to_world.z_axis[i] as f32, 0.0];
    let list = shapes(scene);
    let params = RenderParams {
        cam: RealCameraParams::new(cam),
        rot: [row(0), row(1), row(2)],
        centre: [centre.x as f32, centre.y as f32, centre.z as f32, 0.0],
        n_shapes: list.len() as u32,
        _pad: [0; 3],
    };
    let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("render params"),
        contents: bytemuck::bytes_of(&params),
        usage: wgpu::BufferUsages::UNIFORM,
    });
    let shape_buf = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("shapes"),
        contents: bytemuck::cast_slice(&list),
        usage: wgpu::BufferUsages::STORAGE,
    });
    let out = |label: &str| {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: n * 4,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        })
    };
    let (colour, depth) = (out("colour"), out("depth"));
    let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("render_scene"),
        entries: &[uniform_entry(0), storage_entry(1, true), storage_entry(2, false), storage_entry(3, false)],
    });
    let pipe =
        pipeline(device, Kernel::RenderScene, "render_scene", &layout, &[("CAMERA_MODEL", cam.model.gpu_id() as f64)]);
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("render_scene"),
        layout: &layout,
        entries: &[&uniform, &shape_buf, &colour, &depth]
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() })
            .collect::<Vec<_>>(),
    });
    let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("render_scene") });
    {
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: None, timestamp_writes: None });
        pass.set_pipeline(&pipe);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups(n.div_ceil(64) as u32, 1, 1);
    }
    ctx.queue.submit([encoder.finish()]);
    let words = read_buffer(device, &ctx.queue, &colour, n * 4)?;
    let dist = read_buffer(device, &ctx.queue, &depth, n * 4)?;
    let mut img = Image8::new(w, h, 3);
    for (px, c) in img.data.chunks_exact_mut(3).zip(words.chunks_exact(4)) {
        px.copy_from_slice(&c[..3]);
    }
    let depth = dist.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
    Ok((img, depth))
}

/// Both cameras of a rig, as [`Scene::render_pair`]: the left camera at the world origin.
pub fn render_scene_pair(ctx: &GpuContext, scene: &Scene, rig: &StereoRig) -> Result<([Image8; 2], Vec<f32>)> {
    let (left, depth) = render_scene(ctx, scene, &rig.left, DMat3::IDENTITY, DVec3::ZERO)?;
    let (right, _) = render_scene(ctx, scene, &rig.right, rig.relative.rotation.transpose(), rig.relative.translation)?;
    Ok(([left, right], depth))
}
