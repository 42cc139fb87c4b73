// The working precision of the kernel: f32. sin, cos, exp and tanh are the
// single-precision range reductions and polynomials of the CPU's f32 path
// (twin, same algorithm and constants: `soft_math::single` in
// src/numeric/soft_math.rs), so the f32 kernel and the f32 CPU reference run
// the same operations, and no adapter's builtin approximations enter the
// results. src/gpu/shader.rs puts it first in the kernel; a test there
// checks its constants against the Rust source.

alias real = f32;
// Bytes of one real (the step table's uniform window holds TABLE_BYTES of them).
const REAL_BYTES: u32 = 4u;

// Twin: sim::harmonics::anchor_period(f32::EPSILON).
const ANCHOR_PERIOD: u32 = 8u;

const TWO_OVER_PI: f32 = 6.3661977e-1;
const PIO2_1: f32 = 1.5703125;
const PIO2_2: f32 = 4.837512969970703125e-4;
const PIO2_3: f32 = 7.54978995489188216e-8;

const LN2_HI: f32 = 6.9314575195e-1;
const LN2_LO: f32 = 1.4286067653e-6;
const INV_LN2: f32 = 1.4426950216;
const EXP_LO: f32 = -103.97;
const EXP_HI: f32 = 88.72;

fn kernel_sin(x: f32) -> f32 {
    let z = x * x;
    return x + x * z * (-1.6666654611e-1 + z * (8.3321608736e-3 + z * -1.9515295891e-4));
}

fn kernel_cos(x: f32) -> f32 {
    let z = x * x;
    return 1.0 - 0.5 * z + z * z * (4.166664568298827e-2 + z * (-1.388731625493765e-3 + z * 2.443315711809948e-5));
}

// (sin x, cos x) from one reduction (twin: soft_sin_cos).
fn r_sin_cos(x: f32) -> vec2<f32> {
    let n = floor(x * TWO_OVER_PI + 0.5);
    let r = x - n * PIO2_1 - n * PIO2_2 - n * PIO2_3;
    let q = i32(n - 4.0 * floor(n * 0.25));
    let s = kernel_sin(r);
    let c = kernel_cos(r);
    return select(select(select(vec2<f32>(-c, s), vec2<f32>(-s, -c), q == 2), vec2<f32>(c, -s), q == 1), vec2<f32>(s, c), q == 0);
}

fn r_sin(x: f32) -> f32 { return r_sin_cos(x).x; }
fn r_cos(x: f32) -> f32 { return r_sin_cos(x).y; }

fn r_exp(x: f32) -> f32 {
    let xc = clamp(x, EXP_LO, EXP_HI);
    let k = floor(xc * INV_LN2 + 0.5);
    let hi = xc - k * LN2_HI;
    let lo = k * LN2_LO;
    let r = hi - lo;
    let z = r * r;
    let c = r - z * (1.6666625440e-1 + z * -2.7667332906e-3);
    let y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi);
    let ki = i32(k);
    let half = ki / 2;
    let v = ldexp(ldexp(y, half), ki - half);
    return select(v, 0.0, x < EXP_LO);
}

fn r_tanh(x: f32) -> f32 {
    let t = 1.0 - 2.0 / (r_exp(2.0 * abs(x)) + 1.0);
    return select(t, -t, x < 0.0);
}
