"""Checks armcheck's recordings with independent readers: `rerun rrd verify` on every .rrd, and
the `mcap` package with its protobuf decoder (`mcap-protobuf-support`, which builds each message
class from the schema's descriptor set) on every .mcap: topics, one message per control step,
Foxglove schema names, metadata, the scene, and the max tracking error recomputed from the
recorded states against the JSON summary. Usage: verify_recordings.py DIR RERUN_EXECUTABLE.
Prints 'N passed, M failed'."""

import json
import math
import pathlib
import subprocess
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

TOPICS = ["/control", "/limits", "/knots", "/tf", "/scene"]
SCHEMAS = {
    "/control": "armcheck.ControlStep",
    "/limits": "armcheck.Limits",
    "/knots": "armcheck.Knot",
    "/tf": "foxglove.FrameTransforms",
    "/scene": "foxglove.SceneUpdate",
}
GEOMETRY_RATE = 25.0  # Hz, as documented in src/record/mcap.rs
# Recordings are lossless: the maximum recomputed from the recorded angles is the summary's,
# to the last bit (rad).
TRACKING_TOL = 0.0


def check_mcap(path: pathlib.Path) -> list[str]:
    problems = []
    summary = json.loads(path.with_suffix(".json").read_text())
    steps = summary["sim"]["steps"]
    total_time = summary["total_time"]
    with open(path, "rb") as f:
        reader = make_reader(f)
        s = reader.get_summary()
        channels = {c.topic: c for c in s.channels.values()}
        for topic in TOPICS:
            if topic not in channels:
                problems.append(f"{path.name}: no topic {topic}")
        for topic, name in SCHEMAS.items():
            got = s.schemas[channels[topic].schema_id].name if topic in channels else None
            if got != name:
                problems.append(f"{path.name}: {topic} has schema {got}, not {name}")
        counts = s.statistics.channel_message_counts
        n = counts.get(channels["/control"].id, 0) if "/control" in channels else 0
        if n != steps:
            problems.append(f"{path.name}: /control has {n} messages for {steps} control steps")
        decimate = round(summary["sim"]["control_rate"] / GEOMETRY_RATE)
        expected_geometry = len(range(0, steps, decimate)) + (0 if (steps - 1) % decimate == 0 else 1)
        n_tf = counts.get(channels["/tf"].id, 0) if "/tf" in channels else 0
        if n_tf != expected_geometry:
            problems.append(f"{path.name}: /tf has {n_tf} messages, expected {expected_geometry} at {GEOMETRY_RATE} Hz")
        for topic, want in [("/limits", 2), ("/scene", 1)]:
            got = counts.get(channels[topic].id, 0) if topic in channels else 0
            if got != want:
                problems.append(f"{path.name}: {topic} has {got} messages, expected {want}")
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        if "scenario" not in meta or "toml" not in meta["scenario"]:
            problems.append(f"{path.name}: no scenario metadata")
        if "summary" not in meta or json.loads(meta["summary"]["json"])["total_time"] != total_time:
            problems.append(f"{path.name}: no or wrong summary metadata")
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        n_joints = len(summary["sim"]["max_tracking_error"])
        joints = expected_joint_names(meta.get("scenario", {}).get("toml", ""), n_joints)
        worst = [0.0] * n_joints
        end_ns = round(total_time * 1e9)
        for schema, channel, message, step in reader.iter_decoded_messages(topics=["/control", "/scene"]):
            if channel.topic == "/scene":
                ids = {e.id: e for e in step.entities}
                links = [f"{arm}/link{j + 1}" for arm in ["plan", "sim"] for j in range(n_joints)]
                missing = [i for i in links + ["via_points", "planned_tip_path", "simulated_tip_path"] if i not in ids]
                if missing:
                    problems.append(f"{path.name}: the scene lacks {missing}")
                for link in links:
                    if link in ids and not (ids[link].frame_locked and ids[link].frame_id == link):
                        problems.append(f"{path.name}: {link} is not locked to its frame")
                # The tip paths, for the whole run: one point per geometry frame.
                for arm in ["planned", "simulated"]:
                    e = ids.get(f"{arm}_tip_path")
                    got = len(e.lines[0].points) if e is not None and e.lines else None
                    if got != len(range(0, steps, decimate)):
                        problems.append(f"{path.name}: {arm} tip path has {got} points, expected {len(range(0, steps, decimate))}")
                continue
            if list(step.joints) != joints:
                problems.append(f"{path.name}: joints {list(step.joints)} at {message.log_time} ns")
                break
            sizes = [len(step.planned.position), len(step.planned.velocity), len(step.planned.acceleration),
                     len(step.simulated.position), len(step.simulated.velocity), len(step.torque.feedforward),
                     len(step.torque.commanded), len(step.torque.applied), len(step.torque.saturated),
                     len(step.tracking_error)]
            if sizes != [n_joints] * len(sizes):
                problems.append(f"{path.name}: array sizes {sizes} at {message.log_time} ns")
                break
            # The recorded error is planned - simulated position, to the bit.
            diff = [p - q for p, q in zip(step.planned.position, step.simulated.position)]
            if list(step.tracking_error) != diff:
                problems.append(f"{path.name}: tracking_error {list(step.tracking_error)} is not planned - simulated {diff} at {message.log_time} ns")
                break
            if message.log_time > end_ns:
                continue
            for j in range(n_joints):
                worst[j] = max(worst[j], abs(diff[j]))
        # File order is log-time order, but for the scene (log time 0, written last).
        last = 0
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.topic == "/scene":
                continue
            if message.log_time < last:
                problems.append(f"{path.name}: {channel.topic} at {message.log_time} ns after {last} ns")
                break
            last = message.log_time
    n = n_joints
    for j in range(n):
        want = summary["sim"]["max_tracking_error"][j]
        if not math.isclose(worst[j], want, rel_tol=TRACKING_TOL, abs_tol=TRACKING_TOL):
            problems.append(f"{path.name}: joint {j + 1} max tracking error {worst[j]} recomputed, {want} in the summary")
    return problems



def expected_joint_names(scenario_toml, n_joints):
    """j1..jn for a planar `[arm] links` arm; a URDF arm's moving joints in file order (the
    shipped URDFs list their chain base to tip), read from the URDF with ElementTree."""
    import tomllib
    import xml.etree.ElementTree as ET
    try:
        arm = tomllib.loads(scenario_toml).get("arm", {})
    except tomllib.TOMLDecodeError:
        arm = {}
    if "urdf" not in arm:
        return [f"j{j + 1}" for j in range(n_joints)]
    root = ET.parse(pathlib.Path("scenarios") / arm["urdf"]).getroot()
    return [j.get("name") for j in root.iter("joint") if j.get("type") != "fixed"]

def main() -> int:
    directory, rerun = pathlib.Path(sys.argv[1]), sys.argv[2]
    passed, failed = 0, 0
    rrds = sorted(directory.glob("*.rrd"))
    mcaps = sorted(directory.glob("*.mcap"))
    if not rrds or not mcaps:
        print(f"no recordings in {directory}")
        return 1
    for rrd in rrds:
        r = subprocess.run([rerun, "rrd", "verify", str(rrd)], capture_output=True, text=True)
        if r.returncode == 0:
            passed += 1
        else:
            failed += 1
            print(f"FAIL rerun rrd verify {rrd.name}: {r.stdout}{r.stderr}")
    for m in mcaps:
        problems = check_mcap(m)
        if problems:
            failed += 1
            print("FAIL " + "\nFAIL ".join(problems))
        else:
            passed += 1
    print(f"{passed} passed, {failed} failed")
    return 0 if failed == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
