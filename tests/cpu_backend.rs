//! The CPU backend's fixed-point table against the f32 twin of the shader, and the edge
//! cases of bilinear sampling against closed forms.

mod common;

use fisheye_stereo::rectify::cpu::{self, CpuLut};
use fisheye_stereo::synth::Room;
use fisheye_stereo::{
    Image8, ProjectionModel, RectificationMap, RectificationModel, Side, VirtualOptions, VirtualStereo,
};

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
