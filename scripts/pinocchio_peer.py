"""Batched forward dynamics, rled beside Pinocchio, on this machine.

Usage: python scripts/pinocchio_peer.py [--rled target/release/rled]
       [--states 20000] [--threads 2] [--repeats 5]

Pinocchio (pip `pin`) loads the same URDF as rled's built-in 6-axis Puma
560 (arms/puma560.urdf), with the motors' armature J_m N^2 from
arms/puma560.motors.toml, and runs `abaInParallel` (and `rneaInParallel`)
on a batch of random states (q in [-pi, pi], qd in [-2, 2] rad/s, tau in
[-50, 50] N m), the median of `--repeats` runs. The same script then runs
`rled bench --forward-dynamics STATES` (q from the ABA and from the CRBA
with an LDL^T solve, on the CPU's f64 SIMD lanes, one thread and every
thread) and prints both, and their ratio, as Markdown for
docs/benchmarks.md. Both use `--threads` threads (rled: every core of the
machine when --threads is its core count).
"""

import argparse
import os
import re
import statistics
import subprocess
import sys
import time
import tomllib

import numpy as np
import pinocchio as pin

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def puma_model():
    model = pin.buildModelFromUrdf(os.path.join(REPO, "arms", "puma560.urdf"))
    with open(os.path.join(REPO, "arms", "puma560.motors.toml"), "rb") as f:
        motors = tomllib.load(f)["motor"]
    assert len(motors) == model.nv, f"{len(motors)} motors for {model.nv} joints"
    model.armature = np.array([m["rotor_inertia"] * m["gear_ratio"] ** 2 for m in motors])
    return model


def rate(run, count, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        times.append(time.perf_counter() - t0)
    median = statistics.median(times)
    return count / median, count / max(times), count / min(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rled", default=os.path.join(REPO, "target", "release", "rled"))
    parser.add_argument("--states", type=int, default=20000)
    parser.add_argument("--threads", type=int, default=os.cpu_count())
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    model = puma_model()
    rng = np.random.default_rng(7)
    shape = (model.nv, args.states)
    q = np.asfortranarray(rng.uniform(-np.pi, np.pi, shape))
    v = np.asfortranarray(rng.uniform(-2.0, 2.0, shape))
    tau = np.asfortranarray(rng.uniform(-50.0, 50.0, shape))
    a = np.asfortranarray(np.zeros(shape))
    pool = pin.ModelPool(model, args.threads)
    # Warm up, and check the batch against one state done alone.
    pin.abaInParallel(args.threads, pool, q, v, tau, a)
    data = model.createData()
    alone = pin.aba(model, data, q[:, 0], v[:, 0], tau[:, 0])
    assert np.allclose(alone, a[:, 0], rtol=1e-12, atol=1e-12), "abaInParallel disagrees with aba"
    aba = rate(lambda: pin.abaInParallel(args.threads, pool, q, v, tau, a), args.states, args.repeats)
    out = np.asfortranarray(np.zeros(shape))
    rnea = rate(lambda: pin.rneaInParallel(args.threads, pool, q, v, a, out), args.states, args.repeats)

    bench = subprocess.run(
        [args.rled, "bench", "--forward-dynamics", str(args.states), "--repeats", str(args.repeats)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    rows = {}
    for line in bench.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and (cells[0].startswith("ABA") or cells[0].startswith("CRBA")):
            rows[cells[0].split()[0]] = [float(re.match(r"[0-9.e+-]+", c).group(0)) for c in cells[1:]]
    if "ABA" not in rows:
        sys.exit(f"rled bench printed no ABA row:\n{bench}")

    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "unknown CPU")
    print(f"## Batched forward dynamics beside Pinocchio ({cpu}, {args.threads} threads, {args.states} states)\n")
    print(f"Pinocchio {pin.__version__} (pip `pin`), `scripts/pinocchio_peer.py`; rled `bench --forward-dynamics {args.states}`.\n")
    print("| what | q̈/s (or τ/s), median (min–max) |\n|---|---|")
    print(f"| Pinocchio `abaInParallel` | {aba[0]:.3e} ({aba[1]:.2e}–{aba[2]:.2e}) |")
    print(f"| Pinocchio `rneaInParallel` (τ/s) | {rnea[0]:.3e} ({rnea[1]:.2e}–{rnea[2]:.2e}) |")
    for name, values in rows.items():
        print(f"| rled {name}, {args.threads} threads | {values[1]:.3e} |")
    print(f"\nrled's ABA / Pinocchio's abaInParallel: {rows['ABA'][1] / aba[0]:.1f}×")
    if "CRBA" in rows:
        # rled's faster form against Pinocchio's only batched forward dynamics.
        print(f"rled's CRBA + LDLᵀ / Pinocchio's abaInParallel: {rows['CRBA'][1] / aba[0]:.1f}×")
    print(bench)


if __name__ == "__main__":
    main()
