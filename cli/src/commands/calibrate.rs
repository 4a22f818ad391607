//! `fisheye-stereo calibrate`.

use super::args::*;
use super::*;
use fisheye_stereo::io::outputs::{check_outputs, Output};
use fisheye_stereo::Error;
use std::path::PathBuf;

/// Calibrate a stereo rig from target observations (observations@1) or straight from image folders:
/// self-calibrating bundle adjustment, no initial guess needed, model selection by σ̂0 with --model auto
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  fisheye-stereo synth --out obs.json --model equisolid --half-fov 95\n  \
fisheye-stereo calibrate obs.json --model auto --out cal.json --report report\n  \
fisheye-stereo calibrate --left-dir imgs/left --right-dir imgs/right --board chessboard:9x6:24.23 --out cal.json --report report")]
pub struct Args {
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
    /// Beyond this fraction of outliers the residual field decides whether a model fits: a
    /// systematic field (χ² over image cells) refuses it, noisy corners do not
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
}

pub fn run(args: Args) -> Result<(), Error> {
    let Args {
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
    } = args;
    use fisheye_stereo::calib::calibrate::{CalibrationOptions, DistortionTerms};
    let mut outputs = vec![Output::file("--out", &out)];
    if let Some(p) = &observations_out {
        outputs.push(Output::file("--observations-out", p));
    }
    let report_output = |extra: Vec<String>| {
        report.as_ref().map(|dir| {
            let names: Vec<String> =
                fisheye_stereo::calib::report::REPORT_FILES.iter().map(|s| s.to_string()).chain(extra).collect();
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
        say!("wrote {}", p.display());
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
        note!("warning: view `{name}` left out: {why}");
    }
    for w in &cal.warnings {
        note!("warning: {w}");
    }
    say_text!("{}", fisheye_stereo::calib::report::summary(&cal));
    say!("({:.0} ms)", start.elapsed().as_secs_f64() * 1e3);
    cal.rig.save(&out, force)?;
    say!("wrote {}", out.display());
    if let Some(dir) = report {
        for f in fisheye_stereo::calib::report::write_report(&dir, &cal, &obs, force)? {
            say!("wrote {}", f.display());
        }
        if let Some((d, board)) = &detection {
            let files = fisheye_stereo::detect::overlay::write_overlays(&dir, d, board, Some(&cal), force)?;
            say!("wrote {} overlays into {}", files.len(), dir.display());
        }
    }
    Ok(())
}
