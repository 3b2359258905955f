//! Arms from URDF: the shipped arms against Pinocchio (an independent URDF reader and rigid-body
//! library), the planar URDFs against their TOML twins, and URDF errors.

mod common;

use std::path::{Path, PathBuf};

use armcheck::model::{Arm, JointKind};
use armcheck::{plan, scenario};
use common::{armcheck, python_ok, temp_dir};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Pinocchio's inverse dynamics, mass matrix and tip position against armcheck's (on random
/// states and along every shipped plan of each arm), relative to
/// the state's largest torque, the largest mass-matrix entry and the reach (dimensionless):
/// both evaluate the same recursions in double precision.
const PINOCCHIO_REL_TOL: f64 = 1e-9;
/// The planar arms' T from URDF against the TOML twins (relative).
const TWIN_T_REL_TOL: f64 = 1e-9;

/// The shipped arms: URDF, the scenario that plans it, its tip link.
const ARMS: [(&str, &str, &str); 6] = [
    ("puma560.urdf", "puma560-five-points", "tool0"),
    ("stanford.urdf", "stanford-five-points", "tool0"),
    ("ur5e.urdf", "ur5e-six-points", "tool0"),
    ("p1-2r.urdf", "p1-2r-three-points-urdf", "tip"),
    ("p3-3r.urdf", "p3-3r-circle", "tip"),
    // The PUMA with its drives' reflected inertia (`[arm] armature`, Pinocchio's armature).
    ("puma560.urdf", "puma560-with-its-motors", "tool0"),
];

fn state_json(arm: &Arm, q: &[f64], qd: &[f64], qdd: &[f64]) -> serde_json::Value {
    let n = arm.num_joints();
    let mut tau = vec![0.0; n];
    arm.inverse_dynamics(q, qd, qdd, &mut tau);
    let m = arm.mass_matrix(q);
    let rows: Vec<Vec<f64>> = (0..n)
        .map(|r| (0..n).map(|c| m[(r, c)]).collect())
        .collect();
    serde_json::json!({
        "q": q, "qd": qd, "qdd": qdd, "tau": tau, "mass_matrix": rows,
        "tip": arm.tip_position(q),
    })
}

/// The shipped scenarios whose arm is `scenarios/arms/<urdf>`.
fn scenarios_of(urdf: &str) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir("scenarios")
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .filter(|p| {
            std::fs::read_to_string(p)
                .unwrap()
                .contains(&format!("urdf = \"arms/{urdf}\""))
        })
        .collect();
    out.sort();
    out
}

#[test]
fn pinocchio_agrees_on_every_shipped_arm() {
    let mut cases = Vec::new();
    for (k, (urdf, scenario_name, tip)) in ARMS.iter().enumerate() {
        let path = PathBuf::from(format!("scenarios/{scenario_name}.toml"));
        let sc = scenario::load(&path).unwrap();
        // The P3 twin plans from TOML: its arm is loaded from the URDF here.
        let mut arm = if urdf.ends_with("p3-3r.urdf") {
            let text = std::fs::read_to_string(format!("scenarios/arms/{urdf}")).unwrap();
            armcheck::model::urdf::chain(&text, &Default::default())
                .unwrap()
                .arm
        } else {
            sc.arm.clone()
        };
        // Gravity on, in a direction the arm's own frames do not single out.
        arm.gravity = [1.3, -2.1, -9.81];
        let n = arm.num_joints();
        let mut rng = ChaCha8Rng::seed_from_u64(k as u64 + 1);
        let mut states = Vec::new();
        for _ in 0..50 {
            let q: Vec<f64> = (0..n)
                .map(|j| match arm.joints[j].kind {
                    JointKind::Revolute => rng.random_range(-3.0..3.0),
                    JointKind::Prismatic => rng.random_range(0.3..1.2),
                })
                .collect();
            let qd: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
            let qdd: Vec<f64> = (0..n).map(|_| rng.random_range(-5.0..5.0)).collect();
            states.push(state_json(&arm, &q, &qd, &qdd));
        }
        // And along every shipped plan of this arm (its own scenario for the TOML twin).
        let mut plans = scenarios_of(urdf);
        if !plans.contains(&path) {
            plans.push(path.clone());
        }
        for other in plans {
            let sc = scenario::load(&other).unwrap();
            // Planned, or a given trajectory read from its file.
            let Ok(p) = armcheck::run::trajectory(&sc) else {
                continue;
            };
            let traj = p.trajectory;
            for i in 0..=40 {
                let st = traj.at_time(traj.duration() * i as f64 / 40.0);
                states.push(state_json(&arm, &st.q, &st.qd, &st.qdd));
            }
        }
        cases.push(serde_json::json!({
            "urdf": std::fs::canonicalize(format!("scenarios/arms/{urdf}")).unwrap(),
            "gravity": arm.gravity,
            "joints": arm.joints.iter().map(|j| j.name.clone()).collect::<Vec<_>>(),
            "tip_link": tip,
            "armature": arm.joints.iter().map(|j| j.armature).collect::<Vec<_>>(),
            "states": states,
        }));
    }
    let dir = temp_dir("pinocchio");
    let file = dir.join("cases.json");
    std::fs::write(&file, serde_json::to_string(&cases).unwrap()).unwrap();
    let stdout = python_ok(
        "tests/reference/pinocchio_dynamics.py",
        &[file.to_str().unwrap(), &PINOCCHIO_REL_TOL.to_string()],
    );
    assert_eq!(
        stdout.lines().filter(|l| l.contains("states")).count(),
        ARMS.len()
    );
}

fn total_time(path: &Path) -> f64 {
    plan::plan(&scenario::load(path).unwrap())
        .unwrap()
        .total_time()
}

#[test]
fn planar_urdf_arms_plan_as_their_toml_twins() {
    let p1 = total_time(Path::new("scenarios/p1-2r-three-points.toml"));
    let p1_urdf = total_time(Path::new("scenarios/p1-2r-three-points-urdf.toml"));
    assert!(
        (p1 - p1_urdf).abs() <= TWIN_T_REL_TOL * p1,
        "{p1} vs {p1_urdf}"
    );
    // P3 with its [arm] replaced by the URDF.
    let text = std::fs::read_to_string("scenarios/p3-3r-circle.toml").unwrap();
    let start = text.find("[arm]").unwrap();
    let end = start + text[start..].find("[path]").unwrap();
    let urdf = std::fs::canonicalize("scenarios/arms/p3-3r.urdf").unwrap();
    let twin = format!(
        "{}[arm]\nurdf = {:?}\ngravity = 0.0\n\n{}",
        &text[..start],
        urdf.to_str().unwrap(),
        &text[end..]
    );
    let dir = temp_dir("p3-urdf");
    let file = dir.join("p3-urdf.toml");
    std::fs::write(&file, twin).unwrap();
    let p3 = total_time(Path::new("scenarios/p3-3r-circle.toml"));
    let p3_urdf = total_time(&file);
    assert!(
        (p3 - p3_urdf).abs() <= TWIN_T_REL_TOL * p3,
        "{p3} vs {p3_urdf}"
    );
}

#[test]
fn the_stanford_arm_has_a_prismatic_boom_and_urdf_limits_are_defaults() {
    let sc = scenario::load(Path::new("scenarios/stanford-five-points.toml")).unwrap();
    let kinds: Vec<JointKind> = sc.arm.joints.iter().map(|j| j.kind).collect();
    assert_eq!(
        kinds.iter().filter(|&&k| k == JointKind::Prismatic).count(),
        1
    );
    assert_eq!(kinds[2], JointKind::Prismatic);
    // The UR5e scenario sets no velocity limit: the URDF's 180 deg/s applies.
    let ur = scenario::load(Path::new("scenarios/ur5e-six-points.toml")).unwrap();
    let v = ur.limits.velocity.as_ref().unwrap();
    assert!(
        v.iter().all(|&x| (x - std::f64::consts::PI).abs() < 1e-15),
        "{v:?}"
    );
    // Its torque limit is the scenario's, overriding the URDF's 150 N m on the shoulder.
    assert_eq!(ur.limits.torque.as_ref().unwrap()[1], 45.0);
}

/// A scenario on a URDF with `body` as the robot's elements; its path.
fn write_case(tag: &str, body: &str, arm_extra: &str) -> PathBuf {
    let dir = temp_dir(tag);
    let urdf = format!("<?xml version=\"1.0\"?>\n<robot name=\"r\">\n{body}\n</robot>\n");
    std::fs::write(dir.join("r.urdf"), urdf).unwrap();
    let sc = format!(
        "[arm]\nurdf = \"r.urdf\"\n{arm_extra}\n[path]\npoints = [[0.0], [1.0]]\n[limits]\nvelocity = 1.0\n"
    );
    let file = dir.join("s.toml");
    std::fs::write(&file, sc).unwrap();
    file
}

/// The load error of [`write_case`]'s scenario.
fn urdf_error(tag: &str, body: &str, arm_extra: &str) -> scenario::ScenarioError {
    scenario::load(&write_case(tag, body, arm_extra)).unwrap_err()
}

const LINK: &str = "<inertial><mass value=\"1\"/><inertia ixx=\"0.1\" ixy=\"0\" ixz=\"0\" iyy=\"0.1\" iyz=\"0\" izz=\"0.1\"/></inertial>";

#[test]
fn unsupported_urdf_elements_are_errors_naming_element_and_line() {
    // Lines: 1 the XML declaration, 2 <robot>, the body from 3 on.
    let links = format!("<link name=\"a\"/>\n<link name=\"b\">{LINK}</link>");
    let three = format!("{links}\n<link name=\"c\">{LINK}</link>");
    let joint = |name: &str, kind: &str, child: &str, extra: &str| {
        format!(
            "<joint name=\"{name}\" type=\"{kind}\"><parent link=\"a\"/><child link=\"{child}\"/><axis xyz=\"0 0 1\"/>{extra}</joint>"
        )
    };
    let floating = format!("{links}\n{}", joint("free", "floating", "b", ""));
    let e = urdf_error("floating", &floating, "");
    assert!(e.field.contains("joint \"free\"") && e.line == 5, "{e}");
    assert!(e.message.contains("floating"), "{e}");
    let e = urdf_error(
        "mimic",
        &format!(
            "{links}\n{}",
            joint("m", "revolute", "b", "<mimic joint=\"x\"/>")
        ),
        "",
    );
    assert!(
        e.field.contains("joint \"m\"") && e.message.contains("mimic"),
        "{e}"
    );
    let e = urdf_error(
        "branch",
        &format!(
            "{three}\n{}\n{}",
            joint("j1", "revolute", "b", ""),
            joint("j2", "revolute", "c", "")
        ),
        "",
    );
    assert!(e.message.contains("branches") && e.line == 3, "{e}");
    // With tip_link on one branch, the other one hangs off the base: ignored, and said so.
    let path = write_case(
        "branch-tip",
        &format!(
            "{three}\n{}\n{}",
            joint("j1", "revolute", "b", ""),
            joint("j2", "revolute", "c", "")
        ),
        "tip_link = \"b\"",
    );
    let sc = scenario::load(&path).unwrap();
    assert_eq!(sc.num_joints(), 1);
    assert!(
        sc.notes
            .iter()
            .any(|n| n.contains("\"j2\"") && n.contains("base")),
        "{:?}",
        sc.notes
    );
    let missing = format!("{links}\n{}", joint("j", "revolute", "nowhere", ""));
    let e = urdf_error("missing", &missing, "");
    assert!(e.message.contains("\"nowhere\"") && e.line == 5, "{e}");
    let e = urdf_error("not-xml", "<link name=\"a\"", "");
    assert!(e.message.contains("URDF"), "{e}");
    let negative = LINK.replace("value=\"1\"", "value=\"-1\"");
    let e = urdf_error(
        "negative-mass",
        &format!(
            "<link name=\"a\"/>\n<link name=\"b\">{negative}</link>\n{}",
            joint("j", "revolute", "b", "")
        ),
        "",
    );
    assert!(e.field.contains("link \"b\"") && e.line == 4, "{e}");
    // The CLI exits 2 with the URDF's file and line.
    let file = write_case("floating-cli", &floating, "");
    let (code, _, stderr) = armcheck(&["plan", file.to_str().unwrap()]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("r.urdf:5:"), "{stderr}");
}

/// How far past a position limit a converged plan may go (rad): the planner's feasibility
/// tolerance on rows scaled by the limits' range (2 pi here), with margin.
const POSITION_TOL: f64 = 1e-8;

#[test]
fn urdf_position_limits_hold_and_bind() {
    let file = Path::new("scenarios/ur5e-elbow-at-its-limit.toml");
    let sc = scenario::load(file).unwrap();
    let [lo, hi] = sc.position_limits[2].unwrap();
    assert_eq!([lo, hi], [-std::f64::consts::PI, std::f64::consts::PI]);
    let p = plan::plan(&sc).unwrap();
    assert!(p.passed(), "{:?}", p.verification.violations);
    // Dense sampling of the plan (independent of the exact extrema) stays inside.
    let traj = &p.trajectory;
    let worst = (0..=200_000)
        .map(|k| traj.at_time(traj.duration() * k as f64 / 200_000.0).q[2])
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(worst <= hi + POSITION_TOL, "elbow reaches {worst}");
    assert!(
        worst >= hi - 1e-6,
        "the limit should bind: elbow peaks at {worst}"
    );
    // Lifting the limit lets the spline overshoot it: the limit is what held it.
    let mut free = sc.clone();
    free.position_limits[2] = Some([-7.0, 7.0]);
    let q = plan::plan(&free).unwrap();
    let peak = q.verification.position[2].unwrap()[1].value;
    assert!(peak > hi + 1e-4, "unconstrained peak {peak}");
    assert!(q.total_time() < p.total_time());
}

#[test]
fn a_via_point_outside_its_position_limits_is_a_load_error() {
    let text = std::fs::read_to_string("scenarios/ur5e-elbow-at-its-limit.toml").unwrap();
    let text = text
        .replace(
            "urdf = \"arms/",
            &format!("urdf = \"{}/scenarios/arms/", env!("CARGO_MANIFEST_DIR")),
        )
        .replace("[0.8, -1.2, 3.14,", "[0.8, -1.2, 3.2,");
    let dir = temp_dir("outside");
    let file = dir.join("s.toml");
    std::fs::write(&file, text).unwrap();
    let e = scenario::load(&file).unwrap_err();
    assert_eq!(e.field, "path.points[2][2]", "{e}");
    assert!(e.message.contains("outside its position limits"), "{e}");
    let (code, _, _) = armcheck(&["plan", file.to_str().unwrap()]);
    assert_eq!(code, 2);
}

#[test]
fn hostile_urdfs_are_errors_not_panics() {
    let body = |name: &str| format!("<link name=\"{name}\">{LINK}</link>");
    let joint = |name: &str, parent: &str, child: &str, extra: &str| {
        format!(
            "<joint name=\"{name}\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"{child}\"/>{extra}</joint>"
        )
    };
    // A cycle: no root.
    let cycle = format!(
        "{}{}{}{}",
        body("a"),
        body("b"),
        joint("ab", "a", "b", ""),
        joint("ba", "b", "a", "")
    );
    let e = urdf_error("cycle", &cycle, "");
    assert!(e.message.contains("root"), "{e}");
    // Not finite, zero axis.
    let nan = format!(
        "<link name=\"a\"/>{}{}",
        body("b"),
        joint("j", "a", "b", "<origin xyz=\"nan 0 0\"/>")
    );
    let e = urdf_error("nan", &nan, "");
    assert!(e.field.contains("joint \"j\""), "{e}");
    let zero = format!(
        "<link name=\"a\"/>{}{}",
        body("b"),
        joint("j", "a", "b", "<axis xyz=\"0 0 0\"/>")
    );
    let e = urdf_error("zero-axis", &zero, "");
    assert!(e.message.contains("axis"), "{e}");
    // More joints than armcheck takes.
    let mut many = String::from("<link name=\"l0\"/>");
    for k in 1..=17 {
        many += &body(&format!("l{k}"));
        many += &joint(
            &format!("j{k}"),
            &format!("l{}", k - 1),
            &format!("l{k}"),
            "<axis xyz=\"0 0 1\"/>",
        );
    }
    let e = urdf_error("many", &many, "");
    assert!(e.message.contains("from 1 to 16"), "{e}");
    // A chain of only fixed joints has nothing to plan.
    let fixed = format!(
        "<link name=\"a\"/>{}<joint name=\"f\" type=\"fixed\"><parent link=\"a\"/><child link=\"b\"/></joint>",
        body("b")
    );
    let e = urdf_error("fixed-only", &fixed, "");
    assert!(e.message.contains("has 0"), "{e}");
    // Binary garbage.
    let e = urdf_error("garbage", "\u{1}\u{2}<<>>&&", "");
    assert!(e.message.contains("URDF"), "{e}");
}

/// A one-joint URDF whose joint has `limit` as its `<limit>` attributes and `kind` as its type,
/// under a scenario that sets only an acceleration limit: the load's result.
fn with_limit(
    tag: &str,
    kind: &str,
    limit: &str,
) -> Result<scenario::Scenario, scenario::ScenarioError> {
    let dir = temp_dir(tag);
    // Lines: 1 <robot>, 2 the links, 3 the joint.
    let urdf = format!(
        "<robot name=\"r\">\n<link name=\"a\"/><link name=\"b\">{LINK}</link>\n<joint name=\"j\" type=\"{kind}\"><parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/><limit {limit}/></joint>\n</robot>\n"
    );
    std::fs::write(dir.join("r.urdf"), urdf).unwrap();
    let file = dir.join("s.toml");
    std::fs::write(
        &file,
        "[arm]\nurdf = \"r.urdf\"\n[path]\npoints = [[0.0], [0.5]]\n[limits]\nacceleration = 4.0\n",
    )
    .unwrap();
    scenario::load(&file)
}

#[test]
fn urdf_limits_are_kept_or_refused_never_dropped() {
    // What sets no limit: 0 (the pre-1.2 default of an omitted value) and inf (URDF 1.2's)
    // for velocity and effort; 0 and 0 (omitted), both infinite, or both beyond 1000 rad
    // ("no limit" written as a huge number) for position.
    for (tag, limit) in [
        (
            "zeros",
            "lower=\"0\" upper=\"0\" effort=\"0\" velocity=\"0\"",
        ),
        (
            "infinite",
            "lower=\"-inf\" upper=\"inf\" effort=\"inf\" velocity=\"inf\"",
        ),
        (
            "huge",
            "lower=\"-1.7e308\" upper=\"1.7e308\" effort=\"0\" velocity=\"0\"",
        ),
    ] {
        let sc = with_limit(&format!("none-{tag}"), "revolute", limit).unwrap();
        assert!(
            sc.limits.velocity.is_none() && sc.limits.torque.is_none(),
            "{tag}"
        );
        assert!(sc.position_limits.iter().all(Option::is_none), "{tag}");
    }
    // What is kept, as written.
    let sc = with_limit(
        "kept",
        "revolute",
        "lower=\"-2\" upper=\"2.5\" effort=\"30\" velocity=\"1.5\"",
    )
    .unwrap();
    assert_eq!(sc.position_limits, vec![Some([-2.0, 2.5])]);
    assert_eq!(sc.limits.torque, Some(vec![30.0]));
    assert_eq!(sc.limits.velocity, Some(vec![1.5]));
    // A continuous joint has no position limits, whatever its <limit> says.
    let sc = with_limit(
        "continuous",
        "continuous",
        "lower=\"1\" upper=\"-1\" effort=\"30\" velocity=\"1.5\"",
    )
    .unwrap();
    assert!(sc.position_limits.iter().all(Option::is_none));
    // Everything else is a located error: a limit the file states is never silently lost
    // (NaN, negative, out of range, one-sided, inverted, no motion).
    for (tag, limit, says) in [
        ("nan-effort", "effort=\"nan\" velocity=\"1\"", "effort NaN"),
        (
            "negative-effort",
            "effort=\"-5\" velocity=\"1\"",
            "effort -5",
        ),
        (
            "tiny-effort",
            "effort=\"1e-300\" velocity=\"1\"",
            "effort 1e-300",
        ),
        (
            "huge-effort",
            "effort=\"1e13\" velocity=\"1\"",
            "effort 1e+13",
        ),
        (
            "nan-velocity",
            "effort=\"1\" velocity=\"nan\"",
            "velocity NaN",
        ),
        (
            "negative-velocity",
            "effort=\"1\" velocity=\"-1\"",
            "velocity -1",
        ),
        (
            "nan-lower",
            "lower=\"nan\" upper=\"1\" effort=\"1\" velocity=\"1\"",
            "must be numbers",
        ),
        (
            "one-sided",
            "lower=\"-inf\" upper=\"1\" effort=\"1\" velocity=\"1\"",
            "one side only",
        ),
        (
            "one-sided-huge",
            "lower=\"-1\" upper=\"1e9\" effort=\"1\" velocity=\"1\"",
            "one side only",
        ),
        (
            "inverted",
            "lower=\"1\" upper=\"-1\" effort=\"1\" velocity=\"1\"",
            "wrong way round",
        ),
        (
            "no-motion",
            "lower=\"0.5\" upper=\"0.5\" effort=\"1\" velocity=\"1\"",
            "no motion",
        ),
    ] {
        let e = with_limit(tag, "revolute", limit).unwrap_err();
        assert!(
            e.field.contains("joint \"j\"") && e.line == 3 && e.message.contains(says),
            "{tag}: {e}"
        );
    }
    // A prismatic joint's units.
    let e = with_limit("prismatic", "prismatic", "effort=\"-1\" velocity=\"1\"").unwrap_err();
    assert!(e.message.contains("-1 N must"), "{e}");
}

#[test]
fn visuals_out_of_range_are_left_out() {
    // Sizes from 0 to 1000 m (a mesh's scale factors too, either sign): kept; NaN, negative,
    // infinite or larger: not drawn (the body then gets its stand-in), never a panic.
    let visual = |geometry: &str| {
        format!(
            "<robot name=\"r\"><link name=\"a\"/><link name=\"b\">{LINK}<visual><geometry>{geometry}</geometry></visual></link><joint name=\"j\" type=\"continuous\"><parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/></joint></robot>"
        )
    };
    let drawn = |geometry: &str| {
        armcheck::model::urdf::chain(&visual(geometry), &Default::default())
            .unwrap()
            .visuals[0]
            .len()
    };
    for kept in [
        "<box size=\"0.1 0.2 1000\"/>",
        "<cylinder radius=\"0.05\" length=\"0.3\"/>",
        "<sphere radius=\"0\"/>",
        "<mesh filename=\"m.stl\" scale=\"-1 1 0.001\"/>",
    ] {
        assert_eq!(drawn(kept), 1, "{kept}");
    }
    for left_out in [
        "<box size=\"nan 1 1\"/>",
        "<box size=\"-1 1 1\"/>",
        "<cylinder radius=\"-1\" length=\"1\"/>",
        "<cylinder radius=\"0.1\" length=\"inf\"/>",
        "<sphere radius=\"1e300\"/>",
        "<mesh filename=\"m.stl\" scale=\"nan 1 1\"/>",
        "<mesh filename=\"m.stl\" scale=\"1 1e9 1\"/>",
    ] {
        assert_eq!(drawn(left_out), 0, "{left_out}");
    }
}

#[test]
fn unreadable_urdfs_name_the_line() {
    // urdf-rs's own messages have no line; armcheck finds where the file goes wrong.
    // Lines: 1 the XML declaration, 2 <robot>, 3 the base link, 4 link b, 5 the joint.
    let case = |link_b: &str, joint: &str| {
        format!(
            "<link name=\"a\"/>\n<link name=\"b\">{link_b}</link>\n<joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/>{joint}</joint>"
        )
    };
    let limit = "<limit lower=\"-1\" upper=\"1\" effort=\"10\" velocity=\"1\"/>";
    for (tag, body, line, field, says) in [
        (
            "empty-effort",
            case(LINK, &limit.replace("effort=\"10\"", "effort=\"\"")),
            5,
            "joint \"j\"",
            "<limit> effort=\"\" must be a number",
        ),
        (
            "no-velocity",
            case(LINK, &limit.replace(" velocity=\"1\"", "")),
            5,
            "joint \"j\"",
            "needs a velocity",
        ),
        (
            "short-axis",
            case(LINK, &format!("<axis xyz=\"0 1\"/>{limit}")),
            5,
            "joint \"j\"",
            "<axis> xyz=\"0 1\" must be 3 numbers",
        ),
        (
            "mass-unit",
            case(&LINK.replace("value=\"1\"", "value=\"1kg\""), limit),
            4,
            "link \"b\"",
            "<mass> value=\"1kg\" must be a number",
        ),
        (
            "hinge",
            case(LINK, limit).replace("type=\"revolute\"", "type=\"hinge\""),
            5,
            "joint \"j\"",
            "type=\"hinge\" is not a URDF joint type",
        ),
        (
            "unclosed",
            case(LINK, limit).replace("</joint>", "</joint"),
            6,
            "",
            "not well-formed XML",
        ),
    ] {
        let e = urdf_error(tag, &body, "");
        assert!(
            e.line == line && e.field == field && e.message.contains(says),
            "{tag}: {e}"
        );
        // The reader's own words are kept.
        assert!(
            tag == "unclosed" || e.message.contains("the URDF reader says"),
            "{tag}: {e}"
        );
    }
}
