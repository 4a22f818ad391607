//! `fisheye-stereo match`.

use super::args::*;
use super::*;
use fisheye_stereo::io::outputs::{check_outputs, Output};
use fisheye_stereo::{Error, Image8};
use std::path::PathBuf;

/// Match a pair that is already rectified (epipolar lines are rows; rectified here or elsewhere):
/// census + semi-global matching with a left-right check; writes DIR/disparity.pfm (x_L − x_R in
/// pixels, inf where unknown) and DIR/disparity.png (false colour)
#[derive(clap::Args)]
#[command(
    after_help = "Example:\n  fisheye-stereo match --left rect/left.png --right rect/right.png --max-disparity 64 --out depth\n\n\
Every pixel counts as having a source; `stereo` rectifies and matches in one go and also knows which\n\
pixels of the rectified pair have none."
)]
pub struct Args {
    /// Left rectified image (PNG/JPEG/TIFF, gray or colour)
    #[arg(long)]
    left: PathBuf,
    /// Right rectified image, the same size
    #[arg(long)]
    right: PathBuf,
    /// Largest disparity searched, pixels (2 to 1024)
    #[arg(long, default_value_t = 64)]
    max_disparity: usize,
    /// Output folder (created if needed)
    #[arg(long)]
    out: PathBuf,
    /// Where matching runs (auto: the GPU unless the adapter is a software rasterizer)
    #[arg(long, value_enum, default_value = "auto")]
    backend: BackendArg,
    #[command(flatten)]
    invalidation: InvalidationArgs,
    /// Match the pair this many times with one matcher and print each time: the first
    /// includes making the matcher's buffers, the others are what a real-time caller
    /// keeping a matcher (fisheye_stereo::matcher::PairMatcher) gets per frame
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    repeat: u32,
    /// Write no disparity.png (the false-colour preview), only disparity.pfm
    #[arg(long)]
    no_preview: bool,
    /// Replace existing output files
    #[arg(long)]
    force: bool,
}

pub fn run(args: Args) -> Result<(), Error> {
    let Args { left, right, max_disparity, out, backend, invalidation, repeat, no_preview, force } = args;
    fisheye_stereo::stereo::check_max_disparity(max_disparity)?;
    let names: &[&str] = if no_preview { &["disparity.pfm"] } else { &["disparity.pfm", "disparity.png"] };
    check_outputs(&[Output::folder("--out", &out, names)], force)?;
    // both decoded at once, one per core
    let (l, r) = std::thread::scope(|s| {
        let right = s.spawn(|| Image8::load(&right));
        (Image8::load(&left), right.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
    });
    let (l, r) = (l?, r?);
    let params = invalidation.params(max_disparity)?;
    fisheye_stereo::stereo::check_pair_size(&l, &r)?;
    let t = std::time::Instant::now();
    let mut matcher = with_fallback(backend_of(backend), |b| {
        fisheye_stereo::matcher::PairMatcher::new(l.width, l.height, &params, b)
    })?;
    let disparity = matcher.match_images(&l, &r)?;
    let secs = t.elapsed().as_secs_f64();
    let known = disparity.data.iter().filter(|d| d.is_finite()).count();
    say!(
        "{}×{}, {max_disparity} disparities: {:.1} % of the pixels matched in {:.0} ms",
        l.width,
        l.height,
        100.0 * known as f64 / disparity.data.len().max(1) as f64,
        secs * 1e3
    );
    let limit = fisheye_stereo::stereo::range::at_range_limit(&disparity, max_disparity);
    if limit > fisheye_stereo::stereo::range::RANGE_LIMIT_NOTE {
        note!(
            "{:.1} % of the matches sit at the range's limit: the scene comes closer than {max_disparity} px of disparity reach; raise --max-disparity",
            100.0 * limit
        );
    }
    if repeat > 1 {
        let mut times = Vec::new();
        for _ in 1..repeat {
            let t = std::time::Instant::now();
            matcher.match_images(&l, &r)?;
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let list: Vec<String> = times.iter().map(|t| format!("{t:.1}")).collect();
        times.sort_by(f64::total_cmp);
        say!("then, with the matcher kept: {} ms (median {:.1} ms)", list.join(", "), times[times.len() / 2]);
    }
    if let Some(mb) = peak_resident_mb() {
        say!("peak resident memory so far: {mb:.0} MB");
    }
    let files = fisheye_stereo::stereo::write_disparity(&out, &disparity, max_disparity as f32, !no_preview, true)?;
    for f in &files {
        say!("wrote {}", f.display());
    }
    Ok(())
}
