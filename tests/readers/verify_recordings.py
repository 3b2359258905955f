"""Checks armcheck's recordings with independent readers: `rerun rrd verify` on every .rrd, and
the `mcap` package on every .mcap (topics, one message per control step, Foxglove schema names,
metadata, and the max tracking error recomputed from the recorded states against the JSON
summary). Usage: verify_recordings.py DIR RERUN_EXECUTABLE. Prints 'N passed, M failed'."""

import json
import math
import pathlib
import subprocess
import sys

from mcap.reader import make_reader

STATE_TOPICS = ["/planned/state", "/simulated/state", "/torque", "/tracking_error"]
TOPICS = STATE_TOPICS + ["/limits", "/knots", "/tf", "/scene"]
SCHEMAS = {"/tf": "foxglove.FrameTransforms", "/scene": "foxglove.SceneUpdate"}
GEOMETRY_RATE = 25.0  # Hz, as documented in src/record/mcap.rs
# Recordings are lossless: the maximum recomputed from the recorded angles is the summary's,
# to the last bit (rad).
TRACKING_TOL = 0.0
SCENE_ARRAYS = ["metadata", "arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"]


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
        for topic in STATE_TOPICS:
            n = counts.get(channels[topic].id, 0) if topic in channels else 0
            if n != steps:
                problems.append(f"{path.name}: {topic} has {n} messages for {steps} control steps")
        decimate = round(summary["sim"]["control_rate"] / GEOMETRY_RATE)
        expected_geometry = len(range(0, steps, decimate)) + (0 if (steps - 1) % decimate == 0 else 1)
        n_tf = counts.get(channels["/tf"].id, 0) if "/tf" in channels else 0
        if n_tf != expected_geometry:
            problems.append(f"{path.name}: /tf has {n_tf} messages, expected {expected_geometry} at {GEOMETRY_RATE} Hz")
        n_limits = counts.get(channels["/limits"].id, 0) if "/limits" in channels else 0
        if n_limits != 2:
            problems.append(f"{path.name}: /limits has {n_limits} messages, expected 2 (start and end)")
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        if "scenario" not in meta or "toml" not in meta["scenario"]:
            problems.append(f"{path.name}: no scenario metadata")
        if "summary" not in meta or json.loads(meta["summary"]["json"])["total_time"] != total_time:
            problems.append(f"{path.name}: no or wrong summary metadata")
        planned, simulated = {}, {}
        scene_ok = True
        tip_points = {}
        for schema, channel, message in reader.iter_messages(topics=["/planned/state", "/simulated/state", "/scene"]):
            data = json.loads(message.data)
            if channel.topic == "/scene":
                for e in data["entities"]:
                    scene_ok &= all(isinstance(e.get(k), list) for k in SCENE_ARRAYS)
                    if e["id"].endswith("_tip_path") and message.log_time == 0:
                        tip_points[e["id"]] = len(e["lines"][0]["points"])
                continue
            if message.log_time != round(data["t"] * 1e9):
                problems.append(f"{path.name}: log time {message.log_time} is not the simulation time {data['t']}")
                break
            (planned if channel.topic == "/planned/state" else simulated)[message.log_time] = data
        if not scene_ok:
            problems.append(f"{path.name}: a SceneUpdate entity lacks a required array field")
        # The tip paths, at t = 0 for the whole run: one point per geometry frame.
        for arm in ["planned", "simulated"]:
            got = tip_points.get(f"{arm}_tip_path")
            if got != len(range(0, steps, decimate)):
                problems.append(f"{path.name}: {arm} tip path has {got} points, expected {len(range(0, steps, decimate))}")
        # File order is log-time order, but for the tip paths (log time 0, written last).
        last = 0
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.topic == "/scene" and message.log_time == 0 and b"_tip_path" in message.data:
                continue
            if message.log_time < last:
                problems.append(f"{path.name}: {channel.topic} at {message.log_time} ns after {last} ns")
                break
            last = message.log_time
    n = len(summary["sim"]["max_tracking_error"])
    worst = [0.0] * n
    for t, p in planned.items():
        if p["t"] > total_time + 1e-12:
            continue
        s = simulated[t]
        for j in range(n):
            worst[j] = max(worst[j], abs(p["position"][j] - s["position"][j]))
    for j in range(n):
        want = summary["sim"]["max_tracking_error"][j]
        if not math.isclose(worst[j], want, rel_tol=TRACKING_TOL, abs_tol=TRACKING_TOL):
            problems.append(f"{path.name}: joint {j + 1} max tracking error {worst[j]} recomputed, {want} in the summary")
    return problems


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
