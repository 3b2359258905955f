//! Every malformed scenario gets a message naming the file, line, column and field; none panics.

use std::path::Path;

use armcheck::scenario;

/// A valid scenario; each case below edits one line of it.
const BASE: &str = r#"name = "base"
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
torque = [400.0, 200.0]

[plan]
min_interval = 0.01
"#;

/// Replaces `from` (which must occur) by `to` in [`BASE`].
fn edit(from: &str, to: &str) -> String {
    assert!(BASE.contains(from), "{from:?} not in the base scenario");
    BASE.replacen(from, to, 1)
}

/// Parses `text`, expects an error at `line` naming `field` and containing `fragment`.
fn expect_error(text: &str, line: usize, field: &str, fragment: &str) {
    let path = Path::new("cases/bad.toml");
    let err = scenario::parse(text, path).expect_err("a malformed scenario is an error");
    let shown = err.to_string();
    assert_eq!(err.line, line, "{shown}");
    assert!(err.column >= 1, "{shown}");
    assert_eq!(err.field, field, "{shown}");
    assert!(shown.contains(fragment), "{shown:?} lacks {fragment:?}");
    assert!(
        shown.starts_with(&format!("cases/bad.toml:{line}:")),
        "{shown}"
    );
}

#[test]
fn base_scenario_is_valid() {
    let sc = scenario::parse(BASE, Path::new("base.toml")).unwrap();
    assert_eq!(sc.num_joints(), 2);
    assert_eq!(sc.limits.velocity, Some(vec![5.0, 5.0]));
}

#[test]
fn misspelt_key_in_a_link() {
    expect_error(
        &edit("mass = 19.2", "mas = 19.2"),
        8,
        "arm.links[1].mas",
        "unknown field `mas`",
    );
}

#[test]
fn negative_mass() {
    expect_error(
        &edit("mass = 19.2", "mass = -19.2"),
        8,
        "arm.links[1].mass",
        "a mass >= 0 kg (at most 1000000 kg), got -19.2",
    );
}

#[test]
fn zero_link_length() {
    expect_error(
        &edit("length = 0.30", "length = 0.0"),
        7,
        "arm.links[0].length",
        "a length from 1e-6 to 1000 m, got 0",
    );
}

#[test]
fn point_with_too_few_angles() {
    expect_error(
        &edit("[0.2, 0.65],", "[0.2],"),
        14,
        "path.points[1]",
        "point 2 has 1 angles but the arm has 2 joints",
    );
}

#[test]
fn one_point_only() {
    let text = edit(
        "  [-0.1, 2.8],\n  [0.2, 0.65],\n  [0.9, 1.25],\n",
        "  [-0.1, 2.8],\n",
    );
    expect_error(&text, 12, "path.points", "from 2 to 2000 points, got 1");
}

#[test]
fn limit_array_of_the_wrong_length() {
    expect_error(
        &edit("torque = [400.0, 200.0]", "torque = [400.0, 200.0, 1.0]"),
        20,
        "limits.torque",
        "3 values given for 2 joints",
    );
}

#[test]
fn limit_of_the_wrong_type() {
    expect_error(
        &edit("velocity = 5.0", "velocity = \"fast\""),
        19,
        "limits.velocity",
        "found the string \"fast\"",
    );
}

#[test]
fn non_positive_limit() {
    expect_error(
        &edit("velocity = 5.0", "velocity = [5.0, 0.0]"),
        19,
        "limits.velocity[1]",
        "joint 2 limit must be > 0 rad/s",
    );
}

#[test]
fn unknown_angle_unit() {
    expect_error(
        &edit("angle_unit = \"rad\"", "angle_unit = \"grad\""),
        2,
        "angle_unit",
        "unknown value `grad`",
    );
}

#[test]
fn unknown_section() {
    expect_error(
        &edit("[limits]", "[limit]"),
        18,
        "limit",
        "unknown field `limit`",
    );
}

#[test]
fn missing_section() {
    let text = edit(
        "[path]\npoints = [\n  [-0.1, 2.8],\n  [0.2, 0.65],\n  [0.9, 1.25],\n]\n",
        "",
    );
    let err = scenario::parse(&text, Path::new("x.toml")).unwrap_err();
    assert!(
        err.to_string()
            .contains("the scenario needs a [path] (via points to plan through) or a [trajectory]"),
        "{err}"
    );
}

#[test]
fn zero_min_interval() {
    expect_error(
        &edit("min_interval = 0.01", "min_interval = 0.0"),
        23,
        "plan.min_interval",
        "expected a number from 1e-6 to 100000 s, got 0",
    );
}

#[test]
fn wrong_number_of_fixed_intervals() {
    let text = edit(
        "min_interval = 0.01",
        "min_interval = 0.01\nintervals = [0.3, 0.6, 0.5]",
    );
    expect_error(&text, 24, "plan.intervals", "3 points need 4 intervals");
}

#[test]
fn negative_fixed_interval() {
    let text = edit(
        "min_interval = 0.01",
        "min_interval = 0.01\nintervals = [0.3, -0.6, 0.5, 0.2]",
    );
    expect_error(
        &text,
        24,
        "plan.intervals[1]",
        "expected a number from 1e-6 to 100000 s, got -0.6",
    );
}

#[test]
fn negative_gravity() {
    expect_error(
        &edit("gravity = 9.81", "gravity = -9.81"),
        5,
        "arm.gravity",
        "magnitude from 0 to 1000 m/s^2",
    );
}

#[test]
fn armature_out_of_range_or_of_the_wrong_length() {
    expect_error(
        &edit("gravity = 9.81", "gravity = 9.81\narmature = [0.5, -1.0]"),
        6,
        "arm.armature[1]",
        "joint 2 (j2) armature must be from 0 to 1e+9 kg m^2",
    );
    expect_error(
        &edit(
            "gravity = 9.81",
            "gravity = 9.81\narmature = [0.5, 0.2, 0.1]",
        ),
        6,
        "arm.armature",
        "3 values given for 2 joints",
    );
    expect_error(
        &edit("gravity = 9.81", "gravity = 9.81\narmature = nan"),
        6,
        "arm.armature",
        "got NaN",
    );
    // One number for every joint.
    let sc = scenario::parse(
        &edit("gravity = 9.81", "gravity = 9.81\narmature = 0.25"),
        Path::new("base.toml"),
    )
    .unwrap();
    assert!(sc.arm.joints.iter().all(|j| j.armature == 0.25));
}

#[test]
fn unclosed_table_header() {
    expect_error(&edit("[path]", "[path"), 11, "path", "unclosed table");
}

#[test]
fn missing_comma_in_an_array() {
    expect_error(
        &edit("[0.2, 0.65],", "[0.2, 0.65]"),
        15,
        "path.points",
        "missing comma",
    );
}

#[test]
fn empty_link_list() {
    let text = edit(
        "links = [\n  { length = 0.30, mass = 30.0, com = 0.15, inertia = 0.225 },\n  { length = 0.32, mass = 19.2, com = 0.16, inertia = 0.16 },\n]",
        "links = []",
    );
    expect_error(
        &text,
        6,
        "arm.links",
        "the arm needs from 1 to 16 links, got 0",
    );
}

#[test]
fn zero_starts() {
    expect_error(
        &edit("min_interval = 0.01", "min_interval = 0.01\nstarts = 0"),
        24,
        "plan.starts",
        "expected a whole number from 1 to 64, got 0",
    );
}

#[test]
fn unreadable_file_is_an_error_naming_it() {
    let err = scenario::load(Path::new("no/such/scenario.toml")).unwrap_err();
    assert!(
        err.to_string()
            .starts_with("no/such/scenario.toml: cannot read the file"),
        "{err}"
    );
}

#[test]
fn arbitrary_bytes_never_panic() {
    // Truncations of a valid file at every byte: each parses or fails cleanly.
    for cut in 0..BASE.len() {
        if BASE.is_char_boundary(cut) {
            let _ = scenario::parse(&BASE[..cut], Path::new("cut.toml"));
        }
    }
}

#[test]
fn zero_substeps() {
    let text = format!("{BASE}\n[sim]\nsubsteps = 0\n");
    expect_error(
        &text,
        26,
        "sim.substeps",
        "expected a whole number from 1 to 32, got 0",
    );
}

#[test]
fn mass_scale_of_the_wrong_length() {
    let text = format!("{BASE}\n[sim]\nmass_scale = [1.0, 1.1, 1.2]\n");
    expect_error(&text, 26, "sim.mass_scale", "3 values given for 2 joints");
}

#[test]
fn unknown_check() {
    let text = format!("{BASE}\n[checks]\nmax_error = 1e-3\n");
    expect_error(&text, 26, "checks.max_error", "unknown field `max_error`");
}

#[test]
fn expected_failures_without_expecting_failure() {
    let text = format!("{BASE}\n[checks]\nexpect_failures = [\"saturation\"]\n");
    expect_error(
        &text,
        26,
        "checks.expect_failures",
        "need `expect = \"fail\"`",
    );
}

#[test]
fn headroom_out_of_range() {
    expect_error(
        &edit(
            "min_interval = 0.01",
            "min_interval = 0.01\ntorque_headroom = 1.5",
        ),
        24,
        "plan.torque_headroom",
        "expected a fraction from 0 to 0.9 of the torque limit, got 1.5",
    );
}

#[test]
fn a_joint_with_nothing_to_move_is_named() {
    // The second link massless and without inertia: joint 2 moves nothing.
    expect_error(
        &edit(
            "{ length = 0.32, mass = 19.2, com = 0.16, inertia = 0.16 }",
            "{ length = 0.32, mass = 0.0, com = 0.16, inertia = 0.0 }",
        ),
        6,
        "arm.links",
        "no inertia about joint 2 (\"j2\")",
    );
    // The first link massless: joint 1 still moves link 2, so nothing is undefined.
    let sc = edit(
        "{ length = 0.30, mass = 30.0, com = 0.15, inertia = 0.225 }",
        "{ length = 0.30, mass = 0.0, com = 0.15, inertia = 0.0 }",
    );
    assert!(scenario::parse(&sc, Path::new("ok.toml")).is_ok());
}
