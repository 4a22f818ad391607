//! The text font of every drawn figure (calibration reports, printable boards): DejaVu Sans
//! (Bitstream Vera licence, `src/io/font/LICENSE-DejaVu.txt`), bundled so that figures look
//! the same on every machine.

use crate::error::{Error, Result};

static FONT: &[u8] = include_bytes!("font/DejaVuSans.ttf");

/// The family name under which [`register_font`] makes the font known to plotters.
pub(crate) const FAMILY: &str = "sans-serif";

/// Register the bundled font with plotters (once per process).
pub(crate) fn register_font() -> Result<()> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED
        .get_or_init(|| plotters::style::register_font(FAMILY, plotters::style::FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(Error::Image { path: "<bundled font>".into(), message: "the bundled font cannot be read".into() })
    }
}
