//! The banded formulation (`armcheck::plan::banded`): the same optima as the dense one, by the
//! SQP and by the interior-point solver, the default on long paths, and sparse end to end (its
//! subproblems and KKT systems grow linearly, nothing of size n x n is formed). Its
//! derivatives against finite differences: `tests/gradients.rs`.

#[path = "../benches/scale/mod.rs"]
#[allow(dead_code)]
mod scale;

use std::path::Path;

use armcheck::plan::banded::BandedProblem;
use armcheck::plan::interior::{self, InteriorSettings};
use armcheck::plan::settings::{Formulation, Solver};
use armcheck::plan::sqp::{self, Nlp, SqpSettings};
use armcheck::plan::{self, PlanStatus, Sample, TimingProblem};
use armcheck::problem::Problem;
use armcheck::scenario::{self, Scenario};

/// Two converged plans of one problem are the same optimum when their T agree to this
/// (relative; both are KKT points to 1e-9).
const SAME_OPTIMUM_REL: f64 = 1e-9;

fn load(name: &str) -> Scenario {
    scenario::load(Path::new(&format!("scenarios/{name}.toml"))).expect("shipped scenario loads")
}

fn planned(sc: &Scenario, formulation: Formulation) -> plan::Plan {
    planned_by(sc, formulation, Solver::Auto)
}

fn planned_by(sc: &Scenario, formulation: Formulation, solver: Solver) -> plan::Plan {
    let mut sc = sc.clone();
    sc.plan.formulation = formulation;
    sc.plan.solver = solver;
    let p = plan::plan(&sc).expect("plans");
    assert_converged(&format!("{formulation:?}"), &p);
    p
}

/// `p` converged and its re-check found no violation.
fn assert_converged(what: &str, p: &plan::Plan) {
    assert_eq!(p.status, PlanStatus::Converged, "{what}: {:?}", p.diagnosis);
    assert!(
        p.verification.violations.is_empty(),
        "{what}: {:?}",
        p.verification.violations
    );
}

fn assert_same_optimum(what: &str, a: &plan::Plan, b: &plan::Plan) {
    let (ta, tb) = (a.total_time(), b.total_time());
    assert!(
        (ta - tb).abs() <= SAME_OPTIMUM_REL * ta,
        "{what}: T {ta} (dense) vs {tb} (banded)"
    );
}

#[test]
fn the_banded_formulation_reaches_the_dense_optima_on_the_shipped_problems() {
    // 2R and 3R with every limit kind, gravity, torque headroom, position limits, and a
    // spatial 6-joint URDF arm.
    for name in [
        "p1-2r-three-points",
        "p1-2r-three-points-point-mass",
        "p2-2r-ten-points",
        "p2-2r-ten-points-headroom",
        "p3-3r-circle",
        "p3-3r-circle-position-limit",
        "puma560-five-points",
    ] {
        let sc = load(name);
        let dense = planned(&sc, Formulation::Dense);
        let banded = planned(&sc, Formulation::Banded);
        assert_same_optimum(name, &dense, &banded);
    }
}

#[test]
fn the_interior_point_solver_reaches_the_dense_optima_on_the_shipped_problems() {
    // The banded formulation by the interior-point solver first (`Solver::Interior`): the
    // same optima. On the 2R problems every solve of the chosen start is its own; on P3 (with
    // and without its position limit) a refinement round with rows at moving velocity peaks
    // or position extrema stalls in it (its line search has no restoration phase) and is
    // handed to the SQP: `docs/design-planning-at-scale.md`.
    for (name, own) in [
        ("p1-2r-three-points", true),
        ("p1-2r-three-points-point-mass", true),
        ("p2-2r-ten-points", true),
        ("p2-2r-ten-points-headroom", true),
        ("p3-3r-circle", false),
        ("p3-3r-circle-position-limit", false),
    ] {
        let sc = load(name);
        let dense = planned(&sc, Formulation::Dense);
        let interior = planned_by(&sc, Formulation::Banded, Solver::Interior);
        let chosen = &interior.starts[interior.chosen_start.expect("a chosen start")];
        if own {
            assert_eq!(chosen.sqp_fallbacks, 0, "{name}: {chosen:?}");
        }
        assert_same_optimum(name, &dense, &interior);
    }
}

#[test]
fn a_long_path_is_planned_banded_from_one_start_by_default_to_the_dense_optimum() {
    // The bench's generated 2R path of 40 points, all four limit kinds: the default settings
    // (over 30 points: the banded formulation, one start) against the dense formulation from
    // the same single start.
    let text = scale::path_scenario(2, 40, 1);
    let sc = scenario::parse(&text, Path::new("path-2r-40.toml")).expect("generated scenario");
    assert_eq!(
        sc.plan.starts, None,
        "the generator leaves the starts to the default"
    );
    let default = planned(&sc, sc.plan.formulation);
    assert_eq!(default.starts.len(), 1, "one start beyond 30 points");
    assert_eq!(default.starts[0].dense_fallbacks, 0);
    assert_eq!(
        default.starts[0].interior_rescues, 0,
        "the SQP converges here"
    );
    let dense = planned(&sc, Formulation::Dense);
    assert_same_optimum("2R, 40 points", &dense, &default);
}

#[test]
fn the_sqp_stalls_and_the_interior_point_rescue_converges_the_2r_150_point_path() {
    // The bench's generated 2R path of 150 points (all four limit kinds): the SQP's polish
    // stalls on its degenerate optimum, the interior-point solver takes those solves over, and
    // the rounds with rows at moving velocity peaks converge by the exchange method. The time
    // limit is raised so that the outcome does not depend on the machine's load (the plan takes
    // about 3.6 s alone on the 2-core machine; results do not depend on the limit below it).
    let text = scale::path_scenario(2, 150, 1);
    let mut sc = scenario::parse(&text, Path::new("path-2r-150.toml")).expect("generated scenario");
    sc.plan.time_limit = RESCUE_TIME_LIMIT;
    let p = plan::plan(&sc).expect("plans");
    assert_eq!(p.status, PlanStatus::Converged, "{:?}", p.diagnosis);
    assert!(p.passed(), "{:?}", p.verification.violations);
    let chosen = &p.starts[p.chosen_start.expect("a chosen start")];
    assert!(chosen.interior_rescues > 0, "{chosen:?}");
}

#[test]
fn the_rescue_converges_where_rounding_drove_a_slack_to_zero() {
    // The bench's 2R and 3R 150-point paths of seed 3 stopped at the SQP's iteration limit:
    // in the interior-point rescue a slack fell to 1e-19 under a row violated by 1.6e-10, and
    // the fraction-to-boundary rule held every later step to 1e-9 (the line search failed,
    // the SQP and the dense fallback could not finish the round). IPOPT's slack move (no
    // slack below machine epsilon to the power 3/4) keeps the steps whole.
    for joints in [2, 3] {
        let text = scale::path_scenario(joints, 150, 3);
        let mut sc = scenario::parse(&text, Path::new("path-150-seed-3.toml")).expect("generated");
        sc.plan.time_limit = RESCUE_TIME_LIMIT;
        let p = plan::plan(&sc).expect("plans");
        assert_converged(&format!("{joints}R"), &p);
        assert!(p.passed(), "{joints}R: {:?}", p.verification.violations);
    }
}

#[test]
fn the_restoration_phase_converges_the_3r_300_point_path_whose_rescue_failed() {
    // `benches/cases/3r-300-seed-20.toml` (the bench generator's file of one build, its time
    // limit 120 s): the exploration's SQP diverged, the cold interior-point rescue's filter
    // line search failed at an infeasibility of 3.6e3, and without a restoration phase the
    // plan ended max_iterations at T 308 s after a minute. With it: converged in about 16 s
    // on the 2-core machine, T 177.964 s. Since paths of more than 250 points go to the
    // interior-point solver first, the default plans it that way (about 7.5 s, through five
    // restorations of one iteration each; the rescue from a stalled SQP is tested at 150
    // points above).
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/cases/3r-300-seed-20.toml");
    let text = std::fs::read_to_string(&path).expect("the bench case");
    let sc = scenario::parse(&text, &path).expect("the bench case parses");
    let p = plan::plan(&sc).expect("plans");
    assert_converged("3R, 300 points, seed 20", &p);
    assert!(p.passed(), "{:?}", p.verification.violations);
    let chosen = &p.starts[p.chosen_start.expect("a chosen start")];
    assert_eq!(
        (chosen.interior_rescues, chosen.sqp_fallbacks),
        (0, 0),
        "the interior-point solver first, every round its own: {chosen:?}"
    );
    // Its exchange ends by solving with the moving rows live (each round with rows at
    // moving peaks did, measured), and the re-check above is that solve's independent check.
    assert!(chosen.live_solves >= 1, "{chosen:?}");
}

#[test]
fn velocity_peaks_as_cones_reach_the_same_optima() {
    // The SQP with each moving velocity-peak row modelled by its exact cone (the Bernstein
    // coefficients of the segment's quadratic velocity, `PlanSettings::velocity_cones`, not
    // the default: `docs/design-planning-at-scale.md` gives the measurements) against the
    // default, on the bench's generated paths with rows at moving peaks.
    for (joints, points) in [(2, 50), (2, 70), (3, 50), (3, 100)] {
        let text = scale::path_scenario(joints, points, 1);
        let sc = scenario::parse(&text, Path::new("generated.toml")).expect("generated scenario");
        let default = planned(&sc, Formulation::Banded);
        let mut conic = sc.clone();
        conic.plan.velocity_cones = true;
        let cones = planned(&conic, Formulation::Banded);
        assert_same_optimum(&format!("{joints}R, {points} points"), &default, &cones);
    }
}

/// Time limit (s) of the rescue test's plan: several times what it needs.
const RESCUE_TIME_LIMIT: f64 = 120.0;

/// Largest number of variables one segment's rows depend on, 2R: its interval, two knots'
/// accelerations of two joints, and `h_0` or `h_{S-1}` through a virtual knot.
const SEGMENT_VARS_2R: usize = 6;
/// Continuity rows depend on two intervals, three accelerations of one joint and, through a
/// virtual knot, one more interval.
const CONTINUITY_VARS: usize = 6;

#[test]
fn the_banded_subproblems_stay_sparse_at_a_thousand_points() {
    // A 2R path of 1000 points (past the scenario bound: built as a problem directly), all
    // four limit kinds, three SQP iterations: every Jacobian row and Hessian block is local,
    // and the subproblems' matrices hold a few entries per variable and row, where one dense
    // n x n matrix would hold 9 million.
    let limits = "velocity = [1.0, 1.0]\nacceleration = [4.0, 4.0]\njerk = [40.0, 40.0]\ntorque = [900.0, 400.0]\n";
    let small = scenario::parse(
        &scale::scenario_text(2, 10, 1, limits),
        Path::new("path-2r-10.toml"),
    )
    .expect("generated scenario");
    let long: toml::Value =
        toml::from_str(&scale::scenario_text(2, 1000, 1, limits)).expect("generated TOML");
    let points: Vec<Vec<f64>> = long["path"]["points"]
        .as_array()
        .expect("points")
        .iter()
        .map(|p| {
            p.as_array()
                .expect("a point")
                .iter()
                .map(|v| v.as_float().expect("an angle"))
                .collect()
        })
        .collect();
    assert_eq!(points.len(), 1000);
    let base = small.problem();
    let problem = Problem::new(
        base.arm.clone(),
        points,
        base.user_limits.clone(),
        vec![],
        0.0,
        base.min_interval,
    );
    let segments = problem.num_intervals();
    let samples: Vec<Sample> = (0..segments)
        .flat_map(|segment| {
            (1..4).map(move |k| Sample {
                segment,
                s: k as f64 / 4.0,
            })
        })
        .collect();
    let timing = TimingProblem::new(&problem, samples, vec![]);
    let h = vec![0.8; segments];
    let (banded, x) = BandedProblem::new(&timing, &h).expect("a spline");
    let n = banded.num_vars();
    assert_eq!(n, segments + (segments - 1) * 2);

    let c = banded.constraints(&x);
    let all: Vec<usize> = (0..c.len()).collect();
    let jac = banded.jacobian(&x, &all);
    let ne = banded.num_equalities();
    for (r, row) in jac.iter().enumerate() {
        let bound = if r < ne {
            CONTINUITY_VARS
        } else {
            SEGMENT_VARS_2R
        };
        assert!(row.len() <= bound, "row {r}: {} entries", row.len());
    }
    let multipliers = vec![1.0; c.len()];
    let blocks = banded
        .lagrangian_hessian(&x, &multipliers)
        .expect("an exact Hessian");
    assert!(blocks.iter().all(|b| b.vars.len() <= SEGMENT_VARS_2R));

    let settings = SqpSettings {
        max_iterations: 3,
        step_floor: problem.min_interval,
        ..SqpSettings::default()
    };
    let report = sqp::solve(&banded, &x, None, &settings);
    assert!(report.hessian.is_none(), "no dense quasi-Newton model");
    let qp = report.largest_qp;
    assert_eq!(qp.vars, n);
    assert_banded_sizes(qp);

    // The interior-point solver's KKT systems (every row, each with its slack): the same
    // block-banded Hessian, a few Jacobian entries per row.
    let ip = InteriorSettings {
        max_iterations: 3,
        ..InteriorSettings::default()
    };
    let report = interior::solve(&banded, &x, None, &ip);
    assert!(
        report.hessian.is_none() && report.iterations > 0,
        "{report:?}"
    );
    let kkt = report.largest_qp;
    assert_eq!((kkt.vars, kkt.rows), (n, c.len()));
    assert_banded_sizes(kkt);
}

/// A 2R banded subproblem's matrices hold a few entries per variable and row. Block-banded
/// upper triangle: a segment's block (at most 6 variables, 21 entries) and a continuity block
/// (6, 21) per segment, overlapping, plus the diagonal: under 15 per variable; a constraint row
/// has at most 6 entries, a bound row 1.
fn assert_banded_sizes(qp: sqp::QpSize) {
    let n = qp.vars;
    assert!(
        qp.hessian_entries <= 15 * n,
        "{} Hessian entries for {n} variables",
        qp.hessian_entries
    );
    assert!(
        qp.constraint_entries <= SEGMENT_VARS_2R * qp.rows,
        "{} constraint entries in {} rows",
        qp.constraint_entries,
        qp.rows
    );
}

#[test]
fn beyond_200_points_a_stopped_banded_solve_is_not_handed_to_the_dense_formulation() {
    // The dense formulation's quasi-Newton model is n x n (13 MB at 200 points, 1.3 GB at
    // 2000): a banded solve stopped at its iteration limit goes to it only up to 200 points.
    // An iteration limit of one stops the first banded solve of either length; the 150-point
    // path then takes the dense fallback (which stops at the limit too), the 250-point one does
    // not, and both report the stop honestly.
    for (points, dense) in [(150, true), (250, false)] {
        let text = scale::path_scenario(2, points, 1);
        let mut sc = scenario::parse(&text, Path::new("path-2r.toml")).expect("generated");
        sc.plan.max_iterations = 1;
        let p = plan::plan(&sc).expect("plans");
        assert_eq!(p.status, PlanStatus::MaxIterations, "{points} points");
        assert!(!p.passed(), "{points} points");
        let chosen = &p.starts[p.chosen_start.expect("a chosen start")];
        assert_eq!(
            chosen.dense_fallbacks > 0,
            dense,
            "{points} points: {chosen:?}"
        );
    }
}
