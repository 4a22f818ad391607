//! The disparity range in the user's terms: pixels, a parallax angle or the nearest distance,
//! against the closed form of the parallax (2·atan(B / 2D) at right angles to the baseline).

use fisheye_stereo::io::pfm::FloatImage;
use fisheye_stereo::stereo::range::{at_range_limit, nearest_distance, DisparityRange};
use fisheye_stereo::{ProjectionModel, RectificationModel, VirtualOptions, VirtualStereo};

#[path = "common/mod.rs"]
mod common;

#[test]
fn pixels_angles_and_distances_agree_with_the_parallax_closed_form() {
    assert_eq!("64".parse::<DisparityRange>().unwrap(), DisparityRange::Pixels(64.0));
    assert_eq!(" 8DEG".parse::<DisparityRange>().unwrap(), DisparityRange::Degrees(8.0));
    assert_eq!("300mm".parse::<DisparityRange>().unwrap(), DisparityRange::NearestMm(300.0));
    assert_eq!("30cm".parse::<DisparityRange>().unwrap(), DisparityRange::NearestMm(300.0));
    assert_eq!("0.3m".parse::<DisparityRange>().unwrap(), DisparityRange::NearestMm(300.0));
    for bad in ["", "x", "-3", "0deg", "nanmm", "inf"] {
        let e = bad.parse::<DisparityRange>().unwrap_err().to_string();
        assert!(e.contains("max_disparity") && e.contains("300mm"), "{bad}: {e}");
    }
    let rig = common::sample_rig(ProjectionModel::Equidistant);
    for model in [RectificationModel::EpipolarEquidistant, RectificationModel::EpipolarStereographic] {
        let rect = VirtualStereo::for_rig(&rig, model, &VirtualOptions::default()).unwrap();
        let per_radian = rect.cx * model.angular_scale().x;
        // an angle at the row scale, rounded up
        let px = DisparityRange::Degrees(6.0).pixels(&rect).unwrap();
        assert_eq!(px as f64, (6f64.to_radians() * per_radian).ceil());
        // a distance D: the parallax of a point D away at right angles to the baseline
        for d in [300.0, 800.0, 2500.0] {
            let expected = (2.0 * (rect.baseline / (2.0 * d)).atan() * per_radian).ceil();
            let px = DisparityRange::NearestMm(d).pixels(&rect);
            if (2.0..=1024.0).contains(&expected) {
                assert_eq!(px.unwrap() as f64, expected, "{model} at {d} mm");
                // and back: that many pixels reach D or nearer, one pixel fewer not
                let n = expected as usize;
                assert!(nearest_distance(&rect, n) <= d * (1.0 + 1e-12));
                assert!(nearest_distance(&rect, n - 1) > d);
            } else {
                let e = px.unwrap_err().to_string();
                assert!(e.contains("2 to 1024"), "{e}");
            }
        }
        let e = DisparityRange::Pixels(1.0).pixels(&rect).unwrap_err().to_string();
        assert!(e.contains("use 2 to 1024"), "{e}");
    }
}

#[test]
fn matches_at_the_range_limit_are_counted() {
    // 64 disparities: values within one pixel of 63 count, unknown pixels do not
    let data = vec![63.0, 62.6, 62.4, 10.0, f32::INFINITY, 63.4, 5.0, 1.0];
    let disparity = FloatImage { width: 4, height: 2, data };
    assert!((at_range_limit(&disparity, 64) - 3.0 / 7.0).abs() < 1e-12);
    assert_eq!(at_range_limit(&FloatImage { width: 1, height: 1, data: vec![f32::INFINITY] }, 64), 0.0);
}
