//! Outputs checked before any work: a command that would fail at its last step (a file in
//! the way, a path through a file, a folder it cannot write) says so before it detects,
//! adjusts or matches anything. The one rule for every command: missing folders on an output's
//! path are created when it is written; an existing file is replaced only with `overwrite`.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// One output of a command, named by its flag (`--out`, `--report`, …) in errors.
#[derive(Debug, Clone)]
pub struct Output {
    pub flag: String,
    pub path: PathBuf,
    /// `None`: the output is a file; `Some(names)`: a folder, and the files written into it.
    pub files: Option<Vec<String>>,
}

impl Output {
    /// A file output.
    pub fn file(flag: &str, path: &Path) -> Self {
        Output { flag: flag.to_string(), path: path.to_path_buf(), files: None }
    }

    /// A folder output and the names of the files written into it.
    pub fn folder<S: AsRef<str>>(flag: &str, path: &Path, names: &[S]) -> Self {
        let files = names.iter().map(|n| n.as_ref().to_string()).collect();
        Output { flag: flag.to_string(), path: path.to_path_buf(), files: Some(files) }
    }

    fn error(&self, message: impl Into<String>) -> Error {
        Error::Output { flag: self.flag.clone(), path: self.path.clone(), message: message.into() }
    }
}

/// The nearest existing folder on `path`'s way (itself where it is one), or an error naming
/// a file that stands where a folder must be.
fn nearest_folder(out: &Output, path: &Path) -> Result<PathBuf> {
    let mut at = path.to_path_buf();
    loop {
        match std::fs::metadata(&at) {
            Ok(m) if m.is_dir() => return Ok(at),
            Ok(_) => return Err(out.error(format!("`{}` is a file, not a folder", at.display()))),
            Err(_) => {}
        }
        match at.parent() {
            Some(p) if !p.as_os_str().is_empty() => at = p.to_path_buf(),
            _ => return Ok(PathBuf::from(".")),
        }
    }
}

/// Whether a file can be made in `dir` (a probe file made and removed at once).
fn writable(dir: &Path) -> std::io::Result<()> {
    let probe = dir.join(format!(".fisheye-stereo-probe-{}", std::process::id()));
    std::fs::write(&probe, b"")?;
    std::fs::remove_file(&probe)
}

/// Check every output before the work: no file where a folder must be, no folder where a
/// file must be, the nearest existing folder writable, no existing file unless `overwrite`,
/// no two outputs at one path. The first problem is the error, naming the flag and the path.
pub fn check_outputs(outputs: &[Output], overwrite: bool) -> Result<()> {
    let mut seen: Vec<PathBuf> = Vec::new();
    for out in outputs {
        let targets: Vec<PathBuf> = match &out.files {
            None => {
                if out.path.is_dir() {
                    return Err(out.error("is a folder; give a file name"));
                }
                vec![out.path.clone()]
            }
            Some(names) => {
                if out.path.exists() && !out.path.is_dir() {
                    return Err(out.error("is a file; give a folder (created if missing)"));
                }
                names.iter().map(|n| out.path.join(n)).collect()
            }
        };
        let start = if out.files.is_some() { out.path.as_path() } else { out.path.parent().unwrap_or(Path::new("")) };
        let folder = nearest_folder(out, if start.as_os_str().is_empty() { Path::new(".") } else { start })?;
        writable(&folder).map_err(|e| out.error(format!("cannot write into `{}`: {e}", folder.display())))?;
        for t in targets {
            if t.is_dir() {
                return Err(out.error(format!("`{}` is a folder where a file is written", t.display())));
            }
            if !overwrite && t.exists() {
                return Err(out.error(format!("`{}` exists already (option `overwrite` replaces it)", t.display())));
            }
            if seen.contains(&t) {
                return Err(out.error(format!("`{}` is written by another output too", t.display())));
            }
            seen.push(t);
        }
    }
    Ok(())
}
