#!/usr/bin/env python3
"""An independent JAX peer of `rled sweep` for the scenario `mc_robust_box50`.

It re-implements, from docs/model.md alone, the robust controller's closed
loop (model.md §1, §2, §3, §5, §6, §8) and a subset of the per-arm statistics
(§9), as the field usually writes such a Monte Carlo: one arm as a pure
function, `lax.scan` over the fixed RK4 steps, `jax.vmap` over the arms and
`jax.jit` over the whole. The arms themselves (true parameters, disturbances,
initial errors) are not re-sampled: they are read from the per-arm input
columns of an Arrow file that rled wrote (docs/results.md), and the scenario
from the run record `rled.run` of the same file, so that both sides run the
same arms.

Two uses:

  --check   run rled on a few arms over a short horizon, run the peer on the
            same arms, print per statistic the largest relative difference;
            exit 1 if any exceeds 1e-6.
  --bench   throughput of the jitted+vmapped scan against `rled sweep` on the
            same arms and horizon, interleaved, median of repeats.

Neither flag: both. Requires jax (CPU is enough) and pyarrow:

  python scripts/jax_peer.py --rled target/release/rled            # check + bench
  python scripts/jax_peer.py --check --arms 8 --t-end 0.2
  python scripts/jax_peer.py --bench --bench-arms 100,1000 --bench-steps 2000

The peer is deliberately written independently of rled's code structure: it
integrates the physical state (q, q̇, I) with the textbook RK4, which is
mathematically the same scheme as rled's RK4 in error coordinates with the
stage shifts Δ of model.md §8 (rled's own statement), so the two agree to
rounding, not merely to discretization error.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib

import jax

jax.config.update("jax_enable_x64", True)  # float64 throughout, as rled's CPU reference

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow.ipc as ipc  # noqa: E402
from jax import lax  # noqa: E402

SCENARIO = "mc_robust_box50"
PARAM_NAMES = ["l1", "l2", "m1", "m2", "fd1", "fd2", "fs1", "fs2", "g", "L1", "L2", "R1", "R2", "K1", "K2"]

# The statistics the peer computes (names and definitions of docs/results.md,
# src/sim/stats.rs). The first five are the ones the brief requires; the
# rest come at no extra cost and are checked as well.
STATS = [
    "e_tail_max",
    "r_tail_max",
    "uE_abs_max",
    "ratio_L_max",
    "ratio_E_max",
    "edot_tail_max",
    "e_tail_rms",
    "I_abs_max",
    "tau_abs_max",
    "ratio_L_tail_max",
    "ratio_E_tail_max",
    "V_tail_max",
]
CHECK_TOLERANCE = 1e-6


# ---------------------------------------------------------------------------
# Scenario: the controller's constants (model.md §5), from the scenario text
# stored in the Arrow file's `rled.run`.
# ---------------------------------------------------------------------------


def controller_constants(scenario_text: str) -> dict:
    """Gains, ε's, ρ_E, k̲ and the `box` constants of ρ_L (model.md §5)."""
    sc = tomllib.loads(scenario_text)
    ctl = sc["controller"]
    if ctl.get("kind") != "robust":
        raise SystemExit("jax_peer: only the robust controller is implemented")
    rob = ctl["robust"]
    if rob.get("rho_l", {}).get("form", "box") != "box":
        raise SystemExit("jax_peer: only ρ_L form `box` is implemented")
    rho_e = rob["rho_e"]
    if rho_e.get("form", "poly") != "poly":
        raise SystemExit("jax_peer: only the polynomial ρ_E is implemented")

    # The design box: nominal × scale for every parameter, g included (the
    # box scales g, the sampling does not: src/scenario/validate.rs), then
    # per-parameter `ranges` overrides if any.
    nominal = sc["plant"]["nominal"]
    box = sc["design_box"]
    lo_s, hi_s = box.get("scale", [1.0, 1.0])
    lo = {n: nominal[n] * lo_s for n in PARAM_NAMES}
    hi = {n: nominal[n] * hi_s for n in PARAM_NAMES}
    for n, (a, b) in box.get("ranges", {}).items():
        lo[n], hi[n] = a, b

    # t̄_L: norm of the per-joint sums of the largest torque amplitudes the
    # sampling allows (harmonics × max |amp|; model.md §5, Scenario::torque_amplitude_bound).
    tq = sc["sampling"]["torque"]
    tl_joint = tq["harmonics"] * max(abs(tq["amp"][0]), abs(tq["amp"][1]))

    # m̄: largest eigenvalue of M at the upper bounds with c2 = 1 (model.md §5).
    m22 = hi["l2"] ** 2 * hi["m2"]
    m12 = m22 + hi["l1"] * hi["l2"] * hi["m2"]
    m11 = m22 + 2 * hi["l1"] * hi["l2"] * hi["m2"] + hi["l1"] ** 2 * (hi["m1"] + hi["m2"])
    half_tr, half_diff = 0.5 * (m11 + m22), 0.5 * (m11 - m22)
    m_bar = half_tr + math.sqrt(half_diff**2 + m12**2)
    # ḡ = ‖G(q = 0)‖ at the upper bounds (model.md §1, §5).
    g2 = hi["m2"] * hi["l2"] * hi["g"]
    g_bar = math.hypot(g2 + (hi["m1"] + hi["m2"]) * hi["l1"] * hi["g"], g2)

    zeta = rho_e["zeta"]
    traj = sc["trajectory"]
    return dict(
        alpha=ctl["alpha"],
        k_l=ctl["k_l"],
        k_e=ctl["k_e"],
        eps_l=rob["eps_l"],
        eps_e=rob["eps_e"],
        zeta_e=tuple(zeta),
        k_lower=min(lo["K1"], lo["K2"]),
        m_bar=m_bar,
        c_bar=math.sqrt(3.0) * hi["m2"] * hi["l1"] * hi["l2"],
        g_bar=g_bar,
        f_bar=max(hi["fd1"], hi["fd2"]),
        fs_bar=math.hypot(hi["fs1"], hi["fs2"]),
        tl_bar=math.hypot(tl_joint, tl_joint),
        inv_vs=1.0 / sc["plant"].get("v_s", 0.05),
        # q_d,i(t) = b_i + Σ_h a_ih sin(ω_ih t + φ_ih) (model.md §2)
        traj_bias=tuple(traj.get("bias", [0.0, 0.0])),
        traj=tuple(tuple((h["amp"], h["freq"], h.get("phase", 0.0)) for h in traj[j]) for j in ("joint1", "joint2")),
    )


def integration_grid(dt: float, t_end: float, t_tail: float) -> tuple[int, int]:
    """N = round(T/dt) steps; the tail starts at the smallest k with k·dt ≥ t_tail
    (model.md §8, src/sim/mod.rs Integration::new)."""
    steps = round(t_end / dt)
    k = math.floor(t_tail / dt)
    while k * dt < t_tail:
        k += 1
    while k > 0 and (k - 1) * dt >= t_tail:
        k -= 1
    return steps, min(k, steps)


# ---------------------------------------------------------------------------
# The model (one arm; vmapped over arms later)
# ---------------------------------------------------------------------------


@jax.custom_jvp
def norm(v):
    """Euclidean norm whose derivative at the origin is 0 (model.md §3)."""
    return jnp.sqrt(jnp.sum(v * v))


@norm.defjvp
def _norm_jvp(primals, tangents):
    (v,), (dv,) = primals, tangents
    n = norm(v)
    safe = jnp.where(n > 0, n, 1.0)
    return n, jnp.where(n > 0, jnp.sum(v * dv) / safe, 0.0)


def sines(harmonics, bias, t):
    """b + Σ_h a_h sin(ω_h t + φ_h) per joint (model.md §2); `harmonics` is a
    per-joint list of (amp, freq, phase) — arrays or Python floats."""
    out = []
    for j in range(2):
        v = bias[j]
        for a, w, ph in harmonics[j]:
            v = v + a * jnp.sin(w * t + ph)
        out.append(v)
    return jnp.stack(out)


def reference(c, t):
    """q_d, q̇_d, q̈_d at t, analytic (model.md §2)."""
    q = []
    qd = []
    qdd = []
    for j in range(2):
        v, d1, d2 = c["traj_bias"][j], 0.0, 0.0
        for a, w, ph in c["traj"][j]:
            s, co = jnp.sin(w * t + ph), jnp.cos(w * t + ph)
            v, d1, d2 = v + a * s, d1 + a * w * co, d2 - a * w * w * s
        q.append(v)
        qd.append(d1)
        qdd.append(d2)
    return jnp.stack(q), jnp.stack(qd), jnp.stack(qdd)


def mass_matrix(p, c2):
    """M(q), a function of cos q2 alone (model.md §1)."""
    m22 = p["m2"] * p["l2"] ** 2
    m12 = m22 + p["m2"] * p["l1"] * p["l2"] * c2
    m11 = m22 + 2 * p["m2"] * p["l1"] * p["l2"] * c2 + (p["m1"] + p["m2"]) * p["l1"] ** 2
    return m11, m12, m22


def link_terms(p, c, q, qdot):
    """M, Vm q-matrix, G, F at (q, q̇) (model.md §1)."""
    s1, c1 = jnp.sin(q[0]), jnp.cos(q[0])
    s2, c2 = jnp.sin(q[1]), jnp.cos(q[1])
    c12 = c1 * c2 - s1 * s2  # cos(q1 + q2)
    m = mass_matrix(p, c2)
    h = p["m2"] * p["l1"] * p["l2"] * s2
    vm = ((-h * qdot[1], -h * (qdot[0] + qdot[1])), (h * qdot[0], 0.0))
    g2 = p["m2"] * p["l2"] * p["g"] * c12
    grav = jnp.stack([g2 + (p["m1"] + p["m2"]) * p["l1"] * p["g"] * c1, g2])
    # F_i = fd_i q̇_i + fs_i tanh(q̇_i / v_s): the smoothed Coulomb term (zero
    # levels in this scenario, but kept for completeness).
    fric = jnp.stack(
        [
            p["fd1"] * qdot[0] + p["fs1"] * jnp.tanh(qdot[0] * c["inv_vs"]),
            p["fd2"] * qdot[1] + p["fs2"] * jnp.tanh(qdot[1] * c["inv_vs"]),
        ]
    )
    return m, vm, grav, fric


def mat_vec(m, v):
    (a11, a12), (a21, a22) = m
    return jnp.stack([a11 * v[0] + a12 * v[1], a21 * v[0] + a22 * v[1]])


def sym_vec(m, v):
    m11, m12, m22 = m
    return jnp.stack([m11 * v[0] + m12 * v[1], m12 * v[0] + m22 * v[1]])


def sym_solve(m, b):
    m11, m12, m22 = m
    inv_det = 1.0 / (m11 * m22 - m12 * m12)
    return jnp.stack([(m22 * b[0] - m12 * b[1]) * inv_det, (m11 * b[1] - m12 * b[0]) * inv_det])


def link_acceleration(p, c, q, qdot, current, t_l):
    """q̈ = M⁻¹(K I − Vm q̇ − G − F − T_L) (model.md §1, eq. 8)."""
    m, vm, grav, fric = link_terms(p, c, q, qdot)
    k = jnp.stack([p["K1"], p["K2"]])
    return sym_solve(m, k * current - mat_vec(vm, qdot) - grav - fric - t_l)


def disturbances(p, t):
    """T_L(t), T_E(t) of this arm (model.md §2)."""
    t_l = sines(p["tl"], (0.0, 0.0), t)
    t_e = sines(p["te"], (0.0, 0.0), t)
    return t_l, t_e


def u_l_of(c, t, e, edot):
    """u_L = (k_L r + v_L)/k̲, v_L = r ρ_L²/(‖r‖ρ_L + ε_L) (model.md §5, eq. 45–46),
    with ρ_L of the `box` form; returns (u_L, ρ_L). A function of (t, e, ė)
    only, so that jax.jvp along (1, ė, q̈_d − q̈) is its exact time derivative."""
    qd_d, qdot_d, qddot_d = reference(c, t)
    r = edot + c["alpha"] * e  # (15)
    qdot = qdot_d - edot  # q̇ = q̇_d − ė
    qdot_n = norm(qdot)
    rho_l = (
        c["m_bar"] * (norm(qddot_d) + c["alpha"] * norm(edot))
        + c["c_bar"] * qdot_n * norm(qdot_d + c["alpha"] * e)
        + c["g_bar"]
        + c["f_bar"] * qdot_n
        + c["fs_bar"]
        + c["tl_bar"]
    )
    v_l = r * (rho_l * rho_l / (norm(r) * rho_l + c["eps_l"]))
    return (c["k_l"] * r + v_l) / c["k_lower"], rho_l


def rho_e_of(c, e, edot, eta):
    """ρ_E = ζE0 + ζE1‖z‖ + ζE2‖z‖², z = (e, ė, η) (model.md §5)."""
    z0, z1, z2 = c["zeta_e"]
    s = norm(jnp.concatenate([e, edot, eta]))
    return z0 + z1 * s + z2 * s * s


def u_e_of(c, t, e, edot, current):
    """u_E = k_E η + η ρ_E²/(‖η‖ρ_E + ε_E), η = u_L − I (model.md §3, §5)."""
    u_l, rho_l = u_l_of(c, t, e, edot)
    eta = u_l - current
    rho_e = rho_e_of(c, e, edot, eta)
    u_e = c["k_e"] * eta + eta * (rho_e * rho_e / (norm(eta) * rho_e + c["eps_e"]))
    return u_e, u_l, eta, rho_l, rho_e


def plant_derivative(p, c, t, x):
    """d/dt of the physical state x = (q, q̇, I) under the robust law (model.md §1, §5)."""
    q, qdot, current = x[0:2], x[2:4], x[4:6]
    qd_d, qdot_d, _ = reference(c, t)
    e, edot = qd_d - q, qdot_d - qdot
    t_l, t_e = disturbances(p, t)
    u_e = u_e_of(c, t, e, edot, current)[0]
    qddot = link_acceleration(p, c, q, qdot, current, t_l)
    ldi = u_e - jnp.stack([p["R1"], p["R2"]]) * current - jnp.stack([p["K1"], p["K2"]]) * qdot - t_e
    return jnp.concatenate([qdot, qddot, ldi / jnp.stack([p["L1"], p["L2"]])])


def monitor(p, c, t, x):
    """The per-step-end quantities of model.md §6 and §9 at (t, x)."""
    q, qdot, current = x[0:2], x[2:4], x[4:6]
    qd_d, qdot_d, qddot_d = reference(c, t)
    e, edot = qd_d - q, qdot_d - qdot
    r = edot + c["alpha"] * e
    t_l, t_e = disturbances(p, t)
    qddot = link_acceleration(p, c, q, qdot, current, t_l)  # the true q̈
    # u̇_L: exact derivative of the implemented u_L along the true motion,
    # tangent (ṫ, ė', ë') = (1, ė, q̈_d − q̈) (model.md §6), by forward mode.
    (u_l, rho_l), (u_l_rate, _) = jax.jvp(
        lambda tt, ee, eed: u_l_of(c, tt, ee, eed), (t, e, edot), (jnp.ones_like(t), edot, qddot_d - qddot)
    )
    eta = u_l - current
    rho_e = rho_e_of(c, e, edot, eta)
    u_e = c["k_e"] * eta + eta * (rho_e * rho_e / (norm(eta) * rho_e + c["eps_e"]))
    m, vm, grav, fric = link_terms(p, c, q, qdot)
    kk = jnp.stack([p["K1"], p["K2"]])
    ll = jnp.stack([p["L1"], p["L2"]])
    # w_L (17) and w_E (22) with the true parameters.
    w_l = sym_vec(m, qddot_d + c["alpha"] * edot) + mat_vec(vm, qdot_d + c["alpha"] * e) + grav + fric + t_l
    w_e = ll * u_l_rate + jnp.stack([p["R1"], p["R2"]]) * current + kk * qdot + t_e + kk * r
    # V = ½ rᵀ M r + ½ ηᵀ L η (31), for V_tail_max.
    lyap = 0.5 * jnp.dot(r, sym_vec(m, r)) + 0.5 * jnp.dot(eta, ll * eta)
    # The state derivative here, the next RK4 step's first stage k1 (model.md
    # §8: rled takes k1 from the monitoring, which already has the true q̈).
    ldi = u_e - jnp.stack([p["R1"], p["R2"]]) * current - kk * qdot - t_e
    deriv = jnp.concatenate([qdot, qddot, ldi / ll])
    # Norms and ratios as squares (model.md §9), rooted once at the end.
    return dict(
        e2=jnp.sum(e * e),
        edot2=jnp.sum(edot * edot),
        r2=jnp.sum(r * r),
        uE=jnp.max(jnp.abs(u_e)),
        I=jnp.max(jnp.abs(current)),
        tau=jnp.max(jnp.abs(kk * current)),
        ratioL2=jnp.sum(w_l * w_l) / (rho_l * rho_l),
        ratioE2=jnp.sum(w_e * w_e) / (rho_e * rho_e),
        V=lyap,
        err=jnp.concatenate([e, edot, current]),  # for the divergence test of §8
        deriv=deriv,
    )


def simulate_arm(p, c, dt, steps, tail_start, divergence_limit):
    """One arm over steps N: RK4 (model.md §8), statistics at k = 0 … N (§9)."""
    # Initial state (model.md §8): e(0) = e0, ė(0) = ė0, I(0) = u_L(0).
    t0 = jnp.asarray(0.0)
    qd_d, qdot_d, _ = reference(c, t0)
    e0, edot0 = p["e0"], p["ed0"]
    u_l0 = u_l_of(c, t0, e0, edot0)[0]
    x0 = jnp.concatenate([qd_d - e0, qdot_d - edot0, u_l0])

    neg = -jnp.inf
    acc0 = dict(
        tail_e2=neg, tail_edot2=neg, tail_r2=neg, tail_e2_sum=jnp.asarray(0.0), uE=neg, I=neg, tau=neg,
        ratioL2=neg, ratioE2=neg, tail_ratioL2=neg, tail_ratioE2=neg, tail_V=neg, diverged=jnp.asarray(False),
    )

    def fold(acc, k, obs):
        tail = k >= tail_start  # t_k ≥ t_tail (§8)
        tmax = lambda a, v: jnp.where(tail, jnp.maximum(a, v), a)  # noqa: E731
        bad = ~jnp.all(jnp.abs(obs["err"]) < divergence_limit)  # also true for NaN
        return dict(
            tail_e2=tmax(acc["tail_e2"], obs["e2"]),
            tail_edot2=tmax(acc["tail_edot2"], obs["edot2"]),
            tail_r2=tmax(acc["tail_r2"], obs["r2"]),
            tail_e2_sum=acc["tail_e2_sum"] + jnp.where(tail, obs["e2"], 0.0),
            uE=jnp.maximum(acc["uE"], obs["uE"]),
            I=jnp.maximum(acc["I"], obs["I"]),
            tau=jnp.maximum(acc["tau"], obs["tau"]),
            ratioL2=jnp.maximum(acc["ratioL2"], obs["ratioL2"]),
            ratioE2=jnp.maximum(acc["ratioE2"], obs["ratioE2"]),
            tail_ratioL2=tmax(acc["tail_ratioL2"], obs["ratioL2"]),
            tail_ratioE2=tmax(acc["tail_ratioE2"], obs["ratioE2"]),
            tail_V=tmax(acc["tail_V"], obs["V"]),
            diverged=acc["diverged"] | bad,
        )

    def f(t, x):
        return plant_derivative(p, c, t, x)

    def step(carry, k):
        x, comp, acc = carry
        # Stage times as rled forms them (src/sim/mod.rs stage_times): the
        # start is the previous step's end (k−1)·dt + dt, the stages at
        # k·dt + dt/2 and k·dt + dt; t_k from the integer index (§8).
        kf = k.astype(jnp.float64)
        t_start = jnp.where(k == 0, 0.0, (kf - 1.0) * dt + dt)
        t_mid = kf * dt + 0.5 * dt
        t_end = kf * dt + dt
        obs = monitor(p, c, t_start, x)  # step end k (= start of step k)
        acc = fold(acc, k, obs)
        # Classical RK4 on the physical state (§8); k1 = f(t_k, x_k) is the
        # monitoring's, bit for bit plant_derivative(p, c, t_start, x).
        k1 = obs["deriv"]
        k2 = f(t_mid, x + (0.5 * dt) * k1)
        k3 = f(t_mid, x + (0.5 * dt) * k2)
        k4 = f(t_end, x + dt * k3)
        incr = (k1 + 2.0 * k2 + 2.0 * k3 + k4) * (dt / 6.0)
        # Kahan-compensated update (§8): q ~ 1 rad, increments ~ dt/T of it.
        y = incr - comp
        x_new = x + y
        comp = (x_new - x) - y
        return (x_new, comp, acc), None

    (x_n, _, acc), _ = lax.scan(step, (x0, jnp.zeros(6), acc0), jnp.arange(steps, dtype=jnp.int64))
    # The last step end k = N, at (N−1)·dt + dt.
    acc = fold(acc, jnp.asarray(steps), monitor(p, c, jnp.asarray((steps - 1) * dt + dt), x_n))

    n_tail = steps + 1 - tail_start
    out = dict(
        e_tail_max=jnp.sqrt(acc["tail_e2"]),
        r_tail_max=jnp.sqrt(acc["tail_r2"]),
        uE_abs_max=acc["uE"],
        ratio_L_max=jnp.sqrt(acc["ratioL2"]),
        ratio_E_max=jnp.sqrt(acc["ratioE2"]),
        edot_tail_max=jnp.sqrt(acc["tail_edot2"]),
        e_tail_rms=jnp.sqrt(acc["tail_e2_sum"] / max(n_tail, 1)),
        I_abs_max=acc["I"],
        tau_abs_max=acc["tau"],
        ratio_L_tail_max=jnp.sqrt(acc["tail_ratioL2"]),
        ratio_E_tail_max=jnp.sqrt(acc["tail_ratioE2"]),
        V_tail_max=acc["tail_V"],
    )
    # A diverged arm's statistics are null (§8): NaN here.
    return {kk: jnp.where(acc["diverged"], jnp.nan, v) for kk, v in out.items()}


# ---------------------------------------------------------------------------
# The arms, from rled's Arrow file
# ---------------------------------------------------------------------------


def read_arms(path: str):
    """(per-arm parameter pytree of arrays, controller constants, run record, rled's table)."""
    f = ipc.open_file(path)
    table = f.read_all()
    run = json.loads(table.schema.metadata[b"rled.run"])
    if run["controller"] != "robust" or run["precision"] != "f64":
        raise SystemExit(f"jax_peer: expected a robust f64 sweep, got {run['controller']} {run['precision']}")
    col = lambda name: jnp.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=jnp.float64)  # noqa: E731
    names = table.column_names

    def harmonics(prefix, j):
        hs, h = [], 0
        while f"{prefix}{j}_amp{h}" in names:
            hs.append((col(f"{prefix}{j}_amp{h}"), col(f"{prefix}{j}_freq{h}"), col(f"{prefix}{j}_phase{h}")))
            h += 1
        return hs

    arms = {n: col(f"p_{n}") for n in PARAM_NAMES}
    arms["tl"] = [harmonics("tl", 1), harmonics("tl", 2)]
    arms["te"] = [harmonics("te", 1), harmonics("te", 2)]
    arms["e0"] = jnp.stack([col("e0_1"), col("e0_2")], axis=-1)
    arms["ed0"] = jnp.stack([col("ed0_1"), col("ed0_2")], axis=-1)
    return arms, controller_constants(run["scenario_text"]), run, table, f.metadata


def make_sweep(c, dt, steps, tail_start, divergence_limit):
    """jit(vmap(simulate_arm)) over the arms' pytree."""
    return jax.jit(jax.vmap(lambda p: simulate_arm(p, c, dt, steps, tail_start, divergence_limit)))


def run_rled(rled, arms, t_end, out, threads=None):
    """`rled sweep` of the scenario; returns (process wall time [s], rled's own elapsed_s)."""
    cmd = [rled, "sweep", SCENARIO, "--arms", str(arms), "--t-end", repr(t_end), "--check-dt", "0", "--out", out, "--force"]
    if threads:
        cmd += ["--threads", str(threads)]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    elapsed = float(ipc.open_file(out).metadata[b"rled.elapsed_s"])
    return wall, elapsed


def peer_from_file(path):
    arms, c, run, table, _ = read_arms(path)
    steps, tail_start = integration_grid(run["dt"], run["t_end"], run["t_tail"])
    sweep = make_sweep(c, run["dt"], steps, tail_start, run["divergence_limit"])
    return sweep, arms, steps, table


# ---------------------------------------------------------------------------
# --check
# ---------------------------------------------------------------------------


def check(rled, n_arms, t_end, workdir) -> bool:
    path = os.path.join(workdir, "check.arrow")
    run_rled(rled, n_arms, t_end, path)
    sweep, arms, steps, table = peer_from_file(path)
    peer = {k: np.asarray(v) for k, v in jax.block_until_ready(sweep(arms)).items()}
    ok = np.asarray([s == "ok" for s in table.column("status").to_pylist()])
    print(f"check: {n_arms} arms of {SCENARIO}, T = {t_end} s ({steps} RK4 steps), {ok.sum()} ok in rled")
    print(f"  {'statistic':<18} {'max rel. diff':>14}  {'rled (arm 0)':>22}  {'peer (arm 0)':>22}")
    worst = 0.0
    for name in STATS:
        ref = np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=float)
        mine = peer[name]
        both = ok & np.isfinite(ref)
        if not np.array_equal(np.isfinite(mine), ok):
            print(f"  {name}: divergence differs (peer finite {np.isfinite(mine)}, rled ok {ok})")
            worst = math.inf
            continue
        rel = np.abs(mine[both] - ref[both]) / np.maximum(np.abs(ref[both]), np.finfo(float).tiny)
        r = float(rel.max()) if rel.size else 0.0
        worst = max(worst, r)
        flag = "" if r <= CHECK_TOLERANCE else "   <-- above 1e-6"
        print(f"  {name:<18} {r:>14.3e}  {ref[0]:>22.15e}  {mine[0]:>22.15e}{flag}")
    passed = worst <= CHECK_TOLERANCE
    print(f"check {'PASSED' if passed else 'FAILED'}: largest relative difference {worst:.3e} (tolerance {CHECK_TOLERANCE:g})")
    return passed


# ---------------------------------------------------------------------------
# --bench
# ---------------------------------------------------------------------------


def bench(rled, arm_counts, n_steps, reps, workdir):
    dt = 2.5e-5  # the scenario's (checked against the file below)
    t_end = n_steps * dt
    print(f"bench: T = {t_end:g} s = {n_steps} steps of dt = {dt:g} s; median of {reps} runs, rled and JAX interleaved")
    rows = []
    for n in arm_counts:
        path = os.path.join(workdir, f"bench-{n}.arrow")
        run_rled(rled, n, t_end, path, threads=2)  # warm-up, and the arms the peer runs
        sweep, arms, steps, _ = peer_from_file(path)
        assert steps == n_steps, (steps, n_steps)
        t0 = time.perf_counter()
        jax.block_until_ready(sweep(arms))  # compile + first run, not timed
        compile_s = time.perf_counter() - t0
        rled_wall, rled_el, jax_s, jax_cpu, rled_cpu = [], [], [], [], []
        for _ in range(reps):
            c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            w, e = run_rled(rled, n, t_end, path, threads=2)
            c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            rled_wall.append(w)
            rled_el.append(e)
            rled_cpu.append((c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime) / w)
            t0, p0 = time.perf_counter(), time.process_time()
            jax.block_until_ready(sweep(arms))
            jax_s.append(time.perf_counter() - t0)
            jax_cpu.append((time.process_time() - p0) / jax_s[-1])
        arm_steps = n * n_steps
        rj, rw, re_ = (statistics.median(v) for v in (jax_s, rled_wall, rled_el))
        rows.append((n, arm_steps / rj, arm_steps / re_, arm_steps / rw, compile_s, statistics.median(jax_cpu), statistics.median(rled_cpu)))
    print(f"  {'arms':>5} {'JAX arm-steps/s':>16} {'rled arm-steps/s':>17} {'(process wall)':>15} {'rled/JAX':>9} {'JAX compile':>12} {'cores busy JAX/rled':>20}")
    for n, j, r, rw, comp, cj, cr in rows:
        print(f"  {n:>5} {j:>16.3e} {r:>17.3e} {rw:>15.3e} {r / j:>9.1f} {comp:>10.1f} s {cj:>10.2f} / {cr:.2f}")
    print("  (rled: its own rled.elapsed_s, --threads 2; '(process wall)': around the whole `rled sweep` process, startup and")
    print("   file write included; cores busy: CPU time / wall time of the timed runs, medians)")
    return rows


def cpu_model():
    try:
        with open("/proc/cpuinfo") as fh:
            models = [ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")]
        return f"{models[0]} ({len(models)} logical CPUs)" if models else "unknown"
    except OSError:
        return "unknown"


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="cross-check against rled (default: check and bench)")
    ap.add_argument("--bench", action="store_true", help="throughput against rled (default: check and bench)")
    ap.add_argument("--arms", type=int, default=8, help="arms of the check (default 8)")
    ap.add_argument("--t-end", type=float, default=0.2, help="horizon of the check [s] (default 0.2)")
    ap.add_argument("--bench-arms", default="100,1000", help="arm counts of the bench (default 100,1000)")
    ap.add_argument("--bench-steps", type=int, default=2000, help="RK4 steps of the bench (default 2000)")
    ap.add_argument("--reps", type=int, default=3, help="timed repeats of the bench (median; default 3)")
    ap.add_argument("--rled", default=os.environ.get("RLED", os.path.join(here, "..", "target", "release", "rled")),
                    help="the rled binary (default $RLED or target/release/rled)")
    args = ap.parse_args()
    do_check = args.check or not args.bench
    do_bench = args.bench or not args.check

    print(f"jax {jax.__version__} ({jax.default_backend()}), float64; CPU: {cpu_model()}")
    with tempfile.TemporaryDirectory(prefix="jax_peer-") as workdir:
        passed = check(args.rled, args.arms, args.t_end, workdir) if do_check else True
        if do_bench:
            bench(args.rled, [int(a) for a in args.bench_arms.split(",")], args.bench_steps, args.reps, workdir)
    sys.exit(0 if passed else 1)


if __name__ == "__main__":
    main()
