//! A sparse convex quadratic program by a primal-dual interior-point method (Mehrotra's
//! predictor-corrector) whose Newton systems keep only the variables and the equalities: the
//! inequality rows are condensed into the Hessian block. The banded SQP's subproblem (exact
//! Hessian blocks, every row local to a segment) in place of Clarabel.
//!
//! The problem is
//!
//! ```text
//! min  g'x + x'Px/2   s.t.  a_i'x = b_i (i < equalities),  a_i'x <= b_i (the other rows),
//!                           lower <= x <= upper
//! ```
//!
//! with `P` symmetric positive semidefinite. Every inequality (rows and finite bounds) is
//! `G x + s = h` with a slack `s >= 0` and a multiplier `z >= 0`. One iteration solves, twice
//! (predictor and corrector), the condensed system
//!
//! ```text
//! [ P + G' (Z/S) G + εI   A_E' ] [dx]   [ -r_d - G' S⁻¹ (Z r_i - r_c) ]
//! [ A_E                  -εI   ] [dy] = [ -r_e                        ]
//! ```
//!
//! (`r_d`, `r_e`, `r_i` the dual, equality and inequality residuals, `r_c` the
//! complementarity target) from one sparse LDL' factorisation (Clarabel's QDLDL, one AMD
//! ordering per problem, the values refactored each iteration), its static regularisation `ε`
//! removed again by iterative refinement. Why condensed: Clarabel's system has a row per
//! inequality (1 800 at 300 variables and 1 500 rows, the SQP's subproblem at 100 points),
//! this one only `n` plus the equalities, and each row's outer product lands inside the
//! Hessian's own segment blocks, so the factor is as banded as the problem.
//!
//! A guess of the active set (the last SQP subproblem's, [`solve_predicted`]) is tried first:
//! the problem with those inequalities held as equalities is one sparse KKT solve, taken where
//! it passes the same residual test on the whole problem, corrected by a few primal-dual
//! active-set passes where it nearly does. Near an SQP's solution the active set stops
//! changing and most subproblems end there, without the interior-point iterations (15-25 of
//! them at the SQP's tolerance, 1e-12); a degenerate set (dependent active rows, whose
//! multipliers are not unique) or a far guess falls through to them.
//!
//! What it does not do: detect infeasibility (an inconsistent subproblem runs into the
//! iteration limit, [`QpFailure::NotConverged`]), cones, or a non-convex `P`. The SQP then
//! solves the subproblem with Clarabel, as before.

use clarabel::algebra::CscMatrix;
use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettingsBuilder};

use crate::plan::sqp;

/// Iteration limit: a convex QP converges in 10-30 iterations from the standard start; more
/// means an infeasible or badly scaled one, which Clarabel judges.
const MAX_ITERATIONS: usize = 60;

/// Static regularisation of the condensed system (both blocks), as Clarabel's
/// `static_regularization_constant` (dimensionless, on scaled rows).
const STATIC_REGULARISATION: f64 = 1e-8;

/// Iterative refinement: at most this many passes, until the residual is below
/// `REFINEMENT_REL` of the right-hand side's largest entry (dimensionless), or below a tenth of
/// the residuals' own tolerance where that is smaller (see `System::solve`). The directions need
/// no more: an inexact Newton step with that forcing term still converges fast, and the
/// convergence test is on the problem's own residuals. 1e-14 cost 1 500 passes over the 900
/// solves of a 2R 100-point plan (2.7 matrix products a solve), 1e-8 61, at the same
/// iteration counts (448 and 449) and the same T (measured before that cap).
const REFINEMENT_PASSES: usize = 4;
const REFINEMENT_REL: f64 = 1e-8;

/// A run whose best dual residual (and gap) has not improved for this many iterations ends:
/// with that iterate if it is within [`REDUCED_DUAL_ACCURACY`] times the tolerance (and its
/// primal residuals within the tolerance itself), else as not converged.
const STALL_ITERATIONS: usize = 5;

/// How far above the tolerance a stalled run's dual residual and gap may be (dimensionless):
/// Clarabel's `AlmostSolved`, which the SQP accepts, allows 5e-5 absolute. On seeded random
/// banded problems the condensed system's dual residual bottoms out at 1e-11 to 1e-9
/// relative (`tests/qp.rs`).
const REDUCED_DUAL_ACCURACY: f64 = 1e3;

/// Fraction-to-boundary factor of a step.
const STEP_TO_BOUNDARY: f64 = 0.99;

/// The quadratic program. Rows are sparse `(column, value)` lists over the `n` variables (a
/// column listed twice in a row counts with the sum of its values).
#[derive(Clone, Copy)]
pub struct SparseQp<'a> {
    /// `P`, upper-triangle triplets (duplicates are summed), positive semidefinite.
    pub hessian: &'a [(usize, usize, f64)],
    /// `g`.
    pub gradient: &'a [f64],
    /// The rows `a_i`: the first `equalities` are equalities, the others `a_i'x <= b_i`.
    pub rows: &'a [Vec<(usize, f64)>],
    /// `b`.
    pub rhs: &'a [f64],
    /// How many of the first rows are equalities.
    pub equalities: usize,
    /// Lower bounds (`-inf` for none).
    pub lower: &'a [f64],
    /// Upper bounds (`inf` for none).
    pub upper: &'a [f64],
}

/// The solution and its multipliers, signed as Clarabel's: `P x + g + Σ_i u_i a_i - Σ_j
/// mu_lower_j e_j + Σ_j mu_upper_j e_j = 0`, `u_i >= 0` on inequalities.
#[derive(Debug, Clone)]
pub struct QpSolution {
    /// `x`.
    pub x: Vec<f64>,
    /// One per row.
    pub row_multipliers: Vec<f64>,
    /// One per variable (0 where the bound is infinite).
    pub lower_multipliers: Vec<f64>,
    /// One per variable (0 where the bound is infinite).
    pub upper_multipliers: Vec<f64>,
    /// Interior-point iterations (0 where the predicted active set solved it).
    pub iterations: usize,
    /// Whether the predicted active set solved it ([`solve_predicted`]), not the
    /// interior-point method (which can also end at its start, in 0 iterations).
    pub predicted: bool,
    /// Equality-constrained solves spent on a predicted active set ([`solve_predicted`]),
    /// whether or not one of them solved the problem.
    pub predicted_passes: usize,
    /// The inequalities active at the solution: the guess for a nearby problem.
    pub active: ActiveSet,
}

/// Which inequalities hold with equality: per row (equalities' entries are ignored) and per
/// variable's lower and upper bound.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ActiveSet {
    /// One per row of [`SparseQp::rows`].
    pub rows: Vec<bool>,
    /// One per variable.
    pub lower: Vec<bool>,
    /// One per variable.
    pub upper: Vec<bool>,
    /// The last predicted KKT matrix's ordering, reused where the next one has its pattern.
    pub ordering: Option<KktOrdering>,
}

/// A predicted KKT matrix's pattern and the elimination order AMD gave it: a prediction whose
/// matrix has the same pattern (an SQP's last iterations, where the active set and the rows
/// repeat) is factored in that order without ordering it again (AMD was a third of the
/// prediction's cost).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KktOrdering {
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    perm: Vec<usize>,
}

/// Why no solution is returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpFailure {
    /// An input is not finite, a row names a column out of range, or a bound is inverted.
    Malformed,
    /// The condensed system could not be factored.
    Factorisation,
    /// Not within the tolerances after 60 iterations, nor stalled near them (an infeasible or
    /// unbounded problem ends here too), or an iterate stopped being finite.
    NotConverged,
}

/// One inequality of `G x <= h`: a row of the problem, or a finite bound.
#[derive(Clone, Copy)]
enum Inequality {
    Row(usize),
    Lower(usize),
    Upper(usize),
}

/// The positions in the condensed matrix's values that each term adds to. Its unknowns are
/// `[dx; dy]`: the variables and the equalities' multipliers.
struct Pattern {
    matrix: CscMatrix<f64>,
    /// Per Hessian triplet.
    hessian: Vec<usize>,
    /// Per unknown, its diagonal entry.
    diagonal: Vec<usize>,
    /// Per inequality row (in `Inequality::Row` order), the positions of its outer product's
    /// upper triangle, pair by pair in the order of [`row_pairs`].
    outer: Vec<Vec<usize>>,
    /// Per equality row, the positions of its entries (column `n + e`).
    equality: Vec<Vec<usize>>,
}

/// The pairs `(a, b)` with `a <= b` of a row's entries, as (index into the row, index).
fn row_pairs(len: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..len).flat_map(move |b| (0..=b).map(move |a| (a, b)))
}

impl Pattern {
    /// For the inequality rows `general` (problem rows).
    fn new(qp: &SparseQp, n: usize, general: &[usize]) -> Self {
        let ne = qp.equalities;
        let dim = n + ne;
        let mut places: Vec<(usize, usize)> = Vec::new(); // (column, row), row <= column
        let upper = |r: usize, c: usize| if r <= c { (c, r) } else { (r, c) };
        places.extend(qp.hessian.iter().map(|&(r, c, _)| upper(r, c)));
        places.extend((0..dim).map(|i| (i, i)));
        for &r in general {
            let row = &qp.rows[r];
            for (a, b) in row_pairs(row.len()) {
                places.push(upper(row[a].0, row[b].0));
            }
        }
        for (e, row) in qp.rows[..ne].iter().enumerate() {
            places.extend(row.iter().map(|&(col, _)| (n + e, col)));
        }
        places.sort_unstable();
        places.dedup();
        let mut colptr = vec![0usize; dim + 1];
        for &(c, _) in &places {
            colptr[c + 1] += 1;
        }
        for c in 0..dim {
            colptr[c + 1] += colptr[c];
        }
        let rowval: Vec<usize> = places.iter().map(|&(_, r)| r).collect();
        let at = |r: usize, c: usize| -> usize {
            let (c, r) = upper(r, c);
            let column = &rowval[colptr[c]..colptr[c + 1]];
            colptr[c]
                + column
                    .binary_search(&r)
                    .expect("every place is in the pattern")
        };
        let hessian = qp.hessian.iter().map(|&(r, c, _)| at(r, c)).collect();
        let diagonal = (0..dim).map(|i| at(i, i)).collect();
        let outer = general
            .iter()
            .map(|&r| {
                let row = &qp.rows[r];
                row_pairs(row.len())
                    .map(|(a, b)| at(row[a].0, row[b].0))
                    .collect()
            })
            .collect();
        let equality = qp.rows[..ne]
            .iter()
            .enumerate()
            .map(|(e, row)| row.iter().map(|&(col, _)| at(col, n + e)).collect())
            .collect();
        let nnz = rowval.len();
        Self {
            matrix: CscMatrix::new(dim, dim, colptr, rowval, vec![0.0; nnz]),
            hessian,
            diagonal,
            outer,
            equality,
        }
    }
}

/// The problem's operators: `G` (the inequality rows, then the finite bounds' rows) and `A_E`
/// in compressed rows.
struct Operators<'q, 'a> {
    qp: &'q SparseQp<'a>,
    n: usize,
    inequalities: Vec<Inequality>,
    /// `h`.
    h: Vec<f64>,
    g: Csr,
    a_e: Csr,
    /// `1 + |g|∞` and `1 + max(|b|∞, |h|∞)`: the dual and primal residuals' least scales.
    g_scale: f64,
    b_scale: f64,
}

/// A sparse matrix in compressed rows.
struct Csr {
    start: Vec<usize>,
    column: Vec<usize>,
    value: Vec<f64>,
}

impl Default for Csr {
    /// No rows.
    fn default() -> Self {
        Csr {
            start: vec![0],
            column: Vec::new(),
            value: Vec::new(),
        }
    }
}

impl Csr {
    /// Appends a row.
    fn push(&mut self, row: &[(usize, f64)]) {
        for &(c, v) in row {
            self.column.push(c);
            self.value.push(v);
        }
        self.start.push(self.column.len());
    }

    /// `M x`.
    fn times(&self, x: &[f64]) -> Vec<f64> {
        self.start
            .windows(2)
            .map(|w| {
                (w[0]..w[1])
                    .map(|k| self.value[k] * x[self.column[k]])
                    .sum()
            })
            .collect()
    }

    /// `out += M' v`.
    fn add_transpose_times(&self, v: &[f64], out: &mut [f64]) {
        for (w, &vi) in self.start.windows(2).zip(v) {
            for k in w[0]..w[1] {
                out[self.column[k]] += self.value[k] * vi;
            }
        }
    }
}

impl Operators<'_, '_> {
    /// `G x`.
    fn g_times(&self, x: &[f64]) -> Vec<f64> {
        self.g.times(x)
    }

    /// `out += G' v`.
    fn add_g_transpose(&self, v: &[f64], out: &mut [f64]) {
        self.g.add_transpose_times(v, out);
    }

    /// `out += P x`.
    fn add_p_times(&self, x: &[f64], out: &mut [f64]) {
        for &(r, c, v) in self.qp.hessian {
            out[r] += v * x[c];
            if r != c {
                out[c] += v * x[r];
            }
        }
    }

    /// `A_E x`.
    fn equality_times(&self, x: &[f64]) -> Vec<f64> {
        self.a_e.times(x)
    }

    /// `out += A_E' y`.
    fn add_equality_transpose(&self, y: &[f64], out: &mut [f64]) {
        self.a_e.add_transpose_times(y, out);
    }
}

/// The factored condensed system at one iterate.
struct System {
    factor: QDLDLFactorisation<f64>,
    /// The matrix's values without the regularisation (in the pattern's places): the
    /// refinement's products go through it, one pass over its upper triangle (3 000 entries at
    /// 2R 100 points) instead of `P`, `G` twice and `A_E` twice (10 000).
    values: Vec<f64>,
}

impl System {
    /// `[dx; dy]` for right-hand side `rhs`, refined against the unregularised matrix until
    /// its residual is within the smaller of `REFINEMENT_REL |rhs|∞` and `accuracy` (the
    /// residuals' own tolerance): near the solution a direction must not put errors above the
    /// tolerance into the residuals, however large `rhs` is (its complementarity part).
    /// `matrix` gives the places of `values` (its own values are not read).
    fn solve(&mut self, matrix: &CscMatrix<f64>, rhs: &[f64], accuracy: f64) -> Option<Vec<f64>> {
        let mut sol = rhs.to_vec();
        self.factor.solve(&mut sol);
        let target = (REFINEMENT_REL * amax(rhs)).min(accuracy);
        let m = matrix;
        for _ in 0..REFINEMENT_PASSES {
            // The symmetric product from the upper triangle.
            let mut kx = vec![0.0; sol.len()];
            for j in 0..m.n {
                for k in m.colptr[j]..m.colptr[j + 1] {
                    let (i, a) = (m.rowval[k], self.values[k]);
                    kx[i] += a * sol[j];
                    if i != j {
                        kx[j] += a * sol[i];
                    }
                }
            }
            let mut r: Vec<f64> = rhs.iter().zip(&kx).map(|(b, k)| b - k).collect();
            if amax(&r) <= target {
                break;
            }
            self.factor.solve(&mut r);
            sol.iter_mut().zip(&r).for_each(|(s, d)| *s += d);
        }
        sol.iter().all(|v| v.is_finite()).then_some(sol)
    }
}

/// Factors the condensed matrix for weights `w` (a new factorisation, with its ordering, unless
/// `previous` is given: the pattern never changes within a problem).
fn factor(
    ops: &Operators,
    pattern: &mut Pattern,
    general: &[usize],
    w: &[f64],
    previous: Option<QDLDLFactorisation<f64>>,
) -> Option<System> {
    let (qp, n) = (ops.qp, ops.n);
    let ne = qp.equalities;
    let values = &mut pattern.matrix.nzval;
    values.iter_mut().for_each(|v| *v = 0.0);
    for (&(_, _, v), &at) in qp.hessian.iter().zip(&pattern.hessian) {
        values[at] += v;
    }
    // Weights in `ops.inequalities` order: the general rows first, then the bounds.
    for (k, &r) in general.iter().enumerate() {
        let row = &qp.rows[r];
        for ((a, b), &at) in row_pairs(row.len()).zip(&pattern.outer[k]) {
            values[at] += w[k] * row[a].1 * row[b].1;
        }
    }
    for (k, &ineq) in ops.inequalities.iter().enumerate().skip(general.len()) {
        if let Inequality::Lower(j) | Inequality::Upper(j) = ineq {
            values[pattern.diagonal[j]] += w[k];
        }
    }
    for (e, row) in qp.rows[..ne].iter().enumerate() {
        for (&(_, v), &at) in row.iter().zip(&pattern.equality[e]) {
            values[at] += v;
        }
    }
    let unregularised = values.clone();
    for &at in &pattern.diagonal[..n] {
        values[at] += STATIC_REGULARISATION;
    }
    for &at in &pattern.diagonal[n..] {
        values[at] -= STATIC_REGULARISATION;
    }
    if !values.iter().all(|v| v.is_finite()) {
        return None;
    }
    let factor = match previous {
        Some(mut f) => {
            let all: Vec<usize> = (0..values.len()).collect();
            f.update_values(&all, values);
            f.refactor().ok()?;
            f
        }
        None => new_factorisation(&pattern.matrix, n, None)?,
    };
    Some(System {
        factor,
        values: unregularised,
    })
}

fn amax(v: &[f64]) -> f64 {
    v.iter().fold(0.0_f64, |m, x| m.max(x.abs()))
}

/// The largest step keeping `v + α dv >= 0` (infinite where no entry decreases).
fn max_step(v: &[f64], dv: &[f64]) -> f64 {
    v.iter()
        .zip(dv)
        .filter(|(_, d)| **d < 0.0)
        .map(|(x, d)| -x / d)
        .fold(f64::INFINITY, f64::min)
}

/// Solves `qp` to relative tolerance `tol`: each residual within `tol` times the largest of
/// its terms and 1 + the data's (Clarabel's test: the dual residual `P x + g + A_E'y + G'z`
/// against `1 + |g|∞`, `|Px|∞`, `|A_E'y|∞` and `|G'z|∞`, the primal ones against `1 + |b|∞`,
/// `|A_E x|∞`, `|G x|∞` and `|s|∞`: rounding in a sum of large terms is no error of the
/// solution), and the duality gap `s'z` within `tol (1 + |g'x + x'Px/2|)`.
pub fn solve(qp: &SparseQp, tol: f64) -> Result<QpSolution, QpFailure> {
    solve_predicted(qp, tol, None)
}

/// As [`solve`], trying first the active set `guess` (a nearby problem's
/// [`QpSolution::active`], such as the last subproblem's in an SQP): the equality-constrained
/// problem with those inequalities held as equalities is solved by one factorisation, and its
/// solution is taken where it passes [`solve`]'s own test on the whole problem. Where it does
/// not, the rows it violates join the set and those with a negative multiplier leave it (the
/// primal-dual active-set method of Hintermüller, Ito and Kunisch, 2002), for at most
/// 8 solves (`PREDICTION_PASSES`); then the interior-point method solves it from its standard
/// start. A guess of the wrong size is ignored.
pub fn solve_predicted(
    qp: &SparseQp,
    tol: f64,
    guess: Option<&ActiveSet>,
) -> Result<QpSolution, QpFailure> {
    let n = qp.gradient.len();
    let ne = qp.equalities;
    let m = qp.rows.len();
    let finite = |v: &f64| v.is_finite();
    if ne > m
        || qp.rhs.len() != m
        || qp.lower.len() != n
        || qp.upper.len() != n
        || !qp.gradient.iter().all(finite)
        || !qp.rhs.iter().all(finite)
        || qp
            .hessian
            .iter()
            .any(|&(r, c, v)| r >= n || c >= n || !v.is_finite())
        || qp
            .rows
            .iter()
            .flatten()
            .any(|&(c, v)| c >= n || !v.is_finite())
        || qp.lower.iter().zip(qp.upper).any(|(l, u)| {
            l.is_nan() || u.is_nan() || l > u || *l == f64::INFINITY || *u == f64::NEG_INFINITY
        })
    {
        return Err(QpFailure::Malformed);
    }
    // Each row's entries by column, a column once (the outer products below assume it).
    let merged: Vec<Vec<(usize, f64)>> = qp
        .rows
        .iter()
        .map(|row| {
            let mut row = row.clone();
            row.sort_by_key(|e| e.0);
            row.dedup_by(|later, kept| {
                let same = later.0 == kept.0;
                if same {
                    kept.1 += later.1;
                }
                same
            });
            row
        })
        .collect();
    let qp = &SparseQp {
        rows: &merged,
        ..*qp
    };
    let ops = Operators::new(qp);
    let mut passes = 0;
    if let Some(guess) =
        guess.filter(|g| g.rows.len() == m && g.lower.len() == n && g.upper.len() == n)
    {
        let (solved, spent) = predicted(&ops, guess, tol);
        if let Some(solution) = solved {
            return Ok(solution);
        }
        passes = spent;
    }
    interior_point(&ops, tol).map(|solution| QpSolution {
        predicted_passes: passes,
        ..solution
    })
}

/// How many equality-constrained solves a predicted active set gets ([`solve_predicted`]),
/// and how many changes of the set a pass may make without making fewer than the last one
/// (a few rows of nearly dependent constraints leave one at a time). Measured on the 40
/// generated 100-point paths (`examples/formulations --banded`): with at most 3 passes and no
/// such allowance 14 of a 2R path's 25 subproblems were predicted; with these, 2R seed 1's 15
/// of 25 and 3R seed 15's 12 of 22 (4 of 22 without the allowance).
const PREDICTION_PASSES: usize = 8;
const SMALL_CHANGES: usize = 3;

/// A first pass whose primal residual (relative, as in [`solve`]) is above this ends the
/// prediction. Measured on the 40 paths' 1 335 predictions (530 successful in 1 017 passes,
/// 805 going on to the interior-point method after 1 629): it spares 660 of those 1 629
/// passes and loses 9 successes (1e-1: 638 and 9; 1e-3: 687 and 23).
const FAR_GUESS_PRIMAL: f64 = 1e-2;

/// Static regularisation of the equality-constrained KKT matrix (dimensionless): smaller than
/// the condensed system's, as its refinement converges at a rate of about this times the
/// matrix's inverse (1e-8 left a 2R path's last subproblems at 1.7e-10 after four passes and
/// the SQP stalled short of its tolerances; 1e-10 and 1e-12 reach 1e-15).
const PREDICTED_REGULARISATION: f64 = 1e-10;

/// An inequality of an interior-point solution counts as active where its multiplier exceeds
/// its slack and this fraction of the largest multiplier (dimensionless): nearly degenerate
/// rows (both small) otherwise enter the next prediction, with multipliers of the wrong sign
/// that the passes then remove one by one (3R seed 12: 3 of 54 subproblems predicted with no
/// floor, 37 with 1e-5; at 1e-4 2R seed 1 falls from 15 to 6).
const ACTIVE_FLOOR: f64 = 1e-5;

/// The residuals at `(x, y, z, s)` and how they compare with the tolerance (see [`solve`]).
struct Residuals {
    r_d: Vec<f64>,
    r_e: Vec<f64>,
    r_i: Vec<f64>,
    gap: f64,
    dual_scale: f64,
    primal_scale: f64,
    /// The largest primal residual, relative to its scale.
    primal: f64,
    /// The larger of the dual residual and the gap, relative to their scales.
    dual: f64,
}

impl Residuals {
    fn within(&self, tol: f64) -> bool {
        self.primal <= tol && self.dual <= tol
    }
}

impl<'q, 'a> Operators<'q, 'a> {
    /// `G`, `h` and `A_E` of `qp` (its rows merged: a column once per row).
    fn new(qp: &'q SparseQp<'a>) -> Self {
        let n = qp.gradient.len();
        let ne = qp.equalities;
        let mut inequalities: Vec<Inequality> = (ne..qp.rows.len()).map(Inequality::Row).collect();
        let mut h: Vec<f64> = qp.rhs[ne..].to_vec();
        for j in 0..n {
            if qp.lower[j].is_finite() {
                inequalities.push(Inequality::Lower(j));
                h.push(-qp.lower[j]);
            }
        }
        for j in 0..n {
            if qp.upper[j].is_finite() {
                inequalities.push(Inequality::Upper(j));
                h.push(qp.upper[j]);
            }
        }
        let mut g = Csr::default();
        for &k in &inequalities {
            match k {
                Inequality::Row(r) => g.push(&qp.rows[r]),
                Inequality::Lower(j) => g.push(&[(j, -1.0)]),
                Inequality::Upper(j) => g.push(&[(j, 1.0)]),
            }
        }
        let mut a_e = Csr::default();
        for row in &qp.rows[..ne] {
            a_e.push(row);
        }
        let g_scale = 1.0 + amax(qp.gradient);
        let b_scale = 1.0 + amax(qp.rhs).max(amax(&h));
        Operators {
            qp,
            n,
            inequalities,
            h,
            g,
            a_e,
            g_scale,
            b_scale,
        }
    }

    /// The residuals at `(x, y, z, s)`; `None` where one of them, the gap or the objective is
    /// not finite.
    fn residuals(&self, x: &[f64], y: &[f64], z: &[f64], s: &[f64]) -> Option<Residuals> {
        let (qp, n) = (self.qp, self.n);
        let mut px = vec![0.0; n];
        self.add_p_times(x, &mut px);
        let mut ay = vec![0.0; n];
        self.add_equality_transpose(y, &mut ay);
        let mut gz = vec![0.0; n];
        self.add_g_transpose(z, &mut gz);
        let r_d: Vec<f64> = (0..n)
            .map(|j| qp.gradient[j] + px[j] + ay[j] + gz[j])
            .collect();
        let dual_scale = self.g_scale.max(amax(&px)).max(amax(&ay)).max(amax(&gz));
        let ax = self.equality_times(x);
        let r_e: Vec<f64> = ax
            .iter()
            .zip(&qp.rhs[..qp.equalities])
            .map(|(a, b)| a - b)
            .collect();
        let gx = self.g_times(x);
        let primal_scale = self.b_scale.max(amax(&ax)).max(amax(&gx)).max(amax(s));
        let r_i: Vec<f64> = gx
            .iter()
            .zip(s)
            .zip(&self.h)
            .map(|((g, s), h)| g + s - h)
            .collect();
        let gap: f64 = s.iter().zip(z).map(|(a, b)| a * b).sum();
        let objective: f64 = qp
            .gradient
            .iter()
            .zip(x)
            .zip(&px)
            .map(|((g, x), p)| g * x + 0.5 * x * p)
            .sum();
        // `amax` passes over NaN: a residual that overflowed must not read as small.
        let finite = r_d.iter().chain(&r_e).chain(&r_i).all(|v| v.is_finite());
        if !(finite && gap.is_finite() && objective.is_finite()) {
            return None;
        }
        let primal = amax(&r_e).max(amax(&r_i)) / primal_scale;
        let dual = (amax(&r_d) / dual_scale).max(gap / (1.0 + objective.abs()));
        Some(Residuals {
            r_d,
            r_e,
            r_i,
            gap,
            dual_scale,
            primal_scale,
            primal,
            dual,
        })
    }
}

/// The predicted active set's passes (see [`solve_predicted`]): the solution if one passes,
/// and how many solves were spent.
fn predicted(ops: &Operators, guess: &ActiveSet, tol: f64) -> (Option<QpSolution>, usize) {
    let (qp, n) = (ops.qp, ops.n);
    let ne = qp.equalities;
    let mi = ops.h.len();
    let mut working: Vec<bool> = ops
        .inequalities
        .iter()
        .map(|&k| match k {
            Inequality::Row(r) => guess.rows[r],
            Inequality::Lower(j) => guess.lower[j],
            Inequality::Upper(j) => guess.upper[j],
        })
        .collect();
    // Each inequality's largest coefficient: its multiplier's weight in the dual residual.
    let row_scale: Vec<f64> = ops
        .g
        .start
        .windows(2)
        .map(|w| amax(&ops.g.value[w[0]..w[1]]))
        .collect();
    let accuracy = 0.1 * tol * ops.g_scale.min(ops.b_scale);
    let mut known = guess.ordering.clone();
    let mut last_changes = usize::MAX;
    for pass in 1..=PREDICTION_PASSES {
        let active: Vec<usize> = (0..mi).filter(|&k| working[k]).collect();
        // The equality-constrained problem's KKT matrix, upper triangle, unknowns
        // `[x; y_E; z_active]`, every diagonal place present (the regularisation's).
        let dim = n + ne + active.len();
        let mut triplets: Vec<(usize, usize, f64)> = qp
            .hessian
            .iter()
            .map(|&(r, c, v)| (r.min(c), r.max(c), v))
            .collect();
        triplets.extend((0..dim).map(|i| (i, i, 0.0)));
        for (e, row) in qp.rows[..ne].iter().enumerate() {
            triplets.extend(row.iter().map(|&(j, v)| (j, n + e, v)));
        }
        for (a, &k) in active.iter().enumerate() {
            let (from, to) = (ops.g.start[k], ops.g.start[k + 1]);
            triplets.extend((from..to).map(|p| (ops.g.column[p], n + ne + a, ops.g.value[p])));
        }
        let matrix = sqp::csc_from_triplets(dim, dim, &triplets);
        let mut regularised = matrix.clone();
        for i in 0..dim {
            // The diagonal is each column's last entry (rows ascend, the triangle is upper).
            regularised.nzval[matrix.colptr[i + 1] - 1] += if i < n {
                PREDICTED_REGULARISATION
            } else {
                -PREDICTED_REGULARISATION
            };
        }
        let same = known
            .take()
            .filter(|k| k.colptr == regularised.colptr && k.rowval == regularised.rowval);
        let Some(factor) = new_factorisation(&regularised, n, same.map(|k| k.perm)) else {
            return (None, pass);
        };
        known = Some(KktOrdering {
            colptr: regularised.colptr.clone(),
            rowval: regularised.rowval.clone(),
            perm: factor.perm.clone(),
        });
        let mut system = System {
            factor,
            values: matrix.nzval.clone(),
        };
        let mut rhs: Vec<f64> = qp.gradient.iter().map(|v| -v).collect();
        rhs.extend_from_slice(&qp.rhs[..ne]);
        rhs.extend(active.iter().map(|&k| ops.h[k]));
        let Some(sol) = system.solve(&matrix, &rhs, accuracy) else {
            return (None, pass);
        };
        let x = sol[..n].to_vec();
        let y = sol[n..n + ne].to_vec();
        let mut z = vec![0.0; mi];
        for (a, &k) in active.iter().enumerate() {
            z[k] = sol[n + ne + a];
        }
        let gx = ops.g_times(&x);
        let s: Vec<f64> = (0..mi).map(|k| (ops.h[k] - gx[k]).max(0.0)).collect();
        // A multiplier below zero by rounding counts as zero (the residuals judge the rest).
        let z_plus: Vec<f64> = z.iter().map(|v| v.max(0.0)).collect();
        let Some(res) = ops.residuals(&x, &y, &z_plus, &s) else {
            return (None, pass);
        };
        if res.within(tol) {
            let solved = solution(ops, x, y, z_plus, &s, (0, pass), known);
            return (
                Some(QpSolution {
                    predicted: true,
                    ..solved
                }),
                pass,
            );
        }
        let mut changes = 0;
        for k in 0..mi {
            let leaves = working[k] && -z[k] * row_scale[k] > tol * res.dual_scale;
            let joins = !working[k] && gx[k] - ops.h[k] > tol * res.primal_scale;
            if leaves || joins {
                working[k] = !working[k];
                changes += 1;
            }
        }
        if changes == 0 {
            // The set is consistent (no row violated, no multiplier negative, beyond the
            // tolerance): what is left is the equality-constrained solve's own accuracy, which
            // the KKT matrix's conditioning bounds as it bounds the interior-point method's.
            let solved = res.primal <= REDUCED_DUAL_ACCURACY * tol
                && res.dual <= REDUCED_DUAL_ACCURACY * tol;
            return (
                solved.then(|| QpSolution {
                    predicted: true,
                    ..solution(ops, x, y, z_plus, &s, (0, pass), known)
                }),
                pass,
            );
        }
        // The method converges where the guess is near (the changes shrink pass by pass); where
        // they do not, or the first pass leaves rows far outside, the guess is far and the
        // interior-point method does better.
        let far = pass == 1 && res.primal > FAR_GUESS_PRIMAL;
        if far || (changes >= last_changes && changes > SMALL_CHANGES) {
            return (None, pass);
        }
        last_changes = changes;
    }
    (None, PREDICTION_PASSES)
}

/// A new LDL' factorisation of `matrix` in the order `perm` (AMD's where `None`),
/// quasi-definite with the first `n` pivots positive and the others negative.
fn new_factorisation(
    matrix: &CscMatrix<f64>,
    n: usize,
    perm: Option<Vec<usize>>,
) -> Option<QDLDLFactorisation<f64>> {
    let signs: Vec<i8> = (0..matrix.n).map(|i| if i < n { 1 } else { -1 }).collect();
    let mut settings = QDLDLSettingsBuilder::default();
    settings.Dsigns(signs).regularize_enable(true);
    if let Some(perm) = perm {
        settings.perm(perm);
    }
    QDLDLFactorisation::new(matrix, Some(settings.build().ok()?)).ok()
}

/// The interior-point method from the standard start (see the module's documentation).
fn interior_point(ops: &Operators, tol: f64) -> Result<QpSolution, QpFailure> {
    let (qp, n) = (ops.qp, ops.n);
    let ne = qp.equalities;
    let general: Vec<usize> = (ne..qp.rows.len()).collect();
    let mi = ops.h.len();
    let b_e = &qp.rhs[..ne];
    let mut pattern = Pattern::new(qp, n, &general);

    // The start (CVXOPT's): the least-squares point of `G x + s = h` (`w = 1`), then slacks and
    // multipliers shifted into the positive orthant.
    let mut system = factor(ops, &mut pattern, &general, &vec![1.0; mi], None)
        .ok_or(QpFailure::Factorisation)?;
    let mut rhs: Vec<f64> = qp.gradient.iter().map(|v| -v).collect();
    ops.add_g_transpose(&ops.h, &mut rhs);
    rhs.extend_from_slice(b_e);
    let start = system
        .solve(&pattern.matrix, &rhs, 0.1 * tol)
        .ok_or(QpFailure::NotConverged)?;
    let mut x = start[..n].to_vec();
    let mut y = start[n..].to_vec();
    let gx = ops.g_times(&x);
    let residual: Vec<f64> = ops.h.iter().zip(&gx).map(|(h, g)| h - g).collect();
    let shifted = |v: Vec<f64>| -> Vec<f64> {
        let least = v.iter().copied().fold(f64::INFINITY, f64::min);
        if least > 0.0 {
            v
        } else {
            v.iter().map(|x| x + 1.0 - least).collect()
        }
    };
    let mut s = shifted(residual.clone());
    let mut z = shifted(residual.iter().map(|v| -v).collect());

    let mut previous = Some(system.factor);
    let mut best: Option<Best> = None;
    for iteration in 0..MAX_ITERATIONS {
        let Some(res) = ops.residuals(&x, &y, &z, &s) else {
            break;
        };
        if res.within(tol) {
            return Ok(solution(ops, x, y, z, &s, (iteration, 0), None));
        }
        let (primal, dual) = (res.primal, res.dual);
        // The best iterate with the primal residuals at the tolerance, for a run that stalls.
        if primal <= tol && best.as_ref().is_none_or(|b: &Best| dual < b.dual) {
            best = Some(Best {
                dual,
                at: iteration,
                x: x.clone(),
                y: y.clone(),
                z: z.clone(),
                s: s.clone(),
            });
        }
        if let Some(b) = best
            .as_ref()
            .filter(|b| iteration >= b.at + STALL_ITERATIONS)
        {
            // The condensed system's conditioning (weights `z/s` of 1e12 and more on the active
            // rows) bounds the dual residual's accuracy near the end.
            if b.dual <= REDUCED_DUAL_ACCURACY * tol {
                let b = best.take().expect("just matched");
                return Ok(solution(ops, b.x, b.y, b.z, &b.s, (iteration, 0), None));
            }
            return Err(QpFailure::NotConverged);
        }
        let Residuals {
            r_d, r_e, r_i, gap, ..
        } = &res;
        let mu = if mi > 0 { gap / mi as f64 } else { 0.0 };
        let accuracy = 0.1 * tol * res.dual_scale.min(res.primal_scale);
        let w: Vec<f64> = z.iter().zip(&s).map(|(z, s)| z / s).collect();
        // A failure from here on ends the run with the best iterate, if there is one.
        let Some(mut system) = factor(ops, &mut pattern, &general, &w, previous.take()) else {
            break;
        };
        // The Newton direction for complementarity target `r_c` (`s∘z` less the target).
        let direction = |system: &mut System, r_c: &[f64]| -> Option<[Vec<f64>; 4]> {
            // t = S⁻¹ (Z r_i - r_c)
            let t: Vec<f64> = (0..mi).map(|k| (z[k] * r_i[k] - r_c[k]) / s[k]).collect();
            let mut top: Vec<f64> = r_d.iter().map(|v| -v).collect();
            let mut gt = vec![0.0; n];
            ops.add_g_transpose(&t, &mut gt);
            top.iter_mut().zip(&gt).for_each(|(a, b)| *a -= b);
            top.extend(r_e.iter().map(|v| -v));
            let sol = system.solve(&pattern.matrix, &top, accuracy)?;
            let dx = sol[..n].to_vec();
            let dy = sol[n..].to_vec();
            let gdx = ops.g_times(&dx);
            let dz: Vec<f64> = (0..mi).map(|k| t[k] + w[k] * gdx[k]).collect();
            let ds: Vec<f64> = (0..mi).map(|k| -r_i[k] - gdx[k]).collect();
            Some([dx, dy, dz, ds])
        };
        // Predictor: the affine-scaling direction.
        let r_c: Vec<f64> = s.iter().zip(&z).map(|(a, b)| a * b).collect();
        let Some([_, _, dz_a, ds_a]) = direction(&mut system, &r_c) else {
            break;
        };
        let alpha_a = max_step(&s, &ds_a).min(max_step(&z, &dz_a)).min(1.0);
        let mu_a = if mi > 0 {
            (0..mi)
                .map(|k| (s[k] + alpha_a * ds_a[k]) * (z[k] + alpha_a * dz_a[k]))
                .sum::<f64>()
                / mi as f64
        } else {
            0.0
        };
        let sigma = if mu > 0.0 {
            (mu_a / mu).clamp(0.0, 1.0).powi(3)
        } else {
            0.0
        };
        // Corrector: centring and Mehrotra's second-order term.
        let r_c: Vec<f64> = (0..mi)
            .map(|k| s[k] * z[k] + ds_a[k] * dz_a[k] - sigma * mu)
            .collect();
        let Some([dx, dy, dz, ds]) = direction(&mut system, &r_c) else {
            break;
        };
        let alpha = (STEP_TO_BOUNDARY * max_step(&s, &ds).min(max_step(&z, &dz))).min(1.0);
        for (v, d) in x.iter_mut().zip(&dx) {
            *v += alpha * d;
        }
        for (v, d) in y.iter_mut().zip(&dy) {
            *v += alpha * d;
        }
        for (v, d) in z.iter_mut().zip(&dz) {
            *v += alpha * d;
        }
        for (v, d) in s.iter_mut().zip(&ds) {
            *v += alpha * d;
        }
        if !x
            .iter()
            .chain(&y)
            .chain(&z)
            .chain(&s)
            .all(|v| v.is_finite())
        {
            break;
        }
        previous = Some(system.factor);
    }
    match best {
        Some(b) if b.dual <= REDUCED_DUAL_ACCURACY * tol => {
            Ok(solution(ops, b.x, b.y, b.z, &b.s, (b.at, 0), None))
        }
        _ => Err(QpFailure::NotConverged),
    }
}

/// An iterate kept in case the run stalls.
struct Best {
    /// Its dual residual and gap, relative (as in [`solve`]).
    dual: f64,
    at: usize,
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    s: Vec<f64>,
}

/// The solution at `(x, y, z)` with slacks `s`: the rows' multipliers (`z` in
/// `ops.inequalities` order, the general rows first), and as active the inequalities whose
/// multiplier exceeds their slack.
fn solution(
    ops: &Operators,
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    s: &[f64],
    (iterations, predicted_passes): (usize, usize),
    ordering: Option<KktOrdering>,
) -> QpSolution {
    let n = ops.n;
    let m = ops.qp.rows.len();
    let mut row_multipliers = y;
    row_multipliers.resize(m, 0.0);
    let mut lower_multipliers = vec![0.0; n];
    let mut upper_multipliers = vec![0.0; n];
    let mut active = ActiveSet {
        rows: vec![false; m],
        lower: vec![false; n],
        upper: vec![false; n],
        ordering,
    };
    let zmax = amax(&z);
    for ((&k, &zk), &sk) in ops.inequalities.iter().zip(&z).zip(s) {
        let on = zk > sk && zk > ACTIVE_FLOOR * zmax;
        match k {
            Inequality::Row(r) => {
                row_multipliers[r] = zk;
                active.rows[r] = on;
            }
            Inequality::Lower(j) => {
                lower_multipliers[j] = zk;
                active.lower[j] = on;
            }
            Inequality::Upper(j) => {
                upper_multipliers[j] = zk;
                active.upper[j] = on;
            }
        }
    }
    QpSolution {
        x,
        predicted: false,
        row_multipliers,
        lower_multipliers,
        upper_multipliers,
        iterations,
        predicted_passes,
        active,
    }
}
