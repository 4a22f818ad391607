// Inverse of the rectification models (eq 5, 8, 10 as corrected by ERRATA.md) and the
// rotation of eq 6: virtual pixel -> ray in the real camera's coordinates.

struct VirtualCamera {
    model: u32,      // 0 epipolar-equidistant, 1 epipolar-stereographic, 2 perspective, 3 cylindrical
    width: u32,
    height: u32,
    _pad0: u32,
    c: vec2<f32>,    // c_xV, c_yV
    h: vec2<f32>,    // x_HV, y_HV
    rot0: vec4<f32>, // rows of R_{C,V} (xyz; w unused)
    rot1: vec4<f32>,
    rot2: vec4<f32>,
}

// Ray (not necessarily unit) in virtual coordinates; w = 0 where the pixel has none.
fn virtual_ray(vc: VirtualCamera, px: vec2<f32>) -> vec4<f32> {
    let n = (px - vc.h) / vc.c;
    let none = vec4<f32>(0.0);
    switch vc.model {
        case 0u: { // eq 8: (sin x, cos x sin y, cos x cos y)
            if (abs(n.x) > FS_HALF_PI || abs(n.y) > FS_PI) { return none; }
            let a = fs_sincos(n.x);
            let b = fs_sincos(n.y);
            return vec4<f32>(a.x, a.y * b.x, a.y * b.y, 1.0);
        }
        case 1u: { // eq 10 (ERRATA.md)
            if (abs(n.x) > 1.0) { return none; }
            let qx = 1.0 + n.x * n.x;
            let qy = 1.0 + n.y * n.y;
            let s = (1.0 - n.x * n.x) / qx;
            return vec4<f32>(2.0 * n.x / qx, s * 2.0 * n.y / qy, s * (1.0 - n.y * n.y) / qy, 1.0);
        }
        case 2u: { // perspective
            return vec4<f32>(n.x, n.y, 1.0, 1.0);
        }
        default: { // cylindrical: x* = tan(psi), y* = beta; (tan psi, sin beta, cos beta) is along the ray
            if (abs(n.y) > FS_PI) { return none; }
            let b = fs_sincos(n.y);
            return vec4<f32>(n.x, b.x, b.y, 1.0);
        }
    }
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
