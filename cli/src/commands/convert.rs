//! `fisheye-stereo convert`.

use super::args::*;
use super::*;
use fisheye_stereo::io::outputs::{check_outputs, Output};
use fisheye_stereo::Error;
use std::path::PathBuf;

/// Convert a calibration between this project's calibration@1 and OpenCV, Kalibr, basalt, mrcal and ROS
/// files (input format detected from the content), exactly where the camera models match
#[derive(clap::Args)]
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
pub struct Args {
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
}

#[derive(Clone, Copy, clap::ValueEnum)]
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

pub fn run(args: Args) -> Result<(), Error> {
    let Args { input, input2, to, out, units, image_size, opencv_keys, max_refit_error, force } = args;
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
        note!("{note}");
    }
    let rig = &imported.rig;
    say!("read {} ({}): {} mm", input.display(), imported.format.name(), rig.summary());
    let units = units.map(UnitsArg::units).unwrap_or(interop::Units::Mm);
    let (files, notes) =
        interop::write(rig, format, &out, &interop::WriteOptions { units, overwrite: force, max_refit_error })?;
    for note in notes {
        note!("{note}");
    }
    for f in files {
        say!("wrote {}", f.display());
    }
    Ok(())
}
