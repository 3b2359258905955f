"""Rebuilds a run's planned torques from its MCAP file alone, with independent dynamics.

Reads the scenario (the `scenario` metadata record, TOML) for the arm, and every `/control`
message with the `mcap` reader and its protobuf decoder; computes the inverse dynamics
of each planned state with the numpy model of `tests/reference/tight_family.py` (shares no code
with armcheck; Pinocchio for a URDF arm; plus `[arm] armature` x acceleration) and compares it
with the recorded feedforward torque. Prints the largest error
relative to each joint's largest torque and exits 1 above the bound.

usage: python rebuild_torques.py FILE.mcap [BOUND]
"""

import json
import pathlib
import sys
import tomllib

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "reference"))
from tight_family import torques  # noqa: E402
from urdf_arm import configuration  # noqa: E402



def urdf_torques(arm, q, qd, qdd):
    """A URDF arm's torques by Pinocchio's RNEA on the URDF (shipped under scenarios/)."""
    import pinocchio as pin
    model = pin.buildModelFromUrdf(str(pathlib.Path("scenarios") / arm["urdf"]))
    g = arm.get("gravity", 9.81)
    model.gravity.linear = np.array(g if isinstance(g, list) else [0.0, 0.0, -g])
    data = model.createData()
    out = np.zeros_like(q)
    for k in range(q.shape[1]):
        out[:, k] = pin.rnea(model, data, configuration(model, q[:, k]), qd[:, k], qdd[:, k])
    return out

def main() -> int:
    path = sys.argv[1]
    bound = float(sys.argv[2]) if len(sys.argv) > 2 else 1e-12
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        scenario = None
        for record in reader.iter_metadata():
            if record.name == "scenario":
                scenario = tomllib.loads(record.metadata["toml"])
        steps = [m for _, _, _, m in reader.iter_decoded_messages(topics=["/control"])]
    if scenario is None:
        print("no scenario metadata")
        return 1
    q = np.array([m.planned.position for m in steps]).T
    qd = np.array([m.planned.velocity for m in steps]).T
    qdd = np.array([m.planned.acceleration for m in steps]).T
    recorded = np.array([m.torque.feedforward for m in steps]).T
    if "urdf" in scenario["arm"]:
        rebuilt = urdf_torques(scenario["arm"], q, qd, qdd)
    else:
        arm = {"gravity": scenario["arm"].get("gravity", 0.0), "links": scenario["arm"]["links"]}
        rebuilt = torques(arm, q, qd, qdd)
    # Each drive's reflected inertia (`[arm] armature`) adds armature x acceleration.
    armature = np.broadcast_to(np.array(scenario["arm"].get("armature", 0.0), dtype=float), (q.shape[0],))
    rebuilt = rebuilt + armature[:, None] * qdd
    scale = np.maximum(np.abs(recorded).max(axis=1), 1e-300)
    rel = (np.abs(rebuilt - recorded).max(axis=1) / scale).max()
    print(f"{pathlib.Path(path).name}: {len(steps)} states, largest torque error {rel:.3e} of each joint's largest torque")
    return 0 if rel <= bound else 1


if __name__ == "__main__":
    sys.exit(main())
