// Sampling kernel: bilinear interpolation by hand with textureLoad (no sampler, so every
// driver gives the same result), from the look-up table or with the map computed per
// pixel. Output rows are packed u32 (RGBA: one pixel, gray: four pixels) with a row
// stride of `stride` words, ready for a buffer-to-texture copy.

struct RemapParams {
    virt: VirtualCamera,
    real: RealCamera,
    stride: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: RemapParams;
@group(0) @binding(1) var src: texture_2d<f32>;
@group(0) @binding(2) var<storage, read> map_in: array<vec2<f32>>;
@group(0) @binding(3) var<storage, read_write> out_words: array<u32>;

// Branch-free (SIMD lanes stay together): clamp into the image, use the last cell at the
// right/bottom edge (weight 1 on its far side), and zero the result where p < 0.
fn bilinear(p: vec2<f32>) -> vec4<f32> {
    let hi = vec2<f32>(f32(params.real.width) - 1.0, f32(params.real.height) - 1.0);
    let q = clamp(p, vec2<f32>(0.0), hi);
    let p0 = min(floor(q), hi - 1.0);
    let f = q - p0;
    let i0 = vec2<u32>(p0);
    let a = textureLoad(src, i0, 0);
    let b = textureLoad(src, i0 + vec2<u32>(1u, 0u), 0);
    let c = textureLoad(src, i0 + vec2<u32>(0u, 1u), 0);
    let d = textureLoad(src, i0 + vec2<u32>(1u, 1u), 0);
    let top = a + (b - a) * f.x;
    let bottom = c + (d - c) * f.x;
    return select(vec4<f32>(0.0), top + (bottom - top) * f.y, p.x >= 0.0);
}

fn unorm8(v: f32) -> u32 {
    return u32(0.5 + 255.0 * clamp(v, 0.0, 1.0));
}

fn source_of(x: u32, y: u32, on_the_fly: bool) -> vec2<f32> {
    if (on_the_fly) {
        return virtual_to_real(params.virt, params.real, vec2<f32>(f32(x), f32(y)));
    }
    return map_in[y * params.virt.width + x];
}

fn remap_rgba(id: vec3<u32>, on_the_fly: bool) {
    if (id.x >= params.virt.width || id.y >= params.virt.height) { return; }
    out_words[id.y * params.stride + id.x] = pack4x8unorm(bilinear(source_of(id.x, id.y, on_the_fly)));
}

// Four horizontally adjacent gray pixels per invocation, one packed word.
fn remap_gray(id: vec3<u32>, on_the_fly: bool) {
    let x = id.x * 4u;
    if (x >= params.virt.width || id.y >= params.virt.height) { return; }
    var word = 0u;
    for (var i = 0u; i < 4u; i++) {
        if (x + i < params.virt.width) {
            word |= unorm8(bilinear(source_of(x + i, id.y, on_the_fly)).r) << (8u * i);
        }
    }
    out_words[id.y * params.stride + id.x] = word;
}

// One word per pixel in the matcher's input format (shaders/sgm.wgsl): the gray value in
// bits 0..7, bit 8 set where the pixel has no source, so rectify -> match stays on the device.
fn remap_gray_words(id: vec3<u32>, on_the_fly: bool) {
    if (id.x >= params.virt.width || id.y >= params.virt.height) { return; }
    let p = source_of(id.x, id.y, on_the_fly);
    out_words[id.y * params.stride + id.x] = select(unorm8(bilinear(p).r), 0x100u, !(p.x >= 0.0));
}

@compute @workgroup_size(64, 4, 1)
fn remap_rgba_lut(@builtin(global_invocation_id) id: vec3<u32>) { remap_rgba(id, false); }

@compute @workgroup_size(64, 4, 1)
fn remap_rgba_fly(@builtin(global_invocation_id) id: vec3<u32>) { remap_rgba(id, true); }

@compute @workgroup_size(64, 4, 1)
fn remap_gray_lut(@builtin(global_invocation_id) id: vec3<u32>) { remap_gray(id, false); }

@compute @workgroup_size(64, 4, 1)
fn remap_gray_fly(@builtin(global_invocation_id) id: vec3<u32>) { remap_gray(id, true); }

@compute @workgroup_size(64, 4, 1)
fn remap_gray_words_lut(@builtin(global_invocation_id) id: vec3<u32>) { remap_gray_words(id, false); }

@compute @workgroup_size(64, 4, 1)
fn remap_gray_words_fly(@builtin(global_invocation_id) id: vec3<u32>) { remap_gray_words(id, true); }
