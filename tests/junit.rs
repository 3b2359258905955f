//! JUnit reports (`run|check --junit FILE`) read back by an independent parser (PyPI
//! `junitparser`, `tests/readers/read_junit.py`): one suite per scenario, one testcase per
//! check, failures exactly where `check` reports a scenario not as expected, an error suite for
//! a bad file, the figures CI shows.

mod common;

use std::path::{Path, PathBuf};

use common::{armcheck, python_ok, temp_dir};

/// The report as junitparser reads it.
fn read(report: &Path) -> Vec<serde_json::Value> {
    let out = python_ok("tests/readers/read_junit.py", &[report.to_str().unwrap()]);
    serde_json::from_str(&out).unwrap()
}

/// A copy of the shipped scenario `name` in `dir`, `edit` applied to its text.
fn copy(dir: &Path, name: &str, edit: impl Fn(String) -> String, as_name: &str) -> PathBuf {
    let text = std::fs::read_to_string(format!("scenarios/{name}.toml")).unwrap();
    let text = text.replace("urdf = \"arms/", "urdf = \"../../arms/");
    let path = dir.join(format!("{as_name}.toml"));
    std::fs::write(&path, edit(text)).unwrap();
    path
}

fn suite<'a>(suites: &'a [serde_json::Value], stem: &str) -> &'a serde_json::Value {
    suites
        .iter()
        .find(|s| {
            s["name"]
                .as_str()
                .unwrap()
                .ends_with(&format!("{stem}.toml"))
        })
        .unwrap_or_else(|| panic!("no suite {stem}"))
}

#[test]
fn check_writes_one_suite_per_scenario_and_fails_exactly_the_unexpected_ones() {
    let dir = temp_dir("junit-check");
    let set = dir.join("set");
    std::fs::create_dir_all(&set).unwrap();
    // Passes as declared; fails as declared; fails though declared to pass; cannot be read.
    copy(&set, "p1-2r-three-points", |t| t, "a-pass");
    copy(&set, "p1-mismatch-fails", |t| t, "b-declared");
    copy(
        &set,
        "p1-2r-three-points",
        |t| {
            t.replace(
                "torque = 40.0",
                "torque = 40.0\n[checks]\nmax_tracking_error = 1e-9",
            )
        },
        "c-unexpected",
    );
    std::fs::write(set.join("d-bad.toml"), "[arm]\nlinks = 3\n").unwrap();
    let report = dir.join("report.xml");
    let (code, stdout, stderr) = armcheck(&[
        "check",
        set.to_str().unwrap(),
        "--junit",
        report.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stdout}{stderr}");
    assert!(
        stderr.contains(&format!("wrote {}", report.display())),
        "{stderr}"
    );
    let suites = read(&report);
    assert_eq!(suites.len(), 4);
    // The text summary's counts: 2 as expected, 1 not, 1 error.
    assert!(
        stdout.contains("2 as expected, 1 not, 1 errors"),
        "{stdout}"
    );
    let failing: Vec<&str> = suites
        .iter()
        .filter(|s| s["failures"].as_u64().unwrap() + s["errors"].as_u64().unwrap() > 0)
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert_eq!(failing.len(), 2, "{failing:?}");

    let pass = suite(&suites, "a-pass");
    assert_eq!(pass["failures"], 0);
    assert_eq!(pass["properties"]["armcheck.plan-status"], "converged");
    assert_eq!(pass["properties"]["armcheck.total-time-s"], "1.917132");
    assert_eq!(pass["properties"]["armcheck.expected"], "pass");
    let names: Vec<&str> = pass["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert!(names.contains(&"plan torque j1") && names.contains(&"max tracking error j2"));
    assert!(
        pass["cases"]
            .as_array()
            .unwrap()
            .iter()
            .all(|c| c["classname"] == "p1-2r-three-points")
    );
    assert_eq!(pass["tests"].as_u64().unwrap() as usize, names.len());

    // Declared failures pass, and say so.
    let declared = suite(&suites, "b-declared");
    assert_eq!(declared["failures"], 0);
    assert_eq!(declared["properties"]["armcheck.verdict"], "fail");
    assert_eq!(declared["properties"]["armcheck.as-expected"], "true");
    let marked: Vec<&serde_json::Value> = declared["cases"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["properties"]["armcheck.declared-failure"] == "true")
        .collect();
    assert!(
        marked.iter().any(|c| c["name"] == "max tracking error j1"),
        "{marked:?}"
    );
    assert!(
        marked
            .iter()
            .all(|c| c["results"].as_array().unwrap().is_empty())
    );

    // The unexpected failure: value, limit and where in the message; the check's kind as type.
    let bad = suite(&suites, "c-unexpected");
    let failed: Vec<&serde_json::Value> = bad["cases"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| !c["results"].as_array().unwrap().is_empty())
        .collect();
    assert_eq!(failed.len(), bad["failures"].as_u64().unwrap() as usize);
    let r = &failed[0]["results"][0];
    assert_eq!(r["kind"], "failure");
    assert_eq!(r["type"], "max tracking error");
    let m = r["message"].as_str().unwrap();
    assert!(m.contains("rad > 1e-9 rad at t = "), "{m}");

    // The file that cannot be read: one error naming the file, line and field.
    let err = suite(&suites, "d-bad");
    assert_eq!(err["errors"], 1);
    let e = err["cases"][0]["results"][0]["message"].as_str().unwrap();
    assert!(e.contains("d-bad.toml:2") && e.contains("arm.links"), "{e}");
}

#[test]
fn run_writes_the_recordings_and_declared_figures_into_its_report() {
    let dir = temp_dir("junit-run");
    let out = dir.join("out");
    let report = dir.join("run.xml");
    let (code, stdout, stderr) = armcheck(&[
        "run",
        "scenarios/published/p1-thesis.toml",
        "scenarios/p3-3r-circle.toml",
        "--out",
        out.to_str().unwrap(),
        "--junit",
        report.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{stdout}{stderr}");
    let suites = read(&report);
    assert_eq!(suites.len(), 2);
    // p1-thesis breaks its jerk limit, as it declares: run's exit says fail, the report shows
    // it as declared.
    let p1 = &suites[0];
    assert_eq!(p1["failures"], 0);
    assert_eq!(p1["properties"]["armcheck.plan-status"], "fixed");
    let jerk = p1["cases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "plan jerk j2")
        .unwrap();
    assert_eq!(jerk["properties"]["armcheck.declared-failure"], "true");
    assert!(
        jerk["system_out"]
            .as_str()
            .unwrap()
            .contains("exceeds limit 30 rad/s^3")
    );
    // Where the recordings went.
    let written = suites[1]["system_out"].as_str().unwrap();
    assert!(
        written.contains("p3-3r-circle.mcap") && written.contains("p3-3r-circle.rrd"),
        "{written}"
    );
    // As many testcases as the JSON has checks.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("p3-3r-circle.json")).unwrap())
            .unwrap();
    assert_eq!(
        suites[1]["tests"].as_u64().unwrap() as usize,
        json["checks"].as_array().unwrap().len()
    );
    // A report that cannot be written (its folder is a file) is an error, and nothing is left.
    std::fs::write(dir.join("a-file"), "").unwrap();
    let nowhere = dir.join("a-file/run.xml");
    let (code, _, stderr) = armcheck(&[
        "run",
        "scenarios/p1-2r-three-points.toml",
        "--out",
        out.to_str().unwrap(),
        "--junit",
        nowhere.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("a-file"), "{stderr}");
    assert!(!nowhere.exists());
}

#[test]
fn a_merged_study_reports_its_checks_in_junit() {
    // Two shards of a study merged: the study's checks are testcases of the scenario's suite,
    // read back by junitparser, failing exactly where the merged verdict does.
    let dir = temp_dir("junit-merge");
    let study = copy(
        &dir,
        "p1-2r-three-points",
        |t| {
            t.replace(
                "torque = 40.0",
                "torque = 40.0\n[montecarlo]\nsamples = 6\nmax_failure_rate = 0.9\ntracking_quantile = { q = 0.5, max = 1e-9 }\npayload = { uniform = [0.0, 1.0] }",
            )
        },
        "study",
    );
    let mut shards = Vec::new();
    for k in 1..=2 {
        let out = dir.join(format!("shard-{k}"));
        let part = format!("hash:{k}/2");
        let (code, stdout, stderr) = armcheck(&[
            "run",
            study.to_str().unwrap(),
            "--partition",
            &part,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(
            code, 0,
            "a shard judges only its nominal run: {stdout}{stderr}"
        );
        shards.push(out.join(format!("study--shard-{k}-of-2.json")));
    }
    let report = dir.join("merged.xml");
    let (code, stdout, stderr) = armcheck(&[
        "merge",
        shards[0].to_str().unwrap(),
        shards[1].to_str().unwrap(),
        "--junit",
        report.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{stdout}{stderr}");
    let suites = read(&report);
    assert_eq!(suites.len(), 1);
    let cases = suites[0]["cases"].as_array().unwrap();
    let case = |name: &str| {
        cases
            .iter()
            .find(|c| c["name"] == name)
            .unwrap_or_else(|| panic!("no testcase {name}: {cases:?}"))
    };
    assert!(
        case("failure rate")["results"]
            .as_array()
            .unwrap()
            .is_empty()
    );
    for j in ["j1", "j2"] {
        let results = case(&format!("tracking quantile {j}"))["results"].clone();
        assert_eq!(results[0]["kind"], "failure", "{j}: {results}");
        assert!(
            results[0]["message"]
                .as_str()
                .unwrap()
                .contains("quantile of the max tracking error over 6 samples"),
            "{results}"
        );
    }
    // The suite's failures are the text's failed checks.
    let failed = stdout.matches("[FAIL]").count() as u64;
    assert_eq!(suites[0]["failures"].as_u64().unwrap(), failed, "{stdout}");
}
