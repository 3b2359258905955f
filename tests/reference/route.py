"""Measures the route issue 23 proposes: IPOPT (exact Hessians, through CasADi) on the banded
formulation with armcheck's smooth velocity rows (fixed fractions 1/4, 1/2, 3/4 of every
segment and the knots), on the benchmarks' generated paths at any number of points.

The path comes from `cargo run --release --example scale_path -- JOINTS POINTS 1 --no-limits`
(the bench generator's path, not loaded, so beyond armcheck's 200-point bound); its limits are
set here by the generator's rules (`benches/scale/mod.rs`): velocity, acceleration and jerk at
0.6 of a slow timing's maxima (0.5 s a point, 1 s at the ends), the torque at 0.85 of what
IPOPT's optimum under those kinematic limits needs, and at least 1.2 times gravity's hold at a
via point. Then the whole problem is solved from `peer_planner.start`.

usage: python route.py PATH.toml [--torque-samples=N]
prints one JSON object: points, variables, constraints, the kinematic solve's and the full
solve's IPOPT status, iterations, wall time, time per iteration and T.
"""

import json
import sys
import time

import casadi as ca
import numpy as np

import peer_planner
from peer_planner import build, load, start
from tight_family import maxima, torques

KINEMATIC_FRACTION = 0.6
TORQUE_FRACTION = 0.85
GRAVITY_MARGIN = 1.2


def solve(arm, points, limits, h_min):
    x, f, g, neq, nineq, lbx = build(arm, points, limits, h_min)
    x0 = start(arm, points, limits, h_min)
    ipopt = ca.nlpsol("ipopt", "ipopt", {"x": x, "f": f, "g": g},
                      {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-10,
                       "ipopt.constr_viol_tol": 1e-10, "ipopt.max_iter": 3000, "ipopt.sb": "yes"})
    t = time.perf_counter()
    r = ipopt(x0=x0, lbx=lbx, lbg=[0] * neq + [-1] * nineq, ubg=[0] * neq + [1] * nineq)
    wall = time.perf_counter() - t
    st = ipopt.stats()
    it = int(st["iter_count"])
    ns = points.shape[0] + 1
    return {
        "status": st["return_status"], "iterations": it, "time_s": wall,
        "time_per_iteration_s": wall / max(it, 1), "T": float(r["f"]),
        "variables": int(x.shape[0]), "constraints": neq + nineq,
    }, np.array(r["x"]).ravel()[:ns]


def main():
    for a in sys.argv[1:]:
        if a.startswith("--torque-samples="):
            peer_planner.TORQUE_SAMPLES = int(a.split("=", 1)[1])
    peer_planner.VELOCITY_FRACTIONS = (0.25, 0.5, 0.75)
    path = [a for a in sys.argv[1:] if not a.startswith("--")][0]
    arm, points, _, h_min = load(path)
    m = points.shape[0]
    h = np.full(m + 1, 0.5)
    h[0] = h[-1] = 1.0
    slow = maxima(arm, points, h)
    limits = {k: KINEMATIC_FRACTION * slow[k] for k in ("velocity", "acceleration", "jerk")}
    kinematic, h_kin = solve(arm, points, limits, h_min)
    needed = maxima(arm, points, h_kin)["torque"]
    hold = np.abs(torques(arm, points.T, np.zeros_like(points.T), np.zeros_like(points.T))).max(axis=1)
    limits["torque"] = np.maximum(TORQUE_FRACTION * needed, GRAVITY_MARGIN * hold)
    full, _ = solve(arm, points, limits, h_min)
    print(json.dumps({"scenario": path, "points": m, "kinematic": kinematic, "full": full}))


if __name__ == "__main__":
    main()
