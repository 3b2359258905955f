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

/// Entry `(r, col)` of a sparse Jacobian.
fn entry(jac: &armcheck::plan::sqp::SparseRows, r: usize, col: usize) -> f64 {
    jac[r].iter().find(|e| e.0 == col).map_or(0.0, |e| e.1)
}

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
            let exact = entry(&jac, r, col);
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

/// Central differences of the Jacobian for the banded formulation's Hessian (s or rad/s²: one
/// step for every variable, small against both).
const FD_HESSIAN_STEP: f64 = 1e-5;
/// Smallest variable scale the banded finite differences step relative to (s or rad/s²).
const FD_SCALE_FLOOR: f64 = 1e-2;
/// Agreement required between the nested-dual Hessian and finite differences of the exact
/// Jacobian, relative to max(1, |entry|) (dimensionless: truncation ~ step², rounding ~
/// 1e-16 / step).
const FD_HESSIAN_TOL: f64 = 1e-5;

/// The timing problem of `planning` with torque samples and every moving kind of row on every
/// segment, joint and sign: tracked torque peaks, velocity peaks, position extrema.
fn with_every_moving_row(planning: &armcheck::problem::Problem) -> TimingProblem<'_> {
    use armcheck::plan::timing::{TrackedPeak, VelocityPoint};

    let ns = planning.num_intervals();
    let nj = planning.num_joints();
    let samples: Vec<Sample> = (0..ns)
        .flat_map(|segment| [0.13, 0.5, 0.91].map(|s| Sample { segment, s }))
        .collect();
    let mut peaks = Vec::new();
    let mut velocity = Vec::new();
    let mut positions = Vec::new();
    for segment in 0..ns {
        for joint in 0..nj {
            for sign in [1.0, -1.0] {
                peaks.push(TrackedPeak {
                    segment,
                    joint,
                    sign,
                    bracket: [0.05, 0.95],
                });
                velocity.push(VelocityPoint {
                    segment,
                    joint,
                    sign,
                    s: None,
                });
                positions.push(PositionPoint {
                    segment,
                    joint,
                    sign,
                    s: None,
                });
            }
        }
    }
    TimingProblem::new(planning, samples, peaks)
        .with_velocity_points(&velocity)
        .with_position_points(&positions)
}

/// The banded formulation ([`armcheck::plan::banded`]) at the intervals `h` with its knot
/// accelerations pushed off the spline system (so the continuity rows are not zero): every
/// constraint's Jacobian against central differences of the constraints, and the Lagrangian's
/// Hessian for fixed, mixed-sign multipliers against central differences of that exact
/// Jacobian. The rows include all the moving kinds (tracked torque peaks, velocity peaks,
/// position extrema), whose curvature includes the moving fraction's own.
fn check_banded(file: &str, h: &[f64]) {
    use armcheck::plan::banded::BandedProblem;

    let sc = scenario::load(Path::new(file)).expect("shipped scenario loads");
    let ns = sc.points.len() + 1;
    let planning = sc.problem();
    let timing = with_every_moving_row(&planning);
    let (banded, mut x) = BandedProblem::new(&timing, h).expect("a spline at these intervals");
    check_cones(&banded, &timing, &x, h, file);
    for (k, v) in x.iter_mut().enumerate().skip(ns) {
        *v *= 1.0 + 0.03 * ((k % 5) as f64 - 2.0);
    }
    let m = banded.constraints(&x).len();
    let ne = banded.num_equalities();
    let rows: Vec<usize> = (0..m).collect();
    let jac = banded.jacobian(&x, &rows);
    let n = x.len();
    // Steps relative to each variable (knot accelerations can be small: a velocity peak's
    // fraction M_i / (M_i - M_i+1) moves fast with them).
    for col in 0..n {
        let step = FD_STEP * x[col].abs().max(FD_SCALE_FLOOR);
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[col] += step;
        xm[col] -= step;
        let (cp, cm) = (banded.constraints(&xp), banded.constraints(&xm));
        for r in 0..m {
            let fd = (cp[r] - cm[r]) / (2.0 * step);
            let exact = entry(&jac, r, col);
            assert!(
                (fd - exact).abs() <= FD_REL_TOL * exact.abs().max(1.0),
                "{file}: banded row {r} ({:?}) column {col}: exact {exact}, finite difference {fd}",
                r.checked_sub(ne).map(|k| timing.rows[k])
            );
        }
    }
    // Mixed-sign multipliers on the equalities, positive ones on the inequalities.
    let lambda: Vec<f64> = (0..m)
        .map(|i| {
            let w = 0.2 + 0.1 * (i % 7) as f64;
            if i < ne && i % 2 == 1 { -w } else { w }
        })
        .collect();
    let blocks = banded
        .lagrangian_hessian(&x, &lambda)
        .expect("the banded problem has an exact Hessian");
    let mut hess = nalgebra::DMatrix::<f64>::zeros(n, n);
    for b in &blocks {
        for (a, &va) in b.vars.iter().enumerate() {
            for (c, &vc) in b.vars.iter().enumerate() {
                hess[(va, vc)] += b.values[(a, c)];
            }
        }
    }
    let grad_l = |x: &[f64]| {
        let jac = banded.jacobian(x, &rows);
        let mut g = vec![0.0; n];
        for (r, row) in jac.iter().enumerate() {
            for &(col, v) in row {
                g[col] += lambda[r] * v;
            }
        }
        g
    };
    for col in 0..n {
        let step = FD_HESSIAN_STEP * x[col].abs().max(FD_SCALE_FLOOR);
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[col] += step;
        xm[col] -= step;
        let (gp, gm) = (grad_l(&xp), grad_l(&xm));
        for r in 0..n {
            let fd = (gp[r] - gm[r]) / (2.0 * step);
            let exact = hess[(r, col)];
            assert!(
                (fd - exact).abs() <= FD_HESSIAN_TOL * exact.abs().max(1.0),
                "{file}: banded Hessian ({r}, {col}): nested duals {exact}, finite difference {fd}"
            );
        }
    }
}

/// Samples per segment of the dense check of the cones' coefficients.
const CONE_SAMPLES: usize = 20_000;
/// Agreement of the cone's exact maximum with dense sampling (in units of the limit: the
/// sampled maximum falls short by at most the velocity's curvature over half a sample step²).
const CONE_SAMPLED_TOL: f64 = 1e-7;

/// The velocity-peak rows' cones (`ConicVelocity`): at the spline point `x` (accelerations on
/// the spline system) each row's value `-min` of its quadratic is the sampled maximum of
/// `sign v / V - 1` over its segment; at points off the spline system too, the coefficients'
/// gradients and weighted Hessians against central differences of the coefficients.
fn check_cones(
    banded: &armcheck::plan::banded::BandedProblem,
    timing: &TimingProblem,
    x_spline: &[f64],
    h: &[f64],
    file: &str,
) {
    use armcheck::plan::banded::ConicVelocity;
    use armcheck::plan::splines::Splines;
    use armcheck::plan::timing::RowKind;

    let conic = ConicVelocity(banded);
    let ne = conic.num_equalities();
    let traj = Splines::new(&timing.problem().points, h).expect("a spline");
    let values = conic.constraints(x_spline);
    let mut checked = 0;
    for (k, row) in timing.rows.iter().enumerate() {
        if row.kind != RowKind::PeakVelocity {
            continue;
        }
        let spline = traj.joint(row.joint);
        let sampled = (0..=CONE_SAMPLES)
            .map(|i| {
                let s = i as f64 / CONE_SAMPLES as f64;
                row.sign * spline.state(row.segment, s).v / row.limit - 1.0
            })
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(
            (values[ne + k] - sampled).abs() <= CONE_SAMPLED_TOL,
            "{file}: row {row:?}: cone {} vs sampled {sampled}",
            values[ne + k]
        );
        checked += 1;
    }
    assert_eq!(
        checked > 0,
        timing.problem().limits.velocity.is_some(),
        "{file}: velocity-peak rows exactly where there is a velocity limit"
    );
    let mut x = x_spline.to_vec();
    for (k, v) in x.iter_mut().enumerate().skip(h.len()) {
        *v *= 1.0 + 0.03 * ((k % 5) as f64 - 2.0);
    }
    let weights = [0.7, -0.4, 1.3];
    for (k, row) in timing.rows.iter().enumerate() {
        if row.kind != RowKind::PeakVelocity {
            continue;
        }
        let r = ne + k;
        let cone = conic.cone(&x, r).expect("a velocity-peak row has a cone");
        let hessian = conic.cone_hessian(&x, r, weights).expect("and its Hessian");
        let weighted_gradient = |x: &[f64]| {
            let c = conic.cone(x, r).expect("a cone");
            let mut g = vec![0.0; x.len()];
            for (grad, w) in c.gradients.iter().zip(weights) {
                for &(col, v) in grad {
                    g[col] += w * v;
                }
            }
            g
        };
        for col in 0..x.len() {
            let step = FD_STEP * x[col].abs().max(FD_SCALE_FLOOR);
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[col] += step;
            xm[col] -= step;
            let (cp, cm) = (
                conic.cone(&xp, r).expect("a cone"),
                conic.cone(&xm, r).expect("a cone"),
            );
            for j in 0..3 {
                let fd = (cp.values[j] - cm.values[j]) / (2.0 * step);
                let exact = cone.gradients[j]
                    .iter()
                    .find(|e| e.0 == col)
                    .map_or(0.0, |e| e.1);
                assert!(
                    (fd - exact).abs() <= FD_REL_TOL * exact.abs().max(1.0),
                    "{file}: cone of row {row:?}, coefficient {j}, column {col}: {exact} vs {fd}"
                );
            }
            let hstep = FD_HESSIAN_STEP * x[col].abs().max(FD_SCALE_FLOOR);
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[col] += hstep;
            xm[col] -= hstep;
            let (gp, gm) = (weighted_gradient(&xp), weighted_gradient(&xm));
            for (a, &var) in hessian.vars.iter().enumerate() {
                let fd = (gp[var] - gm[var]) / (2.0 * hstep);
                let exact = hessian
                    .vars
                    .iter()
                    .position(|&v| v == col)
                    .map_or(0.0, |b| hessian.values[(a, b)]);
                assert!(
                    (fd - exact).abs() <= FD_HESSIAN_TOL * exact.abs().max(1.0),
                    "{file}: cone Hessian of row {row:?} ({var}, {col}): {exact} vs {fd}"
                );
            }
        }
    }
}

#[test]
fn banded_derivatives_match_finite_differences_on_p2() {
    let h = [
        0.33, 0.75, 0.14, 0.09, 0.068, 0.085, 0.078, 0.096, 0.39, 0.79, 0.02,
    ];
    check_banded("scenarios/p2-2r-ten-points.toml", &h);
}

#[test]
fn banded_derivatives_match_finite_differences_on_p3_with_position_limits() {
    let h = [0.31, 4.4, 5.18, 3.74, 3.71, 5.1, 3.85, 0.29];
    check_banded("scenarios/p3-3r-circle-position-limit.toml", &h);
}

#[test]
fn banded_derivatives_match_finite_differences_on_a_spatial_arm() {
    check_banded(
        "scenarios/puma560-five-points.toml",
        &[0.13, 0.64, 0.74, 0.64, 0.68, 0.18],
    );
}

/// Agreement required between a moving row and the same row held at its current fraction
/// (values and Jacobian entries, relative to max(1, |entry|)): the same arithmetic at the same
/// fraction, so rounding only.
const HELD_REL_TOL: f64 = 1e-12;

/// The exchange in the planner holds every moving row at its current fraction
/// ([`TimingProblem::held_at`]): held there, the row has the moving row's value and, the moving
/// point being stationary (or at its bracket's end), its Jacobian too.
fn check_held(file: &str, h: &[f64]) {
    use armcheck::plan::banded::BandedProblem;
    use armcheck::plan::sqp::SparseRows;

    let sc = scenario::load(Path::new(file)).expect("shipped scenario loads");
    let planning = sc.problem();
    let timing = with_every_moving_row(&planning);
    let traj = armcheck::plan::Splines::new(&planning.points, h).expect("a spline");
    let peak_at = timing.peak_fractions(&traj);
    let mut held = timing.clone();
    let mut count = 0;
    for r in 0..timing.rows.len() {
        if let Some(s) = timing.moving_fraction(r, &traj, &peak_at) {
            held.rows[r] = held.held_at(timing.rows[r], s);
            let (a, b) = (held.rows[r], timing.rows[r]);
            assert_eq!(
                (a.segment, a.joint, a.sign, a.limit),
                (b.segment, b.joint, b.sign, b.limit),
                "{file}: row {r} held elsewhere"
            );
            assert!(held.moving_fraction(r, &traj, &peak_at).is_none());
            count += 1;
        }
    }
    assert!(
        count >= 3 * planning.num_intervals(),
        "{file}: {count} moving rows"
    );
    let (moving, x) = BandedProblem::new(&timing, h).expect("a spline at these intervals");
    let (fixed, _) = BandedProblem::new(&held, h).expect("a spline at these intervals");
    let close = |a: f64, b: f64| (a - b).abs() <= HELD_REL_TOL * a.abs().max(1.0);
    let (cm, cf) = (moving.constraints(&x), fixed.constraints(&x));
    assert_eq!(cm.len(), cf.len());
    for (r, (a, b)) in cm.iter().zip(&cf).enumerate() {
        assert!(close(*a, *b), "{file}: row {r}: moving {a}, held {b}");
    }
    let rows: Vec<usize> = (0..cm.len()).collect();
    let (jm, jf): (SparseRows, SparseRows) =
        (moving.jacobian(&x, &rows), fixed.jacobian(&x, &rows));
    for r in rows {
        for &(col, v) in &jm[r] {
            let w = entry(&jf, r, col);
            assert!(
                close(v, w),
                "{file}: row {r} column {col}: moving {v}, held {w}"
            );
        }
        for &(col, w) in &jf[r] {
            assert!(
                close(entry(&jm, r, col), w),
                "{file}: row {r} column {col}: held {w}"
            );
        }
    }
}

#[test]
fn moving_rows_held_at_their_fraction_keep_value_and_gradient() {
    check_held(
        "scenarios/p2-2r-ten-points.toml",
        &[
            0.33, 0.75, 0.14, 0.09, 0.068, 0.085, 0.078, 0.096, 0.39, 0.79, 0.02,
        ],
    );
    check_held(
        "scenarios/p3-3r-circle-position-limit.toml",
        &[0.31, 4.4, 5.18, 3.74, 3.71, 5.1, 3.85, 0.29],
    );
    check_held(
        "scenarios/puma560-five-points.toml",
        &[0.13, 0.64, 0.74, 0.64, 0.68, 0.18],
    );
}
