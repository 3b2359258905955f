//! A sequential quadratic programming (SQP) solver for smooth inequality-constrained problems
//!
//! ```text
//! minimise f(x)  subject to  c_i(x) = 0 (i < m_E),  c_i(x) <= 0 (m_E <= i < m),  x >= x_lo.
//! ```
//!
//! Each iteration linearises the equalities and the inequalities that are near-active
//! (`c_i >= -working_margin`) and solves the quadratic subproblem
//!
//! ```text
//! minimise g'd + d'Bd/2  subject to  c_E + J_E d = 0,  c_W + J_W d <= 0,  max(x_lo - x, -Δ) <= d <= Δ
//! ```
//!
//! with Clarabel, where `B` is a damped-BFGS (Powell) approximation of the Lagrangian's Hessian and
//! `Δ` a per-variable step bound relative to `|x|`. If the linearisation is inconsistent, an
//! elastic subproblem (one slack, penalised) is solved instead. Globalisation is a backtracking
//! line search on the exact l1 merit function `f + ν (Σ |c_E| + Σ max(0, c_I))`, with one second-order
//! correction step when the full step is rejected (against the Maratos effect).
//!
//! The solver knows nothing of arms or splines; its own tests solve textbook problems.
//! Outcomes are data ([`SqpStatus`]), with the KKT residuals of the final point.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};
use nalgebra::{DMatrix, DVector};

/// A smooth nonlinear program with equality constraints `c_i(x) = 0` (the first
/// [`num_equalities`](Nlp::num_equalities)), inequality constraints `c_i(x) <= 0` (the rest) and
/// lower bounds on `x`.
pub trait Nlp {
    /// Number of variables.
    fn num_vars(&self) -> usize;
    /// Lower bounds on the variables (may be `-inf`).
    fn lower_bounds(&self) -> Vec<f64>;
    /// Objective value.
    fn objective(&self, x: &[f64]) -> f64;
    /// Objective gradient.
    fn gradient(&self, x: &[f64]) -> DVector<f64>;
    /// All constraint values, the equalities first; feasible where every equality is 0 and
    /// every inequality `<= 0`. Scale them to order one.
    fn constraints(&self, x: &[f64]) -> Vec<f64>;
    /// How many of the constraints, from the first, are equalities (none by default).
    fn num_equalities(&self) -> usize {
        0
    }
    /// Jacobian rows (`rows.len() x num_vars`) of the constraints listed in `rows`.
    fn jacobian(&self, x: &[f64], rows: &[usize]) -> DMatrix<f64>;
}

/// Settings of [`solve`]; every field has its default in [`SqpSettings::default`].
#[derive(Clone, Debug)]
pub struct SqpSettings {
    /// Iteration limit (default 200).
    pub max_iterations: usize,
    /// Largest constraint violation a converged point may have (same units as `c`; 1e-10).
    pub feasibility_tol: f64,
    /// Largest stationarity and complementarity residual of a converged point, relative to
    /// `max(1, |∇f|∞)` (1e-9).
    pub kkt_tol: f64,
    /// Smallest step, relative to `max(1, |x|∞)`, below which the solver stops (1e-14).
    pub step_tol: f64,
    /// Constraints with `c_i >= -working_margin` enter the subproblem (0.5).
    pub working_margin: f64,
    /// Step bound per variable: `|d_i| <= max_relative_step * max(|x_i|, step_floor)` (0.5).
    pub max_relative_step: f64,
    /// See `max_relative_step` (1.0).
    pub step_floor: f64,
    /// Armijo constant of the line search (1e-4).
    pub armijo: f64,
    /// Smallest line-search step length before the solver reports a stall (1e-12).
    pub min_step_length: f64,
    /// Clarabel's gap and feasibility tolerances for the subproblems (1e-12).
    pub qp_tol: f64,
    /// Whether Clarabel refines each of its linear solves iteratively (true): costs about a
    /// fifth of the solve time, and matters only for tight `qp_tol`.
    pub qp_refinement: bool,
    /// Print one line per iteration to stderr (false).
    pub trace: bool,
    /// Wall-clock time after which the solver stops with [`SqpStatus::TimeLimit`] (none).
    pub deadline: Option<std::time::Instant>,
}

impl Default for SqpSettings {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            feasibility_tol: 1e-10,
            kkt_tol: 1e-9,
            step_tol: 1e-14,
            working_margin: 0.5,
            max_relative_step: 0.5,
            step_floor: 1.0,
            armijo: 1e-4,
            min_step_length: 1e-12,
            qp_tol: 1e-12,
            qp_refinement: true,
            trace: false,
            deadline: None,
        }
    }
}

/// How [`solve`] ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SqpStatus {
    /// A KKT point within the tolerances.
    Converged,
    /// The linearised constraints stayed inconsistent at a point where the violation could not
    /// be reduced further: locally infeasible.
    Infeasible,
    /// The iteration limit was reached.
    MaxIterations,
    /// No progress was possible (line search or subproblem failure, or a point where the
    /// problem cannot be evaluated) before the KKT tolerances were met.
    Stalled,
    /// The wall-clock deadline passed.
    TimeLimit,
}

/// First-order optimality residuals of a point with its multiplier estimates.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct KktResiduals {
    /// |∇f + J'λ - μ|∞ / max(1, |∇f|∞).
    pub stationarity: f64,
    /// max(0, max c_i, max(x_lo - x)).
    pub feasibility: f64,
    /// max |λ_i c_i| and |μ_i (x_i - x_lo,i)|, relative as stationarity.
    pub complementarity: f64,
}

/// The result of [`solve`].
#[derive(Clone, Debug)]
pub struct SqpReport {
    /// How it ended.
    pub status: SqpStatus,
    /// Final point.
    pub x: Vec<f64>,
    /// Objective at `x`.
    pub objective: f64,
    /// Constraint multipliers (one per constraint; zero where not in the last subproblem).
    pub multipliers: Vec<f64>,
    /// Multipliers of the lower bounds.
    pub bound_multipliers: Vec<f64>,
    /// KKT residuals at `x`.
    pub kkt: KktResiduals,
    /// SQP iterations taken.
    pub iterations: usize,
    /// Quadratic subproblems solved.
    pub qp_solves: usize,
    /// The final quasi-Newton approximation of the Lagrangian's Hessian.
    pub hessian: DMatrix<f64>,
}

/// One quadratic subproblem's solution.
struct QpStep {
    d: DVector<f64>,
    /// Multipliers of the working constraints.
    lambda: Vec<f64>,
    /// Multipliers of the lower step bounds, and whether that bound is the variable's own.
    mu_lower: Vec<f64>,
    /// Elastic slack (0 when the linearisation is consistent).
    slack: f64,
}

/// Minimises `problem` from `x0` (which need not be feasible). `hessian`, if given, starts the
/// quasi-Newton approximation (for example from an earlier solve of a nearby problem).
pub fn solve(
    problem: &impl Nlp,
    x0: &[f64],
    hessian: Option<DMatrix<f64>>,
    settings: &SqpSettings,
) -> SqpReport {
    let n = problem.num_vars();
    let lower = problem.lower_bounds();
    let mut x: Vec<f64> = x0.iter().zip(&lower).map(|(&xi, &lo)| xi.max(lo)).collect();
    let mut f = problem.objective(&x);
    let mut g = problem.gradient(&x);
    let mut c = problem.constraints(&x);
    // The working margin starts wide and follows the size of the last step: a constraint far
    // below its bound cannot become active within a small step.
    let mut margin = settings.working_margin;
    let ne = problem.num_equalities();
    let mut working = working_set(&c, ne, margin);
    let mut jac = problem.jacobian(&x, &working);
    let evaluable = f.is_finite()
        && g.iter().all(|v| v.is_finite())
        && c.iter().all(|v| v.is_finite())
        && jac.iter().all(|v| v.is_finite());

    let g_scale = g.amax().max(1.0);
    let x_scale = x.iter().fold(settings.step_floor, |m, v| m.max(v.abs()));
    let initial_curvature = g_scale / (0.1 * x_scale);
    let mut hessian = hessian
        .filter(|h| h.nrows() == n)
        .unwrap_or_else(|| DMatrix::identity(n, n) * initial_curvature);
    let mut penalty = 1.0_f64;
    let mut out = SqpReport {
        status: SqpStatus::MaxIterations,
        x: vec![],
        objective: f,
        multipliers: vec![0.0; c.len()],
        bound_multipliers: vec![0.0; n],
        kkt: KktResiduals::default(),
        iterations: settings.max_iterations,
        qp_solves: 0,
        hessian: DMatrix::zeros(0, 0),
    };

    if !evaluable {
        // Nothing can be linearised at the start: report it, do not iterate on NaN.
        out.status = SqpStatus::Stalled;
        out.iterations = 0;
        out.x = x;
        out.hessian = hessian;
        return out;
    }
    for iteration in 0..settings.max_iterations {
        if settings
            .deadline
            .is_some_and(|d| std::time::Instant::now() >= d)
        {
            out.status = SqpStatus::TimeLimit;
            out.iterations = iteration;
            break;
        }
        let step_bounds = step_bounds(&x, &lower, settings);
        let rhs: Vec<f64> = working.iter().map(|&i| -c[i]).collect();
        out.qp_solves += 1;
        // The equalities are always in the working set, and first: its first `ne` rows.
        let Some(step) = solve_subproblem(
            &hessian,
            &g,
            &jac,
            &rhs,
            ne,
            &step_bounds,
            penalty,
            settings,
        ) else {
            out.status = SqpStatus::Stalled;
            out.iterations = iteration;
            break;
        };

        // Multipliers and KKT residuals at the current point.
        out.multipliers.iter_mut().for_each(|m| *m = 0.0);
        for (k, &i) in working.iter().enumerate() {
            // An equality's multiplier has either sign.
            out.multipliers[i] = if i < ne {
                step.lambda[k]
            } else {
                step.lambda[k].max(0.0)
            };
        }
        out.bound_multipliers = (0..n)
            .map(|i| {
                if step_bounds.lower_is_bound[i] {
                    step.mu_lower[i].max(0.0)
                } else {
                    0.0
                }
            })
            .collect();
        out.kkt = residuals(
            &g,
            &jac,
            &working,
            &out.multipliers,
            &out.bound_multipliers,
            &c,
            ne,
            &x,
            &lower,
        );
        let kkt = out.kkt;
        let step_norm = step.d.amax();
        if settings.trace {
            eprintln!(
                "it {iteration:3} f {f:.12} |d| {step_norm:.3e} stat {:.2e} feas {:.2e} compl {:.2e} slack {:.1e} W {} |B| {:.1e}",
                kkt.stationarity,
                kkt.feasibility,
                kkt.complementarity,
                step.slack,
                working.len(),
                hessian.amax()
            );
        }
        out.iterations = iteration;
        if kkt.feasibility <= settings.feasibility_tol
            && kkt.stationarity <= settings.kkt_tol
            && kkt.complementarity <= settings.kkt_tol
        {
            out.status = SqpStatus::Converged;
            break;
        }
        let x_norm = x.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
        if step_norm <= settings.step_tol * x_norm {
            out.status = if step.slack > settings.feasibility_tol {
                SqpStatus::Infeasible
            } else {
                SqpStatus::Stalled
            };
            break;
        }

        // Exact l1 merit function and its directional derivative along d.
        let lambda_max = step.lambda.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        // The elastic subproblem's multipliers are bounded by its weight, not estimates of the
        // problem's own: they do not raise the penalty.
        if step.slack == 0.0 {
            penalty = penalty.max(1.5 * lambda_max + 1e-3 * g_scale);
        }
        let total_violation = |cv: &[f64]| {
            cv.iter()
                .enumerate()
                .map(|(i, &v)| violation(i, v, ne))
                .sum::<f64>()
        };
        let merit = |fv: f64, cv: &[f64]| fv + penalty * total_violation(cv);
        let phi0 = merit(f, &c);
        // Merit changes below this are rounding noise: near a solution the predicted decrease
        // (second order in a step along the active constraints) falls below it, and a strict
        // test would stall the iteration short of the KKT tolerances.
        let noise = MERIT_NOISE * (1.0 + phi0.abs());
        let jd = &jac * &step.d;
        let linear_violation: f64 = jd
            .iter()
            .zip(&working)
            .map(|(jd, &i)| violation(i, c[i] + jd, ne))
            .sum();
        let slope = (g.dot(&step.d) + penalty * (linear_violation - total_violation(&c))).min(0.0);

        // Backtracking line search, with one second-order correction of the full step.
        let mut alpha = 1.0;
        let mut accepted = None;
        while alpha >= settings.min_step_length {
            // The subproblem's bounds hold to its tolerance only: clip onto the variables'
            // own bounds, so no trial point is ever outside them.
            let xt: Vec<f64> = x
                .iter()
                .zip(step.d.iter())
                .zip(&lower)
                .map(|((xi, di), lo)| (xi + alpha * di).max(*lo))
                .collect();
            let ft = problem.objective(&xt);
            let ct = problem.constraints(&xt);
            let mt = merit(ft, &ct);
            // A point where the problem is not finite is a failed trial, never an acceptance.
            if mt.is_finite() && mt <= phi0 + settings.armijo * alpha * slope + noise {
                accepted = Some((xt, ft, ct));
                break;
            }
            if alpha == 1.0 {
                // Second-order correction: the least-norm step p that zeroes the linearised
                // active constraints at x + d (variables on their bound held), d̂ = d + p.
                if let Some(p) = least_norm_correction(
                    &jac,
                    &working,
                    ne,
                    &step,
                    &ct,
                    &step_bounds,
                    &x,
                    &lower,
                    &step.d,
                ) {
                    let xs: Vec<f64> = x
                        .iter()
                        .zip(step.d.iter().zip(p.iter()))
                        .map(|(a, (b, c))| a + b + c)
                        .collect();
                    if xs
                        .iter()
                        .zip(&lower)
                        .all(|(v, lo)| v.is_finite() && *v >= *lo)
                    {
                        let fs = problem.objective(&xs);
                        let cs = problem.constraints(&xs);
                        let ms = merit(fs, &cs);
                        if ms.is_finite() && ms <= phi0 + settings.armijo * slope + noise {
                            accepted = Some((xs, fs, cs));
                            break;
                        }
                    }
                }
            }
            alpha *= 0.5;
        }
        let Some((x_new, f_new, c_new)) = accepted else {
            // No step reduces the merit function: a stationary point of the violation if the
            // linearisation was inconsistent, a numerical stall otherwise.
            out.status = if step.slack > settings.feasibility_tol {
                SqpStatus::Infeasible
            } else {
                SqpStatus::Stalled
            };
            break;
        };

        // The next working set; one Jacobian evaluation serves the BFGS update and the next
        // subproblem.
        let relative_step = x_new
            .iter()
            .zip(&x)
            .map(|(a, b)| (a - b).abs() / b.abs().max(settings.step_floor))
            .fold(0.0, f64::max);
        margin =
            (MARGIN_PER_STEP * relative_step).clamp(MIN_WORKING_MARGIN, settings.working_margin);
        let g_new = problem.gradient(&x_new);
        let working_new = working_set(&c_new, ne, margin);
        let old = working.len();
        let position: std::collections::HashMap<usize, usize> =
            working.iter().enumerate().map(|(k, &i)| (i, k)).collect();
        let mut rows = working.clone();
        rows.extend(working_new.iter().filter(|i| !position.contains_key(i)));
        let jac_all = problem.jacobian(&x_new, &rows);
        if !jac_all.iter().all(|v| v.is_finite()) || !g_new.iter().all(|v| v.is_finite()) {
            // Accepted, but not differentiable there: stop at the last good point.
            out.status = SqpStatus::Stalled;
            out.iterations = iteration + 1;
            break;
        }
        let lambda = DVector::from_iterator(old, working.iter().map(|&i| out.multipliers[i]));
        let s = DVector::from_iterator(n, x_new.iter().zip(&x).map(|(a, b)| a - b));
        let y = (&g_new + jac_all.rows(0, old).transpose() * &lambda)
            - (&g + jac.transpose() * &lambda);
        damped_bfgs_update(&mut hessian, &s, &y);
        if hessian.amax() > HESSIAN_RESET * initial_curvature {
            // Curvature this large comes from gradient changes over tiny steps (rounding, or a
            // constraint's Jacobian that is only piecewise smooth), not from the problem: it
            // shrinks the steps to nothing short of a KKT point (the stationarity residual is
            // then B d). Start the model afresh.
            hessian = DMatrix::identity(n, n) * initial_curvature;
        }

        let mut extra = old;
        let picks: Vec<usize> = working_new
            .iter()
            .map(|i| {
                position.get(i).copied().unwrap_or_else(|| {
                    extra += 1;
                    extra - 1
                })
            })
            .collect();
        jac = jac_all.select_rows(&picks);
        x = x_new;
        f = f_new;
        g = g_new;
        c = c_new;
        working = working_new;
    }
    out.x = x;
    out.objective = f;
    out.hessian = hessian;
    out
}

/// The BFGS model restarts from its initial scaled identity when an entry exceeds this many
/// times the initial curvature.
const HESSIAN_RESET: f64 = 1e6;

/// The working margin is this many times the last relative step...
const MARGIN_PER_STEP: f64 = 4.0;
/// ...and at least this (in units of the scaled constraints).
const MIN_WORKING_MARGIN: f64 = 0.05;

/// Least-norm correction `p = -J_A' (J_A J_A')⁺ c_A(x + d)` over the constraints active in the
/// subproblem (the equalities, and inequalities with a multiplier above zero), with the columns
/// of variables on their bound removed.
#[allow(clippy::too_many_arguments)]
fn least_norm_correction(
    jac: &DMatrix<f64>,
    working: &[usize],
    equalities: usize,
    step: &QpStep,
    c_trial: &[f64],
    bounds: &StepBounds,
    x: &[f64],
    lower: &[f64],
    d: &DVector<f64>,
) -> Option<DVector<f64>> {
    let n = x.len();
    let lambda_max = step.lambda.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let active: Vec<usize> = (0..working.len())
        .filter(|&k| working[k] < equalities || step.lambda[k] > ACTIVE_MULTIPLIER * lambda_max)
        .collect();
    if active.is_empty() {
        return None;
    }
    let free: Vec<usize> = (0..n)
        .filter(|&i| {
            !(bounds.lower_is_bound[i] && x[i] + d[i] <= lower[i] + ACTIVE_MULTIPLIER * x[i].abs())
        })
        .collect();
    let ja = DMatrix::from_fn(active.len(), free.len(), |r, col| {
        jac[(active[r], free[col])]
    });
    let ca = DVector::from_iterator(active.len(), active.iter().map(|&k| c_trial[working[k]]));
    let gram = &ja * ja.transpose();
    // Cholesky when the active rows are independent (the usual case); the SVD's pseudo-inverse
    // only when they are not.
    let well_conditioned = |chol: &nalgebra::linalg::Cholesky<f64, nalgebra::Dyn>| {
        let d = chol.l_dirty().diagonal();
        d.min().powi(2) > GRAM_CONDITION * d.max().powi(2)
    };
    let y = match gram.clone().cholesky().filter(well_conditioned) {
        Some(chol) => chol.solve(&ca),
        None => gram.svd(true, true).solve(&ca, GRAM_CONDITION).ok()?,
    };
    if !y.iter().all(|v| v.is_finite()) {
        return None;
    }
    let pf = -(ja.transpose() * y);
    let mut p = DVector::zeros(n);
    for (col, &i) in free.iter().enumerate() {
        p[i] = pf[col];
    }
    Some(p)
}

/// Reciprocal condition below which the correction's Gram matrix counts as singular and its
/// pseudo-inverse is used (dimensionless).
const GRAM_CONDITION: f64 = 1e-12;

/// Multipliers above this fraction of the largest count as active (dimensionless).
const ACTIVE_MULTIPLIER: f64 = 1e-8;

/// Jacobian entries smaller than this fraction of their row's largest magnitude are left out of
/// the quadratic subproblem (dimensionless; one unit of double rounding). A constraint of a
/// spline's segment depends on a far interval only through the inverse of the continuity
/// equations' tridiagonal matrix, whose entries decay about as (2 - √3)^k with the distance k:
/// past about 26 intervals they are rounding noise, and keeping them makes a long path's
/// subproblem dense. The multipliers, the KKT residuals and the line search use the whole
/// Jacobian, so a converged point's certificate is unchanged.
const QP_JACOBIAN_DROP: f64 = 1e-16;

/// Weight of the elastic slack relative to the merit penalty.
const ELASTIC_WEIGHT: f64 = 1e3;

/// Relative size of merit-function rounding noise (dimensionless).
const MERIT_NOISE: f64 = 1e-13;

/// Indices of the equalities (the first `equalities`) and of the inequalities with
/// `c_i >= -margin`, in order.
fn working_set(c: &[f64], equalities: usize, margin: f64) -> Vec<usize> {
    (0..c.len())
        .filter(|&i| i < equalities || c[i] >= -margin)
        .collect()
}

/// How much constraint `i` is violated at value `v`: `|v|` for an equality, `max(0, v)` for
/// an inequality.
fn violation(i: usize, v: f64, equalities: usize) -> f64 {
    if i < equalities { v.abs() } else { v.max(0.0) }
}

/// Per-variable step bounds of one subproblem.
struct StepBounds {
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// Whether `lower[i]` is the variable's own bound (not the step limit).
    lower_is_bound: Vec<bool>,
}

fn step_bounds(x: &[f64], lower: &[f64], settings: &SqpSettings) -> StepBounds {
    let mut b = StepBounds {
        lower: vec![],
        upper: vec![],
        lower_is_bound: vec![],
    };
    for (xi, lo) in x.iter().zip(lower) {
        let delta = settings.max_relative_step * xi.abs().max(settings.step_floor);
        let to_bound = lo - xi;
        b.lower_is_bound.push(to_bound >= -delta);
        b.lower.push(to_bound.max(-delta));
        b.upper.push(delta);
    }
    b
}

/// Solves the subproblem `min g'd + d'Bd/2 s.t. J_E d = rhs_E, J_I d <= rhs_I, bounds` (the
/// first `equalities` rows of `jac` are equalities); if that is infeasible, the elastic form
/// `|J_E d - rhs_E| <= v, J_I d - v <= rhs_I, v >= 0` with `ELASTIC_WEIGHT * max(1, penalty) * v`
/// added to the objective (which minimises the linearised violation first).
#[allow(clippy::too_many_arguments)]
fn solve_subproblem(
    hessian: &DMatrix<f64>,
    g: &DVector<f64>,
    jac: &DMatrix<f64>,
    rhs: &[f64],
    equalities: usize,
    bounds: &StepBounds,
    penalty: f64,
    settings: &SqpSettings,
) -> Option<QpStep> {
    solve_qp(hessian, g, jac, rhs, equalities, bounds, None, settings).or_else(|| {
        solve_qp(
            hessian,
            g,
            jac,
            rhs,
            equalities,
            bounds,
            Some(ELASTIC_WEIGHT * penalty.max(1.0)),
            settings,
        )
    })
}

#[allow(clippy::too_many_arguments)]
fn solve_qp(
    hessian: &DMatrix<f64>,
    g: &DVector<f64>,
    jac: &DMatrix<f64>,
    rhs: &[f64],
    equalities: usize,
    bounds: &StepBounds,
    elastic: Option<f64>,
    sqp: &SqpSettings,
) -> Option<QpStep> {
    let finite = |v: &f64| v.is_finite();
    if !(hessian.iter().all(finite)
        && g.iter().all(finite)
        && jac.iter().all(finite)
        && rhs.iter().all(finite)
        && bounds.lower.iter().chain(&bounds.upper).all(finite))
    {
        return None;
    }
    let n = g.len();
    let m = jac.nrows();
    let nv = n + usize::from(elastic.is_some());
    // Rows: [equalities, if not elastic], working inequalities, [equalities mirrored, if
    // elastic: -J_E d - v <= -rhs_E], step lower bounds, step upper bounds, [slack >= 0].
    let mirrored = if elastic.is_some() { equalities } else { 0 };
    let zero_rows = equalities - mirrored;
    let rows = m + mirrored + 2 * n + usize::from(elastic.is_some());
    let mut triplets: Vec<(usize, usize, f64)> = Vec::new();
    let mut b = Vec::with_capacity(rows);
    // Entries below rounding level of their row stay out of the subproblem: they add no
    // information but fill the factorisation (see `QP_JACOBIAN_DROP`).
    let kept = |r: usize| {
        let floor = QP_JACOBIAN_DROP * jac.row(r).amax();
        move |v: f64| v.abs() > floor
    };
    for r in 0..m {
        let keep = kept(r);
        for col in 0..n {
            let v = jac[(r, col)];
            if keep(v) {
                triplets.push((r, col, v));
            }
        }
        if elastic.is_some() {
            triplets.push((r, n, -1.0));
        }
        b.push(rhs[r]);
    }
    for r in 0..mirrored {
        let keep = kept(r);
        for col in 0..n {
            let v = jac[(r, col)];
            if keep(v) {
                triplets.push((m + r, col, -v));
            }
        }
        triplets.push((m + r, n, -1.0));
        b.push(-rhs[r]);
    }
    let m = m + mirrored;
    for i in 0..n {
        triplets.push((m + i, i, -1.0));
        b.push(-bounds.lower[i]);
    }
    for i in 0..n {
        triplets.push((m + n + i, i, 1.0));
        b.push(bounds.upper[i]);
    }
    if elastic.is_some() {
        triplets.push((m + 2 * n, n, -1.0));
        b.push(0.0);
    }
    let a = csc_from_triplets(rows, nv, &triplets);
    let mut p_trip = Vec::new();
    for col in 0..n {
        for r in 0..=col {
            let v = hessian[(r, col)];
            if v != 0.0 {
                p_trip.push((r, col, v));
            }
        }
    }
    let p = csc_from_triplets(nv, nv, &p_trip);
    let mut q: Vec<f64> = g.iter().copied().collect();
    if let Some(weight) = elastic {
        q.push(weight);
    }
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_threads(1)
        .tol_gap_abs(sqp.qp_tol)
        .tol_gap_rel(sqp.qp_tol)
        .tol_feas(sqp.qp_tol)
        .iterative_refinement_enable(sqp.qp_refinement)
        .tol_ktratio(1e-6)
        .presolve_enable(false)
        .build()
        .ok()?;
    let mut cones = Vec::with_capacity(2);
    if zero_rows > 0 {
        cones.push(ZeroConeT(zero_rows));
    }
    cones.push(NonnegativeConeT(rows - zero_rows));
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        _ => return None,
    }
    let sol = &solver.solution;
    if !sol.x.iter().chain(&sol.z).all(|v| v.is_finite()) {
        return None;
    }
    // A mirrored equality's multiplier is the difference of its two rows'.
    let mut lambda = sol.z[..m - mirrored].to_vec();
    for r in 0..mirrored {
        lambda[r] -= sol.z[m - mirrored + r];
    }
    Some(QpStep {
        d: DVector::from_column_slice(&sol.x[..n]),
        lambda,
        mu_lower: sol.z[m..m + n].to_vec(),
        slack: if elastic.is_some() {
            sol.x[n].max(0.0)
        } else {
            0.0
        },
    })
}

fn csc_from_triplets(rows: usize, cols: usize, triplets: &[(usize, usize, f64)]) -> CscMatrix<f64> {
    let mut sorted = triplets.to_vec();
    sorted.sort_by_key(|&(r, c, _)| (c, r));
    let mut colptr = vec![0; cols + 1];
    let mut rowval = Vec::with_capacity(sorted.len());
    let mut nzval = Vec::with_capacity(sorted.len());
    for &(r, c, v) in &sorted {
        colptr[c + 1] += 1;
        rowval.push(r);
        nzval.push(v);
    }
    for c in 0..cols {
        colptr[c + 1] += colptr[c];
    }
    CscMatrix::new(rows, cols, colptr, rowval, nzval)
}

/// Powell-damped BFGS update of `b` with step `s` and gradient change `y`; keeps `b` positive
/// definite.
fn damped_bfgs_update(b: &mut DMatrix<f64>, s: &DVector<f64>, y: &DVector<f64>) {
    let bs = &*b * s;
    let sbs = s.dot(&bs);
    if sbs.is_nan() || sbs <= 0.0 || !sbs.is_finite() {
        return;
    }
    let sy = s.dot(y);
    let theta = if sy >= 0.2 * sbs {
        1.0
    } else {
        0.8 * sbs / (sbs - sy)
    };
    let r = y * theta + &bs * (1.0 - theta);
    let sr = s.dot(&r);
    if sr.is_nan() || sr <= 0.0 {
        return;
    }
    *b -= &bs * bs.transpose() / sbs;
    *b += &r * r.transpose() / sr;
    // Keep it exactly symmetric.
    let sym = (&*b + b.transpose()) * 0.5;
    *b = sym;
}

#[allow(clippy::too_many_arguments)]
fn residuals(
    g: &DVector<f64>,
    jac: &DMatrix<f64>,
    working: &[usize],
    multipliers: &[f64],
    bound_multipliers: &[f64],
    c: &[f64],
    equalities: usize,
    x: &[f64],
    lower: &[f64],
) -> KktResiduals {
    let lambda = DVector::from_iterator(working.len(), working.iter().map(|&i| multipliers[i]));
    let grad_l = g + jac.transpose() * lambda - DVector::from_column_slice(bound_multipliers);
    let scale = g.amax().max(1.0);
    let mut feasibility = c
        .iter()
        .enumerate()
        .fold(0.0_f64, |m, (i, &v)| m.max(violation(i, v, equalities)));
    let mut complementarity = 0.0_f64;
    for (i, &lam) in multipliers.iter().enumerate().skip(equalities) {
        complementarity = complementarity.max((lam * c[i]).abs());
    }
    for i in 0..x.len() {
        feasibility = feasibility.max(lower[i] - x[i]);
        complementarity = complementarity.max((bound_multipliers[i] * (x[i] - lower[i])).abs());
    }
    KktResiduals {
        stationarity: grad_l.amax() / scale,
        feasibility,
        complementarity: complementarity / scale,
    }
}
