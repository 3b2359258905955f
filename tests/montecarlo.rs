//! Monte Carlo studies (`[montecarlo]`): every sample is the plain run of its parameters
//! written into `[sim]` (bit for bit), `--sample I` replays it, shards merged give the
//! one-machine report, the failure-rate bound is the exact binomial one (SciPy), and bad input
//! is an exit-2 error naming the field or file.

mod common;

use std::path::{Path, PathBuf};

use common::{armcheck, python_ok, temp_dir};

/// P1's arm, path and limits; `sim` and `montecarlo` are the tables' bodies.
fn scenario(sim: &str, montecarlo: &str) -> String {
    format!(
        r#"name = "mc"
[arm]
gravity = 0.0
links = [
  {{ length = 0.30, mass = 30.0, com = 0.15, inertia = 0.225 }},
  {{ length = 0.32, mass = 19.2, com = 0.16, inertia = 0.16 }},
]
[path]
points = [[-0.1, 2.8], [0.2, 0.65], [0.9, 1.25]]
[limits]
velocity = 5.0
acceleration = 20.0
jerk = 30.0
torque = 40.0
[plan]
min_interval = 0.01
[sim]
settle_time = 0.2
{sim}
[checks]
max_tracking_error = 1e-3
{montecarlo}
"#
    )
}

/// Every knob, so that each is drawn and replayed.
const STUDY: &str = r#"[montecarlo]
samples = 6
seed = 99
mass_scale = [{ normal = [1.0, 0.05] }, { uniform = [0.95, 1.05] }]
inertia_scale = { uniform = [0.9, 1.1] }
payload = { uniform = [0.0, 2.5] }
viscous_friction = { uniform = [0.0, 0.2] }
coulomb_friction = [0.0, { uniform = [0.0, 0.5] }]
position_noise = { uniform = [0.0, 2e-5] }
velocity_noise = { normal = [1e-4, 5e-5] }
initial_offset = { normal = [0.0, 1e-4] }
delay = { uniform = [0, 3] }
"#;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// A figure of a sample or a run, bit for bit (NaN written as `null`).
fn bits(v: &serde_json::Value) -> Vec<u64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap_or(f64::NAN).to_bits())
        .collect()
}

/// `[sim]` lines of a sample's parameters as the JSON report gives them, written here (not by
/// armcheck): each knob's numbers in Rust's shortest exact form.
fn sim_lines(parameters: &serde_json::Value) -> String {
    let num = |x: &serde_json::Value| match x.as_u64() {
        Some(u) if x.is_u64() => u.to_string(),
        _ => format!("{:?}", x.as_f64().unwrap()),
    };
    let mut out = String::new();
    for (key, value) in parameters.as_object().unwrap() {
        let text = match value.as_array() {
            Some(each) => format!("[{}]", each.iter().map(num).collect::<Vec<_>>().join(", ")),
            None => num(value),
        };
        out.push_str(&format!("{key} = {text}\n"));
    }
    out
}

const FIGURES: [&str; 4] = [
    "max_tracking_error",
    "final_error",
    "max_abs_torque",
    "integration_error",
];

#[test]
fn every_sample_is_the_plain_run_of_its_parameters_and_replays_by_index() {
    let dir = temp_dir("mc-plain");
    let study = write(&dir, "study.toml", &scenario("", STUDY));
    let out = dir.join("out");
    let (code, stdout, stderr) = armcheck(&[
        "run",
        study.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(code == 0 || code == 1, "{stdout}{stderr}");
    assert!(stdout.contains("montecarlo: 6 of 6 samples"), "{stdout}");
    // No study check: the text says the study does not decide the verdict.
    assert!(stdout.contains("no study check is set"), "{stdout}");
    let study_text = stdout;
    assert!(out.join("study-montecarlo.svg").is_file());
    let report = json(&out.join("study.json"));
    let results = report["montecarlo"]["results"].as_array().unwrap().clone();
    assert_eq!(results.len(), 6);
    let mut delays = std::collections::BTreeSet::new();
    for sample in &results {
        let i = sample["index"].as_u64().unwrap();
        let params = &sample["parameters"];
        delays.insert(params["delay"].as_u64().unwrap());
        // The plain scenario: the same file without [montecarlo], the sample's [sim].
        let plain = write(
            &dir,
            &format!("plain-{i}.toml"),
            &scenario(&sim_lines(params), ""),
        );
        let plain_out = dir.join(format!("plain-out-{i}"));
        let (code, stdout, stderr) = armcheck(&[
            "run",
            plain.to_str().unwrap(),
            "--out",
            plain_out.to_str().unwrap(),
        ]);
        assert!(code == 0 || code == 1, "{stdout}{stderr}");
        let run = json(&plain_out.join(format!("plain-{i}.json")));
        for figure in FIGURES {
            assert_eq!(
                bits(&sample[figure]),
                bits(&run["sim"][figure]),
                "sample {i}: {figure}: {} vs {}",
                sample[figure],
                run["sim"][figure]
            );
        }
        assert_eq!(
            sample["saturated_steps"], run["sim"]["saturated_steps"],
            "sample {i}"
        );
        // The sample failed exactly the plain run's failed simulation checks.
        let failed: Vec<&str> = run["checks"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|c| !c["passed"].as_bool().unwrap())
            .map(|c| c["name"].as_str().unwrap())
            .collect();
        let sample_failed: Vec<&str> = sample["failed"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_str().unwrap())
            .collect();
        assert_eq!(sample_failed, failed, "sample {i}");
    }
    assert!(delays.len() > 1, "the delays drawn vary: {delays:?}");
    // `--sample I` replays sample I, recordings and all.
    let replay_out = dir.join("replay");
    let (code, stdout, stderr) = armcheck(&[
        "run",
        study.to_str().unwrap(),
        "--sample",
        "4",
        "--out",
        replay_out.to_str().unwrap(),
    ]);
    assert!(code == 0 || code == 1, "{stdout}{stderr}");
    assert!(stderr.contains("Monte Carlo sample 4 of 6"), "{stderr}");
    for ext in ["json", "mcap", "rrd", "svg"] {
        assert!(
            replay_out.join(format!("study--sample-4.{ext}")).is_file(),
            "{ext}"
        );
    }
    let replay = json(&replay_out.join("study--sample-4.json"));
    assert!(replay.get("montecarlo").is_none());
    for figure in FIGURES {
        assert_eq!(
            bits(&results[4][figure]),
            bits(&replay["sim"][figure]),
            "{figure}"
        );
    }
    // The text names the worst sample and the command that replays it.
    let worst = report["montecarlo"]["summary"]["worst"]["index"]
        .as_u64()
        .unwrap();
    assert!(
        study_text.contains(&format!(
            "replay it: armcheck run {} --sample {worst}",
            study.display()
        )),
        "{stdout}"
    );
}

/// The study section without what differs between runs (wall times).
fn deterministic(mut section: serde_json::Value) -> serde_json::Value {
    let obj = section.as_object_mut().unwrap();
    obj.remove("wall_time_s");
    obj.remove("samples_per_second");
    section
}

#[test]
fn shards_merged_give_the_one_machine_report() {
    let dir = temp_dir("mc-merge");
    let text = scenario(
        "",
        r#"[montecarlo]
samples = 11
seed = 5
max_failure_rate = 0.5
tracking_quantile = { q = 0.9, max = 2e-3 }
payload = { uniform = [0.0, 3.0] }
delay = { uniform = [0, 1] }
"#,
    );
    let study = write(&dir, "study.toml", &text);
    let one = dir.join("one");
    let (code, stdout, stderr) = armcheck(&[
        "run",
        study.to_str().unwrap(),
        "--out",
        one.to_str().unwrap(),
    ]);
    assert!(code == 0 || code == 1, "{stdout}{stderr}");
    let whole = json(&one.join("study.json"));
    assert!(whole["montecarlo"]["summary"].is_object());
    for (kind, n) in [("count", 3), ("hash", 2), ("count", 1)] {
        let mut reports = Vec::new();
        let mut seen = 0;
        for k in 1..=n {
            let out = dir.join(format!("{kind}-{k}-of-{n}"));
            let part = format!("{kind}:{k}/{n}");
            let (code, stdout, stderr) = armcheck(&[
                "run",
                study.to_str().unwrap(),
                "--partition",
                &part,
                "--out",
                out.to_str().unwrap(),
            ]);
            assert!(code == 0 || code == 1, "{part}: {stdout}{stderr}");
            let stem = if n > 1 {
                format!("study--shard-{k}-of-{n}.json")
            } else {
                "study.json".to_string()
            };
            let report = out.join(stem);
            let shard = json(&report);
            seen += shard["montecarlo"]["results"].as_array().unwrap().len();
            if n > 1 {
                // A shard's study checks wait for the merge.
                assert!(shard["montecarlo"]["summary"].is_null());
                assert!(stdout.contains("this is one shard"), "{stdout}");
                assert!(
                    !shard["checks"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .any(|c| c["kind"] == "failure rate"),
                    "{part}"
                );
            }
            reports.push(report);
        }
        assert_eq!(
            seen, 11,
            "{kind}/{n}: the shards are disjoint and cover the study"
        );
        // Merged in any order.
        reports.reverse();
        let merged_path = dir.join(format!("merged-{kind}-{n}.json"));
        let mut args = vec!["merge".to_string()];
        args.extend(reports.iter().map(|p| p.display().to_string()));
        args.extend(["--out".into(), merged_path.display().to_string()]);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let (code, stdout, stderr) = armcheck(&args);
        let expected_code = if whole["passed"].as_bool().unwrap() {
            0
        } else {
            1
        };
        assert_eq!(code, expected_code, "{stdout}{stderr}");
        let merged = json(&merged_path);
        assert_eq!(
            deterministic(merged["montecarlo"].clone()),
            deterministic(whole["montecarlo"].clone()),
            "{kind}:{n}"
        );
        assert_eq!(merged["checks"], whole["checks"], "{kind}:{n}");
        assert_eq!(merged["passed"], whole["passed"]);
        assert!(stdout.contains("montecarlo: 11 of 11 samples"), "{stdout}");
    }
}

#[test]
fn the_failure_rate_bound_is_the_exact_binomial_one() {
    // SciPy's Beta quantile (the Clopper-Pearson bound) and binomial CDF against armcheck's.
    let cases = [
        (0, 1),
        (0, 200),
        (3, 200),
        (37, 200),
        (199, 200),
        (5, 11),
        (120, 1000),
    ];
    let ours: Vec<String> = cases
        .iter()
        .map(|&(k, n)| {
            format!(
                "{k},{n},{:?}",
                armcheck::montecarlo::stats::failure_rate_upper(k, n)
            )
        })
        .collect();
    let out = python_ok("tests/reference/binomial_bound.py", &[&ours.join(";")]);
    assert!(out.contains("all agree"), "{out}");
}

#[test]
fn bad_studies_are_errors_naming_the_field() {
    let dir = temp_dir("mc-bad");
    let cases: &[(&str, &str, &str)] = &[
        (
            "samples = 5\npayload = { triangular = [0, 1] }",
            "montecarlo.payload",
            "unknown value `triangular`, expected `uniform` or `normal`",
        ),
        (
            "samples = 5\npayload = { uniform = [2.0, 1.0] }",
            "montecarlo.payload",
            "inverted",
        ),
        (
            "samples = 5\nmass_scale = { normal = [1.0, -0.1] }",
            "montecarlo.mass_scale",
            "sigma must be from 0",
        ),
        ("samples = 0", "montecarlo.samples", "from 1 to 100000"),
        ("samples = 100001", "montecarlo.samples", "from 1 to 100000"),
        (
            "samples = 5\ndelay = { uniform = [0.5, 2] }",
            "montecarlo.delay",
            "whole number",
        ),
        (
            "samples = 5\npayload = [{ uniform = [0, 1] }]",
            "montecarlo.payload",
            "one value for the whole arm",
        ),
        (
            "samples = 5\nviscous_friction = [{ uniform = [0, 1] }]",
            "montecarlo.viscous_friction",
            "1 distributions given for 2 joints",
        ),
        (
            "samples = 5\npayload = { uniform = [0, 1], normal = [0, 1] }",
            "montecarlo.payload",
            "give one distribution",
        ),
        (
            "samples = 5\ntracking_quantile = { q = 1.5, max = 1e-3 }",
            "montecarlo.tracking_quantile",
            "quantile in (0, 1]",
        ),
        (
            "samples = 5\nmax_failure_rate = 0",
            "montecarlo.max_failure_rate",
            "(0, 1]",
        ),
        (
            "samples = 5\nspread = 3",
            "montecarlo",
            "unknown field `spread`",
        ),
    ];
    for (i, (body, field, message)) in cases.iter().enumerate() {
        let path = write(
            &dir,
            &format!("bad-{i}.toml"),
            &scenario("", &format!("[montecarlo]\n{body}\n")),
        );
        let (code, stdout, stderr) =
            armcheck(&["run", path.to_str().unwrap(), "--out", "/dev/null/x"]);
        assert_eq!(code, 2, "{body}: {stdout}{stderr}");
        assert!(
            stderr.contains(&format!("bad-{i}.toml:")) && stderr.contains(field),
            "{body}: {stderr}"
        );
        assert!(stderr.contains(message), "{body}: {stderr}");
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
    // [sim] delay is checked too.
    let path = write(&dir, "delay.toml", &scenario("delay = 1001", ""));
    let (code, _, stderr) = armcheck(&["plan", path.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("sim.delay") && stderr.contains("from 0 to 1000"),
        "{stderr}"
    );
    // Partitions.
    let study = write(
        &dir,
        "study.toml",
        &scenario("", "[montecarlo]\nsamples = 3\n"),
    );
    for part in ["count:3/2", "hash:0/4", "count:1/0", "mod:1/2", "count:1"] {
        let (code, _, stderr) = armcheck(&["run", study.to_str().unwrap(), "--partition", part]);
        assert_eq!(code, 2, "{part}: {stderr}");
        assert!(stderr.contains(part), "{part}: {stderr}");
    }
    // --sample and --partition need a study; --sample needs a sample of it.
    let plain = write(&dir, "plain.toml", &scenario("", ""));
    let (code, _, stderr) = armcheck(&["run", plain.to_str().unwrap(), "--sample", "0"]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("plain.toml") && stderr.contains("no [montecarlo]"),
        "{stderr}"
    );
    let (code, _, stderr) = armcheck(&["run", study.to_str().unwrap(), "--sample", "3"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("samples 0 to 2"), "{stderr}");
}

#[test]
fn merging_reports_that_do_not_belong_together_is_an_error_naming_the_file() {
    let dir = temp_dir("mc-bad-merge");
    let run = |name: &str, montecarlo: &str, part: Option<&str>| -> PathBuf {
        let path = write(&dir, &format!("{name}.toml"), &scenario("", montecarlo));
        let out = dir.join(format!(
            "out-{name}-{}",
            part.unwrap_or("all").replace([':', '/'], "-")
        ));
        let mut args = vec![
            "run",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        if let Some(p) = part {
            args.extend(["--partition", p]);
        }
        let (code, stdout, stderr) = armcheck(&args);
        assert!(code == 0 || code == 1, "{stdout}{stderr}");
        std::fs::read_dir(&out)
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .find(|p| p.extension().is_some_and(|e| e == "json"))
            .unwrap()
    };
    let study = "[montecarlo]\nsamples = 4\nseed = 1\npayload = { uniform = [0, 1] }\n";
    let a1 = run("a", study, Some("count:1/2"));
    let a2 = run("a", study, Some("count:2/2"));
    let other_seed = run(
        "b",
        &study.replace("seed = 1", "seed = 2"),
        Some("count:2/2"),
    );
    let other_scenario = run("c", &study.replace("[0, 1]", "[0, 2]"), Some("count:2/2"));
    let plain = {
        let path = write(&dir, "plain.toml", &scenario("", ""));
        let out = dir.join("out-plain");
        armcheck(&[
            "run",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        out.join("plain.json")
    };
    let garbage = write(&dir, "garbage.json", "{ not json");
    let s = |p: &PathBuf| p.display().to_string();
    let cases: Vec<(Vec<String>, String, &str)> = vec![
        (
            vec![s(&a1), s(&other_seed)],
            s(&other_seed),
            "seed 2 differs",
        ),
        (
            vec![s(&a1), s(&other_scenario)],
            s(&other_scenario),
            "the scenario",
        ),
        (vec![s(&a1), s(&a1)], s(&a1), "given twice"),
        (vec![s(&a1)], String::new(), "2/2 missing"),
        (
            vec![s(&a1), s(&plain)],
            s(&plain),
            "no `montecarlo` section",
        ),
        (vec![s(&a1), s(&garbage)], s(&garbage), "not a JSON report"),
        (
            vec![s(&a1), dir.join("absent.json").display().to_string()],
            "absent.json".into(),
            "cannot read",
        ),
    ];
    for (files, named, message) in cases {
        let mut args = vec!["merge"];
        args.extend(files.iter().map(String::as_str));
        let (code, stdout, stderr) = armcheck(&args);
        assert_eq!(code, 2, "{files:?}: {stdout}{stderr}");
        assert!(
            stderr.contains(&named) && stderr.contains(message),
            "{files:?}: {stderr}"
        );
    }
    // A report edited by hand: a sample without one figure per joint, a study beyond the
    // sample bound.
    let mut edited = json(&a2);
    edited["montecarlo"]["results"][0]["max_tracking_error"] = serde_json::json!([1e-4]);
    let short = write(&dir, "short.json", &edited.to_string());
    let mut edited = json(&a2);
    edited["montecarlo"]["samples"] = serde_json::json!(u64::MAX);
    let huge = write(&dir, "huge.json", &edited.to_string());
    for (file, message) in [
        (&short, "one entry for each of the 2 joints"),
        (&huge, "beyond the 100000"),
    ] {
        let (code, stdout, stderr) = armcheck(&["merge", &s(file), &s(&a1)]);
        assert_eq!(code, 2, "{stdout}{stderr}");
        assert!(
            stderr.contains(&s(file)) && stderr.contains(message),
            "{stderr}"
        );
    }
    // The two halves merge.
    let (code, stdout, stderr) = armcheck(&["merge", &s(&a2), &s(&a1)]);
    assert_eq!(code, 0, "{stdout}{stderr}");
}

#[test]
fn a_study_beyond_one_machine_says_to_shard_it_and_fails() {
    // 100 000 samples of P1 (1.9e9 units of plant work) are more than one machine's share may
    // take (1e8): no sample runs, and the study fails saying how many shards it needs (even
    // with no check of its own).
    let dir = temp_dir("mc-huge");
    let path = write(
        &dir,
        "huge.toml",
        &scenario(
            "",
            "[montecarlo]\nsamples = 100000\npayload = { uniform = [0, 1] }\n",
        ),
    );
    let (code, stdout, stderr) = armcheck(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        dir.join("out").to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{stdout}{stderr}");
    assert!(
        stdout.contains("no Monte Carlo sample ran") && stdout.contains("--partition count:K/N"),
        "{stdout}"
    );
    // Its shards each fit.
    let (code, stdout, stderr) = armcheck(&[
        "run",
        path.to_str().unwrap(),
        "--partition",
        "count:7/2000",
        "--out",
        dir.join("shard").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(
        stdout.contains("montecarlo: 50 of 100000 samples"),
        "{stdout}"
    );
}

/// How far armcheck's per-sample max tracking error may be from the MuJoCo loop's (relative):
/// the issue asks for 10 %; they agree to 0.02 % (printed), so 1 % still leaves room for
/// another MuJoCo release.
const MUJOCO_REL: f64 = 0.01;

#[test]
fn twenty_samples_agree_with_an_independent_mujoco_loop() {
    let dir = temp_dir("mc-mujoco");
    let study = r#"[montecarlo]
samples = 20
seed = 3
mass_scale = { uniform = [0.9, 1.1] }
inertia_scale = { uniform = [0.9, 1.1] }
payload = { uniform = [0.0, 3.0] }
viscous_friction = { uniform = [0.0, 0.3] }
initial_offset = { uniform = [-1e-4, 1e-4] }
delay = { uniform = [0, 2] }
"#;
    let path = write(&dir, "study.toml", &scenario("", study));
    let out = dir.join("out");
    let (code, stdout, stderr) = armcheck(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(code == 0 || code == 1, "{stdout}{stderr}");
    let report = json(&out.join("study.json"));
    let csv = dir.join("plan.csv");
    let (code, _, stderr) = armcheck(&[
        "plan",
        path.to_str().unwrap(),
        "--export",
        csv.to_str().unwrap(),
        "--export-rate",
        "1000",
    ]);
    // The export's own check may find its rounded times a hair over an active limit (exit 1);
    // the file is what the reference needs.
    assert!(code == 0 || code == 1, "{stderr}");
    assert!(csv.is_file(), "{stderr}");
    let results = report["montecarlo"]["results"].as_array().unwrap();
    let spec = serde_json::json!({
        "links": [
            { "length": 0.30, "mass": 30.0, "com": 0.15, "inertia": 0.225 },
            { "length": 0.32, "mass": 19.2, "com": 0.16, "inertia": 0.16 },
        ],
        "control_rate": 1000.0,
        "natural_frequency": 40.0,
        "damping_ratio": 1.0,
        "torque": [40.0, 40.0],
        "trajectory": csv,
        "plan_time": report["total_time"],
        "samples": results.iter().map(|s| serde_json::json!({
            "index": s["index"], "parameters": s["parameters"]
        })).collect::<Vec<_>>(),
    });
    let spec_path = write(&dir, "spec.json", &spec.to_string());
    let theirs: serde_json::Value = serde_json::from_str(&python_ok(
        "tests/reference/mujoco_loop.py",
        &[spec_path.to_str().unwrap()],
    ))
    .unwrap();
    let mut worst: f64 = 0.0;
    for s in results {
        let i = s["index"].as_u64().unwrap().to_string();
        for j in 0..2 {
            let ours = s["max_tracking_error"][j].as_f64().unwrap();
            let reference = theirs[&i][j].as_f64().unwrap();
            let rel = (ours - reference).abs() / reference;
            worst = worst.max(rel);
            assert!(
                rel <= MUJOCO_REL,
                "sample {i} joint {}: armcheck {ours:e} rad, MuJoCo {reference:e} rad ({:.1} %)",
                j + 1,
                100.0 * rel
            );
        }
    }
    println!(
        "largest difference from MuJoCo over 20 samples x 2 joints: {:.2} %",
        100.0 * worst
    );
}

#[test]
fn samples_do_not_depend_on_the_number_of_threads() {
    let dir = temp_dir("mc-threads");
    let path = write(&dir, "study.toml", &scenario("", STUDY));
    let sc = armcheck::scenario::load(&path).unwrap();
    let plan = armcheck::plan::plan(&sc).unwrap();
    let mc = sc.montecarlo.clone().unwrap();
    let indices: Vec<usize> = (0..mc.samples).collect();
    let run =
        |threads| armcheck::montecarlo::run_samples(&mc, &sc, &plan, &sc.checks, &indices, threads);
    let one = run(1);
    assert_eq!(one.len(), 6);
    for threads in [2, 3, 8] {
        assert!(run(threads) == one, "{threads} threads differ from one");
    }
    // A sample alone is the sample in the study.
    let alone = armcheck::montecarlo::study::run_sample(&mc, &sc, &plan, &sc.checks, 3);
    assert!(alone == one[3]);
}
