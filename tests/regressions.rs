//! One test per defect found by hostile input and fuzzing, named after what broke, with a line
//! on what used to happen. Each runs the real binary (exit codes, stderr) or the library.

mod common;

#[path = "../benches/scale/mod.rs"]
#[allow(dead_code)]
mod scale;

use std::path::{Path, PathBuf};

use common::{armcheck, temp_dir};

use armcheck::check::{self, CheckSettings, Simulated};
use armcheck::{plan, run, scenario};

/// The shipped scenario `name` with `from` replaced by `to` (which must occur), written to a
/// temporary file.
fn edited(name: &str, from: &str, to: &str, tag: &str) -> PathBuf {
    let text = std::fs::read_to_string(format!("scenarios/{name}.toml")).unwrap();
    assert!(text.contains(from), "{from:?} not in {name}");
    let dir = temp_dir(tag);
    let path = dir.join(format!("{tag}.toml"));
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    path
}

/// Runs `armcheck run` on the file; expects exit 2 with the field named on stderr.
fn rejected(path: &Path, field: &str, fragment: &str) {
    let out = path.parent().unwrap().join("out");
    let (code, _, stderr) = armcheck(&[
        "run",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains(&format!("field `{field}`")), "{stderr}");
    assert!(stderr.contains(fragment), "{stderr:?} lacks {fragment:?}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

const P1: &str = "p1-2r-three-points";
const P2: &str = "p2-2r-ten-points";
const P2_TORQUE: &str = "torque = [500.0, 200.0]";
const P2_POINT: &str = "[0.58780, 1.35666]";

#[test]
fn denormal_velocity_limit_is_an_error_not_a_panic() {
    // Was: panic at planner.rs ("validated intervals are positive: BadInterval { value: inf }").
    let p = edited(P1, "velocity = 5.0", "velocity = 5e-324", "denormal");
    rejected(&p, "limits.velocity", "from 1e-9");
}

#[test]
fn huge_angle_is_an_error_and_a_large_one_plans_without_panic() {
    // Was: 1e11 rad panicked at problem.rs ("intervals kept positive by the bounds").
    let p = edited(P2, P2_POINT, "[1e11, 1.35666]", "angle11");
    rejected(&p, "path.points[4][0]", "at most 1000 rad");
    // Within the bound, the SQP never hands the spline a non-positive interval.
    let p = edited(P2, P2_POINT, "[999, 1.35666]", "angle999");
    let (code, stdout, stderr) = armcheck(&["plan", p.to_str().unwrap()]);
    assert!(code == 0 || code == 1, "{code}: {stderr}");
    assert!(
        !stderr.contains("panicked") && (stdout.contains("T = ") || stdout.contains("diagnosis: ")),
        "{stderr}"
    );
}

#[test]
fn huge_counts_are_errors_not_allocation_failures() {
    // Was: abort on allocation failure (starts, torque_samples), a hang (substeps).
    for (key, field) in [
        ("starts = 1000000000", "plan.starts"),
        ("torque_samples = 1000000000", "plan.torque_samples"),
        ("max_iterations = 1000000000", "plan.max_iterations"),
    ] {
        let p = edited(P2, "[plan]", &format!("[plan]\n{key}"), "counts");
        rejected(&p, field, "expected a whole number from 1 to");
    }
    let p = edited(
        P2,
        "[checks]",
        "[sim]\nsubsteps = 1000000000\n\n[checks]",
        "substeps",
    );
    rejected(&p, "sim.substeps", "from 1 to 32");
}

#[test]
fn huge_control_rate_and_settle_time_are_errors_before_the_run() {
    // Was: abort on allocation (1e12 Hz, 1e15 s) and an index panic in mcap.rs (1e300 s).
    for (key, field) in [
        ("control_rate = 1e12", "sim.control_rate"),
        ("settle_time = 1e15", "sim.settle_time"),
        ("settle_time = 1e300", "sim.settle_time"),
        ("control_rate = 1e-3", "sim.control_rate"),
    ] {
        let p = edited(
            P2,
            "[checks]",
            &format!("[sim]\n{key}\n\n[checks]"),
            "rates",
        );
        rejected(&p, field, "expected a number from");
    }
}

#[test]
fn a_plan_shorter_than_one_control_period_is_refused() {
    // Was: one control step at t = 0, the plant never stepped, and the run passed.
    let p = edited(
        P1,
        "[plan]",
        "[sim]\ncontrol_rate = 10\nnatural_frequency = 1\n\n[plan]\nintervals = [0.01, 0.01, 0.01, 0.01]",
        "period",
    );
    rejected(&p, "sim.control_rate", "less than one control period");
}

#[test]
fn plan_does_not_refuse_a_fixed_plan_whose_simulation_cannot_be_afforded() {
    // Was: `armcheck plan` refused a fixed plan of days at 1 kHz (exit 2, `sim.control_rate`),
    // although `plan` does not simulate; `run` still refuses it, naming the field.
    let p = edited(
        P1,
        "min_interval = 0.01",
        "min_interval = 0.01\nintervals = [90000.0, 90000.0, 90000.0, 90000.0]",
        "affordable",
    );
    let (code, stdout, stderr) = armcheck(&["plan", p.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{stderr}");
    assert!(stdout.contains("fixed (ok), T = 360000 s"), "{stdout}");
    rejected(&p, "sim.control_rate", "control steps, more than the");
}

#[test]
fn many_points_are_an_error_not_a_hang() {
    // Was: no answer after 60 s for 10000 points.
    let text = std::fs::read_to_string(format!("scenarios/{P1}.toml")).unwrap();
    let start = text.find("points = [").unwrap();
    let end = start + text[start..].find("\n]").unwrap() + 2;
    let many: Vec<String> = (0..10_000)
        .map(|k| format!("  [{}, {}],", 0.001 * k as f64, 1.0))
        .collect();
    let dir = temp_dir("points");
    let path = dir.join("points.toml");
    let body = format!("points = [\n{}\n]", many.join("\n"));
    std::fs::write(&path, format!("{}{}{}", &text[..start], body, &text[end..])).unwrap();
    rejected(&path, "path.points", "from 2 to 2000 points, got 10000");
}

#[test]
fn overflowing_fixed_interval_is_an_error_not_a_pass() {
    // Was: exit 0, "fixed (ok)", every maximum printed as 0 (h² overflowed to NaN).
    let p = edited(
        "published/p1-thesis",
        "intervals = [",
        "intervals = [1e200, 0.6845, 0.05, 0.2183] # was [",
        "overflow",
    );
    rejected(&p, "plan.intervals[0]", "from 1e-6 to 100000 s, got 1e+200");
}

#[test]
fn huge_natural_frequency_is_an_error() {
    // Was: NaN tracking errors printed as "[ok] tracking error 0 rad".
    let p = edited(
        P2,
        "[checks]",
        "[sim]\nnatural_frequency = 1e9\n\n[checks]",
        "omega",
    );
    rejected(&p, "sim.natural_frequency", "control rate");
}

#[test]
fn non_finite_figures_fail_their_checks_and_are_null_in_json() {
    // Was: NaN maxima and errors reported as 0 and passing. Now any non-finite figure fails
    // with a message saying so, and serialises as null.
    let sc = scenario::load(Path::new(&format!("scenarios/{P1}.toml"))).unwrap();
    let r = run::run(sc.clone()).unwrap();
    let mut s = r.sim.as_ref().unwrap().summary.clone();
    s.max_tracking_error[1] = f64::NAN;
    s.max_tracking_error_at[1].value = f64::NAN;
    s.final_error[0] = f64::INFINITY;
    let v = check::check(&sc.checks, &r.plan, Simulated::Ran(&s), Vec::new());
    assert!(!v.passed);
    let failed: Vec<_> = v.checks.iter().filter(|c| !c.passed).collect();
    assert_eq!(failed.len(), 2, "{failed:?}");
    for c in &failed {
        assert!(c.message.contains("is not finite"), "{}", c.message);
        let json = serde_json::to_value(c).unwrap();
        assert!(json["value"].is_null(), "{json}");
    }
    // A plan maximum that is not finite is a violation, never a pass.
    assert!(armcheck::plan::verify::exceeds(f64::NAN, 1.0));
    assert!(armcheck::plan::verify::exceeds(f64::INFINITY, 1.0));
    // A simulation that should have run but did not is a failed check, not a silent pass.
    let v = check::check(
        &CheckSettings {
            plan_limits: false,
            ..CheckSettings::default()
        },
        &r.plan,
        Simulated::NotRun("no reason"),
        Vec::new(),
    );
    assert!(!v.passed && v.checks.len() == 1 && v.checks[0].name == "simulation");
}

#[test]
fn headroom_plans_show_the_limit_planned_against() {
    // Was: planned against 490 N m, reported against 500 N m, no torque marked active.
    let (code, text, _) = armcheck(&["plan", "scenarios/p2-2r-ten-points-headroom.toml"]);
    assert_eq!(code, 0);
    assert!(
        text.contains("490*") && text.contains("490 [500]"),
        "{text}"
    );
    let (_, json, _) = armcheck(&["plan", "scenarios/p2-2r-ten-points-headroom.toml", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["limits"]["torque"][0], 490.0);
    assert_eq!(v["user_limits"]["torque"][0], 500.0);
    assert_eq!(v["active"]["torque"], serde_json::json!([1]));
}

#[test]
fn infeasibility_is_claimed_only_with_a_proof_naming_the_real_point() {
    // Was: limit 119.5 N m on P2's arm blamed point 1 (118.26 N m, feasible, through a 2 %
    // start margin) and never named point 9 (120.66 N m); "infeasible" without proof.
    let plan_of = |limit: &str| {
        let sc_text = std::fs::read_to_string(format!("scenarios/{P2}.toml"))
            .unwrap()
            .replacen(P2_TORQUE, &format!("torque = [{limit}, 200.0]"), 1);
        let sc = scenario::parse(&sc_text, Path::new("p2.toml")).unwrap();
        plan::plan(&sc).unwrap()
    };
    let p = plan_of("119.5");
    assert_ne!(p.status, plan::PlanStatus::Infeasible);
    let d = p.diagnosis.clone().unwrap_or_default();
    assert!(d.contains("via point 9") && d.contains("120.6561"), "{d}");
    assert!(!d.contains("point 1 ") && !d.contains("cannot fix"), "{d}");
    // Above point 9's gravity torque the plan exists.
    assert_eq!(plan_of("121").status, plan::PlanStatus::Converged);
    // Below point 1's (where the motion starts at rest) it is proven impossible, and said so.
    let p = plan_of("118");
    assert_eq!(p.status, plan::PlanStatus::Infeasible);
    let d = p.diagnosis.unwrap();
    assert!(d.contains("holding point 1") && d.contains("118.2"), "{d}");
}

#[test]
fn com_beyond_the_tip_is_an_error() {
    // Was: accepted.
    let p = edited(P2, "com = 1.5,", "com = 2.5,", "com");
    rejected(&p, "arm.links[1].com", "at most its length 1.5 m");
    // And a huge length names the length, not an interval the file never set.
    let p = edited(P2, "length = 1.5,", "length = 1e300,", "length");
    rejected(&p, "arm.links[1].length", "from 1e-6 to 1000 m");
}

#[test]
fn unknown_expected_failure_is_an_error_listing_the_names() {
    // Was: accepted; a typo gave "NOT AS EXPECTED" without saying it matched nothing.
    let p = edited(
        "published/p1-thesis",
        "expect_failures = [\"plan limits\"]",
        "expect_failures = [\"no such check\"]",
        "expect",
    );
    rejected(
        &p,
        "checks.expect_failures[0]",
        "`no such check` names no check; valid names are `plan limits`",
    );
}

#[test]
fn toml_errors_name_the_key_in_the_products_words() {
    // Was: "duplicate key" with no key; "expected struct RawArm"; "string values must be
    // quoted" for a missing value; "invalid boolean" for a bare word.
    let p = edited(P2, P2_TORQUE, "torque = [500.0, 200.0]\ntorque = 3", "dup");
    rejected(
        &p,
        "limits.torque",
        "duplicate key `torque` in table `limits` (first set on line",
    );
    let p = edited(
        P2,
        "[checks]",
        "[limits]\nvelocity = 3\n\n[checks]",
        "duptable",
    );
    rejected(&p, "limits", "the table `limits` is defined twice");
    let p = edited(
        P2,
        P2_TORQUE,
        "torque = [500.0, 200.0]\nvelocity =",
        "novalue",
    );
    rejected(&p, "limits.velocity", "no value after `=`");
    let p = edited(
        P2,
        P2_TORQUE,
        "torque = [500.0, 200.0]\njerk = fast",
        "bare",
    );
    rejected(&p, "limits.jerk", "`fast` is not a value");
    let p = edited(P2, "[arm]", "arm = \"x\"\n[xarm]", "armtype");
    let (code, _, stderr) = armcheck(&["plan", p.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        !stderr.contains("Raw") && !stderr.contains("struct"),
        "{stderr}"
    );
}

#[test]
fn huge_values_print_in_at_most_seven_digits() {
    // Was: T = 99999999999999996973312...000000 s (200 digits).
    let p = edited(
        "published/p1-thesis",
        "intervals = [",
        "intervals = [90000, 90000, 90000, 90000] # was [",
        "digits",
    );
    let text = std::fs::read_to_string(&p).unwrap().replacen(
        "[plan]",
        "[sim]\nenabled = false\n\n[plan]",
        1,
    );
    std::fs::write(&p, text).unwrap();
    let (_, text, _) = armcheck(&["plan", p.to_str().unwrap()]);
    let first = text.lines().next().unwrap();
    assert!(first.contains("T = 360000 s"), "{first}");
    assert!(text.lines().all(|l| !l.contains("0000000000")), "{text}");
}

#[test]
fn a_panicking_scenario_is_an_error_row_not_the_end_of_the_batch() {
    // Was: "a scoped thread panicked", exit 101, no summary table. A panic is the last line
    // of defence: caught per scenario and reported as armcheck's internal error.
    let err = armcheck::batch::guarded(Path::new("x.toml"), || -> anyhow::Result<()> {
        panic!("boom")
    })
    .unwrap_err();
    let msg = format!("{err:#}");
    assert!(
        msg.contains("x.toml: internal error") && msg.contains("boom"),
        "{msg}"
    );
    // A batch with a bad file among good ones: every row, the summary, exit 2.
    let dir = temp_dir("batch");
    std::fs::copy(format!("scenarios/{P1}.toml"), dir.join("good.toml")).unwrap();
    std::fs::write(dir.join("bad.toml"), "[arm\n").unwrap();
    let (code, stdout, _) = armcheck(&["check", dir.to_str().unwrap()]);
    assert_eq!(code, 2, "{stdout}");
    assert!(
        stdout.contains("bad.toml") && stdout.contains("error:"),
        "{stdout}"
    );
    assert!(
        stdout.contains("good.toml") && stdout.contains("check: 1 passed, 1 failed"),
        "{stdout}"
    );
}

#[test]
fn a_twenty_point_path_converges_rather_than_stalling_on_a_blown_up_hessian() {
    // Was: max_iterations after 398 SQP iterations, at a feasible point with stationarity
    // 0.1: the BFGS model had grown entries of 1e11 (gradient changes over tiny steps), so
    // the steps were 1e-8 and the stationarity residual was B d. The model now restarts.
    let text = scale::path_scenario(2, 20, 1);
    let sc = scenario::parse(&text, Path::new("path-2r-20.toml")).unwrap();
    let p = armcheck::plan::plan(&sc).unwrap();
    assert_eq!(
        p.status,
        armcheck::plan::PlanStatus::Converged,
        "{:?}",
        p.diagnosis
    );
    assert!(p.verification.violations.is_empty());
}

#[test]
fn a_slides_tracking_and_final_errors_are_in_metres() {
    // Was: the Stanford arm's boom (joint 3, prismatic) had its tracking and final errors in
    // rad, beside its other checks in m.
    let sc = scenario::load(Path::new("scenarios/stanford-five-points.toml")).unwrap();
    let r = run::run(sc).unwrap();
    for kind in [
        check::CheckKind::MaxTrackingError,
        check::CheckKind::FinalError,
    ] {
        for c in r.verdict.checks.iter().filter(|c| c.kind == kind) {
            let (unit, word) = if c.joint == Some(3) {
                ("m", " m ")
            } else {
                ("rad", " rad ")
            };
            assert_eq!(c.unit, unit, "{}", c.message);
            assert!(c.message.contains(word), "{}", c.message);
        }
    }
}

#[test]
fn a_key_repeated_inside_an_inline_table_is_named_with_its_table() {
    // Was: "duplicate key `links` in table `arm`" for `length` set twice in `links[1]`.
    let p = edited(
        "p1-2r-three-points",
        "{ length = 0.32, mass = 19.2",
        "{ length = 0.32, length = 0.5, mass = 19.2",
        "dupinline",
    );
    rejected(
        &p,
        "arm.links[1].length",
        "duplicate key `length` in `arm.links[1]` (first set on line 11, column 5)",
    );
    // One line, the array and the table closed after the key: the same.
    let p = edited(
        "p1-2r-three-points",
        "[plan]",
        "[montecarlo]\nsamples = 3\npayload = { uniform = [0, 1], uniform = [0, 2] }\n\n[plan]",
        "dupnested",
    );
    rejected(
        &p,
        "montecarlo.payload.uniform",
        "duplicate key `uniform` in `montecarlo.payload`",
    );
    // Quoted keys, basic and literal, and a string holding the walker's delimiters before them.
    let p = edited(
        "p1-2r-three-points",
        "[plan]",
        "[sim]\nmass_scale = [1.0, # a comment with [ and {\n 1.0]\ncontrol_rate = { \"a,{\" = 1, 'b' = 2, \"a,{\" = 3 }\n\n[plan]",
        "dupquoted",
    );
    rejected(
        &p,
        "sim.control_rate.a,{",
        "duplicate key `a,{` in `sim.control_rate` (first set on line",
    );
}
