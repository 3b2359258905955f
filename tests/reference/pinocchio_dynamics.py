#!/usr/bin/env python3
"""Pinocchio against armcheck's dynamics, on states and values armcheck wrote.

Usage: pinocchio_dynamics.py CASES.json TOLERANCE

CASES.json: a list of {urdf, gravity, joints, tip_link, armature, states: [{q, qd, qdd, tau,
mass_matrix, tip}]} with armcheck's inverse dynamics, mass matrix and tip position at each state. Pinocchio
loads the same URDF (urdfdom's parser, its own RNEA and CRBA) and recomputes them. Prints the
largest relative differences per arm; exits 1 if any is above TOLERANCE.
"""
import json
import sys

import numpy as np
import pinocchio as pin

from urdf_arm import configuration


def main():
    cases = json.load(open(sys.argv[1]))
    tol = float(sys.argv[2])
    worst_all = 0.0
    for case in cases:
        model = pin.buildModelFromUrdf(case["urdf"])
        names = list(model.names)[1:]
        assert names == case["joints"], f"joint order: pinocchio {names}, armcheck {case['joints']}"
        model.gravity.linear = np.array(case["gravity"])
        # Each drive's reflected inertia: Pinocchio adds it to the RNEA's torques and the
        # CRBA's diagonal.
        model.armature = np.array(case.get("armature", np.zeros(model.nv)), dtype=float)
        data = model.createData()
        tip = model.getFrameId(case["tip_link"])
        worst = {"tau": 0.0, "M": 0.0, "tip": 0.0}
        for s in case["states"]:
            q = configuration(model, s["q"])
            v, a = np.array(s["qd"]), np.array(s["qdd"])
            tau = pin.rnea(model, data, q, v, a)
            m = pin.crba(model, data, q)
            m = np.triu(m) + np.triu(m, 1).T
            pin.framesForwardKinematics(model, data, q)
            p = data.oMf[tip].translation
            scale_tau = max(np.max(np.abs(tau)), 1e-300)
            worst["tau"] = max(worst["tau"], np.max(np.abs(tau - np.array(s["tau"]))) / scale_tau)
            worst["M"] = max(worst["M"], np.max(np.abs(m - np.array(s["mass_matrix"]))) / np.max(np.abs(m)))
            reach = max(np.linalg.norm(p), 1.0)
            worst["tip"] = max(worst["tip"], np.linalg.norm(p - np.array(s["tip"])) / reach)
        print(f"{case['urdf']}: {len(case['states'])} states, largest relative difference "
              f"tau {worst['tau']:.2e}, M {worst['M']:.2e}, tip {worst['tip']:.2e}")
        worst_all = max(worst_all, *worst.values())
    if not worst_all <= tol:
        print(f"FAIL: {worst_all:.3e} > {tol:.1e}")
        sys.exit(1)


if __name__ == "__main__":
    main()
