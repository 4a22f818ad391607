//! PNG/JPEG/TIFF through the project's decoder (size and allocation limits): Ok or one error.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = fisheye_stereo::io::image_io::decode_bytes(data, "fuzz-image");
});
