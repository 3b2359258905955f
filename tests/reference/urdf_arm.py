"""A URDF arm for the peer planner: the chain as Pinocchio parses it (joint placements and the
inertias with fixed links folded in), the joints' kinds, axes and limits read from the URDF's
XML, and a recursive Newton-Euler inverse dynamics written here from scratch (Featherstone's
spatial form, body coordinates) that runs on CasADi symbols and on numbers alike. It shares no
code with armcheck; `check` compares it with Pinocchio's own RNEA before it is used.
"""

import pathlib
import xml.etree.ElementTree as ET

import casadi as ca
import numpy as np
import pinocchio as pin

# How far this RNEA may be from Pinocchio's (relative to the largest torque of the state).
RNEA_REL_TOL = 1e-9


def load(scenario_path, arm_table):
    """The arm of a scenario whose `[arm]` names a URDF: a dict with the joints (base to tip),
    the gravity vector and the URDF's per-joint limits."""
    urdf = (pathlib.Path(scenario_path).parent / arm_table["urdf"]).resolve()
    model = pin.buildModelFromUrdf(str(urdf))
    xml = {j.get("name"): j for j in ET.parse(urdf).getroot().iter("joint")}
    joints = []
    for i in range(1, model.njoints):
        if model.parents[i] != i - 1:
            raise SystemExit(f"{urdf}: not a serial chain at joint {model.names[i]}")
        x = xml[model.names[i]]
        kind = x.get("type")
        if kind not in ("revolute", "continuous", "prismatic"):
            raise SystemExit(f"{urdf}: joint {model.names[i]} is {kind}")
        ax = x.find("axis")
        axis = np.array([float(v) for v in (ax.get("xyz") if ax is not None else "1 0 0").split()])
        lim = x.find("limit")
        get = (lambda k: float(lim.get(k, "0"))) if lim is not None else (lambda k: 0.0)
        placement = model.jointPlacements[i]
        inertia = model.inertias[i]
        joints.append({
            "name": model.names[i],
            "prismatic": kind == "prismatic",
            "continuous": kind == "continuous",
            "rotation": np.array(placement.rotation),
            "translation": np.array(placement.translation),
            "axis": axis / np.linalg.norm(axis),
            "mass": float(inertia.mass),
            "com": np.array(inertia.lever),
            "inertia": np.array(inertia.inertia),
            "lower": get("lower"), "upper": get("upper"),
            "velocity": get("velocity"), "effort": get("effort"),
        })
    g = arm_table.get("gravity", [0.0, 0.0, -9.81])
    gravity = np.array([0.0, 0.0, -float(g)]) if np.isscalar(g) else np.array(g, dtype=float)
    if arm_table.get("tip_link") is not None or arm_table.get("base_link") is not None:
        # The shipped scenarios name neither; a sub-chain would need Pinocchio's reduced model.
        raise SystemExit("base_link / tip_link: not supported by the reference")
    return {"urdf": str(urdf), "model": model, "joints": joints, "gravity": gravity}


def limits(arm):
    """The URDF's limits as armcheck's defaults: velocity and effort where every joint gives a
    positive one, and each joint's position range (None for a continuous joint or no range)."""
    out = {}
    for key in ("velocity", "effort"):
        values = [j[key] for j in arm["joints"]]
        if all(v > 0 for v in values):
            out["torque" if key == "effort" else key] = np.array(values)
    out["position"] = [None if j["continuous"] or not j["lower"] < j["upper"]
                       else (j["lower"], j["upper"]) for j in arm["joints"]]
    return out


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _mat(m, v):
    return [sum(m[r][c] * v[c] for c in range(3)) for r in range(3)]


def _mat_t(m, v):
    return [sum(m[c][r] * v[c] for c in range(3)) for r in range(3)]


def _add(*vs):
    return [sum(v[k] for v in vs) for k in range(3)]


def _scale(s, v):
    return [s * x for x in v]


def _rotation(axis, angle):
    """Rodrigues' rotation about a unit axis (a list of rows)."""
    c, s = ca.cos(angle), ca.sin(angle)
    x, y, z = axis
    t = 1 - c
    return [[c + x * x * t, x * y * t - z * s, x * z * t + y * s],
            [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
            [z * x * t - y * s, z * y * t + x * s, c + z * z * t]]


def _matmul(a, b):
    return [[sum(a[r][k] * b[k][c] for k in range(3)) for c in range(3)] for r in range(3)]


def torques(arm, q, qd, qdd):
    """Joint torques (N m; N for a prismatic joint) at one state, q etc. lists of joints (CasADi
    symbols or numbers). Spatial motion (w, v) and force (n, f) vectors in each body's frame."""
    joints = arm["joints"]
    w, v = [0.0] * 3, [0.0] * 3
    dw, dv = [0.0] * 3, [-x for x in arm["gravity"]]  # the base accelerates against gravity
    frames, forces = [], []
    for i, j in enumerate(joints):
        r0 = j["rotation"].tolist()
        a = j["axis"].tolist()
        if j["prismatic"]:
            rot = r0
            p = _add(j["translation"].tolist(), _scale(q[i], _mat(r0, a)))
        else:
            rot = _matmul(r0, _rotation(a, q[i]))
            p = j["translation"].tolist()
        frames.append((rot, p))
        # Parent to child: X m = (R^T m_w, R^T (m_v - p x m_w)).
        def moved(mw, mv):
            return _mat_t(rot, mw), _mat_t(rot, _add(mv, _scale(-1.0, _cross(p, mw))))
        w, v = moved(w, v)
        dw, dv = moved(dw, dv)
        s_w, s_v = ([0.0] * 3, a) if j["prismatic"] else (a, [0.0] * 3)
        w, v = _add(w, _scale(qd[i], s_w)), _add(v, _scale(qd[i], s_v))
        # a = X a_parent + S qdd + v x S qd (spatial cross product on motion vectors)
        sqd_w, sqd_v = _scale(qd[i], s_w), _scale(qd[i], s_v)
        dw = _add(dw, _scale(qdd[i], s_w), _cross(w, sqd_w))
        dv = _add(dv, _scale(qdd[i], s_v), _cross(w, sqd_v), _cross(v, sqd_w))
        # Spatial inertia at the body origin: I (w, v) = (Ic w + m c x u, m u), u = v - c x w.
        m, c, ic = j["mass"], j["com"].tolist(), j["inertia"].tolist()

        def inertia_times(mw, mv):
            u = _add(mv, _scale(-1.0, _cross(c, mw)))
            lin = _scale(m, u)
            return _add(_mat(ic, mw), _cross(c, lin)), lin
        hn, hf = inertia_times(w, v)
        an, af = inertia_times(dw, dv)
        # f = I a + v x* I v, with (w, v) x* (n, f) = (w x n + v x f, w x f)
        forces.append([_add(an, _cross(w, hn), _cross(v, hf)), _add(af, _cross(w, hf))])
    tau = [None] * len(joints)
    for i in reversed(range(len(joints))):
        n_i, f_i = forces[i]
        a = joints[i]["axis"].tolist()
        tau[i] = sum(a[k] * (f_i if joints[i]["prismatic"] else n_i)[k] for k in range(3))
        if i > 0:
            rot, p = frames[i]
            f_p = _mat(rot, f_i)
            n_p = _add(_mat(rot, n_i), _cross(p, f_p))
            forces[i - 1] = [_add(forces[i - 1][0], n_p), _add(forces[i - 1][1], f_p)]
    return tau


def torques_numeric(arm, q, qd, qdd):
    """`torques` on arrays of shape (joints, samples) by Pinocchio's RNEA (for the start)."""
    model = arm["model"]
    model.gravity.linear = arm["gravity"]
    data = model.createData()
    out = np.zeros_like(q)
    for s in range(q.shape[1]):
        out[:, s] = pin.rnea(model, data, configuration(model, q[:, s]), qd[:, s], qdd[:, s])
    return out


def configuration(model, q):
    """Pinocchio's configuration vector of `model` at joint coordinates `q`: a continuous joint
    is (cos q, sin q)."""
    out = pin.neutral(model)
    for k, joint in enumerate(model.joints[1:]):
        if joint.nq == 2:
            out[joint.idx_q], out[joint.idx_q + 1] = np.cos(q[k]), np.sin(q[k])
        else:
            out[joint.idx_q] = q[k]
    return out


def check(arm, states=20, seed=5):
    """This RNEA against Pinocchio's at random states: the largest difference relative to the
    state's largest torque; exits if above RNEA_REL_TOL."""
    rng = np.random.default_rng(seed)
    n = len(arm["joints"])
    worst = 0.0
    for _ in range(states):
        q, qd, qdd = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n)
        ours = np.array([float(t) for t in torques(arm, list(q), list(qd), list(qdd))])
        theirs = torques_numeric(arm, q[:, None], qd[:, None], qdd[:, None])[:, 0]
        worst = max(worst, np.abs(ours - theirs).max() / max(np.abs(theirs).max(), 1e-300))
    if worst > RNEA_REL_TOL:
        raise SystemExit(f"{arm['urdf']}: the reference RNEA is {worst:.2e} from Pinocchio's")
    return worst
