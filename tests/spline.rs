//! The Lin-Chang-Luh spline: boundary conditions, continuity, exact maxima, the linear solver,
//! derivatives, and the published formulation check.

use armcheck::plan::spline::{JointSpline, solve_tridiagonal};
use armcheck::plan::{Splines, verify};
use armcheck::scalar::Dual;
use armcheck::scenario;
use armcheck::trajectory::Trajectory;
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;

/// Identities that hold exactly in exact arithmetic, checked relative to the data's scale
/// (dimensionless).
const IDENTITY_REL_TOL: f64 = 1e-9;
/// Dense sampling of a segment with [`DENSE`] points finds the exact maximum to within this
/// relative error from below (dimensionless) and never exceeds it beyond rounding.
const SAMPLING_REL_TOL: f64 = 1e-4;
const DENSE: usize = 2000;
/// Finite-difference step (s) and agreement (relative) for the derivative checks.
const FD_STEP: f64 = 1e-6;
const FD_REL_TOL: f64 = 1e-6;
/// The published figures are rounded to 4 decimals (deg/s, deg/s², deg/s³).
const PUBLISHED_ROUNDING: f64 = 5e-5;

fn intervals_and_points() -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    (2usize..9).prop_flat_map(|m| {
        (
            prop::collection::vec(0.05f64..3.0, m + 1),
            prop::collection::vec(-3.0f64..3.0, m),
        )
    })
}

/// The spline through `p` at intervals `h`, and again with one interval (picked by `seeded`) a
/// dual number; the shortest interval, and the scale of the states' rounding (rad/s³ at most).
fn plain_and_dual(
    h: &[f64],
    p: &[f64],
    seeded: usize,
) -> (JointSpline<f64>, JointSpline<Dual>, f64, f64) {
    let sp = JointSpline::new(p, h).unwrap();
    let hmin = h.iter().fold(f64::INFINITY, |m, v| m.min(*v));
    let scale = p.iter().fold(1.0f64, |m, v| m.max(v.abs())) / hmin.powi(3);
    let k = seeded % h.len();
    let hd: Vec<Dual> = h
        .iter()
        .enumerate()
        .map(|(j, &v)| Dual::new(v, if j == k { 1.0 } else { 0.0 }))
        .collect();
    (sp, JointSpline::new(p, &hd).unwrap(), hmin, scale)
}

proptest! {
    #[test]
    fn boundary_conditions_and_interpolation((h, p) in intervals_and_points()) {
        let sp = JointSpline::new(&p, &h).unwrap();
        let scale = p.iter().fold(1.0f64, |m, v| m.max(v.abs())) / h.iter().fold(f64::INFINITY, |m, v| m.min(*v)).powi(3);
        let tol = IDENTITY_REL_TOL * scale;
        let n = sp.num_knots();
        let start = sp.state(0, 0.0);
        let end = sp.state(n - 2, 1.0);
        prop_assert!(start.v.abs() <= tol && start.a.abs() <= tol);
        prop_assert!(end.v.abs() <= tol && end.a.abs() <= tol);
        prop_assert!((start.q - p[0]).abs() <= tol && (end.q - p[p.len() - 1]).abs() <= tol);
        // The given points sit on knots 0, 2, 3, ..., n-3, n-1.
        let knots: Vec<usize> = std::iter::once(0).chain(2..n - 2).chain(std::iter::once(n - 1)).collect();
        for (k, &knot) in knots.iter().enumerate() {
            let q = if knot == n - 1 { end.q } else { sp.state(knot, 0.0).q };
            prop_assert!((q - p[k]).abs() <= tol, "point {k} at knot {knot}: {q} vs {}", p[k]);
        }
        // C2 continuity at interior knots.
        for i in 1..n - 1 {
            let (l, r) = (sp.state(i - 1, 1.0), sp.state(i, 0.0));
            prop_assert!((l.q - r.q).abs() <= tol && (l.v - r.v).abs() <= tol && (l.a - r.a).abs() <= tol);
        }
    }

    #[test]
    fn velocity_at_a_fixed_fraction_is_the_time_derivative_of_position(
        (h, p) in intervals_and_points(),
        s in 0.01f64..0.99,
        seeded in 0usize..10,
    ) {
        // `velocity_at` (the timing rows' regrouped formula) against the state's velocity and
        // against a central difference of the position in time; and, with the intervals as
        // dual numbers, its derivative with respect to one interval against the state's.
        let (sp, spd, hmin, scale) = plain_and_dual(&h, &p, seeded);
        for i in 0..sp.num_segments() {
            let v = sp.velocity_at(i, s);
            prop_assert!((v - sp.state(i, s).v).abs() <= IDENTITY_REL_TOL * scale);
            let dq = sp.state(i, s + FD_STEP).q - sp.state(i, s - FD_STEP).q;
            let fd = dq / (2.0 * FD_STEP * h[i]);
            prop_assert!((v - fd).abs() <= FD_REL_TOL * scale, "segment {i}: {v} vs {fd}");
            let (vd, sd) = (spd.velocity_at(i, s), spd.state(i, Dual::new(s, 0.0)).v);
            prop_assert!((vd.v - sd.v).abs() <= IDENTITY_REL_TOL * scale);
            prop_assert!((vd.d - sd.d).abs() <= IDENTITY_REL_TOL * scale / hmin, "segment {i}: {:?} vs {:?}", vd, sd);
        }
    }

    #[test]
    fn the_state_at_a_fixed_fraction_is_the_state(
        (h, p) in intervals_and_points(),
        s in 0.0f64..=1.0,
        seeded in 0usize..10,
    ) {
        // `fixed_state` (the torque samples' regrouped formulas) against the generic state, in
        // plain numbers and with one interval as a dual number (its derivative too).
        let (sp, spd, hmin, scale) = plain_and_dual(&h, &p, seeded);
        for i in 0..sp.num_segments() {
            let (f, g) = (sp.fixed_state(i, s), sp.state(i, s));
            for (a, b) in [(f.q, g.q), (f.v, g.v), (f.a, g.a), (f.j, g.j)] {
                prop_assert!((a - b).abs() <= IDENTITY_REL_TOL * scale, "segment {i}: {a} vs {b}");
            }
            let (f, g) = (spd.fixed_state(i, s), spd.state(i, Dual::new(s, 0.0)));
            for (a, b) in [(f.q, g.q), (f.v, g.v), (f.a, g.a), (f.j, g.j)] {
                prop_assert!((a.v - b.v).abs() <= IDENTITY_REL_TOL * scale);
                prop_assert!((a.d - b.d).abs() <= IDENTITY_REL_TOL * scale / hmin, "segment {i}: {a:?} vs {b:?}");
            }
        }
    }

    #[test]
    fn exact_segment_maxima_bound_dense_samples((h, p) in intervals_and_points()) {
        let sp = JointSpline::new(&p, &h).unwrap();
        for i in 0..sp.num_segments() {
            let peaks = sp.segment_peaks(i);
            let (mut v, mut a, mut j) = (0.0f64, 0.0f64, 0.0f64);
            for k in 0..=DENSE {
                let st = sp.state(i, k as f64 / DENSE as f64);
                v = v.max(st.v.abs());
                a = a.max(st.a.abs());
                j = j.max(st.j.abs());
            }
            for (exact, sampled) in [(peaks.velocity, v), (peaks.acceleration, a), (peaks.jerk, j)] {
                prop_assert!(sampled <= exact * (1.0 + IDENTITY_REL_TOL) + IDENTITY_REL_TOL);
                prop_assert!(sampled >= exact * (1.0 - SAMPLING_REL_TOL) - IDENTITY_REL_TOL);
            }
        }
    }

    #[test]
    fn exact_position_extrema_bound_dense_samples((h, p) in intervals_and_points()) {
        let sp = JointSpline::new(&p, &h).unwrap();
        for i in 0..sp.num_segments() {
            let [(lo, _), (hi, _)] = sp.position_range(i);
            let (mut qmin, mut qmax) = (f64::INFINITY, f64::NEG_INFINITY);
            for k in 0..=DENSE {
                let q = sp.state(i, k as f64 / DENSE as f64).q;
                qmin = qmin.min(q);
                qmax = qmax.max(q);
            }
            let scale = p.iter().fold(1.0f64, |m, x| m.max(x.abs()));
            // The exact extrema bound every sample and are reached by the samples to within
            // the sampling error of a stationary point (second order in the sample spacing).
            prop_assert!(qmax <= hi + IDENTITY_REL_TOL * scale && qmin >= lo - IDENTITY_REL_TOL * scale);
            prop_assert!(hi - qmax <= SAMPLING_REL_TOL * scale && qmin - lo <= SAMPLING_REL_TOL * scale);
        }
    }

    #[test]
    fn pivoting_tridiagonal_solver_matches_dense_lu(
        n in 1usize..12,
        entries in prop::collection::vec(-5.0f64..5.0, 48),
    ) {
        let (sub, rest) = entries.split_at(12);
        let (diag, rest) = rest.split_at(12);
        let (sup, b) = rest.split_at(12);
        let mut dense = DMatrix::zeros(n, n);
        for i in 0..n {
            dense[(i, i)] = diag[i];
            if i > 0 { dense[(i, i - 1)] = sub[i]; }
            if i + 1 < n { dense[(i, i + 1)] = sup[i]; }
        }
        let Some(reference) = dense.clone().lu().solve(&DVector::from_column_slice(&b[..n])) else { return Ok(()) };
        // Skip near-singular systems, where both answers are meaningless.
        prop_assume!(dense.clone().svd(false, false).singular_values.min() > 1e-3);
        let x = solve_tridiagonal(sub[..n].to_vec(), diag[..n].to_vec(), sup[..n].to_vec(), b[..n].to_vec()).unwrap();
        let scale = reference.amax().max(1.0);
        for i in 0..n {
            prop_assert!((x[i] - reference[i]).abs() <= IDENTITY_REL_TOL * scale * 1e3, "{i}: {} vs {}", x[i], reference[i]);
        }
    }
}

#[test]
fn knot_acceleration_derivatives_match_finite_differences() {
    let p = [0.3, -1.2, 0.8, 2.0, -0.4];
    let h = [0.4, 1.1, 0.7, 0.2, 1.5, 0.3];
    for col in 0..h.len() {
        let hd: Vec<Dual> = h
            .iter()
            .enumerate()
            .map(|(i, &v)| Dual::new(v, if i == col { 1.0 } else { 0.0 }))
            .collect();
        let exact = JointSpline::new(&p, &hd).unwrap();
        let mut hp = h;
        let mut hm = h;
        hp[col] += FD_STEP;
        hm[col] -= FD_STEP;
        let (sp, sm) = (
            JointSpline::new(&p, &hp).unwrap(),
            JointSpline::new(&p, &hm).unwrap(),
        );
        for k in 0..exact.num_knots() {
            let fd_m = (sp.knot_accelerations()[k] - sm.knot_accelerations()[k]) / (2.0 * FD_STEP);
            let fd_q = (sp.knot_positions()[k] - sm.knot_positions()[k]) / (2.0 * FD_STEP);
            let (dm, dq) = (exact.knot_accelerations()[k].d, exact.knot_positions()[k].d);
            assert!(
                (fd_m - dm).abs() <= FD_REL_TOL * dm.abs().max(1.0),
                "dM_{k}/dh_{col}: {dm} vs {fd_m}"
            );
            assert!(
                (fd_q - dq).abs() <= FD_REL_TOL * dq.abs().max(1.0),
                "dq_{k}/dh_{col}: {dq} vs {fd_q}"
            );
        }
    }
}

#[test]
fn two_points_have_adjacent_virtual_knots() {
    let sp = JointSpline::new(&[0.0, 1.0], &[0.3, 0.6, 0.3]).unwrap();
    assert_eq!(sp.num_knots(), 4);
    let end = sp.state(2, 1.0);
    assert!((end.q - 1.0).abs() <= IDENTITY_REL_TOL && end.v.abs() <= IDENTITY_REL_TOL);
    // By symmetry the midpoint is halfway with zero acceleration.
    let mid = sp.state(1, 0.5);
    assert!((mid.q - 0.5).abs() <= IDENTITY_REL_TOL && mid.a.abs() <= IDENTITY_REL_TOL);
}

#[test]
fn bad_intervals_are_errors_not_panics() {
    assert!(JointSpline::new(&[0.0, 1.0], &[0.3, -0.6, 0.3]).is_err());
    assert!(JointSpline::new(&[0.0, 1.0], &[0.3, 0.6]).is_err());
    assert!(JointSpline::new(&[0.0], &[0.3, 0.6]).is_err());
    assert!(JointSpline::new(&[0.0, 1.0], &[0.3, f64::NAN, 0.3]).is_err());
}

#[test]
fn formulation_check_p3_thesis_table_3_10() {
    // problems.md: P3 with the thesis's Table 3.9 intervals gives these maxima (deg units).
    let sc = scenario::load(std::path::Path::new("scenarios/published/p3-thesis.toml")).unwrap();
    let traj = Splines::new(&sc.points, sc.plan.intervals.as_ref().unwrap()).unwrap();
    let v = verify(&sc.problem(), &Trajectory::try_from(&traj).unwrap());
    let deg = |x: f64| x.to_degrees();
    let expected = [
        (&v.max.velocity, [3.0004, 3.0006, 1.5480]),
        (&v.max.acceleration, [1.5572, 1.6119, 0.8302]),
        (&v.max.jerk, [5.0006, 5.0009, 2.8549]),
    ];
    for (peaks, published) in expected {
        for j in 0..3 {
            let got = deg(peaks[j].value);
            assert!(
                (got - published[j]).abs() <= PUBLISHED_ROUNDING,
                "joint {}: {got} vs {}",
                j + 1,
                published[j]
            );
        }
    }
    // The violations are the 0.02 % overshoots of the rounded published plan.
    assert!(v.violations.iter().all(|x| x.value / x.limit - 1.0 < 3e-4));
    assert!(!v.violations.is_empty());
}

#[test]
fn dense_torque_maxima_are_bounded_by_the_refined_maxima() {
    // The verifier's refined maximum is at least every sample of a denser grid.
    let sc = scenario::load(std::path::Path::new("scenarios/published/p2-thesis.toml")).unwrap();
    let traj = Splines::new(&sc.points, sc.plan.intervals.as_ref().unwrap()).unwrap();
    let v = verify(&sc.problem(), &Trajectory::try_from(&traj).unwrap());
    for i in 0..traj.num_segments() {
        for k in 0..=5000 {
            let tau = verify::torque_at(&sc.arm, &traj, i, k as f64 / 5000.0);
            for j in 0..2 {
                assert!(tau[j].abs() <= v.max.torque[j].value * (1.0 + IDENTITY_REL_TOL));
            }
        }
    }
}

#[test]
fn dense_torque_maxima_of_six_joint_plans_are_bounded_by_the_refined_maxima() {
    // The same on planned 6-joint URDF arms, one of them with the drives' armature and its
    // shoulder's torque limit binding inside a segment.
    for name in ["puma560-with-its-motors", "ur5e-eight-points"] {
        let path = format!("scenarios/{name}.toml");
        let sc = scenario::load(std::path::Path::new(&path)).unwrap();
        // The dense grid on the spline in its own (Lin-Chang-Luh) form, the maxima from the
        // verifier's piecewise polynomial.
        let plan = armcheck::plan::plan(&sc).unwrap();
        let traj = Splines::new(&sc.points, &plan.intervals).unwrap();
        let v = verify(&sc.problem(), &plan.trajectory);
        let n = sc.num_joints();
        for i in 0..traj.num_segments() {
            for k in 0..=2000 {
                let tau = verify::torque_at(&sc.arm, &traj, i, k as f64 / 2000.0);
                for j in 0..n {
                    assert!(
                        tau[j].abs() <= v.max.torque[j].value * (1.0 + IDENTITY_REL_TOL),
                        "{name}: joint {}: {} above the refined maximum {} (segment {i}, fraction {})",
                        j + 1,
                        tau[j].abs(),
                        v.max.torque[j].value,
                        k as f64 / 2000.0
                    );
                }
            }
        }
    }
}
