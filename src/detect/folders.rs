//! Image folders → stereo pairs → detections → observations@1.

use super::{detect_board, Board, BoardCorners, DetectOptions};
use crate::calib::{Observation, Observations, View};
use crate::error::{Error, Result};
use image::GrayImage;
use rayon::prelude::*;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Extensions read as images (case-insensitive).
pub const IMAGE_EXTENSIONS: [&str; 5] = ["png", "jpg", "jpeg", "tif", "tiff"];

/// A left and a right image taken together.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ImagePair {
    /// The view name: the left file's name.
    pub name: String,
    pub left: PathBuf,
    pub right: PathBuf,
}

/// Image files of a folder in natural order (`img2` before `img10`).
pub fn list_images(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|source| Error::Io { path: dir.to_path_buf(), source })?;
    let mut files = Vec::new();
    for e in entries {
        let e = e.map_err(|source| Error::Io { path: dir.to_path_buf(), source })?;
        let p = e.path();
        let is_image = p
            .extension()
            .and_then(|x| x.to_str())
            .is_some_and(|x| IMAGE_EXTENSIONS.iter().any(|k| k.eq_ignore_ascii_case(x)));
        if is_image && p.is_file() {
            files.push(p);
        }
    }
    if files.is_empty() {
        return Err(Error::InvalidArgument {
            name: "image folder".into(),
            message: format!("{} holds no image (.png, .jpg, .jpeg, .tif, .tiff)", dir.display()),
        });
    }
    files.sort_by(|a, b| natural_cmp(&file_name(a), &file_name(b)));
    Ok(files)
}

fn file_name(p: &Path) -> String {
    p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

fn stem(p: &Path) -> String {
    p.file_stem().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

/// Compare names with digit runs as numbers.
pub fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    let split = |s: &str| -> Vec<(bool, String)> {
        let mut out: Vec<(bool, String)> = Vec::new();
        for ch in s.chars() {
            let d = ch.is_ascii_digit();
            match out.last_mut() {
                Some((kind, run)) if *kind == d => run.push(ch),
                _ => out.push((d, ch.to_string())),
            }
        }
        out
    };
    let (sa, sb) = (split(a), split(b));
    for (x, y) in sa.iter().zip(&sb) {
        let o = match (x.0, y.0) {
            (true, true) => {
                let (tx, ty) = (x.1.trim_start_matches('0'), y.1.trim_start_matches('0'));
                tx.len().cmp(&ty.len()).then_with(|| tx.cmp(ty))
            }
            _ => x.1.cmp(&y.1),
        };
        if o != std::cmp::Ordering::Equal {
            return o;
        }
    }
    sa.len().cmp(&sb.len()).then_with(|| a.cmp(b))
}

/// The part of each stem after the prefix all stems of the folder share (`left12` → `12`).
fn keys(files: &[PathBuf]) -> Vec<String> {
    let stems: Vec<String> = files.iter().map(|p| stem(p)).collect();
    let mut prefix = stems[0].clone();
    for s in &stems[1..] {
        let n = prefix.chars().zip(s.chars()).take_while(|(a, b)| a == b).count();
        prefix = prefix.chars().take(n).collect();
    }
    // Keep digits whole: `img1`, `img10` share `img1`, but their keys are `1` and `10`.
    while prefix.ends_with(|c: char| c.is_ascii_digit()) {
        prefix.pop();
    }
    stems.iter().map(|s| s[prefix.len()..].to_string()).collect()
}

/// Pair the images of two folders: by the name left after each folder's common prefix
/// (`left7.jpg` ↔ `right7.jpg`, `cam0/0001.png` ↔ `cam1/0001.png`) where those names agree,
/// otherwise by natural order when both folders hold as many images. Returns the pairs and
/// a warning per unpaired image.
pub fn pair_folders(left_dir: &Path, right_dir: &Path) -> Result<(Vec<ImagePair>, Vec<String>)> {
    let (left, right) = (list_images(left_dir)?, list_images(right_dir)?);
    let (kl, kr) = (keys(&left), keys(&right));
    let right_by_key: HashMap<&str, usize> = kr.iter().enumerate().map(|(i, k)| (k.as_str(), i)).collect();
    let matched = kl.iter().filter(|k| right_by_key.contains_key(k.as_str())).count();
    let mut warnings = Vec::new();
    let pair = |l: &PathBuf, r: &PathBuf| ImagePair { name: file_name(l), left: l.clone(), right: r.clone() };
    let pairs: Vec<ImagePair> = if matched == left.len() && matched == right.len() {
        left.iter().zip(&kl).map(|(l, k)| pair(l, &right[right_by_key[k.as_str()]])).collect()
    } else if matched * 2 >= left.len().max(right.len()) && matched > 0 {
        let left_keys: std::collections::HashSet<&str> = kl.iter().map(|k| k.as_str()).collect();
        for (l, k) in left.iter().zip(&kl) {
            if !right_by_key.contains_key(k.as_str()) {
                warnings.push(format!("{}: no matching image in {}, left out", l.display(), right_dir.display()));
            }
        }
        for (r, k) in right.iter().zip(&kr) {
            if !left_keys.contains(k.as_str()) {
                warnings.push(format!("{}: no matching image in {}, left out", r.display(), left_dir.display()));
            }
        }
        left.iter().zip(&kl).filter_map(|(l, k)| right_by_key.get(k.as_str()).map(|&i| pair(l, &right[i]))).collect()
    } else if left.len() == right.len() {
        left.iter().zip(&right).map(|(l, r)| pair(l, r)).collect()
    } else {
        return Err(Error::InvalidArgument {
            name: "left_dir/right_dir".into(),
            message: format!(
                "{} holds {} images and {} holds {}, and their names do not pair up (e.g. `{}` and `{}`)",
                left_dir.display(),
                left.len(),
                right_dir.display(),
                right.len(),
                file_name(&left[0]),
                file_name(&right[0])
            ),
        });
    };
    Ok((pairs, warnings))
}

/// Read any PNG/JPEG/TIFF (8 or 16 bit, gray or colour) as 8-bit gray.
pub fn load_gray(path: &Path) -> Result<GrayImage> {
    Ok(crate::io::image_io::decode(path)?.to_luma8())
}

/// The outcome for one camera's image of a pair.
#[derive(Debug, Clone, PartialEq)]
pub enum ImageResult {
    Found(BoardCorners),
    Missed(String),
}

impl ImageResult {
    pub fn corners(&self) -> Option<&BoardCorners> {
        match self {
            ImageResult::Found(c) => Some(c),
            ImageResult::Missed(_) => None,
        }
    }
}

/// Detections of one pair.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectedView {
    pub pair: ImagePair,
    pub left: ImageResult,
    pub right: ImageResult,
    pub image_size: [Option<[u32; 2]>; 2],
}

/// Everything [`detect_folders`] found.
#[derive(Debug, Clone)]
pub struct FolderDetection {
    pub observations: Observations,
    pub views: Vec<DetectedView>,
    /// Pairs not in the observations (neither image gave the board), with the reasons.
    pub skipped: Vec<(String, String)>,
    /// Named, per image: unpaired files, one camera without the board, unreadable files.
    pub warnings: Vec<String>,
    pub seconds: f64,
}

/// Detect the board in every image of `pairs` (in parallel; `progress` is called once per
/// image done) and build observations@1. A view enters when at least one camera shows the
/// board; views where neither does are listed in `skipped`.
pub fn detect_folders(
    pairs: &[ImagePair],
    board: &Board,
    options: &DetectOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<FolderDetection> {
    let start = std::time::Instant::now();
    let jobs: Vec<(usize, bool)> = (0..pairs.len()).flat_map(|i| [(i, false), (i, true)]).collect();
    let results: Vec<(ImageResult, Option<[u32; 2]>)> = jobs
        .par_iter()
        .map(|&(i, right)| {
            let path = if right { &pairs[i].right } else { &pairs[i].left };
            let r = match load_gray(path) {
                Ok(gray) => {
                    let size = [gray.width(), gray.height()];
                    match detect_board(&gray, board, options) {
                        Ok(c) => (ImageResult::Found(c), Some(size)),
                        Err(m) => (ImageResult::Missed(m.to_string()), Some(size)),
                    }
                }
                Err(e) => (ImageResult::Missed(e.to_string()), None),
            };
            progress();
            r
        })
        .collect();
    let mut views: Vec<DetectedView> = Vec::with_capacity(pairs.len());
    let mut it = results.into_iter();
    for p in pairs {
        let (l, sl) = it.next().expect("two results per pair");
        let (r, sr) = it.next().expect("two results per pair");
        views.push(DetectedView { pair: p.clone(), left: l, right: r, image_size: [sl, sr] });
    }
    // One image size per camera: the first readable image fixes it; others are misses.
    let sizes: [Option<[u32; 2]>; 2] = [0, 1].map(|c| views.iter().find_map(|v| v.image_size[c]));
    let mut warnings = Vec::new();
    let mut skipped = Vec::new();
    let mut obs_views = Vec::new();
    for v in &mut views {
        let mut sides: [Vec<Observation>; 2] = [Vec::new(), Vec::new()];
        let mut reasons = Vec::new();
        for (c, side) in [(0usize, "left"), (1usize, "right")] {
            let path = if c == 0 { &v.pair.left } else { &v.pair.right };
            if let (Some(s), Some(fixed)) = (v.image_size[c], sizes[c]) {
                if s != fixed {
                    let why = format!(
                        "{}: {}×{} differs from the {side} camera's {}×{}",
                        path.display(),
                        s[0],
                        s[1],
                        fixed[0],
                        fixed[1]
                    );
                    *if c == 0 { &mut v.left } else { &mut v.right } = ImageResult::Missed(why);
                }
            }
            match if c == 0 { &v.left } else { &v.right } {
                ImageResult::Found(b) => {
                    sides[c] = b.observations();
                }
                ImageResult::Missed(why) => reasons.push(format!("{side} {}: {why}", file_name(path))),
            }
        }
        if sides[0].is_empty() && sides[1].is_empty() {
            skipped.push((v.pair.name.clone(), reasons.join("; ")));
            continue;
        }
        for r in reasons {
            warnings.push(format!("view `{}`: {r} (the other camera's points are used)", v.pair.name));
        }
        let [left, right] = sides;
        obs_views.push(View { name: v.pair.name.clone(), left, right });
    }
    if obs_views.is_empty() {
        let first = skipped.first().map(|s| s.1.clone()).unwrap_or_default();
        return Err(Error::Calibration(format!(
            "the board {board} was found in none of the {} images (first: {first}); COLSxROWS counts inner corners, not squares",
            2 * pairs.len()
        )));
    }
    let image_size = [sizes[0].unwrap_or([0, 0]), sizes[1].unwrap_or([0, 0])];
    let observations = Observations { image_size, units: "mm".into(), target: board.points(), views: obs_views };
    Ok(FolderDetection { observations, views, skipped, warnings, seconds: start.elapsed().as_secs_f64() })
}
