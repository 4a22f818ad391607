//! Mutation fuzzing of every reader on stable Rust, seeded and bounded (about 20 s): valid
//! calibration@1, rectification@1, observations@1, PFM and PNG/JPEG/TIFF files are mutated
//! thousands of times — bit flips, truncations, inserted and deleted bytes, removed and
//! duplicated keys, huge, tiny and negative numbers, wrong types, deep nesting — and each
//! reader must answer Ok or one error: no panic, no hang, no allocation beyond 256 MiB.
//! Rigs that parse are also rectified (small maps: no panic, no NaN). `cargo fuzz` targets
//! for long runs are in `fuzz/` (README).

mod common;

use fisheye_stereo::calib::Observations;
use fisheye_stereo::io::image_io::decode_bytes;
use fisheye_stereo::io::pfm::{self, FloatImage};
use fisheye_stereo::testbench::synth::{generate, SynthConfig};
use fisheye_stereo::{ProjectionModel, RectificationModel, Side, StereoRig, VirtualOptions, VirtualStereo};
use serde_json::Value;
use std::alloc::{GlobalAlloc, Layout, System};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The system allocator, recording the largest single request.
struct Recording;
static LARGEST: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Recording {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        LARGEST.fetch_max(l.size(), Ordering::Relaxed);
        System.alloc(l)
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        LARGEST.fetch_max(l.size(), Ordering::Relaxed);
        System.alloc_zeroed(l)
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        System.realloc(p, l, new_size)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l)
    }
}

#[global_allocator]
static ALLOCATOR: Recording = Recording;

const ALLOCATION_BOUND: usize = 256 << 20;
const TIME_BOUND: Duration = Duration::from_secs(2);

/// splitmix64: the same mutations on every run.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Byte-level mutations of any file.
fn mutate_bytes(rng: &mut Rng, input: &[u8]) -> Vec<u8> {
    let mut b = input.to_vec();
    match rng.below(6) {
        0 => {
            for _ in 0..1 + rng.below(8) {
                let i = rng.below(b.len());
                b[i] ^= 1 << rng.below(8);
            }
        }
        1 => b.truncate(rng.below(b.len())),
        2 => {
            let i = rng.below(b.len());
            let n = 1 + rng.below(16);
            let junk: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
            b.splice(i..i, junk);
        }
        3 => {
            let i = rng.below(b.len());
            let j = (i + 1 + rng.below(64)).min(b.len());
            b.drain(i..j);
        }
        4 => {
            let i = rng.below(b.len());
            let j = (i + 1 + rng.below(256)).min(b.len());
            let copy = b[i..j].to_vec();
            b.splice(j..j, copy);
        }
        _ => {
            let i = rng.below(b.len());
            b[i] = [b'0', b'9', b'-', b'.', b'e', b'"', b'{', b'[', 0xFF][rng.below(9)];
        }
    }
    b
}

/// Replacement values: huge, tiny, negative, zero, wrong types, deep nesting.
fn odd_value(rng: &mut Rng) -> Value {
    let deep = (0..200).fold(Value::from(1), |v, _| Value::Array(vec![v]));
    let choices = [
        serde_json::json!(1e308),
        serde_json::json!(-1e308),
        serde_json::json!(1e-320),
        serde_json::json!(0),
        serde_json::json!(-1),
        serde_json::json!(-5.0),
        serde_json::json!(4_294_967_296u64),
        serde_json::json!(1e9),
        serde_json::json!("NaN"),
        serde_json::json!("1.0"),
        serde_json::json!(null),
        serde_json::json!(true),
        serde_json::json!([]),
        serde_json::json!({}),
        serde_json::json!([1, 2]),
        deep,
    ];
    choices[rng.below(choices.len())].clone()
}

/// Every path (as keys/indices) to a node of `v`.
fn paths(v: &Value, prefix: &mut Vec<Value>, out: &mut Vec<Vec<Value>>) {
    out.push(prefix.clone());
    match v {
        Value::Object(m) => {
            for (k, c) in m {
                prefix.push(Value::from(k.as_str()));
                paths(c, prefix, out);
                prefix.pop();
            }
        }
        Value::Array(a) => {
            for (i, c) in a.iter().enumerate().take(12) {
                prefix.push(Value::from(i));
                paths(c, prefix, out);
                prefix.pop();
            }
        }
        _ => {}
    }
}

fn node<'a>(v: &'a mut Value, path: &[Value]) -> &'a mut Value {
    path.iter().fold(v, |n, k| match k {
        Value::String(s) => &mut n[s.as_str()],
        Value::Number(i) => &mut n[i.as_u64().unwrap() as usize],
        _ => unreachable!(),
    })
}

/// Structural JSON mutations: replace a node by an odd value, remove a key, duplicate a key
/// (textually: JSON objects may repeat keys), wrap in deep nesting.
fn mutate_json(rng: &mut Rng, v: &Value) -> Vec<u8> {
    let mut all = Vec::new();
    paths(v, &mut Vec::new(), &mut all);
    let mut m = v.clone();
    let path = &all[rng.below(all.len())];
    match rng.below(4) {
        0 => *node(&mut m, path) = odd_value(rng),
        1 => {
            if let Some((last, parent)) = path.split_last() {
                let p = node(&mut m, parent);
                match (p, last) {
                    (Value::Object(o), Value::String(k)) => {
                        o.remove(k);
                    }
                    (Value::Array(a), Value::Number(i)) => {
                        a.remove(i.as_u64().unwrap() as usize);
                    }
                    _ => {}
                }
            }
        }
        2 => {
            // the whole text with one key repeated, the copy holding an odd value
            let text = m.to_string();
            let keys: Vec<usize> = text.match_indices("\":").map(|(i, _)| i).collect();
            if let Some(&end) = keys.get(rng.below(keys.len())) {
                let start = text[..end].rfind('"').unwrap();
                let key = &text[start..=end];
                let dup = format!("{key}:{},", odd_value(rng));
                let mut t = text.clone();
                t.insert_str(start, &dup);
                return t.into_bytes();
            }
        }
        _ => {
            let depth = 10 + rng.below(5000);
            return format!("{}{}{}", "[".repeat(depth), m, "]".repeat(depth)).into_bytes();
        }
    }
    m.to_string().into_bytes()
}

/// Run `read` on `cases` mutations of `valid` (half structural where it is JSON); count the
/// inputs it accepted.
fn fuzz(name: &str, valid: &[u8], cases: usize, seed: u64, read: &dyn Fn(&[u8]) -> bool) -> usize {
    let mut rng = Rng(seed);
    let json: Option<Value> = serde_json::from_slice(valid).ok();
    assert!(read(valid), "{name}: the valid input must be read");
    let mut accepted = 0;
    let start = Instant::now();
    for case in 0..cases {
        let input = match &json {
            Some(v) if case % 2 == 0 => mutate_json(&mut rng, v),
            _ => mutate_bytes(&mut rng, valid),
        };
        let t = Instant::now();
        let result = catch_unwind(AssertUnwindSafe(|| read(&input)));
        let elapsed = t.elapsed();
        let ok = result.unwrap_or_else(|_| {
            panic!(
                "{name}: case {case} panicked on input {:?}",
                String::from_utf8_lossy(&input[..input.len().min(400)])
            )
        });
        assert!(elapsed < TIME_BOUND, "{name}: case {case} took {elapsed:?}");
        accepted += ok as usize;
    }
    let largest = LARGEST.load(Ordering::Relaxed);
    eprintln!(
        "{name}: {cases} mutations, {accepted} accepted, {} errors, {:.1} s, largest allocation so far {:.1} MiB",
        cases - accepted,
        start.elapsed().as_secs_f64(),
        largest as f64 / (1 << 20) as f64
    );
    assert!(largest < ALLOCATION_BOUND, "{name}: an allocation of {largest} bytes");
    accepted
}

/// A rig that parsed is also usable: its default virtual camera (small) and maps hold no NaN.
fn exercise(rig: &StereoRig) {
    let options = VirtualOptions { size: Some([48, 40]), ..Default::default() };
    if let Ok(rect) = VirtualStereo::for_rig(rig, RectificationModel::EpipolarEquidistant, &options) {
        assert!([rect.cx, rect.cy, rect.xh, rect.yh].iter().all(|v| v.is_finite()));
        for side in Side::BOTH {
            let map = fisheye_stereo::rectify::cpu::rectify_map(rig.camera(side), &rect, side);
            assert!(map.xy.iter().flatten().all(|v| v.is_finite()), "NaN in a map");
        }
    }
}

#[test]
fn calibration_reader_survives_mutations() {
    let rig = common::sample_rig(ProjectionModel::Equisolid);
    let valid = serde_json::to_vec_pretty(&rig.to_json()).unwrap();
    let parsed = std::cell::Cell::new(0usize);
    let accepted = fuzz("calibration@1", &valid, 3000, 1, &|b| {
        let Ok(text) = std::str::from_utf8(b) else { return false };
        match StereoRig::from_json_str(text, "cal.json") {
            Ok(r) => {
                parsed.set(parsed.get() + 1);
                if parsed.get() % 25 == 1 {
                    exercise(&r);
                }
                true
            }
            Err(e) => {
                assert!(e.to_string().starts_with("cal.json"), "error without the file: {e}");
                false
            }
        }
    });
    assert!(accepted > 100 && accepted < 2900, "{accepted} accepted: the mutations must reach both outcomes");
}

#[test]
fn rectification_reader_survives_mutations() {
    let rig = common::sample_rig(ProjectionModel::Equidistant);
    let rect =
        VirtualStereo::for_rig(&rig, RectificationModel::EpipolarStereographic, &VirtualOptions::default()).unwrap();
    let valid = serde_json::to_vec_pretty(&rect.to_json()).unwrap();
    let accepted = fuzz("rectification@1", &valid, 3000, 2, &|b| {
        let Ok(text) = std::str::from_utf8(b) else { return false };
        match VirtualStereo::from_json_str(text, "rect.json") {
            Ok(r) => {
                assert!(r.cx > 0.0 && r.cy > 0.0 && r.size[0] > 0 && r.size[1] > 0);
                true
            }
            Err(e) => {
                assert!(e.to_string().starts_with("rect.json"), "error without the file: {e}");
                false
            }
        }
    });
    assert!(accepted > 100 && accepted < 2900, "{accepted} accepted");
}

#[test]
fn observations_reader_survives_mutations() {
    let data = generate(&SynthConfig { views: 3, ..Default::default() });
    let valid = serde_json::to_vec(&data.observations.to_json()).unwrap();
    let accepted = fuzz("observations@1", &valid, 2000, 3, &|b| {
        let Ok(text) = std::str::from_utf8(b) else { return false };
        match Observations::from_json_str(text, "obs.json") {
            Ok(_) => true,
            Err(e) => {
                assert!(e.to_string().starts_with("obs.json"), "error without the file: {e}");
                false
            }
        }
    });
    assert!(accepted > 50 && accepted < 1950, "{accepted} accepted");
}

#[test]
fn pfm_reader_survives_mutations() {
    let img = FloatImage::new(17, 9, (0..17 * 9).map(|i| i as f32 * 0.5 - 3.0).collect());
    let valid = pfm::encode(&img, "map.pfm").unwrap();
    let mut huge = b"Pf\n4000000000 4000000000\n-1.0\n".to_vec();
    huge.extend_from_slice(&[0; 64]);
    let read = |b: &[u8]| pfm::decode(b, "map.pfm").is_ok();
    assert!(!read(&huge), "a header claiming 1.6e19 pixels is refused without allocating");
    let accepted = fuzz("PFM", &valid, 3000, 4, &read);
    assert!(accepted > 100 && accepted < 2900, "{accepted} accepted");
}

#[test]
fn image_decoder_survives_mutations() {
    let [l, _] = fisheye_stereo::testbench::room::Room::default().render_pair(&{
        let mut rig = common::sample_rig(ProjectionModel::Equisolid);
        for cam in [&mut rig.left, &mut rig.right] {
            *cam = cam.binned(16);
        }
        rig
    });
    let rgb = image::RgbImage::from_raw(l.width, l.height, l.with_channels(3).data).unwrap();
    for (format, seed) in [(image::ImageFormat::Png, 5), (image::ImageFormat::Jpeg, 6), (image::ImageFormat::Tiff, 7)] {
        let mut bytes = std::io::Cursor::new(Vec::new());
        image::DynamicImage::ImageRgb8(rgb.clone()).write_to(&mut bytes, format).unwrap();
        let valid = bytes.into_inner();
        fuzz(&format!("{format:?}"), &valid, 600, seed, &|b| match decode_bytes(b, "img") {
            Ok(i) => i.width() > 0,
            Err(e) => {
                assert!(e.to_string().starts_with("img"), "{e}");
                false
            }
        });
    }
}

#[test]
fn foreign_readers_survive_mutations() {
    use fisheye_stereo::interop::{self, basalt, kalibr, mrcal, opencv, ros, Format, ReadOptions, Units};
    let dir = std::env::temp_dir().join(format!("fisheye-stereo-fuzz-foreign-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut kb = common::sample_rig(ProjectionModel::Equidistant);
    // Kannala–Brandt without tangential terms, so every tool has it
    for cam in [&mut kb.left, &mut kb.right] {
        cam.distortion.p1 = 0.0;
        cam.distortion.p2 = 0.0;
    }
    let kb = StereoRig::new(kb.left, kb.right, kb.relative);
    let mut pin = common::sample_rig(ProjectionModel::Perspective);
    pin = StereoRig::new(pin.left, pin.right, pin.relative);
    let text = |rig: &StereoRig, f: Format, name: &str| {
        let files = interop::write(
            rig,
            f,
            &dir.join(name),
            &interop::WriteOptions { units: Units::Mm, overwrite: true, ..Default::default() },
        )
        .map(|w| w.0)
        .unwrap();
        files.iter().map(|p| std::fs::read(p).unwrap()).collect::<Vec<_>>()
    };
    let utf8 = |b: &[u8]| std::str::from_utf8(b).ok().map(str::to_string);
    let ocv = text(&kb, Format::OpenCv, "o.yml").remove(0);
    fuzz("OpenCV YAML", &ocv, 1500, 8, &|b| {
        let Some(t) = utf8(b) else { return false };
        opencv::read(&[(&t, "o.yml")], &ReadOptions::default(), &mut Vec::new()).is_ok()
    });
    let kal = text(&kb, Format::Kalibr, "k.yaml").remove(0);
    fuzz("Kalibr", &kal, 1500, 9, &|b| utf8(b).is_some_and(|t| kalibr::read(&t, "k.yaml").is_ok()));
    let bas = text(&kb, Format::Basalt, "b.json").remove(0);
    fuzz("basalt", &bas, 1500, 10, &|b| utf8(b).is_some_and(|t| basalt::read(&t, "b.json").is_ok()));
    let mr = text(&pin, Format::Mrcal, "m");
    let right = String::from_utf8(mr[1].clone()).unwrap();
    fuzz("mrcal", &mr[0], 1500, 11, &|b| {
        utf8(b).is_some_and(|t| mrcal::read_pair((&t, "l.cameramodel"), (&right, "r.cameramodel")).is_ok())
    });
    let ros = text(&kb, Format::Ros, "r");
    let ros_right = String::from_utf8(ros[1].clone()).unwrap();
    fuzz("ROS camera_info", &ros[0], 1500, 12, &|b| {
        utf8(b).is_some_and(|t| {
            ros::read_pair((&t, "left.yaml"), (&ros_right, "right.yaml"), &ReadOptions::default(), &mut Vec::new())
                .is_ok()
        })
    });
    let _ = std::fs::remove_dir_all(&dir);
}
