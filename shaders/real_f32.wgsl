// The working precision of the kernel: f32, with the GPU's builtin
// transcendental functions. Prepended to rled.wgsl by src/gpu/shader.rs.
// CPU twin: `impl Real for f32` in src/scalar.rs.

alias real = f32;

fn r_sin(x: real) -> real { return sin(x); }
fn r_cos(x: real) -> real { return cos(x); }
fn r_sin_cos(x: real) -> vec2<real> { return vec2<real>(sin(x), cos(x)); }
fn r_tanh(x: real) -> real { return tanh(x); }
fn r_exp(x: real) -> real { return exp(x); }
