//! A URDF tree cut into a chain, on small trees whose answers are worked out by hand here: a
//! branch off the chain locked and folded (its mass, centre of mass and inertia by the
//! parallel-axis theorem), a branch off the base ignored, bodies past the tip folded or ignored,
//! `[arm] locked` and its errors; `package://` meshes found as the ROS tools find them, and the
//! note when one is not; joint names in checks and `expect_failures`; an unplanned run's JSON.

mod common;

use std::path::{Path, PathBuf};

use armcheck::model::urdf::Place;
use armcheck::scenario;
use common::temp_dir;

/// Hand-computed mass properties against the folded bodies (kg, m, kg m^2): sums of a few
/// products of short decimals.
const FOLD_TOL: f64 = 1e-12;

fn link(name: &str, mass: f64, com: [f64; 3], inertia: f64, visual: &str) -> String {
    format!(
        "<link name=\"{name}\"><inertial><origin xyz=\"{} {} {}\"/><mass value=\"{mass}\"/><inertia ixx=\"{inertia}\" ixy=\"0\" ixz=\"0\" iyy=\"{inertia}\" iyz=\"0\" izz=\"{inertia}\"/></inertial>{visual}</link>",
        com[0], com[1], com[2]
    )
}

fn joint(
    name: &str,
    kind: &str,
    parent: &str,
    child: &str,
    xyz: &str,
    axis: &str,
    extra: &str,
) -> String {
    format!(
        "<joint name=\"{name}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"{child}\"/><origin xyz=\"{xyz}\"/><axis xyz=\"{axis}\"/>{extra}</joint>"
    )
}

const LIMIT: &str = "<limit lower=\"-3\" upper=\"3\" effort=\"100\" velocity=\"2\"/>";

/// base -> j1 (z) -> l1 -> j2 (y, 0.3 m up) -> l2 -> jf (slide x, 0.2 m out, [0.01, 0.04] m)
/// -> finger; l1 -> jb (z, 0.5 m out) -> lb, a branch off the chain; base -> jh -> head, a
/// branch off the base.
fn tree() -> String {
    [
        link("base", 0.0, [0.0; 3], 0.0, ""),
        link("l1", 1.0, [0.0; 3], 0.01, ""),
        link("lb", 2.0, [0.1, 0.0, 0.0], 0.02, ""),
        link("l2", 1.0, [0.0; 3], 0.01, ""),
        link("finger", 0.5, [0.0; 3], 0.001, ""),
        link("head", 3.0, [0.0; 3], 0.03, ""),
        joint("j1", "revolute", "base", "l1", "0 0 0", "0 0 1", LIMIT),
        joint("jb", "revolute", "l1", "lb", "0.5 0 0", "0 0 1", LIMIT),
        joint("j2", "revolute", "l1", "l2", "0 0 0.3", "0 1 0", LIMIT),
        joint(
            "jf",
            "prismatic",
            "l2",
            "finger",
            "0.2 0 0",
            "1 0 0",
            "<limit lower=\"0.01\" upper=\"0.04\" effort=\"10\" velocity=\"0.1\"/>",
        ),
        joint("jh", "revolute", "base", "head", "0 0 1", "0 0 1", LIMIT),
    ]
    .join("\n")
}

/// A scenario in a fresh folder on a URDF of `body`, with `arm_extra` in `[arm]`.
fn case(tag: &str, body: &str, arm_extra: &str, joints: usize) -> PathBuf {
    let dir = temp_dir(tag);
    write_case(&dir, "robot.urdf", body, arm_extra, joints)
}

fn write_case(dir: &Path, urdf: &str, body: &str, arm_extra: &str, joints: usize) -> PathBuf {
    let file = dir.join(urdf);
    std::fs::create_dir_all(file.parent().unwrap()).unwrap();
    std::fs::write(
        &file,
        format!("<?xml version=\"1.0\"?>\n<robot name=\"r\">\n{body}\n</robot>\n"),
    )
    .unwrap();
    let zeros = vec!["0.0"; joints].join(", ");
    let ones = vec!["0.5"; joints].join(", ");
    let sc = format!(
        "[arm]\nurdf = \"{urdf}\"\n{arm_extra}\n[path]\npoints = [[{zeros}], [{ones}]]\n[limits]\nacceleration = 2.0\n[sim]\nenabled = false\n"
    );
    let path = dir.join("s.toml");
    std::fs::write(&path, sc).unwrap();
    path
}

#[test]
fn a_branch_off_the_chain_folds_a_branch_off_the_base_does_not() {
    let sc = scenario::load(&case("fold", &tree(), "tip_link = \"l2\"", 2)).unwrap();
    let names: Vec<&str> = sc.arm.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["j1", "j2"]);
    // Body 1: l1 (1 kg at 0) and lb (2 kg, its centre 0.6 m out with jb at 0): 3 kg at 0.4 m;
    // about that centre I_xx = 0.01 + 0.02, I_zz = I_yy = 0.01 + 1 (0.4)^2 + 0.02 + 2 (0.2)^2.
    let b1 = &sc.arm.joints[0].body;
    assert!((b1.mass - 3.0).abs() <= FOLD_TOL);
    assert!(
        (b1.com[0] - 0.4).abs() <= FOLD_TOL && b1.com[1].abs() <= FOLD_TOL,
        "{b1:?}"
    );
    assert!((b1.inertia[0][0] - 0.03).abs() <= FOLD_TOL, "{b1:?}");
    assert!((b1.inertia[1][1] - 0.27).abs() <= FOLD_TOL, "{b1:?}");
    assert!((b1.inertia[2][2] - 0.27).abs() <= FOLD_TOL, "{b1:?}");
    // Body 2: l2 and the finger past the tip (0.5 kg at 0.21 m: jf at its lower limit, 0.01 m,
    // the position nearest zero): 1.5 kg at 0.07 m.
    let b2 = &sc.arm.joints[1].body;
    assert!((b2.mass - 1.5).abs() <= FOLD_TOL);
    assert!((b2.com[0] - 0.07).abs() <= FOLD_TOL, "{b2:?}");
    // The head is nobody's.
    let total: f64 = sc.arm.joints.iter().map(|j| j.body.mass).sum();
    assert!((total - 4.5).abs() <= FOLD_TOL);
    let find = |n: &str| sc.locked.iter().find(|j| j.name == n).unwrap();
    assert_eq!(find("jh").place, Place::Base);
    assert!(!find("jh").folded && (find("jh").mass - 3.0).abs() <= FOLD_TOL);
    assert_eq!(find("jb").place, Place::Body(0));
    assert!(find("jb").folded && !find("jb").past_tip);
    assert!(find("jf").past_tip && find("jf").folded && find("jf").position == 0.01);
    let notes = sc.notes.join("\n");
    assert!(notes.contains("\"jh\" at 0 rad (3 kg)"), "{notes}");
    assert!(
        notes.contains("branching off the chain") && notes.contains("\"jb\""),
        "{notes}"
    );
    assert!(
        notes.contains("past the tip link \"l2\"") && notes.contains("0.5 kg in all"),
        "{notes}"
    );
}

#[test]
fn locked_positions_move_the_folded_mass_and_bad_ones_are_located_errors() {
    // jb at 90 deg (the scenario's angle unit): lb's centre at (0.5, 0.1, 0); body 1's centre
    // (1/3, 0.2/3, 0).
    let path = case(
        "locked",
        &tree(),
        "tip_link = \"l2\"\nlocked = { jb = 90.0, jf = 0.03 }",
        2,
    );
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, format!("angle_unit = \"deg\"\n{text}")).unwrap();
    let sc = scenario::load(&path).unwrap();
    let b1 = &sc.arm.joints[0].body;
    assert!((b1.com[0] - 1.0 / 3.0).abs() <= FOLD_TOL, "{b1:?}");
    assert!((b1.com[1] - 0.2 / 3.0).abs() <= FOLD_TOL, "{b1:?}");
    // The slide takes metres whatever the angle unit: 0.5 kg at 0.23 m.
    let b2 = &sc.arm.joints[1].body;
    assert!((b2.com[0] - 0.5 * 0.23 / 1.5).abs() <= FOLD_TOL, "{b2:?}");
    for (locked, words) in [
        ("{ nope = 1.0 }", "does not have"),
        ("{ j2 = 1.0 }", "is a joint of the chain"),
        ("{ jf = 0.5 }", "outside its position limits"),
    ] {
        let path = case(
            "locked-bad",
            &tree(),
            &format!("tip_link = \"l2\"\nlocked = {locked}"),
            2,
        );
        let e = scenario::load(&path).unwrap_err();
        assert!(e.message.contains(words), "{locked}: {e}");
        assert!(e.line > 0, "{locked}: {e}");
    }
    let path = case(
        "beyond-bad",
        &tree(),
        "tip_link = \"l2\"\nbeyond_tip = \"drop\"",
        2,
    );
    let e = scenario::load(&path).unwrap_err();
    assert!(e.field.contains("beyond_tip") && e.line > 0, "{e}");
    // Without tip_link the chain would have to choose between l2's ... no: between l1's two
    // moving children. The message says how to choose.
    let e = scenario::load(&case("no-tip", &tree(), "", 2)).unwrap_err();
    assert!(
        e.message.contains("tip_link") && e.message.contains("\"jh\""),
        "{e}"
    );
}

#[test]
fn bodies_past_the_tip_can_be_ignored() {
    let sc = scenario::load(&case(
        "ignore",
        &tree(),
        "tip_link = \"l2\"\nbeyond_tip = \"ignore\"",
        2,
    ))
    .unwrap();
    assert!((sc.arm.joints[1].body.mass - 1.0).abs() <= FOLD_TOL);
    let jf = sc.locked.iter().find(|j| j.name == "jf").unwrap();
    assert!(!jf.folded && (jf.mass - 0.5).abs() <= FOLD_TOL);
    assert!(
        sc.notes
            .iter()
            .any(|n| n.contains("ignored by beyond_tip") && n.contains("0.5 kg"))
    );
}

/// An ASCII STL triangle.
const STL: &str = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\nvertex 0 0.1 0\nendloop\nendfacet\nendsolid t\n";

/// A one-joint arm whose link is drawn by `mesh` (twice, to see one note per file).
fn mesh_arm(mesh: &str) -> String {
    let visual = format!(
        "<visual><geometry><mesh filename=\"{mesh}\"/></geometry></visual><visual><geometry><mesh filename=\"{mesh}\"/></geometry></visual>"
    );
    [
        link("base", 0.0, [0.0; 3], 0.0, ""),
        link("l1", 1.0, [0.1, 0.0, 0.0], 0.01, &visual),
        joint("j1", "revolute", "base", "l1", "0 0 0", "0 0 1", LIMIT),
    ]
    .join("\n")
}

fn put(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

#[test]
fn package_meshes_are_found_as_the_ros_tools_find_them() {
    let root = temp_dir("packages");
    // Upward from the URDF: the package's folder three levels up is named as the package.
    let ws = root.join("ws/src/my_robot_description");
    put(
        &ws.join("package.xml"),
        "<package><name>my_robot_description</name></package>",
    );
    put(&ws.join("meshes/visual/a.stl"), STL);
    let sc_path = write_case(
        &ws,
        "robots/urdf/arm.urdf",
        &mesh_arm("package://my_robot_description/meshes/visual/a.stl"),
        "",
        1,
    );
    let sc = scenario::load(&sc_path).unwrap();
    let found = sc.visuals.as_ref().unwrap();
    assert_eq!(
        found.mesh_file("package://my_robot_description/meshes/visual/a.stl"),
        Some(ws.join("meshes/visual/a.stl"))
    );
    assert!(sc.notes.is_empty(), "{:?}", sc.notes);
    // A folder named otherwise whose package.xml names the package.
    let odd = root.join("odd_folder");
    put(
        &odd.join("package.xml"),
        "<?xml version=\"1.0\"?>\n<package format=\"3\">\n  <name> other_pkg </name>\n</package>",
    );
    put(&odd.join("m/b.stl"), STL);
    let sc = scenario::load(&write_case(
        &odd,
        "urdf/arm.urdf",
        &mesh_arm("package://other_pkg/m/b.stl"),
        "",
        1,
    ))
    .unwrap();
    assert_eq!(
        sc.visuals
            .as_ref()
            .unwrap()
            .mesh_file("package://other_pkg/m/b.stl"),
        Some(odd.join("m/b.stl"))
    );
    // `[arm] packages`: a folder holding share/NAME (an install prefix), relative to the scenario.
    let prefix = root.join("install");
    put(&prefix.join("share/ext_pkg/meshes/c.stl"), STL);
    let here = root.join("cell");
    let sc = scenario::load(&write_case(
        &here,
        "arm.urdf",
        &mesh_arm("package://ext_pkg/meshes/c.stl"),
        "packages = [\"../install\"]",
        1,
    ))
    .unwrap();
    assert_eq!(
        sc.visuals
            .as_ref()
            .unwrap()
            .mesh_file("package://ext_pkg/meshes/c.stl"),
        Some(here.join("../install").join("share/ext_pkg/meshes/c.stl"))
    );
    // ROS_PACKAGE_PATH (crawled for package.xml) and AMENT_PREFIX_PATH (PREFIX/share/NAME),
    // through the binary as a user's shell would set them.
    let rospath = root.join("rospath");
    put(
        &rospath.join("group/ros_pkg/package.xml"),
        "<package><name>ros_pkg</name></package>",
    );
    put(&rospath.join("group/ros_pkg/d.stl"), STL);
    let ament = root.join("ament");
    put(&ament.join("share/ament_pkg/e.stl"), STL);
    let elsewhere = root.join("elsewhere");
    let body = mesh_arm("package://ros_pkg/d.stl").replace(
        "</link>\n<joint",
        "<visual><geometry><mesh filename=\"package://ament_pkg/e.stl\"/></geometry></visual></link>\n<joint",
    );
    let path = write_case(&elsewhere, "arm.urdf", &body, "", 1);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_armcheck"))
        .args(["plan", path.to_str().unwrap(), "--json"])
        .env("ROS_PACKAGE_PATH", &rospath)
        .env("AMENT_PREFIX_PATH", &ament)
        .output()
        .unwrap();
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        json["notes"].as_array().unwrap().len(),
        0,
        "{}",
        json["notes"]
    );
    // Without them: one note per missing file on stderr and in the JSON, with the URI and the
    // places looked in.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_armcheck"))
        .args(["plan", path.to_str().unwrap(), "--json"])
        .env_remove("ROS_PACKAGE_PATH")
        .env_remove("AMENT_PREFIX_PATH")
        .output()
        .unwrap();
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let notes: Vec<&str> = json["notes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    assert_eq!(notes.len(), 2, "{notes:?}");
    assert!(
        notes[0].contains("\"package://ros_pkg/d.stl\" not found")
            && notes[0].contains(elsewhere.to_str().unwrap()),
        "{notes:?}"
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.matches("note: ").count(), 2, "{stderr}");
    assert!(stderr.contains("ROS_PACKAGE_PATH"), "{stderr}");
}

/// The P1 arm (planar, `j1`, `j2`) with `extra` appended.
fn p1(tag: &str, extra: &str) -> PathBuf {
    let dir = temp_dir(tag);
    let text = std::fs::read_to_string("scenarios/p1-2r-three-points.toml").unwrap();
    let path = dir.join("p1.toml");
    std::fs::write(&path, format!("{text}\n{extra}")).unwrap();
    path
}

#[test]
fn checks_are_named_after_their_joints_and_expectations_take_either_name() {
    let named = p1(
        "names",
        "[checks]\nexpect = \"fail\"\nexpect_failures = [\"plan torque j1\", \"plan jerk joint 2\"]\n",
    );
    let sc = scenario::load(&named).unwrap();
    assert_eq!(sc.checks.expect_failures[0].joint, Some(1));
    assert_eq!(sc.checks.expect_failures[1].joint, Some(2));
    let path = p1("names-run", "");
    let out = temp_dir("names-out");
    let (code, stdout, _) = common::armcheck(&[
        "run",
        path.to_str().unwrap(),
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{stdout}");
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(json["joints"], serde_json::json!(["j1", "j2"]));
    let names: Vec<&str> = json["checks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert!(
        names.contains(&"plan torque j1") && names.contains(&"max tracking error j2"),
        "{names:?}"
    );
    // A name that is no joint's is an error listing the joints.
    let bad = p1(
        "names-bad",
        "[checks]\nexpect = \"fail\"\nexpect_failures = [\"plan torque elbow\"]\n",
    );
    let e = scenario::load(&bad).unwrap_err();
    assert!(e.message.contains("j1, j2") && e.line > 0, "{e}");
}

#[test]
fn an_unplanned_run_reports_no_timing_and_no_limit_checks() {
    // Gravity on and 5 N m: the arm cannot even hold its first point.
    let path = p1("unplanned", "");
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("gravity = 0.0", "gravity = 9.81")
        .replace("torque = 40.0", "torque = 5.0");
    std::fs::write(&path, text).unwrap();
    let (code, stdout, _) = common::armcheck(&[
        "run",
        path.to_str().unwrap(),
        "--json",
        "--out",
        temp_dir("unplanned-out").to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(json["status"], "infeasible");
    for absent in ["total_time", "max", "max_at", "active"] {
        assert!(json.get(absent).is_none(), "{absent}: {}", json[absent]);
    }
    assert!(json["violations"].as_array().unwrap().is_empty());
    let kinds: Vec<&str> = json["checks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["kind"].as_str().unwrap())
        .collect();
    assert_eq!(kinds, ["plan status", "simulation"], "{kinds:?}");
    assert!(
        json["diagnosis"]
            .as_str()
            .unwrap()
            .starts_with("j1: holding point 1")
    );
    let (_, text, _) = common::armcheck(&["plan", path.to_str().unwrap()]);
    assert!(!text.lines().next().unwrap().contains("T = "), "{text}");
}

#[test]
fn hostile_tree_options_are_located_errors() {
    for (extra, field) in [
        ("locked = { jb = nan }", "arm.locked"),
        ("locked = { jb = inf }", "arm.locked"),
        ("locked = { jb = \"up\" }", "arm.locked"),
        ("locked = [1.0]", "arm.locked"),
        ("packages = [1]", "arm.packages"),
        ("packages = \"here\"", "arm.packages"),
        ("beyond_tip = 1", "arm.beyond_tip"),
    ] {
        let path = case(
            "hostile-options",
            &tree(),
            &format!("tip_link = \"l2\"\n{extra}"),
            2,
        );
        let e = scenario::load(&path).unwrap_err();
        assert!(e.line > 0, "{extra}: {e}");
        assert!(
            e.field.contains(field) || e.field.contains("joint \"jb\""),
            "{extra}: {e}"
        );
    }
    let path = case("hostile-sim", &tree(), "tip_link = \"l2\"", 2);
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(
        &path,
        text.replace("enabled = false", "urdf_dynamics = \"yes\""),
    )
    .unwrap();
    let e = scenario::load(&path).unwrap_err();
    assert!(e.field.contains("sim.urdf_dynamics") && e.line > 0, "{e}");
    // The URDF's own <dynamics>: negative or not a number is an error naming the joint.
    for bad in ["damping=\"-1\"", "friction=\"nan\"", "damping=\"1e300\""] {
        let body = tree().replace(
            "<axis xyz=\"0 1 0\"/>",
            &format!("<axis xyz=\"0 1 0\"/><dynamics {bad}/>"),
        );
        let e =
            scenario::load(&case("hostile-dynamics", &body, "tip_link = \"l2\"", 2)).unwrap_err();
        assert!(
            e.field.contains("joint \"j2\"") && e.message.contains("<dynamics>"),
            "{bad}: {e}"
        );
    }
}

#[test]
fn urdf_options_on_a_planar_arm_are_errors() {
    let e =
        scenario::load(&p1("planar-urdf-option", "[sim]\nurdf_dynamics = false\n")).unwrap_err();
    assert!(
        e.field.contains("sim.urdf_dynamics") && e.message.contains("URDF"),
        "{e}"
    );
    let path = p1("planar-locked", "");
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(
        &path,
        text.replace("gravity = 0.0", "gravity = 0.0\nlocked = { j1 = 0.0 }"),
    )
    .unwrap();
    let e = scenario::load(&path).unwrap_err();
    assert!(
        e.field.contains("arm.locked") && e.message.contains("URDF"),
        "{e}"
    );
}
