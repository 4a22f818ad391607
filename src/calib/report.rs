//! The human-readable side of a calibration: a console summary and a Markdown report with
//! residual plots (PNG, drawn with plotters: the residual vectors over the image and a
//! histogram of their length).

use super::calibrate::Calibration;
use super::linalg::log_so3;
use super::observations::Observations;
use crate::camera::INTRINSIC_NAMES;
use crate::error::{Error, Result};
use crate::io::font::{register_font, FAMILY};
use crate::io::image_io::Image8;
use std::fmt::Write;
use std::path::{Path, PathBuf};

fn std_of(cal: &Calibration, side: &str, name: &str) -> Option<f64> {
    cal.rig.quality.as_ref()?.get("std")?.get(side)?.get(name)?.as_f64()
}

/// The parameter table (value ± σ), the model-selection table and the distortion
/// candidates of the selected model, as Markdown.
pub fn summary(cal: &Calibration) -> String {
    let mut s = String::new();
    if cal.selection.len() > 1 {
        let _ = writeln!(s, "| model | distortion | σ̂0 ({}) |\n|---|---|---:|", cal.sigma0_unit());
        for m in &cal.selection {
            let v = match &m.sigma0 {
                Ok(x) => format!("{x:.4}"),
                Err(e) => format!("failed: {e}"),
            };
            let selected = if m.model == cal.rig.left.model && m.sigma0.is_ok() { " (selected)" } else { "" };
            let terms = m.terms.map_or("–".to_string(), |t| t.name().to_string());
            let _ = writeln!(s, "| {}{selected} | {terms} | {v} |", m.model);
        }
        s.push('\n');
    }
    if cal.selection.iter().any(|m| !m.candidates.is_empty()) {
        let _ = writeln!(
            s,
            "Distortion terms (per model, each set tested against the largest by an F-test on the same observations):\n\n\
             | model | terms | {} | redundancy | σ̂0 ({}) | F | p | verdict |\n|---|---|---:|---:|---:|---:|---:|---|",
            if cal.weighted { "Ω" } else { "Ω (px²)" },
            cal.sigma0_unit()
        );
        for m in cal.selection.iter().filter(|m| !m.candidates.is_empty()) {
            let selected = if m.model == cal.rig.left.model { " (selected)" } else { "" };
            for c in &m.candidates {
                let (omega, r, s0) = match &c.fit {
                    Ok((o, r, s0)) => (format!("{o:.2}"), r.to_string(), format!("{s0:.5}")),
                    Err(e) => (format!("failed: {e}"), String::new(), String::new()),
                };
                let (f, p) =
                    c.test.map_or((String::new(), String::new()), |(f, p)| (format!("{f:.2}"), format!("{p:.3e}")));
                let _ = writeln!(
                    s,
                    "| {}{selected} | {} | {omega} | {r} | {s0} | {f} | {p} | {} |",
                    m.model, c.terms, c.verdict
                );
            }
        }
        s.push('\n');
    }
    let deg = |a: f64| format!("{:.1}°", a.to_degrees());
    let _ = writeln!(
        s,
        "Field: largest angle off the axis at which a target point was seen: left {}, right {}; \
         trusted field (the model images rays up to): left {}, right {}.\n",
        deg(cal.max_observed_angle[0]),
        deg(cal.max_observed_angle[1]),
        deg(cal.rig.left.max_angle),
        deg(cal.rig.right.max_angle),
    );
    let _ = writeln!(
        s,
        "model {}, distortion {}, σ̂0 = {:.4} {}, RMS = {:.4} px, redundancy {}, {} views used, {} skipped, {} outliers removed\n",
        cal.rig.left.model,
        cal.distortion_terms,
        cal.fit.sigma0,
        cal.sigma0_unit(),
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

/// The report's plot files, in `dir`.
pub const REPORT_FILES: [&str; 4] = ["report.md", "residuals.png", "radius.png", "histogram.png"];

/// Write `report.md` and its plots into `dir`: `residuals.png` (per camera the mean residual
/// in cells over the image, magnified: systematic misfit shows as a pattern), `radius.png`
/// (residual length against the distance from the principal point) and `histogram.png`.
pub fn write_report(dir: &Path, cal: &Calibration, obs: &Observations, overwrite: bool) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Io { path: dir.to_path_buf(), source })?;
    let files: Vec<PathBuf> = REPORT_FILES.iter().map(|f| dir.join(f)).collect();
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
    let (field, magnification) = residual_field(cal, obs)?;
    let _ = write!(
        md,
        "\n## Residuals\n\n![mean residual per cell](residuals.png)\n\nPer camera, the mean residual \
         (observed − predicted) of the points in each cell of a grid over the image, drawn as an arrow \
         magnified {magnification}× (the scale arrow under each panel gives the length in pixels). Noise \
         averages out in a cell; a pattern that persists over neighbouring cells (a swirl, arrows all \
         pointing in or out at one radius) is misfit of the model.\n\n![residual against radius](radius.png)\n\n\
         Residual length against the distance from the principal point, each point and the mean per \
         radius bin: a mean that grows towards the rim means the distortion model is too poor there.\n\n\
         ![histogram](histogram.png)\n\nHistogram of residual lengths.\n"
    );
    crate::io::write_file(&files[0], md.as_bytes(), true)?;
    field.save_png(&files[1], true)?;
    radius_plot(cal)?.save_png(&files[2], true)?;
    histogram(cal)?.save_png(&files[3], true)?;
    Ok(files)
}

fn plot_error(e: impl std::fmt::Display) -> Error {
    Error::Image { path: "<calibration plot>".into(), message: e.to_string() }
}

const COLOURS: [plotters::style::RGBColor; 2] =
    [plotters::style::RGBColor(30, 80, 220), plotters::style::RGBColor(220, 40, 40)];
const SIDES: [&str; 2] = ["left", "right"];

/// 1, 2 or 5 times a power of ten, the largest not above `x`.
fn nice_below(x: f64) -> f64 {
    if !(x > 0.0 && x.is_finite()) {
        return 1.0;
    }
    let p = 10f64.powf(x.log10().floor());
    [5.0, 2.0, 1.0].into_iter().map(|m| m * p).find(|&v| v <= x).unwrap_or(p)
}

/// Mean residual per cell of a grid over the image, per camera: (cell centre, mean, count).
pub fn binned_mean_residuals(
    cal: &Calibration,
    camera: usize,
    size: [u32; 2],
    cells_x: usize,
) -> Vec<(glam::DVec2, glam::DVec2, usize)> {
    let cell = size[0] as f64 / cells_x as f64;
    let cells_y = ((size[1] as f64 / cell).round() as usize).max(1);
    let cell_y = size[1] as f64 / cells_y as f64;
    let mut sums = vec![(glam::DVec2::ZERO, 0usize); cells_x * cells_y];
    for (o, r) in cal.residuals.iter().filter(|(o, _)| o.cam == camera) {
        let (i, j) = ((o.pixel.x / cell) as usize, (o.pixel.y / cell_y) as usize);
        if i < cells_x && j < cells_y {
            sums[j * cells_x + i].0 += *r;
            sums[j * cells_x + i].1 += 1;
        }
    }
    sums.iter()
        .enumerate()
        .filter(|(_, (_, n))| *n > 0)
        .map(|(k, (sum, n))| {
            let centre = glam::DVec2::new(((k % cells_x) as f64 + 0.5) * cell, ((k / cells_x) as f64 + 0.5) * cell_y);
            (centre, *sum / *n as f64, *n)
        })
        .collect()
}

/// Both cameras side by side: the mean residual per cell as magnified arrows, with axes in
/// image pixels, a scale arrow and the magnification written on the plot.
fn residual_field(cal: &Calibration, obs: &Observations) -> Result<(Image8, f64)> {
    use plotters::prelude::*;
    register_font()?;
    const CELLS_X: usize = 10;
    let fields: Vec<_> = (0..2).map(|c| binned_mean_residuals(cal, c, obs.image_size[c], CELLS_X)).collect();
    // the scale: the 80th percentile of the cells' mean lengths (cells with ≥ 3 points) becomes
    // ~0.6 of a cell, so a pattern shows and a few noisy cells do not shrink it
    let mut lengths: Vec<f64> = fields.iter().flatten().filter(|f| f.2 >= 3).map(|f| f.1.length()).collect();
    lengths.sort_by(f64::total_cmp);
    let typical = lengths.get(lengths.len() * 4 / 5).copied().unwrap_or(1.0);
    let cell_px = obs.image_size[0][0] as f64 / CELLS_X as f64;
    let magnification = nice_below(0.6 * cell_px / typical.max(1e-9)).clamp(1.0, 1e6);
    let bar_px = nice_below(cell_px * 1.5 / magnification); // the scale arrow, in residual pixels
    let (pw, plot_h) = (640u32, (560.0 * obs.image_size[0][1] as f64 / obs.image_size[0][0] as f64).ceil() as u32);
    let ph = plot_h + 110;
    let mut buf = vec![255u8; (2 * pw * ph * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (2 * pw, ph)).into_drawing_area();
        let halves = root.split_evenly((1, 2));
        for (c, area) in halves.iter().enumerate() {
            let [w, h] = obs.image_size[c];
            let (w, h) = (w as f64, h as f64);
            let mut chart = ChartBuilder::on(area)
                .caption(format!("{} camera: mean residual per cell, ×{magnification}", SIDES[c]), (FAMILY, 17))
                .margin(8)
                .x_label_area_size(48)
                .y_label_area_size(52)
                .build_cartesian_2d(0f64..w, h..0f64)
                .map_err(plot_error)?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc("x (px)")
                .y_desc("y (px)")
                .x_label_formatter(&|v| format!("{v:.0}"))
                .y_label_formatter(&|v| format!("{v:.0}"))
                .label_style((FAMILY, 13))
                .axis_desc_style((FAMILY, 14))
                .draw()
                .map_err(plot_error)?;
            let colour = COLOURS[c];
            let arrow = |from: (f64, f64), v: glam::DVec2| -> Vec<PathElement<(f64, f64)>> {
                let to = (from.0 + v.x, from.1 + v.y);
                let len = v.length();
                let mut parts = vec![PathElement::new(vec![from, to], colour.stroke_width(2))];
                if len > 1e-9 {
                    let d = v / len;
                    let head = (0.35 * len).min(cell_px * 0.3);
                    for s in [-1.0, 1.0] {
                        let side = glam::DVec2::new(-d.y, d.x) * s;
                        let p = glam::DVec2::new(to.0, to.1) - d * head + side * head * 0.5;
                        parts.push(PathElement::new(vec![to, (p.x, p.y)], colour.stroke_width(2)));
                    }
                }
                parts
            };
            for (centre, mean, n) in &fields[c] {
                let faint = if *n < 3 { 0.35 } else { 1.0 };
                chart
                    .draw_series(std::iter::once(Circle::new((centre.x, centre.y), 2, colour.mix(faint).filled())))
                    .map_err(plot_error)?;
                chart.draw_series(arrow((centre.x, centre.y), *mean * magnification)).map_err(plot_error)?;
            }
            // the scale arrow, bottom left inside the frame
            let origin = (0.04 * w, 0.95 * h);
            chart.draw_series(arrow(origin, glam::DVec2::new(bar_px * magnification, 0.0))).map_err(plot_error)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{bar_px} px"),
                    (origin.0 + bar_px * magnification + 0.01 * w, origin.1 - 0.025 * h),
                    (FAMILY, 14).into_font().color(&BLACK),
                )))
                .map_err(plot_error)?;
            chart
                .draw_series(std::iter::once(Rectangle::new([(0.0, 0.0), (w, h)], RGBColor(150, 150, 150))))
                .map_err(plot_error)?;
        }
        root.present().map_err(plot_error)?;
    }
    Ok((Image8 { width: 2 * pw, height: ph, channels: 3, data: buf }, magnification))
}

/// Residual length against the distance from the principal point: every point (small, light)
/// and the mean per radius bin (line), per camera.
fn radius_plot(cal: &Calibration) -> Result<Image8> {
    use plotters::prelude::*;
    register_font()?;
    let cams = [cal.rig.left, cal.rig.right];
    let radius = |o: &super::bundle::Obs| {
        let c = &cams[o.cam];
        (o.pixel - glam::DVec2::new(c.xh, c.yh)).length()
    };
    let r_max = cal.residuals.iter().map(|(o, _)| radius(o)).fold(1.0, f64::max) * 1.02;
    let mut lengths: Vec<f64> = cal.residuals.iter().map(|(_, r)| r.length()).collect();
    lengths.sort_by(f64::total_cmp);
    let y_max = lengths.get(lengths.len() * 995 / 1000).copied().unwrap_or(1.0).max(1e-6) * 1.1;
    let (w, h) = (900u32, 420u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let mut chart = ChartBuilder::on(&root)
            .caption("residual length against radius from the principal point", (FAMILY, 17))
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..r_max, 0f64..y_max)
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc("radius (px)")
            .y_desc("|residual| (px)")
            .x_label_formatter(&|v| format!("{v:.0}"))
            .label_style((FAMILY, 13))
            .axis_desc_style((FAMILY, 14))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(plot_error)?;
        const BINS: usize = 24;
        for c in 0..2 {
            let colour = COLOURS[c];
            chart
                .draw_series(
                    cal.residuals
                        .iter()
                        .filter(|(o, _)| o.cam == c)
                        .map(|(o, r)| Circle::new((radius(o), r.length().min(y_max)), 1, colour.mix(0.25).filled())),
                )
                .map_err(plot_error)?;
            let mut bins = vec![(0.0, 0usize); BINS];
            for (o, r) in cal.residuals.iter().filter(|(o, _)| o.cam == c) {
                let b = ((radius(o) / r_max * BINS as f64) as usize).min(BINS - 1);
                bins[b].0 += r.length();
                bins[b].1 += 1;
            }
            let line: Vec<(f64, f64)> = bins
                .iter()
                .enumerate()
                .filter(|(_, (_, n))| *n >= 3)
                .map(|(b, (s, n))| ((b as f64 + 0.5) * r_max / BINS as f64, s / *n as f64))
                .collect();
            chart
                .draw_series(LineSeries::new(line, colour.stroke_width(3)))
                .map_err(plot_error)?
                .label(format!("{} camera, mean per bin", SIDES[c]))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3)));
        }
        chart
            .configure_series_labels()
            .label_font((FAMILY, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(plot_error)?;
        root.present().map_err(plot_error)?;
    }
    Ok(Image8 { width: w, height: h, channels: 3, data: buf })
}

/// Histogram of residual lengths, 40 bins from 0 to 4 RMS, left (blue) and right (red).
fn histogram(cal: &Calibration) -> Result<Image8> {
    use plotters::prelude::*;
    register_font()?;
    let (w, h, bins) = (900u32, 380u32, 40usize);
    let max = 4.0 * cal.fit.rms.max(1e-6);
    let width = max / bins as f64;
    let counts: Vec<Vec<u32>> = (0..2)
        .map(|c| {
            let mut counts = vec![0u32; bins];
            for (_, r) in cal.residuals.iter().filter(|(o, _)| o.cam == c) {
                counts[((r.length() / width) as usize).min(bins - 1)] += 1;
            }
            counts
        })
        .collect();
    let top = counts.iter().flatten().copied().max().unwrap_or(1).max(1);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let mut chart = ChartBuilder::on(&root)
            .caption("residual lengths (last bin: all beyond)", (FAMILY, 17))
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..max, 0f64..top as f64 * 1.1)
            .map_err(plot_error)?;
        chart
            .configure_mesh()
            .x_desc("|residual| (px)")
            .y_desc("points")
            .y_label_formatter(&|v| format!("{v:.0}"))
            .label_style((FAMILY, 13))
            .axis_desc_style((FAMILY, 14))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(plot_error)?;
        for (c, counts) in counts.iter().enumerate() {
            let colour = COLOURS[c];
            chart
                .draw_series(counts.iter().enumerate().map(|(b, &n)| {
                    let x0 = b as f64 * width + c as f64 * 0.5 * width;
                    Rectangle::new([(x0, 0.0), (x0 + 0.45 * width, n as f64)], colour.filled())
                }))
                .map_err(plot_error)?
                .label(format!("{} camera", SIDES[c]))
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled()));
        }
        chart
            .configure_series_labels()
            .label_font((FAMILY, 13))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .draw()
            .map_err(plot_error)?;
        root.present().map_err(plot_error)?;
    }
    Ok(Image8 { width: w, height: h, channels: 3, data: buf })
}
