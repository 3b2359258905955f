"""An independent minimum-time planner for armcheck's scenarios: the same problem solved by
IPOPT (through CasADi, exact derivatives) and by SciPy's SLSQP (with CasADi's exact
Jacobians), to compare against armcheck's planner side by side.

The formulation is problems.md's, written here from scratch (it shares no code with armcheck):
one cubic spline per joint through the via points with two free virtual knots (zero velocity
and acceleration at both ends), the intervals h as the decision, minimise T = sum(h), subject
to, per joint with a limit (each scaled by its limit):
  velocity at every interior knot and at the stationary point of every segment,
  acceleration at every interior knot (|a| peaks at knots), jerk on every segment,
  torque at TORQUE_SAMPLES evenly spaced fractions of every segment (knots included),
  position (given `[limits] position`) at the virtual knots and at POSITION_SAMPLES evenly
  spaced fractions of every segment (a grid: armcheck bounds the exact extrema),
  h >= min_interval.
`[arm] armature` adds each drive's reflected inertia times its acceleration to its torque.
A URDF arm (`[arm] urdf`) takes its joints from Pinocchio's parse of the file, its limits from
the URDF where the scenario gives none, and its torques from `urdf_arm.torques`, an RNEA
written here and checked against Pinocchio's before use (printed as "rnea_vs_pinocchio").
The spline is posed in its banded form: the knot accelerations M and the two virtual knot
positions are variables too, tied to h by the spline's equations as equality constraints (the
sparse problem IPOPT is good at; SLSQP gets the same one). Torque on a grid is the one
difference from armcheck, which locates torque maxima exactly: the peer's T can only be lower,
by the grid's slack.

usage: python peer_planner.py SCENARIO.toml [REPEATS] [--ipopt-only] [--torque-samples=N]
       [--position-samples=N] [--velocity-fractions]
prints one JSON object: per solver its T, status and the median wall time of REPEATS solves
(the problem's symbolic set-up excluded; fewer repeats once they took BUDGET_S), and "solves".
"""

import json
import math
import pathlib
import statistics
import sys
import time
import tomllib

import casadi as ca
import numpy as np
from scipy.optimize import minimize

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import urdf_arm  # noqa: E402
from tight_family import segment, spline, torques  # noqa: E402

TORQUE_SAMPLES = 16  # per segment, fractions 0, 1/16, ..., 1
POSITION_SAMPLES = 64  # per segment, fractions 0, 1/64, ..., 1 (--position-samples=N)
BUDGET_S = 10.0  # no further repeats of a solver once its solves took this long in all
# --velocity-fractions: velocity rows at these fractions of every segment (and the knots), the
# smooth rows armcheck uses, instead of the non-smooth stationary point (if_else, fmin, fmax).
VELOCITY_FRACTIONS = ()


def load(path):
    sc = tomllib.loads(pathlib.Path(path).read_text())
    deg = sc.get("angle_unit", "rad") == "deg"
    points = np.array(sc["path"]["points"], dtype=float)
    nj = points.shape[1]
    urdf = "urdf" in sc["arm"]
    if urdf:
        arm = urdf_arm.load(path, sc["arm"])
        prismatic = np.array([j["prismatic"] for j in arm["joints"]])
    else:
        arm = {"gravity": sc["arm"].get("gravity", 0.0), "links": sc["arm"].get("links")}
        prismatic = np.zeros(nj, dtype=bool)
    # Each drive's reflected inertia (kg m^2, kg for a prismatic joint): + armature * qdd.
    arm["armature"] = np.broadcast_to(np.array(sc["arm"].get("armature", 0.0), dtype=float), (nj,)).copy()
    # Angles in the scenario's unit, a prismatic joint's positions in metres.
    scale = np.where(prismatic, 1.0, math.pi / 180 if deg else 1.0)
    points = points * scale
    limits = {}
    for k in ("velocity", "acceleration", "jerk", "torque"):
        v = sc.get("limits", {}).get(k)
        if v is None:
            continue
        v = np.broadcast_to(np.array(v, dtype=float), (nj,)).copy()
        limits[k] = v * (scale if k != "torque" else 1.0)
    position = sc.get("limits", {}).get("position")
    if position is not None:
        pairs = np.broadcast_to(np.array(position, dtype=float), (nj, 2)) * scale[:, None]
        limits["position"] = [tuple(p) for p in pairs]
    if urdf:
        # The URDF's limits where the scenario gives none (armcheck's rule, README).
        for k, v in urdf_arm.limits(arm).items():
            limits.setdefault(k, v)
        if not any(p is not None for p in limits["position"]):
            del limits["position"]
    h_min = sc.get("plan", {}).get("min_interval", 0.01)
    return arm, points, limits, h_min


def torques_ca(arm, q, qd, qdd):
    """`tight_family.torques` for one instant, on CasADi symbols (lists of joints); a URDF
    arm's by `urdf_arm.torques`; each plus its drive's armature times its acceleration."""
    if "joints" in arm:
        # One CasADi function of the RNEA, built once and called per sample: the same
        # expressions, without Python building them again for every sample.
        if "rnea" not in arm:
            n = len(arm["joints"])
            sq, sqd, sqdd = (ca.SX.sym(k, n) for k in ("q", "qd", "qdd"))
            tau = urdf_arm.torques(arm, [sq[j] for j in range(n)], [sqd[j] for j in range(n)],
                                   [sqdd[j] for j in range(n)])
            arm["rnea"] = ca.Function("rnea", [sq, sqd, sqdd], [ca.vertcat(*tau)])
        out = arm["rnea"](ca.vertcat(*q), ca.vertcat(*qd), ca.vertcat(*qdd))
        links = [out[j] for j in range(len(q))]
    else:
        links = torques_planar_ca(arm, q, qd, qdd)
    return [t + arm["armature"][j] * qdd[j] for j, t in enumerate(links)]


def torques_planar_ca(arm, q, qd, qdd):
    """The links' torques of a planar chain at one instant, on CasADi symbols."""
    g = arm["gravity"]
    links = arm["links"]
    n = len(links)
    th, w, al = [], [], []
    for i in range(n):
        th.append(q[i] + (th[-1] if th else 0))
        w.append(qd[i] + (w[-1] if w else 0))
        al.append(qdd[i] + (al[-1] if al else 0))
    e = [(ca.cos(t), ca.sin(t)) for t in th]
    nn = [(-ca.sin(t), ca.cos(t)) for t in th]
    pj, aj, pc, ac = [(0, 0)], [(0, 0)], [], []
    for i, l in enumerate(links):
        def step(r):
            return (r * (al[i] * nn[i][0] - w[i] ** 2 * e[i][0]), r * (al[i] * nn[i][1] - w[i] ** 2 * e[i][1]))
        sc, sl = step(l["com"]), step(l["length"])
        pc.append((pj[i][0] + l["com"] * e[i][0], pj[i][1] + l["com"] * e[i][1]))
        ac.append((aj[i][0] + sc[0], aj[i][1] + sc[1]))
        pj.append((pj[i][0] + l["length"] * e[i][0], pj[i][1] + l["length"] * e[i][1]))
        aj.append((aj[i][0] + sl[0], aj[i][1] + sl[1]))
    tau = []
    for j in range(n):
        t = 0
        for i in range(j, n):
            m = links[i]["mass"]
            f = (m * ac[i][0], m * (ac[i][1] + g))
            r = (pc[i][0] - pj[j][0], pc[i][1] - pj[j][1])
            t += r[0] * f[1] - r[1] * f[0] + links[i]["inertia"] * al[i]
        tau.append(t)
    return tau


def build(arm, points, limits, h_min):
    """The NLP: variables x = (h, per joint M_1..M_{n-1}, q_1, q_{n-1}); returns CasADi pieces."""
    m, nj = points.shape
    ns = m + 1  # segments
    nk = ns + 1  # knots 0..ns
    h = ca.SX.sym("h", ns)
    mk_free = [ca.SX.sym(f"M{j}", nk - 2) for j in range(nj)]
    qv = [ca.SX.sym(f"qv{j}", 2) for j in range(nj)]
    x = ca.vertcat(h, *mk_free, *qv)
    eq, ineq = [], []
    knots = []
    for j in range(nj):
        mk = [0] + [mk_free[j][k] for k in range(nk - 2)] + [0]
        q = [points[0, j], qv[j][0]] + [points[k, j] for k in range(1, m - 1)] + [qv[j][1], points[-1, j]]
        knots.append((q, mk))
        # C2 spline equations at the interior knots, zero velocity at both ends.
        for k in range(1, nk - 1):
            hl, hr = h[k - 1], h[k]
            eq.append(hl * mk[k - 1] + 2 * (hl + hr) * mk[k] + hr * mk[k + 1]
                      - 6 * ((q[k + 1] - q[k]) / hr - (q[k] - q[k - 1]) / hl))
        eq.append(q[1] - q[0] - h[0] ** 2 * mk[1] / 6)
        eq.append(q[nk - 2] - q[nk - 1] - h[ns - 1] ** 2 * mk[nk - 2] / 6)

    def state(j, i, s):
        q, mk = knots[j]
        hi = h[i]
        t0 = s * hi
        t1 = hi - t0
        mi, mj, qi, qj = mk[i], mk[i + 1], q[i], q[i + 1]
        pos = mi * t1**3 / (6 * hi) + mj * t0**3 / (6 * hi) + (qj / hi - mj * hi / 6) * t0 + (qi / hi - mi * hi / 6) * t1
        vel = -mi * t1**2 / (2 * hi) + mj * t0**2 / (2 * hi) + (qj / hi - mj * hi / 6) - (qi / hi - mi * hi / 6)
        acc = mi * t1 / hi + mj * t0 / hi
        return pos, vel, acc

    for j in range(nj):
        q, mk = knots[j]
        if "velocity" in limits:
            v = limits["velocity"][j]
            for i in range(ns):
                if i > 0:
                    ineq.append(state(j, i, 0)[1] / v)
                if VELOCITY_FRACTIONS:
                    # armcheck's smooth rows: fixed fractions of every segment.
                    ineq += [state(j, i, s)[1] / v for s in VELOCITY_FRACTIONS]
                    continue
                # The stationary point of the velocity: where the acceleration crosses zero.
                d = mk[i] - mk[i + 1]
                s = ca.if_else(ca.fabs(d) > 1e-300, mk[i] / ca.if_else(ca.fabs(d) > 1e-300, d, 1), 0)
                s = ca.fmin(ca.fmax(s, 0), 1)
                ineq.append(state(j, i, s)[1] / v)
        if "acceleration" in limits:
            a = limits["acceleration"][j]
            ineq += [mk[k] / a for k in range(1, nk - 1)]
        if "jerk" in limits:
            jl = limits["jerk"][j]
            ineq += [(mk[i + 1] - mk[i]) / h[i] / jl for i in range(ns)]
    if "position" in limits:
        for j in range(nj):
            if limits["position"][j] is None:
                continue
            lo, hi = limits["position"][j]
            scaled = lambda p: (2 * p - (hi + lo)) / (hi - lo)  # noqa: E731  in [-1, 1]
            q, _ = knots[j]
            ineq += [scaled(q[1]), scaled(q[nk - 2])]
            for i in range(ns):
                for s in np.linspace(0, 1, POSITION_SAMPLES + 1)[1:-1]:
                    ineq.append(scaled(state(j, i, float(s))[0]))
    if "torque" in limits:
        for i in range(ns):
            for s in np.linspace(0, 1, TORQUE_SAMPLES + 1):
                st = [state(j, i, float(s)) for j in range(nj)]
                tau = torques_ca(arm, [p[0] for p in st], [p[1] for p in st], [p[2] for p in st])
                ineq += [tau[j] / limits["torque"][j] for j in range(nj)]
    g = ca.vertcat(*eq, *ineq)
    lbx = [h_min] * ns + [-ca.inf] * (x.shape[0] - ns)
    return x, ca.sum1(h), g, len(eq), len(ineq), lbx


def start(arm, points, limits, h_min):
    """A start: chord-length intervals scaled up until every limit holds (dense), or until
    scaling stops helping (a torque that gravity alone holds near its limit)."""
    m, nj = points.shape
    chords = np.r_[0.0, np.abs(np.diff(points, axis=0)).max(axis=1), 0.0] + 1e-3
    h = np.maximum(chords / chords.sum() * (m + 1), h_min)
    s = np.linspace(0, 1, 64)
    previous = math.inf
    for _ in range(60):
        splines = [spline(points[:, j], h) for j in range(nj)]
        worst = 0.0
        for i in range(len(h)):
            st = [segment(q, mk, h, i, s) for q, mk in splines]
            vals = {"velocity": np.array([x[1] for x in st]), "acceleration": np.array([x[2] for x in st]),
                    "jerk": np.array([x[3] for x in st])}
            if "torque" in limits:
                tau = urdf_arm.torques_numeric if "joints" in arm else torques
                vals["torque"] = tau(arm, np.array([x[0] for x in st]), vals["velocity"], vals["acceleration"]) \
                    + arm["armature"][:, None] * vals["acceleration"]
            for k, lim in limits.items():
                if k != "position":  # uniform scaling of h leaves the positions' shape as is
                    worst = max(worst, (np.abs(vals[k]).max(axis=1) / lim).max())
        if worst <= 0.9 or worst > previous - 1e-3:
            break
        previous = worst
        h = h * 1.5
    splines = [spline(points[:, j], h) for j in range(nj)]
    mks = [mk[1:-1] for _, mk in splines]
    qvs = [np.array([q[1], q[-2]]) for q, _ in splines]
    return np.concatenate([h, *mks, *qvs])


def main():
    global TORQUE_SAMPLES, POSITION_SAMPLES, VELOCITY_FRACTIONS
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    if "--velocity-fractions" in sys.argv:
        VELOCITY_FRACTIONS = (0.25, 0.5, 0.75)
    for a in sys.argv[1:]:
        if a.startswith("--torque-samples="):
            TORQUE_SAMPLES = int(a.split("=", 1)[1])
        if a.startswith("--position-samples="):
            POSITION_SAMPLES = int(a.split("=", 1)[1])
    path = args[0]
    repeats = int(args[1]) if len(args) > 1 else 5
    arm, points, limits, h_min = load(path)
    x, f, g, neq, nineq, lbx = build(arm, points, limits, h_min)
    x0 = start(arm, points, limits, h_min)
    ns = points.shape[0] + 1
    lbg = [0] * neq + [-1] * nineq
    ubg = [0] * neq + [1] * nineq
    out = {"scenario": pathlib.Path(path).stem, "variables": int(x.shape[0]), "constraints": neq + nineq}
    if "joints" in arm:
        out["rnea_vs_pinocchio"] = urdf_arm.check(arm)

    ipopt = ca.nlpsol("ipopt", "ipopt", {"x": x, "f": f, "g": g},
                      {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-10,
                       "ipopt.constr_viol_tol": 1e-10, "ipopt.max_iter": 3000, "ipopt.sb": "yes"})
    times, r = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        r = ipopt(x0=x0, lbx=lbx, lbg=lbg, ubg=ubg)
        times.append(time.perf_counter() - t)
        if sum(times) > BUDGET_S:
            break
    st = ipopt.stats()
    iterations = int(st["iter_count"])
    out["ipopt"] = {"T": float(r["f"]), "status": st["return_status"], "success": bool(st["success"]),
                    "iterations": iterations, "time_s": statistics.median(times), "solves": len(times),
                    "time_per_iteration_s": statistics.median(times) / max(iterations, 1),
                    "intervals": [float(v) for v in np.array(r["x"]).ravel()[:ns]]}

    if "--ipopt-only" in sys.argv:
        print(json.dumps(out))
        return
    fg = ca.Function("fg", [x], [f, g])
    jac = ca.Function("constraint_jacobian", [x], [ca.jacobian(g, x)])
    nx = int(x.shape[0])
    grad = np.zeros(nx)
    grad[:ns] = 1.0
    def values(v):
        return np.array(fg(v)[1]).ravel()

    def jacobian(v):
        return np.array(jac(v))

    # SLSQP wants c(x) >= 0: the equalities, then 1 - c and 1 + c for -1 <= c <= 1.
    cons = [
        {"type": "eq", "fun": lambda v: values(v)[:neq], "jac": lambda v: jacobian(v)[:neq]},
        {"type": "ineq", "fun": lambda v: np.r_[1 - values(v)[neq:], 1 + values(v)[neq:]],
         "jac": lambda v: np.r_[-jacobian(v)[neq:], jacobian(v)[neq:]]},
    ]
    bounds = [(h_min, None)] * ns + [(None, None)] * (nx - ns)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        res = minimize(lambda v: float(np.sum(v[:ns])), x0, jac=lambda v: grad, method="SLSQP",
                       constraints=cons, bounds=bounds, options={"maxiter": 1000, "ftol": 1e-12})
        times.append(time.perf_counter() - t)
        if sum(times) > BUDGET_S:
            break
    out["slsqp"] = {"T": float(res.fun), "status": res.message, "success": bool(res.success),
                    "iterations": int(res.nit), "time_s": statistics.median(times), "solves": len(times)}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
