// Map kernel: the look-up table of one camera, one vec2 (real pixel) per virtual pixel.

struct MapParams {
    virt: VirtualCamera,
    real: RealCamera,
}

@group(0) @binding(0) var<uniform> params: MapParams;
@group(0) @binding(1) var<storage, read_write> map_out: array<vec2<f32>>;

@compute @workgroup_size(64, 4, 1)
fn rectify_map(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= params.virt.width || id.y >= params.virt.height) { return; }
    let px = vec2<f32>(f32(id.x), f32(id.y));
    map_out[id.y * params.virt.width + id.x] = virtual_to_real(params.virt, params.real, px);
}
