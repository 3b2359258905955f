//! The `armcheck` binary: exit codes, the JSON report's fields, error messages on stderr.

mod common;

use std::process::Command;

use common::temp_dir;

/// The sum of a dozen intervals against the reported total (s): rounding only.
const SUM_TOL: f64 = 1e-12;

fn armcheck(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_armcheck"))
        .args(args)
        .output()
        .expect("binary runs");
    (
        out.status.code().expect("exit code"),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn json(path: &str) -> (i32, serde_json::Value) {
    let (code, stdout, stderr) = armcheck(&["plan", path, "--json"]);
    (
        code,
        serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout} {stderr}")),
    )
}

#[test]
fn benchmark_scenarios_plan_and_exit_0() {
    for name in [
        "p1-2r-three-points",
        "p1-2r-three-points-point-mass",
        "p2-2r-ten-points",
        "p3-3r-circle",
    ] {
        let (code, v) = json(&format!("scenarios/{name}.toml"));
        assert_eq!(code, 0, "{name}: {v}");
        assert_eq!(v["status"], "converged");
        assert_eq!(v["scenario"], name);
        let n = v["intervals"].as_array().unwrap().len();
        let nj = v["knots"].as_array().unwrap().len();
        assert!(v["knots"][0].as_array().unwrap().len() == n + 1);
        let total: f64 = v["intervals"]
            .as_array()
            .unwrap()
            .iter()
            .map(|h| h.as_f64().unwrap())
            .sum();
        assert!((total - v["total_time"].as_f64().unwrap()).abs() <= SUM_TOL);
        for q in ["velocity", "acceleration", "jerk", "torque"] {
            assert_eq!(v["max"][q].as_array().unwrap().len(), nj, "{name}: max.{q}");
        }
        assert!(v["violations"].as_array().unwrap().is_empty());
    }
}

#[test]
fn published_plans_exit_1_naming_their_violations() {
    let cases = [
        ("p1-thesis", 2, "jerk"),
        ("p2-thesis", 1, "torque"),
        ("p2-bianco-piazzi", 1, "torque"),
        ("p3-thesis", 1, "velocity"),
        ("p3-lu-alcpso", 1, "jerk"),
    ];
    for (name, joint, quantity) in cases {
        let (code, v) = json(&format!("scenarios/published/{name}.toml"));
        assert_eq!(code, 1, "{name}");
        assert_eq!(v["status"], "fixed");
        let found = v["violations"]
            .as_array()
            .unwrap()
            .iter()
            .any(|x| x["joint"] == joint && x["quantity"] == quantity);
        assert!(found, "{name}: {}", v["violations"]);
        let (_, text, _) = armcheck(&["plan", &format!("scenarios/published/{name}.toml")]);
        assert!(
            text.contains(&format!("j{joint}: {quantity}")) && text.contains("exceeds limit"),
            "{text}"
        );
    }
}

#[test]
fn bad_scenario_exits_2_with_file_line_and_field() {
    let dir = std::env::temp_dir().join(format!("armcheck-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("typo.toml");
    let text = std::fs::read_to_string("scenarios/p1-2r-three-points.toml")
        .unwrap()
        .replace("jerk = 30.0", "jerkk = 30.0");
    std::fs::write(&path, text).unwrap();
    let (code, stdout, stderr) = armcheck(&["plan", path.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(stdout.is_empty());
    assert!(
        stderr.contains("typo.toml:")
            && stderr.contains("field `limits.jerkk`")
            && stderr.contains("unknown field"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_failing_scenario_does_not_stop_the_batch() {
    let (code, stdout, _) = armcheck(&[
        "plan",
        "scenarios/published/p1-thesis.toml",
        "no-such.toml",
        "scenarios/p1-2r-three-points.toml",
    ]);
    assert_eq!(code, 2, "the worst outcome wins");
    assert!(stdout.contains("p1-thesis") && stdout.contains("p1-2r-three-points: converged"));
}

#[test]
fn run_writes_the_json_summary_named_after_the_scenario() {
    let dir = temp_dir("run");
    let (code, stdout, _) = armcheck(&[
        "run",
        "scenarios/p1-2r-three-points.toml",
        "--out",
        dir.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0);
    let file: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("p1-2r-three-points.json")).unwrap(),
    )
    .unwrap();
    let printed: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(file["intervals"], printed["intervals"]);
    for key in ["max_tracking_error", "rms_tracking_error", "max_abs_torque"] {
        assert_eq!(file["sim"][key].as_array().unwrap().len(), 2, "sim.{key}");
    }
    assert_eq!(file["sim"]["saturated"], false);
    assert_eq!(file["passed"], true);
    for c in file["checks"].as_array().unwrap() {
        for key in ["name", "value", "limit", "passed"] {
            assert!(c.get(key).is_some(), "check without {key}: {c}");
        }
    }
    assert!(
        std::fs::read_dir(&dir).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .ends_with(".tmp"))
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn run_exits_1_when_a_check_fails() {
    let dir = temp_dir("run-fail");
    let (code, stdout, _) = armcheck(&[
        "run",
        "scenarios/published/p2-thesis.toml",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(stdout.contains("[FAIL] j1: torque 503.2"), "{stdout}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn check_reports_an_unexpected_verdict_and_errors() {
    let dir = temp_dir("check");
    let good = std::fs::read_to_string("scenarios/p1-2r-three-points.toml").unwrap();
    // Declares a failure, but passes: not as expected.
    std::fs::write(
        dir.join("wrong-expectation.toml"),
        format!("{good}\n[checks]\nexpect = \"fail\"\n"),
    )
    .unwrap();
    let (code, stdout, _) = armcheck(&["check", dir.to_str().unwrap()]);
    assert_eq!(code, 1, "{stdout}");
    assert!(stdout.contains("NOT AS EXPECTED"), "{stdout}");
    std::fs::write(dir.join("broken.toml"), "[arm\n").unwrap();
    let (code, stdout, _) = armcheck(&["check", dir.to_str().unwrap()]);
    assert_eq!(code, 2, "{stdout}");
    assert!(
        stdout.contains("broken.toml") && stdout.contains("error"),
        "{stdout}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn view_without_a_viewer_says_how_to_install_one() {
    let dir = temp_dir("view");
    let file = dir.join("x.rrd");
    std::fs::write(&file, b"").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_armcheck"))
        .args(["view", file.to_str().unwrap()])
        .env("PATH", "/nonexistent")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("pip install rerun-sdk==0.36.3"));
    // An MCAP file is for Foxglove; the run's .rrd beside it is named.
    let mcap = dir.join("x.mcap");
    std::fs::write(&mcap, b"").unwrap();
    let (code, _, stderr) = armcheck(&["view", mcap.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("Foxglove")
            && stderr.contains(&format!("armcheck view {}", file.display())),
        "{stderr}"
    );
    let (code, _, stderr) = armcheck(&["view", "no-such.rrd"]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("no-such.rrd: no such recording"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_unusable_output_directory_exits_2_naming_it() {
    // `--out` names a file: the run stops before simulating, with the path and the reason.
    let dir = temp_dir("out-is-a-file");
    let file = dir.join("taken");
    std::fs::write(&file, "x").unwrap();
    let out = file.to_str().unwrap();
    let (code, stdout, stderr) =
        armcheck(&["run", "scenarios/p1-2r-three-points.toml", "--out", out]);
    assert_eq!(code, 2, "{stdout}{stderr}");
    assert!(
        stderr.contains(&format!("cannot create the output directory {out}"))
            && stderr.contains("os error"),
        "{stderr}"
    );
    let sub = file.join("sub");
    let sub = sub.to_str().unwrap();
    let (code, stdout, _) = armcheck(&["check", "scenarios/p1-2r-three-points.toml", "--out", sub]);
    assert_eq!(code, 2, "{stdout}");
    assert!(
        stdout.contains(&format!("cannot create the output directory {sub}")),
        "{stdout}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
