//! `fisheye-stereo board`.

use fisheye_stereo::io::outputs::{check_outputs, Output};
use fisheye_stereo::Error;
use std::path::PathBuf;

/// Write a printable board at true scale: a PNG whose resolution (pHYs) makes "print at 100 %" give
/// the board's size, with its spec and a 100 mm scale bar in the margin
#[derive(clap::Args)]
#[command(after_help = "The board is drawn as OpenCV's CharucoBoard::generateImage draws it (OpenCV ≥ 4.6: the \
top-left square black, marker k centred in the k-th white square in row-major order, one black border cell), so \
OpenCV and this tool read the same ids from it; an AprilGrid as Kalibr's kalibr_create_target_pdf draws it \
(tag 0 at the bottom left, 2-bit borders, a black square at every tag corner). Measure the scale bar after printing; give calibrate the measured \
square size if it differs.\n\n\
Examples:\n  fisheye-stereo board --board charuco:11x8:30:22:DICT_5X5_100 --out board.png\n  \
fisheye-stereo board --board chessboard:9x6:25 --dpi 600 --out chessboard.png\n  \
fisheye-stereo board --board aprilgrid:6x6:88mm:0.3 --out aprilgrid.png")]
pub struct Args {
    /// chessboard:COLSxROWS:SQUARE, charuco:SXxSY:SQUARE:MARKER:DICT, aprilgrid:COLSxROWS:TAGSIZE:SPACING or a
    /// Kalibr target .yaml (see `detect --help`)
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
}

pub fn run(args: Args) -> Result<(), Error> {
    let Args { board, out, dpi, force } = args;
    check_outputs(&[Output::file("--out", &out)], force)?;
    let page = fisheye_stereo::detect::printable::render_printable(&board, dpi)?;
    page.save_png(&out, force)?;
    say!(
        "wrote {} ({}×{} px, {:.0} × {:.0} mm at {dpi} dpi): {}",
        out.display(),
        page.image.width(),
        page.image.height(),
        page.size_mm.0,
        page.size_mm.1,
        page.caption
    );
    Ok(())
}
