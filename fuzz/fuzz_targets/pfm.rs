//! PFM maps: Ok or one error, without allocating more than the file holds.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = fisheye_stereo::io::pfm::decode(data, "fuzz.pfm");
});
