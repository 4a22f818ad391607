//! `fisheye-stereo bench`.

use fisheye_stereo::io::outputs::{check_outputs, Output};
use fisheye_stereo::Error;
use std::path::PathBuf;

/// Time LUT building and per-frame rectification (1280×960 RGB pair) on the CPU and GPU
/// backends; prints a Markdown table
#[derive(clap::Args)]
pub struct Args {
    /// Timed repetitions per row (the median is reported)
    #[arg(long, default_value_t = 15)]
    runs: usize,
    /// Skip the GPU rows
    #[arg(long)]
    cpu_only: bool,
    /// Also write the input pair and its maps here (for benches/opencv_baseline.py)
    #[arg(long)]
    inputs_out: Option<PathBuf>,
    /// Time the calibration instead (30, 100 and 200 views; one model and --model auto)
    #[arg(long)]
    calibration: bool,
    /// Run the calibration sweep instead: 60 synthetic rigs (5 models × 3 fields × 2 targets × with and
    /// without decentering), the defaults against a maximum-likelihood fit of the true model
    #[arg(long, conflicts_with_all = ["calibration", "stereo", "detection"])]
    calibration_sweep: bool,
    /// Time the dense matching instead (demo scene, epipolar-equidistant, 64 disparities; GPU and CPU)
    #[arg(long, conflicts_with_all = ["calibration", "detection"])]
    stereo: bool,
    /// Time the chessboard detection instead (on --detect-dir's images, or on rendered fish-eye boards)
    #[arg(long, conflicts_with = "calibration")]
    detection: bool,
    /// Folder of board images for --detection
    #[arg(long, requires = "detection")]
    detect_dir: Option<PathBuf>,
    /// The board for --detection and --real-depth
    #[arg(long, default_value = "chessboard:9x6:24.23")]
    board: fisheye_stereo::detect::Board,
    /// Measure dense depth on real boards instead: DIR/left and DIR/right hold pairs of a board set
    /// (e.g. $FISHEYE_DATA/sourishg-fisheye-stereo); it is calibrated with the defaults, every used pair
    /// matched with stereo's defaults but a range of 160 px (the nearest board of the set in ../shared/data is
    /// at 156 mm) and its points inside the board compared with the board's plane
    /// (the calibration's pose of that view); OpenCV's SGBM_3WAY on the same rectified pairs too, where a
    /// python3 with cv2 is found
    #[arg(long, conflicts_with_all = ["calibration", "calibration_sweep", "stereo", "detection"])]
    real_depth: Option<PathBuf>,
}

/// OpenCV's StereoSGBM_3WAY on a folder of rectified pairs (benches/real_depth_sgbm.py).
const OPENCV_SGBM_PAIRS: &str = include_str!("../../../benches/real_depth_sgbm.py");

/// `--real-depth`: this project's and OpenCV's depth on the boards of a real set.
fn real_depth(dir: &std::path::Path, board: &fisheye_stereo::detect::Board) -> Result<(), Error> {
    use fisheye_stereo::io::pfm;
    use fisheye_stereo::testbench::board_depth::{BoardDepth, BoardSet};
    let model = fisheye_stereo::RectificationModel::EpipolarEquidistant;
    eprintln!("… calibrating {} with the defaults", dir.display());
    let set = BoardSet::load(&dir.join("left"), &dir.join("right"), board, model)?;
    let params = fisheye_stereo::stereo::SgmParams {
        max_disparity: fisheye_stereo::testbench::board_depth::REAL_SET_DISPARITIES,
        ..Default::default()
    };
    eprintln!("… matching {} pairs", set.pairs.len());
    let ours = set.match_all(&params)?.all;
    let [w, h] = set.rect.size;
    say!("{} pairs of {}, {model} {w}×{h}, {} disparities", set.pairs.len(), dir.display(), params.max_disparity);
    let row = |what: &str, d: &BoardDepth| {
        format!(
            "| {what} | {:.3} % | {:.2} % | {:.1} % |\n",
            100.0 * d.median(),
            100.0 * d.fraction_beyond(0.05),
            100.0 * d.coverage()
        )
    };
    let mut table = String::from(
        "| matcher | median rel. depth error | > 5 % off | coverage of the boards |\n|---|---:|---:|---:|\n",
    );
    table.push_str(&row("this project (`stereo` defaults, 160 px)", &ours));
    let tmp = std::env::temp_dir().join(format!("fisheye-stereo-real-depth-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).map_err(|source| Error::Io { path: tmp.clone(), source })?;
    for (k, pair) in set.pairs.iter().enumerate() {
        for (image, side) in pair.images.iter().zip(["left", "right"]) {
            image.save_png(&tmp.join(format!("{k:03}_{side}.png")), true)?;
        }
    }
    let python = std::env::var_os("FISHEYE_PYTHON").unwrap_or_else(|| "python3".into());
    let run = std::process::Command::new(python)
        .args(["-c", OPENCV_SGBM_PAIRS])
        .arg(&tmp)
        .arg(params.max_disparity.to_string())
        .stderr(std::process::Stdio::null())
        .output();
    let version = run.ok().filter(|o| o.status.success()).and_then(|o| String::from_utf8(o.stdout).ok());
    if let Some(version) = version {
        let (mut all, mut filtered) = (BoardDepth::default(), BoardDepth::default());
        for k in 0..set.pairs.len() {
            let file = tmp.join(format!("{k:03}_opencv.pfm"));
            let bytes = std::fs::read(&file).map_err(|source| Error::Io { path: file.clone(), source })?;
            let disparity = pfm::decode(&bytes, &file.display().to_string())?;
            all.add(set.board_depth(k, &disparity.data, f64::INFINITY));
            filtered.add(set.board_depth(k, &disparity.data, params.max_depth_error));
        }
        table.push_str(&row(&format!("OpenCV {} SGBM_3WAY, all its points", version.trim()), &all));
        table.push_str(&row("OpenCV SGBM_3WAY, points within this project's --max-depth-error", &filtered));
    } else {
        say!("OpenCV: no python3 with cv2 here (pip install opencv-python-headless, or set FISHEYE_PYTHON)");
    }
    let _ = std::fs::remove_dir_all(&tmp);
    say_text!("{table}");
    Ok(())
}

pub fn run(args: Args) -> Result<(), Error> {
    if let Some(dir) = &args.inputs_out {
        // the inputs are written after the timing: a file in the way is said first
        check_outputs(&[Output::folder::<&str>("--inputs-out", dir, &[])], true)?;
    }
    match args {
        Args { real_depth: Some(dir), board, .. } => real_depth(&dir, &board)?,
        Args { runs, stereo: true, cpu_only, inputs_out, .. } => {
            let (rows, adapter) = fisheye_stereo::testbench::bench::run_stereo(
                runs.clamp(1, 10),
                !cpu_only,
                inputs_out.as_deref(),
                |s| eprintln!("… {s}"),
            )?;
            say!("cores: {}", std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
            if let Some(a) = adapter {
                say!("GPU adapter: {a}");
            }
            say_text!(
                "{}",
                fisheye_stereo::testbench::bench::table(&rows)
                    .replace("1280×960 pair → 1280×960 virtual pair", "dense matching")
            );
        }
        Args { runs, detection: true, detect_dir, board, .. } => {
            let rows = fisheye_stereo::testbench::bench::run_detection(detect_dir.as_deref(), &board, runs, |s| {
                eprintln!("… {s}")
            })?;
            say!("cores: {}", std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
            say_text!(
                "{}",
                fisheye_stereo::testbench::bench::table(&rows)
                    .replace("1280×960 pair → 1280×960 virtual pair", "detection")
            );
        }
        Args { calibration_sweep: true, .. } => {
            use fisheye_stereo::testbench::sweep::{all_cases, run_case, sweep_table};
            let cases = all_cases();
            let bar = indicatif::ProgressBar::new(cases.len() as u64);
            let mut rows = Vec::new();
            for case in &cases {
                bar.set_message(format!("{} {:.0}°", case.model, case.half_fov_deg));
                rows.push(run_case(case)?);
                bar.inc(1);
            }
            bar.finish_and_clear();
            say!("cores: {}", std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
            say_text!("{}", sweep_table(&rows));
        }
        Args { runs, calibration: true, .. } => {
            let rows = fisheye_stereo::testbench::bench::run_calibration(runs.clamp(1, 5), |s| eprintln!("… {s}"))?;
            say!("cores: {}", std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
            say_text!(
                "{}",
                fisheye_stereo::testbench::bench::table(&rows)
                    .replace("1280×960 pair → 1280×960 virtual pair", "calibration")
            );
        }
        Args { runs, cpu_only, inputs_out, .. } => {
            let (rows, adapter) =
                fisheye_stereo::testbench::bench::run(runs.max(1), !cpu_only, inputs_out.as_deref(), |s| {
                    eprintln!("… {s}")
                })?;
            say!("cores: {}", std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
            if let Some(a) = adapter {
                say!("GPU adapter: {a}");
            }
            say_text!("{}", fisheye_stereo::testbench::bench::table(&rows));
        }
    }
    Ok(())
}
