//! GPU kernels on lavapipe (or any adapter) against their CPU twins. Without an adapter
//! these tests fail: running on lavapipe is the point.

mod common;

use common::{gpu, sample_rig};
use fisheye_stereo::gpu::{PixelFormat, RectifierOptions, SamplingMode, StereoRectifier};
use fisheye_stereo::rectify::cpu;
use fisheye_stereo::testbench::room::Room;
use fisheye_stereo::testbench::trig::evaluate_trig;
use fisheye_stereo::{Image8, ProjectionModel, RectificationModel, Side, VirtualOptions, VirtualStereo};
use glam::DVec2;

#[test]
fn wgsl_trig_is_accurate_to_a_few_ulp() {
    let ctx = gpu();
    let mut args = Vec::new();
    // atan2 over all quadrants and radii; sin/cos over [-2π, 2π].
    for i in 0..4096 {
        let a = -std::f64::consts::PI + (i as f64 + 0.37) * std::f64::consts::TAU / 4096.0;
        for r in [1e-3, 0.7, 1.0, 13.0, 800.0] {
            args.push([(r * a.cos()) as f32, (r * a.sin()) as f32]);
        }
        let x = 2.0 * a;
        args.push([x as f32, 0.25]);
        args.push([(a * 1e-3) as f32, -1.0]);
    }
    let out = evaluate_trig(&ctx, &args).unwrap();
    let (mut e_atan2, mut e_sin, mut e_cos, mut e_atan) = (0f64, 0f64, 0f64, 0f64);
    for (a, o) in args.iter().zip(&out) {
        let (x, y) = (a[0] as f64, a[1] as f64);
        e_atan2 = e_atan2.max((o[0] as f64 - y.atan2(x)).abs());
        e_sin = e_sin.max((o[1] as f64 - x.sin()).abs());
        e_cos = e_cos.max((o[2] as f64 - x.cos()).abs());
        e_atan = e_atan.max((o[3] as f64 - x.atan()).abs() / x.atan().abs().max(1.0));
    }
    eprintln!("max error: atan2 {e_atan2:.2e} rad, sin {e_sin:.2e}, cos {e_cos:.2e}, atan (rel) {e_atan:.2e}");
    // 1e-6 rad is 0.0003 px at c = 300 px; the WGSL built-ins may be off by 4.9e-4.
    for (name, e) in [("atan2", e_atan2), ("sin", e_sin), ("cos", e_cos), ("atan", e_atan)] {
        assert!(e < 1e-6, "{name}: max error {e:e}");
    }
}

/// GPU map vs the f64 CPU twin: every valid pixel within 0.01 px, and a pixel whose
/// validity differs lies within 0.01 px of the image border.
fn compare_maps(
    rig: &fisheye_stereo::StereoRig,
    rect: &VirtualStereo,
    gpu_maps: &[fisheye_stereo::RectificationMap; 2],
) -> f64 {
    let mut worst = 0f64;
    for side in Side::BOTH {
        let cam = rig.camera(side);
        let cpu_map = cpu::rectify_map(cam, rect, side);
        let g = &gpu_maps[side as usize];
        let near_border = |p: DVec2| {
            let (w, h) = (cam.image_size[0] as f64 - 1.0, cam.image_size[1] as f64 - 1.0);
            p.x.min(p.y).abs() < 0.01 || (p.x - w).abs() < 0.01 || (p.y - h).abs() < 0.01
        };
        let mut valid = 0;
        for y in 0..rect.size[1] {
            for x in 0..rect.size[0] {
                match (cpu_map.get(x, y), g.get(x, y)) {
                    (Some(c), Some(q)) => {
                        let e = DVec2::new((c[0] - q[0]) as f64, (c[1] - q[1]) as f64).length();
                        // The CPU twin is f64; compare against it, not its f32 storage.
                        let exact = cpu::rectify_map_pixel(cam, rect, side, DVec2::new(x as f64, y as f64)).unwrap();
                        let e = e.max((exact - DVec2::new(q[0] as f64, q[1] as f64)).length());
                        worst = worst.max(e);
                        valid += 1;
                    }
                    (None, None) => {}
                    (Some(c), None) | (None, Some(c)) => assert!(
                        near_border(DVec2::new(c[0] as f64, c[1] as f64)),
                        "{} {} {}: validity differs at ({x}, {y}) far from the border: {c:?}",
                        rect.model,
                        cam.model,
                        side.name()
                    ),
                }
            }
        }
        assert!(
            valid > (rect.size[0] * rect.size[1]) as usize / 10,
            "{} {}: only {valid} valid pixels",
            rect.model,
            cam.model
        );
        let [rx, ry] = [rect.size[0] as usize, rect.size[1] as usize];
        assert_eq!(g.xy.len(), rx * ry);
    }
    worst
}

#[test]
fn gpu_map_matches_cpu_twin_within_0_01_px_for_all_models() {
    let ctx = gpu();
    for cam_model in ProjectionModel::EVERY {
        let rig = sample_rig(cam_model);
        for rect_model in RectificationModel::ALL {
            let rect = VirtualStereo::for_rig(&rig, rect_model, &VirtualOptions::default()).unwrap();
            let rect = rect.scaled(300.0 / rect.size[0].max(rect.size[1]) as f64);
            let options = RectifierOptions { mode: SamplingMode::Lut, format: PixelFormat::Rgba8 };
            let r = StereoRectifier::new(&ctx.device, &ctx.queue, &rig, &rect, options).unwrap();
            let maps = r.maps().unwrap();
            let worst = compare_maps(&rig, &rect, &maps);
            eprintln!("{cam_model:>13} × {rect_model:<22}: max |GPU − CPU| = {worst:.2e} px");
            assert!(worst <= 0.01, "{cam_model} × {rect_model}: {worst} px");
        }
    }
}

fn assert_images_close(a: &Image8, b: &Image8, what: &str) {
    assert_eq!((a.width, a.height, a.channels), (b.width, b.height, b.channels), "{what}");
    let mut off_by_one = 0usize;
    for (i, (x, y)) in a.data.iter().zip(&b.data).enumerate() {
        let d = (*x as i32 - *y as i32).abs();
        assert!(d <= 1, "{what}: byte {i} differs by {d}");
        off_by_one += (d == 1) as usize;
    }
    // ±1 only at rounding ties of f32 arithmetic: rare.
    assert!(off_by_one * 1000 < a.data.len(), "{what}: {off_by_one} of {} bytes off by one", a.data.len());
}

#[test]
fn gpu_remap_matches_cpu_backend_lut_and_on_the_fly_rgba_and_gray() {
    let ctx = gpu();
    let rig = sample_rig(ProjectionModel::Equisolid);
    let [left, right] = Room::default().render_pair(&rig);
    for rect_model in [RectificationModel::EpipolarEquidistant, RectificationModel::EpipolarStereographic] {
        let rect = VirtualStereo::for_rig(&rig, rect_model, &VirtualOptions::default()).unwrap().scaled(0.4);
        let cpu_maps = Side::BOTH.map(|s| cpu::rectify_map(rig.camera(s), &rect, s));
        for format in [PixelFormat::Rgba8, PixelFormat::Gray8] {
            let (l, r) = match format {
                PixelFormat::Rgba8 => (left.to_rgba(), right.to_rgba()),
                PixelFormat::Gray8 => (left.with_channels(1), right.with_channels(1)),
            };
            for mode in [SamplingMode::Lut, SamplingMode::OnTheFly] {
                let rectifier =
                    StereoRectifier::new(&ctx.device, &ctx.queue, &rig, &rect, RectifierOptions { mode, format })
                        .unwrap();
                let out = rectifier.rectify_images(&l, &r).unwrap();
                // The CPU backend samples at the f32 map; GPU maps differ from it by < 0.01 px.
                let expect = [cpu::remap(&l, &cpu_maps[0]), cpu::remap(&r, &cpu_maps[1])];
                for s in 0..2 {
                    let what = format!("{rect_model} {format:?} {mode:?} side {s}");
                    let differing = out[s]
                        .data
                        .iter()
                        .zip(&expect[s].data)
                        .filter(|(a, b)| (**a as i32 - **b as i32).abs() > 8)
                        .count();
                    // Map differences of < 0.01 px move a value by < 0.01 × the local gradient.
                    assert!(differing * 500 < out[s].data.len(), "{what}: {differing} bytes differ by > 8");
                }
                // Against its exact twin (same map): LUT output = CPU remap of the GPU map.
                if mode == SamplingMode::Lut {
                    let gpu_maps = rectifier.maps().unwrap();
                    for s in 0..2 {
                        let src = if s == 0 { &l } else { &r };
                        assert_images_close(
                            &out[s],
                            &cpu::remap(src, &gpu_maps[s]),
                            &format!("{rect_model} {format:?} LUT side {s}"),
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn rectifier_rejects_textures_of_the_wrong_size() {
    let ctx = gpu();
    let rig = sample_rig(ProjectionModel::Equidistant);
    let rect = VirtualStereo::for_rig(
        &rig,
        RectificationModel::EpipolarEquidistant,
        &VirtualOptions { size: Some([64, 48]), ..Default::default() },
    )
    .unwrap();
    let r = StereoRectifier::new(&ctx.device, &ctx.queue, &rig, &rect, RectifierOptions::default()).unwrap();
    let small = Image8::new(10, 10, 4);
    let tex = r.upload(&small).unwrap();
    let err = r.rectify(&tex, &tex).unwrap_err().to_string();
    assert!(err.contains("left") && err.contains("10×10"), "{err}");
}

/// The benchmark's floor kernels bind and run (wgpu validation panics on a mismatch), and
/// the bilinear floor reads what it is given: a constant image gives that constant.
#[test]
fn bench_floor_kernels_run() {
    use fisheye_stereo::testbench::floor::{FloorKernel, SamplingFloor};
    let ctx = gpu();
    let size = wgpu::Extent3d { width: 40, height: 30, depth_or_array_layers: 1 };
    let texture = ctx.device.create_texture(&wgpu::TextureDescriptor {
        label: None,
        size,
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: wgpu::TextureFormat::Rgba8Unorm,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    ctx.queue.write_texture(
        texture.as_image_copy(),
        &[7u8, 80, 160, 255].repeat(40 * 30),
        wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(160), rows_per_image: None },
        size,
    );
    let floor = SamplingFloor::new(&ctx.device, &ctx.queue, [&texture, &texture], [32, 24]);
    floor.run(FloorKernel::Store).unwrap();
    floor.run(FloorKernel::Bilinear).unwrap();
    let words = floor.read_output(0).unwrap();
    assert_eq!(words.len(), 32 * 24);
    assert!(words.iter().all(|&w| w == u32::from_le_bytes([7, 80, 160, 255])), "{:x?}", &words[..4]);
}
