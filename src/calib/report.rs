//! The human-readable side of a calibration: a console summary and a Markdown report with
//! residual plots (PNG: the residual vectors over the image and a histogram of their length).

use super::calibrate::Calibration;
use super::linalg::log_so3;
use super::observations::Observations;
use crate::camera::INTRINSIC_NAMES;
use crate::error::{Error, Result};
use crate::io::image_io::Image8;
use std::fmt::Write;
use std::path::{Path, PathBuf};

fn std_of(cal: &Calibration, side: &str, name: &str) -> Option<f64> {
    cal.rig.quality.as_ref()?.get("std")?.get(side)?.get(name)?.as_f64()
}

/// The parameter table (value ± σ) and the model-selection table, as Markdown.
pub fn summary(cal: &Calibration) -> String {
    let mut s = String::new();
    if cal.model_table.len() > 1 {
        let _ = writeln!(s, "| model | σ̂0 (px) |\n|---|---:|");
        for (m, r) in &cal.model_table {
            let v = match r {
                Ok(x) => format!("{x:.4}"),
                Err(e) => format!("failed: {e}"),
            };
            let _ = writeln!(s, "| {m}{} | {v} |", if *m == cal.rig.left.model { " (selected)" } else { "" });
        }
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "model {}, σ̂0 = {:.4} px, RMS = {:.4} px, redundancy {}, {} views used, {} skipped, {} outliers removed\n",
        cal.rig.left.model,
        cal.fit.sigma0,
        cal.fit.rms,
        cal.fit.redundancy,
        cal.views_used.len(),
        cal.views_skipped.len(),
        cal.outliers.len()
    );
    let _ = writeln!(s, "| parameter | left | right |\n|---|---:|---:|");
    for (i, name) in INTRINSIC_NAMES.iter().enumerate() {
        let (l, r) = (cal.rig.left.intrinsics()[i], cal.rig.right.intrinsics()[i]);
        let cell = |side: &str, v: f64| match std_of(cal, side, name) {
            Some(sd) => format!("{v:.6} ± {sd:.2e}"),
            None => format!("{v} (fixed)"),
        };
        let _ = writeln!(s, "| {name} | {} | {} |", cell("left", l), cell("right", r));
    }
    let rv = log_so3(cal.rig.relative.rotation);
    let rel_std = cal.rig.quality.as_ref().and_then(|q| q["std"]["relative"].as_object().cloned());
    let sd = |key: &str, i: usize| rel_std.as_ref().and_then(|m| m.get(key)?.get(i)?.as_f64()).unwrap_or(f64::NAN);
    let t = cal.rig.relative.translation;
    let _ = writeln!(s, "\n| relative | value | σ |\n|---|---:|---:|");
    for (i, axis) in ["x", "y", "z"].iter().enumerate() {
        let _ = writeln!(s, "| r{axis} (deg) | {:.5} | {:.5} |", rv[i].to_degrees(), sd("rotation_vector_deg", i));
    }
    for (i, axis) in ["x", "y", "z"].iter().enumerate() {
        let _ = writeln!(s, "| t{axis} | {:.4} | {:.4} |", t[i], sd("translation", i));
    }
    s
}

/// Write `report.md`, `residuals.png` and `histogram.png` into `dir`.
pub fn write_report(dir: &Path, cal: &Calibration, obs: &Observations, overwrite: bool) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Io { path: dir.to_path_buf(), source })?;
    let files = [dir.join("report.md"), dir.join("residuals.png"), dir.join("histogram.png")];
    if !overwrite {
        if let Some(p) = files.iter().find(|p| p.exists()) {
            return Err(Error::WouldOverwrite { path: p.clone() });
        }
    }
    let mut md = String::from("# Calibration report\n\n");
    md.push_str(&summary(cal));
    md.push_str("\n## Per view\n\n| view | RMS (px) |\n|---|---:|\n");
    for (name, rms) in &cal.view_rms {
        let _ = writeln!(md, "| {name} | {rms:.4} |");
    }
    if !cal.views_skipped.is_empty() {
        md.push_str("\n## Views left out\n\n");
        for (n, why) in &cal.views_skipped {
            let _ = writeln!(md, "- `{n}`: {why}");
        }
    }
    if !cal.outliers.is_empty() {
        md.push_str("\n## Outliers removed\n\n| view | camera | point | residual (px) |\n|---|---|---:|---:|\n");
        for o in &cal.outliers {
            let _ = writeln!(md, "| {} | {} | {} | {:.2} |", o.view, o.camera, o.point, o.residual_px);
        }
    }
    let scale = residual_scale(cal);
    let _ = write!(
        md,
        "\n## Residuals\n\n![residual vectors](residuals.png)\n\nResidual vectors at the observed points, magnified {scale:.0}×: left camera \
         (left half, blue) and right camera (right half, red).\n\n![histogram](histogram.png)\n\nHistogram of residual lengths, \
         0 to {:.2} px in 40 bins (blue: left, red: right).\n",
        hist_max(cal)
    );
    crate::io::write_file(&files[0], md.as_bytes(), true)?;
    vector_plot(cal, obs, scale).save_png(&files[1], true)?;
    histogram(cal).save_png(&files[2], true)?;
    Ok(files.to_vec())
}

fn residual_scale(cal: &Calibration) -> f64 {
    // a typical residual becomes about 15 plot pixels
    (15.0 / cal.fit.rms.max(1e-6)).clamp(1.0, 1e4)
}

fn hist_max(cal: &Calibration) -> f64 {
    4.0 * cal.fit.rms.max(1e-6)
}

fn line(img: &mut Image8, a: (f64, f64), b: (f64, f64), colour: [u8; 3]) {
    let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as usize).max(1);
    for i in 0..=n {
        let t = i as f64 / n as f64;
        let (x, y) = (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
        if x >= 0.0 && y >= 0.0 && (x as u32) < img.width && (y as u32) < img.height {
            img.pixel_mut(x as u32, y as u32).copy_from_slice(&colour);
        }
    }
}

fn vector_plot(cal: &Calibration, obs: &Observations, scale: f64) -> Image8 {
    let plot_w = 640.0;
    let sizes = obs.image_size;
    let k = plot_w / sizes[0][0].max(sizes[1][0]) as f64;
    let plot_h = (sizes[0][1].max(sizes[1][1]) as f64 * k).ceil();
    let mut img = Image8::new(2 * plot_w as u32 + 10, plot_h as u32, 3);
    img.data.fill(255);
    for (c, &[w, h]) in sizes.iter().enumerate() {
        let x0 = c as f64 * (plot_w + 10.0);
        let frame = [(0.0, 0.0), (w as f64, 0.0), (w as f64, h as f64), (0.0, h as f64), (0.0, 0.0)];
        for win in frame.windows(2) {
            line(&mut img, (x0 + win[0].0 * k, win[0].1 * k), (x0 + win[1].0 * k, win[1].1 * k), [160, 160, 160]);
        }
    }
    for (o, r) in &cal.residuals {
        let x0 = o.cam as f64 * (plot_w + 10.0);
        let colour = if o.cam == 0 { [30, 80, 220] } else { [220, 40, 40] };
        let a = (x0 + o.pixel.x * k, o.pixel.y * k);
        let b = (a.0 + r.x * scale * k.max(0.5), a.1 + r.y * scale * k.max(0.5));
        line(&mut img, a, b, colour);
    }
    img
}

fn histogram(cal: &Calibration) -> Image8 {
    let (bins, w, h) = (40usize, 640u32, 320u32);
    let max = hist_max(cal);
    let mut counts = [vec![0usize; bins], vec![0usize; bins]];
    for (o, r) in &cal.residuals {
        let b = ((r.length() / max) * bins as f64) as usize;
        counts[o.cam][b.min(bins - 1)] += 1;
    }
    let top = counts.iter().flatten().copied().max().unwrap_or(1).max(1) as f64;
    let mut img = Image8::new(w, h, 3);
    img.data.fill(255);
    let bw = w as f64 / bins as f64;
    for (c, colour) in [(0usize, [30u8, 80, 220]), (1, [220, 40, 40])] {
        for (b, &n) in counts[c].iter().enumerate() {
            let height = (n as f64 / top) * (h as f64 - 10.0);
            let x_start = b as f64 * bw + c as f64 * bw * 0.5;
            for x in x_start as u32..(x_start + bw * 0.45) as u32 {
                line(&mut img, (x as f64, h as f64 - 1.0), (x as f64, h as f64 - 1.0 - height), colour);
            }
        }
    }
    img
}
