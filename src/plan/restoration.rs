//! The feasibility restoration problem of the interior-point solver ([`super::interior`]):
//! IPOPT's (Wächter & Biegler 2006, §3.3), posed as one more [`Nlp`] that the same solver
//! minimises.
//!
//! Where the filter line search finds no acceptable step from `x_R`, the solver looks for a
//! point closer to feasibility by
//!
//! ```text
//! minimise ρ Σ (p + n) + ζ/2 |D_R (x - x_R)|²
//! subject to c_E(x) - p_E + n_E = 0,   c_I(x) - p_I <= 0,   p, n >= 0, the bounds on x
//! ```
//!
//! with `ρ = 1000`, `ζ = sqrt(μ)` and `D_R = diag(min(1, 1/|x_R|))`: the constraints relaxed by
//! nonnegative variables whose sum is the ℓ1 infeasibility, kept near `x_R` by the proximal term.
//! An inequality needs only the one relaxation `p_I`, since its violation has one sign. The
//! solver stops the restoration as soon as its `x` (with the slacks it implies) is acceptable to
//! the original problem's filter and has cut the infeasibility by [`RESTORED`]; a restoration
//! that converges without that has found a local minimum of infeasibility, and the solve stops
//! there (`Stalled`), as IPOPT's does.
//!
//! Variables: `x` (the problem's `n`), then `p_E`, `n_E` (one each per equality), then `p_I`
//! (one per inequality). Constraints: one per constraint of the problem, in its order.

use nalgebra::{DMatrix, DVector};

use crate::plan::sqp::{HessianBlock, Nlp, SparseRows};

/// `ρ`: the weight of the relaxations (IPOPT's `resto_penalty_parameter`).
pub(crate) const PENALTY: f64 = 1000.0;

/// The restoration ends once the infeasibility is below this fraction of where it started
/// (IPOPT's `required_infeasibility_reduction`, κ_resto) and the filter accepts the point.
pub(crate) const RESTORED: f64 = 0.9;

/// The restoration problem of `problem` at `reference` (`x_R`).
pub(crate) struct Restoration<'a> {
    problem: &'a dyn Nlp,
    n: usize,
    ne: usize,
    mi: usize,
    reference: Vec<f64>,
    /// `ζ D_R²`, per variable of `x`.
    proximal: Vec<f64>,
}

impl<'a> Restoration<'a> {
    /// The problem at `reference`, for barrier `mu` (the proximal weight `ζ = sqrt(μ)`), with
    /// `m` constraints.
    pub(crate) fn new(problem: &'a dyn Nlp, reference: &[f64], mu: f64, m: usize) -> Self {
        let ne = problem.num_equalities().min(m);
        let zeta = mu.sqrt();
        let proximal = reference
            .iter()
            .map(|v| {
                let d = (1.0 / v.abs()).min(1.0);
                zeta * d * d
            })
            .collect();
        Self {
            problem,
            n: reference.len(),
            ne,
            mi: m - ne,
            reference: reference.to_vec(),
            proximal,
        }
    }

    /// The restoration's start: `x_R`, and each relaxation at the value that makes its row
    /// feasible and the barrier problem (for `mu`) stationary in it: for an equality with
    /// value `c`, `p - n = c` and `ρ = μ/p + μ/n` (IPOPT's closed form); for an inequality
    /// `p - s = c` with its slack `s` and `ρ = μ/p + μ/s`. Returns the point and the slacks of
    /// the inequalities.
    pub(crate) fn start(&self, c: &[f64], mu: f64) -> (Vec<f64>, Vec<f64>) {
        let mut x = self.reference.clone();
        let (mut p, mut nn) = (Vec::with_capacity(self.ne), Vec::with_capacity(self.ne));
        for &ce in &c[..self.ne] {
            let (pe, ne) = relaxation(ce, mu, 2.0 * PENALTY);
            p.push(pe);
            nn.push(ne);
        }
        let mut slacks = Vec::with_capacity(self.mi);
        let mut p_i = Vec::with_capacity(self.mi);
        for &ci in &c[self.ne..] {
            let (pi, s) = relaxation(ci, mu, PENALTY);
            p_i.push(pi);
            slacks.push(s);
        }
        x.extend(p);
        x.extend(nn);
        x.extend(p_i);
        (x, slacks)
    }
}

/// The positive pair `(p, q)` with `p - q = c` and `μ/p + μ/q = k`: the roots of
/// `k q² + (kc - 2μ) q - μc = 0` and its mirror, each in the form without cancellation (a
/// difference of nearly equal terms is rewritten through the conjugate, so a row violated by
/// 1e3 at `μ = 1e-9` still gets a positive relaxation of about `μ/k`).
fn relaxation(c: f64, mu: f64, k: f64) -> (f64, f64) {
    // sqrt(k²c² + 4μ²) without overflow: a row violated by 1e200 still gets its pair.
    let r = (k * c).hypot(2.0 * mu);
    // (b + r) / 2k, where r² - b² = d: through (r² - b²) / (r - b) when b < 0.
    let half = |b: f64, d: f64| {
        if b >= 0.0 {
            (b + r) / (2.0 * k)
        } else {
            d / (2.0 * k * (r - b))
        }
    };
    let d = 4.0 * mu * k * c;
    (half(2.0 * mu + k * c, -d), half(2.0 * mu - k * c, d))
}

impl Nlp for Restoration<'_> {
    fn num_vars(&self) -> usize {
        self.n + 2 * self.ne + self.mi
    }

    fn lower_bounds(&self) -> Vec<f64> {
        let mut lower = self.problem.lower_bounds();
        lower.resize(self.num_vars(), 0.0);
        lower
    }

    fn objective(&self, x: &[f64]) -> f64 {
        let relaxations: f64 = x[self.n..].iter().sum();
        let proximal: f64 = (0..self.n)
            .map(|j| self.proximal[j] * (x[j] - self.reference[j]).powi(2))
            .sum();
        PENALTY * relaxations + 0.5 * proximal
    }

    fn gradient(&self, x: &[f64]) -> DVector<f64> {
        DVector::from_iterator(
            self.num_vars(),
            (0..self.num_vars()).map(|j| {
                if j < self.n {
                    self.proximal[j] * (x[j] - self.reference[j])
                } else {
                    PENALTY
                }
            }),
        )
    }

    fn constraints(&self, x: &[f64]) -> Vec<f64> {
        let (n, ne) = (self.n, self.ne);
        let mut c = self.problem.constraints(&x[..n]);
        for (e, v) in c[..ne].iter_mut().enumerate() {
            *v += -x[n + e] + x[n + ne + e];
        }
        for (i, v) in c[ne..].iter_mut().enumerate() {
            *v -= x[n + 2 * ne + i];
        }
        c
    }

    fn num_equalities(&self) -> usize {
        self.ne
    }

    fn jacobian(&self, x: &[f64], rows: &[usize]) -> SparseRows {
        let (n, ne) = (self.n, self.ne);
        let jac = self.problem.jacobian(&x[..n], rows);
        let mut out = SparseRows::with_empty_rows(0, jac.num_entries() + 2 * jac.len());
        for (row, &r) in jac.iter().zip(rows) {
            let elastic: &[(usize, f64)] = if r < ne {
                &[(n + r, -1.0), (n + ne + r, 1.0)]
            } else {
                &[(n + ne + r, -1.0)]
            };
            out.push(row.iter().chain(elastic).copied());
        }
        out
    }

    /// The constraints' curvature alone (the problem's Lagrangian less its objective's
    /// Hessian, `H(x, λ) - H(x, 0)`: the restoration's objective replaces `f`), and the
    /// proximal term's diagonal.
    fn lagrangian_hessian(&self, x: &[f64], multipliers: &[f64]) -> Option<Vec<HessianBlock>> {
        let x = &x[..self.n];
        let mut blocks = self.problem.lagrangian_hessian(x, multipliers)?;
        let zero = vec![0.0; multipliers.len()];
        let objective = self.problem.lagrangian_hessian(x, &zero)?;
        blocks.extend(objective.into_iter().map(|b| HessianBlock {
            vars: b.vars,
            values: -b.values,
        }));
        blocks.extend(
            self.proximal
                .iter()
                .enumerate()
                .filter(|e| *e.1 != 0.0)
                .map(|(j, &w)| HessianBlock {
                    vars: vec![j],
                    values: DMatrix::from_element(1, 1, w),
                }),
        );
        Some(blocks)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative agreement of the pair's two equations (dimensionless): rounding.
    const PAIR_TOL: f64 = 1e-12;

    #[test]
    fn the_start_relaxations_are_positive_and_solve_their_equations() {
        // From rows that hold by far to rows violated by far, at barriers from the end of a
        // solve to its start: p - q = c and μ/p + μ/q = k, both positive.
        for &c in &[-1e200, -1e3, -1.0, -1e-6, 0.0, 1e-9, 1e-3, 1.0, 1e3, 1e200] {
            for &mu in &[1e-10, 1e-6, 1e-2, 1.0] {
                for &k in &[PENALTY, 2.0 * PENALTY] {
                    let (p, q) = relaxation(c, mu, k);
                    assert!(p > 0.0 && q > 0.0, "c {c}, μ {mu}: p {p}, q {q}");
                    let gap = (p - q - c).abs() / c.abs().max(p).max(q);
                    let stationary = (mu / p + mu / q - k).abs() / k;
                    assert!(
                        gap <= PAIR_TOL && stationary <= PAIR_TOL,
                        "c {c}, μ {mu}, k {k}: p {p}, q {q}: {gap:e}, {stationary:e}"
                    );
                }
            }
        }
    }
}
