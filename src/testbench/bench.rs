//! `fisheye-stereo bench`: rectification speed for a 1280×960 RGB pair → 1280×960
//! virtual pair, printed as a Markdown table.

use crate::error::Result;
use crate::gpu::{GpuContext, PixelFormat, RectifierOptions, SamplingMode, StereoRectifier};
use crate::testbench::demo::demo_rig;
use crate::testbench::floor::{FloorKernel, SamplingFloor};

use crate::rectify::{cpu, RectificationModel, VirtualOptions, VirtualStereo};
use crate::rig::Side;
use crate::stereo::fast::Handover;
use crate::testbench::room::Room;
use std::time::Instant;

/// The rows that `fisheye-stereo bench` compares with OpenCV.
pub const RECTIFY_RGB: &str = "CPU: rectify RGB pair (LUT)";
pub const RECTIFY_GRAY: &str = "CPU: rectify gray pair (LUT)";
pub const BUILD_EQUIDISTANT: &str = "CPU: build both LUTs (f64), equidistant cameras";
pub const MATCH_KEPT: &str = "CPU fast per frame (a FastMatcher kept across frames)";
pub const MATCH_ONE_SHOT: &str =
    "CPU fast one shot (bytes, SIMD, 5 downward paths pipelined + LR check; what `match --backend cpu` runs)";
/// The machine's memory bandwidth on all cores: a copy of [`COPY_BYTES`] (read + write).
pub const MEMORY_COPY: &str = "memory: copy 64 MiB on all cores (read + write)";
pub const COPY_BYTES: usize = 64 << 20;

/// The bytes one frame of [`RECTIFY_RGB`] or [`RECTIFY_GRAY`] moves at least: each table
/// entry (8 bytes), each output byte and each source byte once.
pub fn rectify_traffic_bytes(channels: usize) -> usize {
    let (out_px, src_px) = (1280 * 960, 1280 * 960);
    2 * (out_px * 8 + out_px * channels + src_px * channels)
}

/// The median time of copying [`COPY_BYTES`] in as many parallel pieces as cores.
fn copy_ms(runs: usize) -> f64 {
    let src = vec![1u8; COPY_BYTES];
    let mut dst = vec![0u8; COPY_BYTES];
    let piece = COPY_BYTES / rayon::current_num_threads().max(1);
    median_ms(runs, || {
        use rayon::prelude::*;
        dst.par_chunks_mut(piece).zip(src.par_chunks(piece)).for_each(|(d, s)| d.copy_from_slice(s));
        Ok(())
    })
    .unwrap_or(f64::NAN)
}

/// One row of the table.
#[derive(Debug, Clone)]
pub struct BenchRow {
    pub what: String,
    pub median_ms: f64,
    /// Megapixels per second (output pixels of the pair), where it applies.
    pub mpx_per_s: Option<f64>,
}

fn median_ms(runs: usize, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    f()?; // warm-up
    let mut t = Vec::with_capacity(runs);
    for _ in 0..runs {
        let start = Instant::now();
        f()?;
        t.push(start.elapsed().as_secs_f64() * 1e3);
    }
    t.sort_by(|a, b| a.total_cmp(b));
    Ok(t[t.len() / 2])
}

/// Run the benchmark; `gpu` false skips the GPU rows. `runs` timed repetitions per row.
/// With `inputs_out`, the fish-eye pair and its f32 maps are written there first
/// (`fisheye_{left,right}.png`, `{left,right}_map_{x,y}.pfm`), so another tool
/// (`benches/opencv_baseline.py`) can time the same work.
pub fn run(
    runs: usize,
    gpu: bool,
    kernel: cpu::RemapKernel,
    inputs_out: Option<&std::path::Path>,
    mut progress: impl FnMut(&str),
) -> Result<(Vec<BenchRow>, Option<String>)> {
    progress("rendering the test pair");
    let (rig, rect, [left, right]) = bench_pair()?;
    if let Some(dir) = inputs_out {
        write_inputs(dir, &rig, &rect, [&left, &right])?;
    }
    let pair_mpx = 2.0 * (rect.size[0] * rect.size[1]) as f64 / 1e6;
    let mut rows = Vec::new();
    let mut push = |what: &str, ms: f64, mpx: bool| {
        rows.push(BenchRow { what: what.to_string(), median_ms: ms, mpx_per_s: mpx.then(|| pair_mpx / (ms / 1e3)) })
    };

    progress("CPU backend");
    let t = median_ms(runs, || {
        let _ = Side::BOTH.map(|s| cpu::rectify_map(rig.camera(s), &rect, s));
        Ok(())
    })?;
    push("CPU: build both LUTs (f64)", t, false);
    // OpenCV's fisheye model is equidistant: the same rig with that model (atan per pixel)
    let mut equidistant = rig.clone();
    for cam in [&mut equidistant.left, &mut equidistant.right] {
        cam.model = crate::ProjectionModel::Equidistant;
    }
    let t = median_ms(runs, || {
        let _ = Side::BOTH.map(|s| cpu::rectify_map(equidistant.camera(s), &rect, s));
        Ok(())
    })?;
    push(BUILD_EQUIDISTANT, t, false);
    let maps = Side::BOTH.map(|s| cpu::rectify_map(rig.camera(s), &rect, s));
    let t = median_ms(runs, || {
        let _ = Side::BOTH.map(|s| cpu::CpuLut::new(&maps[s as usize], rig.camera(s).image_size));
        Ok(())
    })?;
    push("CPU: fixed-point tables from the f32 maps", t, false);
    let pair = RectifyPair::new(&rig, &maps, [&left, &right]);
    let [t_rgb, t_gray] = pair.time(runs, kernel)?;
    push(RECTIFY_RGB, t_rgb, true);
    push(RECTIFY_GRAY, t_gray, true);
    progress("memory bandwidth");
    let t = copy_ms(runs);
    push(MEMORY_COPY, t, false);
    let t = median_ms(runs, || {
        let _ = (cpu::remap(&left, &maps[0]), cpu::remap(&right, &maps[1]));
        Ok(())
    })?;
    push("CPU: rectify RGB pair (f32 twin of the shader)", t, true);
    let t = median_ms(runs.clamp(1, 3), || {
        let _ = Side::BOTH
            .map(|s| cpu::remap_on_the_fly(if s == Side::Left { &left } else { &right }, rig.camera(s), &rect, s));
        Ok(())
    })?;
    push("CPU: rectify RGB pair (on the fly, f64)", t, true);

    let adapter =
        if gpu { Some(gpu_rows(runs, &rig, &rect, [&left, &right], &mut push, &mut progress)?) } else { None };
    Ok((rows, adapter))
}

/// The bench's rig, its 1280×960 epipolar-equidistant virtual camera and the rendered pair.
fn bench_pair() -> Result<(crate::StereoRig, VirtualStereo, [crate::Image8; 2])> {
    let rig = demo_rig();
    let rect = VirtualStereo::for_rig(
        &rig,
        RectificationModel::EpipolarEquidistant,
        &VirtualOptions { size: Some([1280, 960]), ..Default::default() },
    )?;
    let pair = Room::default().render_pair(&rig);
    Ok((rig, rect, pair))
}

/// The per-frame rectification of the bench's pair on the CPU backend ([`RECTIFY_RGB`],
/// [`RECTIFY_GRAY`]), made once and timed as often as wanted (to alternate with another
/// tool's timing of the same work).
pub struct RectifyPair {
    luts: [cpu::CpuLut; 2],
    rgb: [crate::Image8; 2],
    gray: [crate::Image8; 2],
}

impl RectifyPair {
    pub fn new(rig: &crate::StereoRig, maps: &[crate::RectificationMap; 2], images: [&crate::Image8; 2]) -> Self {
        let luts = Side::BOTH.map(|s| cpu::CpuLut::new(&maps[s as usize], rig.camera(s).image_size));
        RectifyPair { luts, rgb: images.map(|i| i.clone()), gray: images.map(|i| i.with_channels(1)) }
    }

    /// The bench's own pair and maps.
    pub fn demo() -> Result<Self> {
        let (rig, rect, [left, right]) = bench_pair()?;
        let maps = Side::BOTH.map(|s| cpu::rectify_map(rig.camera(s), &rect, s));
        Ok(RectifyPair::new(&rig, &maps, [&left, &right]))
    }

    /// Median ms of rectifying the RGB pair and the gray pair with `kernel`.
    pub fn time(&self, runs: usize, kernel: cpu::RemapKernel) -> Result<[f64; 2]> {
        let unavailable = || crate::Error::InvalidArgument {
            name: "kernels".into(),
            message: format!("this CPU does not run the {kernel:?} sampling kernel"),
        };
        let mut times = [0.0; 2];
        for (t, images) in times.iter_mut().zip([&self.rgb, &self.gray]) {
            let [w, h] = [self.luts[0].width, self.luts[0].height];
            let mut outs = images.each_ref().map(|i| crate::Image8::new(w, h, i.channels));
            *t = median_ms(runs, || {
                for ((lut, image), out) in self.luts.iter().zip(images).zip(&mut outs) {
                    lut.remap_into_with(kernel, image, out).ok_or_else(unavailable)?;
                }
                Ok(())
            })?;
        }
        Ok(times)
    }
}

/// The bench's inputs for another tool: the fish-eye pair and its f32 maps.
fn write_inputs(
    dir: &std::path::Path,
    rig: &crate::StereoRig,
    rect: &VirtualStereo,
    [left, right]: [&crate::Image8; 2],
) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| crate::Error::Io { path: dir.to_path_buf(), source })?;
    left.save_png(&dir.join("fisheye_left.png"), true)?;
    right.save_png(&dir.join("fisheye_right.png"), true)?;
    for s in Side::BOTH {
        let m = cpu::rectify_map(rig.camera(s), rect, s);
        for (axis, img) in [("x", m.map_x()), ("y", m.map_y())] {
            let path = dir.join(format!("{}_map_{axis}.pfm", s.name()));
            crate::io::write_file(&path, &crate::io::pfm::encode(&img, &path.display().to_string())?, true)?;
        }
    }
    Ok(())
}

/// The GPU rows of the bench table (RGBA and gray, LUT and on the fly, the device's
/// floors); the adapter's description.
fn gpu_rows(
    runs: usize,
    rig: &crate::StereoRig,
    rect: &VirtualStereo,
    [left, right]: [&crate::Image8; 2],
    push: &mut dyn FnMut(&str, f64, bool),
    progress: &mut dyn FnMut(&str),
) -> Result<String> {
    let (gl, gr) = (left.with_channels(1), right.with_channels(1));
    let ctx = GpuContext::headless()?;
    for (format, name, l, rimg) in [
        (PixelFormat::Rgba8, "RGB", left.to_rgba(), right.to_rgba()),
        (PixelFormat::Gray8, "gray", gl.clone(), gr.clone()),
    ] {
        progress(&format!("GPU {name}"));
        for (mode, mode_name) in [(SamplingMode::Lut, "LUT"), (SamplingMode::OnTheFly, "on the fly")] {
            let options = RectifierOptions { mode, format };
            let r = StereoRectifier::new(&ctx.device, &ctx.queue, rig, rect, options)?;
            if format == PixelFormat::Rgba8 && mode == SamplingMode::Lut {
                let t = median_ms(runs, || r.build_luts())?;
                push("GPU: build both LUTs", t, false);
            }
            let (tl, tr) = (r.upload(&l)?, r.upload(&rimg)?);
            let t = median_ms(runs, || {
                r.rectify(&tl, &tr)?;
                r.wait()
            })?;
            push(&format!("GPU: rectify {name} pair ({mode_name}, resident)"), t, true);
            let t = median_ms(runs, || {
                r.write_texture(&tl, &l)?;
                r.write_texture(&tr, &rimg)?;
                r.rectify(&tl, &tr)?;
                r.download().map(|_| ())
            })?;
            push(&format!("GPU: rectify {name} pair ({mode_name}, + upload/download)"), t, true);
            if format == PixelFormat::Rgba8 && mode == SamplingMode::Lut {
                // what the device's floor is for a kernel of this shape (bench_floor.wgsl)
                let floor = SamplingFloor::new(&ctx.device, &ctx.queue, [&tl, &tr], rect.size);
                for (kernel, what) in [
                    (FloorKernel::Store, "GPU floor: a kernel that only stores one word per pixel (pair)"),
                    (FloorKernel::Bilinear, "GPU floor: 4 textureLoads at computed positions + store, no LUT (pair)"),
                ] {
                    let t = median_ms(runs, || floor.run(kernel))?;
                    push(what, t, true);
                }
            }
        }
    }
    Ok(ctx.describe())
}

/// The rows as a Markdown table.
pub fn table(rows: &[BenchRow]) -> String {
    let mut s = String::from("| what (1280×960 pair → 1280×960 virtual pair) | median ms | Mpx/s |\n|---|---:|---:|\n");
    for r in rows {
        let mpx = r.mpx_per_s.map(|m| format!("{m:.0}")).unwrap_or_else(|| "–".into());
        s.push_str(&format!("| {} | {:.2} | {} |\n", r.what, r.median_ms, mpx));
    }
    s
}

/// Calibration speed: 11×8-point board, 2 cameras, 0.1 px noise, equisolid 190° lenses.
pub fn run_calibration(runs: usize, mut progress: impl FnMut(&str)) -> Result<Vec<BenchRow>> {
    use crate::calib::calibrate::{calibrate, CalibrationOptions};
    use crate::testbench::synth::{generate, SynthConfig};
    let mut rows = Vec::new();
    use crate::calib::calibrate::DistortionTerms;
    let radial = Some(DistortionTerms::Radial);
    for (views, auto, distortion) in [
        (30, false, radial),
        (30, false, None),
        (30, true, radial),
        (30, true, None),
        (100, false, None),
        (200, false, None),
    ] {
        let label = format!(
            "{}, --distortion {}",
            if auto { "--model auto" } else { "--model equisolid" },
            distortion.map_or("auto", |d| d.name())
        );
        progress(&format!("{views} views, {label}"));
        let data = generate(&SynthConfig { views, seed: 7, ..Default::default() });
        let n_obs: usize = data.observations.views.iter().map(|v| v.left.len() + v.right.len()).sum();
        let model = if auto { None } else { Some(crate::ProjectionModel::Equisolid) };
        let options = CalibrationOptions { model, distortion, ..Default::default() };
        let t = median_ms(runs, || calibrate(&data.observations, &options).map(|_| ()))?;
        rows.push(BenchRow {
            what: format!(
                "calibrate {} views × 88 points × 2 cameras ({n_obs} observations), {label}",
                data.observations.views.len(),
            ),
            median_ms: t,
            mpx_per_s: None,
        });
    }
    Ok(rows)
}

/// Detection speed: the images of `dir` (every PNG/JPEG/TIFF in it, decoded once up front)
/// or, without one, 8 rendered 1280×960 views of a 9×6 board through a 200° equisolid lens.
/// Rows: one image on one thread (detector alone, and with the refinement), all images on
/// all cores (images/s in the label), and decoding the files.
pub fn run_detection(
    dir: Option<&std::path::Path>,
    board: &crate::detect::Board,
    runs: usize,
    mut progress: impl FnMut(&str),
) -> Result<Vec<BenchRow>> {
    use crate::detect::{detect_board, folders, DetectOptions, Refinement};
    use rayon::prelude::*;
    let mut rows = Vec::new();
    let (images, source): (Vec<image::GrayImage>, String) = match dir {
        Some(d) => {
            let files = folders::list_images(d)?;
            progress(&format!("decoding {} images of {}", files.len(), d.display()));
            let t = Instant::now();
            let imgs = files.iter().map(|f| folders::load_gray(f)).collect::<Result<Vec<_>>>()?;
            rows.push(BenchRow {
                what: format!("decode one image file ({} files)", files.len()),
                median_ms: t.elapsed().as_secs_f64() * 1e3 / files.len() as f64,
                mpx_per_s: None,
            });
            (imgs, d.display().to_string())
        }
        None => {
            use crate::testbench::board_views::RenderOptions;
            use crate::testbench::synth::{generate, Board as SynthBoard, SynthConfig};
            progress("rendering 8 fish-eye board images (1280×960, 200° equisolid)");
            let data = generate(&SynthConfig {
                half_fov_deg: 100.0,
                views: 4,
                noise_px: 0.0,
                board: SynthBoard::Planar { cols: board.cols, rows: board.rows, square: board.square },
                ..Default::default()
            });
            let imgs = crate::testbench::board_views::render_stereo_views(
                &data.rig,
                &data.poses,
                board,
                &RenderOptions::default(),
            )
            .into_iter()
            .flatten()
            .collect();
            (imgs, "rendered 1280×960 fish-eye boards".into())
        }
    };
    let (w, h) = (images[0].width(), images[0].height());
    let mpx = (w * h) as f64 * 1e-6;
    for (refinement, label) in [(Refinement::Detector, "calib-targets only"), (Refinement::Saddle, "with refinement")] {
        progress(&format!("one image, one thread, {label}"));
        let options = DetectOptions { refinement };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .map_err(|e| crate::Error::Calibration(e.to_string()))?;
        let mut k = 0;
        let t = median_ms(runs, || {
            k += 1;
            let img = &images[k % images.len()];
            let _ = pool.install(|| detect_board(img, board, &options));
            Ok(())
        })?;
        rows.push(BenchRow {
            what: format!("detect one {w}×{h} image, 1 thread, {label} ({source})"),
            median_ms: t,
            mpx_per_s: Some(mpx / (t * 1e-3)),
        });
    }
    progress("all images, all cores");
    let options = DetectOptions::default();
    let t = median_ms(runs.min(5), || {
        let _: Vec<_> = images.par_iter().map(|img| detect_board(img, board, &options).is_ok()).collect();
        Ok(())
    })?;
    let per_s = images.len() as f64 / (t * 1e-3);
    rows.push(BenchRow {
        what: format!(
            "detect all {} images, {} threads, with refinement: {per_s:.1} images/s",
            images.len(),
            rayon::current_num_threads()
        ),
        median_ms: t,
        mpx_per_s: Some(images.len() as f64 * mpx / (t * 1e-3)),
    });
    Ok(rows)
}

/// The demo scene rendered and rectified (epipolar-equidistant): the bench's pair for
/// dense matching.
fn demo_rectified() -> Result<(VirtualStereo, crate::pipeline::RectifiedPair)> {
    use crate::testbench::render_scene::Scene;
    let rig = demo_rig();
    let (images, _) = Scene::default().render_pair(&rig);
    let rect = VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default())?;
    let pair = crate::pipeline::rectify_pair(
        &rig,
        &rect,
        &images[0],
        &images[1],
        crate::backend::Backend::Cpu,
        SamplingMode::Lut,
    )?;
    Ok((rect, pair))
}

/// The demo's rectified gray pair with its source masks, for timing the fast matcher (in
/// rounds that alternate with another tool: `bench --stereo`).
pub struct StereoPair {
    gray: [Vec<u8>; 2],
    valid: [Vec<bool>; 2],
    width: usize,
    height: usize,
}

impl StereoPair {
    fn new(rect: &VirtualStereo, pair: &crate::pipeline::RectifiedPair) -> Self {
        let [w, h] = rect.size;
        StereoPair {
            gray: pair.images.each_ref().map(crate::stereo::luma),
            valid: pair.maps.each_ref().map(|m| m.source_mask()),
            width: w as usize,
            height: h as usize,
        }
    }

    /// The bench's own pair.
    pub fn demo() -> Result<Self> {
        let (rect, pair) = demo_rectified()?;
        Ok(StereoPair::new(&rect, &pair))
    }

    fn fast_matcher(
        &self,
        p: &crate::stereo::SgmParams,
        kernels: crate::stereo::fast::Kernels,
    ) -> Result<crate::stereo::fast::FastMatcher> {
        crate::stereo::fast::FastMatcher::new(self.width, self.height, p)
            .and_then(|m| m.with_kernels(kernels))
            .ok_or_else(|| crate::Error::InvalidArgument {
                name: "kernels".into(),
                message: format!("the fast matcher does not run these parameters with {kernels:?} on this CPU"),
            })
    }

    /// Median ms of a frame of `matcher`.
    fn time_kept(&self, runs: usize, matcher: &mut crate::stereo::fast::FastMatcher) -> Result<f64> {
        let ([gl, gr], [vl, vr]) = (&self.gray, &self.valid);
        median_ms(runs, || matcher.match_gray((gl, vl), (gr, vr)).map(|_| ()))
    }

    /// Median ms of a frame with a matcher made, run once and dropped in the timed call (its
    /// buffers allocated and first touched there).
    fn time_one_shot(
        &self,
        runs: usize,
        p: &crate::stereo::SgmParams,
        kernels: crate::stereo::fast::Kernels,
    ) -> Result<f64> {
        let ([gl, gr], [vl, vr]) = (&self.gray, &self.valid);
        median_ms(runs, || self.fast_matcher(p, kernels)?.match_gray((gl, vl), (gr, vr)).map(|_| ()))
    }

    /// Median ms of the default parameters' frame with the matcher kept, and one shot; and how
    /// the kept matcher's last frame handed its sums over, with the round trip it measured
    /// between its two threads ([`crate::stereo::fast::FastMatcher::last_handover`]).
    pub fn time(&self, runs: usize, kernels: crate::stereo::fast::Kernels) -> Result<([f64; 2], Option<HandoverSeen>)> {
        let p = crate::stereo::SgmParams::default();
        let mut matcher = self.fast_matcher(&p, kernels)?;
        let kept = self.time_kept(runs, &mut matcher)?;
        Ok(([kept, self.time_one_shot(runs, &p, kernels)?], matcher.last_handover()))
    }
}

/// A frame's hand-over of the sums and the round trip between the threads it measured.
pub type HandoverSeen = (Handover, Option<std::time::Duration>);

/// "cached, 180 ns", "streamed, 420 ns", "one thread": a [`HandoverSeen`] in a table.
pub fn describe_handover(h: Option<HandoverSeen>) -> String {
    match h {
        None => "one thread".into(),
        Some((mode, trip)) => {
            let mode = if mode == Handover::Streamed { "streamed" } else { "cached" };
            match trip {
                Some(t) if t.as_micros() >= 2 => format!("{mode}, {:.0} µs", t.as_secs_f64() * 1e6),
                Some(t) => format!("{mode}, {} ns", t.as_nanos()),
                None => mode.to_string(),
            }
        }
    }
}

/// Dense-matching speed on the demo's rectified pair (epipolar-equidistant, 64 disparities):
/// the GPU matcher created once and run per frame (upload, match, download of the disparity
/// map), and the CPU twin. Also writes the rectified pair to `inputs_out` for OpenCV's
/// StereoSGBM (benches/opencv_sgbm.py).
pub fn run_stereo(
    runs: usize,
    gpu: bool,
    kernels: crate::stereo::fast::Kernels,
    inputs_out: Option<&std::path::Path>,
    mut progress: impl FnMut(&str),
) -> Result<(Vec<BenchRow>, Option<String>)> {
    use crate::stereo::{cpu as scpu, SgmParams};
    progress("rendering and rectifying the demo scene");
    let (rect, pair) = demo_rectified()?;
    if let Some(dir) = inputs_out {
        std::fs::create_dir_all(dir).map_err(|source| crate::Error::Io { path: dir.to_path_buf(), source })?;
        pair.images[0].save_png(&dir.join("rectified_left.png"), true)?;
        pair.images[1].save_png(&dir.join("rectified_right.png"), true)?;
    }
    let stereo = StereoPair::new(&rect, &pair);
    let [w, h] = rect.size;
    let (wu, hu) = (w as usize, h as usize);
    let params = SgmParams::default();
    let ([gl, gr], valid) = (&stereo.gray, &stereo.valid);
    let mpx = (w * h) as f64 * 1e-6;
    let label = |what: &str| format!("{what} ({w}×{h} virtual pair, {} disparities)", params.max_disparity);
    let mut rows = Vec::new();
    let mut adapter = None;
    let mut row = |what: String, t: f64| rows.push(BenchRow { what, median_ms: t, mpx_per_s: Some(mpx / (t * 1e-3)) });
    if gpu {
        progress("GPU matcher");
        let ctx = GpuContext::headless()?;
        adapter = Some(ctx.describe());
        let matcher = crate::gpu::StereoMatcher::new(&ctx.device, &ctx.queue, w, h, &params)?;
        let t = median_ms(runs, || matcher.match_gray((gl, &valid[0]), (gr, &valid[1])).map(|_| ()))?;
        row(label("GPU census + SGM 5 downward paths + LR check, per frame"), t);
    }
    progress("fast CPU matcher, reused");
    row(label(MATCH_KEPT), stereo.time_kept(runs, &mut stereo.fast_matcher(&params, kernels)?)?);
    // the hand-over of the sums forced either way (Auto chooses per frame by the threads'
    // round trip: the same disparities, not always the same speed)
    for (handover, how) in [(Handover::Cached, "cached"), (Handover::Streamed, "streamed")] {
        let mut forced = stereo.fast_matcher(&params, kernels)?.with_handover(handover);
        let what = format!("CPU fast per frame, kept, the sums handed over {how} (`Handover::{handover:?}`)");
        row(label(&what), stereo.time_kept(runs, &mut forced)?);
    }
    progress("fast CPU matcher, cross paths, reused");
    let cross = SgmParams { paths: crate::stereo::SgmPaths::Cross, ..params };
    let t = stereo.time_kept(runs, &mut stereo.fast_matcher(&cross, kernels)?)?;
    row(label("CPU fast per frame, `--paths cross` (4 axis paths, two byte volumes)"), t);
    progress("fast CPU matcher");
    row(label(MATCH_ONE_SHOT), stereo.time_one_shot(runs, &params, kernels)?);
    progress("CPU reference twin");
    let t = median_ms(runs.min(5), || {
        let cl = scpu::census::census(gl, &valid[0], wu, hu);
        let cr = scpu::census::census(gr, &valid[1], wu, hu);
        let s = scpu::sgm::aggregate(&cl, &cr, gl, wu, hu, &params);
        let _ = scpu::sgm::disparities(&s, &cl, (gl, gr), wu, hu, &params);
        Ok(())
    })?;
    row(label("CPU reference twin census + SGM 5 downward paths + LR check"), t);
    Ok((rows, adapter))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    /// The bench's words for where the matcher's threads ran, as the README reads them.
    #[test]
    fn a_handover_is_described_by_its_mode_and_round_trip() {
        let seen = |mode, nanos| Some((mode, Some(Duration::from_nanos(nanos))));
        assert_eq!(describe_handover(seen(Handover::Cached, 180)), "cached, 180 ns");
        assert_eq!(describe_handover(seen(Handover::Streamed, 431)), "streamed, 431 ns");
        assert_eq!(describe_handover(seen(Handover::Cached, 9_664)), "cached, 10 µs");
        assert_eq!(describe_handover(Some((Handover::Streamed, None))), "streamed");
        assert_eq!(describe_handover(None), "one thread");
    }
}
