//! `fisheye-stereo`: a thin command line over the library.
#![forbid(unsafe_code)]

use clap::{Parser, Subcommand, ValueEnum};
use fisheye_stereo::gpu::SamplingMode;
use fisheye_stereo::io::outputs::Output;
use fisheye_stereo::pipeline::{check_image_size, rectify_pair, write_rectification, Backend};
use fisheye_stereo::{Error, Image8, RectificationModel, Side, StereoRig, VirtualOptions, VirtualStereo};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "fisheye-stereo",
    version,
    about = "Fish-eye stereo: epipolar rectification for lenses up to and beyond 180° (Abraham & Förstner)",
    long_about = "Fish-eye stereo: epipolar rectification for lenses up to and beyond 180°, after Abraham & \
Förstner, 'Fish-Eye-Stereo Calibration and Epipolar Rectification'.\n\n\
Rectification maps both images into a virtual stereo camera whose rows are epipolar lines: \
row y of the left and right images sees the same plane through the baseline. The \
epipolar-equidistant (x' = c·ψ, y' = c·β) and epipolar-stereographic models keep more than \
180° of field; perspective is the classical pinhole rectification.\n\n\
Start with `fisheye-stereo demo --out demo`, then see `fisheye-stereo rectify --help`."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum BackendArg {
    /// The GPU, unless the adapter is a software rasterizer (llvmpipe: the CPU backend is faster there) or
    /// there is none; says which in one line
    Auto,
    /// WGSL compute shaders through wgpu (lavapipe when there is no GPU); falls back to cpu with a warning
    Gpu,
    /// Rust on all cores
    Cpu,
}

#[derive(Clone, Copy, ValueEnum)]
enum ModeArg {
    /// Build a look-up table once, then sample from it
    Lut,
    /// Evaluate the map per pixel (no table in memory)
    OnTheFly,
}

#[derive(Clone, Copy, ValueEnum)]
enum ModelArg {
    /// x' = c·ψ, y' = c·β (eq 7): angles in both directions, > 180° possible
    EpipolarEquidistant,
    /// x' = c·tan(ψ/2), y' = c·tan(β/2) (eq 9): no trigonometry, > 180° possible
    EpipolarStereographic,
    /// Pinhole rectification (< 180°; large distortion towards the edges)
    Perspective,
    /// x' = c·tan ψ, y' = c·β (Roy et al.)
    Cylindrical,
}

impl From<ModelArg> for RectificationModel {
    fn from(m: ModelArg) -> Self {
        match m {
            ModelArg::EpipolarEquidistant => RectificationModel::EpipolarEquidistant,
            ModelArg::EpipolarStereographic => RectificationModel::EpipolarStereographic,
            ModelArg::Perspective => RectificationModel::Perspective,
            ModelArg::Cylindrical => RectificationModel::Cylindrical,
        }
    }
}

#[derive(Clone, Copy, ValueEnum, PartialEq)]
enum CameraModelArg {
    Auto,
    Perspective,
    Stereographic,
    Equidistant,
    Orthogonal,
    Equisolid,
    /// Unified camera model (Kalibr omni): ξ estimated
    Ucm,
    /// Enhanced unified camera model (basalt, Kalibr eucm): α, β estimated
    Eucm,
    /// Double sphere (basalt, Kalibr ds): ξ, α estimated
    Ds,
}

impl CameraModelArg {
    fn model(self) -> Option<fisheye_stereo::ProjectionModel> {
        use fisheye_stereo::ProjectionModel as P;
        match self {
            CameraModelArg::Auto => None,
            CameraModelArg::Perspective => Some(P::Perspective),
            CameraModelArg::Stereographic => Some(P::Stereographic),
            CameraModelArg::Equidistant => Some(P::Equidistant),
            CameraModelArg::Orthogonal => Some(P::Orthogonal),
            CameraModelArg::Equisolid => Some(P::Equisolid),
            CameraModelArg::Ucm => Some(P::Ucm),
            CameraModelArg::Eucm => Some(P::Eucm),
            CameraModelArg::Ds => Some(P::Ds),
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum EpipolarModelArg {
    /// x' = c·ψ, y' = c·β (eq 7)
    EpipolarEquidistant,
    /// x' = c·tan(ψ/2), y' = c·tan(β/2) (eq 9)
    EpipolarStereographic,
}

/// Image folders and the board.
#[derive(clap::Args)]
struct ImageArgs {
    /// Folder of left-camera images (PNG/JPEG/TIFF, 8 or 16 bit, gray or colour)
    #[arg(long)]
    left_dir: PathBuf,
    /// Folder of right-camera images
    #[arg(long)]
    right_dir: PathBuf,
    /// The board: chessboard:COLSxROWS:SQUARE (inner corners), or charuco:SXxSY:SQUARE:MARKER:DICT (squares,
    /// OpenCV ≥ 4.6 layout, e.g. charuco:11x8:30:22:DICT_5X5_100; partial views count); lengths in mm or
    /// with a cm/m suffix
    #[arg(long)]
    board: fisheye_stereo::detect::Board,
    /// Report the detector's own corner positions instead of refining them
    #[arg(long)]
    no_refine: bool,
}

/// Image folders and the board, when observations are not given.
#[derive(clap::Args)]
struct OptionalImageArgs {
    /// Folder of left-camera images (PNG/JPEG/TIFF, 8 or 16 bit, gray or colour)
    #[arg(long, requires_all = ["right_dir", "board"], conflicts_with = "observations")]
    left_dir: Option<PathBuf>,
    /// Folder of right-camera images
    #[arg(long, requires = "left_dir")]
    right_dir: Option<PathBuf>,
    /// The board: chessboard:COLSxROWS:SQUARE (inner corners), or charuco:SXxSY:SQUARE:MARKER:DICT (squares,
    /// OpenCV ≥ 4.6 layout, e.g. charuco:11x8:30:22:DICT_5X5_100; partial views count); lengths in mm or
    /// with a cm/m suffix
    #[arg(long, requires = "left_dir")]
    board: Option<fisheye_stereo::detect::Board>,
    /// Report the detector's own corner positions instead of refining them
    #[arg(long)]
    no_refine: bool,
}

/// The overlay files written for `pairs` (fisheye_stereo::detect::overlay).
fn overlay_names(pairs: &[fisheye_stereo::detect::ImagePair]) -> Vec<String> {
    use fisheye_stereo::detect::overlay::overlay_file_name;
    pairs
        .iter()
        .flat_map(|p| [overlay_file_name(&p.left, Side::Left), overlay_file_name(&p.right, Side::Right)])
        .collect()
}

/// Pair, check the outputs named after the images (`check_before`), detect with a progress
/// bar, print the warnings.
fn detect_images(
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
    println!(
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
        println!("{corners} corners, {partial} images with part of the board ({} inner corners)", board.len());
    }
    Ok(found)
}

#[derive(Clone, Copy, ValueEnum)]
enum DistortionArg {
    /// Chosen from the data for each model: the smallest of the sets below that an F-test on Ω
    /// (level --significance) cannot reject against the largest
    Auto,
    /// No distortion terms
    None,
    /// k1, k2, k3
    Radial,
    /// k1, k2, k3, k4 (with equidistant: Kannala–Brandt, OpenCV fisheye's model)
    RadialK4,
    /// k1, k2, k3, p1, p2
    Radtan,
    /// k1, k2, k3, k4, p1, p2
    RadtanK4,
}

#[derive(clap::Args)]
struct VirtualArgs {
    /// Rectification model of the virtual camera (ignored with --virtual)
    #[arg(long, value_enum, default_value = "epipolar-equidistant")]
    model: ModelArg,
    /// Virtual image width in pixels (default: fits the common field of view at the real centre's resolution)
    #[arg(long)]
    width: Option<u32>,
    /// Virtual image height in pixels
    #[arg(long)]
    height: Option<u32>,
    /// Virtual principal distance c_xV in pixels per normalised unit
    #[arg(long)]
    cx: Option<f64>,
    /// Virtual principal distance c_yV
    #[arg(long)]
    cy: Option<f64>,
    /// Virtual principal point x_HV (pixels)
    #[arg(long)]
    xh: Option<f64>,
    /// Virtual principal point y_HV (pixels)
    #[arg(long)]
    yh: Option<f64>,
    /// Image no ray beyond the angle off each camera's axis at which the calibration saw target
    /// points (quality.max_observed_angle_deg): the lens model is not extrapolated
    #[arg(long)]
    limit_to_observed: bool,
    /// Length units of an OpenCV calibration file, which carries none (default mm; other formats say theirs)
    #[arg(long, value_enum)]
    units: Option<UnitsArg>,
}

/// The matcher's invalidation (stereo, match).
#[derive(clap::Args)]
struct InvalidationArgs {
    /// Uniqueness, percent: a disparity is kept only where every aggregated cost more than 1 px
    /// from the minimum exceeds it by this much (OpenCV's uniquenessRatio; 0: off)
    #[arg(long, default_value_t = fisheye_stereo::stereo::cpu::sgm::DEFAULT_UNIQUENESS)]
    uniqueness: u16,
    /// Texture threshold: no disparity where the 7×7 window's sum of |I(x+1) − I(x)| (42
    /// differences) is below this (42 = one grey level on average; 0: off)
    #[arg(long, default_value_t = fisheye_stereo::stereo::cpu::sgm::DEFAULT_TEXTURE_THRESHOLD)]
    texture_threshold: u32,
    /// Speckle filter: connected regions of disparity (steps ≤ 1 px) smaller than this many pixels
    /// are removed (OpenCV's filterSpeckles; 0: off)
    #[arg(long, default_value_t = fisheye_stereo::stereo::cpu::sgm::DEFAULT_SPECKLE_SIZE)]
    speckle_size: usize,
    /// SGM paths: `downward` (←, →, ↓, ↘, ↙ in one sweep from the top: no cost volume, the
    /// fast CPU matcher pipelines rows) or `cross` (←, →, ↓, ↑: Hirschmüller's axes, needs a
    /// volume); both backends give the same result for either
    #[arg(long, value_enum, default_value_t = PathsArg::Downward)]
    paths: PathsArg,
}

#[derive(Clone, Copy, ValueEnum)]
enum PathsArg {
    Downward,
    Cross,
}

impl InvalidationArgs {
    fn params(&self, max_disparity: usize) -> Result<fisheye_stereo::stereo::SgmParams, Error> {
        if self.uniqueness > 1000 {
            return Err(Error::InvalidArgument {
                name: "--uniqueness".into(),
                message: format!("{} %: use 0 to 1000", self.uniqueness),
            });
        }
        Ok(fisheye_stereo::stereo::SgmParams {
            max_disparity,
            uniqueness: self.uniqueness,
            texture_threshold: self.texture_threshold,
            speckle_size: self.speckle_size,
            paths: match self.paths {
                PathsArg::Downward => fisheye_stereo::stereo::SgmPaths::Downward,
                PathsArg::Cross => fisheye_stereo::stereo::SgmPaths::Cross,
            },
            ..Default::default()
        })
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum UnitsArg {
    Mm,
    Cm,
    M,
}

impl UnitsArg {
    fn units(self) -> fisheye_stereo::interop::Units {
        use fisheye_stereo::interop::Units;
        match self {
            UnitsArg::Mm => Units::Mm,
            UnitsArg::Cm => Units::Cm,
            UnitsArg::M => Units::M,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum FormatArg {
    /// This project's calibration@1 (JSON, mm)
    Calibration,
    /// OpenCV FileStorage YAML with K1 D1 K2 D2 R T (cv::fisheye or pinhole), cv2.FileStorage reads it
    Opencv,
    /// Kalibr camchain.yaml (pinhole-equi, pinhole-radtan, omni, eucm, ds; metres)
    Kalibr,
    /// basalt calibration.json (kb4, ds, eucm, pinhole; the left camera at the IMU origin, metres)
    Basalt,
    /// A folder with left.cameramodel and right.cameramodel for mrcal (PINHOLE, OPENCV5, STEREOGRAPHIC)
    Mrcal,
    /// A folder with ROS camera_info left.yaml and right.yaml (equidistant or plumb_bob; metres); R and P
    /// are the rig's default perspective virtual camera at the raw image size (stereo_image_proc's model)
    Ros,
}

/// An image file's size from its header (None where it cannot be read: the image's own load
/// reports that).
fn image_size_of(path: &std::path::Path) -> Option<[u32; 2]> {
    let (w, h) = image::ImageReader::open(path).ok()?.with_guessed_format().ok()?.into_dimensions().ok()?;
    Some([w, h])
}

/// `WxH`.
fn parse_size(flag: &str, text: &str) -> Result<[u32; 2], Error> {
    let bad =
        || Error::InvalidArgument { name: flag.into(), message: format!("`{text}` is not WIDTHxHEIGHT, e.g. 960x600") };
    let (w, h) = text.split_once(['x', '×']).ok_or_else(bad)?;
    let n = |s: &str| s.trim().parse::<u32>().ok().filter(|&v| (1..=65536).contains(&v));
    Ok([n(w).ok_or_else(bad)?, n(h).ok_or_else(bad)?])
}

/// The rig of a calibration of any supported format (one file, or a pair: OpenCV's intrinsics +
/// extrinsics, ROS left + right, mrcal left + right), limited to the observed field where asked; `image_size` stands in where an
/// OpenCV file gives none. The reader's notes go to stderr.
fn load_rig_from(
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

impl VirtualArgs {
    fn build(&self, rig: &StereoRig) -> Result<VirtualStereo, Error> {
        let opts = VirtualOptions::from_values(self.width, self.height, self.cx, self.cy, self.xh, self.yh)?;
        VirtualStereo::for_rig(rig, self.model.into(), &opts)
    }
}

#[derive(Subcommand)]
enum Command {
    /// Rectify a stereo pair: writes DIR/left.png, DIR/right.png, DIR/rectification.json and
    /// DIR/{left,right}_map_{x,y}.pfm (maps usable as-is by cv2.remap; −1 = no source)
    #[command(
        after_help = "Examples:\n  fisheye-stereo rectify --calibration cal.json --left l.png --right r.png --out rect\n  \
fisheye-stereo rectify --calibration cal.json --model epipolar-stereographic --width 1280 --height 960 --left l.png --right r.png --out rect\n  \
fisheye-stereo rectify --calibration cal.json --virtual rect/rectification.json --left l2.png --right r2.png --out rect2"
    )]
    Rectify {
        /// The rig's calibration: calibration@1, OpenCV, Kalibr, basalt; give it twice for a pair of files
        /// (OpenCV's intrinsics.yml + extrinsics.yml, ROS left.yaml + right.yaml, mrcal left + right)
        #[arg(long, required = true, num_args = 1)]
        calibration: Vec<PathBuf>,
        /// rectification@1 file: use this virtual camera exactly as given
        #[arg(long = "virtual", conflicts_with_all = ["width", "height", "cx", "cy", "xh", "yh"])]
        virtual_file: Option<PathBuf>,
        #[command(flatten)]
        virt: VirtualArgs,
        /// Left image (PNG/JPEG/TIFF, 8 or 16 bit, gray or colour)
        #[arg(long)]
        left: PathBuf,
        /// Right image
        #[arg(long)]
        right: PathBuf,
        /// Output folder (created if needed)
        #[arg(long)]
        out: PathBuf,
        /// Where rectification runs (auto: the GPU unless the adapter is a software rasterizer)
        #[arg(long, value_enum, default_value = "auto")]
        backend: BackendArg,
        #[arg(long, value_enum, default_value = "lut")]
        mode: ModeArg,
        /// Replace existing output files
        #[arg(long)]
        force: bool,
    },
    /// Write the default virtual camera (rectification@1) of a calibration, to inspect or edit
    Virtual {
        /// The rig's calibration (given twice for a pair of files, as for rectify)
        #[arg(long, required = true, num_args = 1)]
        calibration: Vec<PathBuf>,
        #[command(flatten)]
        virt: VirtualArgs,
        /// Output rectification@1 file
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        force: bool,
    },
    /// Render a fish-eye pair (> 180° lenses) of a built-in room, rectify it with both epipolar
    /// models, and write the pairs side by side with epipolar rows drawn
    #[command(after_help = "Then dense stereo on a rendered room with true depth: a table per model (points kept, \
the fraction of all kept points more than 5 % off the true surface, median error within 3 m), the rectified pairs \
(stereo-<model>-left.png / -right.png), and the matcher's time next to OpenCV's StereoSGBM MODE_SGBM_3WAY on the \
same pair, where a python3 with cv2 is found (FISHEYE_PYTHON names another interpreter).")]
    Demo {
        #[arg(long, default_value = "demo")]
        out: PathBuf,
        #[arg(long, value_enum, default_value = "gpu")]
        backend: BackendArg,
        #[arg(long)]
        force: bool,
    },
    /// Dense stereo: rectify a pair, match along rows (census + semi-global matching, left-right check),
    /// triangulate exactly in the epipolar planes (rays beyond 90° included)
    #[command(after_help = "Writes into --out: left.png, right.png (rectified), rectification.json, the maps, \
disparity.pfm (x_L − x_R in virtual pixels, inf where unknown), depth.pfm (distance from the left centre, target units), \
depth_sigma.pfm (its standard deviation), points.ply (left-camera coordinates, coloured, a float `sigma` per point) \
and disparity.png (false colour).\n\n\
Invalidation is on by default (uniqueness, texture threshold, speckle filter, --max-depth-error); \
`--uniqueness 0 --texture-threshold 0 --speckle-size 0 --max-depth-error inf` keeps all that passes the left-right check.\n\n\
Example:\n  fisheye-stereo stereo --calibration cal.json --left l.png --right r.png --out stereo --max-disparity 64")]
    Stereo {
        /// The rig's calibration (given twice for a pair of files, as for rectify)
        #[arg(long, required = true, num_args = 1)]
        calibration: Vec<PathBuf>,
        /// Left fish-eye image (PNG/JPEG/TIFF, 8 or 16 bit, gray or colour)
        #[arg(long)]
        left: PathBuf,
        /// Right fish-eye image
        #[arg(long)]
        right: PathBuf,
        /// Output folder (created if needed)
        #[arg(long)]
        out: PathBuf,
        /// Rectification model (the two epipolar models keep > 180°)
        #[arg(long, value_enum, default_value = "epipolar-equidistant")]
        model: EpipolarModelArg,
        /// Largest disparity searched: pixels (e.g. 64) or an angle (e.g. 8deg)
        #[arg(long, default_value = "64")]
        max_disparity: String,
        /// Backend of the rectification and the matching (gpu falls back to cpu with a warning)
        #[arg(long, value_enum, default_value = "auto")]
        backend: BackendArg,
        /// Image no ray beyond the angle at which the calibration saw target points (no extrapolated model)
        #[arg(long)]
        limit_to_observed: bool,
        /// Length units of an OpenCV calibration file, which carries none (default mm)
        #[arg(long, value_enum)]
        units: Option<UnitsArg>,
        #[command(flatten)]
        invalidation: InvalidationArgs,
        /// Drop points whose depth standard deviation exceeds this fraction of their distance
        /// (σ for a disparity σ of 0.09 px, propagated exactly): removes the ill-conditioned zones
        /// near the baseline direction and far away by itself; `inf` keeps every point
        #[arg(long, default_value_t = fisheye_stereo::stereo::cpu::sgm::DEFAULT_MAX_DEPTH_ERROR)]
        max_depth_error: f64,
        #[arg(long)]
        force: bool,
    },
    /// Find a chessboard's or ChArUco board's inner corners in folders of left/right images and write observations@1
    #[command(after_help = "Pairs images by the name after each folder's common prefix (left7.jpg ↔ right7.jpg, \
cam0/0001.png ↔ cam1/0001.png), otherwise by natural order. Lengths are in mm unless they end in cm or m.\n\n\
chessboard:COLSxROWS:SQUARE counts inner corners (a board of 10×7 squares has 9×6) and needs the whole board in view. \
Boards with COLS + ROWS odd (e.g. 9×6) are labelled unambiguously from the square colours; point 0 is the inner corner \
of the black corner cell, points run along COLS first.\n\n\
charuco:SXxSY:SQUARE:MARKER:DICT counts squares, as OpenCV's CharucoBoard((SX, SY), SQUARE, MARKER, DICT) does (the \
layout of OpenCV ≥ 4.6: the top-left square black, marker k in the k-th white square); DICT is an OpenCV dictionary \
name (DICT_4X4_50, DICT_5X5_100, DICT_6X6_250, DICT_APRILTAG_36h11, …). Any part of the board counts, e.g. a view cut \
by the image circle: point_index is OpenCV's ChArUco corner id (row·(SX − 1) + column), the target points those of \
getChessboardCorners(). Print one with `fisheye-stereo board`.\n\n\
Examples:\n  fisheye-stereo detect --left-dir imgs/left --right-dir imgs/right --board chessboard:9x6:24.23 --out obs.json --overlays detections\n  \
fisheye-stereo detect --left-dir imgs/left --right-dir imgs/right --board charuco:11x8:30:22:DICT_5X5_100 --out obs.json --overlays detections")]
    Detect {
        #[command(flatten)]
        images: ImageArgs,
        /// Output observations@1 file
        #[arg(long, default_value = "observations.json")]
        out: PathBuf,
        /// Write an overlay PNG per image (detected corners; point 0 and the first row in blue) into this folder
        #[arg(long)]
        overlays: Option<PathBuf>,
        /// Replace existing output files
        #[arg(long)]
        force: bool,
    },
    /// Calibrate a stereo rig from target observations (observations@1) or straight from image folders:
    /// self-calibrating bundle adjustment, no initial guess needed, model selection by σ̂0 with --model auto
    #[command(after_help = "Examples:\n  fisheye-stereo synth --out obs.json --model equisolid --half-fov 95\n  \
fisheye-stereo calibrate obs.json --model auto --out cal.json --report report\n  \
fisheye-stereo calibrate --left-dir imgs/left --right-dir imgs/right --board chessboard:9x6:24.23 --out cal.json --report report")]
    Calibrate {
        /// observations@1 file (or give --left-dir, --right-dir and --board)
        #[arg(required_unless_present = "left_dir")]
        observations: Option<PathBuf>,
        #[command(flatten)]
        images: OptionalImageArgs,
        /// Also write the detected observations@1 here (with image folders)
        #[arg(long)]
        observations_out: Option<PathBuf>,
        /// Projection model (Table 1's five, ucm, eucm, ds), or auto: every model that can image the observed
        /// field, smallest σ̂0 wins (ties: fewer shape parameters, then less distortion)
        #[arg(long, value_enum, default_value = "auto")]
        model: CameraModelArg,
        /// Distortion terms to estimate (auto: chosen from the data, see --significance)
        #[arg(long, value_enum, default_value = "auto")]
        distortion: DistortionArg,
        /// Level α of the F-test of --distortion auto: a set of terms is rejected when its Ω
        /// exceeds the largest set's by more than noise explains at this level
        #[arg(long, default_value_t = fisheye_stereo::calib::calibrate::DEFAULT_SIGNIFICANCE)]
        significance: f64,
        /// Estimate the target points too (they are only approximately known); written to quality.target
        #[arg(long)]
        refine_target: bool,
        /// A model whose outliers exceed this fraction of the observations does not fit; raise it (e.g.
        /// 0.1) when few views of small squares at the rim make the corner noise heavy-tailed
        #[arg(long, default_value_t = fisheye_stereo::calib::calibrate::DEFAULT_MAX_OUTLIER_FRACTION)]
        max_outlier_fraction: f64,
        /// Output calibration@1 file
        #[arg(long, default_value = "calibration.json")]
        out: PathBuf,
        /// Write a Markdown report with residual plots into this folder (with image folders also an
        /// overlay PNG per image: detected corners green, reprojected red, outliers magenta)
        #[arg(long)]
        report: Option<PathBuf>,
        /// Replace existing output files
        #[arg(long)]
        force: bool,
    },
    /// Match a pair that is already rectified (epipolar lines are rows; rectified here or elsewhere):
    /// census + semi-global matching with a left-right check; writes DIR/disparity.pfm (x_L − x_R in
    /// pixels, inf where unknown) and DIR/disparity.png (false colour)
    #[command(
        after_help = "Example:\n  fisheye-stereo match --left rect/left.png --right rect/right.png --max-disparity 64 --out depth\n\n\
Every pixel counts as having a source; `stereo` rectifies and matches in one go and also knows which\n\
pixels of the rectified pair have none."
    )]
    Match {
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
        /// keeping a matcher (fisheye_stereo::stereo::PairMatcher) gets per frame
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
        repeat: u32,
        /// Replace existing output files
        #[arg(long)]
        force: bool,
    },
    /// Convert a calibration between this project's calibration@1 and OpenCV, Kalibr, basalt and
    /// mrcal files (input format detected from the content), exactly where the camera models match
    #[command(after_help = "Examples:\n  \
fisheye-stereo convert mystereocalib.yml --units m --image-size 960x600 --to calibration --out cal.json\n  \
fisheye-stereo convert cal.json --to kalibr --out camchain.yaml\n  \
fisheye-stereo convert left.cameramodel right.cameramodel --to calibration --out cal.json\n  \
fisheye-stereo convert cal.json --to mrcal --out rig-mrcal   # writes rig-mrcal/left.cameramodel, right.cameramodel\n  \
fisheye-stereo convert intrinsics.yml extrinsics.yml --image-size 640x480 --units m --to calibration --out cal.json   # OpenCV's stereo sample\n  \
fisheye-stereo convert left.yaml right.yaml --to calibration --out cal.json   # ROS camera_info pair (camera_calibration)\n  \
fisheye-stereo convert cal.json --to ros --out ros   # writes ros/left.yaml, ros/right.yaml\n\n\
Exact counterparts: Kannala–Brandt (OpenCV fisheye, Kalibr pinhole-equi, basalt kb4) = equidistant + k1..k4;\n\
the pinhole models (OpenCV D of 5, Kalibr pinhole-radtan, mrcal OPENCV4/OPENCV5/PINHOLE) = perspective + radtan;\n\
mrcal STEREOGRAPHIC = stereographic with c = 2f; ROS equidistant / plumb_bob = Kannala–Brandt / pinhole.\n\
Lengths: calibration@1 mm; Kalibr, basalt, mrcal, ROS metres; OpenCV files carry none (--units, default mm).\n\
A camera without an exact counterpart is refitted to every model the format offers; the best within\n\
--max-refit-error is written, else each candidate's error is listed.")]
    Convert {
        /// calibration@1, OpenCV FileStorage (YAML or XML), Kalibr camchain.yaml, basalt calibration.json, the
        /// left mrcal .cameramodel, the left ROS camera_info, or OpenCV's stereo sample intrinsics.yml
        input: PathBuf,
        /// The second file of a pair: the right mrcal .cameramodel or ROS camera_info, or extrinsics.yml
        input2: Option<PathBuf>,
        /// Output format
        #[arg(long, value_enum)]
        to: FormatArg,
        /// Output file (for mrcal and ros: a folder, created if missing)
        #[arg(long)]
        out: PathBuf,
        /// Length units of OpenCV files, read or written (they carry none; default mm)
        #[arg(long, value_enum)]
        units: Option<UnitsArg>,
        /// Image size where an OpenCV file gives none, e.g. 960x600
        #[arg(long)]
        image_size: Option<String>,
        /// OpenCV key names of K1 D1 K2 D2 R T in that order, e.g. M1,D1,M2,D2,R,T
        #[arg(long)]
        opencv_keys: Option<String>,
        /// A camera model without an exact counterpart in the other format is refitted to that format's
        /// nearest model over the image; refused when its largest error exceeds this (pixels)
        #[arg(long, default_value_t = fisheye_stereo::interop::refit::DEFAULT_MAX_REFIT_ERROR_PX)]
        max_refit_error: f64,
        /// Replace existing output files
        #[arg(long)]
        force: bool,
    },
    /// Write a printable board at true scale: a PNG whose resolution (pHYs) makes "print at 100 %" give
    /// the board's size, with its spec and a 100 mm scale bar in the margin
    #[command(after_help = "The board is drawn as OpenCV's CharucoBoard::generateImage draws it (OpenCV ≥ 4.6: the \
top-left square black, marker k centred in the k-th white square in row-major order, one black border cell), so \
OpenCV and this tool read the same ids from it. Measure the scale bar after printing; give calibrate the measured \
square size if it differs.\n\n\
Examples:\n  fisheye-stereo board --board charuco:11x8:30:22:DICT_5X5_100 --out board.png\n  \
fisheye-stereo board --board chessboard:9x6:25 --dpi 600 --out chessboard.png")]
    Board {
        /// chessboard:COLSxROWS:SQUARE or charuco:SXxSY:SQUARE:MARKER:DICT (see `detect --help`)
        #[arg(long)]
        board: fisheye_stereo::detect::Board,
        /// Output PNG
        #[arg(long)]
        out: PathBuf,
        /// Print resolution, dots per inch
        #[arg(long, default_value_t = fisheye_stereo::detect::printable::DEFAULT_DPI)]
        dpi: f64,
        /// Replace an existing output file
        #[arg(long)]
        force: bool,
    },
    /// Generate synthetic observations (observations@1) of a rig with known truth
    Synth {
        /// Output observations@1 file
        #[arg(long)]
        out: PathBuf,
        /// Also write the true rig (calibration@1) here
        #[arg(long)]
        truth: Option<PathBuf>,
        #[arg(long, value_enum, default_value = "equisolid")]
        model: CameraModelArg,
        /// Half field of view across the image width, degrees
        #[arg(long, default_value_t = 95.0)]
        half_fov: f64,
        #[arg(long, default_value_t = 30)]
        views: usize,
        /// Noise per image coordinate, pixels
        #[arg(long, default_value_t = 0.1)]
        noise: f64,
        /// Fraction of observations dropped at random
        #[arg(long, default_value_t = 0.0)]
        missing: f64,
        /// Number of observations displaced by 8–30 px
        #[arg(long, default_value_t = 0)]
        outliers: usize,
        /// Baseline in mm
        #[arg(long, default_value_t = 120.0)]
        baseline: f64,
        /// Use the paper's three-plane target instead of an 11×8 chessboard
        #[arg(long)]
        three_plane: bool,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        force: bool,
    },
    /// Print the GPU adapter wgpu finds (lavapipe on a machine without a GPU)
    Info,
    /// Time LUT building and per-frame rectification (1280×960 RGB pair) on the CPU and GPU
    /// backends; prints a Markdown table
    Bench {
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
    },
}

fn backend_of(b: BackendArg) -> Backend {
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

/// OpenCV's StereoSGBM (MODE_SGBM_3WAY, the same range, as many threads as cores) on a
/// rectified pair, through `python3` (or `$FISHEYE_PYTHON`) with cv2: the median of 5 runs in
/// ms and OpenCV's version; None where that Python or cv2 is missing.
const OPENCV_SGBM: &str = r#"
import sys, time, cv2
l, r = cv2.imread(sys.argv[1], cv2.IMREAD_GRAYSCALE), cv2.imread(sys.argv[2], cv2.IMREAD_GRAYSCALE)
cv2.setNumThreads(int(sys.argv[4]))
s = cv2.StereoSGBM_create(minDisparity=0, numDisparities=int(sys.argv[3]), blockSize=7, P1=8 * 49, P2=32 * 49,
                          disp12MaxDiff=1, mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
s.compute(l, r)
t = []
for _ in range(5):
    a = time.perf_counter()
    s.compute(l, r)
    t.append(time.perf_counter() - a)
print(sorted(t)[2] * 1e3, cv2.__version__)
"#;

fn opencv_sgbm_ms(
    left: &std::path::Path,
    right: &std::path::Path,
    max_disparity: usize,
    threads: usize,
) -> Option<(f64, String)> {
    let python = std::env::var_os("FISHEYE_PYTHON").unwrap_or_else(|| "python3".into());
    let out = std::process::Command::new(python)
        .args(["-c", OPENCV_SGBM])
        .arg(left)
        .arg(right)
        .args([max_disparity.to_string(), threads.to_string()])
        .stderr(std::process::Stdio::null())
        .output()
        .ok()?;
    let text = String::from_utf8(out.stdout).ok()?;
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
    let backend = fisheye_stereo::pipeline::Backend::Cpu;
    let mut matcher = fisheye_stereo::stereo::PairMatcher::new(l.width, l.height, &params, backend)?;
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
    println!("\nmatching alone on the rectified epipolar-equidistant pair ({what}, medians of 5):");
    println!(
        "  fisheye-stereo (CPU, matcher kept, with its default invalidation and intensity refinement): {:.0} ms",
        ours[2]
    );
    match opencv_sgbm_ms(left, right, params.max_disparity, threads) {
        Some((ms, version)) => println!("  OpenCV {version} StereoSGBM MODE_SGBM_3WAY, {threads} threads: {ms:.0} ms"),
        None => println!(
            "  OpenCV: no python3 with cv2 here (pip install opencv-python-headless, or set FISHEYE_PYTHON); \
             benches/match_vs_opencv.py has the full side-by-side"
        ),
    }
    Ok(())
}

/// Check a command's outputs before any work (fisheye_stereo::io::outputs: folders are created
/// as needed, existing files replaced only with --force).
fn check_outputs(outputs: &[fisheye_stereo::io::outputs::Output], force: bool) -> Result<(), Error> {
    fisheye_stereo::io::outputs::check_outputs(outputs, force)
}

/// Run on the GPU, falling back to the CPU with a one-line warning without a wgpu adapter.
fn with_fallback<T>(backend: Backend, mut f: impl FnMut(Backend) -> Result<T, Error>) -> Result<T, Error> {
    match f(backend) {
        Err(Error::NoAdapter(why)) if backend == Backend::Gpu => {
            eprintln!("warning: no GPU adapter ({why}); using the CPU backend");
            f(Backend::Cpu)
        }
        r => r,
    }
}

fn run(cli: Cli) -> Result<(), Error> {
    match cli.command {
        Command::Rectify { calibration, virtual_file, virt, left, right, out, backend, mode, force } => {
            check_outputs(&[Output::folder("--out", &out, &fisheye_stereo::pipeline::RECTIFICATION_FILES)], force)?;
            let rig = load_rig_from(&calibration, virt.limit_to_observed, virt.units, image_size_of(&left))?;
            let rect = match &virtual_file {
                Some(path) => {
                    let rect = VirtualStereo::load(path)?;
                    if let Some(note) = rect.mismatch_with(&rig) {
                        eprintln!("warning: {}: {note}", path.display());
                    }
                    rect
                }
                None => virt.build(&rig)?,
            };
            if let Some(note) = rig.extrapolation_note(&rect) {
                eprintln!("{note}");
            }
            let (l, r) = (Image8::load(&left)?, Image8::load(&right)?);
            check_image_size(&rig, Side::Left, &l, &left.display().to_string())?;
            check_image_size(&rig, Side::Right, &r, &right.display().to_string())?;
            let mode = match mode {
                ModeArg::Lut => SamplingMode::Lut,
                ModeArg::OnTheFly => SamplingMode::OnTheFly,
            };
            let pair = with_fallback(backend_of(backend), |b| rectify_pair(&rig, &rect, &l, &r, b, mode))?;
            let files = write_rectification(&out, &rect, &pair, force)?;
            let via = pair.adapter.clone().unwrap_or_else(|| "CPU".into());
            println!(
                "{} {}×{} via {via}; {:.1} % / {:.1} % of the virtual pixels have a source (left/right)",
                rect.model,
                rect.size[0],
                rect.size[1],
                100.0 * pair.maps[0].coverage(),
                100.0 * pair.maps[1].coverage()
            );
            for f in files {
                println!("wrote {}", f.display());
            }
        }
        Command::Match { left, right, max_disparity, out, backend, invalidation, repeat, force } => {
            fisheye_stereo::stereo::check_max_disparity(max_disparity)?;
            let files = [out.join("disparity.pfm"), out.join("disparity.png")];
            check_outputs(&[Output::folder("--out", &out, &["disparity.pfm", "disparity.png"])], force)?;
            let (l, r) = (Image8::load(&left)?, Image8::load(&right)?);
            let params = invalidation.params(max_disparity)?;
            fisheye_stereo::stereo::check_pair_size(&l, &r)?;
            let t = std::time::Instant::now();
            let mut matcher = with_fallback(backend_of(backend), |b| {
                fisheye_stereo::stereo::PairMatcher::new(l.width, l.height, &params, b)
            })?;
            let disparity = matcher.match_images(&l, &r)?;
            let secs = t.elapsed().as_secs_f64();
            let known = disparity.data.iter().filter(|d| d.is_finite()).count();
            println!(
                "{}×{}, {max_disparity} disparities: {:.1} % of the pixels matched in {:.0} ms",
                l.width,
                l.height,
                100.0 * known as f64 / disparity.data.len().max(1) as f64,
                secs * 1e3
            );
            if repeat > 1 {
                let mut times = Vec::new();
                for _ in 1..repeat {
                    let t = std::time::Instant::now();
                    matcher.match_images(&l, &r)?;
                    times.push(t.elapsed().as_secs_f64() * 1e3);
                }
                let list: Vec<String> = times.iter().map(|t| format!("{t:.1}")).collect();
                times.sort_by(f64::total_cmp);
                println!(
                    "then, with the matcher kept: {} ms (median {:.1} ms)",
                    list.join(", "),
                    times[times.len() / 2]
                );
            }
            if let Some(mb) = peak_resident_mb() {
                println!("peak resident memory so far: {mb:.0} MB");
            }
            let label = files[0].display().to_string();
            fisheye_stereo::io::write_file(&files[0], &fisheye_stereo::io::pfm::encode(&disparity, &label)?, true)?;
            fisheye_stereo::stereo::false_colour(&disparity, max_disparity as f32).save_png(&files[1], true)?;
            for f in &files {
                println!("wrote {}", f.display());
            }
        }
        Command::Convert { input, input2, to, out, units, image_size, opencv_keys, max_refit_error, force } => {
            if !(max_refit_error.is_finite() && max_refit_error > 0.0) {
                return Err(Error::InvalidArgument {
                    name: "--max-refit-error".into(),
                    message: format!("must be a positive number of pixels, got {max_refit_error}"),
                });
            }
            use fisheye_stereo::interop::{self, Format, ReadOptions};
            let format = match to {
                FormatArg::Calibration => Format::Calibration,
                FormatArg::Opencv => Format::OpenCv,
                FormatArg::Kalibr => Format::Kalibr,
                FormatArg::Basalt => Format::Basalt,
                FormatArg::Mrcal => Format::Mrcal,
                FormatArg::Ros => Format::Ros,
            };
            let output = match interop::pair_file_names(format) {
                Some(names) => Output::folder("--out", &out, &names),
                None => Output::file("--out", &out),
            };
            check_outputs(&[output], force)?;
            let image_size = image_size.as_deref().map(|t| parse_size("--image-size", t)).transpose()?;
            let opencv_keys = match opencv_keys {
                None => None,
                Some(text) => {
                    let keys: Vec<String> = text.split(',').map(|k| k.trim().to_string()).collect();
                    let keys: [String; 6] = keys.try_into().map_err(|_| Error::InvalidArgument {
                        name: "--opencv-keys".into(),
                        message: format!("`{text}`: give six names, for K1 D1 K2 D2 R T"),
                    })?;
                    Some(keys)
                }
            };
            let options = ReadOptions {
                units: units.map(UnitsArg::units),
                image_size,
                opencv_keys,
                max_refit_error: Some(max_refit_error),
            };
            let inputs: Vec<PathBuf> = std::iter::once(input.clone()).chain(input2).collect();
            let imported = interop::read(&inputs, &options)?;
            for note in &imported.notes {
                eprintln!("{note}");
            }
            let rig = &imported.rig;
            println!("read {} ({}): {} mm", input.display(), imported.format.name(), rig.summary());
            let units = units.map(UnitsArg::units).unwrap_or(interop::Units::Mm);
            let (files, notes) =
                interop::write(rig, format, &out, &interop::WriteOptions { units, overwrite: force, max_refit_error })?;
            for note in notes {
                eprintln!("{note}");
            }
            for f in files {
                println!("wrote {}", f.display());
            }
        }
        Command::Virtual { calibration, virt, out, force } => {
            check_outputs(&[Output::file("--out", &out)], force)?;
            let rig = load_rig_from(&calibration, virt.limit_to_observed, virt.units, None)?;
            let rect = virt.build(&rig)?;
            if let Some(note) = rig.extrapolation_note(&rect) {
                eprintln!("{note}");
            }
            rect.save(&out, force)?;
            println!(
                "wrote {} ({} {}×{}, c = {:.2}/{:.2})",
                out.display(),
                rect.model,
                rect.size[0],
                rect.size[1],
                rect.cx,
                rect.cy
            );
        }
        Command::Demo { out, backend, force } => {
            check_outputs(&[Output::folder("--out", &out, &fisheye_stereo::demo::demo_files())], force)?;
            eprintln!("rendering a 1280×960 fish-eye pair of the built-in room and rectifying it …");
            let report = with_fallback(backend_of(backend), |b| fisheye_stereo::demo::run_demo(&out, b, force))?;
            println!("backend: {}", report.adapter.as_deref().unwrap_or("CPU"));
            for (m, size, cov) in &report.models {
                println!("{m}: {}×{} virtual image, {:.1} % with a source", size[0], size[1], 100.0 * cov);
            }
            for f in &report.files {
                println!("wrote {}", f.display());
            }
            println!("open the *-equidistant.png / *-stereographic.png pairs: each drawn row crosses the same scene points in both images");
            eprintln!("dense stereo: render a room with boxes and spheres (true depth known) → rectify → match → triangulate …");
            let rig = fisheye_stereo::demo::demo_rig();
            let scene = fisheye_stereo::stereo::scene::Scene::default();
            // rendered on the GPU (shaders/render_scene.wgsl) when there is one
            let mut match_backend = report.backend;
            let images = match (report.backend, fisheye_stereo::gpu::GpuContext::headless()) {
                (fisheye_stereo::pipeline::Backend::Gpu, Ok(ctx)) => {
                    if ctx.adapter_info.device_type == wgpu::DeviceType::Cpu {
                        // On a software adapter the CPU twin matches ~5× faster, bit for bit
                        // the same (tests/stereo.rs); `fisheye-stereo stereo --backend gpu` forces the kernels.
                        eprintln!(
                            "note: {} is a software adapter: matching on the CPU twin (same result, faster here)",
                            ctx.adapter_info.name
                        );
                        match_backend = fisheye_stereo::pipeline::Backend::Cpu;
                    }
                    fisheye_stereo::gpu::scene_renderer::render_scene_pair(&ctx, &scene, &rig)?.0
                }
                _ => scene.render_pair(&rig).0,
            };
            println!("\n| model | points kept | of them > 5 % off the surface | pixels seen by both (≤ 3 m) | with a depth | median abs. rel. depth error (≤ 3 m) | p90 | occluded pixels kept | matching |");
            println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
            let mut files = Vec::new();
            for model in [RectificationModel::EpipolarEquidistant, RectificationModel::EpipolarStereographic] {
                let (acc, secs, f) = with_fallback(match_backend, |b| {
                    fisheye_stereo::demo::run_stereo_demo(&out, &scene, &rig, &images, model, b, force)
                })?;
                println!(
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
                    if match_backend == fisheye_stereo::pipeline::Backend::Gpu { "GPU" } else { "CPU" }
                );
                files.extend(f);
            }
            for f in &files {
                println!("wrote {}", f.display());
            }
            // the matcher against OpenCV's, side by side on the rectified equidistant pair
            if let [_, _, left, right, ..] = &files[..] {
                match_against_opencv(left, right)?;
            }
        }
        Command::Stereo {
            calibration,
            left,
            right,
            out,
            model,
            max_disparity,
            backend,
            limit_to_observed,
            units,
            invalidation,
            max_depth_error,
            force,
        } => {
            // checked before anything is worked out, so a refused run leaves no half of its files
            let names: Vec<&str> = fisheye_stereo::pipeline::RECTIFICATION_FILES
                .iter()
                .chain(&fisheye_stereo::stereo::RESULT_FILES)
                .copied()
                .collect();
            check_outputs(&[Output::folder("--out", &out, &names)], force)?;
            if max_depth_error.is_nan() || max_depth_error <= 0.0 {
                return Err(Error::InvalidArgument {
                    name: "--max-depth-error".into(),
                    message: format!("a positive fraction of the distance (e.g. 0.02) or inf, got {max_depth_error}"),
                });
            }
            let rig = load_rig_from(&calibration, limit_to_observed, units, image_size_of(&left))?;
            let model = match model {
                EpipolarModelArg::EpipolarEquidistant => RectificationModel::EpipolarEquidistant,
                EpipolarModelArg::EpipolarStereographic => RectificationModel::EpipolarStereographic,
            };
            let rect = VirtualStereo::for_rig(&rig, model, &VirtualOptions::default())?;
            if let Some(note) = rig.extrapolation_note(&rect) {
                eprintln!("{note}");
            }
            let bad = |m: String| Error::InvalidArgument { name: "--max-disparity".into(), message: m };
            let text = max_disparity.trim().to_ascii_lowercase();
            let px = match text.strip_suffix("deg") {
                Some(deg) => {
                    let deg: f64 = deg.trim().parse().map_err(|_| bad(format!("`{max_disparity}` is not an angle")))?;
                    (deg.to_radians() * rect.cx * model.angular_scale().x).ceil()
                }
                None => text.parse::<f64>().map_err(|_| bad(format!("`{max_disparity}` is not a number of pixels")))?,
            };
            if !(2.0..=1024.0).contains(&px) {
                return Err(bad(format!("{px} pixels: use 2 to 1024")));
            }
            let (l, r) = (Image8::load(&left)?, Image8::load(&right)?);
            check_image_size(&rig, Side::Left, &l, &left.display().to_string())?;
            check_image_size(&rig, Side::Right, &r, &right.display().to_string())?;
            let pair = with_fallback(backend_of(backend), |b| rectify_pair(&rig, &rect, &l, &r, b, SamplingMode::Lut))?;
            let params = fisheye_stereo::stereo::SgmParams { max_depth_error, ..invalidation.params(px as usize)? };
            let t = std::time::Instant::now();
            let result =
                fisheye_stereo::stereo::match_pair(&rect, &pair.images[0], &pair.images[1], &pair.maps, &params)?;
            let known = result.disparity.data.iter().filter(|d| d.is_finite()).count();
            let valid = pair.maps[0].source_mask().iter().filter(|&&v| v).count();
            println!(
                "{} {}×{}, disparities 0..{}: {:.1} % of the left pixels with a source matched, {} points ({:.0} ms)",
                model,
                rect.size[0],
                rect.size[1],
                params.max_disparity,
                100.0 * known as f64 / valid.max(1) as f64,
                result.points.len(),
                t.elapsed().as_secs_f64() * 1e3
            );
            let mut files = write_rectification(&out, &rect, &pair, force)?;
            files.extend(fisheye_stereo::stereo::write_result(&out, &result, params.max_disparity as f32, force)?);
            for f in files {
                println!("wrote {}", f.display());
            }
        }
        Command::Detect { images, out, overlays, force } => {
            check_outputs(&[Output::file("--out", &out)], force)?;
            let overlays_check = |pairs: &[fisheye_stereo::detect::ImagePair]| match &overlays {
                Some(dir) => check_outputs(&[Output::folder("--overlays", dir, &overlay_names(pairs))], force),
                None => Ok(()),
            };
            let found =
                detect_images(&images.left_dir, &images.right_dir, &images.board, images.no_refine, overlays_check)?;
            found.observations.save(&out, force)?;
            println!("wrote {}", out.display());
            if let Some(dir) = overlays {
                let files = fisheye_stereo::detect::overlay::write_overlays(&dir, &found, &images.board, None, force)?;
                println!("wrote {} overlays into {}", files.len(), dir.display());
            }
        }
        Command::Calibrate {
            observations,
            images,
            observations_out,
            model,
            distortion,
            significance,
            refine_target,
            max_outlier_fraction,
            out,
            report,
            force,
        } => {
            use fisheye_stereo::calib::calibrate::{CalibrationOptions, DistortionTerms};
            let mut outputs = vec![Output::file("--out", &out)];
            if let Some(p) = &observations_out {
                outputs.push(Output::file("--observations-out", p));
            }
            let report_output = |extra: Vec<String>| {
                report.as_ref().map(|dir| {
                    let names: Vec<String> = fisheye_stereo::calib::report::REPORT_FILES
                        .iter()
                        .map(|s| s.to_string())
                        .chain(extra)
                        .collect();
                    Output::folder("--report", dir, &names)
                })
            };
            check_outputs(&outputs.iter().cloned().chain(report_output(Vec::new())).collect::<Vec<_>>(), force)?;
            let detection = match (&observations, &images.left_dir, &images.right_dir, &images.board) {
                (Some(_), ..) => None,
                (None, Some(l), Some(r), Some(b)) => {
                    // the report's overlays are named after the images: checked once they are paired
                    let overlays_check = |pairs: &[fisheye_stereo::detect::ImagePair]| {
                        let all: Vec<_> = outputs.iter().cloned().chain(report_output(overlay_names(pairs))).collect();
                        check_outputs(&all, force)
                    };
                    Some((detect_images(l, r, b, images.no_refine, overlays_check)?, *b))
                }
                _ => {
                    return Err(Error::InvalidArgument {
                        name: "observations".into(),
                        message: "give an observations@1 file, or --left-dir, --right-dir and --board".into(),
                    })
                }
            };
            let obs = match (&observations, &detection) {
                (Some(path), _) => fisheye_stereo::calib::Observations::load(path)?,
                (None, Some((d, _))) => d.observations.clone(),
                (None, None) => unreachable!("checked above"),
            };
            if let (Some(p), Some(_)) = (&observations_out, &detection) {
                obs.save(p, force)?;
                println!("wrote {}", p.display());
            }
            let distortion = match distortion {
                DistortionArg::Auto => None,
                DistortionArg::None => Some(DistortionTerms::None),
                DistortionArg::Radial => Some(DistortionTerms::Radial),
                DistortionArg::RadialK4 => Some(DistortionTerms::RadialK4),
                DistortionArg::Radtan => Some(DistortionTerms::RadTan),
                DistortionArg::RadtanK4 => Some(DistortionTerms::RadTanK4),
            };
            let options = CalibrationOptions {
                model: model.model(),
                distortion,
                significance,
                refine_target,
                max_outlier_fraction,
                ..Default::default()
            };
            let start = std::time::Instant::now();
            // calibration errors name what was calibrated (a view with too few points names itself)
            let source = match (&observations, &images.left_dir) {
                (Some(p), _) => p.display().to_string(),
                (None, Some(l)) => format!("the images of {}", l.display()),
                (None, None) => String::new(),
            };
            let skipped_before = detection.as_ref().map(|(d, _)| d.skipped.clone()).unwrap_or_default();
            let cal = fisheye_stereo::pipeline::calibrate_observations(&obs, &options, &source, &skipped_before)?;
            // the detection's own were reported as it ran
            for (name, why) in &cal.views_skipped[skipped_before.len()..] {
                eprintln!("warning: view `{name}` left out: {why}");
            }
            for w in &cal.warnings {
                eprintln!("warning: {w}");
            }
            print!("{}", fisheye_stereo::calib::report::summary(&cal));
            println!("({:.0} ms)", start.elapsed().as_secs_f64() * 1e3);
            cal.rig.save(&out, force)?;
            println!("wrote {}", out.display());
            if let Some(dir) = report {
                for f in fisheye_stereo::calib::report::write_report(&dir, &cal, &obs, force)? {
                    println!("wrote {}", f.display());
                }
                if let Some((d, board)) = &detection {
                    let files = fisheye_stereo::detect::overlay::write_overlays(&dir, d, board, Some(&cal), force)?;
                    println!("wrote {} overlays into {}", files.len(), dir.display());
                }
            }
        }
        Command::Board { board, out, dpi, force } => {
            check_outputs(&[Output::file("--out", &out)], force)?;
            let page = fisheye_stereo::detect::printable::render_printable(&board, dpi)?;
            page.save_png(&out, force)?;
            println!(
                "wrote {} ({}×{} px, {:.0} × {:.0} mm at {dpi} dpi): {}",
                out.display(),
                page.image.width(),
                page.image.height(),
                page.size_mm.0,
                page.size_mm.1,
                page.caption
            );
        }
        Command::Synth {
            out,
            truth,
            model,
            half_fov,
            views,
            noise,
            missing,
            outliers,
            baseline,
            three_plane,
            seed,
            force,
        } => {
            use fisheye_stereo::calib::synth::{generate, Board, SynthConfig};
            let mut outputs = vec![Output::file("--out", &out)];
            if let Some(t) = &truth {
                outputs.push(Output::file("--truth", t));
            }
            check_outputs(&outputs, force)?;
            let model = model.model().ok_or_else(|| Error::InvalidArgument {
                name: "--model".into(),
                message: "synth needs a model, not auto".into(),
            })?;
            let board =
                if three_plane { Board::ThreePlane { n: 6, square: 40.0 } } else { SynthConfig::default().board };
            let cfg = SynthConfig {
                model,
                half_fov_deg: half_fov,
                views,
                noise_px: noise,
                missing,
                outliers,
                baseline,
                board,
                seed,
                ..Default::default()
            };
            let data = generate(&cfg);
            data.observations.save(&out, force)?;
            println!(
                "wrote {} ({} views, {} target points)",
                out.display(),
                data.observations.views.len(),
                data.observations.target.len()
            );
            if let Some(t) = truth {
                data.rig.save(&t, force)?;
                println!("wrote {}", t.display());
            }
        }
        Command::Info => {
            let ctx = fisheye_stereo::gpu::GpuContext::headless()?;
            println!("GPU adapter: {}", ctx.describe());
        }
        Command::Bench { inputs_out: Some(dir), .. } if dir.exists() && !dir.is_dir() => {
            // the inputs are written after the timing: a file in the way is said first
            check_outputs(&[Output::folder::<&str>("--inputs-out", &dir, &[])], true)?;
        }
        Command::Bench { runs, stereo: true, cpu_only, inputs_out, .. } => {
            let (rows, adapter) =
                fisheye_stereo::bench::run_stereo(runs.clamp(1, 10), !cpu_only, inputs_out.as_deref(), |s| {
                    eprintln!("… {s}")
                })?;
            println!("cores: {}", std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
            if let Some(a) = adapter {
                println!("GPU adapter: {a}");
            }
            print!(
                "{}",
                fisheye_stereo::bench::table(&rows).replace("1280×960 pair → 1280×960 virtual pair", "dense matching")
            );
        }
        Command::Bench { runs, detection: true, detect_dir, board, .. } => {
            let rows =
                fisheye_stereo::bench::run_detection(detect_dir.as_deref(), &board, runs, |s| eprintln!("… {s}"))?;
            println!("cores: {}", std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
            print!(
                "{}",
                fisheye_stereo::bench::table(&rows).replace("1280×960 pair → 1280×960 virtual pair", "detection")
            );
        }
        Command::Bench { calibration_sweep: true, .. } => {
            use fisheye_stereo::calib::sweep::{all_cases, run_case, sweep_table};
            let cases = all_cases();
            let bar = indicatif::ProgressBar::new(cases.len() as u64);
            let mut rows = Vec::new();
            for case in &cases {
                bar.set_message(format!("{} {:.0}°", case.model, case.half_fov_deg));
                rows.push(run_case(case)?);
                bar.inc(1);
            }
            bar.finish_and_clear();
            println!("cores: {}", std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
            print!("{}", sweep_table(&rows));
        }
        Command::Bench { runs, calibration: true, .. } => {
            let rows = fisheye_stereo::bench::run_calibration(runs.clamp(1, 5), |s| eprintln!("… {s}"))?;
            println!("cores: {}", std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
            print!(
                "{}",
                fisheye_stereo::bench::table(&rows).replace("1280×960 pair → 1280×960 virtual pair", "calibration")
            );
        }
        Command::Bench { runs, cpu_only, inputs_out, .. } => {
            let (rows, adapter) =
                fisheye_stereo::bench::run(runs.max(1), !cpu_only, inputs_out.as_deref(), |s| eprintln!("… {s}"))?;
            println!("cores: {}", std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
            if let Some(a) = adapter {
                println!("GPU adapter: {a}");
            }
            print!("{}", fisheye_stereo::bench::table(&rows));
        }
    }
    Ok(())
}

/// The Vulkan loader's window-system probes print `error: XDG_RUNTIME_DIR is invalid or not
/// set` on a headless machine although nothing is wrong; with a private runtime folder they
/// stay quiet. Called first, while the process has one thread.
#[cfg(unix)]
fn quiet_window_system_probes() {
    let valid = std::env::var_os("XDG_RUNTIME_DIR").map(std::path::PathBuf::from).is_some_and(|p| p.is_dir());
    if valid {
        return;
    }
    let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
    let dir = std::env::temp_dir().join(format!("fisheye-stereo-runtime-{user}"));
    let made = std::fs::create_dir_all(&dir).is_ok() && {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)).is_ok()
    };
    if made {
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}

#[cfg(not(unix))]
fn quiet_window_system_probes() {}

fn main() -> ExitCode {
    quiet_window_system_probes();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// This process's peak resident memory in MB (Linux: VmHWM of /proc/self/status, which,
/// unlike a parent's wait4, does not count what the process was before its exec).
fn peak_resident_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.trim_start_matches("VmHWM:").trim().trim_end_matches("kB").trim().parse().ok()?;
    Some(kb / 1024.0)
}
