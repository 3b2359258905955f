//! armcheck's optima against an independent solver: `tests/reference/peer_planner.py` poses the
//! same problem from the scenario file in CasADi (sharing no code with armcheck; a URDF arm's
//! dynamics through `tests/reference/urdf_arm.py`) and solves it with IPOPT, in the virtualenv
//! `.ci/setup-readers` makes.

mod common;

#[path = "../benches/scale/mod.rs"]
#[allow(dead_code)]
mod scale;

use std::path::Path;

use armcheck::{plan, scenario};
use common::{python, temp_dir};

/// Relative agreement of T where only kinematic limits bind: both solve the same smooth
/// problem to 1e-10 (measured: P3 1.1e-10, P1 below 1e-10).
const KINEMATIC_T_REL_TOL: f64 = 1e-9;
/// Where torque limits apply, the reference bounds torque on a grid of fractions per segment
/// (`TORQUE_GRID`), a relaxation of armcheck's exactly located maxima: its T may only be
/// lower, and by at most this (measured: P2 4.8e-7 with 16 intervals; the generated 2R 20-point
/// path 1.45e-5 with 16, 2.2e-6 with 64, 1.5e-8 with 256, converging on armcheck's T).
const TORQUE_GRID_T_REL_TOL: f64 = 1e-5;
/// Torque grid intervals per segment of the reference.
const TORQUE_GRID: usize = 64;
/// Where position limits apply, the reference bounds the position on a grid of
/// `POSITION_GRID` fractions per segment, a relaxation of armcheck's exact extrema: its T may
/// only be lower, by at most this (measured on P3 with a position limit: 5.4e-8 with 256 and
/// 1024 intervals, the reference's position passing the limit by 1.0e-8 rad between grid points;
/// with 256: UR5e's elbow at its URDF limit 7.4e-8, the Stanford arm's boom at its stroke limit
/// 2.4e-7).
const POSITION_GRID_T_REL_TOL: f64 = 1e-6;
/// Position grid intervals per segment of the reference.
const POSITION_GRID: usize = 256;
/// Torque grid intervals per segment of the reference on the 6-joint URDF arms, whose symbolic
/// set-up grows with it (about 15 s a scenario with 16); measured: the same T to
/// 1e-15 with 16 and with 64 on `puma560-five-points` and `ur5e-elbow-at-its-limit`, whose
/// torque limits bind at knots.
const URDF_TORQUE_GRID: usize = 16;
/// The same where a torque limit binds inside a segment (`puma560-with-its-motors`, the
/// shoulder's): measured T gaps of 3.6e-4 with 16, 4.4e-6 with 64 and 2.3e-6 with 256, where
/// armcheck's exact re-check of IPOPT's intervals finds the shoulder at 47.00004 N m against
/// its 47 between grid points.
const URDF_INTERIOR_TORQUE_GRID: usize = 64;

/// IPOPT's T for `file`, torque bounded on `torque_grid` intervals per segment.
fn ipopt_total_time(file: &Path, torque_grid: usize) -> f64 {
    let out = python(
        "tests/reference/peer_planner.py",
        &[
            file.to_str().unwrap(),
            "1",
            "--ipopt-only",
            &format!("--torque-samples={torque_grid}"),
            &format!("--position-samples={POSITION_GRID}"),
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        v["ipopt"]["success"],
        true,
        "IPOPT on {}: {v}",
        file.display()
    );
    v["ipopt"]["T"].as_f64().unwrap()
}

fn assert_same_optimum(file: &Path) {
    assert_same_optimum_on(file, TORQUE_GRID);
}

fn assert_same_optimum_on(file: &Path, torque_grid: usize) {
    let sc = scenario::load(file).unwrap();
    let p = plan::plan(&sc).unwrap();
    assert_eq!(p.status, plan::PlanStatus::Converged, "{}", sc.name);
    let (ours, theirs) = (p.total_time(), ipopt_total_time(file, torque_grid));
    let rel = (ours - theirs) / theirs;
    // Each grid the reference bounds a limit on relaxes it: its T may be lower by their slacks.
    let (position, torque) = (!sc.position_limits.is_empty(), sc.limits.torque.is_some());
    let slack = if position {
        POSITION_GRID_T_REL_TOL
    } else {
        0.0
    } + if torque { TORQUE_GRID_T_REL_TOL } else { 0.0 };
    let grids = match (position, torque) {
        (true, true) => " (position and torque on grids)",
        (true, false) => " (position on a grid)",
        (false, true) => " (torque on a grid)",
        (false, false) => "",
    };
    assert!(
        (-KINEMATIC_T_REL_TOL..=KINEMATIC_T_REL_TOL.max(slack)).contains(&rel),
        "{}: armcheck T = {ours}, IPOPT{grids} {theirs}: {rel:.2e}",
        sc.name
    );
}

#[test]
fn the_thesis_problems_have_ipopts_optima() {
    for name in [
        "p1-2r-three-points",
        "p1-2r-three-points-point-mass",
        "p2-2r-ten-points",
        "p3-3r-circle",
        "p3-3r-circle-position-limit",
    ] {
        assert_same_optimum(Path::new(&format!("scenarios/{name}.toml")));
    }
}

#[test]
fn urdf_arms_have_ipopts_optima() {
    // Spatial 6-joint chains: the reference reads the URDF through Pinocchio and computes
    // torques with its own RNEA (checked against Pinocchio's to 1e-9 before use). One scenario
    // per shipped 6-axis arm, between them all four kinds of limit, URDF position limits active
    // (UR5e's elbow, the Stanford arm's prismatic boom) and gravity holding a torque near its
    // limit (the Stanford arm's shoulder).
    // The PUMA with its drives' armature: the reference adds armature x acceleration too.
    for (name, grid) in [
        ("puma560-five-points", URDF_TORQUE_GRID),
        ("ur5e-elbow-at-its-limit", URDF_TORQUE_GRID),
        ("stanford-boom-at-its-stroke-limit", URDF_TORQUE_GRID),
        ("puma560-with-its-motors", URDF_INTERIOR_TORQUE_GRID),
    ] {
        assert_same_optimum_on(Path::new(&format!("scenarios/{name}.toml")), grid);
    }
}

#[test]
fn generated_paths_have_ipopts_optima() {
    // Smooth random 3R and 2R paths of 20 points with all four kinds of limit (the benchmarks'
    // generator): local optima, so the two may in general find different ones; on these they
    // agree. The 2R path's last polish round once cycled 126 iterations near its optimum with
    // a row on a velocity peak whose segment ended up cruising at the limit.
    let dir = temp_dir("ipopt");
    for joints in [3, 2] {
        let file = dir.join(format!("path-{joints}r-20.toml"));
        std::fs::write(&file, scale::path_scenario(joints, 20, 1)).unwrap();
        assert_same_optimum(&file);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
