//! `fisheye-stereo bench`.

use fisheye_stereo::io::outputs::{check_outputs, Output};
use fisheye_stereo::rectify::cpu::RemapKernel;
use fisheye_stereo::stereo::fast::Kernels;
use fisheye_stereo::testbench::bench::BenchRow;
use fisheye_stereo::Error;
use std::path::PathBuf;

/// Time LUT building and per-frame rectification (1280×960 RGB pair) on the CPU and GPU
/// backends, then OpenCV's remap on the same pair and maps in the same run (where a python3
/// with cv2 is found); prints Markdown tables, the second with the ratios. `--stereo` does
/// the same for the matcher against StereoSGBM MODE_SGBM_3WAY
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
    /// The CPU kernels to time: the fastest this CPU runs (detected), or one forced (for
    /// rectification avx512-bitalg is the AVX2 kernel; sets this CPU lacks are refused)
    #[arg(long, value_enum, default_value_t = KernelsArg::Detected)]
    kernels: KernelsArg,
    /// Leave OpenCV out (by default it runs on the same inputs in this run, where a python3
    /// with cv2 is found, and a table of the ratios follows)
    #[arg(long)]
    no_opencv: bool,
}

/// `--kernels`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum KernelsArg {
    Detected,
    Portable,
    Avx2,
    Avx512Bitalg,
}

impl KernelsArg {
    fn matcher(self) -> Kernels {
        match self {
            KernelsArg::Detected => Kernels::detected(),
            KernelsArg::Portable => Kernels::Portable,
            KernelsArg::Avx2 => Kernels::Avx2,
            KernelsArg::Avx512Bitalg => Kernels::Avx512Bitalg,
        }
    }

    fn remap(self) -> RemapKernel {
        match self {
            KernelsArg::Detected => RemapKernel::detected(),
            KernelsArg::Portable => RemapKernel::Portable,
            KernelsArg::Avx2 | KernelsArg::Avx512Bitalg => RemapKernel::Avx2,
        }
    }
}

/// The machine line of every table: the CPU's name (Linux's /proc/cpuinfo), its cores and
/// the kernels timed.
fn machine_line(kernels: &str) -> String {
    let name = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let best = Kernels::detected();
    format!("CPU: {name}, {cores} cores, best instruction set {best:?}; kernels timed: {kernels}")
}

/// OpenCV's remap and fisheye map on the bench's inputs (benches/opencv_baseline.py).
const OPENCV_REMAP: &str = include_str!("../../../benches/opencv_baseline.py");

/// The rows `| name | ms |` of a peer script's Markdown table, and its first line.
fn peer_rows(text: &str) -> (String, Vec<(String, f64)>) {
    let rows = text
        .lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.trim().trim_matches('|').split('|').map(str::trim).collect();
            Some((cells.first()?.to_string(), cells.get(1)?.parse::<f64>().ok().filter(|v| v.is_finite())?))
        })
        .collect();
    (text.lines().next().unwrap_or("").to_string(), rows)
}

/// One line of the ratio table.
fn ratio_row(what: &str, ours: f64, peer: f64, goal: Option<f64>, extra: &str) -> String {
    let ratio = ours / peer;
    format!("| {what} | {ours:.2} | {peer:.2} | {ratio:.2} | {} |{extra}\n", verdict(ratio, goal))
}

/// The goal column: whether `ratio` meets `goal`.
fn verdict(ratio: f64, goal: Option<f64>) -> String {
    match goal {
        Some(g) if ratio <= g => format!("≤ {g} ✓"),
        Some(g) => format!("≤ {g} ✗"),
        None => "–".into(),
    }
}

fn ms_of(rows: &[BenchRow], what: &str) -> Option<f64> {
    rows.iter().find(|r| r.what.starts_with(what)).map(|r| r.median_ms)
}

/// Rounds of alternating timings of the per-frame rectification and matching, ours then
/// OpenCV's: a shared machine's speed drifts within minutes (other tenants' memory traffic,
/// the vCPUs moved between dies), so each ratio is taken within one round and the median of
/// the rounds' ratios reported; five, so that one disturbed round does not move it.
const ROUNDS: usize = 5;

/// The rectification rows against OpenCV's on the same pair and maps (written to `dir`), in
/// [`ROUNDS`] alternating rounds (the first ours is the main table's).
fn rectify_against_opencv(
    rows: &[BenchRow],
    dir: &std::path::Path,
    runs: usize,
    kernel: RemapKernel,
) -> Option<String> {
    use fisheye_stereo::testbench::bench as b;
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let opencv = || {
        let text = super::run_python(OPENCV_REMAP, &[dir.into(), cores.to_string().into()])?;
        let (version, peer) = peer_rows(&text);
        let ms = |prefix: &str| peer.iter().filter(|(w, _)| w.starts_with(prefix)).map(|r| r.1).reduce(f64::min);
        Some((
            version,
            [ms("OpenCV remap RGB pair")?, ms("OpenCV remap gray pair")?],
            ms("OpenCV fisheye.initUndistortRectifyMap")?,
        ))
    };
    let (version, first, map) = opencv()?;
    let mut ours = vec![[ms_of(rows, b::RECTIFY_RGB)?, ms_of(rows, b::RECTIFY_GRAY)?]];
    let mut theirs = vec![first];
    let pair = b::RectifyPair::demo().ok()?;
    for _ in 1..ROUNDS {
        eprintln!("… another round, ours and OpenCV's");
        ours.push(pair.time(runs, kernel).ok()?);
        theirs.push(opencv()?.1);
    }
    let copy_ms = ms_of(rows, b::MEMORY_COPY)?;
    let bandwidth = 2.0 * b::COPY_BYTES as f64 / (copy_ms * 1e-3) / 1e9;
    let mut t = format!(
        "\n{version}; {ROUNDS} rounds in this run, each ours then OpenCV's (the faster of its float and 16SC2 \
         maps); the ratio is the median of the rounds' ratios, the traffic's rate at ours' median\n\n\
         | per-frame work | this project ms | OpenCV ms | ratio | goal | traffic, achieved, bound at {bandwidth:.1} GB/s |\n\
         |---|---|---|---:|---|---|\n"
    );
    for (k, channels, what) in [(0, 3, "rectify RGB pair"), (1, 1, "rectify gray pair")] {
        let (mine, peer): (Vec<f64>, Vec<f64>) = ours.iter().zip(&theirs).map(|(o, p)| (o[k], p[k])).unzip();
        let ratio = median_ratio(&mine, &peer);
        let mut sorted = mine.clone();
        sorted.sort_by(f64::total_cmp);
        let bytes = b::rectify_traffic_bytes(channels) as f64;
        t.push_str(&format!(
            "| {what} | {} | {} | {ratio:.2} | {} | {:.1} MB, {:.1} GB/s, {:.2} ms |\n",
            list_ms(&mine),
            list_ms(&peer),
            verdict(ratio, Some(0.5)),
            bytes / 1e6,
            bytes / (sorted[sorted.len() / 2] * 1e-3) / 1e9,
            bytes / (bandwidth * 1e9) * 1e3
        ));
    }
    let build = ms_of(rows, b::BUILD_EQUIDISTANT)?;
    t.push_str(&ratio_row(
        "both maps, equidistant cameras (OpenCV: its fisheye map twice)",
        build,
        2.0 * map,
        None,
        " |",
    ));
    Some(t)
}

/// The matcher rows against OpenCV's StereoSGBM_3WAY on the same rectified pair (in `dir`), in
/// [`ROUNDS`] alternating rounds (the first ours is the main table's).
fn stereo_against_opencv(
    rows: &[BenchRow],
    dir: &std::path::Path,
    runs: usize,
    kernels: fisheye_stereo::stereo::fast::Kernels,
) -> Option<String> {
    use fisheye_stereo::testbench::bench as b;
    let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
    let args = [
        dir.join("rectified_left.png").into(),
        dir.join("rectified_right.png").into(),
        fisheye_stereo::stereo::SgmParams::default().max_disparity.to_string().into(),
        cores.to_string().into(),
    ];
    let opencv = || {
        let text = super::run_python(include_str!("../../../benches/demo_opencv_sgbm.py"), &args)?;
        let mut words = text.split_whitespace();
        let ms = words.next()?.parse::<f64>().ok().filter(|v| v.is_finite())?;
        Some((ms, words.next().unwrap_or("?").to_string()))
    };
    let (first, version) = opencv()?;
    let mut ours = vec![[ms_of(rows, b::MATCH_KEPT)?, ms_of(rows, b::MATCH_ONE_SHOT)?]];
    let mut theirs = vec![first];
    let mut handovers = vec!["(main table)".to_string()];
    let pair = b::StereoPair::demo().ok()?;
    for _ in 1..ROUNDS {
        eprintln!("… another round, ours and OpenCV's");
        let (times, handover) = pair.time(runs, kernels).ok()?;
        ours.push(times);
        handovers.push(b::describe_handover(handover));
        theirs.push(opencv()?.0);
    }
    let mut t = format!(
        "\nOpenCV {version} StereoSGBM MODE_SGBM_3WAY, {cores} threads, warmed up once, median of 5; {ROUNDS} rounds in \
         this run, each ours then OpenCV's; the ratio is the median of the rounds' ratios\n\n\
         | per-frame work | this project ms | OpenCV ms | ratio | goal |\n|---|---|---|---:|---|\n"
    );
    for (k, what, goal) in
        [(0, "match, matcher kept", 0.5), (1, "match, one shot (matcher made in the timed call)", 0.7)]
    {
        let mine: Vec<f64> = ours.iter().map(|o| o[k]).collect();
        let ratio = median_ratio(&mine, &theirs);
        t.push_str(&format!(
            "| {what} | {} | {} | {ratio:.2} | {} |\n",
            list_ms(&mine),
            list_ms(&theirs),
            verdict(ratio, Some(goal))
        ));
    }
    // where the host put the two threads decides much of a round (README, "Speed")
    t.push_str(&format!(
        "\nthe kept matcher's hand-over of its sums and the round trip between its two threads, by round \
         (above {} ns: two dies, streamed; microseconds: both threads on one core): {}\n",
        fisheye_stereo::stereo::fast::HANDOVER_ROUND_TRIP.as_nanos(),
        handovers.join(" / ")
    ));
    Some(t)
}

/// The median of the rounds' ratios ours / theirs.
fn median_ratio(ours: &[f64], theirs: &[f64]) -> f64 {
    let mut ratios: Vec<f64> = ours.iter().zip(theirs).map(|(o, p)| o / p).collect();
    ratios.sort_by(f64::total_cmp);
    ratios[ratios.len() / 2]
}

/// Milliseconds of the rounds, "a / b / c".
fn list_ms(v: &[f64]) -> String {
    v.iter().map(|x| format!("{x:.2}")).collect::<Vec<_>>().join(" / ")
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
    let args = [tmp.clone().into(), params.max_disparity.to_string().into()];
    let version = super::run_python(OPENCV_SGBM_PAIRS, &args);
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
        say!("{}", super::NO_OPENCV);
    }
    let _ = std::fs::remove_dir_all(&tmp);
    say_text!("{table}");
    Ok(())
}

/// Where the bench's inputs go for OpenCV: `--inputs-out`, else a scratch folder removed
/// afterwards; none with `--no-opencv` and no `--inputs-out`.
struct PeerInputs {
    dir: Option<PathBuf>,
    scratch: bool,
    opencv: bool,
}

impl PeerInputs {
    fn new(inputs_out: Option<PathBuf>, no_opencv: bool) -> Self {
        if inputs_out.is_some() || no_opencv {
            return PeerInputs { dir: inputs_out, scratch: false, opencv: !no_opencv };
        }
        let dir = std::env::temp_dir().join(format!("fisheye-stereo-bench-{}", std::process::id()));
        PeerInputs { dir: Some(dir), scratch: true, opencv: true }
    }

    fn dir(&self) -> Option<&std::path::Path> {
        self.dir.as_deref()
    }

    /// Print OpenCV's side of the table (`peer` runs it on the inputs), or why not.
    fn compare(&self, peer: impl FnOnce(&std::path::Path) -> Option<String>) {
        if let (true, Some(dir)) = (self.opencv, &self.dir) {
            match peer(dir) {
                Some(table) => say_text!("{table}"),
                None => say!("\n{}", super::NO_OPENCV),
            }
        }
    }
}

impl Drop for PeerInputs {
    fn drop(&mut self) {
        if let (true, Some(dir)) = (self.scratch, &self.dir) {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

pub fn run(args: Args) -> Result<(), Error> {
    if let Some(dir) = &args.inputs_out {
        // the inputs are written after the timing: a file in the way is said first
        check_outputs(&[Output::folder::<&str>("--inputs-out", dir, &[])], true)?;
    }
    match args {
        Args { real_depth: Some(dir), board, .. } => real_depth(&dir, &board)?,
        Args { runs, stereo: true, cpu_only, inputs_out, kernels, no_opencv, .. } => {
            let scratch = PeerInputs::new(inputs_out, no_opencv);
            let (rows, adapter) = fisheye_stereo::testbench::bench::run_stereo(
                runs.clamp(1, 10),
                !cpu_only,
                kernels.matcher(),
                scratch.dir(),
                |s| eprintln!("… {s}"),
            )?;
            say!("{}", machine_line(&format!("{:?}", kernels.matcher())));
            if let Some(a) = adapter {
                say!("GPU adapter: {a}");
            }
            say_text!(
                "{}",
                fisheye_stereo::testbench::bench::table(&rows)
                    .replace("1280×960 pair → 1280×960 virtual pair", "dense matching")
            );
            scratch.compare(|dir| stereo_against_opencv(&rows, dir, runs.clamp(1, 10), kernels.matcher()));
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
        Args { runs, cpu_only, inputs_out, kernels, no_opencv, .. } => {
            let scratch = PeerInputs::new(inputs_out, no_opencv);
            let (rows, adapter) =
                fisheye_stereo::testbench::bench::run(runs.max(1), !cpu_only, kernels.remap(), scratch.dir(), |s| {
                    eprintln!("… {s}")
                })?;
            say!("{}", machine_line(&format!("{:?}", kernels.remap())));
            if let Some(a) = adapter {
                say!("GPU adapter: {a}");
            }
            say_text!("{}", fisheye_stereo::testbench::bench::table(&rows));
            scratch.compare(|dir| rectify_against_opencv(&rows, dir, runs.max(1), kernels.remap()));
        }
    }
    Ok(())
}
