//! Real fish-eye stereo pairs (FISHEYE_DATA, see ../shared/data/*/SOURCE.md): with the
//! source's own OpenCV calibration file read by the converter, rectified rows line up
//! (textured patches of the left image are found by NCC in the same row of the right image,
//! no systematic offset), and clearly better than with a virtual camera 1° off — the control.

// The reference values are copied digit for digit from SOURCE.md.
#![allow(clippy::excessive_precision)]

use fisheye_stereo::backend::Backend;
use fisheye_stereo::gpu::SamplingMode;
use fisheye_stereo::interop::{self, ReadOptions, Units};
use fisheye_stereo::pipeline::rectify_pair;
use fisheye_stereo::{Image8, RectificationModel, StereoRig, VirtualOptions, VirtualStereo};
use glam::{DMat3, DVec2, DVec3};
use std::path::PathBuf;

fn data_dir() -> Option<PathBuf> {
    let dir = PathBuf::from(std::env::var_os("FISHEYE_DATA")?).join("sourishg-fisheye-stereo");
    dir.join("SOURCE.md").exists().then_some(dir)
}

/// SOURCE.md's reference, `reference/mystereocalib.yml` (OpenCV fisheye, metres, no image
/// size), through the converter: exactly the equidistant model with k1..k4.
fn reference_rig(dir: &std::path::Path) -> StereoRig {
    let options = ReadOptions { units: Some(Units::M), image_size: Some([960, 600]), ..Default::default() };
    let rig = interop::read(&[dir.join("reference/mystereocalib.yml")], &options).unwrap().rig;
    // the reference values, copied digit for digit from SOURCE.md
    assert_eq!(rig.left.cx, 2.2750744488053189e+02);
    assert_eq!(rig.right.distortion.k4, -9.8079718162947492e-03);
    let t = DVec3::new(-1.0995575263878363e-01, 4.3325053142132761e-04, 1.0159552508102005e-03);
    assert!((rig.baseline() - t.length() * 1000.0).abs() < 1e-9);
    rig
}

/// Vertical offsets (sub-pixel) of textured left patches found in the right image by NCC.
fn row_offsets(left: &Image8, right: &Image8) -> Vec<f64> {
    let (w, h) = (left.width as i64, left.height as i64);
    let at = |img: &Image8, x: i64, y: i64| img.data[(y * w + x) as usize] as f64;
    let r = 7;
    let mut out = Vec::new();
    for cy in (40..h - 40).step_by(12) {
        for cx in (100..w - 40).step_by(12) {
            let patch: Vec<f64> = (-r..=r)
                .flat_map(|dy| (-r..=r).map(move |dx| (dx, dy)))
                .map(|(dx, dy)| at(left, cx + dx, cy + dy))
                .collect();
            let mean = patch.iter().sum::<f64>() / patch.len() as f64;
            let var = patch.iter().map(|v| (v - mean).powi(2)).sum::<f64>();
            if var / (patch.len() as f64) < 400.0 || patch.contains(&0.0) {
                continue; // flat, or touching the no-source border
            }
            let ncc = |x: i64, y: i64| {
                let q: Vec<f64> = (-r..=r)
                    .flat_map(|dy| (-r..=r).map(move |dx| (dx, dy)))
                    .map(|(dx, dy)| at(right, x + dx, y + dy))
                    .collect();
                let qm = q.iter().sum::<f64>() / q.len() as f64;
                let (mut num, mut qv) = (0.0, 0.0);
                for (p, qq) in patch.iter().zip(&q) {
                    num += (p - mean) * (qq - qm);
                    qv += (qq - qm).powi(2);
                }
                num / (var * qv).sqrt().max(1e-9)
            };
            let mut best = (f64::MIN, 0, 0);
            for dy in -6..=6 {
                for d in -2..=80 {
                    let (x, y) = (cx - d, cy + dy);
                    if x - r < 0 || y - r < 0 || y + r >= h {
                        continue;
                    }
                    let s = ncc(x, y);
                    if s > best.0 {
                        best = (s, d, dy);
                    }
                }
            }
            let (s, d, dy) = best;
            if s < 0.9 || dy.abs() == 6 {
                continue;
            }
            // parabola through the scores at dy − 1, dy, dy + 1
            let (a, b, c) = (ncc(cx - d, cy + dy - 1), s, ncc(cx - d, cy + dy + 1));
            let denom = a - 2.0 * b + c;
            let sub = if denom < 0.0 { 0.5 * (a - c) / denom } else { 0.0 };
            out.push(dy as f64 + sub.clamp(-0.5, 0.5));
        }
    }
    out
}

fn median_signed(v: &[f64]) -> f64 {
    let mut a = v.to_vec();
    a.sort_by(|x, y| x.total_cmp(y));
    a[a.len() / 2]
}

fn median_abs(v: &[f64]) -> f64 {
    let mut a: Vec<f64> = v.iter().map(|x| x.abs()).collect();
    a.sort_by(|x, y| x.total_cmp(y));
    a[a.len() / 2]
}

#[test]
fn real_pairs_rectify_onto_common_rows() {
    let Some(dir) = data_dir() else {
        eprintln!("FISHEYE_DATA not set (or no sourishg-fisheye-stereo in it): real-image rectification NOT tested");
        return;
    };
    let rig = reference_rig(&dir);
    // the source's right polynomial (negative k4) folds inside its field: the trusted field cuts it
    eprintln!(
        "reference rig: trusted field left {:.1}°, right {:.1}°",
        rig.left.max_angle.to_degrees(),
        rig.right.max_angle.to_degrees()
    );
    assert!(rig.right.max_angle < 100f64.to_radians() && rig.right.max_angle > 80f64.to_radians());
    let rect =
        VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default()).unwrap();
    let mut tilted = rig.clone();
    tilted.relative.rotation = DMat3::from_rotation_x(1f64.to_radians()) * rig.relative.rotation;
    // the control uses the real rig's virtual camera: rows then disagree by about 1° · c
    for pair in [3, 11, 24] {
        let l = Image8::load(&dir.join(format!("left/left{pair}.jpg"))).unwrap().with_channels(1);
        let r = Image8::load(&dir.join(format!("right/right{pair}.jpg"))).unwrap().with_channels(1);
        let good = rectify_pair(&rig, &rect, &l, &r, Backend::Gpu, SamplingMode::Lut).unwrap();
        // no rectified pixel comes from beyond a camera's fold (the rays of the virtual camera)
        for side in fisheye_stereo::Side::BOTH {
            let limit = rig.camera(side).max_angle;
            let map = &good.maps[side as usize];
            let beyond = (0..rect.size[1])
                .flat_map(|y| (0..rect.size[0]).map(move |x| (x, y)))
                .filter(|&(x, y)| map.get(x, y).is_some())
                .filter(|&(x, y)| {
                    let ray = rect.camera_ray(side, DVec2::new(x as f64, y as f64)).unwrap();
                    (ray.x * ray.x + ray.y * ray.y).sqrt().atan2(ray.z) > limit
                })
                .count();
            assert_eq!(beyond, 0, "pair {pair} {}: {beyond} pixels from beyond the fold", side.name());
        }
        let dys = row_offsets(&good.images[0], &good.images[1]);
        let mut bad_rect = rect.clone();
        bad_rect.right_rotation = tilted.relative.rotation * rect.left_rotation;
        let bad = rectify_pair(&rig, &bad_rect, &l, &r, Backend::Gpu, SamplingMode::Lut).unwrap();
        let bad_dys = row_offsets(&bad.images[0], &bad.images[1]);
        eprintln!(
            "pair {pair}: {} patches, median |Δrow| {:.2} px (signed median {:+.2}); control (1° tilt): {} patches, median |Δrow| {:.2} px",
            dys.len(),
            median_abs(&dys),
            median_signed(&dys),
            bad_dys.len(),
            median_abs(&bad_dys)
        );
        assert!(dys.len() >= 30, "pair {pair}: only {} matched patches", dys.len());
        // Patch matching on a real, strongly distorted pair is noisy (±1 px per patch), so the
        // test asks for no systematic row offset beyond the source calibration's own and a
        // clear margin over a 1° rotation error. Pair 11 keeps about half a pixel with the
        // source's calibration whatever the virtual camera (+0.48 px on the field before the
        // stretch bound, 643×681; +0.62 px on today's default, 643×675: 12 more patches of a
        // grid shifted by 6 rows), so the bound is 0.75 px (was 0.5).
        assert!(median_signed(&dys).abs() <= 0.75, "pair {pair}: rows are offset by {:.2} px", median_signed(&dys));
        assert!(
            median_abs(&dys) <= 0.5 * median_abs(&bad_dys),
            "pair {pair}: |Δrow| {:.2} px is not clearly below the 1° control's {:.2} px",
            median_abs(&dys),
            median_abs(&bad_dys)
        );
    }
}

/// Dense depth on the real boards (issue 27's measurement): the set calibrated from its
/// folders with the defaults, every pair it used matched with `stereo`'s defaults, and each
/// point inside a board compared with the board's plane from the calibration's pose of that
/// view. The numbers are this matcher's today (README, "Depth on real boards"); the
/// assertions keep them from getting worse.
#[test]
fn real_boards_give_depth_on_their_planes() {
    use fisheye_stereo::stereo::cpu::sgm::SgmParams;
    use fisheye_stereo::testbench::board_depth::{BoardSet, REAL_SET_DISPARITIES};
    use fisheye_stereo::testbench::stereo_eval::SubpixelBias;
    let Some(dir) = data_dir() else {
        eprintln!("FISHEYE_DATA not set (or no sourishg-fisheye-stereo in it): depth on real boards NOT tested");
        return;
    };
    let board: fisheye_stereo::detect::Board = "chessboard:9x6:24.23".parse().unwrap();
    let set =
        BoardSet::load(&dir.join("left"), &dir.join("right"), &board, RectificationModel::EpipolarEquidistant).unwrap();
    // the range reaches the nearest board (156 mm): the default 64 px reaches 355 mm only, and
    // nearer boards then match one square off (the repetitive pattern)
    let params = SgmParams { max_disparity: REAL_SET_DISPARITIES, ..SgmParams::default() };
    let matches = set.match_all(&params).unwrap();
    let (per_pair, all) = (&matches.per_pair, &matches.all);
    for (pair, d) in set.pairs.iter().zip(per_pair) {
        eprintln!(
            "{}: board at {:.0} mm, {} px, coverage {:.1} %, median {:.3} %, > 5 % off {:.2} %",
            pair.name,
            pair.plane.offset.abs(),
            d.board_pixels,
            100.0 * d.coverage(),
            100.0 * d.median(),
            100.0 * d.fraction_beyond(0.05)
        );
    }
    let [w, h] = set.rect.size;
    eprintln!(
        "real boards ({} pairs, virtual {w}×{h}): {} board pixels, coverage {:.1} %, median {:.3} %, > 5 % off {:.2} %",
        set.pairs.len(),
        all.board_pixels,
        100.0 * all.coverage(),
        100.0 * all.median(),
        100.0 * all.fraction_beyond(0.05)
    );
    assert!(set.pairs.len() >= 25, "{} pairs", set.pairs.len());
    assert!(all.board_pixels > 300_000, "{} board pixels", all.board_pixels);
    // measured: coverage 84.6 %, median 0.719 %, 0.76 % beyond 5 % (README); OpenCV's
    // SGBM_3WAY on the same pairs: 90.0 %, 0.791 %, 12.97 % (bench --real-depth)
    assert!(all.coverage() > 0.82, "coverage {:.3}", all.coverage());
    assert!(all.median() < 0.0075, "median {:.5}", all.median());
    assert!(all.fraction_beyond(0.05) < 0.01, "beyond 5 %: {:.4}", all.fraction_beyond(0.05));
    // no pixel locking: the disparity error against the plane's, per tenth of the true
    // fraction (less the overall median, the calibration's offset), and the matched
    // fractions' histogram; measured −0.026…+0.020 px and 0.85–1.12 (the parabola on the
    // census costs alone: −0.032…+0.028 px, 0.68–1.27)
    let bias = SubpixelBias::of(&matches.disparities);
    eprintln!(
        "real boards, sub-pixel: {} disparities within 1 px of the plane's, median error {:+.3} px; by true fraction {:+.3?}; matched fractions {:.2?}",
        bias.pairs, bias.median_error, bias.bias_by_fraction, bias.fraction_histogram
    );
    assert!(bias.pairs > 200_000, "{} disparities", bias.pairs);
    // the depth σ against the planes (not asserted: the calibration's own offset, the median
    // error above, is in the errors but not in σ)
    let mut spread: Vec<f64> =
        matches.disparities.iter().map(|(t, d)| (d - t - bias.median_error).abs()).filter(|e| *e < 1.0).collect();
    spread.sort_by(|a, b| a.total_cmp(b));
    eprintln!(
        "real boards, disparity error about its median: 1.4826 · MAD = {:.3} px",
        1.4826 * spread[spread.len() / 2]
    );
    let mut ratios = matches.sigma_ratios.clone();
    ratios.sort_by(|a, b| a.total_cmp(b));
    eprintln!(
        "real boards, depth σ: median |λ − λ_plane| / σ / 0.6745 = {:.2} over {} points",
        ratios[ratios.len() / 2] / 0.6745,
        ratios.len()
    );
    assert!(bias.bias_by_fraction.iter().all(|b| b.abs() < 0.04), "{:?}", bias.bias_by_fraction);
    assert!(bias.fraction_histogram.iter().all(|h| (0.8..1.2).contains(h)), "{:?}", bias.fraction_histogram);
}
