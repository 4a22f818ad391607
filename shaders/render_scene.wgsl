// Forward fish-eye rendering of the stereo test scene (CPU twin: stereo::scene::Scene::render):
// for each pixel of a real camera, unproject (eq 3 inverted, distortion removed by Newton's
// method, Table 1 inverted in closed forms), trace the ray into the scene of boxes and
// spheres, shade with the solid texture; 2×2 sub-samples for the colour, the pixel centre
// for the distance.

struct Shape {
    // 0 sphere (a.xyz centre, a.w radius), 1 box seen from outside, 2 room seen from inside (a min, b max)
    kind: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
    a: vec4<f32>,
    b: vec4<f32>,
    colour: vec4<f32>,
}

struct RenderParams {
    cam: RealCamera,
    // camera axes in world coordinates (rows of the matrix cam_to_world), centre
    rot0: vec4<f32>,
    rot1: vec4<f32>,
    rot2: vec4<f32>,
    centre: vec4<f32>,
    n_shapes: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> rp: RenderParams;
@group(0) @binding(1) var<storage, read> shapes: array<Shape>;
@group(0) @binding(2) var<storage, read_write> colour_out: array<u32>;
@group(0) @binding(3) var<storage, read_write> depth_out: array<f32>;

// the ray with w = 1 inside the model's domain (the forward model images it), else w = 0
fn in_domain(ray: vec3<f32>) -> vec4<f32> {
    if (radial_scale(CAMERA_MODEL, ray, rp.cam.shape) < 0.0) { return vec4<f32>(0.0); }
    return vec4<f32>(ray, 1.0);
}

// unit ray of an ideal normalised point; w = 0 where the model has none
fn ray_of_ideal(p: vec2<f32>) -> vec4<f32> {
    let r2 = dot(p, p);
    switch CAMERA_MODEL {
        case 0u: { // perspective
            return vec4<f32>(normalize(vec3<f32>(p, 1.0)), 1.0);
        }
        case 1u: { // stereographic: r = tan(phi/2)
            let s = 1.0 / (1.0 + r2);
            return vec4<f32>(2.0 * p.x * s, 2.0 * p.y * s, (1.0 - r2) * s, 1.0);
        }
        case 2u: { // equidistant: r = phi < pi
            let r = sqrt(r2);
            if (r >= FS_PI) { return vec4<f32>(0.0); }
            if (r == 0.0) { return vec4<f32>(0.0, 0.0, 1.0, 1.0); }
            let sc = fs_sincos(r);
            return vec4<f32>(p * (sc.x / r), sc.y, 1.0);
        }
        case 3u: { // orthogonal: r = sin(phi) <= 1
            if (r2 > 1.0) { return vec4<f32>(0.0); }
            return vec4<f32>(p, sqrt(1.0 - r2), 1.0);
        }
        case 5u: { // ucm: eta = (xi + sqrt(1 + (1 - xi^2) r^2)) / (1 + r^2), ray (eta p, eta - xi)
            let xi = rp.cam.shape.x;
            let disc = 1.0 + (1.0 - xi * xi) * r2;
            if (disc < 0.0) { return vec4<f32>(0.0); }
            let eta = (xi + sqrt(disc)) / (1.0 + r2);
            return in_domain(vec3<f32>(eta * p, eta - xi));
        }
        case 6u: { // eucm: ray ~ (p, m_z)
            let alpha = rp.cam.shape.x;
            let beta = rp.cam.shape.y;
            let disc = 1.0 - (2.0 * alpha - 1.0) * beta * r2;
            if (disc < 0.0) { return vec4<f32>(0.0); }
            let mz = (1.0 - beta * alpha * alpha * r2) / (alpha * sqrt(disc) + 1.0 - alpha);
            return in_domain(normalize(vec3<f32>(p, mz)));
        }
        case 7u: { // ds: ray (s p, s m_z - xi)
            let xi = rp.cam.shape.x;
            let alpha = rp.cam.shape.y;
            let disc = 1.0 - (2.0 * alpha - 1.0) * r2;
            if (disc < 0.0) { return vec4<f32>(0.0); }
            let mz = (1.0 - alpha * alpha * r2) / (alpha * sqrt(disc) + 1.0 - alpha);
            let inner = mz * mz + (1.0 - xi * xi) * r2;
            if (inner < 0.0) { return vec4<f32>(0.0); }
            let sc = (mz * xi + sqrt(inner)) / (mz * mz + r2);
            return in_domain(vec3<f32>(sc * p, sc * mz - xi));
        }
        default: { // equisolid: r = sin(phi/2) < 1
            if (r2 >= 1.0) { return vec4<f32>(0.0); }
            return vec4<f32>(p * (2.0 * sqrt(1.0 - r2)), 1.0 - 2.0 * r2, 1.0);
        }
    }
}

// ideal point of a distorted normalised point by Newton's method; w = 0 when it fails
fn remove_distortion(d: vec2<f32>) -> vec3<f32> {
    let k1 = rp.cam.k.x;
    let k2 = rp.cam.k.y;
    let k3 = rp.cam.k.z;
    let k4 = rp.cam.k4;
    let p1 = rp.cam.k.w;
    let p2 = rp.cam.p2;
    var p = d;
    for (var i = 0; i < 20; i++) {
        let x = p.x;
        let y = p.y;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * (k3 + r2 * k4)));
        let dr = k1 + r2 * (2.0 * k2 + r2 * (3.0 * k3 + 4.0 * r2 * k4));
        let f = vec2<f32>(
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y) - d;
        let a = radial + 2.0 * x * x * dr + 2.0 * p1 * y + 6.0 * p2 * x;
        let b = 2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y;
        let c = radial + 2.0 * y * y * dr + 6.0 * p1 * y + 2.0 * p2 * x;
        let det = a * c - b * b;
        if (!(det > 0.0)) { return vec3<f32>(0.0); }
        p = p - vec2<f32>(c * f.x - b * f.y, a * f.y - b * f.x) / det;
    }
    return vec3<f32>(p, 1.0);
}

// world ray of a pixel; w = 0 without one
fn pixel_ray(px: vec2<f32>) -> vec4<f32> {
    let ideal = remove_distortion((px - rp.cam.h) / rp.cam.c);
    if (ideal.z == 0.0) { return vec4<f32>(0.0); }
    let r = ray_of_ideal(ideal.xy);
    // beyond the trusted field the distortion has folded: no ray (Camera::unproject)
    if (r.w == 0.0 || r.z < rp.cam.cos_max_angle) { return vec4<f32>(0.0); }
    // cam_to_world * ray, the matrix given by rows
    return vec4<f32>(dot(rp.rot0.xyz, r.xyz), dot(rp.rot1.xyz, r.xyz), dot(rp.rot2.xyz, r.xyz), 1.0);
}

fn box_hit(o: vec3<f32>, dir: vec3<f32>, lo: vec3<f32>, hi: vec3<f32>, inside: bool) -> f32 {
    let inv = 1.0 / dir;
    let t_a = (lo - o) * inv;
    let t_b = (hi - o) * inv;
    let t_lo = min(t_a, t_b);
    let t_hi = max(t_a, t_b);
    let t0 = max(max(t_lo.x, t_lo.y), t_lo.z);
    let t1 = min(min(t_hi.x, t_hi.y), t_hi.z);
    if (t0 > t1) { return -1.0; }
    return select(t0, t1, inside);
}

fn shape_hit(s: Shape, o: vec3<f32>, dir: vec3<f32>) -> f32 {
    if (s.kind == 0u) {
        let oc = o - s.a.xyz;
        let b = dot(oc, dir);
        let disc = b * b - (dot(oc, oc) - s.a.w * s.a.w);
        if (disc < 0.0) { return -1.0; }
        return -b - sqrt(disc);
    }
    return box_hit(o, dir, s.a.xyz, s.b.xyz, s.kind == 2u);
}

// the solid texture of stereo::scene::texture
fn texture(p: vec3<f32>) -> f32 {
    var dirs = array<vec3<f32>, 6>(
        vec3<f32>(0.8, 0.5, 0.33), vec3<f32>(-0.3, 0.9, 0.3), vec3<f32>(0.5, -0.2, 0.84),
        vec3<f32>(0.6, 0.6, -0.52), vec3<f32>(-0.7, 0.1, 0.7), vec3<f32>(0.1, -0.8, 0.59));
    var wavelengths = array<f32, 6>(35.0, 55.0, 80.0, 120.0, 190.0, 300.0);
    var s = 0.0;
    for (var k = 0u; k < 6u; k++) {
        let phase = dot(dirs[k], p) * (2.0 * FS_PI) / wavelengths[k] + f32(k);
        s += fs_sin(phase) * (1.0 + 0.25 * f32(k));
    }
    let cells = sign(fs_sin(p.x / 97.0) * fs_sin(p.y / 89.0) * fs_sin(p.z / 83.0));
    return clamp(0.5 + s / 14.0 + 0.12 * cells, 0.0, 1.0);
}

// (distance, r, g, b); distance < 0 without a hit
fn trace(o: vec3<f32>, dir: vec3<f32>) -> vec4<f32> {
    var best = -1.0;
    var colour = vec3<f32>(0.0);
    var plain = false;
    for (var i = 0u; i < rp.n_shapes; i++) {
        let t = shape_hit(shapes[i], o, dir);
        if (t > 1e-3 && (best < 0.0 || t < best)) {
            best = t;
            colour = shapes[i].colour.xyz;
            // colour.w: 1 for a plain (textureless) surface, stereo::scene::Scene::plain
            plain = shapes[i].colour.w > 0.5;
        }
    }
    if (best < 0.0) { return vec4<f32>(-1.0, 0.0, 0.0, 0.0); }
    var g = 130.0;
    if (!plain) {
        g = 30.0 + 200.0 * texture(o + dir * best);
    }
    return vec4<f32>(best, colour * g);
}

@compute @workgroup_size(64, 1, 1)
fn render_scene(@builtin(global_invocation_id) id: vec3<u32>) {
    let w = rp.cam.width;
    let n = w * rp.cam.height;
    if (id.x >= n) { return; }
    let px = vec2<f32>(f32(id.x % w), f32(id.x / w));
    let o = rp.centre.xyz;
    depth_out[id.x] = bitcast<f32>(0x7f800000u);
    colour_out[id.x] = 0u;
    let centre_ray = pixel_ray(px);
    if (centre_ray.w == 0.0) { return; }
    let hit = trace(o, centre_ray.xyz);
    if (hit.x > 0.0) { depth_out[id.x] = hit.x; }
    var sum = vec3<f32>(0.0);
    var count = 0.0;
    for (var s = 0u; s < 4u; s++) {
        let offset = vec2<f32>(select(-0.25, 0.25, (s & 1u) == 1u), select(-0.25, 0.25, s >= 2u));
        let r = pixel_ray(px + offset);
        if (r.w == 0.0) { continue; }
        let h = trace(o, r.xyz);
        if (h.x > 0.0) {
            sum += h.yzw;
            count += 1.0;
        }
    }
    if (count > 0.0) {
        let c = clamp(round(sum / count), vec3<f32>(0.0), vec3<f32>(255.0));
        colour_out[id.x] = u32(c.x) | (u32(c.y) << 8u) | (u32(c.z) << 16u) | (255u << 24u);
    }
}
