//! Trajectories from files, checked against what users bring and against independent
//! references: Ruckig's and TOPP-RA's motions for the UR5e written by PyYAML, csv and
//! mcap-ros2-support (`tests/reference/peer_trajectories.py`), ros2_control's interpolation
//! transcribed into numpy, and the round trip of an exported plan.

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use common::{armcheck, python, temp_dir};
use serde_json::Value;

/// Maxima of the interpolant, armcheck's against the numpy reference's (relative): both are
/// exact maxima of the same polynomials in floating point, by different algebra (armcheck in the
/// segment's fraction, the reference in t - t_i as ros2_control) and root finders.
const MAXIMA_REL_TOL: f64 = 1e-6;

/// What the file's own rounding allows a jerk maximum to differ by (dimensionless factor): a
/// segment's jerk is a combination of its end positions divided by h^3, so positions known to
/// one part in 2^53 give the jerk to about `JERK_CONDITIONING * eps * max|q| / h^3`
/// (the sum of the quintic's jerk-coefficient weights, 6*20 + 24*30 + 60*12 = 1560, doubled).
const JERK_CONDITIONING: f64 = 3120.0;

/// The interpolant at a time, armcheck's (exported at `--export-rate`) against the numpy
/// transcription of ros2_control's formulas: positions (rad).
const INTERPOLANT_Q_TOL: f64 = 1e-12;

/// The same for velocities (rad/s) and accelerations (rad/s^2), relative to the segment's scale
/// (the derivative of a polynomial evaluated in two forms, each with rounding of order eps).
const INTERPOLANT_DERIVATIVE_REL_TOL: f64 = 1e-9;

/// The UR5e's joint-name mapping, as the shipped scenarios have it.
const UR_MAP: &str = r#"joints = { shoulder_pan_joint = "joint1", shoulder_lift_joint = "joint2", elbow_joint = "joint3", wrist_1_joint = "joint4", wrist_2_joint = "joint5", wrist_3_joint = "joint6" }"#;

/// The peers' files, made once per test binary.
fn peers() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = temp_dir("peers");
        let out = python(
            "tests/reference/peer_trajectories.py",
            &["make", dir.to_str().unwrap()],
        );
        assert!(
            out.status.success(),
            "peer_trajectories.py make failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        dir
    })
}

/// A scenario validating `file` on the shipped UR5e with the peers' limits, written to `dir`.
fn scenario(dir: &Path, name: &str, file: &Path, extra: &str) -> PathBuf {
    let urdf = std::fs::canonicalize("scenarios/arms/ur5e.urdf").unwrap();
    let text = format!(
        "name = \"{name}\"\n[arm]\nurdf = \"{}\"\n[trajectory]\nfile = \"{}\"\n{UR_MAP}\n[limits]\nvelocity = 1.5\nacceleration = 4.0\njerk = 40.0\n{extra}",
        urdf.display(),
        file.display()
    );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// `armcheck plan --json` of `scenario`: (exit code, the report).
fn plan_json(scenario: &Path) -> (i32, Value) {
    let (code, out, err) = armcheck(&["plan", scenario.to_str().unwrap(), "--json"]);
    let value = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out} {err}"));
    (code, value)
}

/// The per-joint maxima of `quantity` in a plan report (`null`, i.e. unbounded, as infinity).
fn maxima(report: &Value, quantity: &str) -> Vec<f64> {
    report["max"][quantity]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap_or(f64::INFINITY))
        .collect()
}

fn reference() -> Value {
    let text = std::fs::read_to_string(peers().join("reference.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn reference_maxima(stem: &str, quantity: &str) -> Vec<f64> {
    reference()[stem][quantity]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap_or(f64::INFINITY))
        .collect()
}

#[test]
fn peer_trajectories_validate_alike_in_three_formats_and_match_the_reference() {
    let dir = temp_dir("three-formats");
    for stem in ["ruckig-switches", "ruckig-1khz", "toppra-100hz"] {
        let reports: Vec<(String, i32, Value)> = ["yaml", "csv", "mcap"]
            .iter()
            .map(|fmt| {
                let file = peers().join(format!("{stem}.{fmt}"));
                let sc = scenario(&dir, &format!("{stem}-{fmt}"), &file, "");
                let (code, report) = plan_json(&sc);
                (fmt.to_string(), code, report)
            })
            .collect();
        let (_, code0, first) = &reports[0];
        // The smallest segment sets how well the file's positions pin the jerk down.
        let h_min = first["intervals"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .fold(f64::INFINITY, f64::min);
        let q_max = 2.5; // rad: every UR5e position in these files is below it
        for (fmt, code, report) in &reports {
            assert_eq!(code, code0, "{stem}.{fmt}: a different verdict");
            assert_eq!(report["status"], "given");
            for quantity in ["velocity", "acceleration", "jerk", "torque"] {
                assert_eq!(
                    maxima(report, quantity),
                    maxima(first, quantity),
                    "{stem}.{fmt}: {quantity} maxima differ between formats"
                );
            }
            assert_eq!(report["total_time"], first["total_time"]);
        }
        for quantity in ["velocity", "acceleration", "jerk"] {
            let ours = maxima(first, quantity);
            let theirs = reference_maxima(stem, quantity);
            for j in 0..6 {
                let allowance = if quantity == "jerk" {
                    JERK_CONDITIONING * f64::EPSILON * q_max / h_min.powi(3)
                } else {
                    0.0
                };
                let (a, b) = (ours[j], theirs[j]);
                assert!(
                    (a.is_infinite() && b.is_infinite())
                        || (a - b).abs() <= MAXIMA_REL_TOL * b.abs() + allowance,
                    "{stem}: joint {} {quantity}: armcheck {a}, reference {b}",
                    j + 1
                );
            }
        }
    }
}

#[test]
fn ruckig_at_its_switch_times_holds_its_limits_and_fails_one_set_5_percent_below() {
    let dir = temp_dir("ruckig-limits");
    let file = peers().join("ruckig-switches.csv");
    let (code, report) = plan_json(&scenario(&dir, "at-limits", &file, ""));
    assert_eq!(code, 0, "{}", report["violations"]);
    let jerk = maxima(&report, "jerk");
    // Joint 2's largest jerk, 5 % below: that joint and quantity fail, nothing else.
    let tight = 0.95 * jerk[1];
    let sc = scenario(&dir, "tight", &file, "[checks]\nplan_limits = true\n");
    let text = std::fs::read_to_string(&sc).unwrap().replace(
        "jerk = 40.0",
        &format!("jerk = [40.0, {tight}, 40.0, 40.0, 40.0, 40.0]"),
    );
    std::fs::write(&sc, text).unwrap();
    let (code, report) = plan_json(&sc);
    assert_eq!(code, 1);
    let violations = report["violations"].as_array().unwrap();
    assert_eq!(violations.len(), 1, "{violations:?}");
    assert_eq!(violations[0]["joint"], 2);
    assert_eq!(violations[0]["quantity"], "jerk");
    let message = violations[0]["message"].as_str().unwrap();
    assert!(
        message.starts_with("joint2: jerk ") && message.contains("by 5.26"),
        "{message}"
    );
}

#[test]
fn ruckig_sampled_at_1_khz_breaks_its_own_jerk_limit_and_says_where() {
    let dir = temp_dir("ruckig-1khz");
    let (code, report) = plan_json(&scenario(
        &dir,
        "sampled",
        &peers().join("ruckig-1khz.mcap"),
        "",
    ));
    assert_eq!(code, 1);
    let limits = reference()["_peer_limits"].clone();
    let jerk = maxima(&report, "jerk");
    // Every joint over Ruckig's 40 rad/s^3 on the quintic segments between its samples, the
    // worst by more than a third.
    let over = jerk.iter().map(|j| j / 40.0).fold(0.0, f64::max);
    assert!(over > 1.3, "largest jerk only {over} x the limit");
    assert_eq!(limits["jerk"], 40.0);
    for v in report["violations"].as_array().unwrap() {
        let m = v["message"].as_str().unwrap();
        assert!(
            m.contains("exceeds limit") && m.contains("on segment") && m.contains("worst at t ="),
            "{m}"
        );
    }
}

#[test]
fn a_positions_only_trajectory_has_unbounded_acceleration_at_its_points() {
    let dir = temp_dir("positions-only");
    let (code, report) = plan_json(&scenario(
        &dir,
        "linear",
        &peers().join("ruckig-positions-only.csv"),
        "",
    ));
    assert_eq!(code, 1);
    for quantity in ["acceleration", "jerk", "torque"] {
        assert!(
            report["max"][quantity]
                .as_array()
                .unwrap()
                .iter()
                .all(Value::is_null),
            "{quantity}: {}",
            report["max"][quantity]
        );
    }
    let jumps = report["jumps"].as_array().unwrap();
    assert!(jumps.iter().all(|j| j["order"] == 1));
    let m: Vec<&str> = report["violations"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["message"].as_str().unwrap())
        .collect();
    assert!(
        m.iter().any(|m| m.starts_with("joint1: acceleration is unbounded at ")
            && m.contains(" points (the velocity jumps there; the largest jump, 0.6833333 rad/s, is at point 34 (t = 5.6083 s): linear interpolation)")),
        "{m:?}"
    );
    // The velocity itself is the linear segments' slopes: the reference's maxima.
    let ours = maxima(&report, "velocity");
    let theirs = reference_maxima("ruckig-positions-only", "velocity");
    for j in 0..6 {
        assert!((ours[j] - theirs[j]).abs() <= MAXIMA_REL_TOL * theirs[j]);
    }
}

#[test]
fn the_interpolant_is_ros2_controls_at_random_times() {
    let dir = temp_dir("interpolant");
    // A rate that puts the samples anywhere between the files' points.
    let rate = 737.3;
    for (stem, fmt) in [
        ("ruckig-switches", "yaml"),
        ("ruckig-cubic", "yaml"),
        ("ruckig-positions-only", "csv"),
        ("toppra-100hz", "csv"),
    ] {
        let file = peers().join(format!("{stem}.{fmt}"));
        let sc = scenario(&dir, stem, &file, "");
        let out = dir.join(format!("{stem}-resampled.csv"));
        let (code, _, err) = armcheck(&[
            "plan",
            sc.to_str().unwrap(),
            "--export",
            out.to_str().unwrap(),
            "--export-rate",
            &rate.to_string(),
        ]);
        assert!(code == 0 || code == 1, "{stem}: {err}");
        // armcheck's samples, and the times they were taken at (k / rate).
        let text = std::fs::read_to_string(&out).unwrap();
        let rows: Vec<Vec<f64>> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect();
        let n = rows.len() - 1; // the last row is the end, not k / rate
        let times: Vec<f64> = (0..n).map(|k| k as f64 / rate).collect();
        // The reference, from the file's own points.
        let points = file_points(&file);
        let pts = dir.join(format!("{stem}-points.json"));
        std::fs::write(&pts, points.to_string()).unwrap();
        let ts = dir.join(format!("{stem}-times.json"));
        std::fs::write(&ts, serde_json::to_string(&times).unwrap()).unwrap();
        let out = python(
            "tests/reference/peer_trajectories.py",
            &["sample", pts.to_str().unwrap(), ts.to_str().unwrap()],
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let reference: Value = serde_json::from_slice(&out.stdout).unwrap();
        let mut worst = [0.0f64; 3];
        for k in 0..n {
            for j in 0..6 {
                for (c, field) in ["q", "v", "a"].iter().enumerate() {
                    let ours = rows[k][1 + j + 6 * c];
                    let theirs = reference[field][k][j].as_f64().unwrap();
                    let tol = if c == 0 {
                        INTERPOLANT_Q_TOL
                    } else {
                        INTERPOLANT_DERIVATIVE_REL_TOL * theirs.abs().max(1.0)
                    };
                    worst[c] = worst[c].max((ours - theirs).abs());
                    assert!(
                        (ours - theirs).abs() <= tol,
                        "{stem}: t = {}: joint {} {field}: armcheck {ours}, ros2_control {theirs}",
                        times[k],
                        j + 1
                    );
                }
            }
        }
        eprintln!(
            "{stem}: largest differences q {:.1e}, v {:.1e}, a {:.1e}",
            worst[0], worst[1], worst[2]
        );
    }
}

/// A trajectory file's points as the reference reads them ({time, positions, velocities?,
/// accelerations?}), from its CSV or YAML by Python's own parsers.
fn file_points(file: &Path) -> Value {
    let script = r#"
import csv, json, sys, yaml
path = sys.argv[1]
if path.endswith('.csv'):
    rows = list(csv.reader(open(path)))
    head, rows = rows[0], rows[1:]
    n = sum(1 for h in head[1:] if '.' not in h)
    pv = any(h.endswith('.velocity') for h in head)
    pa = any(h.endswith('.acceleration') for h in head)
    out = {'time': [float(r[0]) for r in rows], 'positions': [[float(x) for x in r[1:1+n]] for r in rows]}
    out['velocities'] = [[float(x) for x in r[1+n:1+2*n]] for r in rows] if pv else None
    out['accelerations'] = [[float(x) for x in r[1+2*n:1+3*n]] for r in rows] if pa else None
else:
    msg = next(yaml.safe_load_all(open(path)))
    pts = msg['points']
    t = lambda d: d['sec'] + d['nanosec'] * 1e-9
    out = {'time': [t(p['time_from_start']) for p in pts], 'positions': [p['positions'] for p in pts]}
    out['velocities'] = [p['velocities'] for p in pts] if pts[0]['velocities'] else None
    out['accelerations'] = [p['accelerations'] for p in pts] if pts[0]['accelerations'] else None
print(json.dumps(out))
"#;
    let dir = temp_dir("file-points");
    let py = dir.join("points.py");
    std::fs::write(&py, script).unwrap();
    let out = python(py.to_str().unwrap(), &[file.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn an_exported_plan_reads_back_to_the_same_maxima_and_closed_loop() {
    let dir = temp_dir("round-trip");
    let planned = Path::new("scenarios/ur5e-six-points.toml");
    let mut exported = Vec::new();
    for fmt in ["yaml", "csv"] {
        let file = dir.join(format!("plan.{fmt}"));
        let (code, out, err) = armcheck(&[
            "plan",
            planned.to_str().unwrap(),
            "--export",
            file.to_str().unwrap(),
            "--json",
        ]);
        assert_eq!(code, 0, "{err}");
        assert!(err.contains(&format!("wrote {}", file.display())), "{err}");
        let report: Value = serde_json::from_str(&out).unwrap();
        assert_eq!(report["status"], "converged");
        exported.push((file, report));
    }
    // The same arm and limits, the trajectory from the exported file.
    let original = std::fs::read_to_string(planned).unwrap();
    let urdf = std::fs::canonicalize("scenarios/arms/ur5e.urdf").unwrap();
    let limits = &original[original.find("[limits]").unwrap()..original.find("[plan]").unwrap()];
    let mut tracking = Vec::new();
    for (file, report) in &exported {
        let sc = dir.join(format!(
            "import-{}.toml",
            file.extension().unwrap().to_str().unwrap()
        ));
        std::fs::write(
            &sc,
            format!(
                "[arm]\nurdf = \"{}\"\n[trajectory]\nfile = \"{}\"\n{limits}",
                urdf.display(),
                file.display()
            ),
        )
        .unwrap();
        let (code, back) = plan_json(&sc);
        assert_eq!(code, 0, "{}", back["violations"]);
        assert_eq!(back["status"], "given");
        assert_eq!(back["total_time"], report["total_time"]);
        for quantity in ["velocity", "acceleration", "jerk", "torque"] {
            let (a, b) = (maxima(report, quantity), maxima(&back, quantity));
            for j in 0..6 {
                assert!(
                    (a[j] - b[j]).abs() <= 1e-12 * a[j].abs(),
                    "{quantity} joint {}: exported {} read back {}",
                    j + 1,
                    a[j],
                    b[j]
                );
            }
        }
        let (code, out, err) = armcheck(&[
            "run",
            sc.to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
            "--json",
        ]);
        assert_eq!(code, 0, "{err}");
        let run: Value = serde_json::from_str(&out).unwrap();
        tracking.push(run["sim"]["max_tracking_error"].clone());
    }
    assert_eq!(
        tracking[0], tracking[1],
        "YAML and CSV give different closed loops"
    );
    // The exported plan's closed loop is the planned one's: its knots moved by at most half a
    // nanosecond, far inside the integration error the run states.
    let (code, out, _) = armcheck(&[
        "run",
        planned.to_str().unwrap(),
        "--out",
        dir.join("p").to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0);
    let run: Value = serde_json::from_str(&out).unwrap();
    let integration = run["sim"]["integration_error"].as_array().unwrap();
    for j in 0..6 {
        let a = run["sim"]["max_tracking_error"][j].as_f64().unwrap();
        let b = tracking[0][j].as_f64().unwrap();
        assert!(
            (a - b).abs() <= integration[j].as_f64().unwrap(),
            "joint {}: planned {a}, exported {b}",
            j + 1
        );
    }
}

#[test]
fn check_validates_every_file_a_pattern_matches_one_row_each() {
    let dir = temp_dir("check-glob");
    let sc = scenario(&dir, "ur5e", &peers().join("ruckig-switches.yaml"), "");
    let pattern = format!("{}/ruckig-*.yaml", peers().display());
    let (code, out, err) = armcheck(&["check", sc.to_str().unwrap(), "--trajectory", &pattern]);
    // ruckig-1khz, ruckig-cubic, ruckig-positions-only and ruckig-switches: only the last passes,
    // and every one expects to.
    assert_eq!(code, 1, "{out}{err}");
    for stem in [
        "ruckig-1khz",
        "ruckig-cubic",
        "ruckig-positions-only",
        "ruckig-switches",
    ] {
        assert_eq!(
            out.lines()
                .filter(|l| l.contains(&format!("{stem}.yaml")))
                .count(),
            1,
            "{stem}: {out}"
        );
    }
    assert!(out.contains("4 scenarios in"), "{out}");
    assert!(out.contains("check: 1 passed, 3 failed"), "{out}");
    // `run` with two files writes two summaries, named after the scenario and the file.
    let out_dir = dir.join("out");
    let (code, _, err) = armcheck(&[
        "run",
        sc.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
        "--trajectory",
        peers().join("ruckig-switches.csv").to_str().unwrap(),
        peers().join("ruckig-switches.mcap").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    for stem in [
        "ur5e--ruckig-switches.json",
        "ur5e--ruckig-switches.mcap",
        "ur5e--ruckig-switches.rrd",
    ] {
        assert!(out_dir.join(stem).is_file(), "{stem}: {err}");
    }
    assert!(err.contains("wrote "), "{err}");
    // A pattern that matches nothing is an error.
    let (code, _, err) = armcheck(&[
        "check",
        sc.to_str().unwrap(),
        "--trajectory",
        "/nonexistent/*.yaml",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("no trajectory file matches `/nonexistent/*.yaml`"),
        "{err}"
    );
}
