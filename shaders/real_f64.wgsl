// The working precision of the kernel: f64. Vulkan's GLSL.std.450 defines
// sin, cos, tanh and exp only for 16/32-bit floats (lavapipe returns NaN for
// f64), so they are written here by range reduction and fdlibm's
// polynomials. CPU twin, same algorithm and constants:
// src/numeric/soft_math.rs (a test in src/gpu/shader.rs checks the constants).
// Only arithmetic, sqrt, floor, abs, select and ldexp are used on f64.

alias real = f64;
// Bytes of one real (the step table's uniform window holds TABLE_BYTES of them).
const REAL_BYTES: u32 = 8u;

// Twin: sim::harmonics::anchor_period(f64::EPSILON).
const ANCHOR_PERIOD: u32 = 64u;

const PIO2_1: f64 = 1.57079632673412561417e+00;
const PIO2_2: f64 = 6.07710050630396597660e-11;
const PIO2_3: f64 = 2.02226624871116645580e-21;
const PIO2_3T: f64 = 8.47842766036889956997e-32;
const TWO_OVER_PI: f64 = 6.36619772367581382433e-01;

const S1: f64 = -1.66666666666666324348e-01;
const S2: f64 = 8.33333333332248946124e-03;
const S3: f64 = -1.98412698298579493134e-04;
const S4: f64 = 2.75573137070700676789e-06;
const S5: f64 = -2.50507602534068634195e-08;
const S6: f64 = 1.58969099521155010221e-10;

const C1: f64 = 4.16666666666666019037e-02;
const C2: f64 = -1.38888888888741095749e-03;
const C3: f64 = 2.48015872894767294178e-05;
const C4: f64 = -2.75573143513906633035e-07;
const C5: f64 = 2.08757232129817482790e-09;
const C6: f64 = -1.13596475577881948265e-11;

const LN2_HI: f64 = 6.93147180369123816490e-01;
const LN2_LO: f64 = 1.90821492927058770002e-10;
const INV_LN2: f64 = 1.44269504088896338700e+00;
const P1: f64 = 1.66666666666666019037e-01;
const P2: f64 = -2.77777777770155933842e-03;
const P3: f64 = 6.61375632143793436117e-05;
const P4: f64 = -1.65339022054652515390e-06;
const P5: f64 = 4.13813679705723846039e-08;

fn kernel_sin(x: f64) -> f64 {
    let z = x * x;
    let r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    return x + x * z * (S1 + z * r);
}

fn kernel_cos(x: f64) -> f64 {
    let z = x * x;
    let r = z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6)))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    return w + (((1.0 - w) - hz) + z * r);
}

struct Reduced { r: f64, quadrant: i32 }

fn reduce_half_pi(x: f64) -> Reduced {
    let n = floor(x * TWO_OVER_PI + 0.5);
    let r = x - n * PIO2_1 - n * PIO2_2 - n * PIO2_3 - n * PIO2_3T;
    return Reduced(r, i32(n - 4.0 * floor(n * 0.25)));
}

fn r_sin(x: f64) -> f64 {
    let red = reduce_half_pi(x);
    let s = kernel_sin(red.r);
    let c = kernel_cos(red.r);
    return select(select(select(-c, -s, red.quadrant == 2), c, red.quadrant == 1), s, red.quadrant == 0);
}

fn r_cos(x: f64) -> f64 {
    let red = reduce_half_pi(x);
    let s = kernel_sin(red.r);
    let c = kernel_cos(red.r);
    return select(select(select(s, -c, red.quadrant == 2), -s, red.quadrant == 1), c, red.quadrant == 0);
}

// (sin x, cos x) from one reduction (twin: soft_sin_cos).
fn r_sin_cos(x: f64) -> vec2<f64> {
    let red = reduce_half_pi(x);
    let s = kernel_sin(red.r);
    let c = kernel_cos(red.r);
    let q = red.quadrant;
    return select(select(select(vec2<f64>(-c, s), vec2<f64>(-s, -c), q == 2), vec2<f64>(c, -s), q == 1), vec2<f64>(s, c), q == 0);
}

fn r_exp(x: f64) -> f64 {
    let xc = clamp(x, -745.2, 709.78);
    let k = floor(xc * INV_LN2 + 0.5);
    let hi = xc - k * LN2_HI;
    let lo = k * LN2_LO;
    let r = hi - lo;
    let z = r * r;
    let c = r - z * (P1 + z * (P2 + z * (P3 + z * (P4 + z * P5))));
    let y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi);
    let ki = i32(k);
    let half = ki / 2;
    let v = ldexp(ldexp(y, half), ki - half);
    return select(v, 0.0, x < -745.2);
}

fn r_tanh(x: f64) -> f64 {
    let t = 1.0 - 2.0 / (r_exp(2.0 * abs(x)) + 1.0);
    return select(t, -t, x < 0.0);
}
