//! [`StereoMatcher`]: census + semi-global matching of a rectified pair on a wgpu device
//! (`shaders/sgm.wgsl`; CPU twin `stereo::cpu`). Pipelines and buffers are created once per
//! image size and disparity range, so a real-time app matches frame after frame.

use super::context::{read_buffer, GpuContext};
use super::params::SgmUniform;
use super::rectifier::{pipeline, storage_entry, uniform_entry};
use super::shaders::Kernel;
use crate::error::{Error, Result};
use crate::stereo::{SgmParams, SgmPaths};
use wgpu::util::DeviceExt;

/// Largest disparity range: 8 lanes × 8 disparities per path workgroup.
pub const MAX_DISPARITIES: usize = 64;

/// A matcher for one image size and disparity range, on the caller's device.
pub struct StereoMatcher {
    device: wgpu::Device,
    queue: wgpu::Queue,
    width: u32,
    height: u32,
    gray: [wgpu::Buffer; 2],
    disparity_left: wgpu::Buffer,
    disparity_right: wgpu::Buffer,
    costs: [wgpu::Buffer; 2],
    nd: usize,
    /// Speckle filter (size, range) and the refinement's radius, applied on the CPU to the
    /// downloaded map.
    speckle: (usize, f32),
    refine_radius: usize,
    bind_group: wgpu::BindGroup,
    pipelines: Vec<(wgpu::ComputePipeline, u32)>,
}

impl StereoMatcher {
    /// Pipelines and buffers for `width × height` pairs. Fails when the disparity range
    /// exceeds [`MAX_DISPARITIES`] or the cost volume (2 bytes per pixel and disparity) does
    /// not fit two of the device's storage bindings.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        width: u32,
        height: u32,
        params: &SgmParams,
    ) -> Result<Self> {
        let nd = params.max_disparity;
        if !(2..=MAX_DISPARITIES).contains(&nd) {
            return Err(Error::InvalidArgument {
                name: "max_disparity".into(),
                message: format!("{nd}: the GPU matcher searches 2 to {MAX_DISPARITIES} disparities"),
            });
        }
        if params.p2 > 4000 || params.p1 >= params.p2 {
            return Err(Error::InvalidArgument { name: "p1/p2".into(), message: "need p1 < p2 ≤ 4000".into() });
        }
        let ndp = (nd as u64).div_ceil(2) * 2;
        let split = height.div_ceil(2);
        let half_bytes = (split as u64 * width as u64 * ndp * 2).max(4);
        let limit = device.limits().max_storage_buffer_binding_size;
        if half_bytes > limit || half_bytes > device.limits().max_buffer_size {
            return Err(Error::Gpu(format!(
                "the cost volume of {width}×{height}×{nd} needs 2 × {} MiB; the device binds at most {} MiB",
                half_bytes >> 20,
                limit >> 20
            )));
        }
        let n = width as u64 * height as u64;
        let buffer = |label: &str, size: u64, usage: wgpu::BufferUsages| {
            device.create_buffer(&wgpu::BufferDescriptor { label: Some(label), size, usage, mapped_at_creation: false })
        };
        let st = wgpu::BufferUsages::STORAGE;
        let gray = [
            buffer("gray left", n * 4, st | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC),
            buffer("gray right", n * 4, st | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC),
        ];
        let census = [buffer("census left", n * 8, st), buffer("census right", n * 8, st)];
        let cost_usage = st | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST;
        let costs = [buffer("costs a", half_bytes, cost_usage), buffer("costs b", half_bytes, cost_usage)];
        let disparity_left = buffer("disparity left", n * 4, st | wgpu::BufferUsages::COPY_SRC);
        let disparity_right = buffer("disparity right", n * 4, st | wgpu::BufferUsages::COPY_SRC);
        let uniform = SgmUniform {
            width,
            height,
            nd: nd as u32,
            ndp: ndp as u32,
            split,
            p1: params.p1 as u32,
            p2: params.p2 as u32,
            lr_tolerance: params.lr_tolerance,
            uniqueness: params.uniqueness as u32,
            texture_threshold: params.texture_threshold,
            _pad: [0; 2],
        };
        let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("sgm uniform"),
            contents: bytemuck::bytes_of(&uniform),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let mut entries = vec![uniform_entry(0), storage_entry(1, true), storage_entry(2, true)];
        entries.extend((3..=8).map(|b| storage_entry(b, false)));
        let layout =
            device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some("sgm"), entries: &entries });
        let resources: [&wgpu::Buffer; 9] = [
            &uniform,
            &gray[0],
            &gray[1],
            &census[0],
            &census[1],
            &costs[0],
            &costs[1],
            &disparity_left,
            &disparity_right,
        ];
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("sgm"),
            layout: &layout,
            entries: &resources
                .iter()
                .enumerate()
                .map(|(i, b)| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() })
                .collect::<Vec<_>>(),
        });
        let groups = |items: u64| items.div_ceil(64) as u32;
        // one workgroup per path, one dispatch per direction (shaders/sgm.wgsl)
        let lines = width + height - 1;
        let across_rows: &[(&str, u32)] = match params.paths {
            SgmPaths::Downward => {
                &[("aggregate_columns_down", width), ("aggregate_down_right", lines), ("aggregate_down_left", lines)]
            }
            SgmPaths::Cross => &[("aggregate_columns_down", width), ("aggregate_columns_up", width)],
        };
        let pipelines =
            [("census", groups(n)), ("aggregate_rows_forward", height), ("aggregate_rows_backward", height)]
                .into_iter()
                .chain(across_rows.iter().copied())
                .chain([("disparity_right_image", groups(n)), ("disparity_left_image", groups(n))])
                .map(|(entry, g)| (pipeline(device, Kernel::Sgm, entry, &layout, &[]), g))
                .collect();
        Ok(StereoMatcher {
            speckle: (params.speckle_size, params.speckle_range),
            refine_radius: params.refine_radius,
            device: device.clone(),
            queue: queue.clone(),
            width,
            height,
            gray,
            disparity_left,
            disparity_right,
            costs,
            nd,
            bind_group,
            pipelines,
        })
    }

    /// A matcher on a headless device (lavapipe without a GPU).
    pub fn headless(width: u32, height: u32, params: &SgmParams) -> Result<(Self, GpuContext)> {
        let ctx = GpuContext::headless()?;
        Ok((Self::new(&ctx.device, &ctx.queue, width, height, params)?, ctx))
    }

    /// Upload a pair of gray images (row-major, `width × height`) with their validity
    /// masks (false: no source), match, and return the left disparity map (x_L − x_R,
    /// ∞ where unknown).
    pub fn match_gray(&self, left: (&[u8], &[bool]), right: (&[u8], &[bool])) -> Result<Vec<f32>> {
        let n = (self.width * self.height) as usize;
        for (g, v) in [left, right] {
            if g.len() != n || v.len() != n {
                return Err(Error::InvalidArgument {
                    name: "image".into(),
                    message: format!("{} pixels, the matcher was made for {}×{}", g.len(), self.width, self.height),
                });
            }
        }
        for (buf, (g, v)) in self.gray.iter().zip([left, right]) {
            let words: Vec<u32> = g.iter().zip(v).map(|(&g, &ok)| g as u32 | if ok { 0 } else { 0x100 }).collect();
            self.queue.write_buffer(buf, 0, bytemuck::cast_slice(&words));
        }
        let mut encoder = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("sgm") });
        self.encode(&mut encoder);
        self.queue.submit([encoder.finish()]);
        // the pair is here already: no download of the inputs for the refinement
        self.finish(Some((left.0, right.0)))
    }

    /// Record the matching of the pair in the input buffers into `encoder` (nothing is
    /// submitted): after [`StereoRectifier::encode_into_matcher`](super::StereoRectifier::encode_into_matcher)
    /// a frame goes rectify → match on the device; read the result with
    /// [`disparity`](Self::disparity) or keep using [`disparity_buffer`](Self::disparity_buffer).
    pub fn encode(&self, encoder: &mut wgpu::CommandEncoder) {
        for c in &self.costs {
            encoder.clear_buffer(c, 0, None);
        }
        for (p, groups) in &self.pipelines {
            let mut pass =
                encoder.begin_compute_pass(&wgpu::ComputePassDescriptor { label: None, timestamp_writes: None });
            pass.set_pipeline(p);
            pass.set_bind_group(0, &self.bind_group, &[]);
            pass.dispatch_workgroups(*groups, 1, 1);
        }
    }

    /// The left disparity map of the last match (x_L − x_R, ∞ where unknown) after the
    /// refinement on the intensities and the speckle filter, which run on the CPU on the
    /// downloaded map and pair; waits for the queue.
    pub fn disparity(&self) -> Result<Vec<f32>> {
        if self.refine_radius == 0 {
            return self.finish(None);
        }
        // the pair as the kernels saw it (rectified on the device): gray in bits 0..7
        let [l, r] = self.inputs()?.map(|words| words.iter().map(|w| *w as u8).collect::<Vec<u8>>());
        self.finish(Some((&l, &r)))
    }

    /// Download the left map and run the CPU passes: the refinement on `pair`'s intensities
    /// (when given) and the speckle filter.
    fn finish(&self, pair: Option<(&[u8], &[u8])>) -> Result<Vec<f32>> {
        let mut d = self.read(&self.disparity_left)?;
        let (w, h) = (self.width as usize, self.height as usize);
        use crate::stereo::cpu::sgm::{refine_and_filter, refine_on_intensities};
        refine_and_filter(pair, w, h, self.refine_radius, self.speckle, &mut d, refine_on_intensities);
        Ok(d)
    }

    /// The left disparities on the device: `width × height` f32, row-major, ∞ where unknown;
    /// uniqueness and texture tests applied, the intensity refinement and the speckle filter
    /// not (CPU passes: [`crate::stereo::cpu::sgm::refine_and_filter`]).
    pub fn disparity_buffer(&self) -> &wgpu::Buffer {
        &self.disparity_left
    }

    /// The pair size this matcher was made for.
    pub fn size(&self) -> [u32; 2] {
        [self.width, self.height]
    }

    /// The input buffer of one image: one u32 per pixel, gray in bits 0..7, bit 8 = no source.
    pub(crate) fn input(&self, index: usize) -> &wgpu::Buffer {
        &self.gray[index]
    }

    /// The input words of both images as the last match saw them (gray in bits 0..7, bit 8
    /// set where there is no source), for tests.
    pub fn inputs(&self) -> Result<[Vec<u32>; 2]> {
        let n = self.width as u64 * self.height as u64 * 4;
        let read = |b: &wgpu::Buffer| {
            read_buffer(&self.device, &self.queue, b, n).map(|bytes| bytemuck::cast_slice(&bytes).to_vec())
        };
        Ok([read(&self.gray[0])?, read(&self.gray[1])?])
    }

    fn read(&self, buffer: &wgpu::Buffer) -> Result<Vec<f32>> {
        let bytes = read_buffer(&self.device, &self.queue, buffer, self.width as u64 * self.height as u64 * 4)?;
        Ok(bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect())
    }

    /// The aggregated cost volume S of the last match (height × width × disparities), for tests.
    pub fn cost_volume(&self) -> Result<Vec<u16>> {
        let (w, h, nd) = (self.width as usize, self.height as usize, self.nd);
        let ndp = nd.div_ceil(2) * 2;
        let split = h.div_ceil(2);
        let mut out = vec![0u16; w * h * nd];
        for (b, rows) in [(0usize, 0..split), (1, split..h)] {
            let bytes = read_buffer(&self.device, &self.queue, &self.costs[b], self.costs[b].size())?;
            for y in rows {
                let row = y - if b == 1 { split } else { 0 };
                for x in 0..w {
                    for d in 0..nd {
                        let k = ((row * w + x) * ndp + d) * 2;
                        out[(y * w + x) * nd + d] = u16::from_le_bytes([bytes[k], bytes[k + 1]]);
                    }
                }
            }
        }
        Ok(out)
    }

    /// The right image's integer disparities of the last [`Self::match_gray`] (before the
    /// left-right check; what the check compares with).
    pub fn right_disparity(&self) -> Result<Vec<f32>> {
        self.read(&self.disparity_right)
    }
}
