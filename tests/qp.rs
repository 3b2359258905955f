//! The condensed interior-point QP (`armcheck::plan::qp`), the banded SQP's subproblem solver:
//! closed-form problems, and seeded random banded problems checked two ways, by their KKT
//! conditions directly and against Clarabel's solution of the same problem; and the same
//! problems from a predicted active set (`qp::solve_predicted`): right, wrong, or a nearby
//! problem's.

mod common;

use armcheck::plan::qp::{self, ActiveSet, QpFailure, QpSolution, SparseQp};

/// The solver's relative tolerance in these tests (the SQP's polish uses the same).
const TOL: f64 = 1e-12;

/// KKT residuals of a returned solution, relative to the scale of their terms
/// (dimensionless): well above the solver's tolerance, well below any real error.
const KKT_REL: f64 = 1e-8;

/// The duality gap `Σ u_i (b_i - a_i x)` (bounds included) of a returned solution, relative
/// to `1 + |objective|`: the solver guarantees its tolerance, or 1e3 times it where its run
/// stalls at the condensed system's accuracy (`qp::solve`), so 1e-9 here.
const GAP_REL: f64 = 1e-8;

/// Agreement of the objective with Clarabel's (relative).
const OBJECTIVE_REL: f64 = 1e-9;

/// The random problems' least curvature: their Hessians are a positive semidefinite sum plus
/// this times the identity.
const LEAST_CURVATURE: f64 = 1e-2;

fn objective(qp: &SparseQp, x: &[f64]) -> f64 {
    let mut px = vec![0.0; x.len()];
    for &(r, c, v) in qp.hessian {
        px[r] += v * x[c];
        if r != c {
            px[c] += v * x[r];
        }
    }
    (0..x.len())
        .map(|j| qp.gradient[j] * x[j] + 0.5 * x[j] * px[j])
        .sum()
}

/// Checks the KKT conditions of `sol` for `qp` directly (stationarity, feasibility, signs and
/// complementarity), each against the scale of its own terms.
fn assert_kkt(qp: &SparseQp, sol: &QpSolution, what: &str) {
    let n = qp.gradient.len();
    let x = &sol.x;
    let mut gap = 0.0;
    let mut stat = qp.gradient.to_vec();
    let mut scale = qp.gradient.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
    let mut px = vec![0.0; n];
    for &(r, c, v) in qp.hessian {
        px[r] += v * x[c];
        if r != c {
            px[c] += v * x[r];
        }
    }
    for j in 0..n {
        stat[j] += px[j] - sol.lower_multipliers[j] + sol.upper_multipliers[j];
        scale = scale
            .max(px[j].abs())
            .max(sol.lower_multipliers[j].abs())
            .max(sol.upper_multipliers[j].abs());
    }
    for (i, row) in qp.rows.iter().enumerate() {
        let u = sol.row_multipliers[i];
        for &(c, a) in row {
            stat[c] += u * a;
            scale = scale.max((u * a).abs());
        }
        let ax: f64 = row.iter().map(|&(c, a)| a * x[c]).sum();
        let row_scale =
            1.0 + qp.rhs[i].abs() + row.iter().map(|&(c, a)| (a * x[c]).abs()).sum::<f64>();
        let excess = ax - qp.rhs[i];
        if i < qp.equalities {
            assert!(
                excess.abs() <= KKT_REL * row_scale,
                "{what}: equality {i} off by {excess:e}"
            );
        } else {
            assert!(
                excess <= KKT_REL * row_scale,
                "{what}: row {i} broken by {excess:e}"
            );
            assert!(u >= 0.0, "{what}: row {i} has multiplier {u:e}");
            gap -= u * excess;
        }
    }
    for j in 0..n {
        let (lo, up) = (qp.lower[j], qp.upper[j]);
        let (ml, mu) = (sol.lower_multipliers[j], sol.upper_multipliers[j]);
        assert!(
            ml >= 0.0 && mu >= 0.0,
            "{what}: bound multipliers of {j}: {ml:e}, {mu:e}"
        );
        if lo.is_finite() {
            assert!(
                x[j] >= lo - KKT_REL * (1.0 + lo.abs()),
                "{what}: x{j} below its bound"
            );
            gap += ml * (x[j] - lo);
        } else {
            assert_eq!(ml, 0.0);
        }
        if up.is_finite() {
            assert!(
                x[j] <= up + KKT_REL * (1.0 + up.abs()),
                "{what}: x{j} above its bound"
            );
            gap += mu * (up - x[j]);
        } else {
            assert_eq!(mu, 0.0);
        }
    }
    let f = objective(qp, x);
    assert!(
        gap.abs() <= GAP_REL * (1.0 + f.abs()),
        "{what}: duality gap {gap:e}"
    );
    let worst = stat.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    assert!(
        worst <= KKT_REL * scale,
        "{what}: stationarity {worst:e} at scale {scale:e}"
    );
}

/// Clarabel's solution of the same problem: `x` and its objective.
fn clarabel(qp: &SparseQp) -> (Vec<f64>, f64) {
    let (x, _) = common::clarabel_qp::solve(
        qp.hessian,
        qp.gradient,
        qp.rows,
        qp.rhs,
        qp.equalities,
        qp.lower,
        qp.upper,
    )
    .expect("Clarabel solves it");
    let f = objective(qp, &x);
    (x, f)
}

#[test]
fn a_closed_form_problem_with_an_equality_a_row_and_bounds() {
    // min (x1² + x2²)/2 - x1 - x2  s.t.  x1 + x2 = 1,  x1 <= 0.2,  -1 <= x <= 1:
    // the line's best point (0.5, 0.5) breaks the row, so x = (0.2, 0.8); stationarity
    // x1 - 1 + y + u = 0, x2 - 1 + y = 0 gives y = 0.2, u = 0.6.
    let hessian = [(0, 0, 1.0), (1, 1, 1.0)];
    let rows = vec![vec![(0, 1.0), (1, 1.0)], vec![(0, 1.0)]];
    let qp = SparseQp {
        hessian: &hessian,
        gradient: &[-1.0, -1.0],
        rows: &rows,
        rhs: &[1.0, 0.2],
        equalities: 1,
        lower: &[-1.0, -1.0],
        upper: &[1.0, 1.0],
    };
    let sol = qp::solve(&qp, TOL).expect("solves");
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-10;
    assert!(close(sol.x[0], 0.2) && close(sol.x[1], 0.8), "{:?}", sol.x);
    assert!(
        close(sol.row_multipliers[0], 0.2),
        "{:?}",
        sol.row_multipliers
    );
    assert!(
        close(sol.row_multipliers[1], 0.6),
        "{:?}",
        sol.row_multipliers
    );
    assert!(
        sol.lower_multipliers
            .iter()
            .chain(&sol.upper_multipliers)
            .all(|m| m.abs() <= 1e-10)
    );
    assert_kkt(&qp, &sol, "closed form");
}

#[test]
fn a_linear_objective_ends_at_the_vertex_of_its_box() {
    // No curvature at all: min x1 - 2 x2 on [-1, 3] x [0, 2] is the vertex (-1, 2), with
    // bound multipliers 1 and 2.
    let qp = SparseQp {
        hessian: &[],
        gradient: &[1.0, -2.0],
        rows: &[],
        rhs: &[],
        equalities: 0,
        lower: &[-1.0, 0.0],
        upper: &[3.0, 2.0],
    };
    let sol = qp::solve(&qp, TOL).expect("solves");
    assert!(
        (sol.x[0] + 1.0).abs() <= 1e-10 && (sol.x[1] - 2.0).abs() <= 1e-10,
        "{:?}",
        sol.x
    );
    assert!((sol.lower_multipliers[0] - 1.0).abs() <= 1e-9);
    assert!((sol.upper_multipliers[1] - 2.0).abs() <= 1e-9);
    assert_kkt(&qp, &sol, "vertex");
}

#[test]
fn equalities_alone_and_dependent_equalities() {
    // min |x|²/2 s.t. x1 + x2 + x3 = 3 (listed twice, and once more scaled by 2): x = (1, 1,
    // 1); the multipliers are not unique, their combination is (-1 on the row's normal).
    let hessian = [(0, 0, 1.0), (1, 1, 1.0), (2, 2, 1.0)];
    let row = vec![(0, 1.0), (1, 1.0), (2, 1.0)];
    let rows = vec![
        row.clone(),
        row.clone(),
        row.iter().map(|&(c, v)| (c, 2.0 * v)).collect(),
    ];
    let inf = f64::INFINITY;
    let qp = SparseQp {
        hessian: &hessian,
        gradient: &[0.0; 3],
        rows: &rows,
        rhs: &[3.0, 3.0, 6.0],
        equalities: 3,
        lower: &[-inf; 3],
        upper: &[inf; 3],
    };
    let sol = qp::solve(&qp, TOL).expect("solves");
    assert!(sol.x.iter().all(|v| (v - 1.0).abs() <= 1e-9), "{:?}", sol.x);
    let combined = sol.row_multipliers[0] + sol.row_multipliers[1] + 2.0 * sol.row_multipliers[2];
    assert!((combined + 1.0).abs() <= 1e-8, "{combined}");
    assert_kkt(&qp, &sol, "dependent equalities");
}

#[test]
fn a_column_listed_twice_in_a_row_counts_with_its_sum() {
    // x1 <= 0.2 written as 0.5 x1 + 0.5 x1 <= 0.2, on the closed-form problem's line.
    let hessian = [(0, 0, 1.0), (1, 1, 1.0)];
    let rows = vec![vec![(0, 1.0), (1, 1.0)], vec![(0, 0.5), (0, 0.5)]];
    let qp = SparseQp {
        hessian: &hessian,
        gradient: &[-1.0, -1.0],
        rows: &rows,
        rhs: &[1.0, 0.2],
        equalities: 1,
        lower: &[-1.0, -1.0],
        upper: &[1.0, 1.0],
    };
    let sol = qp::solve(&qp, TOL).expect("solves");
    assert!((sol.x[0] - 0.2).abs() <= 1e-10, "{:?}", sol.x);
    assert!((sol.row_multipliers[1] - 0.6).abs() <= 1e-9);
}

#[test]
fn inconsistent_or_malformed_problems_are_refused_not_solved() {
    let inf = f64::INFINITY;
    let hessian = [(0, 0, 1.0)];
    // x <= -1 and -x <= -1: no point.
    let rows = vec![vec![(0, 1.0)], vec![(0, -1.0)]];
    let infeasible = SparseQp {
        hessian: &hessian,
        gradient: &[0.0],
        rows: &rows,
        rhs: &[-1.0, -1.0],
        equalities: 0,
        lower: &[-inf],
        upper: &[inf],
    };
    assert_eq!(
        qp::solve(&infeasible, TOL).unwrap_err(),
        QpFailure::NotConverged
    );
    let nan = SparseQp {
        gradient: &[f64::NAN],
        ..infeasible
    };
    assert_eq!(qp::solve(&nan, TOL).unwrap_err(), QpFailure::Malformed);
    let out_of_range = vec![vec![(1, 1.0)], vec![(0, -1.0)]];
    let wide = SparseQp {
        rows: &out_of_range,
        ..infeasible
    };
    assert_eq!(qp::solve(&wide, TOL).unwrap_err(), QpFailure::Malformed);
    let inverted = SparseQp {
        lower: &[1.0],
        upper: &[0.0],
        ..infeasible
    };
    assert_eq!(qp::solve(&inverted, TOL).unwrap_err(), QpFailure::Malformed);
    let minus_infinite_upper = SparseQp {
        upper: &[-inf],
        ..infeasible
    };
    assert_eq!(
        qp::solve(&minus_infinite_upper, TOL).unwrap_err(),
        QpFailure::Malformed
    );
}

/// A deterministic generator (xorshift64*), so the problems are the same on every run.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn symmetric(&mut self) -> f64 {
        2.0 * self.uniform() - 1.0
    }
}

/// A random problem with the banded formulation's shape: `stages` stages of `width`
/// variables, a positive definite Hessian of overlapping stage blocks, an equality between
/// each pair of neighbouring stages, several inequality rows per stage (many active at the
/// optimum: the gradient pushes against them), and step bounds; feasible by construction.
struct Banded {
    hessian: Vec<(usize, usize, f64)>,
    gradient: Vec<f64>,
    rows: Vec<Vec<(usize, f64)>>,
    rhs: Vec<f64>,
    equalities: usize,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl Banded {
    fn new(seed: u64, stages: usize, width: usize) -> Self {
        let mut rng = Rng(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1);
        let n = stages * width;
        let feasible: Vec<f64> = (0..n).map(|_| 0.5 * rng.symmetric()).collect();
        let mut hessian = Vec::new();
        for k in 0..stages.saturating_sub(1) {
            // A rank-two block over stages k and k+1: the sum is positive semidefinite.
            let span = (k * width)..((k + 2) * width);
            for _ in 0..2 {
                let v: Vec<f64> = span.clone().map(|_| rng.symmetric()).collect();
                for (a, i) in span.clone().enumerate() {
                    for (b, j) in span.clone().enumerate() {
                        if i <= j {
                            hessian.push((i, j, v[a] * v[b]));
                        }
                    }
                }
            }
        }
        // Strictly convex: the smallest curvature is 1e-2.
        hessian.extend((0..n).map(|i| (i, i, LEAST_CURVATURE)));
        let gradient: Vec<f64> = (0..n).map(|_| 3.0 * rng.symmetric()).collect();
        let local = |rng: &mut Rng, k: usize| -> Vec<(usize, f64)> {
            let mut row = Vec::new();
            for c in (k * width)..((k + 2).min(stages) * width) {
                if rng.uniform() < 0.7 {
                    row.push((c, rng.symmetric()));
                }
            }
            row
        };
        let mut rows = Vec::new();
        let mut rhs = Vec::new();
        for k in 0..stages.saturating_sub(1) {
            let row = local(&mut rng, k);
            rhs.push(row.iter().map(|&(c, v)| v * feasible[c]).sum());
            rows.push(row);
        }
        let equalities = rows.len();
        for k in 0..stages {
            for _ in 0..4 {
                let row = local(&mut rng, k);
                let at: f64 = row.iter().map(|&(c, v)| v * feasible[c]).sum();
                // Half of them tight at the feasible point, the others with some room.
                let room = if rng.uniform() < 0.5 {
                    0.0
                } else {
                    0.3 * rng.uniform()
                };
                rhs.push(at + room);
                rows.push(row);
            }
        }
        let lower = feasible.iter().map(|x| x - 0.4 - rng.uniform()).collect();
        let upper = feasible.iter().map(|x| x + 0.4 + rng.uniform()).collect();
        Self {
            hessian,
            gradient,
            rows,
            rhs,
            equalities,
            lower,
            upper,
        }
    }

    fn qp(&self) -> SparseQp<'_> {
        SparseQp {
            hessian: &self.hessian,
            gradient: &self.gradient,
            rows: &self.rows,
            rhs: &self.rhs,
            equalities: self.equalities,
            lower: &self.lower,
            upper: &self.upper,
        }
    }
}

#[test]
fn random_banded_problems_meet_their_kkt_conditions_and_clarabels_optimum() {
    for seed in 1..=40 {
        let stages = 5 + (seed as usize * 7) % 60;
        let width = 2 + seed as usize % 3;
        let problem = Banded::new(seed, stages, width);
        let qp = problem.qp();
        let what = format!("seed {seed} ({stages} stages of {width})");
        let sol = qp::solve(&qp, TOL).unwrap_or_else(|e| panic!("{what}: {e:?}"));
        assert_kkt(&qp, &sol, &what);
        let (reference, f_ref) = clarabel(&qp);
        let f = objective(&qp, &sol.x);
        assert!(
            (f - f_ref).abs() <= OBJECTIVE_REL * (1.0 + f_ref.abs()),
            "{what}: objective {f} against Clarabel's {f_ref}"
        );
        // Strong convexity bounds the distance between two near-optimal points by their
        // objectives' excess over the optimum: |x - x*|² <= 2 (f(x) - f*) / curvature.
        let excess = (f - f_ref).abs() + GAP_REL * (1.0 + f_ref.abs());
        let bound = 2.0 * (2.0 * excess / LEAST_CURVATURE).sqrt();
        let distance = sol
            .x
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        assert!(
            distance <= bound,
            "{what}: {distance:e} from Clarabel's solution (bound {bound:e})"
        );
        // Many rows are active: the test is not of an unconstrained minimiser.
        if seed == 1 {
            let active = sol.row_multipliers[qp.equalities..]
                .iter()
                .filter(|&&u| u > 1e-6)
                .count();
            assert!(active >= 3, "{what}: only {active} active rows");
        }
    }
}

#[test]
fn the_same_problem_gives_the_same_bits() {
    let problem = Banded::new(7, 40, 3);
    let a = qp::solve(&problem.qp(), TOL).expect("solves");
    let b = qp::solve(&problem.qp(), TOL).expect("solves");
    assert_eq!(a.x, b.x);
    assert_eq!(a.row_multipliers, b.row_multipliers);
    assert_eq!(a.iterations, b.iterations);
}

/// Checks `sol` as the random problems' solutions are checked: KKT conditions, and the
/// objective against Clarabel's.
fn assert_optimal(qp: &SparseQp, sol: &QpSolution, what: &str) {
    assert_kkt(qp, sol, what);
    let (_, f_ref) = clarabel(qp);
    let f = objective(qp, &sol.x);
    assert!(
        (f - f_ref).abs() <= OBJECTIVE_REL * (1.0 + f_ref.abs()),
        "{what}: objective {f} against Clarabel's {f_ref}"
    );
}

/// The random problems of `random_banded_problems_meet_their_kkt_conditions_and_clarabels_optimum`.
fn random_problems() -> impl Iterator<Item = (String, Banded)> {
    (1..=40).map(|seed| {
        let stages = 5 + (seed as usize * 7) % 60;
        let width = 2 + seed as usize % 3;
        (
            format!("seed {seed} ({stages} stages of {width})"),
            Banded::new(seed, stages, width),
        )
    })
}

#[test]
fn the_solutions_own_active_set_solves_it_in_one_factorisation() {
    let mut degenerate = 0;
    for (what, problem) in random_problems() {
        let qp = problem.qp();
        let cold = qp::solve(&qp, TOL).unwrap_or_else(|e| panic!("{what}: {e:?}"));
        assert!(
            cold.iterations > 0 && cold.predicted_passes == 0 && !cold.predicted,
            "{what}"
        );
        let warm = qp::solve_predicted(&qp, TOL, Some(&cold.active))
            .unwrap_or_else(|e| panic!("{what}: {e:?}"));
        assert_optimal(&qp, &warm, &format!("{what}, predicted"));
        if !independent(&qp, &cold.active) {
            // Dependent active rows (more than the variables, or locally): the multipliers
            // are not unique and the equality-constrained solve's least-squares ones need not
            // be of one sign; the passes or the interior-point method take over.
            degenerate += 1;
            continue;
        }
        assert_eq!(
            (warm.predicted, warm.iterations, warm.predicted_passes),
            (true, 0, 1),
            "{what}: not solved by its own active set"
        );
        // The predicted solution's active set is the one it was given, with its matrix's
        // ordering: solved again in that order (no new AMD ordering), to the same bits.
        assert!(warm.active.ordering.is_some(), "{what}");
        let again = qp::solve_predicted(&qp, TOL, Some(&warm.active)).expect("solves");
        assert_eq!(again.predicted_passes, 1, "{what}");
        assert_eq!(again.x, warm.x, "{what}");
        assert_eq!(again.row_multipliers, warm.row_multipliers, "{what}");
    }
    eprintln!("{degenerate} of 40 degenerate");
    // Measured: 14 of the 40 (the 13 of width 2, and seed 31); the others are the test.
    assert!(degenerate <= 20, "{degenerate} of 40 degenerate");
}

/// Relative singular value below which the active rows count as dependent.
const RANK_REL: f64 = 1e-9;

/// Whether the equalities and the active inequalities of `qp` have independent gradients (the
/// linear independence constraint qualification), by the singular values of their dense
/// matrix.
fn independent(qp: &SparseQp, active: &ActiveSet) -> bool {
    let n = qp.gradient.len();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for (i, row) in qp.rows.iter().enumerate() {
        if i < qp.equalities || active.rows[i] {
            let mut dense = vec![0.0; n];
            for &(c, v) in row {
                dense[c] += v;
            }
            rows.push(dense);
        }
    }
    for j in 0..n {
        if active.lower[j] || active.upper[j] {
            let mut dense = vec![0.0; n];
            dense[j] = 1.0;
            rows.push(dense);
        }
    }
    if rows.len() > n {
        return false;
    }
    let a = nalgebra::DMatrix::from_fn(rows.len(), n, |r, c| rows[r][c]);
    let sv = a.singular_values();
    let largest = sv.max();
    sv.iter().all(|&s| s > RANK_REL * largest)
}

#[test]
fn a_wrong_or_misshapen_guess_still_gives_the_optimum() {
    let mut rng = Rng(0x5eed);
    for (what, problem) in random_problems().step_by(3) {
        let qp = problem.qp();
        let (m, n) = (qp.rows.len(), qp.gradient.len());
        let right = qp::solve(&qp, TOL).expect("solves").active;
        let flipped = |p: f64, rng: &mut Rng, v: &[bool]| -> Vec<bool> {
            v.iter().map(|&b| b ^ (rng.uniform() < p)).collect()
        };
        let every = |active: bool| ActiveSet {
            rows: vec![active; m],
            lower: vec![active; n],
            upper: vec![active; n],
            ordering: None,
        };
        let guesses = [
            ("all active", every(true)),
            ("none active", every(false)),
            (
                "a third flipped",
                ActiveSet {
                    rows: flipped(0.3, &mut rng, &right.rows),
                    lower: flipped(0.3, &mut rng, &right.lower),
                    upper: flipped(0.3, &mut rng, &right.upper),
                    ordering: None,
                },
            ),
            (
                "one row short",
                ActiveSet {
                    rows: right.rows[1..].to_vec(),
                    ..right.clone()
                },
            ),
        ];
        for (how, guess) in &guesses {
            let sol = qp::solve_predicted(&qp, TOL, Some(guess))
                .unwrap_or_else(|e| panic!("{what}, {how}: {e:?}"));
            assert_optimal(&qp, &sol, &format!("{what}, {how}"));
        }
        // A guess of the wrong shape is ignored, not indexed.
        let short = qp::solve_predicted(&qp, TOL, Some(&guesses[3].1)).expect("solves");
        assert_eq!(short.predicted_passes, 0, "{what}");
    }
}

#[test]
fn a_nearby_problems_active_set_solves_it_without_the_interior_point_method() {
    // The SQP's use: the last subproblem's set for the next, whose data moved a little.
    let (mut predicted, mut independent_sets) = (0, 0);
    for (what, problem) in random_problems() {
        let before = qp::solve(&problem.qp(), TOL).expect("solves");
        let mut moved = problem;
        let mut rng = Rng(0xabc);
        for g in &mut moved.gradient {
            *g *= 1.0 + 1e-3 * rng.symmetric();
        }
        let qp = moved.qp();
        let sol = qp::solve_predicted(&qp, TOL, Some(&before.active))
            .unwrap_or_else(|e| panic!("{what}: {e:?}"));
        assert_optimal(&qp, &sol, &format!("{what}, moved"));
        if independent(&qp, &before.active) {
            independent_sets += 1;
            predicted += usize::from(sol.predicted);
        }
    }
    eprintln!("{predicted} of {independent_sets} predicted");
    assert!(
        independent_sets >= 20,
        "{independent_sets} of 40 independent"
    );
    assert_eq!(
        predicted, independent_sets,
        "not every independent set predicted"
    );
}
