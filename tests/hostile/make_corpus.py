"""Writes the hostile-input corpus: one defect per file, and manifest.tsv (file, defect,
expected exit code, field named in the error). Run from the repository root:

    python3 tests/hostile/make_corpus.py

The files are committed; `tests/hostile.rs` runs every one through `armcheck run` and checks
the exit code, that an error names its file, line and field, and that nothing panics, aborts
or hangs. Exit 2 is a bad file; 0 and 1 are files that are valid but odd (the run must still
give an honest verdict).
"""

import os

HERE = os.path.dirname(os.path.abspath(__file__))
FILES = os.path.join(HERE, "files")

BASE = """name = "hostile"
angle_unit = "rad"

[arm]
gravity = 9.81
links = [
  { length = 0.30, mass = 30.0, com = 0.15, inertia = 0.225 },
  { length = 0.32, mass = 19.2, com = 0.16, inertia = 0.16 },
]

[path]
points = [
  [-0.1, 2.8],
  [0.2, 0.65],
  [0.9, 1.25],
]

[limits]
velocity = 5.0
acceleration = 20.0
jerk = 30.0
torque = 400.0

[plan]
min_interval = 0.01

[sim]
control_rate = 1000.0

[checks]
max_tracking_error = 1e-3
"""

cases = []


def case(name, defect, text, code, field=""):
    cases.append((name, defect, text, code, field))


def edit(old, new, count=1):
    assert old in BASE, old
    return BASE.replace(old, new, count)


def set_key(table, key, value):
    """BASE with `key = value` set in `[table]` (replacing the key if present)."""
    lines = BASE.split("\n")
    out, in_table, done = [], False, False
    for line in lines:
        if line.startswith("["):
            if in_table and not done:
                out.insert(len(out) - 1 if out and out[-1] == "" else len(out), f"{key} = {value}")
                done = True
            in_table = line.strip() == f"[{table}]"
        if in_table and line.split("=")[0].strip() == key:
            out.append(f"{key} = {value}")
            done = True
            continue
        out.append(line)
    if not done:
        if in_table:
            out.append(f"{key} = {value}")
        else:
            out += [f"[{table}]", f"{key} = {value}", ""]
    return "\n".join(out)


# --- TOML syntax --------------------------------------------------------------------------
case("syntax-unclosed-table", "table header without ]", edit("[path]", "[path"), 2, "path")
case("syntax-unclosed-array", "array never closed", edit("velocity = 5.0", "velocity = [5.0, 5.0"), 2, "limits.velocity")
case("syntax-missing-comma", "array element without comma", edit("[0.2, 0.65],", "[0.2 0.65],"), 2, "path.points")
case("syntax-bare-word", "bare word as value", edit("jerk = 30.0", "jerk = fast"), 2, "limits.jerk")
case("syntax-no-value", "key with no value", edit("jerk = 30.0", "jerk ="), 2, "limits.jerk")
case("syntax-duplicate-key", "key set twice", edit("jerk = 30.0", "jerk = 30.0\njerk = 31.0"), 2, "limits.jerk")
case("syntax-duplicate-table", "table defined twice", BASE + "\n[limits]\ntorque = 1.0\n", 2, "limits")
case("syntax-duplicate-top-key", "top-level key twice", edit('name = "hostile"', 'name = "a"\nname = "b"'), 2, "name")
case("syntax-unterminated-string", "string never closed", edit('name = "hostile"', 'name = "hostile'), 2, "name")
case("syntax-bad-escape", "invalid escape in a string", edit('name = "hostile"', 'name = "bad \\q escape"'), 2, "name")
case("syntax-garbage-line", "a line that is not TOML", edit("[plan]", "this is not toml\n[plan]"), 2)
case("syntax-binary", "binary garbage", "\x00\x01\x02[arm]\x7f", 2)
case("syntax-empty-key", "empty key", edit("jerk = 30.0", "= 30.0"), 2)
case("syntax-table-in-value", "table header inside an array", edit("  [0.2, 0.65],", "  [path]"), 2, "path.points")
case("syntax-inline-table-unclosed", "inline table never closed", edit("{ length = 0.30, mass = 30.0, com = 0.15, inertia = 0.225 },", "{ length = 0.30, mass = 30.0,"), 2, "arm.links")
case("syntax-double-dot-key", "dotted key with an empty part", edit("jerk = 30.0", "jerk..x = 30.0"), 2)
case("syntax-number-trailing-dot", "number with a trailing dot", edit("jerk = 30.0", "jerk = 30."), 2, "limits.jerk")
case("syntax-number-leading-zero", "number with a leading zero", edit("jerk = 30.0", "jerk = 030"), 2, "limits.jerk")
case("syntax-redefined-inline", "key redefines an inline table", edit("[path]", "arm.gravity = 1.0\n[path]"), 2)

# --- missing and unknown -------------------------------------------------------------------
case("missing-arm", "no [arm] table", edit(BASE[BASE.index("[arm]"):BASE.index("[path]")], ""), 2)
case("missing-path", "no [path] table", edit(BASE[BASE.index("[path]"):BASE.index("[limits]")], ""), 2)
case("missing-links", "[arm] without links", edit(BASE[BASE.index("links = ["):BASE.index("[path]")], "\n"), 2, "arm")
case("missing-link-mass", "a link without mass", edit("mass = 19.2, ", ""), 2, "arm.links[1]")
case("missing-points", "[path] without points", edit(BASE[BASE.index("points = ["):BASE.index("[limits]")], "\n"), 2, "path")
case("empty-file", "an empty file", "", 2)
case("only-comments", "nothing but comments", "# nothing here\n", 2)
case("unknown-top-key", "unknown top-level key", edit('angle_unit = "rad"', 'angle_unit = "rad"\ncolour = "red"'), 2, "colour")
case("unknown-table", "unknown table", BASE + "\n[solver]\nfast = true\n", 2, "solver")
case("unknown-arm-key", "unknown key in [arm]", edit("gravity = 9.81", "gravity = 9.81\nbase = 1"), 2, "arm.base")
case("unknown-link-key", "misspelt link key", edit("mass = 19.2", "mas = 19.2"), 2, "arm.links[1].mas")
case("unknown-limit", "unknown limit", edit("jerk = 30.0", "jerk = 30.0\nsnap = 3.0"), 2, "limits.snap")
case("unknown-plan-key", "unknown plan key", edit("min_interval = 0.01", "min_interval = 0.01\nsolver = \"ipopt\""), 2, "plan.solver")
case("unknown-sim-key", "unknown sim key", edit("control_rate = 1000.0", "control_rate = 1000.0\nrate = 1"), 2, "sim.rate")
case("unknown-checks-key", "unknown checks key", edit("max_tracking_error = 1e-3", "max_error = 1e-3"), 2, "checks.max_error")
case("unknown-angle-unit", "angle unit not rad/deg", edit('angle_unit = "rad"', 'angle_unit = "grad"'), 2, "angle_unit")
case("unknown-objective", "objective not time", edit("min_interval = 0.01", "min_interval = 0.01\nobjective = \"energy\""), 2, "plan.objective")
case("unknown-expect", "expect not pass/fail", edit("max_tracking_error = 1e-3", "expect = \"maybe\""), 2, "checks.expect")

# --- wrong types ---------------------------------------------------------------------------
wrong_types = [
    ("name", None, "42", "name"),
    ("description", None, "[1, 2]", "description"),
    ("angle_unit", None, "1", "angle_unit"),
    ("gravity", "arm", '"down"', "arm.gravity"),
    ("links", "arm", "3", "arm.links"),
    ("points", "path", '"a circle"', "path.points"),
    ("velocity", "limits", '"fast"', "limits.velocity"),
    ("acceleration", "limits", "true", "limits.acceleration"),
    ("jerk", "limits", "{ x = 1 }", "limits.jerk"),
    ("torque", "limits", '["a", "b"]', "limits.torque[0]"),
    ("min_interval", "plan", '"0.01"', "plan.min_interval"),
    ("starts", "plan", "1.5", "plan.starts"),
    ("starts", "plan", "-1", "plan.starts"),
    ("seed", "plan", "-3", "plan.seed"),
    ("max_iterations", "plan", "true", "plan.max_iterations"),
    ("torque_samples", "plan", '"4"', "plan.torque_samples"),
    ("intervals", "plan", "0.5", "plan.intervals"),
    ("torque_headroom", "plan", "[0.1]", "plan.torque_headroom"),
    ("time_limit", "plan", '"1 min"', "plan.time_limit"),
    ("trace", "plan", "1", "plan.trace"),
    ("enabled", "sim", '"yes"', "sim.enabled"),
    ("control_rate", "sim", '"1 kHz"', "sim.control_rate"),
    ("substeps", "sim", "2.5", "sim.substeps"),
    ("natural_frequency", "sim", "[40]", "sim.natural_frequency"),
    ("damping_ratio", "sim", "false", "sim.damping_ratio"),
    ("settle_time", "sim", "{ s = 1 }", "sim.settle_time"),
    ("mass_scale", "sim", '"heavier"', "sim.mass_scale"),
    ("inertia_scale", "sim", "[true, false]", "sim.inertia_scale[0]"),
    ("payload", "sim", '"3 kg"', "sim.payload"),
    ("viscous_friction", "sim", "{}", "sim.viscous_friction"),
    ("coulomb_friction", "sim", '"some"', "sim.coulomb_friction"),
    ("position_noise", "sim", "[0.1]", "sim.position_noise"),
    ("velocity_noise", "sim", "true", "sim.velocity_noise"),
    ("initial_offset", "sim", '"0"', "sim.initial_offset"),
    ("seed", "sim", "1.5", "sim.seed"),
    ("max_tracking_error", "checks", '"1 mrad"', "checks.max_tracking_error"),
    ("rms_tracking_error", "checks", "[1e-3]", "checks.rms_tracking_error"),
    ("final_error", "checks", "true", "checks.final_error"),
    ("allow_saturation", "checks", '"no"', "checks.allow_saturation"),
    ("plan_limits", "checks", "0", "checks.plan_limits"),
    ("expect_failures", "checks", '"saturation"', "checks.expect_failures"),
    ("armature", "arm", '"heavy"', "arm.armature"),
    ("armature", "arm", "[true, 1.0]", "arm.armature[0]"),
]
for i, (key, table, value, field) in enumerate(wrong_types):
    if table is None:
        text = "\n".join(
            f"{key} = {value}" if line.split("=")[0].strip() == key else line for line in BASE.split("\n")
        )
        if f"{key} = {value}" not in text:
            text = f"{key} = {value}\n" + BASE
    elif key in ("links", "points", "gravity"):
        start = BASE.index(f"{key} = ")
        end = BASE.index("\n]\n", start) + 2 if BASE[start:].split("\n")[0].endswith("[") else BASE.index("\n", start)
        text = BASE[:start] + f"{key} = {value}" + BASE[end:]
    else:
        text = set_key(table, key, value)
    case(f"type-{i:02d}-{key}", f"{field}: wrong type ({value})", text, 2, field)

# --- values out of range -------------------------------------------------------------------
numeric = [
    ("arm", "gravity", ["-9.81", "nan", "inf", "1e300", "-5e-324"], [0, 1000]),
    ("arm", "armature", ["-1", "nan", "inf", "1e300", "[0.5, -1.0]", "[0.5, nan]"], [0, 1e9]),
    ("plan", "min_interval", ["0", "-0.01", "nan", "inf", "1e300", "5e-324", "1e-9"], None),
    ("plan", "starts", ["0", "65", "1000000000", "18446744073709551615"], None),
    ("plan", "max_iterations", ["0", "1000000000"], None),
    ("plan", "torque_samples", ["0", "65", "1000000000"], None),
    ("plan", "torque_headroom", ["-0.1", "1.0", "0.95", "nan", "inf"], None),
    ("plan", "time_limit", ["0", "-1", "nan", "inf", "1e9"], None),
    ("sim", "control_rate", ["0", "-1000", "1e-3", "5", "1e12", "nan", "inf"], None),
    ("sim", "substeps", ["0", "33", "1000000000"], None),
    ("sim", "natural_frequency", ["0", "-40", "1e9", "nan", "inf", "251"], None),
    ("sim", "damping_ratio", ["0", "-1", "1e9", "nan"], None),
    ("sim", "settle_time", ["-1", "1e15", "1e300", "nan", "inf", "601"], None),
    ("sim", "mass_scale", ["0", "-1", "1e9", "nan", "[1.0, -1.0]"], None),
    ("sim", "inertia_scale", ["-1", "1e9", "inf"], None),
    ("sim", "payload", ["-1", "1e300", "nan"], None),
    ("sim", "viscous_friction", ["-1", "1e300", "[0.1, nan]"], None),
    ("sim", "coulomb_friction", ["-1", "inf"], None),
    ("sim", "position_noise", ["-1", "1e3", "nan"], None),
    ("sim", "velocity_noise", ["-1", "1e6", "inf"], None),
    ("sim", "initial_offset", ["1e300", "nan", "[0.0, 1e4]"], None),
    ("checks", "max_tracking_error", ["0", "-1e-3", "nan", "inf", "1e300"], None),
    ("checks", "rms_tracking_error", ["0", "-1", "nan"], None),
    ("checks", "final_error", ["0", "inf"], None),
    ("limits", "velocity", ["0", "-5", "nan", "inf", "5e-324", "1e300", "[5.0, 0.0]"], None),
    ("limits", "acceleration", ["0", "-20", "nan", "1e-12"], None),
    ("limits", "jerk", ["0", "inf", "5e-324"], None),
    ("limits", "torque", ["0", "-400", "nan", "1e300", "[400.0, -1.0]"], None),
]
for table, key, values, _ in numeric:
    for value in values:
        if table == "arm" and key == "gravity":
            text = edit("gravity = 9.81", f"gravity = {value}")
        else:
            text = set_key(table, key, value)
        # Every list case has its bad entry second.
        index = "[1]" if value.startswith("[") else ""
        slug = value.replace(".", "p").replace("-", "m").replace("[", "").replace("]", "").replace(", ", "_")
        case(f"range-{table}-{key}-{slug}"[:80], f"{table}.{key} = {value}", text, 2, f"{table}.{key}{index}")

# --- links ---------------------------------------------------------------------------------
link = "{ length = 0.32, mass = 19.2, com = 0.16, inertia = 0.16 }"
for field, value in [
    ("length", "0"), ("length", "-0.32"), ("length", "1e300"), ("length", "nan"), ("length", "5e-324"),
    ("mass", "-19.2"), ("mass", "1e300"), ("mass", "inf"),
    ("com", "0.5"), ("com", "-0.5"), ("com", "nan"), ("com", "1e300"),
    ("inertia", "-0.16"), ("inertia", "1e300"), ("inertia", "nan"),
]:
    new = link.replace(f"{field} = {dict(length='0.32', mass='19.2', com='0.16', inertia='0.16')[field]}", f"{field} = {value}")
    case(f"link-{field}-{value.replace('.', 'p').replace('-', 'm')}", f"link 2 {field} = {value}", edit(link, new), 2, f"arm.links[1].{field}")
case("links-none", "links = []", edit(BASE[BASE.index("links = ["):BASE.index("[path]")], "links = []\n\n"), 2, "arm.links")
many_links = "links = [\n" + "\n".join(["  " + link + ","] * 17) + "\n]\n"
case("links-seventeen", "17 links", edit(BASE[BASE.index("links = ["):BASE.index("[path]")], many_links + "\n"), 2, "arm.links")
case("links-massless", "every mass and inertia zero", edit("mass = 30.0, com = 0.15, inertia = 0.225", "mass = 0.0, com = 0.15, inertia = 0.0").replace("mass = 19.2, com = 0.16, inertia = 0.16", "mass = 0.0, com = 0.16, inertia = 0.0"), 2, "arm.links")

# --- path ----------------------------------------------------------------------------------
pts = BASE[BASE.index("points = ["):BASE.index("[limits]")]
case("path-one-point", "one via point", edit(pts, "points = [\n  [-0.1, 2.8],\n]\n\n"), 2, "path.points")
case("path-no-points", "no via points", edit(pts, "points = []\n\n"), 2, "path.points")
case("path-short-point", "a point with one angle", edit("[0.2, 0.65],", "[0.2],"), 2, "path.points[1]")
case("path-long-point", "a point with three angles", edit("[0.2, 0.65],", "[0.2, 0.65, 1.0],"), 2, "path.points[1]")
case("path-nan-angle", "nan angle", edit("[0.2, 0.65],", "[nan, 0.65],"), 2, "path.points[1][0]")
case("path-inf-angle", "inf angle", edit("[0.2, 0.65],", "[0.2, -inf],"), 2, "path.points[1][1]")
case("path-huge-angle", "angle 1e11 rad", edit("[0.2, 0.65],", "[1e11, 0.65],"), 2, "path.points[1][0]")
case("path-angle-string", "angle as string", edit("[0.2, 0.65],", '["0.2", 0.65],'), 2, "path.points[1][0]")
case("path-many-points", "10000 points", edit(pts, "points = [\n" + "\n".join(f"  [{0.001 * k}, 1.0]," for k in range(10000)) + "\n]\n\n"), 2, "path.points")
case("path-2001-points", "2001 points", edit(pts, "points = [\n" + "\n".join(f"  [{0.001 * k}, 1.0]," for k in range(2001)) + "\n]\n\n"), 2, "path.points")
case("path-deg-huge", "degrees beyond the angle bound", edit('angle_unit = "rad"', 'angle_unit = "deg"').replace("[0.2, 0.65],", "[60000.0, 0.65],"), 2, "path.points[1][0]")

# --- per-joint lists and intervals ---------------------------------------------------------
case("limits-three-values", "three velocity limits for two joints", edit("velocity = 5.0", "velocity = [5.0, 5.0, 5.0]"), 2, "limits.velocity")
case("limits-empty-list", "empty torque list", edit("torque = 400.0", "torque = []"), 2, "limits.torque")
case("sim-mass-scale-three", "three mass scales", set_key("sim", "mass_scale", "[1.0, 1.0, 1.0]"), 2, "sim.mass_scale")
case("intervals-too-few", "three intervals for three points", set_key("plan", "intervals", "[0.3, 0.7, 0.6]"), 2, "plan.intervals")
case("intervals-too-many", "five intervals for three points", set_key("plan", "intervals", "[0.3, 0.7, 0.6, 0.2, 0.1]"), 2, "plan.intervals")
case("intervals-negative", "a negative interval", set_key("plan", "intervals", "[0.3, -0.7, 0.6, 0.2]"), 2, "plan.intervals[1]")
case("intervals-zero", "a zero interval", set_key("plan", "intervals", "[0.3, 0.7, 0.0, 0.2]"), 2, "plan.intervals[2]")
case("intervals-nan", "a nan interval", set_key("plan", "intervals", "[0.3, 0.7, nan, 0.2]"), 2, "plan.intervals[2]")
case("intervals-huge", "an interval of 1e200 s", set_key("plan", "intervals", "[1e200, 0.6845, 0.05, 0.2183]"), 2, "plan.intervals[0]")
case("intervals-denormal", "a denormal interval", set_key("plan", "intervals", "[0.3, 5e-324, 0.6, 0.2]"), 2, "plan.intervals[1]")
case("intervals-shorter-than-control", "plan shorter than a control period", set_key("plan", "intervals", "[1e-5, 1e-5, 1e-5, 1e-5]"), 2, "sim.control_rate")
case("intervals-unaffordable-run", "fixed plan of 4 days at 1 kHz", set_key("plan", "intervals", "[90000, 90000, 90000, 90000]"), 2, "sim.control_rate")

# --- checks --------------------------------------------------------------------------------
case("expect-failures-unknown", "unknown check name", set_key("checks", "expect", '"fail"').replace("max_tracking_error = 1e-3", 'max_tracking_error = 1e-3\nexpect_failures = ["no such check"]'), 2, "checks.expect_failures[0]")
case("expect-failures-joint-out-of-range", "joint 3 of a 2R arm", set_key("checks", "expect", '"fail"').replace("max_tracking_error = 1e-3", 'max_tracking_error = 1e-3\nexpect_failures = ["plan torque joint 3"]'), 2, "checks.expect_failures[0]")
case("expect-failures-joint-on-global", "saturation joint 1", set_key("checks", "expect", '"fail"').replace("max_tracking_error = 1e-3", 'max_tracking_error = 1e-3\nexpect_failures = ["saturation joint 1"]'), 2, "checks.expect_failures[0]")
case("expect-failures-with-pass", "expected failures with expect = pass", set_key("checks", "expect_failures", '["saturation"]'), 2, "checks.expect_failures")
case("expect-failures-not-strings", "expected failures as numbers", set_key("checks", "expect", '"fail"').replace("max_tracking_error = 1e-3", "max_tracking_error = 1e-3\nexpect_failures = [1, 2]"), 2, "checks.expect_failures[0]")

# --- valid but odd: an honest verdict, never a crash ---------------------------------------
case("odd-points-equal", "every via point the same (no motion)", edit("[0.2, 0.65],", "[-0.1, 2.8],").replace("[0.9, 1.25],", "[-0.1, 2.8],"), 0)
case("odd-two-points", "only the two end points", edit("  [0.2, 0.65],\n", ""), 0)
case("odd-one-joint", "a one-joint arm", edit("  { length = 0.32, mass = 19.2, com = 0.16, inertia = 0.16 },\n", "").replace("[-0.1, 2.8]", "[-0.1]").replace("[0.2, 0.65]", "[0.2]").replace("[0.9, 1.25]", "[0.9]"), 0)
case("odd-end-gravity-infeasible", "holding the start point needs more than the torque limit", edit("torque = 400.0", "torque = 20.0"), 1)
case("odd-slow-limits", "velocity limit 1e-6 rad/s: a plan too long to simulate", edit("velocity = 5.0", "velocity = 1e-6"), 1)
case("odd-no-limits", "no limits at all: the plan is 4 x min_interval and cannot be tracked", edit(BASE[BASE.index("[limits]"):BASE.index("[plan]")], ""), 1)
case("odd-tight-tracking", "tracking bound far below what any controller holds", set_key("checks", "max_tracking_error", "1e-12"), 1)
case("odd-sim-off-infeasible", "infeasible plan with simulation off", edit("torque = 400.0", "torque = 20.0").replace("control_rate = 1000.0", "enabled = false"), 1)
case("odd-plan-checks-off-infeasible", "infeasible plan, plan checks off", edit("torque = 400.0", "torque = 20.0").replace("max_tracking_error = 1e-3", "plan_limits = false"), 1)
case("odd-max-iterations-one", "one SQP iteration", set_key("plan", "max_iterations", "1"), 1)
case("odd-heavy-mismatch", "plant 100x heavier than the model", set_key("sim", "mass_scale", "100.0"), 1)
case("odd-big-offset", "plant starts 3 rad off the plan", set_key("sim", "initial_offset", "3.0"), 1)
case("odd-noise", "large sensor noise", set_key("sim", "position_noise", "0.5"), 1)
case("odd-fast-gains", "gains at the stability bound", set_key("sim", "natural_frequency", "250.0"), 0)
case("odd-deg-file", "angles in degrees", edit('angle_unit = "rad"', 'angle_unit = "deg"').replace("[-0.1, 2.8]", "[-5.7, 160.4]").replace("[0.2, 0.65]", "[11.5, 37.2]").replace("[0.9, 1.25]", "[51.6, 71.6]").replace("velocity = 5.0", "velocity = 286.5").replace("acceleration = 20.0", "acceleration = 1146.0").replace("jerk = 30.0", "jerk = 1719.0").replace("max_tracking_error = 1e-3", "max_tracking_error = 0.06"), 0)
case("odd-unicode-name", "a name in another script", edit('name = "hostile"', 'name = "腕のテスト ✓"'), 0)
case("odd-crlf", "Windows line endings", BASE.replace("\n", "\r\n"), 0)

# ----------------------------------------------------------------------------------------------
os.makedirs(FILES, exist_ok=True)
for f in os.listdir(FILES):
    os.remove(os.path.join(FILES, f))
names = set()
with open(os.path.join(HERE, "manifest.tsv"), "w") as m:
    m.write("file\tdefect\texpected_exit\tfield\n")
    for name, defect, text, code, field in cases:
        assert name not in names, name
        names.add(name)
        with open(os.path.join(FILES, f"{name}.toml"), "w", encoding="utf-8", newline="") as f:
            f.write(text)
        m.write(f"{name}.toml\t{defect.replace(chr(9), ' ')}\t{code}\t{field}\n")
print(f"{len(cases)} files")
