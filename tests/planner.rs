//! The planner on the benchmark problems, re-checked by an independent route: uniform dense
//! sampling of the whole trajectory in time (not the verifier's per-segment closed forms and
//! refined maxima), the KKT residuals, uniform time scaling, and the published plans.

use std::path::Path;

use armcheck::limits::Quantity;
use armcheck::plan::sqp::SqpStatus;
use armcheck::plan::{self, Plan, PlanStatus, Splines};
use armcheck::report;
use armcheck::scenario::{self, Scenario};
use armcheck::trajectory::Trajectory;

/// A plan may exceed a limit by this much under the dense re-check (dimensionless).
const LIMIT_REL_TOL: f64 = 1e-6;
/// First-order optimality required of a converged plan (dimensionless).
const KKT_TOL: f64 = 1e-8;
/// Time step of the dense re-check (s), per second of plan duration.
const DENSE_STEP_PER_SECOND: f64 = 2e-5;
/// An active limit is reached by the dense samples to within this (dimensionless).
const ACTIVE_SAMPLED_TOL: f64 = 1e-3;
/// Uniformly scaling a minimum-time plan down by this factor must break a limit.
const SHRINK: f64 = 1.0 - 1e-4;
/// Accuracy (relative) of the T of a start that was explored but not polished.
const EXPLORED_REL_TOL: f64 = 1e-5;
/// The published maxima in problems.md are given to 4 significant digits.
const PUBLISHED_REL_TOL: f64 = 2e-4;

fn load(name: &str) -> Scenario {
    scenario::load(Path::new(&format!("scenarios/{name}.toml"))).expect("shipped scenario loads")
}

/// Dense maxima of |v|, |a|, |jerk|, |τ| per joint from uniform time samples.
fn dense_maxima(sc: &Scenario, h: &[f64]) -> [Vec<f64>; 4] {
    let traj = Splines::new(&sc.points, h).unwrap();
    let total = traj.duration();
    let n = (1.0 / DENSE_STEP_PER_SECOND) as usize;
    let nj = sc.num_joints();
    let mut max = [vec![0.0; nj], vec![0.0; nj], vec![0.0; nj], vec![0.0; nj]];
    let mut tau = vec![0.0; nj];
    for k in 0..=n {
        let t = total * k as f64 / n as f64;
        let st = traj.at_time(t);
        sc.arm.inverse_dynamics(&st.q, &st.qd, &st.qdd, &mut tau);
        for j in 0..nj {
            let jerk = traj.joint(j).at_time(t).j;
            for (q, v) in [st.qd[j], st.qdd[j], jerk, tau[j]].into_iter().enumerate() {
                max[q][j] = f64::max(max[q][j], v.abs());
            }
        }
    }
    max
}

fn limits(sc: &Scenario) -> [Option<Vec<f64>>; 4] {
    let l = &sc.limits;
    [
        l.velocity.clone(),
        l.acceleration.clone(),
        l.jerk.clone(),
        l.torque.clone(),
    ]
}

/// Plans `name` and checks everything a converged minimum-time plan must satisfy.
fn check_optimum(name: &str, active: &[(usize, usize)]) -> Plan {
    let sc = load(name);
    let p = plan::plan(&sc).unwrap();
    assert_eq!(
        p.status,
        PlanStatus::Converged,
        "{}",
        report::plan_text(&sc.name, &p)
    );
    let kkt = p.kkt.expect("converged plans report KKT residuals");
    assert!(
        kkt.stationarity <= KKT_TOL && kkt.feasibility <= KKT_TOL && kkt.complementarity <= KKT_TOL,
        "{kkt:?}"
    );
    assert!(
        p.verification.violations.is_empty(),
        "{:?}",
        p.verification.violations
    );
    assert!(
        p.intervals
            .iter()
            .all(|&h| h >= sc.plan.min_interval * (1.0 - LIMIT_REL_TOL))
    );

    // Independent dense re-check: nothing over its limit; the expected active limits reached.
    let dense = dense_maxima(&sc, &p.intervals);
    for (q, limit) in limits(&sc).iter().enumerate() {
        let Some(limit) = limit else { continue };
        for j in 0..sc.num_joints() {
            assert!(
                dense[q][j] <= limit[j] * (1.0 + LIMIT_REL_TOL),
                "{name}: quantity {q} joint {j}: {} > {}",
                dense[q][j],
                limit[j]
            );
        }
    }
    for &(q, j) in active {
        let limit = limits(&sc)[q].as_ref().unwrap()[j];
        assert!(
            dense[q][j] >= limit * (1.0 - ACTIVE_SAMPLED_TOL),
            "{name}: quantity {q} joint {j} should be active: {} vs {limit}",
            dense[q][j]
        );
    }

    // A minimum-time plan has no slack: scaled down uniformly, it breaks a limit.
    let shrunk: Vec<f64> = p.intervals.iter().map(|h| h * SHRINK).collect();
    let traj = Splines::new(&sc.points, &shrunk).unwrap();
    assert!(
        !plan::verify(&sc.problem(), &Trajectory::try_from(&traj).unwrap())
            .violations
            .is_empty(),
        "{name}: {SHRINK} x T is still feasible"
    );

    // Best of the starts: no polished start found a shorter plan, and no start explored
    // shorter than the chosen one's exploration (to [`EXPLORED_REL_TOL`]).
    let chosen = &p.starts[p.chosen_start.unwrap()];
    let best_explored = chosen.explored_total_time.unwrap();
    for s in p
        .starts
        .iter()
        .filter(|s| s.status == Some(SqpStatus::Converged))
    {
        if s.polished {
            assert!(
                s.total_time.unwrap() >= p.total_time() * (1.0 - KKT_TOL),
                "{name}: start {} is shorter",
                s.shape
            );
        }
        let explored = s.explored_total_time.unwrap();
        assert!(
            explored >= best_explored * (1.0 - EXPLORED_REL_TOL),
            "{name}: start {} explored shorter",
            s.shape
        );
    }
    assert!(p.starts.len() >= 3, "several starts");
    p
}

const VELOCITY: usize = 0;
const JERK: usize = 2;
const TORQUE: usize = 3;

#[test]
fn p1_plans_to_a_verified_minimum() {
    // Active set (problems.md): joint-2 jerk; torque inactive.
    let p = check_optimum("p1-2r-three-points", &[(JERK, 1)]);
    assert!(
        p.total_time() > 1.8057,
        "the published 1.8057 s is infeasible, the optimum must be longer"
    );
}

#[test]
fn p1_point_mass_plans_to_a_verified_minimum() {
    // Active set: joint-2 jerk and joint-1 torque at the via point.
    check_optimum("p1-2r-three-points-point-mass", &[(JERK, 1), (TORQUE, 0)]);
}

#[test]
fn p2_plans_to_a_verified_minimum() {
    // Active set: joint-1 torque at several instants and the last interval on h_min.
    let p = check_optimum("p2-2r-ten-points", &[(TORQUE, 0)]);
    let last = *p.intervals.last().unwrap();
    assert!(
        (last - 0.01).abs() <= LIMIT_REL_TOL,
        "last interval {last} should sit on min_interval"
    );
}

#[test]
fn p3_plans_to_a_verified_minimum() {
    // Active set: velocity of joints 1-2 and jerk.
    let p = check_optimum("p3-3r-circle", &[(VELOCITY, 0), (VELOCITY, 1), (JERK, 0)]);
    assert!(
        p.total_time() > 26.5886,
        "the published 26.5886 s overshoots, the optimum must be longer"
    );
}

fn published(name: &str) -> (Scenario, Plan) {
    let sc = scenario::load(Path::new(&format!("scenarios/published/{name}.toml"))).unwrap();
    let p = plan::plan(&sc).unwrap();
    assert_eq!(p.status, PlanStatus::Fixed);
    (sc, p)
}

fn violation(p: &Plan, joint: usize, quantity: Quantity) -> f64 {
    p.verification
        .violations
        .iter()
        .find(|v| v.joint == joint && v.quantity == plan::Bounded::Limit(quantity))
        .unwrap_or_else(|| {
            panic!(
                "no {quantity:?} violation on joint {joint}: {:?}",
                p.verification.violations
            )
        })
        .value
}

#[test]
fn p1_thesis_plan_breaks_joint_2_jerk() {
    let (_, p) = published("p1-thesis");
    let jerk = violation(&p, 2, Quantity::Jerk);
    assert!((jerk / 38.05 - 1.0).abs() <= PUBLISHED_REL_TOL, "{jerk}");
    assert!(!p.passed());
}

#[test]
fn p2_published_plans_break_joint_1_torque() {
    for (name, value) in [("p2-thesis", 503.2), ("p2-bianco-piazzi", 520.3)] {
        let (_, p) = published(name);
        let tau = violation(&p, 1, Quantity::Torque);
        assert!(
            (tau / value - 1.0).abs() <= PUBLISHED_REL_TOL,
            "{name}: {tau}"
        );
        // The independent dense re-check agrees with the verifier's refined maximum.
        let dense = dense_maxima(&load("p2-2r-ten-points"), &p.intervals)[TORQUE][0];
        assert!(dense <= tau * (1.0 + LIMIT_REL_TOL) && dense >= tau * (1.0 - ACTIVE_SAMPLED_TOL));
    }
}

#[test]
fn p3_published_plans_overshoot_slightly() {
    for name in ["p3-thesis", "p3-lu-alcpso"] {
        let (_, p) = published(name);
        assert!(!p.verification.violations.is_empty(), "{name}");
        for v in &p.verification.violations {
            assert!(v.value / v.limit - 1.0 < 1e-3, "{name}: {}", v.message);
        }
    }
}

#[test]
fn gravity_above_the_torque_limit_at_the_start_is_diagnosed() {
    let mut sc = load("p2-2r-ten-points");
    sc.limits.torque = Some(vec![50.0, 200.0]);
    let p = plan::plan(&sc).unwrap();
    assert_eq!(p.status, PlanStatus::Infeasible);
    // The text says why first, and that what follows is no plan; the diagnosis once.
    let text = armcheck::report::plan_text("p2", &p);
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[1].starts_with("  diagnosis: j1: "), "{text}");
    assert!(lines[2].contains("not a plan"), "{text}");
    assert_eq!(text.matches("diagnosis:").count(), 1, "{text}");
    let d = p.diagnosis.expect("an infeasible plan is diagnosed");
    assert!(
        d.starts_with("j1: ") && d.contains("gravity torque") && d.contains("point 1"),
        "{d}"
    );
}

#[test]
fn fixed_interval_below_min_interval_is_a_violation() {
    let mut sc = load("p1-2r-three-points");
    sc.plan.intervals = Some(vec![0.4, 0.8, 0.7, 0.005]);
    let p = plan::plan(&sc).unwrap();
    assert!(
        p.verification
            .violations
            .iter()
            .any(|v| v.quantity == plan::Bounded::Interval),
        "{:?}",
        p.verification.violations
    );
}

#[test]
fn planning_is_deterministic() {
    let sc = load("p1-2r-three-points-point-mass");
    let strip = |p: &Plan| {
        let mut v =
            serde_json::to_value(report::plan_report(&sc.name, p, &sc.notes, &sc.locked)).unwrap();
        v.as_object_mut().unwrap().remove("solve_time_s");
        if let Some(b) = v.get_mut("torque_bound").and_then(|b| b.as_object_mut()) {
            b.remove("wall_time_s");
        }
        serde_json::to_string(&v).unwrap()
    };
    assert_eq!(
        strip(&plan::plan(&sc).unwrap()),
        strip(&plan::plan(&sc).unwrap())
    );
}

/// Relative slack on "a start that converges reaches the optimum" (dimensionless).
const SAME_OPTIMUM_REL_TOL: f64 = 1e-6;

#[test]
fn bad_starts_reach_the_optimum_or_say_they_did_not() {
    // From 20 deliberately bad starting interval vectors for P2 (uniform tiny and huge, random
    // spreads over four orders of magnitude, the published plans scaled x0.5 and x3), one at a
    // time: each either converges to the optimum or reports that it did not converge; none
    // reports `converged` at a worse T. (SLSQP reported success at T = 51 s, 1790 s and
    // 45958 s from such starts.)
    use rand::{Rng, SeedableRng};
    let sc = scenario::load(Path::new("scenarios/p2-2r-ten-points.toml")).unwrap();
    let best = plan::plan(&sc).unwrap();
    assert_eq!(best.status, PlanStatus::Converged);
    let t_star = best.total_time();
    let n = best.intervals.len();
    let published = |name: &str| {
        scenario::load(Path::new(&format!("scenarios/published/{name}.toml")))
            .unwrap()
            .plan
            .intervals
            .unwrap()
    };
    let mut starts: Vec<(String, Vec<f64>)> = vec![
        ("uniform 1e-3".into(), vec![1e-3; n]),
        ("uniform 1e-2".into(), vec![1e-2; n]),
        ("uniform 1e2".into(), vec![1e2; n]),
        ("uniform 1e3".into(), vec![1e3; n]),
    ];
    for name in ["p2-thesis", "p2-bianco-piazzi"] {
        for scale in [0.5, 3.0] {
            let h: Vec<f64> = published(name).iter().map(|h| h * scale).collect();
            starts.push((format!("{name} x{scale}"), h));
        }
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(20);
    while starts.len() < 20 {
        let h: Vec<f64> = (0..n)
            .map(|_| 10f64.powf(rng.random_range(-2.0..2.0)))
            .collect();
        starts.push((format!("random {}", starts.len() - 7), h));
    }
    let mut converged = 0;
    for (name, h) in &starts {
        let p = plan::plan_from(&sc, std::slice::from_ref(h)).unwrap();
        let t = p.total_time();
        match p.status {
            PlanStatus::Converged => {
                converged += 1;
                assert!(
                    (t - t_star).abs() <= SAME_OPTIMUM_REL_TOL * t_star,
                    "{name}: converged at T = {t} s, the optimum is {t_star} s"
                );
                assert!(p.passed(), "{name}: {:?}", p.verification.violations);
            }
            status => eprintln!("{name}: {} (T = {t} s)", status.name()),
        }
    }
    eprintln!(
        "bad starts: {converged} of {} converged to T* = {t_star} s",
        starts.len()
    );
}

/// Same optimum: T of two plans of one problem (dimensionless, relative).
const SAME_T_REL_TOL: f64 = 1e-9;

#[test]
fn a_coarse_refinement_grid_is_made_good_by_the_certified_recheck() {
    // With one base torque row per segment (at its start) and one refinement grid step, the
    // rounds see the torque only at the knots; every maximum inside a segment is found by the
    // re-check (dense samples, then the interval bisection's witnesses) and given a row, so the
    // planner still reaches the optimum of its usual grids, and no converged plan fails its
    // own re-check.
    let mut rescued = 0;
    for name in [
        "p1-2r-three-points-point-mass",
        "p2-2r-ten-points",
        "p2-2r-ten-points-headroom",
        "puma560-five-points",
        "stanford-five-points",
        "ur5e-six-points",
    ] {
        let sc = load(name);
        let fine = plan::plan(&sc).unwrap();
        let mut coarse_sc = sc.clone();
        coarse_sc.plan.refine_samples = 1;
        coarse_sc.plan.torque_samples = 1;
        let coarse = plan::plan(&coarse_sc).unwrap();
        let chosen = |p: &Plan| p.starts[p.chosen_start.unwrap()].clone();
        let (f, c) = (chosen(&fine), chosen(&coarse));
        eprintln!(
            "{name}: T = {} s in {} rounds (usual grids), {} s in {} rounds, {} peaks from the re-check (knots only)",
            fine.total_time(),
            f.rounds,
            coarse.total_time(),
            c.rounds,
            c.recheck_peaks
        );
        rescued += c.recheck_peaks;
        assert_eq!(fine.status, PlanStatus::Converged, "{name}");
        assert_eq!(
            coarse.status,
            PlanStatus::Converged,
            "{name}: {:?}",
            coarse.diagnosis
        );
        assert!(
            coarse.passed(),
            "{name}: {:?}",
            coarse.verification.violations
        );
        let (a, b) = (fine.total_time(), coarse.total_time());
        assert!(
            (a - b).abs() <= SAME_T_REL_TOL * a,
            "{name}: T = {b} s from the knots only, {a} s with the usual grids"
        );
    }
    assert!(
        rescued > 0,
        "the re-check never had to add a row: the test shows nothing"
    );
}
