//! `fisheye-stereo synth`.

use super::args::*;
use fisheye_stereo::io::outputs::{check_outputs, Output};
use fisheye_stereo::Error;
use std::path::PathBuf;

/// Generate synthetic observations (observations@1) of a rig with known truth
#[derive(clap::Args)]
pub struct Args {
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
}

pub fn run(args: Args) -> Result<(), Error> {
    let Args { out, truth, model, half_fov, views, noise, missing, outliers, baseline, three_plane, seed, force } =
        args;
    use fisheye_stereo::testbench::synth::{generate, Board, SynthConfig};
    let mut outputs = vec![Output::file("--out", &out)];
    if let Some(t) = &truth {
        outputs.push(Output::file("--truth", t));
    }
    check_outputs(&outputs, force)?;
    let model = model.model().ok_or_else(|| Error::InvalidArgument {
        name: "--model".into(),
        message: "synth needs a model, not auto".into(),
    })?;
    let board = if three_plane { Board::ThreePlane { n: 6, square: 40.0 } } else { SynthConfig::default().board };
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
    say!(
        "wrote {} ({} views, {} target points)",
        out.display(),
        data.observations.views.len(),
        data.observations.target.len()
    );
    if let Some(t) = truth {
        data.rig.save(&t, force)?;
        say!("wrote {}", t.display());
    }
    Ok(())
}
