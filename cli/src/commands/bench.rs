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
    /// The board for --detection
    #[arg(long, default_value = "chessboard:9x6:24.23")]
    board: fisheye_stereo::detect::Board,
}

pub fn run(args: Args) -> Result<(), Error> {
    if let Some(dir) = &args.inputs_out {
        // the inputs are written after the timing: a file in the way is said first
        check_outputs(&[Output::folder::<&str>("--inputs-out", dir, &[])], true)?;
    }
    match args {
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
