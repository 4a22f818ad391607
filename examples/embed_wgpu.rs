//! Embedding `StereoRectifier` in a wgpu application: the app owns the device, the queue
//! and the camera textures; the rectifier is built once and rectifies every frame into
//! output textures the app keeps using (here: copied into a buffer and saved).
//!
//! With `--match`, also rectify a gray pair straight into a `StereoMatcher` (no readback
//! between rectification and matching) and report the matched pixels.
//!
//! cargo run --release --example embed_wgpu -- [calibration.json] [--match]

use fisheye_stereo::gpu::{PixelFormat, RectifierOptions, SamplingMode, StereoMatcher, StereoRectifier};
use fisheye_stereo::stereo::SgmParams;
use fisheye_stereo::testbench::room::Room;
use fisheye_stereo::{Image8, RectificationModel, StereoRig, VirtualOptions, VirtualStereo};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // --- the application's own wgpu set-up -------------------------------------------
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default()))?;
    println!("adapter: {}", adapter.get_info().name);
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor::default()))?;

    // --- calibration and virtual camera ------------------------------------------------
    let args: Vec<String> = std::env::args().skip(1).collect();
    let rig = match args.iter().find(|a| !a.starts_with("--")) {
        Some(path) => StereoRig::load(path.as_ref())?,
        None => fisheye_stereo::testbench::demo::demo_rig(),
    };
    let rect = VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default())?;

    // --- once: pipelines, uniforms, look-up tables, output textures ---------------------
    let rectifier = StereoRectifier::new(
        &device,
        &queue,
        &rig,
        &rect,
        RectifierOptions { mode: SamplingMode::Lut, ..Default::default() },
    )?;

    // The app's camera textures (Rgba8Unorm, TEXTURE_BINDING); here filled with a rendered room.
    let [w, h] = rig.left.image_size;
    let make = || {
        device.create_texture(&wgpu::TextureDescriptor {
            label: Some("camera frame"),
            size: wgpu::Extent3d { width: w, height: h, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: wgpu::TextureFormat::Rgba8Unorm,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        })
    };
    let (left_tex, right_tex) = (make(), make());
    let [left, right] = Room::default().render_pair(&rig);
    for (tex, img) in [(&left_tex, left.to_rgba()), (&right_tex, right.to_rgba())] {
        queue.write_texture(
            tex.as_image_copy(),
            &img.data,
            wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(4 * w), rows_per_image: Some(h) },
            tex.size(),
        );
    }

    // --- every frame: record into the app's own encoder ---------------------------------
    let [out_left, _out_right] = rectifier.outputs();
    let [vw, vh] = rect.size;
    let padded = (4 * vw).div_ceil(256) * 256;
    let readback = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: (padded * vh) as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    for frame in 0..3 {
        let start = std::time::Instant::now();
        let mut encoder = device.create_command_encoder(&Default::default());
        rectifier.encode(&mut encoder, &left_tex, &right_tex)?;
        // ... the app's own passes would read `out_left` / `_out_right` here ...
        encoder.copy_texture_to_buffer(
            out_left.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &readback,
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded),
                    rows_per_image: Some(vh),
                },
            },
            out_left.size(),
        );
        queue.submit([encoder.finish()]);
        device.poll(wgpu::PollType::wait_indefinitely())?;
        println!("frame {frame}: {:.1} ms", start.elapsed().as_secs_f64() * 1e3);
    }

    // Save the last rectified left image.
    let slice = readback.slice(..);
    slice.map_async(wgpu::MapMode::Read, |r| r.expect("map"));
    device.poll(wgpu::PollType::wait_indefinitely())?;
    let bytes = slice.get_mapped_range()?.to_vec();
    let mut img = Image8::new(vw, vh, 4);
    for (y, row) in img.data.chunks_exact_mut((4 * vw) as usize).enumerate() {
        row.copy_from_slice(&bytes[y * padded as usize..][..(4 * vw) as usize]);
    }
    img.with_channels(3).save_png("embed_wgpu_left.png".as_ref(), true)?;
    println!("wrote embed_wgpu_left.png ({vw}×{vh}, {})", rect.model);

    if args.iter().any(|a| a == "--match") {
        // --- rectify → match without leaving the device (gray textures) ---------------
        let options = RectifierOptions { format: PixelFormat::Gray8, ..Default::default() };
        let gray_rectifier = StereoRectifier::new(&device, &queue, &rig, &rect, options)?;
        let params = SgmParams { max_disparity: 32, ..SgmParams::default() };
        let matcher = StereoMatcher::new(&device, &queue, vw, vh, &params)?;
        let (gl, gr) =
            (gray_rectifier.upload(&left.with_channels(1))?, gray_rectifier.upload(&right.with_channels(1))?);
        let start = std::time::Instant::now();
        let mut encoder = device.create_command_encoder(&Default::default());
        gray_rectifier.encode_into_matcher(&mut encoder, &gl, &gr, &matcher)?;
        matcher.encode(&mut encoder);
        queue.submit([encoder.finish()]);
        let disparity = matcher.disparity()?; // or matcher.disparity_buffer() for the app's own passes
        let matched = disparity.iter().filter(|d| d.is_finite()).count();
        println!(
            "rectify + match on the device: {:.0} ms, {matched} of {} pixels matched",
            start.elapsed().as_secs_f64() * 1e3,
            disparity.len()
        );
    }
    Ok(())
}
