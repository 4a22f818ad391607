//! The argument types several commands share.

use clap::ValueEnum;
use fisheye_stereo::{Error, RectificationModel, StereoRig, VirtualOptions, VirtualStereo};
use std::path::PathBuf;

#[derive(Clone, Copy, ValueEnum)]
pub enum BackendArg {
    /// The GPU, unless the adapter is a software rasterizer (llvmpipe: the CPU backend is faster there) or
    /// there is none; says which in one line
    Auto,
    /// WGSL compute shaders through wgpu (lavapipe when there is no GPU); falls back to cpu with a warning
    Gpu,
    /// Rust on all cores
    Cpu,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ModeArg {
    /// Build a look-up table once, then sample from it
    Lut,
    /// Evaluate the map per pixel (no table in memory)
    OnTheFly,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum ModelArg {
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
pub enum CameraModelArg {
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
    pub fn model(self) -> Option<fisheye_stereo::ProjectionModel> {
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
pub enum EpipolarModelArg {
    /// x' = c·ψ, y' = c·β (eq 7)
    EpipolarEquidistant,
    /// x' = c·tan(ψ/2), y' = c·tan(β/2) (eq 9)
    EpipolarStereographic,
}

/// Image folders and the board.
#[derive(clap::Args)]
pub struct ImageArgs {
    /// Folder of left-camera images (PNG/JPEG/TIFF, 8 or 16 bit, gray or colour)
    #[arg(long)]
    pub left_dir: PathBuf,
    /// Folder of right-camera images
    #[arg(long)]
    pub right_dir: PathBuf,
    /// The board: chessboard:COLSxROWS:SQUARE (inner corners), charuco:SXxSY:SQUARE:MARKER:DICT (squares,
    /// OpenCV ≥ 4.6 layout, e.g. charuco:11x8:30:22:DICT_5X5_100), aprilgrid:COLSxROWS:TAGSIZE:SPACING (Kalibr's
    /// tag36h11 grid, e.g. aprilgrid:6x6:88mm:0.3) or a Kalibr target .yaml; partial views of ChArUco boards and
    /// AprilGrids count; lengths in mm or with a cm/m suffix
    #[arg(long)]
    pub board: fisheye_stereo::detect::Board,
    /// Report the detector's own corner positions instead of refining them
    #[arg(long)]
    pub no_refine: bool,
}

/// Image folders and the board, when observations are not given.
#[derive(clap::Args)]
pub struct OptionalImageArgs {
    /// Folder of left-camera images (PNG/JPEG/TIFF, 8 or 16 bit, gray or colour)
    #[arg(long, requires_all = ["right_dir", "board"], conflicts_with = "observations")]
    pub left_dir: Option<PathBuf>,
    /// Folder of right-camera images
    #[arg(long, requires = "left_dir")]
    pub right_dir: Option<PathBuf>,
    /// The board: chessboard:COLSxROWS:SQUARE (inner corners), charuco:SXxSY:SQUARE:MARKER:DICT (squares,
    /// OpenCV ≥ 4.6 layout, e.g. charuco:11x8:30:22:DICT_5X5_100), aprilgrid:COLSxROWS:TAGSIZE:SPACING (Kalibr's
    /// tag36h11 grid, e.g. aprilgrid:6x6:88mm:0.3) or a Kalibr target .yaml; partial views of ChArUco boards and
    /// AprilGrids count; lengths in mm or with a cm/m suffix
    #[arg(long, requires = "left_dir")]
    pub board: Option<fisheye_stereo::detect::Board>,
    /// Report the detector's own corner positions instead of refining them
    #[arg(long)]
    pub no_refine: bool,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum DistortionArg {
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
pub struct VirtualArgs {
    /// Rectification model of the virtual camera (ignored with --virtual)
    #[arg(long, value_enum, default_value = "epipolar-equidistant")]
    pub model: ModelArg,
    /// Virtual image width in pixels (default: fits the common field of view at the real centre's resolution)
    #[arg(long)]
    pub width: Option<u32>,
    /// Virtual image height in pixels
    #[arg(long)]
    pub height: Option<u32>,
    /// Virtual principal distance c_xV in pixels per normalised unit
    #[arg(long)]
    pub cx: Option<f64>,
    /// Virtual principal distance c_yV
    #[arg(long)]
    pub cy: Option<f64>,
    /// Virtual principal point x_HV (pixels)
    #[arg(long)]
    pub xh: Option<f64>,
    /// Virtual principal point y_HV (pixels)
    #[arg(long)]
    pub yh: Option<f64>,
    /// Image no ray beyond the angle off each camera's axis at which the calibration saw target
    /// points (quality.max_observed_angle_deg): the lens model is not extrapolated
    #[arg(long)]
    pub limit_to_observed: bool,
    /// Length units of an OpenCV calibration file, which carries none (default mm; other formats say theirs)
    #[arg(long, value_enum)]
    pub units: Option<UnitsArg>,
}

/// The matcher's invalidation (stereo, match).
#[derive(clap::Args)]
pub struct InvalidationArgs {
    /// Uniqueness, percent: a disparity is kept only where every aggregated cost more than 1 px
    /// from the minimum exceeds it by this much (OpenCV's uniquenessRatio; 0: off)
    #[arg(long, default_value_t = fisheye_stereo::stereo::cpu::sgm::DEFAULT_UNIQUENESS)]
    pub uniqueness: u16,
    /// Texture threshold: no disparity where the 7×7 window's sum of |I(x+1) − I(x)| (42
    /// differences) is below this (42 = one grey level on average; 0: off)
    #[arg(long, default_value_t = fisheye_stereo::stereo::cpu::sgm::DEFAULT_TEXTURE_THRESHOLD)]
    pub texture_threshold: u32,
    /// Speckle filter: connected regions of disparity (steps ≤ 1 px) smaller than this many pixels
    /// are removed (OpenCV's filterSpeckles; 0: off)
    #[arg(long, default_value_t = fisheye_stereo::stereo::cpu::sgm::DEFAULT_SPECKLE_SIZE)]
    pub speckle_size: usize,
    /// SGM paths: `downward` (←, →, ↓, ↘, ↙ in one sweep from the top: no cost volume, the
    /// fast CPU matcher pipelines rows) or `cross` (←, →, ↓, ↑: Hirschmüller's axes, needs a
    /// volume); both backends give the same result for either
    #[arg(long, value_enum, default_value_t = PathsArg::Downward)]
    pub paths: PathsArg,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum PathsArg {
    Downward,
    Cross,
}

impl InvalidationArgs {
    pub fn params(&self, max_disparity: usize) -> Result<fisheye_stereo::stereo::SgmParams, Error> {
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
pub enum UnitsArg {
    Mm,
    Cm,
    M,
}

impl UnitsArg {
    pub fn units(self) -> fisheye_stereo::interop::Units {
        use fisheye_stereo::interop::Units;
        match self {
            UnitsArg::Mm => Units::Mm,
            UnitsArg::Cm => Units::Cm,
            UnitsArg::M => Units::M,
        }
    }
}

impl VirtualArgs {
    pub fn build(&self, rig: &StereoRig) -> Result<VirtualStereo, Error> {
        let opts = VirtualOptions::from_values(self.width, self.height, self.cx, self.cy, self.xh, self.yh)?;
        VirtualStereo::for_rig(rig, self.model.into(), &opts)
    }
}
