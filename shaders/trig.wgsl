// Accurate f32 trigonometry. The WGSL built-ins may be off by 4096 ULP (atan, atan2)
// or 2^-11 absolute (sin, cos), i.e. 0.15 px at c = 300 px; these are Cephes-style
// range-reduced polynomials good to a few ULP, so the map error stays below 0.01 px
// on any conformant driver. Tested against f64 on the GPU (tests/gpu.rs).

const FS_PI: f32 = 3.14159265358979;
const FS_HALF_PI: f32 = 1.57079632679490;
const FS_QUARTER_PI: f32 = 0.785398163397448;

// atan on [0, inf): reduce to |t| <= tan(pi/8), then an odd polynomial (Cephes atanf).
fn fs_atan_pos(x: f32) -> f32 {
    var base = 0.0;
    var t = x;
    if (x > 2.414213562373095) {
        base = FS_HALF_PI;
        t = -1.0 / x;
    } else if (x > 0.4142135623730950) {
        base = FS_QUARTER_PI;
        t = (x - 1.0) / (x + 1.0);
    }
    let z = t * t;
    let p = (((8.05374449538e-2 * z - 1.38776856032e-1) * z + 1.99777106478e-1) * z - 3.33329491539e-1) * z * t + t;
    return base + p;
}

fn fs_atan(x: f32) -> f32 {
    let a = fs_atan_pos(abs(x));
    return select(a, -a, x < 0.0);
}

// atan2(y, x) in (-pi, pi], with atan2(0, 0) = 0.
fn fs_atan2(y: f32, x: f32) -> f32 {
    let ax = abs(x);
    let ay = abs(y);
    if (ax == 0.0 && ay == 0.0) {
        return 0.0;
    }
    // angle of (ax, ay) in [0, pi/2], from the smaller ratio for accuracy
    var a: f32;
    if (ay <= ax) {
        a = fs_atan_pos(ay / ax);
    } else {
        a = FS_HALF_PI - fs_atan_pos(ax / ay);
    }
    if (x < 0.0) {
        a = FS_PI - a;
    }
    return select(a, -a, y < 0.0);
}

// sin and cos on [-pi/4, pi/4] (Cephes sinf/cosf polynomials).
fn fs_sin_core(r: f32) -> f32 {
    let z = r * r;
    return ((-1.9515295891e-4 * z + 8.3321608736e-3) * z - 1.6666654611e-1) * z * r + r;
}

fn fs_cos_core(r: f32) -> f32 {
    let z = r * r;
    return ((2.443315711809948e-5 * z - 1.388731625493765e-3) * z + 4.166664568298827e-2) * z * z - 0.5 * z + 1.0;
}

// (sin x, cos x) with a three-part Cody-Waite reduction by pi/2 (exact for |x| < 2^12).
fn fs_sincos(x: f32) -> vec2<f32> {
    let k = round(x * 0.636619772367581);
    let r = ((x - k * 1.5703125) - k * 4.837512969970703125e-4) - k * 7.549789954891882e-8;
    let s = fs_sin_core(r);
    let c = fs_cos_core(r);
    // quadrant k mod 4: (s, c), (c, -s), (-s, -c), (-c, s); branch-free for SIMD lanes
    let q = u32(i32(k) & 3);
    let swapped = select(vec2<f32>(s, c), vec2<f32>(c, s), (q & 1u) == 1u);
    let sin_sign = select(1.0, -1.0, q >= 2u);
    let cos_sign = select(1.0, -1.0, q == 1u || q == 2u);
    return vec2<f32>(sin_sign * swapped.x, cos_sign * swapped.y);
}

fn fs_sin(x: f32) -> f32 {
    return fs_sincos(x).x;
}

fn fs_cos(x: f32) -> f32 {
    return fs_sincos(x).y;
}
