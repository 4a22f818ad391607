// Lower bounds of the sampling kernel on the device at hand (`fisheye-stereo bench`): the
// dispatch shape and output of remap_rgba_lut (one packed RGBA word per pixel, workgroups
// of 64×4) with less work per pixel, so the table shows what the rest of the kernel costs.

struct FloorParams {
    width: u32,
    height: u32,
    src_width: u32,
    src_height: u32,
}

@group(0) @binding(0) var<uniform> params: FloorParams;
@group(0) @binding(1) var src: texture_2d<f32>;
@group(0) @binding(2) var<storage, read_write> out_words: array<u32>;

// Only the store: what any kernel that writes the output costs.
@compute @workgroup_size(64, 4, 1)
fn floor_store(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= params.width || id.y >= params.height) { return; }
    out_words[id.y * params.width + id.x] = id.x ^ (id.y << 16u);
}

// Bilinear from four textureLoads at a source position computed from the pixel (a fixed
// 0.8 zoom: no look-up table read, no camera model), then the store.
@compute @workgroup_size(64, 4, 1)
fn floor_bilinear(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= params.width || id.y >= params.height) { return; }
    let hi = vec2<f32>(f32(params.src_width) - 2.0, f32(params.src_height) - 2.0);
    let p = min(vec2<f32>(id.xy) * 0.8 + 0.3, hi);
    let i0 = vec2<u32>(p);
    let f = p - floor(p);
    let a = textureLoad(src, i0, 0);
    let b = textureLoad(src, i0 + vec2<u32>(1u, 0u), 0);
    let c = textureLoad(src, i0 + vec2<u32>(0u, 1u), 0);
    let d = textureLoad(src, i0 + vec2<u32>(1u, 1u), 0);
    let top = a + (b - a) * f.x;
    let bottom = c + (d - c) * f.x;
    out_words[id.y * params.width + id.x] = pack4x8unorm(top + (bottom - top) * f.y);
}
