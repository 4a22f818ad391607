//! The CPU backend's fixed-point table against the f32 twin of the shader, and the edge
//! cases of bilinear sampling against closed forms.

mod common;

use fisheye_stereo::rectify::cpu::{self, CpuLut, RemapKernel};
use fisheye_stereo::testbench::room::Room;
use fisheye_stereo::{
    Image8, ProjectionModel, RectificationMap, RectificationModel, Side, VirtualOptions, VirtualStereo,
};

/// The table builder (separable rays, branch-free closed forms, general path behind the
/// image plane) against the per-pixel reference, for every camera and rectification model.
#[test]
fn lut_builder_equals_the_per_pixel_reference() {
    let mut behind = 0;
    for cam_model in ProjectionModel::EVERY {
        let rig = common::sample_rig(cam_model);
        for rect_model in RectificationModel::ALL {
            let rect = VirtualStereo::for_rig(&rig, rect_model, &VirtualOptions::default()).unwrap().scaled(0.25);
            for side in Side::BOTH {
                let cam = rig.camera(side);
                let map = cpu::rectify_map(cam, &rect, side);
                let mut valid = 0;
                for y in 0..rect.size[1] {
                    for x in 0..rect.size[0] {
                        let px = glam::DVec2::new(x as f64, y as f64);
                        let exact = cpu::rectify_map_pixel(cam, &rect, side, px);
                        let what = format!("{cam_model} {rect_model} {} ({x}, {y})", side.name());
                        match (exact, map.get(x, y)) {
                            (Some(e), Some(t)) => {
                                // f32 storage: within half an f32 step of the f64 value
                                let d = (e - glam::DVec2::new(t[0] as f64, t[1] as f64)).abs().max_element();
                                assert!(d <= 1.5e-4, "{what}: table {t:?}, reference {e}");
                                valid += 1;
                                behind += rect.camera_ray(side, px).is_some_and(|r| r.z < 0.0) as usize;
                            }
                            (None, None) => {}
                            (e, t) => panic!("{what}: reference {e:?}, table {t:?}"),
                        }
                    }
                }
                assert!(valid > 100, "{cam_model} {rect_model}: only {valid} valid pixels");
            }
        }
    }
    assert!(behind > 1000, "only {behind} rays behind the image plane were checked");
}

#[test]
fn fixed_point_lut_matches_the_shader_twin_to_one_grey_level() {
    let rig = common::sample_rig(ProjectionModel::Stereographic);
    let [left, _] = Room::default().render_pair(&rig);
    let rect = VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default())
        .unwrap()
        .scaled(0.5);
    let map = cpu::rectify_map(&rig.left, &rect, Side::Left);
    let lut = CpuLut::new(&map, rig.left.image_size);
    for ch in [1, 3, 4] {
        let src = if ch == 4 { left.to_rgba() } else { left.with_channels(ch) };
        let (fast, twin) = (lut.remap(&src), cpu::remap(&src, &map));
        let mut off = 0;
        for (a, b) in fast.data.iter().zip(&twin.data) {
            let d = (*a as i32 - *b as i32).abs();
            assert!(d <= 1, "{ch} channels: differs by {d}");
            off += (d == 1) as usize;
        }
        assert!(off * 100 < fast.data.len(), "{ch} channels: {off} bytes off by one");
    }
}

#[test]
fn bilinear_edges_and_no_source() {
    // 3×2 gray image with distinct values; exact samples at corners, edges and a midpoint.
    let src = Image8 { width: 3, height: 2, channels: 1, data: vec![0, 100, 200, 50, 150, 250] };
    let points = [[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0], [0.5, 0.5], [1.25, 0.0], [-1.0, -1.0]];
    // closed forms of bilinear interpolation
    let expect = [0, 200, 250, 50, 75, 125, 0];
    let map = RectificationMap { width: points.len() as u32, height: 1, xy: points.to_vec() };
    let twin = cpu::remap(&src, &map);
    let fast = CpuLut::new(&map, [3, 2]).remap(&src);
    assert_eq!(twin.data, expect);
    assert_eq!(fast.data, expect);
}

/// Every sampling kernel this CPU runs gives the portable kernel's bytes: on a fish-eye map
/// (pixels with no source among them) and on a map of random points that includes the
/// source's last column, last row and last pixel exactly (whose reads end at the image's
/// last byte), points just outside, and rows whose length is not a multiple of 8.
#[test]
fn every_sampling_kernel_gives_the_portable_bytes() {
    let kernels = RemapKernel::available();
    println!("sampling kernels on this CPU: {kernels:?}");
    let rig = common::sample_rig(ProjectionModel::Stereographic);
    let [left, _] = Room::default().render_pair(&rig);
    let rect = VirtualStereo::for_rig(&rig, RectificationModel::EpipolarEquidistant, &VirtualOptions::default())
        .unwrap()
        .scaled(0.5);
    let fisheye = (cpu::rectify_map(&rig.left, &rect, Side::Left), left.clone());
    // random points over a 37×23 source and just beyond it, with its exact edges
    let (sw, sh) = (37u32, 23u32);
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mx, my) = ((sw - 1) as f32, (sh - 1) as f32);
    let mut xy: Vec<[f32; 2]> = vec![[mx, my], [mx, 0.0], [0.0, my], [mx, my - 0.5], [mx - 0.5, my], [mx + 1e-3, my]];
    while xy.len() < 61 * 29 {
        let (x, y) = ((next() * 1.1 - 0.05) * sw as f64, (next() * 1.1 - 0.05) * sh as f64);
        xy.push([x as f32, y as f32]);
        if next() < 0.1 {
            xy.push([mx, y as f32]);
            xy.push([x as f32, my]);
        }
    }
    xy.truncate(61 * 29);
    let random = RectificationMap { width: 61, height: 29, xy };
    let mut src = Image8::new(sw, sh, 4);
    src.data.iter_mut().for_each(|v| *v = (next() * 256.0) as u8);
    let mut tiny = Image8::new(3, 2, 4);
    tiny.data.iter_mut().for_each(|v| *v = (next() * 256.0) as u8);
    let tiny_map = RectificationMap { width: 11, height: 1, xy: (0..11).map(|k| [k as f32 * 0.2, 0.5]).collect() };
    let mut compared = 0;
    for (name, (map, image)) in [("fish-eye", fisheye), ("random", (random, src)), ("3×2", (tiny_map, tiny))] {
        let lut = CpuLut::new(&map, [image.width, image.height]);
        for ch in [1, 3, 4] {
            let src = if ch == 4 { image.to_rgba() } else { image.with_channels(ch) };
            let mut portable = Image8::new(map.width, map.height, ch);
            lut.remap_into_with(RemapKernel::Portable, &src, &mut portable).unwrap();
            for &kernel in &kernels {
                let mut out = Image8::new(map.width, map.height, ch);
                out.data.fill(77);
                lut.remap_into_with(kernel, &src, &mut out).unwrap();
                assert!(
                    out.data == portable.data,
                    "{name}, {ch} channels: {kernel:?} differs from the portable kernel"
                );
                compared += 1;
            }
            assert_eq!(lut.remap(&src).data, portable.data, "{name}, {ch} channels: the default kernel");
        }
    }
    assert_eq!(compared, 9 * kernels.len());
}
