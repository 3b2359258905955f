//! A dense, strictly convex quadratic program solved exactly by the dual active-set method of
//! Goldfarb and Idnani (1983): the SQP's subproblem where its Hessian is the dense BFGS model
//! (paths of up to `LONG_PATH_POINTS` points), in place of an interior-point solve.
//!
//! The problem is
//!
//! ```text
//! min  g'x + x'Hx/2   s.t.  a_i'x = b_i (i < equalities),  a_i'x <= b_i (the other rows),
//!                           lower <= x <= upper
//! ```
//!
//! with `H` symmetric positive definite and the rows `a_i` sparse. The method starts from the
//! unconstrained minimiser and adds one violated constraint at a time, dropping active ones
//! whose multiplier would turn negative, so every iterate is optimal for the constraints it
//! holds active and the objective grows monotonically. It ends at a vertex of the active set,
//! with multipliers exact to rounding, in a few dozen rank-one updates of `n x n` matrices.
//! On the thesis problems (4-12 variables, up to 180 rows) that is roughly 10-20 µs a
//! subproblem (P3: 12 % of the samples of a profile of its plan, 45 subproblems), where
//! Clarabel took about 0.2 ms (the plans' difference over their subproblems); the plans are
//! 1.6-2.6x faster (`cargo bench --bench plan`, `docs/performance.md`).
//!
//! The factorisation is the one of the original paper (and of `quadprog`): `J = L^-T Q`, with
//! `H = L L'` and the active normals `N` satisfying `J' N = [R; 0]`, `R` upper triangular; a
//! constraint enters or leaves by Givens rotations. Sign convention: the multipliers `u`
//! satisfy `H x + g + Σ u_i a_i = 0` (bounds with normals `-e_j` and `e_j`), `u_i >= 0` on
//! inequalities, as Clarabel's duals do.
//!
//! What it does not do: a problem that is not strictly convex, or whose constraints are
//! inconsistent, is refused ([`ActiveSetError`]); the SQP then solves it (or its elastic form)
//! with Clarabel, as before. It does not warm start: from the unconstrained minimiser it
//! needs about one update per active constraint (not measured against a warm start).

use nalgebra::{DMatrix, DVector};

use crate::plan::sparse::SparseRows;

/// A row's normal is treated as in the span of the active normals when the part of it outside
/// (in the metric of `H`) is below this fraction of its whole (dimensionless).
const DEPENDENT_REL: f64 = 1e-12;

/// A constraint counts as violated when it exceeds its bound by more than this fraction of its
/// scale `|b_i| + Σ_j |a_ij x_j|` (dimensionless; the rounding level of evaluating it, with
/// room): violations below it are rounding, and chasing them would only cycle.
const VIOLATION_REL: f64 = 1e-13;

/// A violated constraint whose normal is in the span of the active ones and whose violation
/// is below this fraction of its scale is left out as satisfied to rounding (dimensionless):
/// no primal step can reduce it, and the dual steps that would chase it divide by rounding
/// noise. Every constraint of the returned point holds to this fraction.
const FEASIBILITY_REL: f64 = 1e-11;

/// Newton passes of iterative refinement on the final active set.
const REFINEMENT_PASSES: usize = 2;

/// Stationarity of the returned point, relative to the scale of its terms (dimensionless):
/// a larger residual means the updates lost accuracy, and the solution is refused.
const STATIONARITY_REL: f64 = 1e-8;

/// Iterations (constraint additions and removals) allowed per constraint of the problem: the
/// method is finite, so reaching this is a sign of cycling on degenerate rows.
const ITERATIONS_PER_CONSTRAINT: usize = 5;

/// The quadratic program. Rows are sparse `(column, value)` lists over the `n` variables.
pub struct DenseQp<'a> {
    /// `H`, `n x n`, symmetric positive definite (only the lower triangle is read).
    pub hessian: &'a DMatrix<f64>,
    /// `g`.
    pub gradient: &'a DVector<f64>,
    /// The rows `a_i`: the first `equalities` are equalities, the others `a_i'x <= b_i`.
    pub rows: &'a SparseRows,
    /// `b`.
    pub rhs: &'a [f64],
    /// How many of the first rows are equalities.
    pub equalities: usize,
    /// Lower bounds (`-inf` for none).
    pub lower: &'a [f64],
    /// Upper bounds (`inf` for none).
    pub upper: &'a [f64],
}

/// The solution and its multipliers.
#[derive(Debug, Clone)]
pub struct ActiveSetSolution {
    /// The minimiser.
    pub x: DVector<f64>,
    /// One per row (0 where inactive; any sign on equalities, `>= 0` on inequalities).
    pub row_multipliers: Vec<f64>,
    /// One per variable, for its lower bound (`>= 0`).
    pub lower_multipliers: Vec<f64>,
    /// One per variable, for its upper bound (`>= 0`).
    pub upper_multipliers: Vec<f64>,
    /// Constraint additions and removals.
    pub iterations: usize,
}

/// Why no solution is returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActiveSetError {
    /// The data are not finite or their sizes disagree.
    Malformed,
    /// `H` is not (numerically) positive definite.
    NotConvex,
    /// The constraints are inconsistent (a violated constraint no step can satisfy).
    Infeasible,
    /// The iteration limit, or a loss of accuracy in the updates (degenerate rows).
    Degenerate,
}

/// The `k`-th constraint: rows first, then the lower bounds, then the upper bounds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Constraint {
    Row(usize),
    Lower(usize),
    Upper(usize),
}

impl DenseQp<'_> {
    fn n(&self) -> usize {
        self.gradient.len()
    }

    /// `a'x - b` of constraint `c`.
    fn excess(&self, c: Constraint, x: &DVector<f64>) -> f64 {
        let b = match c {
            Constraint::Row(i) => self.rhs[i],
            Constraint::Lower(j) => -self.lower[j],
            Constraint::Upper(j) => self.upper[j],
        };
        self.dot(c, x) - b
    }

    /// The rounding scale `|b| + Σ_j |a_j| x_scale` of constraint `c`, where `x_scale` is the
    /// largest entry of any iterate so far (the iterates are sums of steps from the
    /// unconstrained minimiser, which may be far larger than the solution).
    /// `row_abs` holds each row's `Σ_j |a_j|`.
    fn scale(&self, c: Constraint, x_scale: f64, row_abs: &[f64]) -> f64 {
        match c {
            Constraint::Row(i) => self.rhs[i].abs() + x_scale * row_abs[i],
            Constraint::Lower(j) => self.lower[j].abs() + x_scale,
            Constraint::Upper(j) => self.upper[j].abs() + x_scale,
        }
    }

    /// `a_c' v`.
    fn dot(&self, c: Constraint, v: &DVector<f64>) -> f64 {
        match c {
            Constraint::Row(i) => self.rows[i].iter().map(|&(j, a)| a * v[j]).sum(),
            Constraint::Lower(j) => -v[j],
            Constraint::Upper(j) => v[j],
        }
    }

    /// `y += t a_c`.
    fn axpy(&self, c: Constraint, t: f64, y: &mut DVector<f64>) {
        match c {
            Constraint::Row(i) => {
                for &(j, a) in &self.rows[i] {
                    y[j] += t * a;
                }
            }
            Constraint::Lower(j) => y[j] -= t,
            Constraint::Upper(j) => y[j] += t,
        }
    }

    /// `J' a` of constraint `c`.
    fn times_j(&self, c: Constraint, j: &DMatrix<f64>) -> DVector<f64> {
        let n = self.n();
        match c {
            Constraint::Row(i) => {
                let mut d = DVector::zeros(n);
                for &(col, v) in &self.rows[i] {
                    for k in 0..n {
                        d[k] += v * j[(col, k)];
                    }
                }
                d
            }
            Constraint::Lower(col) => -j.row(col).transpose(),
            Constraint::Upper(col) => j.row(col).transpose(),
        }
    }

    fn well_formed(&self) -> bool {
        let n = self.n();
        let m = self.rows.len();
        self.hessian.shape() == (n, n)
            && self.rhs.len() == m
            && self.equalities <= m
            && self.lower.len() == n
            && self.upper.len() == n
            && self.hessian.iter().all(|v| v.is_finite())
            && self.gradient.iter().all(|v| v.is_finite())
            && self.rhs.iter().all(|v| v.is_finite())
            && self
                .rows
                .iter()
                .flatten()
                .all(|&(j, v)| j < n && v.is_finite())
            && self
                .lower
                .iter()
                .all(|v| !v.is_nan() && *v != f64::INFINITY)
            && self
                .upper
                .iter()
                .all(|v| !v.is_nan() && *v != f64::NEG_INFINITY)
    }
}

/// The active set and its factorisation.
struct Active {
    constraints: Vec<Constraint>,
    /// Multipliers, aligned with `constraints`.
    u: Vec<f64>,
    /// `J = L^-T Q` (`n x n`).
    j: DMatrix<f64>,
    /// `R` (upper triangular; its leading `q x q` block is in use).
    r: DMatrix<f64>,
}

impl Active {
    fn q(&self) -> usize {
        self.constraints.len()
    }

    /// The primal step `z = -J_2 d_2` and the dual step `r = -R^-1 d_1` for a constraint with
    /// `d = J' a`, and `|d_2|²`.
    fn directions(&self, d: &DVector<f64>) -> (DVector<f64>, Vec<f64>, f64) {
        let (n, q) = (d.len(), self.q());
        let mut z = DVector::zeros(n);
        let mut d2 = 0.0;
        for k in q..n {
            d2 += d[k] * d[k];
            for i in 0..n {
                z[i] -= self.j[(i, k)] * d[k];
            }
        }
        // Back substitution R r = -d_1.
        let mut r = vec![0.0; q];
        for i in (0..q).rev() {
            let mut s = -d[i];
            for k in i + 1..q {
                s -= self.r[(i, k)] * r[k];
            }
            r[i] = s / self.r[(i, i)];
        }
        (z, r, d2)
    }

    /// Adds the constraint with `d = J' a` (rotating `d`'s tail into its `q`-th entry).
    fn add(&mut self, c: Constraint, u: f64, mut d: DVector<f64>) {
        let (n, q) = (d.len(), self.q());
        for k in (q + 1..n).rev() {
            let (a, b) = (d[k - 1], d[k]);
            if b == 0.0 {
                continue;
            }
            let h = a.hypot(b);
            let (cos, sin) = (a / h, b / h);
            d[k - 1] = h;
            d[k] = 0.0;
            for i in 0..n {
                let (x, y) = (self.j[(i, k - 1)], self.j[(i, k)]);
                self.j[(i, k - 1)] = cos * x + sin * y;
                self.j[(i, k)] = -sin * x + cos * y;
            }
        }
        for i in 0..=q {
            self.r[(i, q)] = d[i];
        }
        self.constraints.push(c);
        self.u.push(u);
    }

    /// Removes the `l`-th active constraint, restoring `R`'s triangle by rotations.
    fn drop(&mut self, l: usize) {
        let n = self.j.nrows();
        let q = self.q();
        // Shift the columns after `l` left: `R` becomes upper Hessenberg from column `l`.
        for k in l..q - 1 {
            for i in 0..q {
                self.r[(i, k)] = self.r[(i, k + 1)];
            }
        }
        for i in 0..q {
            self.r[(i, q - 1)] = 0.0;
        }
        for k in l..q - 1 {
            let (a, b) = (self.r[(k, k)], self.r[(k + 1, k)]);
            if b == 0.0 {
                continue;
            }
            let h = a.hypot(b);
            let (cos, sin) = (a / h, b / h);
            for col in k..q - 1 {
                let (x, y) = (self.r[(k, col)], self.r[(k + 1, col)]);
                self.r[(k, col)] = cos * x + sin * y;
                self.r[(k + 1, col)] = -sin * x + cos * y;
            }
            self.r[(k + 1, k)] = 0.0;
            for i in 0..n {
                let (x, y) = (self.j[(i, k)], self.j[(i, k + 1)]);
                self.j[(i, k)] = cos * x + sin * y;
                self.j[(i, k + 1)] = -sin * x + cos * y;
            }
        }
        self.constraints.remove(l);
        self.u.remove(l);
    }
}

impl Active {
    /// Iterative refinement of `x` and the multipliers on the final active set: Newton steps
    /// on `H x + g + N u = 0, N'x = b_A` with the factorisation at hand, so that the result's
    /// rounding is that of the solution, not of the iterates that led to it (which start at
    /// the unconstrained minimiser and may be far larger).
    fn refine(&mut self, qp: &DenseQp, x: &mut DVector<f64>) {
        let (n, q) = (x.len(), self.q());
        for _ in 0..REFINEMENT_PASSES {
            let mut dual = qp.hessian * &*x + qp.gradient;
            for (&c, &u) in self.constraints.iter().zip(&self.u) {
                qp.axpy(c, u, &mut dual);
            }
            let primal: Vec<f64> = self.constraints.iter().map(|&c| qp.excess(c, x)).collect();
            let v = self.j.transpose() * &dual;
            // R' w_1 = -primal (forward substitution), then R du = -(v_1 + w_1).
            let mut w = DVector::zeros(n);
            for i in 0..q {
                let mut t = -primal[i];
                for k in 0..i {
                    t -= self.r[(k, i)] * w[k];
                }
                w[i] = t / self.r[(i, i)];
            }
            let mut du = vec![0.0; q];
            for i in (0..q).rev() {
                let mut t = -(v[i] + w[i]);
                for k in i + 1..q {
                    t -= self.r[(i, k)] * du[k];
                }
                du[i] = t / self.r[(i, i)];
            }
            for i in q..n {
                w[i] = -v[i];
            }
            let dx = &self.j * w;
            if !dx.iter().chain(&du).all(|v| v.is_finite()) {
                return;
            }
            *x += dx;
            for (u, d) in self.u.iter_mut().zip(du) {
                *u += d;
            }
        }
    }
}

/// Solves `qp` (see the module's documentation).
pub fn solve(qp: &DenseQp) -> Result<ActiveSetSolution, ActiveSetError> {
    if !qp.well_formed() {
        return Err(ActiveSetError::Malformed);
    }
    let n = qp.n();
    let m = qp.rows.len();
    let chol = qp
        .hessian
        .clone()
        .cholesky()
        .ok_or(ActiveSetError::NotConvex)?;
    // J = L^-T: the inverse of the transposed factor, upper triangular.
    let l = chol.l();
    let j = l
        .solve_lower_triangular(&DMatrix::identity(n, n))
        .ok_or(ActiveSetError::NotConvex)?
        .transpose();
    if !j.iter().all(|v| v.is_finite()) {
        return Err(ActiveSetError::NotConvex);
    }
    let mut x = -chol.solve(qp.gradient);
    let mut x_scale = x.amax();
    let mut active = Active {
        constraints: Vec::new(),
        u: Vec::new(),
        j,
        r: DMatrix::zeros(n, n),
    };
    let inequalities: Vec<Constraint> = (qp.equalities..m)
        .map(Constraint::Row)
        .chain(
            (0..n)
                .filter(|&k| qp.lower[k].is_finite())
                .map(Constraint::Lower),
        )
        .chain(
            (0..n)
                .filter(|&k| qp.upper[k].is_finite())
                .map(Constraint::Upper),
        )
        .collect();
    let limit = ITERATIONS_PER_CONSTRAINT * (m + 2 * n) + 50;
    let mut iterations = 0;
    let row_abs: Vec<f64> = qp
        .rows
        .iter()
        .map(|r| r.iter().map(|e| e.1.abs()).sum())
        .collect();
    let row_norm: Vec<f64> = qp
        .rows
        .iter()
        .map(|r| r.iter().map(|e| e.1 * e.1).sum::<f64>().sqrt())
        .collect();
    // Per constraint (rows, lower bounds, upper bounds): whether it is active, and whether it
    // is left out by `FEASIBILITY_REL`.
    let slot = |c: Constraint| match c {
        Constraint::Row(i) => i,
        Constraint::Lower(j) => m + j,
        Constraint::Upper(j) => m + n + j,
    };
    let mut is_active = vec![false; m + 2 * n];
    let mut is_skipped = vec![false; m + 2 * n];
    let violated =
        |c: Constraint, x_scale: f64, s: f64| s > VIOLATION_REL * qp.scale(c, x_scale, &row_abs);

    // The equalities, each by a full step along its own direction.
    for i in 0..qp.equalities {
        let c = Constraint::Row(i);
        let d = qp.times_j(c, &active.j);
        let (z, r, d2) = active.directions(&d);
        let s = qp.excess(c, &x);
        if d2 <= (DEPENDENT_REL * d.norm()).powi(2) {
            // In the span of the ones before: consistent (then redundant) or not.
            if s.abs() > FEASIBILITY_REL * qp.scale(c, x_scale, &row_abs) {
                return Err(ActiveSetError::Infeasible);
            }
            continue;
        }
        if active.q() >= n {
            return Err(ActiveSetError::Degenerate);
        }
        let t = s / d2;
        x += &z * t;
        x_scale = x_scale.max(x.amax());
        for (uk, rk) in active.u.iter_mut().zip(&r) {
            *uk += t * rk;
        }
        active.add(c, t, d);
        is_active[slot(c)] = true;
        iterations += 1;
    }

    loop {
        // The most violated inequality, each scaled by its row's norm.
        let mut pick: Option<(Constraint, f64)> = None;
        let mut worst = 0.0;
        for &c in &inequalities {
            if is_active[slot(c)] || is_skipped[slot(c)] {
                continue;
            }
            let s = qp.excess(c, &x);
            if !violated(c, x_scale, s) {
                continue;
            }
            let norm = match c {
                Constraint::Row(i) => row_norm[i],
                _ => 1.0,
            };
            let score = s / norm;
            if score > worst {
                worst = score;
                pick = Some((c, s));
            }
        }
        let Some((p, mut s)) = pick else {
            break;
        };
        let mut u_p = 0.0;
        loop {
            iterations += 1;
            if iterations > limit {
                return Err(ActiveSetError::Degenerate);
            }
            let d = qp.times_j(p, &active.j);
            let (z, r, d2) = active.directions(&d);
            let dependent = d2 <= (DEPENDENT_REL * d.norm()).powi(2);
            if dependent && u_p == 0.0 {
                // The violation may be the iterates' rounding: measure it again after
                // refinement, against the refined point's scale.
                active.refine(qp, &mut x);
                x_scale = x.amax();
                s = qp.excess(p, &x);
            }
            if dependent {
                // `a_p = -Σ r_k a_k`: the violation is measured against the rounding of that
                // combination.
                let scale = qp.scale(p, x_scale, &row_abs)
                    + active
                        .constraints
                        .iter()
                        .zip(&r)
                        .map(|(&c, rk)| rk.abs() * qp.scale(c, x_scale, &row_abs))
                        .sum::<f64>();
                if s <= FEASIBILITY_REL * scale {
                    if u_p != 0.0 {
                        return Err(ActiveSetError::Degenerate);
                    }
                    is_skipped[slot(p)] = true;
                    break;
                }
            }
            // Partial step: the first active inequality whose multiplier reaches zero.
            let mut partial: Option<(usize, f64)> = None;
            for (k, (&c, &rk)) in active.constraints.iter().zip(&r).enumerate() {
                let equality = matches!(c, Constraint::Row(i) if i < qp.equalities);
                if equality || rk >= 0.0 {
                    continue;
                }
                let t = active.u[k] / -rk;
                if partial.is_none_or(|(_, best)| t < best) {
                    partial = Some((k, t));
                }
            }
            let full = if !dependent {
                s.max(0.0) / d2
            } else if violated(p, x_scale, s) {
                f64::INFINITY
            } else {
                // Satisfied (after a drop) but in the span of the active normals: its
                // multiplier cannot be handed to them here.
                return Err(ActiveSetError::Degenerate);
            };
            let t = match partial {
                Some((_, t1)) => t1.min(full),
                None => full,
            };
            if !t.is_finite() {
                return Err(ActiveSetError::Infeasible);
            }
            if !dependent {
                x += &z * t;
                x_scale = x_scale.max(x.amax());
            }
            for (uk, rk) in active.u.iter_mut().zip(&r) {
                *uk += t * rk;
            }
            u_p += t;
            if full <= t {
                if active.q() >= n {
                    return Err(ActiveSetError::Degenerate);
                }
                active.add(p, u_p, d);
                is_active[slot(p)] = true;
                // The point moved: what was satisfied to rounding is looked at again.
                if t > 0.0 {
                    is_skipped.fill(false);
                }
                break;
            }
            let (l, _) = partial.expect("a partial step has its constraint");
            active.u[l] = 0.0;
            is_active[slot(active.constraints[l])] = false;
            active.drop(l);
            s = qp.excess(p, &x);
        }
    }

    active.refine(qp, &mut x);
    let mut sol = ActiveSetSolution {
        x,
        row_multipliers: vec![0.0; m],
        lower_multipliers: vec![0.0; n],
        upper_multipliers: vec![0.0; n],
        iterations,
    };
    for (&c, &u) in active.constraints.iter().zip(&active.u) {
        match c {
            Constraint::Row(i) => sol.row_multipliers[i] = u,
            Constraint::Lower(k) => sol.lower_multipliers[k] = u.max(0.0),
            Constraint::Upper(k) => sol.upper_multipliers[k] = u.max(0.0),
        }
    }
    for u in sol.row_multipliers.iter_mut().skip(qp.equalities) {
        *u = u.max(0.0);
    }
    // The check of what the updates produced: feasibility, and stationarity against the size
    // of its terms.
    let feasible = (0..qp.equalities)
        .map(Constraint::Row)
        .chain(inequalities.iter().copied())
        .all(|c| {
            let s = qp.excess(c, &sol.x);
            let s = if matches!(c, Constraint::Row(i) if i < qp.equalities) {
                s.abs()
            } else {
                s
            };
            s <= FEASIBILITY_REL * qp.scale(c, sol.x.amax(), &row_abs)
        });
    if !feasible {
        return Err(ActiveSetError::Degenerate);
    }
    let mut residual = qp.hessian * &sol.x + qp.gradient;
    let mut scale = qp.hessian.abs() * sol.x.abs() + qp.gradient.abs();
    for (row, &u) in qp.rows.iter().zip(&sol.row_multipliers) {
        for &(col, v) in row {
            residual[col] += u * v;
            scale[col] += (u * v).abs();
        }
    }
    for k in 0..n {
        let u = sol.upper_multipliers[k] - sol.lower_multipliers[k];
        residual[k] += u;
        scale[k] += u.abs();
    }
    let tol = STATIONARITY_REL * scale.amax().max(f64::MIN_POSITIVE);
    if !sol.x.iter().all(|v| v.is_finite()) || residual.amax() > tol {
        return Err(ActiveSetError::Degenerate);
    }
    Ok(sol)
}
