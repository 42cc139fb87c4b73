// signal.wgsl — sums of sinusoids, twin of src/plant/signal.rs: the
// disturbances (model.md §2). The desired trajectory is evaluated by the host
// in f64, once per stage time for every arm (the step table, engine.wgsl).

const MAX_HARMONICS: u32 = 4u;
// Signals: [bias_1, bias_2, then per joint j and harmonic h: amp, freq, phase].
const SIGNAL_LEN: u32 = 26u;

// Sines::value on both joints at a plain time, the first n harmonics. A
// constant trip count (unrolled by the compiler) with a branch on a pipeline
// constant: lavapipe's loop limiter silently ends a dispatch after 65535 loop
// iterations in total, inner loops included.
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
