//! Exact derivatives (forward-mode dual numbers through the spline system and the inverse
//! dynamics) against central finite differences.

use std::path::Path;

use armcheck::plan::sqp::Nlp;
use armcheck::plan::timing::PositionPoint;
use armcheck::plan::{Sample, TimingProblem};
use armcheck::scenario;

/// Central differences with this step (s) have truncation and rounding errors near 1e-8
/// relative for these smooth functions.
const FD_STEP: f64 = 1e-6;
/// Agreement required between exact and finite-difference derivatives, relative to
/// max(1, |derivative|) (dimensionless).
const FD_REL_TOL: f64 = 1e-6;

fn check_jacobian(file: &str, h: &[f64]) {
    check_jacobian_with(file, h, &[]);
}

fn check_jacobian_with(file: &str, h: &[f64], positions: &[PositionPoint]) {
    let sc = scenario::load(Path::new(file)).expect("shipped scenario loads");
    let ns = sc.points.len() + 1;
    let samples: Vec<Sample> = (0..ns)
        .flat_map(|segment| [0.13, 0.5, 0.91].map(|s| Sample { segment, s }))
        .collect();
    let planning = sc.problem();
    let problem = TimingProblem::new(&planning, samples, vec![]).with_position_points(positions);
    let rows: Vec<usize> = (0..problem.rows.len()).collect();
    let jac = problem.jacobian(h, &rows);
    for col in 0..h.len() {
        let mut hp = h.to_vec();
        let mut hm = h.to_vec();
        hp[col] += FD_STEP;
        hm[col] -= FD_STEP;
        let (cp, cm) = (problem.constraints(&hp), problem.constraints(&hm));
        for r in 0..rows.len() {
            let fd = (cp[r] - cm[r]) / (2.0 * FD_STEP);
            let exact = jac[(r, col)];
            assert!(
                (fd - exact).abs() <= FD_REL_TOL * exact.abs().max(1.0),
                "{file}: row {r} ({:?}) column {col}: exact {exact}, finite difference {fd}",
                problem.rows[r]
            );
        }
    }
}

#[test]
fn p1_constraint_jacobian_matches_finite_differences() {
    check_jacobian("scenarios/p1-2r-three-points.toml", &[0.35, 0.7, 0.6, 0.25]);
}

#[test]
fn p2_constraint_jacobian_matches_finite_differences() {
    let h = [
        0.33, 0.75, 0.14, 0.09, 0.068, 0.085, 0.078, 0.096, 0.39, 0.79, 0.02,
    ];
    check_jacobian("scenarios/p2-2r-ten-points.toml", &h);
}

#[test]
fn p3_constraint_jacobian_matches_finite_differences() {
    let h = [0.31, 4.4, 5.18, 3.74, 3.71, 5.1, 3.85, 0.29];
    check_jacobian("scenarios/p3-3r-circle.toml", &h);
}

#[test]
fn position_rows_match_finite_differences() {
    // The UR5e elbow scenario (URDF position limits): the virtual knots' rows, and rows at a
    // fixed fraction and at the moving extremum of every segment, both directions.
    let h = [0.08, 0.62, 0.3, 0.45, 0.52, 0.07];
    let mut points = Vec::new();
    for segment in 0..h.len() {
        for sign in [1.0, -1.0] {
            for s in [Some(0.37), None] {
                points.push(PositionPoint {
                    segment,
                    joint: 2,
                    sign,
                    s,
                });
            }
        }
    }
    check_jacobian_with("scenarios/ur5e-elbow-at-its-limit.toml", &h, &points);
}

#[test]
fn spatial_torque_rows_match_finite_differences() {
    // 6-joint URDF arms: the spatial RNEA's torque rows, with the drives' armature and without.
    let h = [0.13, 0.64, 0.74, 0.64, 0.68, 0.18];
    for file in [
        "scenarios/puma560-five-points.toml",
        "scenarios/puma560-with-its-motors.toml",
    ] {
        check_jacobian(file, &h);
    }
    // The Stanford arm: a prismatic joint's force rows.
    check_jacobian(
        "scenarios/stanford-five-points.toml",
        &[0.2, 0.9, 1.1, 0.9, 1.0, 0.3],
    );
}
