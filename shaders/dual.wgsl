// dual.wgsl — forward-mode dual numbers re + eps·ε (ε² = 0), twin of
// src/numeric/dual.rs: evaluating u_L on them gives its exact time
// derivative u̇_L (model.md §4, eq. 38–40).

struct Dual { re: real, eps: real }
struct DV2 { x: Dual, y: Dual }

fn d_const(v: real) -> Dual { return Dual(v, 0.0); }
fn d_add(a: Dual, b: Dual) -> Dual { return Dual(a.re + b.re, a.eps + b.eps); }
fn d_sub(a: Dual, b: Dual) -> Dual { return Dual(a.re - b.re, a.eps - b.eps); }
fn d_neg(a: Dual) -> Dual { return Dual(-a.re, -a.eps); }
fn d_mul(a: Dual, b: Dual) -> Dual { return Dual(a.re * b.re, a.re * b.eps + a.eps * b.re); }
// A dual times a constant: the same bits as d_mul(a, d_const(c)).
fn d_mulc(a: Dual, c: real) -> Dual { return Dual(a.re * c, a.eps * c); }
fn d_div(a: Dual, b: Dual) -> Dual {
    let q = a.re / b.re;
    return Dual(q, (a.eps - q * b.eps) / b.re);
}
fn d_sin(a: Dual) -> Dual { return Dual(r_sin(a.re), r_cos(a.re) * a.eps); }
// twin: Dual::sin_cos
struct DSinCos { s: Dual, c: Dual }
fn d_sin_cos(a: Dual) -> DSinCos {
    let sc = r_sin_cos(a.re);
    return DSinCos(Dual(sc.x, sc.y * a.eps), Dual(sc.y, -sc.x * a.eps));
}
fn d_tanh(a: Dual) -> Dual {
    let t = r_tanh(a.re);
    return Dual(t, (1.0 - t * t) * a.eps);
}
// sqrt with derivative 0 at the origin (model.md §3).
fn d_norm_sqrt(a: Dual) -> Dual {
    let s = sqrt(a.re);
    let safe = select(1.0, s, s > 0.0);
    return Dual(s, select(0.0, a.eps / (safe + safe), s > 0.0));
}

fn dv(x: Dual, y: Dual) -> DV2 { return DV2(x, y); }
fn dv_const(v: vec2<real>) -> DV2 { return DV2(d_const(v.x), d_const(v.y)); }
fn dv_add(a: DV2, b: DV2) -> DV2 { return DV2(d_add(a.x, b.x), d_add(a.y, b.y)); }
fn dv_sub(a: DV2, b: DV2) -> DV2 { return DV2(d_sub(a.x, b.x), d_sub(a.y, b.y)); }
fn dv_scale(a: DV2, s: Dual) -> DV2 { return DV2(d_mul(a.x, s), d_mul(a.y, s)); }
fn dv_scalec(a: DV2, s: real) -> DV2 { return DV2(d_mulc(a.x, s), d_mulc(a.y, s)); }
fn dv_mulc(a: DV2, w: vec2<real>) -> DV2 { return DV2(d_mulc(a.x, w.x), d_mulc(a.y, w.y)); }
fn dv_divc(a: DV2, w: vec2<real>) -> DV2 { return DV2(d_div(a.x, d_const(w.x)), d_div(a.y, d_const(w.y))); }
fn dv_norm_squared(a: DV2) -> Dual { return d_add(d_mul(a.x, a.x), d_mul(a.y, a.y)); }
fn dv_norm(a: DV2) -> Dual { return d_norm_sqrt(dv_norm_squared(a)); }
fn dv_re(a: DV2) -> vec2<real> { return vec2<real>(a.x.re, a.y.re); }
fn dv_eps(a: DV2) -> vec2<real> { return vec2<real>(a.x.eps, a.y.eps); }
