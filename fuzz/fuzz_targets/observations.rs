//! observations@1: Ok or one error.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = fisheye_stereo::calib::Observations::from_json_str(text, "fuzz.json");
    }
});
