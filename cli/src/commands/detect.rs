//! `fisheye-stereo detect`.

use super::args::*;
use super::*;
use fisheye_stereo::io::outputs::{check_outputs, Output};
use fisheye_stereo::Error;
use std::path::PathBuf;

/// Find a chessboard's or ChArUco board's inner corners in folders of left/right images and write observations@1
#[derive(clap::Args)]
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
aprilgrid:COLSxROWS:TAGSIZE:SPACING is Kalibr's AprilGrid: COLS × ROWS tag36h11 tags (2-bit border, black corner \
squares), TAGSIZE edge to edge of a tag's black border, SPACING the gap as a fraction of TAGSIZE (Kalibr's tagCols, \
tagRows, tagSize, tagSpacing); a Kalibr target file (aprilgrid.yaml) can be given instead. Any part of the grid \
counts. Numbering as Kalibr's: tag ty·COLS + tx, its corner (c, r) (c = 0 left, r = 0 bottom) is point \
(2·ty + r)·2·COLS + 2·tx + c at (tx·(1 + SPACING)·TAGSIZE + c·TAGSIZE, ty·(1 + SPACING)·TAGSIZE + r·TAGSIZE, 0), the \
y axis up as printed.\n\n\
Examples:\n  fisheye-stereo detect --left-dir imgs/left --right-dir imgs/right --board chessboard:9x6:24.23 --out obs.json --overlays detections\n  \
fisheye-stereo detect --left-dir imgs/left --right-dir imgs/right --board charuco:11x8:30:22:DICT_5X5_100 --out obs.json --overlays detections\n  \
fisheye-stereo detect --left-dir cam0 --right-dir cam1 --board aprilgrid.yaml --out obs.json")]
pub struct Args {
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
}

pub fn run(args: Args) -> Result<(), Error> {
    let Args { images, out, overlays, force } = args;
    check_outputs(&[Output::file("--out", &out)], force)?;
    let overlays_check = |pairs: &[fisheye_stereo::detect::ImagePair]| match &overlays {
        Some(dir) => check_outputs(&[Output::folder("--overlays", dir, &overlay_names(pairs))], force),
        None => Ok(()),
    };
    let found = detect_images(&images.left_dir, &images.right_dir, &images.board, images.no_refine, overlays_check)?;
    found.observations.save(&out, force)?;
    say!("wrote {}", out.display());
    if let Some(dir) = overlays {
        let files = fisheye_stereo::detect::overlay::write_overlays(&dir, &found, &images.board, None, force)?;
        say!("wrote {} overlays into {}", files.len(), dir.display());
    }
    Ok(())
}
