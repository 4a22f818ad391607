//! File formats of FORMATS.md: JSON helpers, PFM maps, images, and safe writing.

pub(crate) mod font;
pub mod image_io;
pub(crate) mod json;
pub mod outputs;
pub mod pfm;
pub mod png_strips;

use crate::error::{Error, Result};
use std::path::Path;

/// Write `bytes` to `path` through a temporary file and a rename, so a reader never
/// sees half a file. An existing file is only replaced when `overwrite` is set; missing
/// folders on the way are created ([`outputs`]: the rule of every command).
pub fn write_file(path: &Path, bytes: &[u8], overwrite: bool) -> Result<()> {
    write_file_with(path, overwrite, |w| w.write_all(bytes))
}

/// [`write_file`] with the contents written by `write` (through a 1 MiB buffer), for files
/// written straight from their data instead of from an encoded copy.
pub fn write_file_with(
    path: &Path,
    overwrite: bool,
    write: impl FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>,
) -> Result<()> {
    use std::io::Write;
    if !overwrite && path.exists() {
        return Err(Error::WouldOverwrite { path: path.to_path_buf() });
    }
    let io = |source| Error::Io { path: path.to_path_buf(), source };
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|source| Error::Io { path: dir.to_path_buf(), source })?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let written = std::fs::File::create(&tmp).and_then(|file| {
        let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
        write(&mut w)?;
        w.flush()
    });
    written.and_then(|()| std::fs::rename(&tmp, path)).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(e)
    })
}

/// Read a text file, naming it in the error.
pub fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })
}
