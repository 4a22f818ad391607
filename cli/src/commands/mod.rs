//! The command line: one module per subcommand (its arguments and its `run`), over the
//! library's public functions; `args` holds the argument types several commands share, this
//! module the helpers they share (loading a rig, pairing and detecting with a progress bar,
//! the backend choice).

/// `println!` that ends the program quietly, as a Unix tool does, where stdout is a pipe whose
/// reader has gone (`fisheye-stereo … | head`): Rust's `println!` panics there.
macro_rules! say {
    ($($arg:tt)*) => { $crate::commands::write_stdout(format_args!($($arg)*), "\n") };
}

/// `print!` with [`say!`]'s broken-pipe rule.
macro_rules! say_text {
    ($($arg:tt)*) => { $crate::commands::write_stdout(format_args!($($arg)*), "") };
}

/// `eprintln!` of a library note, warning or error in the command line's words
/// ([`cli_words`]).
macro_rules! note {
    ($($arg:tt)*) => { eprintln!("{}", $crate::commands::cli_words(&format!($($arg)*))) };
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
use fisheye_stereo::backend::Backend;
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
        note!("warning: {w}");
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
        note!("warning: {w}");
    }
    for (name, why) in &found.skipped {
        note!("warning: view `{name}` skipped: {why}");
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
    if board.labels_parts() {
        // partial views are what ChArUco boards and AprilGrids are for: say how many there were
        let sides = found.observations.views.iter().flat_map(|v| [v.left.len(), v.right.len()]);
        let (partial, corners) =
            sides.filter(|&n| n > 0).fold((0, 0), |(p, c), n| (p + usize::from(n < board.len()), c + n));
        say!("{corners} corners, {partial} images with part of the board ({} corners)", board.len());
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
        note!("{note}");
    }
    Ok(rig)
}

pub fn backend_of(b: BackendArg) -> Backend {
    match b {
        BackendArg::Auto => {
            let (backend, why) = fisheye_stereo::backend::auto_backend();
            note!("{why}");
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
            note!("warning: no GPU adapter ({why}); using the CPU backend");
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

/// The flag that sets a library option (`max_disparity` → `--max-disparity`).
fn flag_of(option: &str) -> String {
    match option {
        "overwrite" => "--force".to_string(),
        "format" => "--to".to_string(),
        _ => format!("--{}", option.replace('_', "-")),
    }
}

/// A library message in the command line's words: the library names its options
/// (``invalid argument `max_disparity` ``, ``option `units` ``); the command line says the flags
/// that set them (`--max-disparity`, `--units`).
pub fn cli_words(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some((at, prefix)) =
        ["invalid argument `", "option `"].iter().filter_map(|p| rest.find(p).map(|i| (i, *p))).min()
    {
        let start = at + prefix.len();
        let Some(len) = rest[start..].find('`') else { break };
        let names = &rest[start..start + len];
        let is_option = !names.is_empty() && names.chars().all(|c| c.is_ascii_lowercase() || c == '_' || c == '/');
        out.push_str(&rest[..at]);
        if !is_option {
            out.push_str(&rest[..start + len + 1][at..]);
        } else if prefix == "option `" {
            out.push_str(&names.split('/').map(flag_of).collect::<Vec<_>>().join("/"));
        } else {
            out.push_str(prefix);
            out.push_str(&names.split('/').map(flag_of).collect::<Vec<_>>().join("/"));
            out.push('`');
        }
        rest = &rest[start + len + 1..];
    }
    out.push_str(rest);
    out
}

/// Run a Python script's text with `python3` (or `$FISHEYE_PYTHON`) and `args`: its standard
/// output where it ran and exited 0 (None where that Python, or a module the script imports
/// such as cv2, is missing). The peer-tool side of the side-by-side benches.
pub fn run_python(script: &str, args: &[std::ffi::OsString]) -> Option<String> {
    let python = std::env::var_os("FISHEYE_PYTHON").unwrap_or_else(|| "python3".into());
    let out = std::process::Command::new(python)
        .args(["-c", script])
        .args(args)
        .stderr(std::process::Stdio::null())
        .output()
        .ok()?;
    out.status.success().then_some(())?;
    String::from_utf8(out.stdout).ok()
}

/// What [`run_python`] says when no Python with cv2 ran.
pub const NO_OPENCV: &str =
    "OpenCV: no python3 with cv2 here (pip install opencv-python-headless, or set FISHEYE_PYTHON)";

#[cfg(test)]
mod tests {
    use super::cli_words;

    #[test]
    fn library_option_names_become_flags() {
        assert_eq!(
            cli_words("invalid argument `max_disparity`: 0 pixels: use 2 to 1024"),
            "invalid argument `--max-disparity`: 0 pixels: use 2 to 1024"
        );
        assert_eq!(
            cli_words("a.json exists already (option `overwrite` replaces it)"),
            "a.json exists already (--force replaces it)"
        );
        assert_eq!(cli_words("invalid argument `left/right`: sizes"), "invalid argument `--left/--right`: sizes");
        assert_eq!(
            cli_words("f.yml: key `K1`: in metres? give option `units` m"),
            "f.yml: key `K1`: in metres? give --units m"
        );
        assert_eq!(cli_words("invalid argument `format`: one lens"), "invalid argument `--to`: one lens");
        // what is not a library option name stays as it is
        assert_eq!(cli_words("invalid argument `--to`: x; option `K1`"), "invalid argument `--to`: x; option `K1`");
        assert_eq!(cli_words("an option `"), "an option `");
    }
}
