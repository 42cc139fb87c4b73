// probe_f64.wgsl — the f64 `real` library (real_f64.wgsl, put before this
// file by src/gpu/probe.rs) run alone on a list of inputs, with the
// builtin sin for comparison: the probe behind tests/gpu.rs's check that
// r_sin, r_cos, r_exp and r_tanh agree with src/numeric/soft_math.rs and
// that the adapter's f64 builtins return NaN (Vulkan defines none for f64).
// out[5i ..= 5i + 4] = r_sin, r_cos, r_exp, r_tanh, sin of xs[i].

@group(0) @binding(0) var<storage, read> xs: array<f64>;
@group(0) @binding(1) var<storage, read_write> out: array<f64>;

@compute @workgroup_size(64)
fn probe(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= arrayLength(&xs) { return; }
    let x = xs[i];
    out[5u * i] = r_sin(x);
    out[5u * i + 1u] = r_cos(x);
    out[5u * i + 2u] = r_exp(x);
    out[5u * i + 3u] = r_tanh(x);
    out[5u * i + 4u] = sin(x);
}
