"""Pinocchio's torque along armcheck's plans against armcheck's proven torque bounds.

Usage: pinocchio_bounds.py CASES.json INSTANTS

CASES.json: a list of {name, urdf, gravity, joints, armature, intervals, polynomials, upper,
lower}: the plan's segment durations and, per segment and joint, its position polynomial in
the segment's fraction (6 coefficients, constant first), and armcheck's proven bounds on each
joint's max |torque| (upper) with the largest torque it found (lower). Pinocchio (its own URDF
parser and RNEA) evaluates the torque at INSTANTS uniformly spaced instants of each plan and at
its knots; every
bound must hold Pinocchio's largest |torque| (to rounding, BOUND_ROUNDING relative) and lie
within the stated gap (upper - lower) plus 1e-6 relative of it. Prints a line per plan; exits
1 if any bound fails.
"""
import json
import sys

import numpy as np
import pinocchio as pin

from urdf_arm import configuration

BOUND_ROUNDING = 1e-12  # relative: Pinocchio's and armcheck's roundings differ
GAP_REL = 1e-6  # relative: the bound's tolerance on top of its stated gap


def main():
    cases = json.load(open(sys.argv[1]))
    instants = int(sys.argv[2])
    failed = False
    for case in cases:
        model = pin.buildModelFromUrdf(case["urdf"])
        assert list(model.names)[1:] == case["joints"]
        model.gravity.linear = np.array(case["gravity"])
        model.armature = np.array(case["armature"], dtype=float)
        data = model.createData()
        h = np.array(case["intervals"])
        knots = np.concatenate([[0.0], np.cumsum(h)])
        poly = np.array(case["polynomials"])  # [segment][joint][coefficient]
        n = len(case["joints"])
        worst = np.zeros(n)
        # Uniform instants, and the knots: a torque maximum often sits on a knot, where the
        # jerk jumps and the torque has a corner that uniform sampling only brushes.
        for t in np.concatenate([np.linspace(0.0, knots[-1], instants), knots]):
            i = min(int(np.searchsorted(knots, t, side="right")) - 1, len(h) - 1)
            s = (t - knots[i]) / h[i]
            c = poly[i]
            powers = np.array([s ** k for k in range(6)])
            dpowers = np.array([k * s ** (k - 1) if k else 0.0 for k in range(6)])
            ddpowers = np.array([k * (k - 1) * s ** (k - 2) if k > 1 else 0.0 for k in range(6)])
            q = c @ powers
            v = (c @ dpowers) / h[i]
            a = (c @ ddpowers) / h[i] ** 2
            tau = pin.rnea(model, data, configuration(model, list(q)), v, a)
            worst = np.maximum(worst, np.abs(tau))
        upper, lower = np.array(case["upper"]), np.array(case["lower"])
        holds = np.all(upper >= worst * (1.0 - BOUND_ROUNDING))
        tight = np.all(upper - worst <= (upper - lower) + GAP_REL * upper + 1e-9)
        failed |= not (holds and tight)
        print(f"{case['name']}: Pinocchio's max |tau| {np.array2string(worst, precision=6)} "
              f"vs proven {np.array2string(upper, precision=6)}: "
              f"{'holds' if holds else 'BROKEN'}, {'within its gap' if tight else 'NOT TIGHT'}")
    sys.exit(1 if failed else 0)


main()
