"""Pinocchio's dynamics of the chains that tests/chain_pinocchio.rs writes.

Usage: python pinocchio_dynamics.py CASES.json > RESULTS.json

CASES.json: {"cases": [{"chain": {"links": [...], "gravity": [gx, gy, gz]},
"q": [...], "qd": [...], "qdd": [...], "tau": [...]}, ...]}, each link
{"rotation": 3x3 by rows, "translation": [x, y, z], "axis": [ax, ay, az],
"mass": m, "com": [cx, cy, cz], "inertia": 3x3 about the center of mass,
"armature": J_m N^2}, in rled's frames (src/plant/chain/mod.rs): joint i's
placement relative to joint i - 1 (the world for joint 0), then a turn by
q_i about the axis; the link's center of mass and inertia in that frame.

Writes {"results": [{"mass_matrix", "coriolis_matrix", "gravity", "rnea",
"aba", "kinetic_energy", "potential_energy"}, ...]} in case order: M from
crba (symmetrized from its upper triangle), C from computeCoriolisMatrix, G
from computeGeneralizedGravity, M qdd + C qd + G from rnea, the
acceleration under tau from aba, and the energies (the kinetic with the
armature).
"""

import json
import sys

import numpy as np
import pinocchio as pin


def build_model(chain):
    model = pin.Model()
    parent = 0
    for index, link in enumerate(chain["links"]):
        placement = pin.SE3(np.array(link["rotation"], dtype=float), np.array(link["translation"], dtype=float))
        joint = pin.JointModelRevoluteUnaligned(np.array(link["axis"], dtype=float))
        parent = model.addJoint(parent, joint, placement, f"joint{index}")
        inertia = pin.Inertia(float(link["mass"]), np.array(link["com"], dtype=float), np.array(link["inertia"], dtype=float))
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    model.armature = np.array([float(link["armature"]) for link in chain["links"]])
    model.gravity = pin.Motion(np.array(chain["gravity"], dtype=float), np.zeros(3))
    return model


def kinetic_energy(model, q, qd):
    """The links' kinetic energy from computeKineticEnergy, plus the
    armature's 1/2 sum a_i qd_i^2 added here: Pinocchio 4.1.0 leaves the
    armature out for JointModelRevoluteUnaligned (it keeps it for RX/RY/RZ)."""
    links_only = model.copy()
    links_only.armature = np.zeros(model.nv)
    links = float(pin.computeKineticEnergy(links_only, links_only.createData(), q, qd))
    return links + 0.5 * float(np.dot(model.armature, qd * qd))


def evaluate(case):
    model = build_model(case["chain"])
    data = model.createData()
    q, qd, qdd, tau = (np.array(case[key], dtype=float) for key in ("q", "qd", "qdd", "tau"))
    upper = np.triu(pin.crba(model, data, q))
    mass_matrix = upper + np.triu(upper, 1).T
    return {
        "mass_matrix": mass_matrix.tolist(),
        "coriolis_matrix": np.array(pin.computeCoriolisMatrix(model, data, q, qd)).tolist(),
        "gravity": np.array(pin.computeGeneralizedGravity(model, data, q)).tolist(),
        "rnea": np.array(pin.rnea(model, data, q, qd, qdd)).tolist(),
        "aba": np.array(pin.aba(model, data, q, qd, tau)).tolist(),
        "kinetic_energy": kinetic_energy(model, q, qd),
        "potential_energy": float(pin.computePotentialEnergy(model, data, q)),
    }


def run(evaluate_case):
    """Reads the cases of the file named by argv[1] and writes
    {"pinocchio": version, "results": [evaluate_case(case), ...]}."""
    with open(sys.argv[1], encoding="utf-8") as f:
        cases = json.load(f)["cases"]
    json.dump({"pinocchio": pin.__version__, "results": [evaluate_case(case) for case in cases]}, sys.stdout)


if __name__ == "__main__":
    run(evaluate)
