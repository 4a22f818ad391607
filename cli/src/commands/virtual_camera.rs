//! `fisheye-stereo virtual`.

use super::args::*;
use super::*;
use fisheye_stereo::io::outputs::{check_outputs, Output};
use fisheye_stereo::Error;
use std::path::PathBuf;

/// Write the default virtual camera (rectification@1) of a calibration, to inspect or edit
#[derive(clap::Args)]
pub struct Args {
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
}

pub fn run(args: Args) -> Result<(), Error> {
    let Args { calibration, virt, out, force } = args;
    check_outputs(&[Output::file("--out", &out)], force)?;
    let rig = load_rig_from(&calibration, virt.limit_to_observed, virt.units, None)?;
    let rect = virt.build(&rig)?;
    if let Some(note) = rect.extrapolation_note(&rig) {
        note!("{note}");
    }
    rect.save(&out, force)?;
    say!(
        "wrote {} ({} {}×{}, c = {:.2}/{:.2})",
        out.display(),
        rect.model,
        rect.size[0],
        rect.size[1],
        rect.cx,
        rect.cy
    );
    Ok(())
}
