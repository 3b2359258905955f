"""Trajectories made by real peers, written as users bring them, and an independent reference
for what ros2_control does with them.

Peers: Ruckig (jerk-limited, time-synchronised multi-joint motions, rest to rest between via
points) and TOPP-RA (time-optimal parametrisation of a spline path under velocity and
acceleration limits). Writers: PyYAML in `ros2 topic echo`'s layout (ros2cli's
message_to_yaml is yaml.dump of the message's fields), the csv module, and mcap-ros2-support's
rosbag2 writer (CDR, profile ros2) -- none of them armcheck's code.

The reference is ros2_controllers' Trajectory::interpolate_between_points transcribed into numpy
(coefficients in t - t_i, as the controller has them), with the start from rest before a first
time_from_start above 0, and the exact maxima of each segment's derivatives from numpy's
polynomial roots. Nothing here comes from armcheck.

Usage:
  peer_trajectories.py make OUT_DIR        writes the peers' files and OUT_DIR/reference.json
  peer_trajectories.py maxima FILE.json    FILE.json: {"time": [...], "positions": [[...]], ...}
  peer_trajectories.py sample FILE.json T.json   the interpolant at the times in T.json
"""

import csv
import json
import math
import os
import sys

import numpy as np

# The UR5e's joint names as Universal Robots' own description (and MoveIt) has them; the
# shipped URDF names them joint1..joint6, so the scenarios map them.
UR_NAMES = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
]

# The via points of scenarios/ur5e-six-points.toml.
VIA = [
    [0.0, -1.57, 1.57, -1.57, -1.57, 0.0],
    [0.8, -1.2, 1.9, -2.2, -1.57, 0.8],
    [1.6, -0.9, 1.4, -2.0, -1.2, 1.6],
    [2.2, -1.4, 2.2, -2.4, -1.57, 2.4],
    [1.2, -1.8, 1.2, -1.0, -1.9, 1.0],
    [0.0, -1.57, 1.57, -1.57, -1.57, 0.0],
]

# The peers' limits (rad/s, rad/s^2, rad/s^3), the same for every joint.
V_MAX, A_MAX, J_MAX = 1.5, 4.0, 40.0


# --------------------------------------------------------------------------------------------
# ros2_control's interpolation (joint_trajectory_controller, Trajectory::interpolate_between_points)


def segment_coefficients(q0, v0, a0, q1, v1, a1, T, kind):
    """Coefficients c[0..5] in tau = t - t_i, exactly as the controller computes them."""
    c = np.zeros(6)
    c[0] = q0
    if kind == "linear":
        c[1] = (q1 - q0) / T
    elif kind == "cubic":
        c[1] = v0
        c[2] = (-3.0 * q0 + 3.0 * q1 - 2.0 * v0 * T - v1 * T) / T**2
        c[3] = (2.0 * q0 - 2.0 * q1 + v0 * T + v1 * T) / T**3
    else:
        c[1] = v0
        c[2] = 0.5 * a0
        c[3] = (-20.0 * q0 + 20.0 * q1 - 3.0 * a0 * T**2 + a1 * T**2 - 12.0 * v0 * T - 8.0 * v1 * T) / (2.0 * T**3)
        c[4] = (30.0 * q0 - 30.0 * q1 + 3.0 * a0 * T**2 - 2.0 * a1 * T**2 + 16.0 * v0 * T + 14.0 * v1 * T) / (2.0 * T**4)
        c[5] = (-12.0 * q0 + 12.0 * q1 - a0 * T**2 + a1 * T**2 - 6.0 * v0 * T - 6.0 * v1 * T) / (2.0 * T**5)
    return c


def segments(points):
    """[(t0, T, kind, coeffs per joint)] of a trajectory {time, positions, velocities?,
    accelerations?} (per point lists, None where a point has no such field)."""
    t = points["time"]
    q = points["positions"]
    n = len(q[0])
    vel = points.get("velocities") or [None] * len(t)
    acc = points.get("accelerations") or [None] * len(t)
    ends = []
    if t[0] > 0.0:
        # From rest at the first point (zero velocity/acceleration where it gives them).
        ends.append((0.0, q[0], None if vel[0] is None else [0.0] * n, None if acc[0] is None else [0.0] * n))
    for k in range(len(t)):
        ends.append((t[k], q[k], vel[k], acc[k]))
    out = []
    for (ta, qa, va, aa), (tb, qb, vb, ab) in zip(ends, ends[1:]):
        T = tb - ta
        has_v = va is not None and vb is not None
        has_a = aa is not None and ab is not None
        kind = "quintic" if has_v and has_a else ("cubic" if has_v else "linear")
        coeffs = []
        for j in range(n):
            coeffs.append(
                segment_coefficients(
                    qa[j], va[j] if has_v else 0.0, aa[j] if has_a else 0.0,
                    qb[j], vb[j] if has_v else 0.0, ab[j] if has_a else 0.0, T, kind,
                )
            )
        out.append((ta, T, kind, coeffs))
    return out


def sample(points, times):
    """q, v, a of every joint at each time (clamped to the trajectory's span): the segment's
    polynomial in t - t_i and its derivatives, by Horner's rule."""
    segs = segments(points)
    starts = np.array([s[0] for s in segs])
    out = {"q": [], "v": [], "a": []}
    for t in times:
        i = max(0, min(len(segs) - 1, int(np.searchsorted(starts, t, side="right")) - 1))
        ta, T, _, coeffs = segs[i]
        tau = min(max(t - ta, 0.0), T)
        qs, vs, as_ = [], [], []
        for c in coeffs:
            q = v = a = 0.0
            for k in range(5, -1, -1):
                q = q * tau + c[k]
            for k in range(5, 0, -1):
                v = v * tau + k * c[k]
            for k in range(5, 1, -1):
                a = a * tau + k * (k - 1) * c[k]
            qs.append(float(q))
            vs.append(float(v))
            as_.append(float(a))
        out["q"].append(qs)
        out["v"].append(vs)
        out["a"].append(as_)
    return out


def derivative(c, order):
    """Coefficients (lowest first) of the order-th derivative of sum c[k] tau^k."""
    out = list(c)
    for _ in range(order):
        out = [k * out[k] for k in range(1, len(out))] or [0.0]
    return out


def horner(c, x):
    y = 0.0
    for a in reversed(c):
        y = y * x + a
    return y


def extremum_candidates(f, T):
    """0, T and the real roots of f' inside (0, T) (numpy's companion-matrix roots)."""
    df = derivative(f, 1)
    while len(df) > 1 and df[-1] == 0.0:
        df = df[:-1]
    cands = [0.0, T]
    if len(df) >= 2:
        for r in np.roots(df[::-1]):
            if abs(r.imag) < 1e-9 * max(1.0, T) and 0.0 < r.real < T:
                cands.append(r.real)
    return cands


def maxima(points):
    """Per joint, the exact max |v|, |a|, |jerk| of the interpolant over its segments (ends and
    the real roots of the next derivative inside), and whether a jump makes one unbounded."""
    segs = segments(points)
    n = len(segs[0][3])
    best = {"velocity": [0.0] * n, "acceleration": [0.0] * n, "jerk": [0.0] * n}
    for (_, T, _, coeffs) in segs:
        for j, c in enumerate(coeffs):
            for order, name in [(1, "velocity"), (2, "acceleration"), (3, "jerk")]:
                f = derivative(c, order)
                value = max(abs(horner(f, x)) for x in extremum_candidates(f, T))
                best[name][j] = max(best[name][j], value)
    # Jumps at knots (the start from rest included): the next derivative is unbounded. A jump
    # counts beyond 1e-9 of the joint's largest |value| at any knot.
    scale_v = [0.0] * n
    scale_a = [0.0] * n
    for (_, T, _, coeffs) in segs:
        for j, c in enumerate(coeffs):
            for x in (0.0, T):
                scale_v[j] = max(scale_v[j], abs(horner(derivative(c, 1), x)))
                scale_a[j] = max(scale_a[j], abs(horner(derivative(c, 2), x)))
    prev = None
    for (ta, T, kind, coeffs) in segs:
        for j, c in enumerate(coeffs):
            if prev is None:
                left_v, left_a = 0.0, 0.0
            else:
                pc, pT = prev[3][j], prev[1]
                left_v, left_a = horner(derivative(pc, 1), pT), horner(derivative(pc, 2), pT)
            dv = horner(derivative(c, 1), 0.0) - left_v
            da = horner(derivative(c, 2), 0.0) - left_a
            # Hermite interpolation matches the derivatives it is given at both ends: only a
            # side that does not (linear: velocity; linear or cubic: acceleration), or the
            # start from rest, can jump.
            kinds = {kind} if prev is None else {kind, prev[2]}
            may_v = prev is None or "linear" in kinds
            may_a = prev is None or bool(kinds & {"linear", "cubic"})
            if may_v and dv != 0.0 and abs(dv) > 1e-9 * scale_v[j]:
                best["acceleration"][j] = math.inf
                best["jerk"][j] = math.inf
            if may_a and da != 0.0 and abs(da) > 1e-9 * scale_a[j]:
                best["jerk"][j] = math.inf
        prev = (ta, T, kind, coeffs)
    return best


# --------------------------------------------------------------------------------------------
# The peers


def ruckig_motion():
    """Ruckig, rest to rest through VIA: a list of (duration, Trajectory) per leg."""
    from ruckig import InputParameter, Result, Ruckig, Synchronization, Trajectory

    n = len(VIA[0])
    legs = []
    for a, b in zip(VIA, VIA[1:]):
        otg = Ruckig(n)
        inp = InputParameter(n)
        inp.current_position = a
        inp.current_velocity = [0.0] * n
        inp.current_acceleration = [0.0] * n
        inp.target_position = b
        inp.target_velocity = [0.0] * n
        inp.target_acceleration = [0.0] * n
        inp.max_velocity = [V_MAX] * n
        inp.max_acceleration = [A_MAX] * n
        inp.max_jerk = [J_MAX] * n
        # Rest to rest, every joint on one straight line in joint space: phase synchronisation
        # gives all joints the same switch times (time synchronisation staggers them by
        # microseconds, which no file's nanosecond times can resolve).
        inp.synchronization = Synchronization.Phase
        traj = Trajectory(n)
        result = otg.calculate(inp, traj)
        assert result == Result.Working, result
        legs.append(traj)
    return legs


def ruckig_at(legs, t):
    """p, v, a of every joint at global time t."""
    for traj in legs:
        if t <= traj.duration or traj is legs[-1]:
            p, v, a = traj.at_time(min(t, traj.duration))
            return list(p), list(v), list(a)
        t -= traj.duration
    raise AssertionError("unreachable")


def ruckig_sampled(rate):
    """Ruckig sampled at `rate` Hz (and at its end), with positions, velocities, accelerations."""
    legs = ruckig_motion()
    total = sum(t.duration for t in legs)
    times = [k / rate for k in range(int(math.floor(total * rate)) + 1)]
    if times[-1] < total - 1e-12:
        times.append(total)
    return times, legs


def ruckig_switches():
    """Ruckig at every switch time of every joint's profile: between two of them every joint's
    jerk is constant, so a quintic Hermite through p, v, a reproduces the motion exactly."""
    legs = ruckig_motion()
    times = []
    offset = 0.0
    for traj in legs:
        local = {0.0, traj.duration}
        for profiles in traj.profiles:
            for prof in profiles:
                t = prof.brake.duration
                local.add(t)
                for d in prof.t:
                    t += d
                    local.add(min(t, traj.duration))
        for t in sorted(local):
            g = offset + t
            if not times or g > times[-1] + 1e-9:
                times.append(g)
        offset += traj.duration
    return times, legs


def toppra_motion():
    """TOPP-RA on a cubic-spline path through VIA, at the peers' velocity and acceleration
    limits; its output spline (a scipy CubicSpline through its gridpoints)."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("WARNING")
    n = len(VIA[0])
    ss = np.linspace(0.0, 1.0, len(VIA))
    path = ta.SplineInterpolator(ss, np.array(VIA), bc_type="clamped")
    vlim = np.array([[-V_MAX, V_MAX]] * n)
    alim = np.array([[-A_MAX, A_MAX]] * n)
    instance = algo.TOPPRA(
        [constraint.JointVelocityConstraint(vlim), constraint.JointAccelerationConstraint(alim)],
        path,
        gridpoints=np.linspace(0.0, 1.0, 201),
        parametrizer="ParametrizeSpline",
    )
    traj = instance.compute_trajectory(0.0, 0.0)
    assert traj is not None, "TOPP-RA found no parametrisation"
    return traj


# --------------------------------------------------------------------------------------------
# Writers


def message(names, times, q, v, a):
    """A trajectory_msgs/JointTrajectory as a dict of its fields, in order (an empty array is
    a field not given)."""

    def duration(t):
        ns = int(round(t * 1e9))
        return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}

    return {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
        "joint_names": list(names),
        "points": [
            {
                "positions": [float(x) for x in q[k]],
                "velocities": [] if v is None else [float(x) for x in v[k]],
                "accelerations": [] if a is None else [float(x) for x in a[k]],
                "effort": [],
                "time_from_start": duration(times[k]),
            }
            for k in range(len(times))
        ],
    }


def write_yaml(path, names, times, q, v, a):
    import yaml

    with open(path, "w") as f:
        # ros2cli's message_to_yaml: yaml.dump of the fields in order, then `---`; libyaml's
        # emitter where PyYAML has it: the same text, faster.
        dumper = getattr(yaml, "CDumper", yaml.Dumper)
        f.write(yaml.dump(message(names, times, q, v, a), Dumper=dumper, allow_unicode=True, width=1 << 30, sort_keys=False))
        f.write("---\n")


def write_csv(path, names, times, q, v, a):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        header = ["time"] + list(names)
        if v is not None:
            header += [f"{n}.velocity" for n in names]
        if a is not None:
            header += [f"{n}.acceleration" for n in names]
        w.writerow(header)
        for k, t in enumerate(times):
            ns = int(round(t * 1e9))
            row = [repr(ns // 1_000_000_000 + (ns % 1_000_000_000) * 1e-9)] + [repr(float(x)) for x in q[k]]
            if v is not None:
                row += [repr(float(x)) for x in v[k]]
            if a is not None:
                row += [repr(float(x)) for x in a[k]]
            w.writerow(row)


MSGDEF = """std_msgs/Header header
string[] joint_names
JointTrajectoryPoint[] points
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: trajectory_msgs/JointTrajectoryPoint
float64[] positions
float64[] velocities
float64[] accelerations
float64[] effort
builtin_interfaces/Duration time_from_start
================================================================================
MSG: builtin_interfaces/Duration
int32 sec
uint32 nanosec
"""


def write_bag(path, names, times, q, v, a, topic="/joint_trajectory_controller/joint_trajectory"):
    from mcap_ros2.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef("trajectory_msgs/msg/JointTrajectory", MSGDEF)
        msg = message(names, times, q, v, a)
        w.write_message(topic=topic, schema=schema, message=msg, log_time=0, publish_time=0)
        w.finish()


def rounded(times):
    """The times as a file holds them: whole nanoseconds, read back as armcheck and ROS do."""
    out = []
    for t in times:
        ns = int(round(t * 1e9))
        out.append(ns // 1_000_000_000 + (ns % 1_000_000_000) * 1e-9)
    return out


def make(out_dir):
    os.makedirs(out_dir, exist_ok=True)
    reference = {}

    def emit(stem, times, q, v, a, formats=("yaml", "csv", "mcap")):
        for fmt in formats:
            path = os.path.join(out_dir, f"{stem}.{fmt}")
            {"yaml": write_yaml, "csv": write_csv, "mcap": write_bag}[fmt](path, UR_NAMES, times, q, v, a)
        points = {
            "time": rounded(times),
            "positions": q,
            "velocities": v,
            "accelerations": a,
        }
        reference[stem] = maxima(points)

    # Every state is taken at the time the file holds (whole nanoseconds): data sampled at
    # unrounded times would not be the motion between the file's times.
    # Ruckig sampled at 1 kHz: its switch times fall between samples.
    times, legs = ruckig_sampled(1000.0)
    times = rounded(times)
    pva = [ruckig_at(legs, t) for t in times]
    emit("ruckig-1khz", times, [s[0] for s in pva], [s[1] for s in pva], [s[2] for s in pva])
    # Ruckig at its switch times: exactly the peer's motion.
    times, legs = ruckig_switches()
    times = rounded(times)
    pva = [ruckig_at(legs, t) for t in times]
    emit("ruckig-switches", times, [s[0] for s in pva], [s[1] for s in pva], [s[2] for s in pva])
    # The same switches, positions only: ros2_control interpolates linearly.
    emit("ruckig-positions-only", times, [s[0] for s in pva], None, None, formats=("yaml", "csv"))
    # Positions and velocities: cubic Hermite, its acceleration jumping at the points.
    emit("ruckig-cubic", times, [s[0] for s in pva], [s[1] for s in pva], None, formats=("yaml", "csv"))
    # TOPP-RA's spline at its gridpoints and between, at 100 Hz.
    traj = toppra_motion()
    total = float(traj.duration)
    times = [k / 100.0 for k in range(int(math.floor(total * 100.0)) + 1)]
    if times[-1] < total - 1e-12:
        times.append(total)
    times = rounded(times)
    ts = np.array(times)
    q = traj(ts).tolist()
    v = traj(ts, 1).tolist()
    a = traj(ts, 2).tolist()
    # TOPP-RA's spline does not end exactly at rest in floating point; its end is.
    v[-1] = [0.0] * len(v[-1])
    emit("toppra-100hz", times, q, v, a)
    reference["_peer_limits"] = {"velocity": V_MAX, "acceleration": A_MAX, "jerk": J_MAX}
    with open(os.path.join(out_dir, "reference.json"), "w") as f:
        json.dump(finite_or_null(reference), f, indent=1)


def finite_or_null(x):
    """JSON has no infinity: an unbounded maximum is null, as in armcheck's reports."""
    if isinstance(x, dict):
        return {k: finite_or_null(v) for k, v in x.items()}
    if isinstance(x, list):
        return [finite_or_null(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def main():
    cmd = sys.argv[1]
    if cmd == "make":
        make(sys.argv[2])
    elif cmd == "maxima":
        with open(sys.argv[2]) as f:
            print(json.dumps(finite_or_null(maxima(json.load(f)))))
    elif cmd == "sample":
        with open(sys.argv[2]) as f:
            points = json.load(f)
        with open(sys.argv[3]) as f:
            times = json.load(f)
        print(json.dumps(sample(points, times)))
    else:
        raise SystemExit(__doc__)


if __name__ == "__main__":
    main()
