// chain/joints.wgsl — vectors over the arm's N joints, twin of VecN
// (src/numeric/vector.rs) on its first n entries, plainly and on dual
// numbers. N is a constant the host writes before the kernel's first line
// (src/gpu/chain.rs): private arrays need a constant length in WGSL (an
// `override` sizes only workgroup arrays), so each joint count is a module
// of its own, its loops of constant trip count, which the driver unrolls.

alias jv = array<real, N>;
alias djv = array<Dual, N>;

fn jv_add(a: jv, b: jv) -> jv {
    var o: jv;
    for (var j = 0u; j < N; j++) { o[j] = a[j] + b[j]; }
    return o;
}

fn jv_sub(a: jv, b: jv) -> jv {
    var o: jv;
    for (var j = 0u; j < N; j++) { o[j] = a[j] - b[j]; }
    return o;
}

fn jv_mul(a: jv, b: jv) -> jv {
    var o: jv;
    for (var j = 0u; j < N; j++) { o[j] = a[j] * b[j]; }
    return o;
}

fn jv_scale(a: jv, s: real) -> jv {
    var o: jv;
    for (var j = 0u; j < N; j++) { o[j] = a[j] * s; }
    return o;
}

// a + d·h (twin: ErrorState::axpy's terms).
fn jv_axpy(a: jv, h: real, d: jv) -> jv {
    var o: jv;
    for (var j = 0u; j < N; j++) { o[j] = a[j] + d[j] * h; }
    return o;
}

fn jv_dot(a: jv, b: jv) -> real {
    var s = a[0] * b[0];
    for (var j = 1u; j < N; j++) { s = a[j] * b[j] + s; }
    return s;
}

fn jv_norm_squared(a: jv) -> real {
    return jv_dot(a, a);
}

fn jv_norm(a: jv) -> real {
    return sqrt(jv_norm_squared(a));
}

fn jv_abs_max(a: jv) -> real {
    var m = abs(a[0]);
    for (var j = 1u; j < N; j++) { m = max(m, abs(a[j])); }
    return m;
}

// The same on duals.
fn djv_of(re: jv, eps: jv) -> djv {
    var o: djv;
    for (var j = 0u; j < N; j++) { o[j] = Dual(re[j], eps[j]); }
    return o;
}

fn djv_re(a: djv) -> jv {
    var o: jv;
    for (var j = 0u; j < N; j++) { o[j] = a[j].re; }
    return o;
}

fn djv_eps(a: djv) -> jv {
    var o: jv;
    for (var j = 0u; j < N; j++) { o[j] = a[j].eps; }
    return o;
}

fn djv_add(a: djv, b: djv) -> djv {
    var o: djv;
    for (var j = 0u; j < N; j++) { o[j] = d_add(a[j], b[j]); }
    return o;
}

fn djv_sub(a: djv, b: djv) -> djv {
    var o: djv;
    for (var j = 0u; j < N; j++) { o[j] = d_sub(a[j], b[j]); }
    return o;
}

fn djv_scale(a: djv, s: Dual) -> djv {
    var o: djv;
    for (var j = 0u; j < N; j++) { o[j] = d_mul(a[j], s); }
    return o;
}

fn djv_scalec(a: djv, s: real) -> djv {
    var o: djv;
    for (var j = 0u; j < N; j++) { o[j] = d_mulc(a[j], s); }
    return o;
}

fn djv_norm_squared(a: djv) -> Dual {
    var s = d_mul(a[0], a[0]);
    for (var j = 1u; j < N; j++) { s = d_add(d_mul(a[j], a[j]), s); }
    return s;
}

fn djv_norm(a: djv) -> Dual {
    return d_norm_sqrt(djv_norm_squared(a));
}
