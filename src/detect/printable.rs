//! Printable boards at true scale: the board as OpenCV's `CharucoBoard::generateImage` draws
//! it (the top-left square black, marker k centred in the k-th white square, one black
//! border cell around its bits), a plain chessboard, or an AprilGrid as Kalibr's
//! `kalibr_create_target_pdf` draws it, on a white margin that carries the
//! board's spec and a 100 mm scale bar, written as a PNG whose pHYs chunk holds the
//! resolution, so that "print at actual size" gives the board's true dimensions.

use super::board::{Board, Pattern};
use crate::error::{Error, Result};
use image::GrayImage;
use std::path::Path;

/// Default print resolution (dots per inch).
pub const DEFAULT_DPI: f64 = 300.0;

/// A rendered printable board.
#[derive(Debug, Clone)]
pub struct PrintableBoard {
    pub image: GrayImage,
    pub dpi: f64,
    /// The text printed in the margin.
    pub caption: String,
    /// The page size, mm.
    pub size_mm: (f64, f64),
}

/// Whether the board is black at (x, y) mm from its outer top-left corner (None off the
/// board): the squares' colours and, on white ChArUco squares, the marker; an AprilGrid's
/// tags and corner squares, tag 0 at the bottom left as Kalibr prints it.
pub fn board_is_black(board: &Board, x: f64, y: f64) -> Option<bool> {
    if let Some(g) = board.aprilgrid() {
        let (x0, _, _, y1) = g.extent();
        return if x < 0.0 || y < 0.0 { None } else { g.is_black(x0 + x, y1 - y) };
    }
    let s = board.square;
    let (nx, ny) = board.squares();
    let (bx, by) = ((x / s).floor(), (y / s).floor());
    if x < 0.0 || y < 0.0 || bx >= nx as f64 || by >= ny as f64 {
        return None;
    }
    let (bx, by) = (bx as i64, by as i64);
    Some((bx + by) % 2 == 0 || board.marker_is_black(bx, by, x / s - bx as f64, y / s - by as f64))
}

/// Render `board` at `dpi` with a margin of max(10 mm, half a square) and the caption below.
pub fn render_printable(board: &Board, dpi: f64) -> Result<PrintableBoard> {
    if !(dpi.is_finite() && (50.0..=2400.0).contains(&dpi)) {
        return Err(Error::InvalidArgument { name: "dpi".into(), message: format!("{dpi} is not within 50–2400") });
    }
    let px_per_mm = dpi / 25.4;
    let (nx, ny) = board.squares();
    let (bw, bh) = match board.aprilgrid() {
        Some(g) => {
            let (x0, y0, x1, y1) = g.extent();
            (x1 - x0, y1 - y0)
        }
        None => (nx as f64 * board.square, ny as f64 * board.square),
    };
    let margin = (0.5 * board.square).max(10.0);
    let text_mm = 12.0;
    let (w_mm, h_mm) = (bw + 2.0 * margin, bh + 2.0 * margin + text_mm);
    let (w, h) = ((w_mm * px_per_mm).round() as u64, (h_mm * px_per_mm).round() as u64);
    if w > 40_000 || h > 40_000 || w * h > 600_000_000 {
        return Err(Error::InvalidArgument {
            name: "dpi".into(),
            message: format!(
                "a {w_mm:.0} × {h_mm:.0} mm page at {dpi} dpi is {w} × {h} pixels; use a lower option `dpi`"
            ),
        });
    }
    let (w, h) = (w as u32, h as u32);
    let mut image = GrayImage::from_pixel(w, h, image::Luma([255]));
    // point samples at pixel centres: crisp edges, every edge within half a pixel of its place
    for y in 0..h {
        let ym = (y as f64 + 0.5) / px_per_mm - margin;
        if ym < 0.0 || ym >= bh {
            continue;
        }
        for x in 0..w {
            let xm = (x as f64 + 0.5) / px_per_mm - margin;
            if board_is_black(board, xm, ym) == Some(true) {
                image.put_pixel(x, y, image::Luma([0]));
            }
        }
    }
    let kind = match &board.pattern {
        Pattern::Charuco(m) => format!(
            "{nx}×{ny} squares of {} mm, markers {} mm, {} (OpenCV ≥ 4.6 layout)",
            board.square,
            m.size,
            m.dictionary.name()
        ),
        Pattern::Chessboard => format!("{}×{} inner corners, squares of {} mm", board.cols, board.rows, board.square),
        Pattern::AprilGrid(g) => format!(
            "{}×{} tag36h11 tags of {} mm, gaps {:.2} mm, tag 0 bottom left (Kalibr: tagSize {}, tagSpacing {})",
            g.tag_cols,
            g.tag_rows,
            g.tag_size,
            g.spacing * g.tag_size,
            g.tag_size / 1000.0,
            g.spacing
        ),
    };
    let caption = format!("{board}   ·   {kind}   ·   {dpi} dpi: print at 100 %, the bar is 100 mm");
    // the 100 mm scale bar, then the caption, in the bottom margin
    let bar_y = ((bh + margin + 4.0) * px_per_mm).round() as u32;
    let bar_h = (0.8 * px_per_mm).round().max(1.0) as u32;
    let x0 = (margin * px_per_mm).round() as u32;
    let bar_w = (100.0 * px_per_mm).round() as u32;
    if x0 + bar_w < w {
        for y in bar_y..(bar_y + bar_h).min(h) {
            for x in x0..x0 + bar_w {
                image.put_pixel(x, y, image::Luma([0]));
            }
        }
        for tick in [x0, x0 + bar_w - 1] {
            for y in bar_y.saturating_sub(2 * bar_h)..(bar_y + 3 * bar_h).min(h) {
                image.put_pixel(tick, y, image::Luma([0]));
            }
        }
    }
    let font_px = (3.0 * px_per_mm).round().max(8.0);
    let text_x = if x0 + bar_w < w { x0 + bar_w + (4.0 * px_per_mm) as u32 } else { x0 };
    draw_caption(&mut image, &caption, text_x, bar_y.saturating_sub((0.4 * font_px) as u32), font_px)?;
    Ok(PrintableBoard { image, dpi, caption, size_mm: (w_mm, h_mm) })
}

/// The caption in the bundled font (the calibration report's).
fn draw_caption(image: &mut GrayImage, text: &str, x: u32, y: u32, size: f64) -> Result<()> {
    use plotters::prelude::*;
    crate::io::font::register_font()?;
    let (w, h) = image.dimensions();
    let mut rgb: Vec<u8> = image.as_raw().iter().flat_map(|&v| [v, v, v]).collect();
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        let style = (crate::io::font::FAMILY, size).into_font().color(&BLACK);
        root.draw_text(text, &style, (x as i32, y as i32))
            .map_err(|e| Error::Image { path: "<board caption>".into(), message: e.to_string() })?;
        root.present().map_err(|e| Error::Image { path: "<board caption>".into(), message: e.to_string() })?;
    }
    for (p, c) in image.as_mut().iter_mut().zip(rgb.chunks_exact(3)) {
        *p = c[0].min(c[1]).min(c[2]);
    }
    Ok(())
}

impl PrintableBoard {
    /// Write as an 8-bit gray PNG with its resolution in the pHYs chunk (see
    /// [`crate::io::write_file`] for `overwrite`).
    pub fn save_png(&self, path: &Path, overwrite: bool) -> Result<()> {
        let mut bytes = Vec::new();
        {
            let (w, h) = self.image.dimensions();
            let mut enc = png::Encoder::new(&mut bytes, w, h);
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::Eight);
            let per_metre = (self.dpi / 0.0254).round() as u32;
            enc.set_pixel_dims(Some(png::PixelDimensions { xppu: per_metre, yppu: per_metre, unit: png::Unit::Meter }));
            let fail =
                |e: png::EncodingError| Error::Image { path: path.display().to_string(), message: e.to_string() };
            let mut writer = enc.write_header().map_err(fail)?;
            writer.write_image_data(self.image.as_raw()).map_err(fail)?;
        }
        crate::io::write_file(path, &bytes, overwrite)
    }
}
