// signal.wgsl — sums of sinusoids, twin of src/plant/signal.rs: the
// desired trajectory and the disturbances (model.md §2).

const MAX_HARMONICS: u32 = 4u;
// Signals: [bias_1, bias_2, then per joint j and harmonic h: amp, freq, phase].
const SIGNAL_LEN: u32 = 26u;

// Sines::eval on joint j: value and two time derivatives at a dual time.
struct SinesEval { v: Dual, d1: Dual, d2: Dual }

fn sines_eval(sig: array<real, SIGNAL_LEN>, j: u32, t: Dual) -> SinesEval {
    var v = d_const(sig[j]);
    var d1 = d_const(0.0);
    var d2 = d_const(0.0);
    // A constant trip count (unrolled by the compiler) with a branch on a
    // pipeline constant: lavapipe's loop limiter silently ends a dispatch
    // after 65535 loop iterations in total, inner loops included.
    for (var h = 0u; h < MAX_HARMONICS; h++) {
        if h < N_TRAJECTORY {
            let base = 2u + (j * MAX_HARMONICS + h) * 3u;
            let a = sig[base];
            let w = sig[base + 1u];
            let arg = d_add(d_mulc(t, w), d_const(sig[base + 2u]));
            let sc = d_sin_cos(arg);
            let s = sc.s;
            let c = sc.c;
            v = d_add(v, d_mulc(s, a));
            d1 = d_add(d1, d_mulc(c, a * w));
            d2 = d_sub(d2, d_mulc(s, a * w * w));
        }
    }
    return SinesEval(v, d1, d2);
}

// Sines::value on both joints at a plain time, the first n harmonics.
fn sines_value(sig: array<real, SIGNAL_LEN>, n: u32, t: real) -> vec2<real> {
    var out = vec2<real>(sig[0], sig[1]);
    for (var j = 0u; j < 2u; j++) {
        var v = sig[j];
        for (var h = 0u; h < MAX_HARMONICS; h++) {
            if h < n {
                let base = 2u + (j * MAX_HARMONICS + h) * 3u;
                v += sig[base] * r_sin(sig[base + 1u] * t + sig[base + 2u]);
            }
        }
        out[j] = v;
    }
    return out;
}

fn sines_value_dual(sig: array<real, SIGNAL_LEN>, n: u32, t: Dual) -> DV2 {
    var out = array<Dual, 2>();
    for (var j = 0u; j < 2u; j++) {
        var v = d_const(sig[j]);
        for (var h = 0u; h < MAX_HARMONICS; h++) {
            if h < n {
                let base = 2u + (j * MAX_HARMONICS + h) * 3u;
                v = d_add(v, d_mulc(d_sin(d_add(d_mulc(t, sig[base + 1u]), d_const(sig[base + 2u]))), sig[base]));
            }
        }
        out[j] = v;
    }
    return DV2(out[0], out[1]);
}
