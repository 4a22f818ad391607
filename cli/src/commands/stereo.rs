//! `fisheye-stereo stereo`.

use super::args::*;
use super::*;
use fisheye_stereo::gpu::SamplingMode;
use fisheye_stereo::io::outputs::{check_outputs, Output};
use fisheye_stereo::pipeline::{check_image_size, rectify_pair, write_rectification};
use fisheye_stereo::stereo::range::{at_range_limit, nearest_distance, DisparityRange, RANGE_LIMIT_NOTE};
use fisheye_stereo::{Error, Image8, RectificationModel, Side, VirtualOptions, VirtualStereo};
use std::path::PathBuf;

/// Dense stereo: rectify a pair, match along rows (census + semi-global matching, left-right check),
/// triangulate exactly in the epipolar planes (rays beyond 90° included)
#[derive(clap::Args)]
#[command(after_help = "Writes into --out: left.png, right.png (rectified), rectification.json, the maps, \
disparity.pfm (x_L − x_R in virtual pixels, inf where unknown), depth.pfm (distance from the left centre, target units), \
depth_sigma.pfm (its standard deviation), points.ply (left-camera coordinates, coloured, a float `sigma` per point) \
and disparity.png (false colour).\n\n\
By default a pixel loses its disparity where its window is flat to the last bit (--texture-threshold 10), \
where the left-right check fails, and where its depth σ exceeds --max-depth-error; --uniqueness (e.g. 10) and \
--speckle-size (e.g. 100) remove more, mostly right points on real images; `--texture-threshold 0 --max-depth-error inf` \
keeps all that passes the left-right check.\n\n\
Example:\n  fisheye-stereo stereo --calibration cal.json --left l.png --right r.png --out stereo --max-disparity 64")]
pub struct Args {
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
    /// Largest disparity searched: pixels (e.g. 64), an angle of parallax (e.g. 8deg) or the nearest
    /// distance to reach (e.g. 300mm, 0.3m: at right angles to the baseline, in the calibration's units
    /// as mm); a note says so when many matches sit at the limit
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
    /// (σ for a disparity σ of 0.09 px, more where the virtual image upsamples its source,
    /// propagated exactly): removes the ill-conditioned zones near the baseline direction, far
    /// away and where the virtual image stretches by itself; `inf` keeps every point
    #[arg(long, default_value_t = fisheye_stereo::stereo::cpu::sgm::DEFAULT_MAX_DEPTH_ERROR)]
    max_depth_error: f64,
    /// Write no disparity.png (the false-colour preview)
    #[arg(long)]
    no_preview: bool,
    /// Replace existing output files
    #[arg(long)]
    force: bool,
}

pub fn run(args: Args) -> Result<(), Error> {
    let Args {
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
        no_preview,
        force,
    } = args;
    // checked before anything is worked out, so a refused run leaves no half of its files
    let names: Vec<&str> = fisheye_stereo::pipeline::RECTIFICATION_FILES
        .iter()
        .chain(&fisheye_stereo::stereo::RESULT_FILES)
        .copied()
        .filter(|n| !(no_preview && *n == "disparity.png"))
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
    if let Some(note) = rect.extrapolation_note(&rig) {
        note!("{note}");
    }
    let px = max_disparity.parse::<DisparityRange>()?.pixels(&rect)? as f64;
    let (l, r) = (Image8::load(&left)?, Image8::load(&right)?);
    check_image_size(&rig, Side::Left, &l, &left.display().to_string())?;
    check_image_size(&rig, Side::Right, &r, &right.display().to_string())?;
    let pair = with_fallback(backend_of(backend), |b| rectify_pair(&rig, &rect, &l, &r, b, SamplingMode::Lut))?;
    let params = fisheye_stereo::stereo::SgmParams { max_depth_error, ..invalidation.params(px as usize)? };
    let t = std::time::Instant::now();
    let result = fisheye_stereo::matcher::match_pair(&rect, &pair.images[0], &pair.images[1], &pair.maps, &params)?;
    let known = result.disparity.data.iter().filter(|d| d.is_finite()).count();
    let valid = pair.maps[0].source_mask().iter().filter(|&&v| v).count();
    let reach = nearest_distance(&rect, params.max_disparity);
    say!(
        "{} {}×{}, disparities 0..{} (reaching {reach:.0} mm at right angles to the baseline): {:.1} % of the left pixels with a source matched, {} points ({:.0} ms)",
        model,
        rect.size[0],
        rect.size[1],
        params.max_disparity,
        100.0 * known as f64 / valid.max(1) as f64,
        result.points.len(),
        t.elapsed().as_secs_f64() * 1e3
    );
    let limit = at_range_limit(&result.disparity, params.max_disparity);
    if limit > RANGE_LIMIT_NOTE {
        note!(
            "{:.1} % of the matches sit at the range's limit: the scene comes closer than {reach:.0} mm; raise --max-disparity (pixels, an angle such as 12deg, or the nearest distance such as {:.0}mm)",
            100.0 * limit,
            0.5 * reach
        );
    }
    let mut files = write_rectification(&out, &rect, &pair, force)?;
    let max = params.max_disparity as f32;
    files.extend(fisheye_stereo::stereo::write_result_files(&out, &result, max, !no_preview, force)?);
    for f in files {
        say!("wrote {}", f.display());
    }
    Ok(())
}
