//! The dense active-set QP solver (`plan::activeset`): small cases solved by hand, degenerate and
//! inconsistent ones, and a seeded sweep of random QPs against Clarabel (an independent
//! interior-point solver) and against the KKT conditions computed here.

mod common;

use armcheck::plan::activeset::{self, ActiveSetError, ActiveSetSolution, DenseQp};
use armcheck::plan::sparse::SparseRows;
use nalgebra::{DMatrix, DVector};

/// Agreement with solutions known in closed form (dimensionless, relative to max(1, |value|)).
const EXACT_TOL: f64 = 1e-12;
/// Agreement of the optimal objective with Clarabel's, solved at 1e-12, relative to
/// max(1, |objective|) (dimensionless).
const CLARABEL_OBJECTIVE_TOL: f64 = 1e-8;
/// KKT residuals of a returned solution (stationarity, feasibility, complementarity), relative
/// to the size of their terms (dimensionless).
const KKT_TOL: f64 = 1e-9;

/// Rows from dense vectors.
fn rows(dense: &[&[f64]]) -> SparseRows {
    dense
        .iter()
        .map(|r| {
            r.iter()
                .enumerate()
                .filter(|e| *e.1 != 0.0)
                .map(|(j, &v)| (j, v))
                .collect::<Vec<_>>()
        })
        .collect()
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * a.abs().max(b.abs()).max(1.0)
}

struct Owned {
    h: DMatrix<f64>,
    g: DVector<f64>,
    rows: SparseRows,
    b: Vec<f64>,
    equalities: usize,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl Owned {
    fn qp(&self) -> DenseQp<'_> {
        DenseQp {
            hessian: &self.h,
            gradient: &self.g,
            rows: &self.rows,
            rhs: &self.b,
            equalities: self.equalities,
            lower: &self.lower,
            upper: &self.upper,
        }
    }

    fn objective(&self, x: &DVector<f64>) -> f64 {
        self.g.dot(x) + 0.5 * x.dot(&(&self.h * x))
    }

    /// The largest relative KKT residual of `s`, computed here from the definitions.
    fn kkt(&self, s: &ActiveSetSolution) -> f64 {
        let n = self.g.len();
        let x = &s.x;
        // Stationarity against its rounding scale `|H||x| + |g| + Σ|u a|`.
        let mut stat = &self.h * x + &self.g;
        let mut scale = self.h.abs() * x.abs() + self.g.abs();
        let mut worst: f64 = 0.0;
        for (i, (row, &u)) in self.rows.iter().zip(&s.row_multipliers).enumerate() {
            let ax: f64 = row.iter().map(|&(j, v)| v * x[j]).sum();
            let size = self.b[i].abs() + row.iter().map(|&(j, v)| (v * x[j]).abs()).sum::<f64>();
            let excess = ax - self.b[i];
            if i < self.equalities {
                worst = worst.max(excess.abs() / size.max(1.0));
            } else {
                worst = worst.max(excess.max(0.0) / size.max(1.0));
                worst = worst.max((-u).max(0.0));
                worst = worst.max((u * excess).abs() / (u.abs() * size).max(1.0));
            }
            for &(j, v) in row {
                stat[j] += u * v;
                scale[j] += (u * v).abs();
            }
        }
        for j in 0..n {
            let (lo, up) = (s.lower_multipliers[j], s.upper_multipliers[j]);
            worst = worst.max((-lo).max(0.0)).max((-up).max(0.0));
            if self.lower[j].is_finite() {
                let gap = x[j] - self.lower[j];
                worst = worst.max((-gap).max(0.0) / self.lower[j].abs().max(1.0));
                worst = worst.max((lo * gap).abs() / (lo.abs() * self.lower[j].abs()).max(1.0));
            }
            if self.upper[j].is_finite() {
                let gap = self.upper[j] - x[j];
                worst = worst.max((-gap).max(0.0) / self.upper[j].abs().max(1.0));
                worst = worst.max((up * gap).abs() / (up.abs() * self.upper[j].abs()).max(1.0));
            }
            stat[j] += up - lo;
            scale[j] += (up - lo).abs();
        }
        worst.max(stat.amax() / scale.amax().max(1.0))
    }
}

#[test]
fn one_inequality_by_hand() {
    // min (x-1)² + (y-2)² s.t. x + y <= 1: the projection (0, 1), multiplier 2.
    let p = Owned {
        h: DMatrix::identity(2, 2) * 2.0,
        g: DVector::from_vec(vec![-2.0, -4.0]),
        rows: rows(&[&[1.0, 1.0]]),
        b: vec![1.0],
        equalities: 0,
        lower: vec![f64::NEG_INFINITY; 2],
        upper: vec![f64::INFINITY; 2],
    };
    let s = activeset::solve(&p.qp()).expect("solves");
    assert!(
        close(s.x[0], 0.0, EXACT_TOL) && close(s.x[1], 1.0, EXACT_TOL),
        "{:?}",
        s.x
    );
    assert!(
        close(s.row_multipliers[0], 2.0, EXACT_TOL),
        "{:?}",
        s.row_multipliers
    );
}

#[test]
fn equality_and_upper_bound_by_hand() {
    // min x² + y² + z² s.t. x + y + z = 3, x <= 0.5: (0.5, 1.25, 1.25), λ = -2.5, μ = 1.5.
    let p = Owned {
        h: DMatrix::identity(3, 3) * 2.0,
        g: DVector::zeros(3),
        rows: rows(&[&[1.0, 1.0, 1.0]]),
        b: vec![3.0],
        equalities: 1,
        lower: vec![f64::NEG_INFINITY; 3],
        upper: vec![0.5, f64::INFINITY, f64::INFINITY],
    };
    let s = activeset::solve(&p.qp()).expect("solves");
    let want = [0.5, 1.25, 1.25];
    assert!(
        (0..3).all(|k| close(s.x[k], want[k], EXACT_TOL)),
        "{:?}",
        s.x
    );
    assert!(close(s.row_multipliers[0], -2.5, EXACT_TOL));
    assert!(close(s.upper_multipliers[0], 1.5, EXACT_TOL));
    assert_eq!(s.lower_multipliers, vec![0.0; 3]);
}

#[test]
fn lower_bounds_by_hand() {
    // min (x+1)² + (y-1)² s.t. x >= 0, y >= 0: (0, 1), the bound on x with multiplier 2.
    let p = Owned {
        h: DMatrix::identity(2, 2) * 2.0,
        g: DVector::from_vec(vec![2.0, -2.0]),
        rows: SparseRows::new(),
        b: vec![],
        equalities: 0,
        lower: vec![0.0; 2],
        upper: vec![f64::INFINITY; 2],
    };
    let s = activeset::solve(&p.qp()).expect("solves");
    assert!(close(s.x[0], 0.0, EXACT_TOL) && close(s.x[1], 1.0, EXACT_TOL));
    assert!(close(s.lower_multipliers[0], 2.0, EXACT_TOL));
    assert_eq!(s.lower_multipliers[1], 0.0);
}

#[test]
fn degenerate_vertex_and_duplicate_rows() {
    // min (x-2)² + (y-2)²: x <= 1, y <= 1, x + y <= 2 (three rows through one vertex), and
    // x <= 1 once more. The solution is (1, 1); the multipliers are not unique, KKT must hold.
    let p = Owned {
        h: DMatrix::identity(2, 2) * 2.0,
        g: DVector::from_vec(vec![-4.0, -4.0]),
        rows: rows(&[&[1.0, 0.0], &[0.0, 1.0], &[1.0, 1.0], &[1.0, 0.0]]),
        b: vec![1.0, 1.0, 2.0, 1.0],
        equalities: 0,
        lower: vec![f64::NEG_INFINITY; 2],
        upper: vec![f64::INFINITY; 2],
    };
    let s = activeset::solve(&p.qp()).expect("solves");
    assert!(
        close(s.x[0], 1.0, EXACT_TOL) && close(s.x[1], 1.0, EXACT_TOL),
        "{:?}",
        s.x
    );
    assert!(p.kkt(&s) <= KKT_TOL, "KKT residual {:e}", p.kkt(&s));
}

#[test]
fn dependent_equalities_consistent_and_not() {
    // x + y = 2 twice (consistent: the second is redundant), then x + y = 3 (inconsistent).
    let mut p = Owned {
        h: DMatrix::identity(2, 2),
        g: DVector::zeros(2),
        rows: rows(&[&[1.0, 1.0], &[2.0, 2.0]]),
        b: vec![2.0, 4.0],
        equalities: 2,
        lower: vec![f64::NEG_INFINITY; 2],
        upper: vec![f64::INFINITY; 2],
    };
    let s = activeset::solve(&p.qp()).expect("solves");
    assert!(close(s.x[0], 1.0, EXACT_TOL) && close(s.x[1], 1.0, EXACT_TOL));
    assert!(p.kkt(&s) <= KKT_TOL);
    p.b[1] = 6.0;
    assert_eq!(
        activeset::solve(&p.qp()).unwrap_err(),
        ActiveSetError::Infeasible
    );
}

#[test]
fn inconsistent_inequalities_are_infeasible() {
    // x <= -1 against x >= 0.
    let p = Owned {
        h: DMatrix::identity(1, 1),
        g: DVector::zeros(1),
        rows: rows(&[&[1.0]]),
        b: vec![-1.0],
        equalities: 0,
        lower: vec![0.0],
        upper: vec![f64::INFINITY],
    };
    assert_eq!(
        activeset::solve(&p.qp()).unwrap_err(),
        ActiveSetError::Infeasible
    );
}

#[test]
fn indefinite_and_non_finite_data_are_refused() {
    let mut p = Owned {
        h: DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]),
        g: DVector::zeros(2),
        rows: SparseRows::new(),
        b: vec![],
        equalities: 0,
        lower: vec![f64::NEG_INFINITY; 2],
        upper: vec![f64::INFINITY; 2],
    };
    assert_eq!(
        activeset::solve(&p.qp()).unwrap_err(),
        ActiveSetError::NotConvex
    );
    p.h = DMatrix::identity(2, 2);
    for bad in [f64::NAN, f64::INFINITY] {
        p.g[1] = bad;
        assert_eq!(
            activeset::solve(&p.qp()).unwrap_err(),
            ActiveSetError::Malformed
        );
    }
    p.g[1] = 0.0;
    p.lower[0] = f64::NAN;
    assert_eq!(
        activeset::solve(&p.qp()).unwrap_err(),
        ActiveSetError::Malformed
    );
    p.lower[0] = 0.0;
    p.rows = rows(&[&[1.0, 0.0]]);
    p.b = vec![f64::NAN];
    assert_eq!(
        activeset::solve(&p.qp()).unwrap_err(),
        ActiveSetError::Malformed
    );
}

/// A small deterministic generator (xorshift), uniform in [-1, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// A random feasible QP: `H = M M' + 1e-3 I`, sparse rows, `b` from a feasible point plus a
/// slack that is zero for about a third of the rows (many constraints active at once), bounds
/// on some variables.
fn random_qp(seed: u64) -> Owned {
    let mut rng = Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1);
    let n = 2 + (seed % 24) as usize;
    let m = (seed as usize * 7) % (3 * n + 1);
    let equalities = if seed.is_multiple_of(5) {
        (m / 4).min(n / 2)
    } else {
        0
    };
    let mm = DMatrix::from_fn(n, n, |_, _| rng.next());
    let mut h = &mm * mm.transpose() + DMatrix::identity(n, n) * 1e-3;
    // Every third problem badly scaled, as BFGS models become: `D H D` with `D` spanning six
    // decades.
    if seed.is_multiple_of(3) {
        let d: Vec<f64> = (0..n).map(|_| 10f64.powf(3.0 * rng.next())).collect();
        h = DMatrix::from_fn(n, n, |i, j| d[i] * h[(i, j)] * d[j]);
    }
    let g = DVector::from_fn(n, |_, _| 10.0 * rng.next());
    let x0 = DVector::from_fn(n, |_, _| rng.next());
    let mut rows = Vec::new();
    let mut b = Vec::new();
    for i in 0..m {
        let mut row: Vec<(usize, f64)> = Vec::new();
        for j in 0..n {
            if rng.next() > 0.3 {
                row.push((j, 3.0 * rng.next()));
            }
        }
        let ax: f64 = row.iter().map(|&(j, v)| v * x0[j]).sum();
        let slack = if i < equalities || rng.next() < -0.33 {
            0.0
        } else {
            rng.next().abs()
        };
        rows.push(row);
        b.push(ax + slack);
    }
    let lower = (0..n)
        .map(|j| {
            if rng.next() > 0.0 {
                x0[j] - rng.next().abs()
            } else {
                f64::NEG_INFINITY
            }
        })
        .collect();
    let upper = (0..n)
        .map(|j| {
            if rng.next() > 0.0 {
                x0[j] + rng.next().abs()
            } else {
                f64::INFINITY
            }
        })
        .collect();
    Owned {
        h,
        g,
        rows: rows.into(),
        b,
        equalities,
        lower,
        upper,
    }
}

/// Clarabel's optimal objective of `p`, if it solves it.
fn clarabel_objective(p: &Owned) -> Option<f64> {
    let n = p.g.len();
    let mut upper = Vec::new();
    for c in 0..n {
        for row in 0..=c {
            upper.push((row, c, p.h[(row, c)]));
        }
    }
    let g: Vec<f64> = p.g.iter().copied().collect();
    common::clarabel_qp::solve(
        &upper,
        &g,
        &p.rows.iter().map(<[_]>::to_vec).collect::<Vec<_>>(),
        &p.b,
        p.equalities,
        &p.lower,
        &p.upper,
    )
    .map(|(_, objective)| objective)
}

#[test]
fn random_qps_agree_with_clarabel_and_satisfy_kkt() {
    let seeds: u64 = std::env::var("ARMCHECK_QP_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(400);
    let (mut compared, mut refused) = (0, 0);
    for seed in 1..=seeds {
        let p = random_qp(seed);
        let s = match activeset::solve(&p.qp()) {
            Ok(s) => s,
            // Degenerate data may be handed to Clarabel (the SQP does); never a wrong answer.
            Err(ActiveSetError::Degenerate) => {
                refused += 1;
                continue;
            }
            Err(e) => panic!("seed {seed}: {e:?} on a feasible strictly convex QP"),
        };
        let kkt = p.kkt(&s);
        assert!(kkt <= KKT_TOL, "seed {seed}: KKT residual {kkt:e}");
        if let Some(reference) = clarabel_objective(&p) {
            let ours = p.objective(&s.x);
            assert!(
                close(ours, reference, CLARABEL_OBJECTIVE_TOL),
                "seed {seed}: objective {ours} against Clarabel's {reference}"
            );
            compared += 1;
        }
    }
    // Nearly every problem is solved and compared (in 200 000 seeds 5 were refused, all badly scaled).
    assert!(
        refused as f64 <= 0.01 * seeds as f64,
        "{refused} of {seeds} refused as degenerate"
    );
    assert!(
        compared as f64 >= 0.95 * seeds as f64,
        "only {compared} of {seeds} compared"
    );
}
