//! Every bad trajectory file is an error naming the file, the line (where the format has
//! lines), the point and the joint; none panics, none passes. And the `[trajectory]` table's
//! own mistakes are located scenario errors.

mod common;

use std::path::{Path, PathBuf};

use armcheck::{run, scenario};
use common::{armcheck, temp_dir};

/// A two-joint planar arm (joints `j1`, `j2`) that validates a trajectory file.
const ARM: &str = r#"
[arm]
gravity = 9.81
links = [
  { length = 0.30, mass = 30.0, com = 0.15, inertia = 0.225 },
  { length = 0.32, mass = 19.2, com = 0.16, inertia = 0.16 },
]
"#;

/// A valid JointTrajectory for that arm; each YAML case edits it.
const YAML: &str = "header:
  stamp:
    sec: 0
    nanosec: 0
  frame_id: ''
joint_names:
- j1
- j2
points:
- positions:
  - 0.0
  - 0.0
  velocities:
  - 0.0
  - 0.0
  accelerations: []
  effort: []
  time_from_start:
    sec: 0
    nanosec: 0
- positions:
  - 0.5
  - 0.2
  velocities:
  - 0.1
  - 0.0
  accelerations: []
  effort: []
  time_from_start:
    sec: 1
    nanosec: 0
- positions:
  - 1.0
  - 0.4
  velocities:
  - 0.0
  - 0.0
  accelerations: []
  effort: []
  time_from_start:
    sec: 2
    nanosec: 500000000
---
";

/// A valid CSV for that arm.
const CSV: &str =
    "time,j1,j2,j1.velocity,j2.velocity\n0,0,0,0,0\n1,0.5,0.2,0.1,0\n2.5,1.0,0.4,0,0\n";

/// Writes `content` as `dir/name` and validates it with the two-joint arm: the error, shown.
fn error_of(dir: &Path, name: &str, content: &[u8], table: &str) -> String {
    let file = dir.join(name);
    std::fs::write(&file, content).unwrap();
    let text = format!(
        "{ARM}\n[trajectory]\nfile = \"{}\"\n{table}\n",
        file.display()
    );
    let sc = scenario::parse(&text, &dir.join("s.toml")).expect("the scenario loads");
    match run::trajectory(&sc) {
        Ok(p) => panic!("{name}: accepted ({} points)", p.intervals.len()),
        Err(e) => e.to_string(),
    }
}

/// A directory of the test's own (tests run side by side in one process).
fn dir(tag: &str) -> PathBuf {
    temp_dir(&format!("trajectory-errors-{tag}"))
}

/// `YAML` with `from` (which must occur) replaced by `to`.
fn yaml(from: &str, to: &str) -> Vec<u8> {
    assert!(YAML.contains(from), "{from:?}");
    YAML.replacen(from, to, 1).into_bytes()
}

fn csv(from: &str, to: &str) -> Vec<u8> {
    assert!(CSV.contains(from), "{from:?}");
    CSV.replacen(from, to, 1).into_bytes()
}

#[test]
fn the_valid_files_are_valid() {
    let d = dir("the_valid_files_are_valid");
    for (name, content) in [("ok.yaml", YAML), ("ok.csv", CSV)] {
        let file = d.join(name);
        std::fs::write(&file, content).unwrap();
        let text = format!("{ARM}\n[trajectory]\nfile = \"{}\"\n", file.display());
        let sc = scenario::parse(&text, &d.join("s.toml")).unwrap();
        let p = run::trajectory(&sc).unwrap();
        assert_eq!(p.intervals, vec![1.0, 1.5], "{name}");
    }
}

#[test]
fn bad_yaml_files_name_their_line_point_and_joint() {
    let d = dir("bad_yaml_files_name_their_line_point_and_joint");
    // (case, file content, [trajectory] extra keys, fragments the message must hold)
    let cases: Vec<(&str, Vec<u8>, &str, Vec<&str>)> = vec![
        (
            "misspelt field",
            yaml(
                "  accelerations: []\n  effort: []\n  time_from_start:\n    sec: 1",
                "  accelerations: []\n  velocites: []\n  effort: []\n  time_from_start:\n    sec: 1",
            ),
            "",
            vec!["misspelt field.yaml:28", "unknown field `velocites`"],
        ),
        (
            "missing joint",
            yaml("- j1\n- j2\n", "- j1\n"),
            "",
            vec![
                "missing joint.yaml:7",
                "joint `j2`",
                "not in the trajectory",
            ],
        ),
        (
            "extra joint",
            yaml("- j1\n- j2\n", "- j1\n- j2\n- gripper\n"),
            "",
            vec!["joint `gripper`", "is not a joint of the arm", "ignore"],
        ),
        (
            "repeated name",
            yaml("- j1\n- j2\n", "- j1\n- j1\n"),
            "",
            vec!["joint `j1`", "named twice"],
        ),
        (
            "time not increasing",
            yaml(
                "    sec: 2\n    nanosec: 500000000",
                "    sec: 1\n    nanosec: 0",
            ),
            "",
            vec![
                "time not increasing.yaml:32: points[2]",
                "does not come after",
                "increase strictly",
            ],
        ),
        (
            "short positions",
            yaml("  - 0.5\n  - 0.2\n", "  - 0.5\n"),
            "",
            vec![
                "short positions.yaml:21: points[1]",
                "positions has 1 values for the 2 joints",
            ],
        ),
        (
            "not finite",
            yaml("  - 0.5\n  - 0.2\n", "  - 0.5\n  - .nan\n"),
            "",
            vec!["not finite.yaml:21: points[1]: joint `j2`", "finite"],
        ),
        (
            "no points",
            YAML[..YAML.find("points:").unwrap()]
                .to_string()
                .into_bytes()
                .into_iter()
                .chain(b"points: []\n".iter().copied())
                .collect(),
            "",
            vec!["no points"],
        ),
        (
            "accelerations without velocities",
            yaml(
                "  velocities:\n  - 0.1\n  - 0.0\n  accelerations: []",
                "  velocities: []\n  accelerations:\n  - 0.1\n  - 0.0",
            ),
            "",
            vec!["points[1]", "accelerations but no velocities"],
        ),
        (
            "negative time",
            yaml(
                "    sec: 0\n    nanosec: 0\n- positions",
                "    sec: -1\n    nanosec: 0\n- positions",
            ),
            "",
            vec!["points[0]", "time_from_start is -1 s"],
        ),
        (
            "an alias",
            yaml("  - 0.5\n  - 0.2\n", "  - &x 0.5\n  - *x\n"),
            "",
            vec!["not a JointTrajectory"],
        ),
        (
            "not YAML",
            b"\x00\xff\xfe garbage".to_vec(),
            "",
            vec!["not UTF-8"],
        ),
        (
            "a list",
            b"- 1\n- 2\n".to_vec(),
            "",
            vec!["not a JointTrajectory"],
        ),
        (
            "both forms",
            yaml(
                "joint_names:",
                "trajectory:\n  joint_names: []\n  points: []\njoint_names:",
            ),
            "",
            vec!["exactly one of them"],
        ),
        (
            "a single point at 0",
            yaml("- positions:\n  - 0.5", "- positions:\n  - 0.5")
                .into_iter()
                .take(YAML.find("- positions:\n  - 0.5").unwrap())
                .collect(),
            "",
            vec!["points[0]", "no motion"],
        ),
    ];
    for (what, content, table, fragments) in cases {
        let message = error_of(&d, &format!("{what}.yaml"), &content, table);
        for f in fragments {
            assert!(message.contains(f), "{what}: {message:?} lacks {f:?}");
        }
    }
}

#[test]
fn bad_csv_files_name_their_line_point_and_joint() {
    let d = dir("bad_csv_files_name_their_line_point_and_joint");
    let cases: Vec<(&str, Vec<u8>, Vec<&str>)> = vec![
        ("no time", csv("time,", "t,"), vec!["no `time` column"]),
        (
            "not a number",
            csv("1,0.5,0.2", "1,0.5,abc"),
            vec![
                "not a number.csv:3: points[1]: joint `j2`",
                "`abc` is not a number",
            ],
        ),
        (
            "empty position",
            csv("1,0.5,0.2", "1,,0.2"),
            vec![
                "empty position.csv:3: points[1]: joint `j1`",
                "position is empty",
            ],
        ),
        (
            "half a velocity row",
            csv("1,0.5,0.2,0.1,0", "1,0.5,0.2,0.1,"),
            vec![
                "half a velocity row.csv:3: points[1]: joint `j2`",
                "fill every joint's velocity",
            ],
        ),
        (
            "a field short",
            csv("2.5,1.0,0.4,0,0", "2.5,1.0,0.4,0"),
            vec![
                "a field short.csv:4",
                "the row has 4 fields but the header 5",
            ],
        ),
        (
            "one velocity column",
            csv(
                "time,j1,j2,j1.velocity,j2.velocity",
                "time,j1,j2,j1.velocity,x",
            ),
            vec!["joint `j2`", "velocity columns but none for this joint"],
        ),
        (
            "a column twice",
            csv("time,j1,j2,", "time,j1,j1.position,j2,"),
            vec!["column `j1.position` twice"],
        ),
        (
            "infinite time",
            csv("2.5,1.0", "inf,1.0"),
            vec!["infinite time.csv:4: points[2]", "time_from_start is"],
        ),
        (
            "backwards",
            csv("2.5,1.0", "0.5,1.0"),
            vec!["backwards.csv:4: points[2]", "increase strictly"],
        ),
    ];
    for (what, content, fragments) in cases {
        let message = error_of(&d, &format!("{what}.csv"), &content, "");
        for f in fragments {
            assert!(message.contains(f), "{what}: {message:?} lacks {f:?}");
        }
    }
}

#[test]
fn bad_bags_say_what_is_wrong() {
    let d = dir("bad_bags_say_what_is_wrong");
    let bag = std::fs::read("scenarios/trajectories/ur5e/ruckig-1khz.mcap").unwrap();
    let cases: Vec<(&str, Vec<u8>, &str, Vec<&str>)> = vec![
        (
            "not mcap",
            b"PK\x03\x04 a zip".to_vec(),
            "",
            vec!["not an MCAP file"],
        ),
        (
            "truncated",
            bag[..bag.len() / 2].to_vec(),
            "",
            vec!["truncated.mcap: ", "MCAP"],
        ),
        (
            "another topic",
            bag.clone(),
            "topic = \"/arm/trajectory\"",
            vec![
                "no message on topic `/arm/trajectory`",
                "/joint_trajectory_controller/joint_trajectory",
            ],
        ),
        (
            "past the last message",
            bag.clone(),
            "index = 3",
            vec!["the topic has 1 messages; index 3 is past them"],
        ),
        (
            "UR names on a planar arm",
            bag,
            "",
            vec![
                "joint `shoulder_pan_joint`",
                "is not a joint of the arm (its joints: j1, j2)",
            ],
        ),
    ];
    for (what, content, table, fragments) in cases {
        let message = error_of(&d, &format!("{what}.mcap"), &content, table);
        for f in fragments {
            assert!(message.contains(f), "{what}: {message:?} lacks {f:?}");
        }
    }
}

#[test]
fn a_file_over_the_size_bound_is_refused_before_it_is_read() {
    let d = dir("a_file_over_the_size_bound_is_refused_before_it_is_read");
    let file = d.join("huge.csv");
    let f = std::fs::File::create(&file).unwrap();
    // Sparse: no bytes written, the size alone over the bound.
    f.set_len(armcheck::bounds::MAX_TRAJECTORY_BYTES + 1)
        .unwrap();
    let text = format!("{ARM}\n[trajectory]\nfile = \"{}\"\n", file.display());
    let sc = scenario::parse(&text, &d.join("s.toml")).unwrap();
    let message = run::trajectory(&sc).err().unwrap().to_string();
    assert!(
        message.contains("more than the 134217728 bytes (128 MiB)"),
        "{message}"
    );
}

#[test]
fn the_trajectory_table_is_checked_where_it_is_written() {
    let d = dir("the_trajectory_table_is_checked_where_it_is_written");
    let cases = [
        (
            "[path]\npoints = [[0.0, 0.0], [1.0, 1.0]]\n[trajectory]\nfile = \"t.yaml\"\n",
            "either [path]",
        ),
        ("[trajectory]\nfile = \"t.txt\"\n", "cannot tell the format"),
        (
            "[trajectory]\nfile = \"t.yaml\"\ntopic = \"/x\"\n",
            "`topic` chooses a message of a rosbag2 MCAP",
        ),
        (
            "[trajectory]\nfile = \"t.yaml\"\n[plan]\nstarts = 2\n",
            "[plan] settings are for planning a [path]",
        ),
        (
            "[trajectory]\nfile = \"t.yaml\"\nformat = \"xml\"\n",
            "unknown value",
        ),
        (
            "[trajectory]\nfiles = \"t.yaml\"\n",
            "unknown field `files`",
        ),
    ];
    for (table, fragment) in cases {
        let text = format!("{ARM}\n{table}");
        let err = scenario::parse(&text, &d.join("s.toml")).expect_err(table);
        assert!(err.line > 0, "{err}");
        assert!(err.to_string().contains(fragment), "{table}: {err}");
    }
    // The command line: a missing file and an unknown extension are exit-2 errors.
    let sc = d.join("arm.toml");
    std::fs::write(
        &sc,
        format!("{ARM}\n[path]\npoints = [[0.0, 0.0], [1.0, 1.0]]\n"),
    )
    .unwrap();
    for (file, fragment) in [
        ("/nonexistent/t.yaml", "no trajectory file matches"),
        (sc.to_str().unwrap(), "cannot tell the trajectory format"),
    ] {
        let (code, _, err) = armcheck(&[
            "run",
            sc.to_str().unwrap(),
            "--out",
            d.join("o").to_str().unwrap(),
            "--trajectory",
            file,
        ]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(fragment), "{err}");
    }
}
