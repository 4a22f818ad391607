//! `StereoRectifier`: per-frame epipolar rectification of a pair of wgpu textures, with
//! pipelines, uniforms, look-up tables and output textures created once.

use super::context::{map_and_read, read_buffer, wait, GpuContext};
use super::params::{pipeline_constants, MapParams, RealCameraParams, RemapParams, VirtualCameraParams};
use super::shaders::Kernel;
use crate::error::{Error, Result};
use crate::io::image_io::Image8;
use crate::rectify::{RectificationMap, VirtualStereo};
use crate::rig::{Side, StereoRig};
use wgpu::util::DeviceExt;

/// How the sampling kernel finds the real pixel of each virtual pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SamplingMode {
    /// Read the look-up table built once at construction (8 bytes per virtual pixel).
    #[default]
    Lut,
    /// Evaluate eq 6 per pixel every frame: no table in memory.
    OnTheFly,
}

/// Pixel format of the input and output textures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PixelFormat {
    /// RGBA, 8 bit per channel (`Rgba8Unorm` out; any float-sampled 4-channel texture in).
    #[default]
    Rgba8,
    /// Gray, 8 bit (`R8Unorm` out; the red channel of the input is used).
    Gray8,
}

impl PixelFormat {
    pub fn texture_format(self) -> wgpu::TextureFormat {
        match self {
            PixelFormat::Rgba8 => wgpu::TextureFormat::Rgba8Unorm,
            PixelFormat::Gray8 => wgpu::TextureFormat::R8Unorm,
        }
    }

    pub fn bytes_per_pixel(self) -> u32 {
        match self {
            PixelFormat::Rgba8 => 4,
            PixelFormat::Gray8 => 1,
        }
    }

    fn channels(self) -> u32 {
        self.bytes_per_pixel()
    }
}

/// Options of a [`StereoRectifier`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RectifierOptions {
    pub mode: SamplingMode,
    pub format: PixelFormat,
}

struct SideResources {
    remap_params: wgpu::Buffer,
    lut: wgpu::Buffer,
    out_words: wgpu::Buffer,
    staging: wgpu::Buffer,
    output: wgpu::Texture,
}

/// Rectifies stereo pairs on the user's wgpu device.
///
/// ```no_run
/// # fn demo(device: &wgpu::Device, queue: &wgpu::Queue, left: &wgpu::Texture, right: &wgpu::Texture)
/// #   -> fisheye_stereo::Result<()> {
/// use fisheye_stereo::{gpu::{StereoRectifier, RectifierOptions}, RectificationModel, StereoRig,
///                      VirtualOptions, VirtualStereo};
/// let rig = StereoRig::load("calibration.json".as_ref())?;
/// let rect = VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default())?;
/// let mut rectifier = StereoRectifier::new(device, queue, &rig, &rect, RectifierOptions::default())?;
/// // every frame:
/// rectifier.rectify(left, right)?;
/// let [rect_left, rect_right] = rectifier.outputs(); // wgpu::Textures to keep using
/// # Ok(()) }
/// ```
pub struct StereoRectifier {
    device: wgpu::Device,
    queue: wgpu::Queue,
    rig: StereoRig,
    rect: VirtualStereo,
    options: RectifierOptions,
    /// Per camera: kernels specialised for its model and the rectification model.
    map_pipelines: [wgpu::ComputePipeline; 2],
    map_layout: wgpu::BindGroupLayout,
    remap_pipelines: [wgpu::ComputePipeline; 2],
    remap_layout: wgpu::BindGroupLayout,
    stride_words: u32,
    sides: [SideResources; 2],
    /// Made on first use of [`StereoRectifier::encode_into_matcher`].
    matcher_input: std::sync::OnceLock<MatcherInput>,
}

/// The sampling kernels that write the matcher's input words, with their uniforms.
struct MatcherInput {
    pipelines: [wgpu::ComputePipeline; 2],
    params: [wgpu::Buffer; 2],
}

/// `@workgroup_size(64, 4, 1)` of the kernels: wide rows suit lavapipe's SIMD lanes.
pub(crate) const WORKGROUP: [u32; 2] = [64, 4];

impl StereoRectifier {
    /// Build pipelines, uniforms and output textures on `device`, and (for
    /// [`SamplingMode::Lut`]) both look-up tables.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        rig: &StereoRig,
        rect: &VirtualStereo,
        options: RectifierOptions,
    ) -> Result<Self> {
        let [w, h] = rect.size;
        let lut_bytes = w as u64 * h as u64 * 8;
        let max = device.limits().max_storage_buffer_binding_size;
        if lut_bytes > max {
            return Err(Error::arg(
                "size",
                format!("a {w}×{h} look-up table needs {lut_bytes} bytes, the device allows {max}"),
            ));
        }
        let map_layout = storage_layout(device, "rectify_map layout", false);
        let remap_layout = storage_layout(device, "remap layout", true);
        let constants = |side: Side| pipeline_constants(rig.camera(side), rect);
        let map_pipelines =
            Side::BOTH.map(|s| pipeline(device, Kernel::RectifyMap, "rectify_map", &map_layout, &constants(s)));

        let entry = match (options.format, options.mode) {
            (PixelFormat::Rgba8, SamplingMode::Lut) => "remap_rgba_lut",
            (PixelFormat::Rgba8, SamplingMode::OnTheFly) => "remap_rgba_fly",
            (PixelFormat::Gray8, SamplingMode::Lut) => "remap_gray_lut",
            (PixelFormat::Gray8, SamplingMode::OnTheFly) => "remap_gray_fly",
        };
        let remap_pipelines = remap_pipelines(device, rig, rect, &remap_layout, entry);
        let row_bytes = w * options.format.bytes_per_pixel();
        let padded = row_bytes.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
        let stride_words = padded / 4;
        let sides = Side::BOTH.map(|side| {
            let label = |what: &str| format!("fisheye-stereo {} {what}", side.name());
            let remap_params = remap_uniform(device, rig, rect, side, stride_words, &label("remap params"));
            let lut_size = if options.mode == SamplingMode::Lut { lut_bytes } else { 8 };
            let lut = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(&label("look-up table")),
                size: lut_size,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            let out_size = padded as u64 * h as u64;
            let out_words = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(&label("output rows")),
                size: out_size,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            });
            let staging = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(&label("output staging")),
                size: out_size,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let output = device.create_texture(&wgpu::TextureDescriptor {
                label: Some(&label("rectified")),
                size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: options.format.texture_format(),
                usage: wgpu::TextureUsages::TEXTURE_BINDING
                    | wgpu::TextureUsages::COPY_DST
                    | wgpu::TextureUsages::COPY_SRC,
                view_formats: &[],
            });
            SideResources { remap_params, lut, out_words, staging, output }
        });
        let rectifier = StereoRectifier {
            device: device.clone(),
            queue: queue.clone(),
            rig: rig.clone(),
            rect: rect.clone(),
            options,
            map_pipelines,
            map_layout,
            remap_pipelines,
            remap_layout,
            stride_words,
            sides,
            matcher_input: std::sync::OnceLock::new(),
        };
        if options.mode == SamplingMode::Lut {
            rectifier.build_luts()?;
        }
        Ok(rectifier)
    }

    /// Open a headless adapter and build a rectifier on it.
    pub fn headless(rig: &StereoRig, rect: &VirtualStereo, options: RectifierOptions) -> Result<(Self, GpuContext)> {
        let ctx = GpuContext::headless()?;
        let r = Self::new(&ctx.device, &ctx.queue, rig, rect, options)?;
        Ok((r, ctx))
    }

    pub fn virtual_camera(&self) -> &VirtualStereo {
        &self.rect
    }

    pub fn options(&self) -> RectifierOptions {
        self.options
    }

    /// (Re)build both look-up tables with the map kernel and wait for them. Called by
    /// [`new`](Self::new) in LUT mode; public so the build can be timed.
    pub fn build_luts(&self) -> Result<()> {
        if self.options.mode != SamplingMode::Lut {
            return Ok(());
        }
        let mut encoder = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("luts") });
        for side in Side::BOTH {
            self.encode_map(&mut encoder, side, &self.sides[side as usize].lut);
        }
        self.queue.submit([encoder.finish()]);
        wait(&self.device)
    }

    fn encode_map(&self, encoder: &mut wgpu::CommandEncoder, side: Side, target: &wgpu::Buffer) {
        let params = MapParams {
            virt: VirtualCameraParams::new(&self.rect, side),
            real: RealCameraParams::new(self.rig.camera(side)),
        };
        let params = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("rectify_map params"),
            contents: bytemuck::bytes_of(&params),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("rectify_map bind group"),
            layout: &self.map_layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: params.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: target.as_entire_binding() },
            ],
        });
        let mut pass = encoder
            .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("rectify_map"), timestamp_writes: None });
        pass.set_bind_group(0, &bind, &[]);
        let [w, h] = self.rect.size;
        pass.set_pipeline(&self.map_pipelines[side as usize]);
        pass.dispatch_workgroups(w.div_ceil(WORKGROUP[0]), h.div_ceil(WORKGROUP[1]), 1);
    }

    /// The look-up tables of both cameras, computed by the map kernel (in on-the-fly mode
    /// into temporary buffers).
    pub fn maps(&self) -> Result<[RectificationMap; 2]> {
        let [w, h] = self.rect.size;
        let bytes = w as u64 * h as u64 * 8;
        let mut out = Vec::new();
        for side in Side::BOTH {
            let data = if self.options.mode == SamplingMode::Lut {
                read_buffer(&self.device, &self.queue, &self.sides[side as usize].lut, bytes)?
            } else {
                let tmp = self.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("temporary map"),
                    size: bytes,
                    usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                    mapped_at_creation: false,
                });
                let mut encoder = self.device.create_command_encoder(&Default::default());
                self.encode_map(&mut encoder, side, &tmp);
                self.queue.submit([encoder.finish()]);
                read_buffer(&self.device, &self.queue, &tmp, bytes)?
            };
            let xy: Vec<[f32; 2]> = bytemuck::cast_slice(&data).to_vec();
            out.push(RectificationMap { width: w, height: h, xy });
        }
        Ok([out.remove(0), out.remove(0)])
    }

    fn check_input(&self, side: Side, texture: &wgpu::Texture) -> Result<()> {
        let cam = self.rig.camera(side);
        let size = texture.size();
        if [size.width, size.height] != cam.image_size {
            return Err(Error::arg(
                side.name(),
                format!(
                    "texture is {}×{}, the calibration says {}×{}",
                    size.width, size.height, cam.image_size[0], cam.image_size[1]
                ),
            ));
        }
        if !texture.usage().contains(wgpu::TextureUsages::TEXTURE_BINDING) {
            return Err(Error::arg(side.name(), "texture lacks TextureUsages::TEXTURE_BINDING"));
        }
        if !matches!(
            texture.format().sample_type(None, None),
            Some(wgpu::TextureSampleType::Float { filterable: true })
        ) {
            return Err(Error::arg(
                side.name(),
                format!("texture format {:?} is not a float format", texture.format()),
            ));
        }
        Ok(())
    }

    /// Record the rectification of a pair into `encoder` (sampling kernel, then the copy
    /// into the output textures). Nothing is submitted.
    pub fn encode(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        left: &wgpu::Texture,
        right: &wgpu::Texture,
    ) -> Result<()> {
        self.check_input(Side::Left, left)?;
        self.check_input(Side::Right, right)?;
        let [w, h] = self.rect.size;
        let binds: Vec<wgpu::BindGroup> = [left, right]
            .iter()
            .zip(&self.sides)
            .map(|(tex, res)| {
                let view = tex.create_view(&wgpu::TextureViewDescriptor::default());
                self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("remap bind group"),
                    layout: &self.remap_layout,
                    entries: &[
                        wgpu::BindGroupEntry { binding: 0, resource: res.remap_params.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(&view) },
                        wgpu::BindGroupEntry { binding: 2, resource: res.lut.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 3, resource: res.out_words.as_entire_binding() },
                    ],
                })
            })
            .collect();
        {
            let mut pass = encoder
                .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("remap"), timestamp_writes: None });
            let groups_x = match self.options.format {
                PixelFormat::Rgba8 => w.div_ceil(WORKGROUP[0]),
                PixelFormat::Gray8 => w.div_ceil(4).div_ceil(WORKGROUP[0]),
            };
            for (bind, pipeline) in binds.iter().zip(&self.remap_pipelines) {
                pass.set_pipeline(pipeline);
                pass.set_bind_group(0, bind, &[]);
                pass.dispatch_workgroups(groups_x, h.div_ceil(WORKGROUP[1]), 1);
            }
        }
        for res in &self.sides {
            encoder.copy_buffer_to_texture(
                wgpu::TexelCopyBufferInfo {
                    buffer: &res.out_words,
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: 0,
                        bytes_per_row: Some(self.stride_words * 4),
                        rows_per_image: Some(h),
                    },
                },
                res.output.as_image_copy(),
                wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
            );
        }
        Ok(())
    }

    /// Record the rectification of a gray pair straight into `matcher`'s inputs (gray value
    /// and no-source flag per pixel, what [`StereoMatcher::match_gray`] uploads), so a frame
    /// goes rectify → match without leaving the device:
    ///
    /// ```no_run
    /// # fn frame(device: &wgpu::Device, queue: &wgpu::Queue, rectifier: &fisheye_stereo::gpu::StereoRectifier,
    /// #          matcher: &fisheye_stereo::gpu::StereoMatcher, left: &wgpu::Texture, right: &wgpu::Texture)
    /// #   -> fisheye_stereo::Result<()> {
    /// let mut encoder = device.create_command_encoder(&Default::default());
    /// rectifier.encode_into_matcher(&mut encoder, left, right, matcher)?;
    /// matcher.encode(&mut encoder);
    /// queue.submit([encoder.finish()]);
    /// let disparity = matcher.disparity()?; // or keep matcher.disparity_buffer() on the GPU
    /// # Ok(()) }
    /// ```
    ///
    /// Needs [`PixelFormat::Gray8`] and a matcher of the virtual size on the same device. The
    /// output textures are not written. Nothing is submitted.
    ///
    /// [`StereoMatcher::match_gray`]: super::StereoMatcher::match_gray
    pub fn encode_into_matcher(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        left: &wgpu::Texture,
        right: &wgpu::Texture,
        matcher: &super::StereoMatcher,
    ) -> Result<()> {
        if self.options.format != PixelFormat::Gray8 {
            return Err(Error::arg("format", "rectifying into a matcher needs a PixelFormat::Gray8 rectifier"));
        }
        if matcher.size() != self.rect.size {
            let ([mw, mh], [w, h]) = (matcher.size(), self.rect.size);
            return Err(Error::arg("matcher", format!("made for {mw}×{mh}, the virtual images are {w}×{h}")));
        }
        self.check_input(Side::Left, left)?;
        self.check_input(Side::Right, right)?;
        let input = self.matcher_input.get_or_init(|| self.make_matcher_input());
        let [w, h] = self.rect.size;
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("remap into matcher"),
            timestamp_writes: None,
        });
        for (i, tex) in [left, right].into_iter().enumerate() {
            let view = tex.create_view(&wgpu::TextureViewDescriptor::default());
            let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("remap into matcher bind group"),
                layout: &self.remap_layout,
                entries: &[
                    wgpu::BindGroupEntry { binding: 0, resource: input.params[i].as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(&view) },
                    wgpu::BindGroupEntry { binding: 2, resource: self.sides[i].lut.as_entire_binding() },
                    wgpu::BindGroupEntry { binding: 3, resource: matcher.input(i).as_entire_binding() },
                ],
            });
            pass.set_pipeline(&input.pipelines[i]);
            pass.set_bind_group(0, &bind, &[]);
            pass.dispatch_workgroups(w.div_ceil(WORKGROUP[0]), h.div_ceil(WORKGROUP[1]), 1);
        }
        Ok(())
    }

    fn make_matcher_input(&self) -> MatcherInput {
        let entry = match self.options.mode {
            SamplingMode::Lut => "remap_gray_words_lut",
            SamplingMode::OnTheFly => "remap_gray_words_fly",
        };
        let pipelines = remap_pipelines(&self.device, &self.rig, &self.rect, &self.remap_layout, entry);
        // one word per pixel, rows back to back
        let params = Side::BOTH.map(|s| {
            remap_uniform(&self.device, &self.rig, &self.rect, s, self.rect.size[0], "remap into matcher params")
        });
        MatcherInput { pipelines, params }
    }

    /// Rectify a pair of textures (sizes as in the calibration) and submit; the result is
    /// in [`outputs`](Self::outputs) once the queue has run. Does not wait.
    pub fn rectify(&self, left: &wgpu::Texture, right: &wgpu::Texture) -> Result<wgpu::SubmissionIndex> {
        let mut encoder =
            self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("rectify") });
        self.encode(&mut encoder, left, right)?;
        Ok(self.queue.submit([encoder.finish()]))
    }

    /// The rectified left and right textures (`Rgba8Unorm` or `R8Unorm`, the virtual size).
    pub fn outputs(&self) -> [&wgpu::Texture; 2] {
        [&self.sides[0].output, &self.sides[1].output]
    }

    /// Wait for the device to finish all submitted work.
    pub fn wait(&self) -> Result<()> {
        wait(&self.device)
    }

    /// Upload an 8-bit image as an input texture of this rectifier's format (RGB and gray
    /// become RGBA for [`PixelFormat::Rgba8`]; for [`PixelFormat::Gray8`] the image must be gray).
    pub fn upload(&self, img: &Image8) -> Result<wgpu::Texture> {
        let data = match (self.options.format, img.channels) {
            (PixelFormat::Rgba8, 4) => std::borrow::Cow::Borrowed(img),
            (PixelFormat::Rgba8, _) => std::borrow::Cow::Owned(img.to_rgba()),
            (PixelFormat::Gray8, 1) => std::borrow::Cow::Borrowed(img),
            (PixelFormat::Gray8, _) => return Err(Error::arg("image", "the gray rectifier needs a one-channel image")),
        };
        let size = wgpu::Extent3d { width: img.width, height: img.height, depth_or_array_layers: 1 };
        let texture = self.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("fisheye-stereo input"),
            size,
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: self.options.format.texture_format(),
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        self.write_texture(&texture, &data)?;
        Ok(texture)
    }

    /// Overwrite an input texture made by [`upload`](Self::upload) with a new frame.
    pub fn write_texture(&self, texture: &wgpu::Texture, img: &Image8) -> Result<()> {
        if img.channels != self.options.format.channels() {
            return Err(Error::arg(
                "image",
                format!("expected {} channels, got {}", self.options.format.channels(), img.channels),
            ));
        }
        self.queue.write_texture(
            texture.as_image_copy(),
            &img.data,
            wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(img.width * img.channels),
                rows_per_image: Some(img.height),
            },
            wgpu::Extent3d { width: img.width, height: img.height, depth_or_array_layers: 1 },
        );
        Ok(())
    }

    /// Read the last rectified pair back (waits for the queue). RGBA or gray, as the format.
    pub fn download(&self) -> Result<[Image8; 2]> {
        let mut encoder =
            self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("download") });
        for res in &self.sides {
            encoder.copy_buffer_to_buffer(&res.out_words, 0, &res.staging, 0, res.out_words.size());
        }
        self.queue.submit([encoder.finish()]);
        let [w, h] = self.rect.size;
        let ch = self.options.format.channels();
        let row = (w * ch) as usize;
        let mut out = Vec::new();
        for res in &self.sides {
            let bytes = map_and_read(&self.device, &res.staging)?;
            let mut img = Image8::new(w, h, ch);
            for (y, dst) in img.data.chunks_exact_mut(row).enumerate() {
                let start = y * self.stride_words as usize * 4;
                dst.copy_from_slice(&bytes[start..start + row]);
            }
            out.push(img);
        }
        Ok([out.remove(0), out.remove(0)])
    }

    /// Upload, rectify and download a pair of images in one call.
    pub fn rectify_images(&self, left: &Image8, right: &Image8) -> Result<[Image8; 2]> {
        let l = self.upload(left)?;
        let r = self.upload(right)?;
        self.rectify(&l, &r)?;
        self.download()
    }
}

/// The sampling kernel `entry` for both cameras, specialised for each camera's model.
fn remap_pipelines(
    device: &wgpu::Device,
    rig: &StereoRig,
    rect: &VirtualStereo,
    layout: &wgpu::BindGroupLayout,
    entry: &str,
) -> [wgpu::ComputePipeline; 2] {
    Side::BOTH.map(|s| pipeline(device, Kernel::Remap, entry, layout, &pipeline_constants(rig.camera(s), rect)))
}

/// The sampling kernel's uniform for one camera, output rows `stride` words apart.
fn remap_uniform(
    device: &wgpu::Device,
    rig: &StereoRig,
    rect: &VirtualStereo,
    side: Side,
    stride: u32,
    label: &str,
) -> wgpu::Buffer {
    let params = RemapParams {
        virt: VirtualCameraParams::new(rect, side),
        real: RealCameraParams::new(rig.camera(side)),
        stride,
        _pad: [0; 3],
    };
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: bytemuck::bytes_of(&params),
        usage: wgpu::BufferUsages::UNIFORM,
    })
}

/// A compute-stage storage-buffer binding.
pub(crate) fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    buffer_entry(binding, wgpu::BufferBindingType::Storage { read_only })
}

/// A compute-stage uniform-buffer binding.
pub(crate) fn uniform_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    buffer_entry(binding, wgpu::BufferBindingType::Uniform)
}

/// A compute-stage binding of a float-sampled 2D texture (read with `textureLoad`).
pub(crate) fn texture_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Texture {
            sample_type: wgpu::TextureSampleType::Float { filterable: true },
            view_dimension: wgpu::TextureViewDimension::D2,
            multisampled: false,
        },
        count: None,
    }
}

fn buffer_entry(binding: u32, ty: wgpu::BufferBindingType) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer { ty, has_dynamic_offset: false, min_binding_size: None },
        count: None,
    }
}

fn storage_layout(device: &wgpu::Device, label: &str, remap: bool) -> wgpu::BindGroupLayout {
    let storage = storage_entry;
    let uniform = uniform_entry(0);
    let entries: Vec<wgpu::BindGroupLayoutEntry> = if remap {
        vec![uniform, texture_entry(1), storage(2, true), storage(3, false)]
    } else {
        vec![uniform, storage(1, false)]
    };
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(label), entries: &entries })
}

pub(crate) fn pipeline(
    device: &wgpu::Device,
    kernel: Kernel,
    entry: &str,
    layout: &wgpu::BindGroupLayout,
    constants: &[(&str, f64)],
) -> wgpu::ComputePipeline {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(kernel.name()),
        source: wgpu::ShaderSource::Wgsl(kernel.source().into()),
    });
    let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(entry),
        bind_group_layouts: &[Some(layout)],
        immediate_size: 0,
    });
    device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(entry),
        layout: Some(&pipeline_layout),
        module: &module,
        entry_point: Some(entry),
        compilation_options: wgpu::PipelineCompilationOptions { constants, ..Default::default() },
        cache: None,
    })
}

/// A compute pipeline with an explicit layout of storage buffers only (bindings 0..n,
/// the first `n_read` read-only), used by test kernels.
pub fn storage_pipeline(
    device: &wgpu::Device,
    kernel: Kernel,
    entry: &str,
    read_only: &[bool],
) -> (wgpu::ComputePipeline, wgpu::BindGroupLayout) {
    let entries: Vec<_> = read_only.iter().enumerate().map(|(i, &ro)| storage_entry(i as u32, ro)).collect();
    let layout =
        device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(entry), entries: &entries });
    (pipeline(device, kernel, entry, &layout, &[]), layout)
}
