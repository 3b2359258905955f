"""Measures one smooth exact formulation of the velocity bound for issue 23 (design note:
`docs/design-planning-at-scale.md`): IPOPT on the banded formulation with "the velocity is
within its limit over the whole segment" written through the Bernstein coefficients b0, b1, b2
of each segment's quadratic velocity and one slack w per segment, joint and side
(`b1 - w <= V`, `w^2 <= (V - b0)(V - b2)`, `w >= 0`: exact, and polynomial), against armcheck's
fixed fractions 1/4, 1/2, 3/4 (a relaxation). Not run by the tests.

usage: python lifted_route.py PATH.toml [--no-torque]
(PATH.toml from `cargo run --release --example scale_path -- JOINTS POINTS 1 --no-limits`; the
limits are set as in route.py.) Prints one JSON line per formulation: IPOPT's status,
iterations, time, T and the sampled largest velocity over its limit."""
import json, sys, time
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
import casadi as ca
import numpy as np
import peer_planner
from peer_planner import load, start, torques_ca
from tight_family import maxima, torques

def build(arm, points, limits, h_min, lifted):
    m, nj = points.shape
    ns = m + 1; nk = ns + 1
    h = ca.SX.sym("h", ns)
    mk_free = [ca.SX.sym(f"M{j}", nk - 2) for j in range(nj)]
    qv = [ca.SX.sym(f"qv{j}", 2) for j in range(nj)]
    w = ca.SX.sym("w", ns * nj * 2) if lifted else ca.SX.sym("w", 0)
    x = ca.vertcat(h, *mk_free, *qv, w)
    g, lb, ub = [], [], []
    def row(e, lo, hi):
        g.append(e); lb.append(lo); ub.append(hi)
    knots = []
    for j in range(nj):
        mk = [0] + [mk_free[j][k] for k in range(nk - 2)] + [0]
        q = [points[0, j], qv[j][0]] + [points[k, j] for k in range(1, m - 1)] + [qv[j][1], points[-1, j]]
        knots.append((q, mk))
        for k in range(1, nk - 1):
            hl, hr = h[k - 1], h[k]
            row(hl * mk[k - 1] + 2 * (hl + hr) * mk[k] + hr * mk[k + 1]
                - 6 * ((q[k + 1] - q[k]) / hr - (q[k] - q[k - 1]) / hl), 0, 0)
        row(q[1] - q[0] - h[0] ** 2 * mk[1] / 6, 0, 0)
        row(q[nk - 2] - q[nk - 1] - h[ns - 1] ** 2 * mk[nk - 2] / 6, 0, 0)
    def state(j, i, s):
        q, mk = knots[j]
        hi = h[i]; t0 = s * hi; t1 = hi - t0
        mi, mj, qi, qj = mk[i], mk[i + 1], q[i], q[i + 1]
        pos = mi * t1**3 / (6 * hi) + mj * t0**3 / (6 * hi) + (qj / hi - mj * hi / 6) * t0 + (qi / hi - mi * hi / 6) * t1
        vel = -mi * t1**2 / (2 * hi) + mj * t0**2 / (2 * hi) + (qj / hi - mj * hi / 6) - (qi / hi - mi * hi / 6)
        acc = mi * t1 / hi + mj * t0 / hi
        return pos, vel, acc
    wi = 0
    for j in range(nj):
        q, mk = knots[j]
        v = limits["velocity"][j]
        for i in range(ns):
            if i > 0:
                row(state(j, i, 0)[1] / v, -1, 1)
            if lifted:
                _, v0, a0 = state(j, i, 0)
                b0 = v0 / v; b2 = state(j, i, 1)[1] / v; b1 = (v0 + h[i] * a0 / 2) / v
                for sg in (1, -1):
                    ww = w[wi]; wi += 1
                    row(sg * b1 - ww, -ca.inf, 1)
                    row(ww * ww - (1 - sg * b0) * (1 - sg * b2), -ca.inf, 0)
            else:
                for s in (0.25, 0.5, 0.75):
                    row(state(j, i, s)[1] / v, -1, 1)
        a = limits["acceleration"][j]
        for k in range(1, nk - 1): row(mk[k] / a, -1, 1)
        jl = limits["jerk"][j]
        for i in range(ns): row((mk[i + 1] - mk[i]) / h[i] / jl, -1, 1)
    if "torque" in limits:
        for i in range(ns):
            for s in np.linspace(0, 1, peer_planner.TORQUE_SAMPLES + 1):
                st = [state(j, i, float(s)) for j in range(nj)]
                tau = torques_ca(arm, [p[0] for p in st], [p[1] for p in st], [p[2] for p in st])
                for j in range(nj): row(tau[j] / limits["torque"][j], -1, 1)
    lbx = [h_min] * ns + [-ca.inf] * (x.shape[0] - ns - w.shape[0]) + [0] * w.shape[0]
    return x, ca.sum1(h), ca.vertcat(*g), lb, ub, lbx, w.shape[0]

def solve(arm, points, limits, h_min, lifted):
    x, f, g, lb, ub, lbx, nw = build(arm, points, limits, h_min, lifted)
    x0 = list(start(arm, points, limits, h_min)) + [0.0] * nw
    ipopt = ca.nlpsol("ipopt", "ipopt", {"x": x, "f": f, "g": g},
                      {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-10,
                       "ipopt.constr_viol_tol": 1e-10, "ipopt.max_iter": 3000, "ipopt.sb": "yes"})
    t = time.perf_counter()
    r = ipopt(x0=x0, lbx=lbx, lbg=lb, ubg=ub)
    wall = time.perf_counter() - t
    st = ipopt.stats()
    ns = points.shape[0] + 1
    hsol = np.array(r["x"]).ravel()[:ns]
    vmax = maxima(arm, points, hsol)["velocity"] / np.asarray(limits["velocity"])
    return {"status": st["return_status"], "iterations": int(st["iter_count"]), "time_s": round(wall, 3),
            "T": float(r["f"]), "max_velocity_over_limit": float(vmax.max())}, hsol

def main():
    path = sys.argv[1]
    torque = "--no-torque" not in sys.argv
    arm, points, _, h_min = load(path)
    m = points.shape[0]
    h = np.full(m + 1, 0.5); h[0] = h[-1] = 1.0
    slow = maxima(arm, points, h)
    limits = {k: 0.6 * slow[k] for k in ("velocity", "acceleration", "jerk")}
    if torque:
        _, h_kin = solve(arm, points, limits, h_min, False)
        needed = maxima(arm, points, h_kin)["torque"]
        hold = np.abs(torques(arm, points.T, np.zeros_like(points.T), np.zeros_like(points.T))).max(axis=1)
        limits["torque"] = np.maximum(0.85 * needed, 1.2 * hold)
    for lifted in (False, True):
        r, _ = solve(arm, points, limits, h_min, lifted)
        print(json.dumps({"points": m, "lifted": lifted, **r}), flush=True)

main()
