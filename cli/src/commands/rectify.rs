//! `fisheye-stereo rectify`.

use super::args::*;
use super::*;
use fisheye_stereo::gpu::SamplingMode;
use fisheye_stereo::io::outputs::{check_outputs, Output};
use fisheye_stereo::pipeline::{check_image_size, rectify_pair, write_rectification};
use fisheye_stereo::{Error, Image8, Side, VirtualStereo};
use std::path::PathBuf;

/// Rectify a stereo pair: writes DIR/left.png, DIR/right.png, DIR/rectification.json and
/// DIR/{left,right}_map_{x,y}.pfm (maps usable as-is by cv2.remap; −1 = no source)
#[derive(clap::Args)]
#[command(
    after_help = "Examples:\n  fisheye-stereo rectify --calibration cal.json --left l.png --right r.png --out rect\n  \
fisheye-stereo rectify --calibration cal.json --model epipolar-stereographic --width 1280 --height 960 --left l.png --right r.png --out rect\n  \
fisheye-stereo rectify --calibration cal.json --virtual rect/rectification.json --left l2.png --right r2.png --out rect2"
)]
pub struct Args {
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
}

pub fn run(args: Args) -> Result<(), Error> {
    let Args { calibration, virtual_file, virt, left, right, out, backend, mode, force } = args;
    check_outputs(&[Output::folder("--out", &out, &fisheye_stereo::pipeline::RECTIFICATION_FILES)], force)?;
    let rig = load_rig_from(&calibration, virt.limit_to_observed, virt.units, image_size_of(&left))?;
    let rect = match &virtual_file {
        Some(path) => {
            let rect = VirtualStereo::load(path)?;
            if let Some(note) = rect.mismatch_with(&rig) {
                note!("warning: {}: {note}", path.display());
            }
            rect
        }
        None => virt.build(&rig)?,
    };
    if let Some(note) = rect.extrapolation_note(&rig) {
        note!("{note}");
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
    say!(
        "{} {}×{} via {via}; {:.1} % / {:.1} % of the virtual pixels have a source (left/right)",
        rect.model,
        rect.size[0],
        rect.size[1],
        100.0 * pair.maps[0].coverage(),
        100.0 * pair.maps[1].coverage()
    );
    for f in files {
        say!("wrote {}", f.display());
    }
    Ok(())
}
