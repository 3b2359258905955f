//! Clarabel as the independent reference for the QP solvers' tests (`tests/activeset.rs`,
//! `tests/qp.rs`): `min g'x + x'Px/2` subject to rows (the first `equalities` equalities, the
//! others `a'x <= b`) and finite bounds, solved to 1e-12.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};

/// Clarabel's minimiser and optimal objective, if it reports `Solved`. `hessian` is upper
/// triangle triplets (an entry below the diagonal stands for its mirror).
pub fn solve(
    hessian: &[(usize, usize, f64)],
    gradient: &[f64],
    rows: &[Vec<(usize, f64)>],
    rhs: &[f64],
    equalities: usize,
    lower: &[f64],
    upper: &[f64],
) -> Option<(Vec<f64>, f64)> {
    let n = gradient.len();
    let mut triplets: Vec<(usize, usize, f64)> = Vec::new();
    let mut b = rhs.to_vec();
    for (i, row) in rows.iter().enumerate() {
        triplets.extend(row.iter().map(|&(j, v)| (i, j, v)));
    }
    let mut r = rows.len();
    for j in 0..n {
        if lower[j].is_finite() {
            triplets.push((r, j, -1.0));
            b.push(-lower[j]);
            r += 1;
        }
    }
    for j in 0..n {
        if upper[j].is_finite() {
            triplets.push((r, j, 1.0));
            b.push(upper[j]);
            r += 1;
        }
    }
    let a = csc(r, n, &triplets);
    let p_upper: Vec<(usize, usize, f64)> = hessian
        .iter()
        .map(|&(i, j, v)| (i.min(j), i.max(j), v))
        .collect();
    let p = csc(n, n, &p_upper);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-12)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .build()
        .ok()?;
    let mut cones = Vec::new();
    if equalities > 0 {
        cones.push(ZeroConeT(equalities));
    }
    cones.push(NonnegativeConeT(r - equalities));
    let mut solver = DefaultSolver::new(&p, gradient, &a, &b, &cones, settings).ok()?;
    solver.solve();
    matches!(solver.solution.status, SolverStatus::Solved)
        .then(|| (solver.solution.x.clone(), solver.solution.obj_val))
}

/// A CSC matrix from triplets; entries at the same place are summed.
pub fn csc(rows: usize, cols: usize, triplets: &[(usize, usize, f64)]) -> CscMatrix<f64> {
    let mut t = triplets.to_vec();
    t.sort_by_key(|&(r, c, _)| (c, r));
    let mut merged: Vec<(usize, usize, f64)> = Vec::with_capacity(t.len());
    for e in t {
        match merged.last_mut() {
            Some(last) if last.0 == e.0 && last.1 == e.1 => last.2 += e.2,
            _ => merged.push(e),
        }
    }
    let mut colptr = vec![0; cols + 1];
    for &(_, c, _) in &merged {
        colptr[c + 1] += 1;
    }
    for c in 0..cols {
        colptr[c + 1] += colptr[c];
    }
    CscMatrix::new(
        rows,
        cols,
        colptr,
        merged.iter().map(|e| e.0).collect(),
        merged.iter().map(|e| e.2).collect(),
    )
}
