"""An independent closed loop for armcheck's Monte Carlo samples: MuJoCo's plant and its own
inverse dynamics, the same computed-torque law, latency and zero-order hold.

Argument: a JSON spec with the planar arm (`links`: length, mass, com, inertia, about z,
no gravity), `control_rate`, `natural_frequency`, `damping_ratio`, `torque` limits, the plan as
a CSV resampled at the control rate (`trajectory`: time, positions, velocities,
accelerations, as `armcheck plan --export FILE.csv --export-rate HZ` writes it), `plan_time`,
and `samples`: each sample's index and parameters (mass_scale, inertia_scale, payload,
viscous_friction, initial_offset, delay; no noise, no Coulomb friction: MuJoCo's frictionloss
is a soft constraint, not armcheck's regularised Coulomb law). Prints one JSON object: per
sample index, each joint's max |tracking error| while the plan runs.

The plant is the arm with each sample's mismatch (masses and inertias scaled, a point payload
at the tip), viscous joint damping, integrated by RK4 at SUBSTEPS steps per control period;
the controller is tau = M(q)(qdd_d + Kd e' + Kp e) + C(q, qd) qd by mj_inverse on the
nominal model, clamped to the torque limits, applied `delay` control steps late (the first
command until then), held over each period."""
import csv
import json
import sys

import mujoco
import numpy as np

# RK4 steps per control period: a 50 us step at 1 kHz (converged: halving it changes the
# errors by less than 1e-3 of themselves on the shipped spec).
SUBSTEPS = 20


def model_xml(links, dt, mass_scale, inertia_scale, payload, damping):
    """The planar chain as MJCF: hinges about z, each link's mass at its centre of mass."""
    def body(j):
        if j == len(links):
            if payload > 0.0:
                return (f'<body name="payload" pos="{links[-1]["length"]!r} 0 0">'
                        f'<inertial pos="0 0 0" mass="{payload!r}" diaginertia="1e-12 1e-12 1e-12"/></body>')
            return ""
        link = links[j]
        m = link["mass"] * mass_scale[j]
        inertia = max(link["inertia"] * inertia_scale[j], 1e-12)
        pos = "0 0 0" if j == 0 else f'{links[j - 1]["length"]!r} 0 0'
        return (f'<body name="l{j}" pos="{pos}">'
                f'<joint name="j{j}" type="hinge" axis="0 0 1" damping="{damping[j]!r}"/>'
                f'<inertial pos="{link["com"]!r} 0 0" mass="{m!r}" diaginertia="{inertia!r} {inertia!r} {inertia!r}"/>'
                + body(j + 1) + "</body>")
    return (f'<mujoco><option timestep="{dt / SUBSTEPS!r}" gravity="0 0 0" integrator="RK4">'
            '<flag contact="disable" constraint="disable"/></option>'
            f"<worldbody>{body(0)}</worldbody></mujoco>")


def read_plan(path, n):
    with open(path) as f:
        rows = list(csv.reader(f))
    data = np.array([[float(x) for x in r] for r in rows[1:]])
    return data[:, 0], data[:, 1:1 + n], data[:, 1 + n:1 + 2 * n], data[:, 1 + 2 * n:1 + 3 * n]


def run(spec, sample):
    links = spec["links"]
    n = len(links)
    dt = 1.0 / spec["control_rate"]
    p = sample["parameters"]
    per_joint = lambda key, default: p.get(key, [default] * n)
    plant = mujoco.MjModel.from_xml_string(model_xml(
        links, dt, per_joint("mass_scale", 1.0), per_joint("inertia_scale", 1.0),
        p.get("payload", 0.0), per_joint("viscous_friction", 0.0)))
    nominal = mujoco.MjModel.from_xml_string(model_xml(links, dt, [1.0] * n, [1.0] * n, 0.0, [0.0] * n))
    pd, nd = mujoco.MjData(plant), mujoco.MjData(nominal)
    times, q_d, qd_d, qdd_d = spec["plan"]
    plan_time = spec["plan_time"]
    kp = spec["natural_frequency"] ** 2
    kd = 2.0 * spec["damping_ratio"] * spec["natural_frequency"]
    limit = np.array(spec["torque"])
    delay = int(p.get("delay", 0))
    pd.qpos[:] = q_d[0] + np.array(per_joint("initial_offset", 0.0))
    pd.qvel[:] = 0.0
    queue = []
    worst = np.zeros(n)
    steps = int(round(plan_time / dt)) + 1
    for k in range(steps):
        t = k * dt
        if t > plan_time + 1e-12:
            break
        i = int(np.argmin(np.abs(times - t)))
        q, qd = pd.qpos.copy(), pd.qvel.copy()
        e = q_d[i] - q
        worst = np.maximum(worst, np.abs(e))
        nd.qpos[:] = q
        nd.qvel[:] = qd
        nd.qacc[:] = qdd_d[i] + kd * (qd_d[i] - qd) + kp * e
        mujoco.mj_inverse(nominal, nd)
        tau = np.clip(nd.qfrc_inverse.copy(), -limit, limit)
        if not queue:
            queue = [tau] * delay
        queue.append(tau)
        acting = queue.pop(0)
        pd.qfrc_applied[:] = acting
        for _ in range(SUBSTEPS):
            mujoco.mj_step(plant, pd)
    return worst.tolist()


def main():
    with open(sys.argv[1]) as f:
        spec = json.load(f)
    spec["plan"] = read_plan(spec["trajectory"], len(spec["links"]))
    out = {str(s["index"]): run(spec, s) for s in spec["samples"]}
    print(json.dumps(out))


main()
