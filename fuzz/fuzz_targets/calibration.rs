//! calibration@1: Ok or one error, and a rig that parses has a default virtual camera or a
//! clear error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(rig) = fisheye_stereo::StereoRig::from_json_str(text, "fuzz.json") {
            let options = fisheye_stereo::VirtualOptions { size: Some([32, 24]), ..Default::default() };
            let _ = fisheye_stereo::VirtualStereo::for_rig(
                &rig,
                fisheye_stereo::RectificationModel::EpipolarEquidistant,
                &options,
            );
        }
    }
});
