//! "Infeasible" is a claim of proof. A family of tight but feasible problems, each with a
//! feasibility witness computed by an independent implementation (`tests/reference/
//! tight_family.py`: numpy, written from the formulation, sharing no code with armcheck):
//! gravity at 98-100 % of a torque limit somewhere on the path, the torque limit 0.1 % above
//! the witness's maximum. armcheck must never call one infeasible, must validate every witness
//! as holding its limits (a differential check of the two implementations), and its optimum
//! must not be slower than the witness.

mod common;

use armcheck::plan::{self, PlanStatus};
use armcheck::scenario;

/// Problems in the family (seeds 0..COUNT).
const COUNT: usize = 40;

/// Share of the family that must converge (the rest may end `max_iterations`, never
/// `infeasible`); all 40 converge today.
const MIN_CONVERGED: f64 = 0.9;

/// Relative slack on "the optimum is no slower than the witness" (the optimum is a KKT point
/// to 1e-9).
const WITNESS_REL_TOL: f64 = 1e-9;

#[test]
fn tight_feasible_problems_are_never_declared_infeasible() {
    let dir = common::temp_dir("tight");
    let out = common::python(
        "tests/reference/tight_family.py",
        &[dir.to_str().unwrap(), &COUNT.to_string()],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let witness: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("witness.json")).unwrap()).unwrap();
    let mut converged = 0;
    for k in 0..COUNT {
        let name = format!("tight-{k:03}");
        let path = dir.join(format!("{name}.toml"));
        let mut sc = scenario::load(&path).unwrap();
        let w = &witness[&name];
        // The witness holds every limit under armcheck's own verification too.
        let h: Vec<f64> = w["intervals"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let mut fixed = sc.clone();
        fixed.plan.intervals = Some(h);
        let check = plan::plan(&fixed).unwrap();
        assert!(
            check.passed(),
            "{name}: the witness breaks a limit: {:?}",
            check.verification.violations
        );
        sc.plan.intervals = None;
        let p = plan::plan(&sc).unwrap();
        assert_ne!(
            p.status,
            PlanStatus::Infeasible,
            "{name}: declared infeasible: {:?}",
            p.diagnosis
        );
        if p.status == PlanStatus::Converged {
            converged += 1;
            assert!(p.passed(), "{name}: {:?}", p.verification.violations);
            let t_witness = w["total_time"].as_f64().unwrap();
            assert!(
                p.total_time() <= t_witness * (1.0 + WITNESS_REL_TOL),
                "{name}: optimum {} s slower than the witness {t_witness} s",
                p.total_time()
            );
        }
    }
    eprintln!("tight family: {converged} of {COUNT} converged, none declared infeasible");
    assert!(
        converged as f64 >= MIN_CONVERGED * COUNT as f64,
        "{converged} of {COUNT}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
