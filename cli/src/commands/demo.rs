//! `fisheye-stereo demo`.

use super::args::*;
use super::*;
use fisheye_stereo::io::outputs::{check_outputs, Output};
use fisheye_stereo::{Error, RectificationModel};
use std::path::PathBuf;

/// Render a fish-eye pair (> 180° lenses) of a built-in room, rectify it with both epipolar
/// models, and write the pairs side by side with epipolar rows drawn
#[derive(clap::Args)]
#[command(after_help = "Then dense stereo on a rendered room with true depth: a table per model (points kept, \
the fraction of all kept points more than 5 % off the true surface, median error within 3 m), the rectified pairs \
(stereo-<model>-left.png / -right.png), and the matcher's time next to OpenCV's StereoSGBM MODE_SGBM_3WAY on the \
same pair, where a python3 with cv2 is found (FISHEYE_PYTHON names another interpreter).")]
pub struct Args {
    #[arg(long, default_value = "demo")]
    out: PathBuf,
    #[arg(long, value_enum, default_value = "gpu")]
    backend: BackendArg,
    #[arg(long)]
    force: bool,
}

/// OpenCV's StereoSGBM (MODE_SGBM_3WAY, the same range, as many threads as cores) on a
/// rectified pair, through `python3` (or `$FISHEYE_PYTHON`) with cv2: the median of 5 runs in
/// ms and OpenCV's version; None where that Python or cv2 is missing.
const OPENCV_SGBM: &str = include_str!("../../../benches/demo_opencv_sgbm.py");

fn opencv_sgbm_ms(
    left: &std::path::Path,
    right: &std::path::Path,
    max_disparity: usize,
    threads: usize,
) -> Option<(f64, String)> {
    let args = [left.into(), right.into(), max_disparity.to_string().into(), threads.to_string().into()];
    let text = super::run_python(OPENCV_SGBM, &args)?;
    let mut words = text.split_whitespace();
    let ms = words.next()?.parse::<f64>().ok().filter(|v| v.is_finite())?;
    Some((ms, words.next().unwrap_or("?").to_string()))
}

/// The demo's side-by-side line: the CPU matcher (kept and warmed up once, as OpenCV's
/// object is; median of 5) and OpenCV's MODE_SGBM_3WAY on the same rectified pair and
/// disparity range.
fn match_against_opencv(left: &std::path::Path, right: &std::path::Path) -> Result<(), Error> {
    use fisheye_stereo::io::image_io::Image8;
    let (l, r) = (Image8::load(left)?, Image8::load(right)?);
    let params = fisheye_stereo::stereo::SgmParams::default();
    let backend = fisheye_stereo::backend::Backend::Cpu;
    let mut matcher = fisheye_stereo::matcher::PairMatcher::new(l.width, l.height, &params, backend)?;
    matcher.match_images(&l, &r)?;
    let mut ours = Vec::new();
    for _ in 0..5 {
        let t = std::time::Instant::now();
        matcher.match_images(&l, &r)?;
        ours.push(t.elapsed().as_secs_f64() * 1e3);
    }
    ours.sort_by(f64::total_cmp);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let what = format!("{}×{}, {} disparities, {threads} cores", l.width, l.height, params.max_disparity);
    say!("\nmatching alone on the rectified epipolar-equidistant pair ({what}, medians of 5):");
    say!(
        "  fisheye-stereo (CPU, matcher kept, with its default invalidation and intensity refinement): {:.0} ms",
        ours[2]
    );
    match opencv_sgbm_ms(left, right, params.max_disparity, threads) {
        Some((ms, version)) => say!("  OpenCV {version} StereoSGBM MODE_SGBM_3WAY, {threads} threads: {ms:.0} ms"),
        None => say!(
            "  OpenCV: no python3 with cv2 here (pip install opencv-python-headless, or set FISHEYE_PYTHON); \
             benches/match_vs_opencv.py has the full side-by-side"
        ),
    }
    Ok(())
}

pub fn run(args: Args) -> Result<(), Error> {
    let Args { out, backend, force } = args;
    check_outputs(&[Output::folder("--out", &out, &fisheye_stereo::testbench::demo::demo_files())], force)?;
    note!("rendering a 1280×960 fish-eye pair of the built-in room and rectifying it …");
    let report = with_fallback(backend_of(backend), |b| fisheye_stereo::testbench::demo::run_demo(&out, b, force))?;
    say!("backend: {}", report.adapter.as_deref().unwrap_or("CPU"));
    for (m, size, cov) in &report.models {
        say!("{m}: {}×{} virtual image, {:.1} % with a source", size[0], size[1], 100.0 * cov);
    }
    for f in &report.files {
        say!("wrote {}", f.display());
    }
    say!("open the *-equidistant.png / *-stereographic.png pairs: each drawn row crosses the same scene points in both images");
    note!("dense stereo: render a room with boxes and spheres (true depth known) → rectify → match → triangulate …");
    let rig = fisheye_stereo::testbench::demo::demo_rig();
    let scene = fisheye_stereo::testbench::render_scene::Scene::default();
    // rendered on the GPU (shaders/render_scene.wgsl) when there is one
    let mut match_backend = report.backend;
    let images = match (report.backend, fisheye_stereo::gpu::GpuContext::headless()) {
        (fisheye_stereo::backend::Backend::Gpu, Ok(ctx)) => {
            if ctx.adapter_info.device_type == wgpu::DeviceType::Cpu {
                // On a software adapter the CPU twin matches ~5× faster, bit for bit
                // the same (tests/stereo.rs); `fisheye-stereo stereo --backend gpu` forces the kernels.
                note!(
                    "note: {} is a software adapter: matching on the CPU twin (same result, faster here)",
                    ctx.adapter_info.name
                );
                match_backend = fisheye_stereo::backend::Backend::Cpu;
            }
            fisheye_stereo::testbench::scene_renderer::render_scene_pair(&ctx, &scene, &rig)?.0
        }
        _ => scene.render_pair(&rig).0,
    };
    say!("\n| model | points kept | of them > 5 % off the surface | pixels seen by both (≤ 3 m) | with a depth | median abs. rel. depth error (≤ 3 m) | p90 | occluded pixels kept | matching |");
    say!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    let mut files = Vec::new();
    for model in [RectificationModel::EpipolarEquidistant, RectificationModel::EpipolarStereographic] {
        let (acc, secs, f) = with_fallback(match_backend, |b| {
            fisheye_stereo::testbench::demo::run_stereo_demo(&out, &scene, &rig, &images, model, b, force)
        })?;
        say!(
            "| {model} | {} | {:.2} % | {} | {:.1} % | {:.2} % | {:.2} % | {:.1} % of {} | {:.1} s ({}) |",
            acc.kept,
            100.0 * acc.kept_off_5pct,
            acc.visible,
            100.0 * acc.coverage,
            100.0 * acc.median_rel_error,
            100.0 * acc.p90_rel_error,
            100.0 * acc.occluded_kept,
            acc.occluded,
            secs,
            if match_backend == fisheye_stereo::backend::Backend::Gpu { "GPU" } else { "CPU" }
        );
        files.extend(f);
    }
    for f in &files {
        say!("wrote {}", f.display());
    }
    // the matcher against OpenCV's, side by side on the rectified equidistant pair
    if let [_, _, left, right, ..] = &files[..] {
        match_against_opencv(left, right)?;
    }
    Ok(())
}
