//! The generic SQP and the interior-point solver on textbook problems with known solutions
//! (they know nothing of arms).

use armcheck::plan::interior::{self, InteriorSettings};
use armcheck::plan::sqp::{self, Nlp, SqpSettings, SqpStatus};
use nalgebra::{DMatrix, DVector};

/// Agreement with the published solutions, which are given to about 4-6 digits
/// (dimensionless, relative to max(1, |value|)).
const PUBLISHED_TOL: f64 = 1e-4;
/// Agreement with solutions known in closed form (dimensionless).
const EXACT_TOL: f64 = 1e-8;
/// Converged points must satisfy the solver's KKT tolerance (dimensionless).
const KKT_TOL: f64 = 1e-9;

type Scalar = Box<dyn Fn(&[f64]) -> f64>;
type Vector = Box<dyn Fn(&[f64]) -> Vec<f64>>;
type Matrix = Box<dyn Fn(&[f64]) -> Vec<Vec<f64>>>;

/// A small NLP from closures: objective, gradient, constraints (the first `equalities` of them
/// `c(x) = 0`, the rest `c(x) <= 0`) and their Jacobian.
struct Problem {
    n: usize,
    equalities: usize,
    lower: Vec<f64>,
    f: Scalar,
    g: Vector,
    c: Vector,
    jac: Matrix,
}

impl Nlp for Problem {
    fn num_vars(&self) -> usize {
        self.n
    }
    fn lower_bounds(&self) -> Vec<f64> {
        self.lower.clone()
    }
    fn objective(&self, x: &[f64]) -> f64 {
        (self.f)(x)
    }
    fn gradient(&self, x: &[f64]) -> DVector<f64> {
        DVector::from_vec((self.g)(x))
    }
    fn constraints(&self, x: &[f64]) -> Vec<f64> {
        (self.c)(x)
    }
    fn num_equalities(&self) -> usize {
        self.equalities
    }
    fn jacobian(&self, x: &[f64], rows: &[usize]) -> sqp::SparseRows {
        let all = (self.jac)(x);
        rows.iter()
            .map(|&r| all[r].iter().copied().enumerate().collect::<Vec<_>>())
            .collect()
    }
}

fn solve(p: &Problem, x0: &[f64]) -> sqp::SqpReport {
    sqp::solve(p, x0, None, &SqpSettings::default())
}

fn assert_converged(r: &sqp::SqpReport) {
    assert_eq!(r.status, SqpStatus::Converged, "{r:?}");
    assert!(
        r.kkt.stationarity <= KKT_TOL
            && r.kkt.feasibility <= KKT_TOL
            && r.kkt.complementarity <= KKT_TOL,
        "{:?}",
        r.kkt
    );
}

#[test]
fn hock_schittkowski_21() {
    // min 0.01 x1² + x2² - 100 s.t. 10 x1 - x2 >= 10, 2 <= x1 <= 50, -50 <= x2 <= 50.
    // Solution x = (2, 0), f = -99.96.
    let p = Problem {
        n: 2,
        equalities: 0,
        lower: vec![2.0, -50.0],
        f: Box::new(|x| 0.01 * x[0] * x[0] + x[1] * x[1] - 100.0),
        g: Box::new(|x| vec![0.02 * x[0], 2.0 * x[1]]),
        c: Box::new(|x| vec![10.0 - 10.0 * x[0] + x[1], x[0] - 50.0, x[1] - 50.0]),
        jac: Box::new(|_| vec![vec![-10.0, 1.0], vec![1.0, 0.0], vec![0.0, 1.0]]),
    };
    let r = solve(&p, &[-1.0, -1.0]);
    assert_converged(&r);
    assert!((r.objective + 99.96).abs() <= EXACT_TOL * 100.0);
    assert!((r.x[0] - 2.0).abs() <= EXACT_TOL && r.x[1].abs() <= EXACT_TOL);
}

#[test]
fn hock_schittkowski_35() {
    // min 9 - 8x1 - 6x2 - 4x3 + 2x1² + 2x2² + x3² + 2x1x2 + 2x1x3 s.t. x1 + x2 + 2x3 <= 3, x >= 0.
    // Solution x = (4/3, 7/9, 4/9), f = 1/9.
    let p = Problem {
        n: 3,
        equalities: 0,
        lower: vec![0.0; 3],
        f: Box::new(|x| {
            9.0 - 8.0 * x[0] - 6.0 * x[1] - 4.0 * x[2]
                + 2.0 * x[0] * x[0]
                + 2.0 * x[1] * x[1]
                + x[2] * x[2]
                + 2.0 * x[0] * x[1]
                + 2.0 * x[0] * x[2]
        }),
        g: Box::new(|x| {
            vec![
                -8.0 + 4.0 * x[0] + 2.0 * x[1] + 2.0 * x[2],
                -6.0 + 4.0 * x[1] + 2.0 * x[0],
                -4.0 + 2.0 * x[2] + 2.0 * x[0],
            ]
        }),
        c: Box::new(|x| vec![x[0] + x[1] + 2.0 * x[2] - 3.0]),
        jac: Box::new(|_| vec![vec![1.0, 1.0, 2.0]]),
    };
    let r = solve(&p, &[0.5, 0.5, 0.5]);
    assert_converged(&r);
    let x = [4.0 / 3.0, 7.0 / 9.0, 4.0 / 9.0];
    for k in 0..3 {
        assert!((r.x[k] - x[k]).abs() <= EXACT_TOL, "x{k} = {}", r.x[k]);
    }
    assert!((r.objective - 1.0 / 9.0).abs() <= EXACT_TOL);
}

/// min 100 (x2 - x1²)² + (1 - x1)² s.t. x1² + x2² <= 1: x ≈ (0.7864, 0.6177), f ≈ 0.04567.
fn rosenbrock_on_disk() -> Problem {
    Problem {
        n: 2,
        equalities: 0,
        lower: vec![f64::NEG_INFINITY; 2],
        f: Box::new(|x| 100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0_f64 - x[0]).powi(2)),
        g: Box::new(|x| {
            vec![
                -400.0 * x[0] * (x[1] - x[0] * x[0]) - 2.0 * (1.0 - x[0]),
                200.0 * (x[1] - x[0] * x[0]),
            ]
        }),
        c: Box::new(|x| vec![x[0] * x[0] + x[1] * x[1] - 1.0]),
        jac: Box::new(|x| vec![vec![2.0 * x[0], 2.0 * x[1]]]),
    }
}

#[test]
fn rosenbrock_on_the_unit_disk() {
    let p = rosenbrock_on_disk();
    let r = solve(&p, &[-0.5, 0.5]);
    assert_converged(&r);
    assert!(
        (r.x[0] - 0.7864).abs() <= PUBLISHED_TOL && (r.x[1] - 0.6177).abs() <= PUBLISHED_TOL,
        "{:?}",
        r.x
    );
    assert!((r.objective - 0.04567).abs() <= PUBLISHED_TOL);
}

#[test]
fn minimum_time_toy_with_linear_objective() {
    // min h1 + h2 s.t. 1/h1² + 1/h2² <= 1 (a "torque" limit on two intervals), h >= 0.1:
    // by symmetry h = √2 each, T = 2√2; the multiplier of the constraint is √2/... > 0.
    let p = Problem {
        n: 2,
        equalities: 0,
        lower: vec![0.1; 2],
        f: Box::new(|x| x[0] + x[1]),
        g: Box::new(|_| vec![1.0, 1.0]),
        c: Box::new(|x| vec![1.0 / (x[0] * x[0]) + 1.0 / (x[1] * x[1]) - 1.0]),
        jac: Box::new(|x| vec![vec![-2.0 / x[0].powi(3), -2.0 / x[1].powi(3)]]),
    };
    let r = solve(&p, &[5.0, 3.0]);
    assert_converged(&r);
    let s = 2f64.sqrt();
    assert!(
        (r.x[0] - s).abs() <= EXACT_TOL && (r.x[1] - s).abs() <= EXACT_TOL,
        "{:?}",
        r.x
    );
    assert!(r.multipliers[0] > 0.0);
}

#[test]
fn inconsistent_constraints_are_reported_infeasible() {
    // x1 + x2 <= -1 with x >= 0 has no solution.
    let p = Problem {
        n: 2,
        equalities: 0,
        lower: vec![0.0; 2],
        f: Box::new(|x| x[0] + x[1]),
        g: Box::new(|_| vec![1.0, 1.0]),
        c: Box::new(|x| vec![x[0] + x[1] + 1.0]),
        jac: Box::new(|_| vec![vec![1.0, 1.0]]),
    };
    let r = solve(&p, &[1.0, 1.0]);
    assert_eq!(r.status, SqpStatus::Infeasible, "{r:?}");
}

#[test]
fn iteration_limit_is_an_outcome() {
    let p = rosenbrock_on_disk();
    let settings = SqpSettings {
        max_iterations: 2,
        ..SqpSettings::default()
    };
    let r = sqp::solve(&p, &[-0.5, 0.5], None, &settings);
    assert_eq!(r.status, SqpStatus::MaxIterations);
}

#[test]
fn hock_schittkowski_6_equality() {
    // min (1 - x1)² s.t. 10 (x2 - x1²) = 0, from (-1.2, 1). Solution (1, 1), f = 0.
    let p = Problem {
        n: 2,
        equalities: 1,
        lower: vec![f64::NEG_INFINITY; 2],
        f: Box::new(|x| (1.0_f64 - x[0]).powi(2)),
        g: Box::new(|x| vec![-2.0 * (1.0 - x[0]), 0.0]),
        c: Box::new(|x| vec![10.0 * (x[1] - x[0] * x[0])]),
        jac: Box::new(|x| vec![vec![-20.0 * x[0], 10.0]]),
    };
    let r = solve(&p, &[-1.2, 1.0]);
    assert_converged(&r);
    assert!(r.objective.abs() <= EXACT_TOL, "{r:?}");
    assert!(
        (r.x[0] - 1.0).abs() <= 1e-4 && (r.x[1] - 1.0).abs() <= 1e-4,
        "{:?}",
        r.x
    );
}

#[test]
fn hock_schittkowski_7_equality_with_a_negative_multiplier() {
    // min ln(1 + x1²) - x2 s.t. (1 + x1²)² + x2² - 4 = 0, from (2, 2).
    // Solution (0, √3), f = -√3; the multiplier is 1 / (2√3) with c written as above.
    let p = Problem {
        n: 2,
        equalities: 1,
        lower: vec![f64::NEG_INFINITY; 2],
        f: Box::new(|x| (1.0_f64 + x[0] * x[0]).ln() - x[1]),
        g: Box::new(|x| vec![2.0 * x[0] / (1.0 + x[0] * x[0]), -1.0]),
        c: Box::new(|x| vec![(1.0_f64 + x[0] * x[0]).powi(2) + x[1] * x[1] - 4.0]),
        jac: Box::new(|x| vec![vec![4.0 * x[0] * (1.0 + x[0] * x[0]), 2.0 * x[1]]]),
    };
    let r = solve(&p, &[2.0, 2.0]);
    assert_converged(&r);
    let root3 = 3.0_f64.sqrt();
    assert!((r.objective + root3).abs() <= EXACT_TOL, "{r:?}");
    assert!(
        r.x[0].abs() <= 1e-6 && (r.x[1] - root3).abs() <= 1e-6,
        "{:?}",
        r.x
    );
    assert!(
        (r.multipliers[0] - 1.0 / (2.0 * root3)).abs() <= 1e-6,
        "{:?}",
        r.multipliers
    );
    // The same constraint with its sign flipped: the multiplier flips too (equalities have
    // multipliers of either sign).
    let q = Problem {
        c: Box::new(|x| vec![4.0 - (1.0_f64 + x[0] * x[0]).powi(2) - x[1] * x[1]]),
        jac: Box::new(|x| vec![vec![-4.0 * x[0] * (1.0 + x[0] * x[0]), -2.0 * x[1]]]),
        ..p
    };
    let r = solve(&q, &[2.0, 2.0]);
    assert_converged(&r);
    assert!(
        (r.multipliers[0] + 1.0 / (2.0 * root3)).abs() <= 1e-6,
        "{:?}",
        r.multipliers
    );
}

#[test]
fn hock_schittkowski_28_linear_equality() {
    // min (x1 + x2)² + (x2 + x3)² s.t. x1 + 2 x2 + 3 x3 - 1 = 0, from (-4, 1, 1).
    // Solution (0.5, -0.5, 0.5), f = 0.
    let p = Problem {
        n: 3,
        equalities: 1,
        lower: vec![f64::NEG_INFINITY; 3],
        f: Box::new(|x| (x[0] + x[1]).powi(2) + (x[1] + x[2]).powi(2)),
        g: Box::new(|x| {
            let (a, b) = (x[0] + x[1], x[1] + x[2]);
            vec![2.0 * a, 2.0 * (a + b), 2.0 * b]
        }),
        c: Box::new(|x| vec![x[0] + 2.0 * x[1] + 3.0 * x[2] - 1.0]),
        jac: Box::new(|_| vec![vec![1.0, 2.0, 3.0]]),
    };
    let r = solve(&p, &[-4.0, 1.0, 1.0]);
    assert_converged(&r);
    assert!(r.objective.abs() <= EXACT_TOL, "{r:?}");
    for (x, want) in r.x.iter().zip([0.5, -0.5, 0.5]) {
        assert!((x - want).abs() <= 1e-6, "{:?}", r.x);
    }
}

/// The published solution of HS71: x = (1, 4.7429994, 3.8211503, 1.3794082), f = 17.0140173.
fn assert_hs71_solution(r: &sqp::SqpReport) {
    assert_converged(r);
    assert!(
        (r.objective - 17.014_017_3).abs() <= PUBLISHED_TOL * 17.0,
        "{r:?}"
    );
    for (x, want) in r.x.iter().zip([1.0, 4.742_999_4, 3.821_150_3, 1.379_408_2]) {
        assert!((x - want).abs() <= PUBLISHED_TOL * 5.0, "{:?}", r.x);
    }
}

/// Hock-Schittkowski 71 (see `hock_schittkowski_71_equality_inequality_and_bounds`).
fn hs71() -> Problem {
    Problem {
        n: 4,
        equalities: 1,
        lower: vec![1.0; 4],
        f: Box::new(|x| x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2]),
        g: Box::new(|x| {
            let s = x[0] + x[1] + x[2];
            vec![
                x[3] * s + x[0] * x[3],
                x[0] * x[3],
                x[0] * x[3] + 1.0,
                x[0] * s,
            ]
        }),
        c: Box::new(|x| {
            vec![
                (x.iter().map(|v| v * v).sum::<f64>() - 40.0) / 40.0,
                (25.0 - x[0] * x[1] * x[2] * x[3]) / 25.0,
                x[0] - 5.0,
                x[1] - 5.0,
                x[2] - 5.0,
                x[3] - 5.0,
            ]
        }),
        jac: Box::new(|x| {
            let mut rows = vec![
                x.iter().map(|v| 2.0 * v / 40.0).collect::<Vec<f64>>(),
                vec![
                    -x[1] * x[2] * x[3] / 25.0,
                    -x[0] * x[2] * x[3] / 25.0,
                    -x[0] * x[1] * x[3] / 25.0,
                    -x[0] * x[1] * x[2] / 25.0,
                ],
            ];
            for i in 0..4 {
                let mut e = vec![0.0; 4];
                e[i] = 1.0;
                rows.push(e);
            }
            rows
        }),
    }
}

#[test]
fn hock_schittkowski_71_equality_inequality_and_bounds() {
    // min x1 x4 (x1 + x2 + x3) + x3 s.t. x1 x2 x3 x4 >= 25, x1² + x2² + x3² + x4² = 40,
    // 1 <= x <= 5, from (1, 5, 5, 1). Published solution (1, 4.7429994, 3.8211503,
    // 1.3794082), f = 17.0140173.
    let p = hs71();
    let r = solve(&p, &[1.0, 5.0, 5.0, 1.0]);
    assert_hs71_solution(&r);
}

#[test]
fn inconsistent_equalities_are_infeasible_not_converged() {
    // x1 = 1 and x1 = 2 cannot both hold.
    let p = Problem {
        n: 1,
        equalities: 2,
        lower: vec![f64::NEG_INFINITY],
        f: Box::new(|x| x[0] * x[0]),
        g: Box::new(|x| vec![2.0 * x[0]]),
        c: Box::new(|x| vec![x[0] - 1.0, x[0] - 2.0]),
        jac: Box::new(|_| vec![vec![1.0], vec![1.0]]),
    };
    let r = solve(&p, &[0.0]);
    assert_eq!(r.status, SqpStatus::Infeasible, "{r:?}");
}

#[test]
fn dependent_active_constraints_converge() {
    // The second-order correction's Gram matrix is singular there and only its pseudo-inverse
    // serves.
    assert_dependent_disk_solved(|x0| solve(&dependent_disk(), x0));
}

/// min x + y on the disk x² + y² <= 2, stated three times (twice the same, once doubled): the
/// active rows are linearly dependent (no LICQ, the multipliers not unique).
fn dependent_disk() -> Problem {
    let disk = |x: &[f64]| x[0] * x[0] + x[1] * x[1] - 2.0;
    Problem {
        n: 2,
        equalities: 0,
        lower: vec![f64::NEG_INFINITY; 2],
        f: Box::new(|x| x[0] + x[1]),
        g: Box::new(|_| vec![1.0, 1.0]),
        c: Box::new(move |x| vec![disk(x), disk(x), 2.0 * disk(x)]),
        jac: Box::new(|x| {
            let row = vec![2.0 * x[0], 2.0 * x[1]];
            vec![
                row.clone(),
                row.clone(),
                row.iter().map(|v| 2.0 * v).collect(),
            ]
        }),
    }
}

/// The solution of [`dependent_disk`] from three starts: (-1, -1), T = -2, with the three
/// multipliers summing (weighted) to 1/2.
fn assert_dependent_disk_solved(solve: impl Fn(&[f64]) -> sqp::SqpReport) {
    for x0 in [[0.3, -1.6], [-1.4, 0.2], [1.0, 1.0]] {
        let r = solve(&x0);
        assert_converged(&r);
        assert!(
            (r.x[0] + 1.0).abs() <= EXACT_TOL && (r.x[1] + 1.0).abs() <= EXACT_TOL,
            "from {x0:?}: {:?}",
            r.x
        );
        let weighted = r.multipliers[0] + r.multipliers[1] + 2.0 * r.multipliers[2];
        assert!((weighted - 0.5).abs() <= EXACT_TOL, "{:?}", r.multipliers);
    }
}

type Hessian = Box<dyn Fn(&[f64], &[f64]) -> Vec<Vec<f64>>>;

/// A problem with its exact Lagrangian Hessian `∇²f + Σ λ_i ∇²c_i` (dense, given as one block):
/// the solver's exact-Hessian mode.
struct Exact {
    p: Problem,
    hess: Hessian,
}

impl Nlp for Exact {
    fn num_vars(&self) -> usize {
        self.p.num_vars()
    }
    fn lower_bounds(&self) -> Vec<f64> {
        self.p.lower_bounds()
    }
    fn objective(&self, x: &[f64]) -> f64 {
        self.p.objective(x)
    }
    fn gradient(&self, x: &[f64]) -> DVector<f64> {
        self.p.gradient(x)
    }
    fn constraints(&self, x: &[f64]) -> Vec<f64> {
        self.p.constraints(x)
    }
    fn num_equalities(&self) -> usize {
        self.p.num_equalities()
    }
    fn jacobian(&self, x: &[f64], rows: &[usize]) -> sqp::SparseRows {
        self.p.jacobian(x, rows)
    }
    fn lagrangian_hessian(&self, x: &[f64], lambda: &[f64]) -> Option<Vec<sqp::HessianBlock>> {
        let h = (self.hess)(x, lambda);
        let n = self.p.n;
        Some(vec![sqp::HessianBlock {
            vars: (0..n).collect(),
            values: DMatrix::from_fn(n, n, |r, c| h[r][c]),
        }])
    }
}

fn exact_rosenbrock_on_disk() -> Exact {
    Exact {
        p: rosenbrock_on_disk(),
        hess: Box::new(|x, l| {
            vec![
                vec![
                    1200.0 * x[0] * x[0] - 400.0 * x[1] + 2.0 + 2.0 * l[0],
                    -400.0 * x[0],
                ],
                vec![-400.0 * x[0], 200.0 + 2.0 * l[0]],
            ]
        }),
    }
}

#[test]
fn exact_hessian_mode_converges_where_the_objective_is_not_convex() {
    // From (-0.5, 0.5) the objective's Hessian is indefinite (1200 x1² - 400 x2 + 2 < 0 near
    // there): the curvature test falls back to the projected model until the exact one serves.
    let p = exact_rosenbrock_on_disk();
    for convexify in [
        sqp::Convexify::Curvature,
        sqp::Convexify::Project,
        sqp::Convexify::Mirror,
    ] {
        let settings = SqpSettings {
            convexify,
            ..SqpSettings::default()
        };
        let r = sqp::solve(&p, &[-0.5, 0.5], None, &settings);
        assert_converged(&r);
        assert!(r.hessian.is_none(), "no BFGS model in the exact mode");
        assert!(
            (r.x[0] - 0.7864).abs() <= PUBLISHED_TOL && (r.x[1] - 0.6177).abs() <= PUBLISHED_TOL,
            "{convexify:?}: {:?}",
            r.x
        );
    }
}

#[test]
fn exact_hessian_mode_is_newton_near_a_solution() {
    // Near the solution the exact model passes the curvature test and the steps are Newton's:
    // from a point 1e-2 away, the KKT tolerance (1e-9) within a handful of iterations, where the
    // BFGS model, starting from a scaled identity, needs more.
    let p = exact_rosenbrock_on_disk();
    let x0 = [0.78, 0.61];
    let exact = sqp::solve(&p, &x0, None, &SqpSettings::default());
    let bfgs = sqp::solve(&p.p, &x0, None, &SqpSettings::default());
    assert_converged(&exact);
    assert_converged(&bfgs);
    assert!(
        exact.iterations <= NEWTON_ITERATIONS && exact.iterations < bfgs.iterations,
        "exact {} vs BFGS {} iterations",
        exact.iterations,
        bfgs.iterations
    );
}

/// Iterations the exact-Hessian SQP may take from 1e-2 off a regular solution.
const NEWTON_ITERATIONS: usize = 6;

/// The problem of `hock_schittkowski_71_equality_inequality_and_bounds`, exact Hessian: f's
/// and the two nonlinear constraints' (scaled as there), the bounds' rows are linear.
fn exact_hs71() -> Exact {
    Exact {
        p: hs71(),
        hess: Box::new(|x, l| {
            let mut h = vec![vec![0.0; 4]; 4];
            // f = x1 x4 (x1 + x2 + x3) + x3.
            h[0][0] = 2.0 * x[3];
            h[0][1] = x[3];
            h[0][2] = x[3];
            h[0][3] = 2.0 * x[0] + x[1] + x[2];
            h[1][3] = x[0];
            h[2][3] = x[0];
            for r in 0..4 {
                for c in 0..r {
                    h[r][c] = h[c][r];
                }
            }
            for (i, row) in h.iter_mut().enumerate() {
                row[i] += l[0] * 2.0 / 40.0;
                for (j, v) in row.iter_mut().enumerate() {
                    if i != j {
                        let others: f64 =
                            (0..4).filter(|&k| k != i && k != j).map(|k| x[k]).product();
                        *v -= l[1] * others / 25.0;
                    }
                }
            }
            h
        }),
    }
}

#[test]
fn exact_hessian_mode_on_hock_schittkowski_71() {
    let p = exact_hs71();
    let r = solve_exact(&p, &[1.0, 5.0, 5.0, 1.0]);
    assert_hs71_solution(&r);
}

fn solve_exact(p: &Exact, x0: &[f64]) -> sqp::SqpReport {
    sqp::solve(p, x0, None, &SqpSettings::default())
}

fn solve_interior(p: &impl Nlp, x0: &[f64]) -> sqp::SqpReport {
    interior::solve(p, x0, None, &InteriorSettings::default())
}

#[test]
fn interior_point_on_rosenbrock_on_the_disk() {
    // A non-convex objective (the inertia correction's case) from (-0.5, 0.5).
    let r = solve_interior(&exact_rosenbrock_on_disk(), &[-0.5, 0.5]);
    assert_converged(&r);
    assert!(
        (r.x[0] - 0.7864).abs() <= PUBLISHED_TOL && (r.x[1] - 0.6177).abs() <= PUBLISHED_TOL,
        "{:?}",
        r.x
    );
    assert!(r.multipliers[0] > 0.0);
}

#[test]
fn interior_point_on_hock_schittkowski_71() {
    // An equality, a nonlinear inequality, linear rows for the upper bounds and lower bounds
    // on every variable, from a point on the upper bounds.
    assert_hs71_solution(&solve_interior(&exact_hs71(), &[1.0, 5.0, 5.0, 1.0]));
}

#[test]
fn interior_point_continues_a_loose_solve_where_it_stopped() {
    // HS71 to a loose tolerance, then to the default one: continued from the loose solve's
    // last iterate (its slacks, multipliers and barrier), and, for comparison, started warm
    // from its point and multipliers alone.
    let p = exact_hs71();
    let x0 = [1.0, 5.0, 5.0, 1.0];
    let tight = InteriorSettings::default();
    let loose = InteriorSettings {
        feasibility_tol: 1e-5,
        kkt_tol: 1e-5,
        ..tight.clone()
    };
    let mut ordering = interior::KktOrdering::default();
    let (first, state) = interior::solve_continuing(&p, &x0, None, None, &loose, &mut ordering);
    assert_eq!(first.status, SqpStatus::Converged);
    let state = state.expect("a converged solve leaves its iterate");
    let (continued, again) = interior::solve_continuing(
        &p,
        &first.x,
        Some(&first.multipliers),
        Some(&state),
        &tight,
        &mut ordering,
    );
    assert_hs71_solution(&continued);
    assert!(again.is_some());
    let warm = interior::solve(
        &p,
        &first.x,
        Some(&first.multipliers),
        &InteriorSettings {
            initial_barrier: 1e-2,
            ..tight.clone()
        },
    );
    assert_hs71_solution(&warm);
    assert!(
        continued.iterations < warm.iterations,
        "continued {} iterations, warm {}",
        continued.iterations,
        warm.iterations
    );
    // Another problem's iterate (of other sizes) is ignored: the solve goes as without one.
    let (_, other) = interior::solve_continuing(
        &exact_rosenbrock_on_disk(),
        &[-0.5, 0.5],
        None,
        None,
        &loose,
        &mut interior::KktOrdering::default(),
    );
    let (ignoring, _) = interior::solve_continuing(
        &p,
        &x0,
        None,
        other.as_ref(),
        &tight,
        &mut interior::KktOrdering::default(),
    );
    let plain = solve_interior(&p, &x0);
    assert_eq!(ignoring.iterations, plain.iterations);
    assert_eq!(ignoring.x, plain.x);
}

#[test]
fn interior_point_on_the_minimum_time_toy() {
    // `minimum_time_toy_with_linear_objective` with its Hessian: λ diag(6/h1⁴, 6/h2⁴).
    let p = Exact {
        p: Problem {
            n: 2,
            equalities: 0,
            lower: vec![0.1; 2],
            f: Box::new(|x| x[0] + x[1]),
            g: Box::new(|_| vec![1.0, 1.0]),
            c: Box::new(|x| vec![1.0 / (x[0] * x[0]) + 1.0 / (x[1] * x[1]) - 1.0]),
            jac: Box::new(|x| vec![vec![-2.0 / x[0].powi(3), -2.0 / x[1].powi(3)]]),
        },
        hess: Box::new(|x, l| {
            vec![
                vec![6.0 * l[0] / x[0].powi(4), 0.0],
                vec![0.0, 6.0 * l[0] / x[1].powi(4)],
            ]
        }),
    };
    let r = solve_interior(&p, &[5.0, 3.0]);
    assert_converged(&r);
    let s = 2f64.sqrt();
    assert!(
        (r.x[0] - s).abs() <= EXACT_TOL && (r.x[1] - s).abs() <= EXACT_TOL,
        "{:?}",
        r.x
    );
}

#[test]
fn interior_point_on_dependent_active_constraints() {
    // `dependent_active_constraints_converge` with its Hessian (Σ λ_i w_i 2I, w = 1, 1, 2):
    // the active rows are dependent, which a barrier method handles without an active set.
    let p = Exact {
        p: dependent_disk(),
        hess: Box::new(|_, l| {
            let d = 2.0 * (l[0] + l[1] + 2.0 * l[2]);
            vec![vec![d, 0.0], vec![0.0, d]]
        }),
    };
    assert_dependent_disk_solved(|x0| solve_interior(&p, x0));
}

/// Wächter & Biegler's example (2000, "Failure of global convergence for a class of interior
/// point methods for nonlinear programming"): min x1 s.t. x1² - x2 + a = 0, x1 - x3 - b = 0,
/// x2, x3 >= 0. From x1 < 0 the Newton steps, which satisfy the linearised equalities, are cut
/// short by the fraction-to-boundary rule until a line search without a restoration phase
/// stops at a point neither feasible nor stationary.
fn wachter_biegler(a: f64, b: f64) -> Exact {
    Exact {
        p: Problem {
            n: 3,
            equalities: 2,
            lower: vec![f64::NEG_INFINITY, 0.0, 0.0],
            f: Box::new(|x| x[0]),
            g: Box::new(|_| vec![1.0, 0.0, 0.0]),
            c: Box::new(move |x| vec![x[0] * x[0] - x[1] + a, x[0] - x[2] - b]),
            jac: Box::new(|x| vec![vec![2.0 * x[0], -1.0, 0.0], vec![1.0, 0.0, -1.0]]),
        },
        hess: Box::new(|_, l| {
            let mut h = vec![vec![0.0; 3]; 3];
            h[0][0] = 2.0 * l[0];
            h
        }),
    }
}

#[test]
fn interior_point_restores_feasibility_on_the_wachter_biegler_example() {
    // a = 0, b = 1 from (-2, 1, 1): IPOPT 3.14 (CasADi) enters its restoration phase at
    // iteration 15 and converges at 25. This solver, before it had one, stopped at its line
    // search's failure (`Stalled`). The solution is x = (1, 1, 0): x1 = 1 is the least with
    // x3 = x1 - 1 >= 0; stationarity in x1 (1 + 2 x1 λ1 + λ2 = 0) with x2 off its bound
    // (λ1 = 0) gives λ2 = -1.
    let r = solve_interior(&wachter_biegler(0.0, 1.0), &[-2.0, 1.0, 1.0]);
    assert_converged(&r);
    let expected = [1.0, 1.0, 0.0];
    assert!(
        r.x.iter()
            .zip(expected)
            .all(|(a, b)| (a - b).abs() <= EXACT_TOL),
        "{:?}",
        r.x
    );
    assert!(
        r.multipliers[0].abs() <= EXACT_TOL && (r.multipliers[1] + 1.0).abs() <= EXACT_TOL,
        "{:?}",
        r.multipliers
    );
}

#[test]
fn interior_point_stops_at_a_local_minimum_of_infeasibility() {
    // a = -1, b = 1/2 from (-2, 1, 1), the example as published: the ℓ1 infeasibility
    // |x1² - x2 - 1| + |x1 - x3 - 1/2| has a local minimum 3/2 at (-1, 0, 0) (for -1 < x1 < -1/2
    // it rises: the feasible side x1 >= 1 lies beyond a ridge), where IPOPT 3.14 ends too
    // ("Converged to a point of local infeasibility", 16 iterations). So does this solver's
    // restoration phase; the solve then says it stalled (at the point where its line search
    // failed, x1 about -0.95), with a finite point, well within its iteration limit, rather
    // than restoring again and again.
    let r = solve_interior(&wachter_biegler(-1.0, 0.5), &[-2.0, 1.0, 1.0]);
    assert_eq!(r.status, SqpStatus::Stalled, "{r:?}");
    assert!(r.x.iter().all(|v| v.is_finite()), "{r:?}");
    assert!(r.x[0] < 0.0, "{r:?}");
    assert!(r.iterations <= 50, "{r:?}");
}

#[test]
fn interior_point_reports_what_it_cannot_solve() {
    // Inconsistent constraints (x1 + x2 <= -1 with x >= 0): not converged, no panic, finite.
    let inconsistent = Exact {
        p: Problem {
            n: 2,
            equalities: 0,
            lower: vec![0.0; 2],
            f: Box::new(|x| x[0] + x[1]),
            g: Box::new(|_| vec![1.0, 1.0]),
            c: Box::new(|x| vec![x[0] + x[1] + 1.0]),
            jac: Box::new(|_| vec![vec![1.0, 1.0]]),
        },
        hess: Box::new(|_, _| vec![vec![0.0; 2]; 2]),
    };
    let r = solve_interior(&inconsistent, &[1.0, 1.0]);
    assert_ne!(r.status, SqpStatus::Converged, "{r:?}");
    assert!(r.x.iter().all(|v| v.is_finite()), "{r:?}");
    // No exact Hessian: the solver needs one, and says so by stopping at once.
    let r = solve_interior(&rosenbrock_on_disk(), &[-0.5, 0.5]);
    assert_eq!((r.status, r.iterations), (SqpStatus::Stalled, 0), "{r:?}");
    // Constraints not finite at the start: stopped at once, not iterated on NaN.
    let nan = Exact {
        p: Problem {
            n: 1,
            equalities: 0,
            lower: vec![f64::NEG_INFINITY],
            f: Box::new(|x| x[0]),
            g: Box::new(|_| vec![1.0]),
            c: Box::new(|x| vec![x[0].sqrt() - 1.0]),
            jac: Box::new(|x| vec![vec![0.5 / x[0].sqrt()]]),
        },
        hess: Box::new(|_, _| vec![vec![0.0]]),
    };
    let r = solve_interior(&nan, &[-1.0]);
    assert_ne!(r.status, SqpStatus::Converged, "{r:?}");
}

/// Three functions of the variables: values, gradients, Hessians.
type Quadratic = ([f64; 3], [Vec<f64>; 3], [DMatrix<f64>; 3]);
/// The polynomial's coefficients as [`Quadratic`] functions of the variables.
type PolynomialOf = Box<dyn Fn(&[f64]) -> Quadratic>;

/// A polynomial `v(s) = a + b s + c s²` bounded by `v <= 1` on `[0, 1]` as one row with a cone
/// ([`Nlp::cone`]): `1 - v` has Bernstein coefficients `(1 - a, 1 - a - b/2, 1 - a - b - c)`. The
/// coefficients `(a, b, c)` are functions of the variables given with their gradients and
/// Hessians; the objective is linear or quadratic.
struct Peak {
    n: usize,
    /// Objective: its value, gradient and (constant) Hessian.
    f: Scalar,
    g: Vector,
    f_hessian: DMatrix<f64>,
    /// `(a, b, c)` of the polynomial, their gradients, and the Hessians of each.
    poly: PolynomialOf,
}

impl Peak {
    /// The Bernstein coefficients of `1 - v` and their gradients and Hessians (a linear map of
    /// the polynomial's: `c0 = 1 - a`, `c1 = 1 - a - b/2`, `c2 = 1 - a - b - c`).
    fn coefficients(&self, x: &[f64]) -> Quadratic {
        let ([a, b, c], [ga, gb, gc], [ha, hb, hc]) = (self.poly)(x);
        let map = [[1.0, 0.0, 0.0], [1.0, 0.5, 0.0], [1.0, 1.0, 1.0]];
        let values = std::array::from_fn(|j| 1.0 - (map[j][0] * a + map[j][1] * b + map[j][2] * c));
        let grads = std::array::from_fn(|j| {
            (0..self.n)
                .map(|i| -(map[j][0] * ga[i] + map[j][1] * gb[i] + map[j][2] * gc[i]))
                .collect()
        });
        let hessians =
            std::array::from_fn(|j| -(&ha * map[j][0] + &hb * map[j][1] + &hc * map[j][2]));
        (values, grads, hessians)
    }
}

impl Nlp for Peak {
    fn num_vars(&self) -> usize {
        self.n
    }
    fn lower_bounds(&self) -> Vec<f64> {
        vec![f64::NEG_INFINITY; self.n]
    }
    fn objective(&self, x: &[f64]) -> f64 {
        (self.f)(x)
    }
    fn gradient(&self, x: &[f64]) -> DVector<f64> {
        DVector::from_vec((self.g)(x))
    }
    fn constraints(&self, x: &[f64]) -> Vec<f64> {
        vec![-sqp::bernstein_min(self.coefficients(x).0)]
    }
    fn jacobian(&self, x: &[f64], rows: &[usize]) -> sqp::SparseRows {
        // The row's own gradient is not needed where its cone stands for it; a finite one.
        rows.iter()
            .map(|_| (0..self.n).map(|i| (i, 0.0 * x[i])).collect::<Vec<_>>())
            .collect()
    }
    fn lagrangian_hessian(&self, _x: &[f64], _m: &[f64]) -> Option<Vec<sqp::HessianBlock>> {
        Some(vec![sqp::HessianBlock {
            vars: (0..self.n).collect(),
            values: self.f_hessian.clone(),
        }])
    }
    fn cone(&self, x: &[f64], _row: usize) -> Option<sqp::Cone> {
        let (values, grads, _) = self.coefficients(x);
        Some(sqp::Cone {
            values,
            gradients: grads.map(|g| g.into_iter().enumerate().collect()),
        })
    }
    fn cone_hessian(&self, x: &[f64], _row: usize, w: [f64; 3]) -> Option<sqp::HessianBlock> {
        let (_, _, h) = self.coefficients(x);
        Some(sqp::HessianBlock {
            vars: (0..self.n).collect(),
            values: &h[0] * w[0] + &h[1] * w[1] + &h[2] * w[2],
        })
    }
}

#[test]
fn bernstein_minimum_matches_dense_sampling() {
    // The exact least value of a quadratic on [0, 1] against 10^5 samples (dimensionless).
    const SAMPLING_TOL: f64 = 1e-9;
    for c in [
        [1.0, -1.0, 1.0],
        [0.25, -0.5, 2.0],
        [0.0, 0.0, 0.0],
        [1.0, 2.0, -1.0],
        [-1.0, 0.3, 0.5],
        [0.1, -0.2, 0.0],
    ] {
        let sampled = (0..=100_000)
            .map(|k| {
                let s = k as f64 / 100_000.0;
                c[0] * (1.0 - s).powi(2) + 2.0 * c[1] * s * (1.0 - s) + c[2] * s * s
            })
            .fold(f64::INFINITY, f64::min);
        assert!(
            (sqp::bernstein_min(c) - sampled).abs() < SAMPLING_TOL,
            "{c:?}: {} vs {sampled}",
            sqp::bernstein_min(c)
        );
    }
}

#[test]
fn cone_row_with_an_interior_peak() {
    // Maximise a + b/2 subject to a + b s - s² <= 1 on [0, 1]: the peak a + b²/4 <= 1 is at
    // s = b/2; Lagrange: 1 = λ, 1/2 = λ b/2, so (a, b) = (3/4, 1), objective -5/4.
    let p = Peak {
        n: 2,
        f: Box::new(|x| -(x[0] + 0.5 * x[1])),
        g: Box::new(|_| vec![-1.0, -0.5]),
        f_hessian: DMatrix::zeros(2, 2),
        poly: Box::new(|x| {
            let z = DMatrix::zeros(2, 2);
            (
                [x[0], x[1], -1.0],
                [vec![1.0, 0.0], vec![0.0, 1.0], vec![0.0, 0.0]],
                [z.clone(), z.clone(), z],
            )
        }),
    };
    assert_interior_peak_solved(&solve_exact_peak(&p, &[0.0, 0.0]));
}

#[test]
fn cone_row_with_nonlinear_coefficients() {
    // As above with b = y² and objective -(a + y²/2): a = 1 - y⁴/4 on the boundary, so
    // -(1 - y⁴/4 + y²/2) is least at y = 1, (a, y) = (3/4, 1). Exercises the cone's Hessian.
    let p = Peak {
        n: 2,
        f: Box::new(|x| -(x[0] + 0.5 * x[1] * x[1])),
        g: Box::new(|x| vec![-1.0, -x[1]]),
        f_hessian: DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, -1.0]),
        poly: Box::new(|x| {
            let z = DMatrix::zeros(2, 2);
            (
                [x[0], x[1] * x[1], -1.0],
                [vec![1.0, 0.0], vec![0.0, 2.0 * x[1]], vec![0.0, 0.0]],
                [
                    z.clone(),
                    DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 2.0]),
                    z,
                ],
            )
        }),
    };
    assert_interior_peak_solved(&solve_exact_peak(&p, &[0.5, 0.5]));
}

/// Both interior-peak problems' optimum is (3/4, 1).
fn assert_interior_peak_solved(r: &sqp::SqpReport) {
    assert_converged(r);
    assert!(
        (r.x[0] - 0.75).abs() < CONE_SOLUTION_TOL && (r.x[1] - 1.0).abs() < CONE_SOLUTION_TOL,
        "{:?} {:?}",
        r.x,
        r.kkt
    );
}

#[test]
fn cone_row_at_its_vertex() {
    // Maximise the integral a + b/2 + c/3 of v = a + b s + c s² subject to v <= 1 on [0, 1]:
    // v = 1 everywhere, (a, b, c) = (1, 0, 0), where all three coefficients of 1 - v are zero
    // (the cone's vertex; the peak's location is undefined and the peak row not differentiable).
    // The multipliers are the integrals of the Bernstein basis, 1/3 each.
    let p = Peak {
        n: 3,
        f: Box::new(|x| -(x[0] + x[1] / 2.0 + x[2] / 3.0)),
        g: Box::new(|_| vec![-1.0, -0.5, -1.0 / 3.0]),
        f_hessian: DMatrix::zeros(3, 3),
        poly: Box::new(|x| {
            let z = DMatrix::zeros(3, 3);
            (
                [x[0], x[1], x[2]],
                [
                    vec![1.0, 0.0, 0.0],
                    vec![0.0, 1.0, 0.0],
                    vec![0.0, 0.0, 1.0],
                ],
                [z.clone(), z.clone(), z],
            )
        }),
    };
    let r = solve_exact_peak(&p, &[0.0, 0.5, -1.0]);
    assert_converged(&r);
    for (x, want) in r.x.iter().zip([1.0, 0.0, 0.0]) {
        assert!((x - want).abs() < EXACT_TOL, "{:?}", r.x);
    }
}

/// Agreement of a cone row's optimum on a curved part of the cone with its closed form
/// (dimensionless): the KKT tolerance fixes the point along the boundary only to about
/// complementarity / (curvature x |c|), here 1.7e-7 at complementarity 6e-10.
const CONE_SOLUTION_TOL: f64 = 1e-6;

fn solve_exact_peak(p: &Peak, x0: &[f64]) -> sqp::SqpReport {
    sqp::solve(p, x0, None, &SqpSettings::default())
}
