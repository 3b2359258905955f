//! No converged plan fails its own re-check (issue 23, item 6): 260 random problems, the
//! benches' generated 2R and 3R paths (`benches/scale/`: smooth random paths under velocity,
//! acceleration, jerk and torque limits) of 5 to 20 points and the tight feasible family of
//! `tests/feasible_family.rs` (gravity at 98-100 % of a torque limit, written by
//! `tests/reference/tight_family.py`). A plan the planner calls converged must pass the plan's
//! verification (exact kinematic maxima, dense torque, the interval certification); today every
//! one of the 260 also converges (26.5 s on the 2-core machine).

mod common;

#[path = "../benches/scale/mod.rs"]
#[allow(dead_code)]
mod scale;

use std::path::Path;

use armcheck::plan::{self, PlanStatus};
use armcheck::scenario::{self, Scenario};

/// Generated problems per arm (2R, 3R).
const PER_ARM: u64 = 110;
/// Problems of the tight feasible family.
const TIGHT: usize = 40;

#[test]
fn no_converged_plan_fails_its_own_recheck() {
    let mut problems: Vec<(String, Scenario)> = Vec::new();
    for joints in [2, 3] {
        for seed in 0..PER_ARM {
            let points = 5 + (seed % 16) as usize;
            let name = format!("path-{joints}r-{points}-seed{seed}");
            let text = scale::path_scenario(joints, points, seed);
            let sc = scenario::parse(&text, Path::new(&format!("{name}.toml")))
                .expect("a generated scenario");
            problems.push((name, sc));
        }
    }
    let dir = common::temp_dir("recheck-family");
    common::python_ok(
        "tests/reference/tight_family.py",
        &[dir.to_str().unwrap(), &TIGHT.to_string()],
    );
    for k in 0..TIGHT {
        let path = dir.join(format!("tight-{k:03}.toml"));
        problems.push((format!("tight-{k:03}"), scenario::load(&path).unwrap()));
    }
    assert_eq!(problems.len(), 260);
    let mut failing = Vec::new();
    let mut unconverged = Vec::new();
    for (name, sc) in &problems {
        let p = plan::plan(sc).expect("plans");
        match (p.status, p.passed()) {
            (PlanStatus::Converged, true) => {}
            (PlanStatus::Converged, false) => {
                failing.push(format!("{name}: {:?}", p.verification.violations))
            }
            (status, _) => unconverged.push(format!("{name}: {status:?} {:?}", p.diagnosis)),
        }
    }
    assert!(
        failing.is_empty(),
        "converged plans failing their re-check: {failing:#?}"
    );
    assert!(unconverged.is_empty(), "not converged: {unconverged:#?}");
}
