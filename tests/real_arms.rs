//! Published robot descriptions as users bring them (PyPI `example-robot-data`, read from the
//! test virtualenv: no mesh or URDF of theirs is in this repository): eight arms of eight makers,
//! each a ROS description package with `package://` meshes, some with a head or a second arm
//! beside the chain, fingers past the tip, joint friction. Each loads with every mesh found,
//! plans, simulates and passes; Pinocchio's reduced model of the same chain (every joint off it
//! locked, as armcheck locks them) gives the same torques along the plan; what is folded,
//! ignored and applied is reported. `tests/reference/real_arms.py` writes the scenarios and is
//! the reference; it works the chains out from the URDF's XML itself.

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use armcheck::model::urdf::Place;
use armcheck::scenario;
use common::{armcheck, python, python_ok, temp_dir, venv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Pinocchio's RNEA on its reduced model against armcheck's torques, relative to the state's
/// largest torque (dimensionless): the same recursion in double precision on the same folded
/// bodies.
const RNEA_REL_TOL: f64 = 1e-9;

/// The folded mass past the tip against the URDF's link masses summed by the reference (kg):
/// both add the same few decimal numbers.
const MASS_TOL: f64 = 1e-12;

/// The scenarios and the reference's view of each arm, written once per test process.
fn arms() -> &'static (PathBuf, Vec<serde_json::Value>) {
    static ARMS: OnceLock<(PathBuf, Vec<serde_json::Value>)> = OnceLock::new();
    ARMS.get_or_init(|| {
        let dir = temp_dir("real-arms");
        let out = python(
            "tests/reference/real_arms.py",
            &["scenarios", dir.to_str().unwrap()],
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let arms: Vec<serde_json::Value> =
            serde_json::from_str(&std::fs::read_to_string(dir.join("arms.json")).unwrap()).unwrap();
        assert_eq!(arms.len(), 8);
        (dir, arms)
    })
}

fn scenario_of(arm: &serde_json::Value) -> PathBuf {
    arms()
        .0
        .join(format!("{}.toml", arm["name"].as_str().unwrap()))
}

/// How many meshes (Mesh3D from COLLADA, Asset3D from STL, OBJ or glTF) the real Rerun reader
/// finds in `rrd`.
fn rerun_meshes(rrd: &Path) -> usize {
    let out = std::process::Command::new(venv().join("bin/rerun"))
        .args(["rrd", "print", rrd.to_str().unwrap()])
        .env("RERUN_ANALYTICS", "false")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.contains("Mesh3D:vertex_positions") || l.contains("Asset3D:blob"))
        .count()
}

/// How many model primitives (meshes) the MCAP's scene carries.
fn mcap_models(file: &Path) -> usize {
    use prost::Message;
    let bytes = std::fs::read(file).unwrap();
    let mut models = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/scene" {
            let scene = foxglove::schemas::SceneUpdate::decode(&*m.data).unwrap();
            models = models.max(scene.entities.iter().map(|e| e.models.len()).sum());
        }
    }
    models
}

#[test]
fn published_arms_load_with_their_meshes_plan_simulate_and_pass() {
    let (dir, arms) = arms();
    let out = dir.join("out");
    let mut makers = std::collections::BTreeSet::new();
    for arm in arms {
        let name = arm["name"].as_str().unwrap();
        let path = scenario_of(arm);
        let sc = scenario::load(&path).unwrap();
        // Every mesh the URDF names is found (through the package's own folders).
        let visuals = sc.visuals.as_ref().unwrap();
        let names = armcheck::model::urdf::ArmVisuals::mesh_names(&visuals.bodies, &visuals.base);
        assert!(!names.is_empty(), "{name}");
        for n in &names {
            assert!(visuals.mesh_file(n).is_some(), "{name}: {n} not found");
        }
        assert!(
            !sc.notes.iter().any(|n| n.contains("not found")),
            "{name}: {:?}",
            sc.notes
        );
        let (code, stdout, stderr) = armcheck(&[
            "run",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{name}: {stdout}{stderr}");
        let json: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(format!("{name}.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(json["passed"], true, "{name}");
        // The chain is the reference's, joint by joint and by name.
        assert_eq!(json["joints"], arm["joints"], "{name}");
        for c in json["checks"].as_array().unwrap() {
            if let Some(j) = c["joint"].as_u64() {
                assert_eq!(c["joint_name"], arm["joints"][j as usize - 1], "{name}");
                assert!(
                    c["name"]
                        .as_str()
                        .unwrap()
                        .ends_with(c["joint_name"].as_str().unwrap())
                );
            }
        }
        // Both recordings draw the meshes, read back by their own readers.
        assert!(mcap_models(&out.join(format!("{name}.mcap"))) > 0, "{name}");
        assert!(rerun_meshes(&out.join(format!("{name}.rrd"))) > 0, "{name}");
        makers.insert(arm["maker"].as_str().unwrap().to_string());
        println!("{name}: passed, {} meshes", names.len());
    }
    assert!(makers.len() >= 6, "{makers:?}");
}

#[test]
fn pinocchio_reduced_models_give_the_planned_torques() {
    let (dir, arms) = arms();
    let mut cases = Vec::new();
    for (k, arm) in arms.iter().enumerate() {
        let sc = scenario::load(&scenario_of(arm)).unwrap();
        let plan = armcheck::run::trajectory(&sc).unwrap();
        let traj = &plan.trajectory;
        let a = &sc.arm;
        let n = a.num_joints();
        let mut states = Vec::new();
        let mut push = |q: &[f64], qd: &[f64], qdd: &[f64]| {
            let mut tau = vec![0.0; n];
            a.inverse_dynamics(q, qd, qdd, &mut tau);
            states.push(serde_json::json!({"q": q, "qd": qd, "qdd": qdd, "tau": tau}));
        };
        // Along the plan, and at random states (every body and its folded parts moving).
        for i in 0..=60 {
            let st = traj.at_time(traj.duration() * i as f64 / 60.0);
            push(&st.q, &st.qd, &st.qdd);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(k as u64 + 11);
        for _ in 0..20 {
            let q: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
            let qd: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
            let qdd: Vec<f64> = (0..n).map(|_| rng.random_range(-5.0..5.0)).collect();
            push(&q, &qd, &qdd);
        }
        cases.push(serde_json::json!({
            "arm": arm["name"],
            "gravity": a.gravity,
            "joints": a.joints.iter().map(|j| j.name.clone()).collect::<Vec<_>>(),
            "states": states,
        }));
    }
    let file = dir.join("cases.json");
    std::fs::write(&file, serde_json::to_string(&cases).unwrap()).unwrap();
    let stdout = python_ok(
        "tests/reference/real_arms.py",
        &["compare", file.to_str().unwrap(), &RNEA_REL_TOL.to_string()],
    );
    assert_eq!(
        stdout.lines().filter(|l| l.contains("states")).count(),
        arms.len()
    );
}

#[test]
fn a_head_beside_the_chain_is_ignored_and_fingers_past_the_tip_are_folded() {
    let (dir, arms) = arms();
    for arm in arms {
        let name = arm["name"].as_str().unwrap();
        let sc = scenario::load(&scenario_of(arm)).unwrap();
        // Off the base: exactly the reference's joints, carrying no mass into the chain.
        let mut base: Vec<&str> = sc
            .locked
            .iter()
            .filter(|j| j.place == Place::Base)
            .map(|j| j.name.as_str())
            .collect();
        base.sort();
        let expected: Vec<&str> = arm["base_locked"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        assert_eq!(base, expected, "{name}");
        assert!(
            sc.locked
                .iter()
                .all(|j| j.place != Place::Base || !j.folded)
        );
        // Past the tip: folded into the last body, the URDF's mass of what lies behind them.
        let folded: f64 = sc
            .locked
            .iter()
            .filter(|j| j.past_tip && j.behind.is_none())
            .map(|j| j.mass)
            .sum();
        let want = arm["past_tip_mass"].as_f64().unwrap();
        assert!(
            (folded - want).abs() <= MASS_TOL,
            "{name}: {folded} vs {want}"
        );
        if want > 0.0 {
            assert!(
                sc.notes
                    .iter()
                    .any(|n| n.contains("past the tip") && n.contains("folded")),
                "{name}: {:?}",
                sc.notes
            );
            // `beyond_tip = "ignore"` takes exactly that mass off the last body.
            let text = std::fs::read_to_string(scenario_of(arm)).unwrap();
            let ignored = dir.join(format!("{name}-ignore.toml"));
            std::fs::write(
                &ignored,
                text.replace("[path]", "beyond_tip = \"ignore\"\n\n[path]"),
            )
            .unwrap();
            let lighter = scenario::load(&ignored).unwrap();
            let last = |s: &scenario::Scenario| s.arm.joints.last().unwrap().body.mass;
            assert!(
                (last(&sc) - last(&lighter) - want).abs() <= MASS_TOL,
                "{name}: {} - {} vs {want}",
                last(&sc),
                last(&lighter)
            );
            assert!(
                lighter
                    .notes
                    .iter()
                    .any(|n| n.contains("ignored by beyond_tip"))
            );
        }
    }
    // The mobile manipulator's head and the dual-arm torso both load: named here.
    let tiago = scenario::load(&dir.join("tiago.toml")).unwrap();
    assert!(tiago.notes.iter().any(|n| n.contains("head_1_joint") && n.contains("cannot change the chain's dynamics")));
}

#[test]
fn a_urdfs_joint_friction_acts_in_the_plant_unless_switched_off() {
    let (dir, _) = arms();
    // The xArm 7's URDF gives every joint 5-10 N m s/rad of damping and 1 N m of friction:
    // computed torque, which does not model them, cannot hold 1 mrad through them.
    let text = std::fs::read_to_string(dir.join("xarm7.toml")).unwrap();
    let with = dir.join("xarm7-with-friction.toml");
    std::fs::write(
        &with,
        text.replace("urdf_dynamics = false", "urdf_dynamics = true"),
    )
    .unwrap();
    let out = dir.join("out-friction");
    let (code, stdout, stderr) = armcheck(&[
        "run",
        with.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{stdout}{stderr}");
    assert!(
        stderr.contains("note: ") && stderr.contains("act in the plant"),
        "{stderr}"
    );
    assert!(stdout.contains("[FAIL] joint1: tracking error"), "{stdout}");
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("xarm7-with-friction.json")).unwrap(),
    )
    .unwrap();
    let notes = json["notes"].as_array().unwrap();
    assert!(
        notes.iter().any(|n| n
            .as_str()
            .unwrap()
            .contains("joint1 damping 10 N m s/rad, friction 1 N m")),
        "{notes:?}"
    );
    // Stable however light the wrist: the run is finite to its end.
    assert!(json["sim"]["diverged_at"].is_null());
    let sc = scenario::load(&with).unwrap();
    assert_eq!(sc.sim.viscous_friction[0], 10.0);
    assert_eq!(sc.sim.coulomb_friction[0], 1.0);
    // Off: none of it, and said so.
    let without = scenario::load(&dir.join("xarm7.toml")).unwrap();
    assert_eq!(without.sim.viscous_friction[0], 0.0);
    assert!(without.notes.iter().any(|n| n.contains("left out")));
}
