"""Pinocchio's dynamics of URDF files, read by Pinocchio's own URDF parser,
for tests/chain_pinocchio.rs (the published and built-in arms through
`rled arm --json`).

Usage: python pinocchio_urdf.py CASES.json > RESULTS.json

CASES.json: {"cases": [{"urdf": path, "motors": path of the motor table
(TOML, one [[motor]] per joint in joint order), "q": [...], "qd": [...],
"qdd": [...]}, ...]}. Gravity is Pinocchio's default, (0, 0, -9.81).

Writes {"pinocchio": version, "results": [{"nv", "mass_matrix",
"coriolis_matrix", "gravity", "rnea"}, ...]} in case order: M from crba
(symmetrized from its upper triangle), C from computeCoriolisMatrix, G from
computeGeneralizedGravity and M qdd + C qd + G from rnea, with the armature
J_m N^2 of each joint's motor (rotor_inertia * gear_ratio^2) set as
Pinocchio's model.armature. Continuous joints take (cos q, sin q) in
Pinocchio's configuration vector.
"""

import tomllib

import numpy as np
import pinocchio as pin
from pinocchio_dynamics import run


def configuration(model, angles):
    q = []
    for joint, angle in zip(list(model.joints)[1:], angles):
        q.extend([np.cos(angle), np.sin(angle)] if joint.nq == 2 else [angle])
    return np.array(q)


def evaluate(case):
    model = pin.buildModelFromUrdf(case["urdf"])
    with open(case["motors"], "rb") as f:
        motors = tomllib.load(f)["motor"]
    if len(motors) != model.nv:
        raise SystemExit(f"{case['urdf']}: {model.nv} joints, {len(motors)} motors")
    model.armature = np.array([float(m["rotor_inertia"]) * float(m["gear_ratio"]) ** 2 for m in motors])
    data = model.createData()
    q = configuration(model, case["q"])
    qd, qdd = (np.array(case[key], dtype=float) for key in ("qd", "qdd"))
    upper = np.triu(pin.crba(model, data, q))
    return {
        "nv": model.nv,
        "mass_matrix": (upper + np.triu(upper, 1).T).tolist(),
        "coriolis_matrix": np.array(pin.computeCoriolisMatrix(model, data, q, qd)).tolist(),
        "gravity": np.array(pin.computeGeneralizedGravity(model, data, q)).tolist(),
        "rnea": np.array(pin.rnea(model, data, q, qd, qdd)).tolist(),
    }


if __name__ == "__main__":
    run(evaluate)
