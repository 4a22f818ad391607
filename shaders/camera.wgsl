// Forward projection of a real fish-eye camera: Table 1 models with the distortion of
// ERRATA.md and the interior orientation of eq 3. Written without trigonometry where a
// rational form exists (only the equidistant model needs atan2), and in forms that
// avoid cancellation on both sides of 90 degrees.

struct RealCamera {
    width: u32,
    height: u32,
    _pad0: u32,
    _pad1: u32,
    c: vec2<f32>,    // c_x, c_y
    h: vec2<f32>,    // x'_H, y'_H
    k: vec4<f32>,    // k1, k2, k3, p1
    p2: f32,
    k4: f32,
    // cos of the trusted field (the distortion folds beyond it): rays with
    // z < |ray| cos_max_angle have no image; -2 where the model's domain is the limit
    cos_max_angle: f32,
    _pad2: f32,
    shape: vec2<f32>,  // ucm (xi, -), eucm (alpha, beta), ds (xi, alpha)
    _pad3: vec2<f32>,
}

// The camera model, a pipeline-overridable constant so each pipeline is specialised and
// the switch below folds away: 0 perspective, 1 stereographic, 2 equidistant,
// 3 orthogonal, 4 equisolid (ProjectionModel::gpu_id).
override CAMERA_MODEL: u32;

// r*(phi) / rho of the ray; negative where the model has no image of it.
fn radial_scale(model: u32, ray: vec3<f32>, shape: vec2<f32>) -> f32 {
    let n = length(ray);
    let rho = length(ray.xy);
    let z = ray.z;
    switch model {
        case 0u: { // perspective: tan(phi) = rho / z
            if (z <= 0.0) { return -1.0; }
            return 1.0 / z;
        }
        case 1u: { // stereographic: tan(phi/2) = rho / (n + z) = (n - z) / rho
            if (z >= 0.0) { return 1.0 / (n + z); }
            if (rho == 0.0) { return -1.0; }
            return (n - z) / (rho * rho);
        }
        case 2u: { // equidistant: phi
            if (rho == 0.0) { return select(-1.0, 1.0 / n, z > 0.0); }
            return fs_atan2(rho, z) / rho;
        }
        case 3u: { // orthogonal: sin(phi) = rho / n, only z >= 0
            if (z < 0.0) { return -1.0; }
            return 1.0 / n;
        }
        case 5u: { // ucm: x* = X / (Z + xi n), domain Z > -xi n (xi <= 1), Z > -n/xi beyond
            let xi = shape.x;
            let inside = select(z > -n / xi, z > -xi * n, xi <= 1.0);
            let den = z + xi * n;
            if (!inside || !(den > 0.0)) { return -1.0; }
            return 1.0 / den;
        }
        case 6u: { // eucm: n = alpha sqrt(beta rho^2 + z^2) + (1 - alpha) z, domain z > -w sqrt(..)
            let alpha = shape.x;
            let re = sqrt(shape.y * rho * rho + z * z);
            let w = select((1.0 - alpha) / alpha, alpha / (1.0 - alpha), alpha <= 0.5);
            let den = alpha * re + (1.0 - alpha) * z;
            if (!(z > -w * re) || !(den > 0.0)) { return -1.0; }
            return 1.0 / den;
        }
        case 7u: { // ds: k = xi n + z, n = alpha sqrt(rho^2 + k^2) + (1 - alpha) k, domain z > -w2 n
            let xi = shape.x;
            let alpha = shape.y;
            let w1 = select((1.0 - alpha) / alpha, alpha / (1.0 - alpha), alpha <= 0.5);
            let w2 = (w1 + xi) / sqrt(2.0 * w1 * xi + xi * xi + 1.0);
            let k = xi * n + z;
            let den = alpha * sqrt(rho * rho + k * k) + (1.0 - alpha) * k;
            if (!(z > -w2 * n) || !(den > 0.0)) { return -1.0; }
            return 1.0 / den;
        }
        default: { // equisolid: sin(phi/2) = rho / sqrt(2n(n + z)) = sqrt((n - z) / 2n)
            if (z >= 0.0) { return 1.0 / sqrt(2.0 * n * (n + z)); }
            if (rho == 0.0) { return -1.0; }
            return sqrt((n - z) / (2.0 * n)) / rho;
        }
    }
}

// Real pixel of a camera ray (eq 3); vec3(u, v, 1) inside [0, w-1] x [0, h-1], else (-1, -1, 0).
fn project_real(cam: RealCamera, ray: vec3<f32>) -> vec3<f32> {
    let none = vec3<f32>(-1.0, -1.0, 0.0);
    let s = radial_scale(CAMERA_MODEL, ray, cam.shape);
    if (!(s >= 0.0) || ray.z < cam.cos_max_angle * length(ray)) { return none; }
    let x = s * ray.x;
    let y = s * ray.y;
    let r2 = x * x + y * y;
    let radial = 1.0 + r2 * (cam.k.x + r2 * (cam.k.y + r2 * (cam.k.z + r2 * cam.k4)));
    let xd = x * radial + 2.0 * cam.k.w * x * y + cam.p2 * (r2 + 2.0 * x * x);
    let yd = y * radial + cam.k.w * (r2 + 2.0 * y * y) + 2.0 * cam.p2 * x * y;
    let p = cam.c * vec2<f32>(xd, yd) + cam.h;
    let hi = vec2<f32>(f32(cam.width) - 1.0, f32(cam.height) - 1.0);
    if (!(p.x >= 0.0 && p.y >= 0.0 && p.x <= hi.x && p.y <= hi.y)) { return none; }
    return vec3<f32>(p, 1.0);
}
