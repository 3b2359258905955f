//! The generic SQP on textbook problems with known solutions (it knows nothing of arms).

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

/// A small NLP from closures: objective, gradient, constraints `c(x) <= 0` and their Jacobian.
struct Problem {
    n: usize,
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
    fn jacobian(&self, x: &[f64], rows: &[usize]) -> DMatrix<f64> {
        let all = (self.jac)(x);
        DMatrix::from_fn(rows.len(), self.n, |r, k| all[rows[r]][k])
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
        lower: vec![f64::NEG_INFINITY; 2],
        f: Box::new(|x| 100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2)),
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
