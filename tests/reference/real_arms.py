#!/usr/bin/env python3
"""Published robot descriptions (PyPI `example-robot-data`) as users bring them, and Pinocchio's
reduced models of their chains: the independent reference of tests/real_arms.rs.

Usage:
  real_arms.py scenarios OUTDIR        writes OUTDIR/<arm>.toml for every arm below and
                                       OUTDIR/arms.json (each arm's chain and locked joints)
  real_arms.py compare CASES.json TOL  Pinocchio's RNEA on each arm's reduced model (every joint
                                       off the chain locked at the positions computed here) at
                                       the states armcheck wrote, against armcheck's torques;
                                       exits 1 if a relative difference is above TOL

Nothing here reads armcheck's code or output beyond the states and torques to compare: the
chains, the locked positions (zero, or the nearer position limit when zero is outside them; a
mimic joint follows its master) and the via points are worked out from the URDF's XML.
"""
import json
import pathlib
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

# The package's share folder: cmeel installs it under the virtualenv's site-packages.
SHARE = pathlib.Path(pin.__file__).resolve().parents[4] / "share" / "example-robot-data" / "robots"

# Where a joint's via points are centred instead of the middle of its range (rad): Baxter's
# shoulder held out level takes more than its 50 N m.
CENTRE = {"baxter": {"left_s1": -1.5, "left_e1": 2.0}}

# Arms whose URDF damping and friction computed torque (which does not model them) cannot track
# through within 1 mrad: run without them here; tests/real_arms.rs shows one failing with them.
NO_URDF_DYNAMICS = {"baxter", "tiago", "xarm7", "z1"}
NO_URDF_DYNAMICS_TOML = """
[sim]
urdf_dynamics = false  # its joints' friction is beyond what computed torque tracks through
"""

# name: (URDF below SHARE, base_link, tip_link, maker)
ARMS = {
    "panda": ("panda_description/urdf/panda.urdf", "panda_link0", "panda_hand", "Franka Emika"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0", "Universal Robots"),
    "kinova": ("kinova_description/robots/kinova.urdf", "base", "j2s6s200_end_effector", "Kinova"),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "link_base", "link7", "UFactory"),
    "z1": ("z1_description/urdf/z1.urdf", "link00", "link06", "Unitree"),
    "so100": ("so_arm_description/urdf/so100.urdf", "base", "gripper", "TheRobotStudio"),
    "tiago": ("tiago_description/robots/tiago.urdf", "torso_lift_link", "arm_7_link", "PAL Robotics"),
    "baxter": ("baxter_description/urdf/baxter.urdf", "base", "left_hand_link", "Rethink Robotics"),
}

MOVING = ("revolute", "continuous", "prismatic")


def tree(urdf):
    root = ET.parse(urdf).getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    parent_of = {j.find("child").get("link"): j for j in joints.values()}
    return joints, parent_of


def path(joints, parent_of, base, tip):
    out, at = [], tip
    while at != base:
        j = parent_of[at]
        out.append(j)
        at = j.find("parent").get("link")
    return out[::-1]


def position_limits(j):
    lim = j.find("limit")
    if j.get("type") == "continuous" or lim is None:
        return None
    lo, hi = float(lim.get("lower", "0")), float(lim.get("upper", "0"))
    return (lo, hi) if lo < hi else None


def locked_position(joints, j):
    mimic = j.find("mimic")
    if mimic is not None:
        master = joints[mimic.get("joint")]
        return (locked_position(joints, master) * float(mimic.get("multiplier", "1"))
                + float(mimic.get("offset", "0")))
    lim = position_limits(j)
    return 0.0 if lim is None else min(max(0.0, lim[0]), lim[1])


def chain(name):
    file, base, tip, maker = ARMS[name]
    urdf = SHARE / file
    joints, parent_of = tree(urdf)
    on_path = [j for j in path(joints, parent_of, base, tip) if j.get("type") in MOVING]
    names = [j.get("name") for j in on_path]
    locked = {n: locked_position(joints, j) for n, j in joints.items()
              if j.get("type") in MOVING and n not in names}
    root = ET.parse(urdf).getroot()
    mass = {l.get("name"): float(l.find("inertial/mass").get("value"))
            if l.find("inertial/mass") is not None else 0.0 for l in root.findall("link")}
    children = {}
    for j in joints.values():
        children.setdefault(j.find("parent").get("link"), []).append(j)

    def walk(link, moved, skip):
        """(link, behind a moving joint) for `link` and below, not through joints in `skip`."""
        out = [(link, moved)]
        for j in children.get(link, []):
            if j.get("name") not in skip:
                out += walk(j.find("child").get("link"), moved or j.get("type") != "fixed", skip)
        return out
    # The fingers: what lies past the tip behind a moving joint.
    past_tip_mass = sum(mass[k] for k, moved in walk(tip, False, set()) if moved)
    # The moving joints hanging off the base (or what is fixed to it), beside the chain.
    base_links = [k for k, _ in walk(base, False, set(names)) ]
    base_locked = sorted(j.get("name") for k in base_links for j in children.get(k, [])
                         if j.get("type") in MOVING and j.get("name") not in names)
    return {"name": name, "maker": maker, "urdf": str(urdf), "base": base, "tip": tip,
            "joints": names, "limits": [position_limits(j) for j in on_path], "locked": locked,
            "past_tip_mass": past_tip_mass, "base_locked": base_locked}


def via_points(c):
    """Three points around the middle of each joint's range (or zero), at most 0.5 rad away."""
    points = [[], [], []]
    centre = CENTRE.get(c["name"], {})
    for name, lim in zip(c["joints"], c["limits"]):
        lo, hi = lim if lim else (-np.pi, np.pi)
        w = min(0.5, 0.2 * (hi - lo))
        mid = centre.get(name, min(max(0.0, lo + 0.3 * (hi - lo)), hi - 0.3 * (hi - lo)))
        for p, k in zip(points, (0.0, 1.0, -0.6)):
            p.append(round(mid + k * w, 6))
    return points


def scenarios(out):
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    arms = []
    for name in ARMS:
        c = chain(name)
        pts = ",\n  ".join(json.dumps(p) for p in via_points(c))
        (out / f"{name}.toml").write_text(f'''# {c["maker"]}: {name} from example-robot-data
name = "{name}"

[arm]
urdf = "{c["urdf"]}"
base_link = "{c["base"]}"
tip_link = "{c["tip"]}"

[path]
points = [
  {pts},
]

[limits]
acceleration = 4.0  # rad/s^2
jerk = 40.0         # rad/s^3

[plan]
torque_headroom = 0.2  # of each URDF effort limit, kept for the feedback
{"" if c["name"] not in NO_URDF_DYNAMICS else NO_URDF_DYNAMICS_TOML}''')
        arms.append(c)
    (out / "arms.json").write_text(json.dumps(arms, indent=1))


def configuration(model, values):
    """Pinocchio's configuration of `model` with joint `name` at values[name] (others neutral)."""
    q = pin.neutral(model)
    for i in range(1, model.njoints):
        jm = model.joints[i]
        v = values.get(model.names[i])
        if v is None:
            continue
        if jm.nq == 2:
            q[jm.idx_q], q[jm.idx_q + 1] = np.cos(v), np.sin(v)
        elif jm.nq == 1:
            q[jm.idx_q] = v
    return q


def model_of(c):
    """Pinocchio's model of the whole URDF, and the locked positions by its joint names. A joint
    named as a link (SO-100's "gripper") makes Pinocchio's frame lookup ambiguous: such joints
    are renamed in a copy of the file first (no chain joint is)."""
    tree_ = ET.parse(c["urdf"])
    root = tree_.getroot()
    links = {l.get("name") for l in root.findall("link")}
    renamed = {}
    for j in root.iter("joint"):
        if j.get("name") in links:
            renamed[j.get("name")] = j.get("name") + "__joint"
            j.set("name", renamed[j.get("name")])
    for m in root.iter("mimic"):
        m.set("joint", renamed.get(m.get("joint"), m.get("joint")))
    assert not set(renamed) & set(c["joints"])
    xml = ET.tostring(root, encoding="unicode")
    model = pin.buildModelFromXML(xml)
    return model, {renamed.get(k, k): v for k, v in c["locked"].items()}


def compare(cases_file, tol):
    cases = json.load(open(cases_file))
    worst_all = 0.0
    for case in cases:
        c = chain(case["arm"])
        full, locked = model_of(c)
        keep = set(c["joints"])
        lock_ids = [i for i in range(1, full.njoints) if full.names[i] not in keep]
        q_ref = configuration(full, locked)
        model = pin.buildReducedModel(full, lock_ids, q_ref)
        names = list(model.names)[1:]
        assert sorted(names) == sorted(c["joints"]), (names, c["joints"])
        data = model.createData()
        # armcheck's gravity is in the base link's frame; Pinocchio's in the world's.
        pin.framesForwardKinematics(model, data, pin.neutral(model))
        r_base = data.oMf[model.getFrameId(c["base"], pin.BODY)].rotation
        model.gravity.linear = r_base @ np.array(case["gravity"])
        order = [case["joints"].index(n) for n in names]
        worst = 0.0
        for s in case["states"]:
            values = dict(zip(case["joints"], s["q"]))
            q = configuration(model, values)
            v = np.array([s["qd"][k] for k in order])
            a = np.array([s["qdd"][k] for k in order])
            tau = pin.rnea(model, data, q, v, a)
            ours = np.array([s["tau"][k] for k in order])
            worst = max(worst, np.max(np.abs(tau - ours)) / max(np.max(np.abs(tau)), 1e-300))
        print(f"{case['arm']}: {len(case['states'])} states, {len(names)} joints, "
              f"{len(lock_ids)} locked; largest relative torque difference {worst:.2e}")
        worst_all = max(worst_all, worst)
    if not worst_all <= tol:
        print(f"FAIL: {worst_all:.3e} > {tol:.1e}")
        sys.exit(1)


if __name__ == "__main__":
    if sys.argv[1] == "scenarios":
        scenarios(sys.argv[2])
    elif sys.argv[1] == "compare":
        compare(sys.argv[2], float(sys.argv[3]))
    else:
        sys.exit(__doc__)
