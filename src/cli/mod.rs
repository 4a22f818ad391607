//! The command line: one module per subcommand (its arguments and its `run`), over the
//! library's public functions; `args` holds the argument types several commands share, this
//! module the helpers they share (loading a rig, pairing and detecting with a progress bar,
//! the backend choice).

/// `println!` that ends the program quietly, as a Unix tool does, where stdout is a pipe whose
/// reader has gone (`fisheye-stereo … | head`): Rust's `println!` panics there.
macro_rules! say {
    ($($arg:tt)*) => { $crate::cli::write_stdout(format_args!($($arg)*), "\n") };
}

/// `print!` with [`say!`]'s broken-pipe rule.
macro_rules! say_text {
    ($($arg:tt)*) => { $crate::cli::write_stdout(format_args!($($arg)*), "") };
}

pub mod args;
pub mod bench;
pub mod board;
pub mod calibrate;
pub mod convert;
pub mod demo;
pub mod detect;
pub mod info;
pub mod match_pair;
pub mod rectify;
pub mod stereo;
pub mod synth;
pub mod virtual_camera;

use args::{BackendArg, UnitsArg};
use fisheye_stereo::pipeline::Backend;
use fisheye_stereo::{Error, Side, StereoRig};
use std::path::PathBuf;

/// The overlay files written for `pairs` (fisheye_stereo::detect::overlay).
pub fn overlay_names(pairs: &[fisheye_stereo::detect::ImagePair]) -> Vec<String> {
    use fisheye_stereo::detect::overlay::overlay_file_name;
    pairs
        .iter()
        .flat_map(|p| [overlay_file_name(&p.left, Side::Left), overlay_file_name(&p.right, Side::Right)])
        .collect()
}

/// Pair, check the outputs named after the images (`check_before`), detect with a progress
/// bar, print the warnings.
pub fn detect_images(
    left_dir: &std::path::Path,
    right_dir: &std::path::Path,
    board: &fisheye_stereo::detect::Board,
    no_refine: bool,
    check_before: impl FnOnce(&[fisheye_stereo::detect::ImagePair]) -> Result<(), Error>,
) -> Result<fisheye_stereo::detect::FolderDetection, Error> {
    use fisheye_stereo::detect::{detect_folders, pair_folders, DetectOptions, Refinement};
    let (pairs, warnings) = pair_folders(left_dir, right_dir)?;
    check_before(&pairs)?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    let bar = indicatif::ProgressBar::new(2 * pairs.len() as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("detecting {bar:40} {pos}/{len} images, {per_sec}, {eta} left")
            .expect("valid template"),
    );
    let options = DetectOptions { refinement: if no_refine { Refinement::Detector } else { Refinement::Saddle } };
    let found = detect_folders(&pairs, board, &options, &|| bar.inc(1));
    bar.finish_and_clear();
    let found = found?;
    for w in &found.warnings {
        eprintln!("warning: {w}");
    }
    for (name, why) in &found.skipped {
        eprintln!("warning: view `{name}` skipped: {why}");
    }
    let images = 2 * pairs.len();
    say!(
        "board found in {} of {images} images; {} of {} views used ({:.0} ms, {:.1} images/s)",
        found
            .views
            .iter()
            .map(|v| v.left.corners().is_some() as usize + v.right.corners().is_some() as usize)
            .sum::<usize>(),
        found.observations.views.len(),
        pairs.len(),
        found.seconds * 1e3,
        images as f64 / found.seconds.max(1e-9)
    );
    if board.markers.is_some() {
        // partial views are what a ChArUco board is for: say how many there were
        let sides = found.observations.views.iter().flat_map(|v| [v.left.len(), v.right.len()]);
        let (partial, corners) =
            sides.filter(|&n| n > 0).fold((0, 0), |(p, c), n| (p + usize::from(n < board.len()), c + n));
        say!("{corners} corners, {partial} images with part of the board ({} inner corners)", board.len());
    }
    Ok(found)
}

/// An image file's size from its header (None where it cannot be read: the image's own load
/// reports that).
pub fn image_size_of(path: &std::path::Path) -> Option<[u32; 2]> {
    let (w, h) = image::ImageReader::open(path).ok()?.with_guessed_format().ok()?.into_dimensions().ok()?;
    Some([w, h])
}

/// `WxH`.
pub fn parse_size(flag: &str, text: &str) -> Result<[u32; 2], Error> {
    let bad =
        || Error::InvalidArgument { name: flag.into(), message: format!("`{text}` is not WIDTHxHEIGHT, e.g. 960x600") };
    let (w, h) = text.split_once(['x', '×']).ok_or_else(bad)?;
    let n = |s: &str| s.trim().parse::<u32>().ok().filter(|&v| (1..=65536).contains(&v));
    Ok([n(w).ok_or_else(bad)?, n(h).ok_or_else(bad)?])
}

/// The rig of a calibration of any supported format (one file, or a pair: OpenCV's intrinsics +
/// extrinsics, ROS left + right, mrcal left + right), limited to the observed field where asked; `image_size` stands in where an
/// OpenCV file gives none. The reader's notes go to stderr.
pub fn load_rig_from(
    paths: &[PathBuf],
    limit_to_observed: bool,
    units: Option<UnitsArg>,
    image_size: Option<[u32; 2]>,
) -> Result<StereoRig, Error> {
    let options =
        fisheye_stereo::pipeline::LoadOptions { units: units.map(UnitsArg::units), image_size, limit_to_observed };
    let (rig, notes) = fisheye_stereo::pipeline::load_calibration(paths, &options)?;
    for note in &notes {
        eprintln!("{note}");
    }
    Ok(rig)
}

pub fn backend_of(b: BackendArg) -> Backend {
    match b {
        BackendArg::Auto => {
            let (backend, why) = fisheye_stereo::pipeline::auto_backend();
            eprintln!("{why}");
            backend
        }
        BackendArg::Gpu => Backend::Gpu,
        BackendArg::Cpu => Backend::Cpu,
    }
}

/// Run on the GPU, falling back to the CPU with a one-line warning without a wgpu adapter.
pub fn with_fallback<T>(backend: Backend, mut f: impl FnMut(Backend) -> Result<T, Error>) -> Result<T, Error> {
    match f(backend) {
        Err(Error::NoAdapter(why)) if backend == Backend::Gpu => {
            eprintln!("warning: no GPU adapter ({why}); using the CPU backend");
            f(Backend::Cpu)
        }
        r => r,
    }
}

/// This process's peak resident memory in MB (Linux: VmHWM of /proc/self/status, which,
/// unlike a parent's wait4, does not count what the process was before its exec).
pub fn peak_resident_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.trim_start_matches("VmHWM:").trim().trim_end_matches("kB").trim().parse().ok()?;
    Some(kb / 1024.0)
}

/// Exit status of a Unix tool ended by SIGPIPE (128 + 13).
const BROKEN_PIPE_STATUS: i32 = 141;

/// Write to stdout; where the reader of a pipe has gone, end the program quietly with
/// [`BROKEN_PIPE_STATUS`] (nothing more is to be said to anyone).
pub fn write_stdout(args: std::fmt::Arguments<'_>, end: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let written = out.write_fmt(args).and_then(|()| out.write_all(end.as_bytes())).and_then(|()| out.flush());
    match written {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => std::process::exit(BROKEN_PIPE_STATUS),
        // stdout closed or full otherwise: as println! would, but without a panic's backtrace
        Err(e) => {
            eprintln!("error: stdout: {e}");
            std::process::exit(1)
        }
        Ok(()) => {}
    }
}
