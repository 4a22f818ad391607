// Test kernel: evaluates the trig functions of trig.wgsl on a list of arguments, so that
// tests can compare them with f64 on the GPU. out[i] = (atan2(y, x), sin(x), cos(x), atan(x)).

@group(0) @binding(0) var<storage, read> args: array<vec2<f32>>;
@group(0) @binding(1) var<storage, read_write> results: array<vec4<f32>>;

@compute @workgroup_size(64, 1, 1)
fn trig_test(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= arrayLength(&args)) { return; }
    let a = args[id.x];
    results[id.x] = vec4<f32>(fs_atan2(a.y, a.x), fs_sin(a.x), fs_cos(a.x), fs_atan(a.x));
}
