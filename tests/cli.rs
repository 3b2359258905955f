//! The `armcheck` binary: exit codes, the JSON report's fields, error messages on stderr.

use std::process::Command;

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
            text.contains(&format!("joint {joint}: {quantity}")) && text.contains("exceeds limit"),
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
