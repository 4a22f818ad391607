//! The human-readable side of a calibration: a console summary and a Markdown report with
//! residual plots (PNG, drawn with plotters: the residual vectors over the image and a
//! histogram of their length).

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
        "\n## Residuals\n\n![residual vectors](residuals.png)\n\nResidual vectors at the observed points, magnified {scale:.0}×, over each \
         image frame: left camera (left half, blue) and right camera (right half, red).\n\n![histogram](histogram.png)\n\nHistogram of residual lengths, \
         0 to {:.2} px in 40 bins (blue: left, red: right).\n",
        hist_max(cal)
    );
    crate::io::write_file(&files[0], md.as_bytes(), true)?;
    vector_plot(cal, obs, scale)?.save_png(&files[1], true)?;
    histogram(cal)?.save_png(&files[2], true)?;
    Ok(files.to_vec())
}

fn residual_scale(cal: &Calibration) -> f64 {
    // a typical residual becomes about 15 plot pixels
    (30.0 / cal.fit.rms.max(1e-6)).clamp(1.0, 1e4)
}

fn hist_max(cal: &Calibration) -> f64 {
    4.0 * cal.fit.rms.max(1e-6)
}

fn plot_error(e: impl std::fmt::Display) -> Error {
    Error::Image { path: "<residual plot>".into(), message: e.to_string() }
}

/// Residual vectors at the observed points (plotters, no text: the report says what is
/// shown), both cameras side by side.
fn vector_plot(cal: &Calibration, obs: &Observations, scale: f64) -> Result<Image8> {
    use plotters::prelude::*;
    let (pw, ph) = (640u32, (640.0 * obs.image_size[0][1] as f64 / obs.image_size[0][0] as f64).ceil() as u32);
    let mut buf = vec![255u8; (2 * pw * ph * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (2 * pw, ph)).into_drawing_area();
        let halves = root.split_evenly((1, 2));
        for (c, area) in halves.iter().enumerate() {
            let [w, h] = obs.image_size[c];
            let mut chart = ChartBuilder::on(area)
                .margin(6)
                .build_cartesian_2d(0f64..w as f64, h as f64..0f64)
                .map_err(plot_error)?;
            // the image frame
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(0.0, 0.0), (w as f64, h as f64)],
                    RGBColor(150, 150, 150),
                )))
                .map_err(plot_error)?;
            let colour = if c == 0 { RGBColor(30, 80, 220) } else { RGBColor(220, 40, 40) };
            chart
                .draw_series(cal.residuals.iter().filter(|(o, _)| o.cam == c).map(|(o, r)| {
                    PathElement::new(
                        vec![(o.pixel.x, o.pixel.y), (o.pixel.x + r.x * scale, o.pixel.y + r.y * scale)],
                        colour,
                    )
                }))
                .map_err(plot_error)?;
        }
        root.present().map_err(plot_error)?;
    }
    Ok(Image8 { width: 2 * pw, height: ph, channels: 3, data: buf })
}

/// Histogram of residual lengths, 40 bins from 0 to 4 RMS, left (blue) and right (red).
fn histogram(cal: &Calibration) -> Result<Image8> {
    use plotters::prelude::*;
    let (w, h, bins) = (640u32, 320u32, 40u32);
    let max = hist_max(cal);
    let bin_of = |r: &glam::DVec2| ((r.length() / max * bins as f64) as u32).min(bins - 1);
    let top = (0..2)
        .flat_map(|c| {
            let mut counts = vec![0u32; bins as usize];
            cal.residuals.iter().filter(|(o, _)| o.cam == c).for_each(|(_, r)| counts[bin_of(r) as usize] += 1);
            counts
        })
        .max()
        .unwrap_or(1);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let mut chart = ChartBuilder::on(&root)
            .margin(6)
            .build_cartesian_2d((0u32..2 * bins).into_segmented(), 0u32..top + top / 10 + 1)
            .map_err(plot_error)?;
        for (c, colour) in [(0usize, RGBColor(30, 80, 220)), (1, RGBColor(220, 40, 40))] {
            chart
                .draw_series(Histogram::vertical(&chart).style(colour.filled()).margin(1).data(
                    cal.residuals.iter().filter(|(o, _)| o.cam == c).map(|(_, r)| (2 * bin_of(r) + c as u32, 1u32)),
                ))
                .map_err(plot_error)?;
        }
        root.present().map_err(plot_error)?;
    }
    Ok(Image8 { width: w, height: h, channels: 3, data: buf })
}
