"""Tight but feasible planning problems, with a feasibility witness computed independently.

For each seed: a random planar 2R or 3R arm under gravity and a random path of via points;
a slow witness timing (random intervals); the witness's maxima of velocity, acceleration,
jerk and torque by dense sampling; and limits set just above them (torque 0.1 % above its
maximum, so gravity is at 98-100 % of the limit somewhere on the path). The witness holds
every limit, so each problem is feasible by construction, and a planner that calls one
"infeasible" is wrong.

Written from the formulation in the project's problems.md (the Lin-Chang-Luh spline with two
virtual knots, zero end velocity and acceleration) and textbook planar dynamics (torque about
each joint of the links beyond it); it shares no code with armcheck.

usage: python tight_family.py OUT_DIR COUNT
writes OUT_DIR/tight-NNN.toml and OUT_DIR/witness.json
"""

import json
import sys

import numpy as np

SAMPLES = 2000  # per segment, for the witness's maxima
TORQUE_MARGIN = 1e-3  # limit = witness max x (1 + this)


def spline(points, h):
    """Knot positions q (virtual ones solved) and knot accelerations M of one joint."""
    m = len(points)
    n = m + 2
    # unknowns: M_1..M_{n-2} (n-2 of them), q_1, q_{n-2}
    size = n
    a = np.zeros((size, size))
    b = np.zeros(size)
    iq1, iqe = n - 2, n - 1  # indices of the virtual positions among the unknowns

    def m_col(k):  # column of M_k, or None for M_0 = M_{n-1} = 0
        return k - 1 if 1 <= k <= n - 2 else None

    q_known = {0: points[0], n - 1: points[-1]}
    for k in range(2, n - 2):
        q_known[k] = points[k - 1]

    def add_q(row, k, w):
        if k == 1:
            a[row, iq1] += w
        elif k == n - 2:
            a[row, iqe] += w
        else:
            b[row] -= w * q_known[k]

    for r, k in enumerate(range(1, n - 1)):
        hl, hr = h[k - 1], h[k]
        for kk, w in ((k - 1, hl), (k, 2 * (hl + hr)), (k + 1, hr)):
            c = m_col(kk)
            if c is not None:
                a[r, c] += w
        # minus the right-hand side 6((q_{k+1}-q_k)/hr - (q_k-q_{k-1})/hl)
        add_q(r, k + 1, -6 / hr)
        add_q(r, k, 6 / hr + 6 / hl)
        add_q(r, k - 1, -6 / hl)
    # zero end velocities: q_1 = q_0 + h_0^2 M_1 / 6, q_{n-2} = q_{n-1} + h_{n-2}^2 M_{n-2} / 6
    a[n - 2, iq1] = 1.0
    a[n - 2, m_col(1)] -= h[0] ** 2 / 6
    b[n - 2] = points[0]
    a[n - 1, iqe] = 1.0
    a[n - 1, m_col(n - 2)] -= h[n - 2] ** 2 / 6
    b[n - 1] = points[-1]
    x = np.linalg.solve(a, b)
    mk = np.zeros(n)
    mk[1 : n - 1] = x[: n - 2]
    q = np.zeros(n)
    for k, v in q_known.items():
        q[k] = v
    q[1], q[n - 2] = x[iq1], x[iqe]
    return q, mk


def segment(q, mk, h, i, s):
    """Position, velocity, acceleration, jerk on segment i at fractions s (arrays)."""
    hi = h[i]
    t0 = s * hi  # time since the knot
    t1 = hi - t0  # time to the next knot
    mi, mj, qi, qj = mk[i], mk[i + 1], q[i], q[i + 1]
    pos = mi * t1**3 / (6 * hi) + mj * t0**3 / (6 * hi) + (qj / hi - mj * hi / 6) * t0 + (qi / hi - mi * hi / 6) * t1
    vel = -mi * t1**2 / (2 * hi) + mj * t0**2 / (2 * hi) + (qj / hi - mj * hi / 6) - (qi / hi - mi * hi / 6)
    acc = mi * t1 / hi + mj * t0 / hi
    jerk = np.full_like(s, (mj - mi) / hi)
    return pos, vel, acc, jerk


def torques(arm, q, qd, qdd):
    """Joint torques (planar chain, gravity along -y), q etc. of shape (joints, samples)."""
    g = arm["gravity"]
    links = arm["links"]
    n = len(links)
    th = np.cumsum(q, axis=0)
    w = np.cumsum(qd, axis=0)
    al = np.cumsum(qdd, axis=0)
    e = np.stack([np.cos(th), np.sin(th)], axis=1)  # (n, 2, S)
    nn = np.stack([-np.sin(th), np.cos(th)], axis=1)
    # joint positions and accelerations, centre-of-mass positions and accelerations
    pj = [np.zeros_like(e[0])]
    aj = [np.zeros_like(e[0])]
    pc, ac = [], []
    for i, l in enumerate(links):
        step = lambda r: r * (al[i] * nn[i] - w[i] ** 2 * e[i])
        pc.append(pj[i] + l["com"] * e[i])
        ac.append(aj[i] + step(l["com"]))
        pj.append(pj[i] + l["length"] * e[i])
        aj.append(aj[i] + step(l["length"]))
    tau = np.zeros_like(q)
    for j in range(n):
        for i in range(j, n):
            m = links[i]["mass"]
            f = m * (ac[i] + np.array([0.0, g])[:, None])
            r = pc[i] - pj[j]
            tau[j] += r[0] * f[1] - r[1] * f[0] + links[i]["inertia"] * al[i]
    return tau


def maxima(arm, points, h):
    pts = np.array(points)
    nj = pts.shape[1]
    splines = [spline(pts[:, j], h) for j in range(nj)]
    s = np.linspace(0.0, 1.0, SAMPLES + 1)
    best = {k: np.zeros(nj) for k in ("velocity", "acceleration", "jerk", "torque")}
    for i in range(len(h)):
        st = [segment(q, mk, h, i, s) for (q, mk) in splines]
        pos = np.array([x[0] for x in st])
        vel = np.array([x[1] for x in st])
        acc = np.array([x[2] for x in st])
        jerk = np.array([x[3] for x in st])
        tau = torques(arm, pos, vel, acc)
        for k, v in (("velocity", vel), ("acceleration", acc), ("jerk", jerk), ("torque", tau)):
            best[k] = np.maximum(best[k], np.abs(v).max(axis=1))
    return best


def problem(seed):
    rng = np.random.default_rng(seed)
    nj = int(rng.choice([2, 3]))
    links = []
    for _ in range(nj):
        length = float(rng.uniform(0.3, 1.5))
        mass = float(rng.uniform(1.0, 30.0))
        links.append({
            "length": length,
            "mass": mass,
            "com": float(rng.uniform(0.3, 0.7)) * length,
            "inertia": mass * length**2 / 12,
        })
    arm = {"gravity": 9.81, "links": links}
    m = int(rng.integers(3, 11))
    start = rng.uniform(-1.5, 1.5, nj)
    steps = rng.uniform(-0.8, 0.8, (m - 1, nj))
    points = np.vstack([start, start + np.cumsum(steps, axis=0)])
    h = rng.uniform(0.6, 2.0, m + 1)
    best = maxima(arm, points.tolist(), h)
    limits = {
        k: (best[k] * rng.uniform(1.001, 1.5, nj)).tolist()
        for k in ("velocity", "acceleration", "jerk")
    }
    limits["torque"] = (best["torque"] * (1 + TORQUE_MARGIN)).tolist()
    return arm, points.tolist(), h.tolist(), limits, best


def toml(name, arm, points, limits):
    out = [f'name = "{name}"', "", "[arm]", f"gravity = {arm['gravity']!r}", "links = ["]
    for l in arm["links"]:
        out.append(
            f"  {{ length = {l['length']!r}, mass = {l['mass']!r}, com = {l['com']!r}, inertia = {l['inertia']!r} }},"
        )
    out += ["]", "", "[path]", "points = ["]
    out += ["  [" + ", ".join(repr(float(v)) for v in p) + "]," for p in points]
    out += ["]", "", "[limits]"]
    for k, v in limits.items():
        out.append(f"{k} = [" + ", ".join(repr(float(x)) for x in v) + "]")
    out += ["", "[sim]", "enabled = false", ""]
    return "\n".join(out)


def main():
    out_dir, count = sys.argv[1], int(sys.argv[2])
    witness = {}
    for seed in range(count):
        arm, points, h, limits, best = problem(seed)
        name = f"tight-{seed:03d}"
        with open(f"{out_dir}/{name}.toml", "w") as f:
            f.write(toml(name, arm, points, limits))
        witness[name] = {
            "intervals": h,
            "total_time": sum(h),
            "max": {k: v.tolist() for k, v in best.items()},
        }
    with open(f"{out_dir}/witness.json", "w") as f:
        json.dump(witness, f, indent=1)


if __name__ == "__main__":
    main()
