// Inverse of the rectification models (eq 5, 8, 10 as corrected by ERRATA.md) and the
// rotation of eq 6: virtual pixel -> ray in the real camera's coordinates.

struct VirtualCamera {
    width: u32,
    height: u32,
    _pad0: u32,
    _pad1: u32,
    c: vec2<f32>,    // c_xV, c_yV
    h: vec2<f32>,    // x_HV, y_HV
    rot0: vec4<f32>, // rows of R_{C,V} (xyz; w unused)
    rot1: vec4<f32>,
    rot2: vec4<f32>,
}

// As CAMERA_MODEL, the rectification model: 0 epipolar-equidistant,
// 1 epipolar-stereographic, 2 perspective, 3 cylindrical (RectificationModel::gpu_id).
override VIRTUAL_MODEL: u32;

// Ray (not necessarily unit) in virtual coordinates; w = 0 where the pixel has none.
// Every inverse is separable: T_V^-1(x*, y*) ~ (a, b c, b d) with (a, b) from the column
// and (c, d) from the row, as in the CPU twin (RectificationModel::column_factors). The
// third component is 1 where the column (row) lies in the model's domain, else 0.
fn column_factors(vc: VirtualCamera, x_pixel: f32) -> vec3<f32> {
    let x = (x_pixel - vc.h.x) / vc.c.x;
    switch VIRTUAL_MODEL {
        case 0u: { // eq 8: (sin x, cos x sin y, cos x cos y)
            return vec3<f32>(fs_sincos(x), select(0.0, 1.0, abs(x) <= FS_HALF_PI));
        }
        case 1u: { // eq 10 (ERRATA.md): X = 2x/(1 + x^2), s = (1 - x^2)/(1 + x^2)
            let q = 1.0 + x * x;
            return vec3<f32>(2.0 * x / q, (1.0 - x * x) / q, select(0.0, 1.0, abs(x) <= 1.0));
        }
        case 2u: { // perspective: (x, y, 1)
            return vec3<f32>(x, 1.0, 1.0);
        }
        default: { // cylindrical, x* = tan(psi): (tan psi, sin beta, cos beta) is along the ray
            return vec3<f32>(x, 1.0, 1.0);
        }
    }
}

fn row_factors(vc: VirtualCamera, y_pixel: f32) -> vec3<f32> {
    let y = (y_pixel - vc.h.y) / vc.c.y;
    switch VIRTUAL_MODEL {
        case 1u: {
            let q = 1.0 + y * y;
            return vec3<f32>(2.0 * y / q, (1.0 - y * y) / q, 1.0);
        }
        case 2u: {
            return vec3<f32>(y, 1.0, 1.0);
        }
        default: { // epipolar-equidistant and cylindrical: y* = beta
            return vec3<f32>(fs_sincos(y), select(0.0, 1.0, abs(y) <= FS_PI));
        }
    }
}

// Ray (not necessarily unit) in virtual coordinates from column and row factors; w = 0
// where the pixel has none.
fn ray_from_factors(col: vec3<f32>, row: vec3<f32>) -> vec4<f32> {
    return vec4<f32>(col.x, col.y * row.x, col.y * row.y, col.z * row.z);
}

fn virtual_ray(vc: VirtualCamera, px: vec2<f32>) -> vec4<f32> {
    return ray_from_factors(column_factors(vc, px.x), row_factors(vc, px.y));
}

// eq 6: X_C = R_{C,V} X_V.
fn rotate_to_camera(vc: VirtualCamera, v: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(dot(vc.rot0.xyz, v), dot(vc.rot1.xyz, v), dot(vc.rot2.xyz, v));
}

// The whole of eq 6: virtual pixel -> real pixel, (-1, -1) where there is no source.
fn virtual_to_real(vc: VirtualCamera, cam: RealCamera, px: vec2<f32>) -> vec2<f32> {
    let v = virtual_ray(vc, px);
    if (v.w == 0.0) { return vec2<f32>(-1.0, -1.0); }
    return project_real(cam, rotate_to_camera(vc, v.xyz)).xy;
}
