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
//! where `B` is either a damped-BFGS (Powell) approximation of the Lagrangian's Hessian (dense:
//! for small problems whose Jacobian is dense anyway; the subproblem then goes to the dense
//! active-set method of [`crate::plan::activeset`], and to Clarabel if that one refuses it) or,
//! when the problem gives its exact Hessian as small symmetric blocks
//! ([`Nlp::lagrangian_hessian`]), that Hessian with each block convexified ([`Convexify`]:
//! acados's per-block projection or mirroring), assembled sparse and solved by Clarabel. `Δ` is
//! a per-variable step bound relative to `|x|`. If the linearisation is inconsistent, an
//! elastic subproblem (one slack, penalised) is solved instead. Globalisation is a backtracking
//! line search on the exact l1 merit function `f + ν (Σ |c_E| + Σ max(0, c_I))`, with one second-order
//! correction step when the full step is rejected (against the Maratos effect): the least-norm
//! correction (dense) with the BFGS model, the subproblem solved again with the trial point's
//! constraint values (sparse) with the exact one.
//!
//! Jacobians are sparse rows throughout ([`SparseRows`]); with the exact Hessian nothing of
//! size `n x n` or `m x n` is ever dense, and [`SqpReport::largest_qp`] says how large the
//! subproblems' matrices were.
//!
//! The solver knows nothing of arms or splines; its own tests solve textbook problems.
//! Outcomes are data ([`SqpStatus`]), with the KKT residuals of the final point.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SecondOrderConeT,
    SolverStatus, ZeroConeT,
};
use nalgebra::{DMatrix, DVector};

use crate::plan::activeset::{self, ActiveSetError, DenseQp};
use crate::plan::qp;
use crate::plan::sparse::SparseRow;

pub use crate::plan::sparse::SparseRows;

/// One term of a sparse symmetric matrix: the dense symmetric `values` over the variables
/// `vars` (distinct), added at `(vars[a], vars[b])`.
#[derive(Clone, Debug, PartialEq)]
pub struct HessianBlock {
    /// Variable indices.
    pub vars: Vec<usize>,
    /// `vars.len() x vars.len()`, symmetric.
    pub values: DMatrix<f64>,
}

/// The conic model of one inequality row (see [`Nlp::cone`]): the coefficients
/// `(c0, c1, c2)` of a quadratic in Bernstein form, `c0 (1-s)² + 2 c1 s(1-s) + c2 s²`, that the
/// row requires nonnegative on `[0, 1]`, and their gradients.
#[derive(Clone, Debug, PartialEq)]
pub struct Cone {
    /// The coefficients.
    pub values: [f64; 3],
    /// Their gradients, as sparse rows.
    pub gradients: [Vec<(usize, f64)>; 3],
}

/// The least value on `[0, 1]` of the quadratic with Bernstein coefficients `c` (exact: the
/// ends, or the stationary point where it is an interior minimum).
pub fn bernstein_min(c: [f64; 3]) -> f64 {
    let [c0, c1, c2] = c;
    let ends = c0.min(c2);
    let curvature = c0 - 2.0 * c1 + c2;
    if curvature > 0.0 && c1 < c0 && c1 < c2 {
        // The stationary point s = (c0 - c1) / curvature lies inside.
        ends.min((c0 * c2 - c1 * c1) / curvature)
    } else {
        ends
    }
}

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
    /// Jacobian rows of the constraints listed in `rows`, in that order (sparse: entries not
    /// listed are zero).
    fn jacobian(&self, x: &[f64], rows: &[usize]) -> SparseRows;
    /// The exact Hessian of the Lagrangian `f + Σ λ_i c_i` at `x` for the multipliers
    /// `multipliers` (one per constraint), as blocks whose sum is that Hessian; `None` (the
    /// default) if the problem has none, and the solver then builds a dense BFGS model. A
    /// problem either always or never returns one.
    fn lagrangian_hessian(&self, _x: &[f64], _multipliers: &[f64]) -> Option<Vec<HessianBlock>> {
        None
    }
    /// Per-variable floors of the step bound (see [`SqpSettings::max_relative_step`]); `None`
    /// (the default): [`SqpSettings::step_floor`] for every variable.
    fn step_floors(&self) -> Option<Vec<f64>> {
        None
    }
    /// The conic model of inequality `row` at `x`, for a row that bounds the least value of a
    /// quadratic over `[0, 1]` (its value is `-bernstein_min(values)`, so it is feasible exactly
    /// where the quadratic is nonnegative there): the subproblem then keeps the exact cone of
    /// such quadratics' coefficients (a second-order cone, see [`solve`]) on their
    /// linearisation, in place of the row's own, which is not twice differentiable where the
    /// quadratic's minimum sits at a vertex of the cone (all three coefficients zero). `None`
    /// (the default): the row's linearisation. Used with the exact Hessian only.
    fn cone(&self, _x: &[f64], _row: usize) -> Option<Cone> {
        None
    }
    /// The Hessian of `Σ_j weights[j] c_j(x)` over the coefficients of `row`'s cone (see
    /// [`Nlp::cone`]); `None` (the default) if there is none.
    fn cone_hessian(&self, _x: &[f64], _row: usize, _weights: [f64; 3]) -> Option<HessianBlock> {
        None
    }
}

/// How an exact Hessian's blocks are made positive semidefinite for the subproblem (each block
/// by its symmetric eigendecomposition; a sum of semidefinite blocks is semidefinite).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Convexify {
    /// The exact Hessian as it is, where the subproblem solves and its step passes the
    /// curvature test `d'Hd >= 0` (the inertia-free test of Chiang & Zavala, 2016); the
    /// projected one ([`Convexify::Project`]) otherwise. Near a solution satisfying the
    /// second-order sufficient conditions the exact model is used and convergence is
    /// quadratic; projecting every block always (acados's default) makes it linear.
    #[default]
    Curvature,
    /// Negative eigenvalues become zero (acados's `PROJECT`).
    Project,
    /// Negative eigenvalues become their magnitude (acados's `MIRROR`).
    Mirror,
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
    /// Subproblems with a sparse (exact) Hessian and no cones by the condensed interior-point
    /// method ([`qp`]), Clarabel only where it fails (true).
    pub sparse_qp: bool,
    /// How an exact Hessian is convexified ([`Convexify::Curvature`]).
    pub convexify: Convexify,
    /// Whether subproblems with the dense BFGS model and no cones are solved by the dense
    /// active-set method ([`crate::plan::activeset`]) rather than by Clarabel (true; Clarabel
    /// still takes those the active-set method refuses, and the elastic forms).
    pub active_set: bool,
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
            sparse_qp: true,
            convexify: Convexify::Curvature,
            active_set: true,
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

impl KktResiduals {
    /// Whether the point is a KKT point to `feasibility_tol` (feasibility) and `kkt_tol`
    /// (stationarity and complementarity): the convergence test of both solvers.
    pub fn within(&self, feasibility_tol: f64, kkt_tol: f64) -> bool {
        self.feasibility <= feasibility_tol
            && self.stationarity <= kkt_tol
            && self.complementarity <= kkt_tol
    }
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
    /// The final quasi-Newton approximation of the Lagrangian's Hessian (`None` with the exact
    /// Hessian).
    pub hessian: Option<DMatrix<f64>>,
    /// The largest subproblem solved: stored entries of its Hessian and of its constraint
    /// matrix, and its number of variables and rows.
    pub largest_qp: QpSize,
}

/// Sizes of one quadratic subproblem (see [`SqpReport::largest_qp`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct QpSize {
    /// Variables.
    pub vars: usize,
    /// Constraint rows (bounds included).
    pub rows: usize,
    /// Stored entries of the Hessian's upper triangle.
    pub hessian_entries: usize,
    /// Stored entries of the constraint matrix.
    pub constraint_entries: usize,
}

impl QpSize {
    pub(crate) fn max(self, o: Self) -> Self {
        Self {
            vars: self.vars.max(o.vars),
            rows: self.rows.max(o.rows),
            hessian_entries: self.hessian_entries.max(o.hessian_entries),
            constraint_entries: self.constraint_entries.max(o.constraint_entries),
        }
    }
}

/// The subproblem's Hessian: a dense BFGS model, or the exact one (upper-triangle triplets,
/// duplicates summed) as [`Convexify`] says, with the projected one to fall back on when the
/// exact one is used as it is.
enum Model {
    Bfgs(DMatrix<f64>),
    Exact {
        model: Vec<(usize, usize, f64)>,
        fallback: Option<Vec<(usize, usize, f64)>>,
    },
}

impl Model {
    fn exact(blocks: &[HessianBlock], n: usize, how: Convexify) -> Self {
        let (model, fallback) = convexified(blocks, n, how);
        Self::Exact { model, fallback }
    }

    /// The Hessian the first subproblem of an iteration uses.
    fn first(&self) -> Hessian<'_> {
        match self {
            Self::Bfgs(b) => Hessian::Dense(b),
            Self::Exact { model, .. } => Hessian::Sparse(model),
        }
    }
}

/// A subproblem's Hessian.
#[derive(Clone, Copy)]
enum Hessian<'a> {
    Dense(&'a DMatrix<f64>),
    /// Upper-triangle triplets.
    Sparse(&'a [(usize, usize, f64)]),
}

/// `d'Hd` for upper-triangle triplets `H`.
fn curvature(h: &[(usize, usize, f64)], d: &DVector<f64>) -> f64 {
    h.iter()
        .map(|&(r, c, v)| {
            if r == c {
                v * d[r] * d[r]
            } else {
                2.0 * v * d[r] * d[c]
            }
        })
        .sum()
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
    /// Multipliers of the subproblem's cones, as weights on their coefficients (the
    /// Lagrangian's term is `-Σ_j weights_j c_j`), in the subproblem's order.
    cone_duals: Vec<[f64; 3]>,
    /// The active set, per working row and step bound, where the sparse QP solver gave one.
    active: Option<qp::ActiveSet>,
}

/// Minimises `problem` from `x0` (which need not be feasible). `hessian`, if given, starts the
/// quasi-Newton approximation (for example from an earlier solve of a nearby problem); it is
/// ignored when the problem has an exact Hessian.
pub fn solve(
    problem: &impl Nlp,
    x0: &[f64],
    hessian: Option<DMatrix<f64>>,
    settings: &SqpSettings,
) -> SqpReport {
    solve_warm(problem, x0, hessian, None, settings)
}

/// As [`solve`], with multiplier estimates for the first exact Hessian (one per constraint;
/// for example the last solve's of a nearby problem, mapped onto this one's rows): without
/// them the first subproblem has only the objective's curvature.
pub fn solve_warm(
    problem: &impl Nlp,
    x0: &[f64],
    hessian: Option<DMatrix<f64>>,
    multipliers: Option<&[f64]>,
    settings: &SqpSettings,
) -> SqpReport {
    let n = problem.num_vars();
    let lower = problem.lower_bounds();
    let floors = problem
        .step_floors()
        .filter(|f| f.len() == n)
        .unwrap_or_else(|| vec![settings.step_floor; n]);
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
    let zero_multipliers = vec![0.0; c.len()];
    let mut first_multipliers = multipliers
        .filter(|m| m.len() == c.len() && m.iter().all(|v| v.is_finite()))
        .unwrap_or(&zero_multipliers)
        .to_vec();
    // A cone row's scalar multiplier carries none of its cone's curvature (that needs the
    // cone's own duals, which the first subproblem gives).
    for (i, m) in first_multipliers.iter_mut().enumerate().skip(ne) {
        if *m != 0.0 && problem.cone(&x, i).is_some() {
            *m = 0.0;
        }
    }
    let exact = problem.lagrangian_hessian(&x, &first_multipliers);
    let evaluable = f.is_finite()
        && g.iter().all(|v| v.is_finite())
        && c.iter().all(|v| v.is_finite())
        && jac.all_finite();

    let g_scale = g.amax().max(1.0);
    let x_scale = x.iter().fold(settings.step_floor, |m, v| m.max(v.abs()));
    let initial_curvature = g_scale / (0.1 * x_scale);
    let mut model = match exact {
        Some(blocks) => Model::exact(&blocks, n, settings.convexify),
        None => Model::Bfgs(
            hessian
                .filter(|h| h.nrows() == n)
                .unwrap_or_else(|| DMatrix::identity(n, n) * initial_curvature),
        ),
    };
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
        hessian: None,
        largest_qp: QpSize::default(),
    };
    let finish = |mut out: SqpReport, x: Vec<f64>, f: f64, model: Model| {
        out.x = x;
        out.objective = f;
        out.hessian = match model {
            Model::Bfgs(b) => Some(b),
            Model::Exact { .. } => None,
        };
        out
    };

    if !evaluable {
        // Nothing can be linearised at the start: report it, do not iterate on NaN.
        out.status = SqpStatus::Stalled;
        out.iterations = 0;
        return finish(out, x, f, model);
    }
    // The last iteration that made progress (see `STALL_WINDOW`), its KKT error and objective.
    let mut progress = (0, f64::INFINITY, f);
    // The last sparse subproblem's active set, by constraint (`rows`) and variable; at the
    // start, the inequalities with a warm multiplier (the step bounds' are not known).
    let mut last_active: Option<qp::ActiveSet> = multipliers.map(|_| {
        let floor = ACTIVE_MULTIPLIER
            * first_multipliers
                .iter()
                .fold(0.0_f64, |m, v| m.max(v.abs()));
        qp::ActiveSet {
            rows: (0..c.len())
                .map(|i| i >= ne && first_multipliers[i] > floor)
                .collect(),
            lower: vec![false; n],
            upper: vec![false; n],
            ordering: None,
        }
    });
    for iteration in 0..settings.max_iterations {
        if settings
            .deadline
            .is_some_and(|d| std::time::Instant::now() >= d)
        {
            out.status = SqpStatus::TimeLimit;
            out.iterations = iteration;
            break;
        }
        let step_bounds = step_bounds(&x, &lower, &floors, settings);
        let rhs: Vec<f64> = working.iter().map(|&i| -c[i]).collect();
        out.qp_solves += 1;
        let cones: Vec<(usize, Cone)> = match model {
            Model::Exact { .. } => working
                .iter()
                .enumerate()
                .skip(ne)
                .filter_map(|(k, &i)| problem.cone(&x, i).map(|cone| (k, cone)))
                .collect(),
            Model::Bfgs(_) => Vec::new(),
        };
        // The last subproblem's active set on this one's rows (by constraint) and bounds.
        let guess = last_active.as_ref().map(|last| qp::ActiveSet {
            rows: working.iter().map(|&i| last.rows[i]).collect(),
            ..last.clone()
        });
        // The equalities are always in the working set, and first: its first `ne` rows.
        let mut sub = Subproblem {
            hessian: model.first(),
            g: &g,
            jac: &jac,
            equalities: ne,
            bounds: &step_bounds,
            cones: &cones,
            guess: guess.as_ref(),
        };
        let mut solved = sub.solve(&rhs, penalty, settings);
        if let Model::Exact {
            model,
            fallback: Some(fallback),
        } = &model
        {
            // The exact Hessian as it is, unless the subproblem fails with it or its step has
            // negative curvature: then the projected one.
            let negative = solved
                .as_ref()
                .is_none_or(|(step, _)| curvature(model, &step.d) < 0.0);
            if negative {
                if settings.trace {
                    eprintln!("    negative curvature: the projected model");
                }
                out.qp_solves += 1;
                sub.hessian = Hessian::Sparse(fallback);
                solved = sub.solve(&rhs, penalty, settings);
            }
        }
        let Some((step, size)) = solved else {
            out.status = SqpStatus::Stalled;
            out.iterations = iteration;
            break;
        };
        if let Some(active) = &step.active {
            // Kept by constraint: the next working set may hold other rows.
            let mut rows = vec![false; c.len()];
            for (&on, &i) in active.rows.iter().zip(&working) {
                rows[i] = on;
            }
            last_active = Some(qp::ActiveSet {
                rows,
                ..active.clone()
            });
        }
        out.largest_qp = out.largest_qp.max(size);
        let small = |d: &DVector<f64>| {
            d.iter()
                .zip(&floors)
                .zip(&x)
                .all(|((d, fl), xi)| d.abs() <= SOC_RELATIVE_STEP * xi.abs().max(*fl))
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
        // A cone row's gradient in the residuals is its cone's: `-Σ_j w_j ∇c_j` over its
        // multiplier (the sum of the weights `w`); its complementarity `|Σ_j w_j c_j|`.
        let mut conic_jac;
        let mut cone_complementarity = 0.0_f64;
        let residual_jac = if cones.is_empty() {
            &jac
        } else {
            conic_jac = jac.clone();
            for ((at, cone), w) in cones.iter().zip(&step.cone_duals) {
                let total: f64 = w.iter().sum();
                cone_complementarity = cone_complementarity.max(
                    w.iter()
                        .zip(&cone.values)
                        .map(|(w, c)| w * c)
                        .sum::<f64>()
                        .abs(),
                );
                if total > 0.0 {
                    conic_jac.set(
                        *at,
                        sparse_sum(
                            cone.gradients
                                .iter()
                                .zip(w)
                                .map(|(row, &wj)| (row.as_slice(), -wj / total)),
                        ),
                    );
                }
            }
            &conic_jac
        };
        out.kkt = residuals(
            &g,
            residual_jac,
            &working,
            &out.multipliers,
            &out.bound_multipliers,
            &c,
            ne,
            &x,
            &lower,
        );
        out.kkt.complementarity = out
            .kkt
            .complementarity
            .max(cone_complementarity / g.amax().max(1.0));
        let kkt = out.kkt;
        let step_norm = step.d.amax();
        if settings.trace {
            let worst = (0..c.len())
                .max_by(|&a, &b| violation(a, c[a], ne).total_cmp(&violation(b, c[b], ne)));
            eprintln!(
                "    most violated: constraint {worst:?} of {} ({ne} equalities)",
                c.len()
            );
            let size = match &model {
                Model::Bfgs(b) => b.amax(),
                Model::Exact { model, .. } => model.iter().fold(0.0, |m, e| f64::max(m, e.2.abs())),
            };
            eprintln!(
                "it {iteration:3} f {f:.12} |d| {step_norm:.3e} stat {:.2e} feas {:.2e} compl {:.2e} slack {:.1e} W {} |B| {size:.1e}",
                kkt.stationarity,
                kkt.feasibility,
                kkt.complementarity,
                step.slack,
                working.len(),
            );
        }
        out.iterations = iteration;
        if kkt.within(settings.feasibility_tol, settings.kkt_tol) {
            out.status = SqpStatus::Converged;
            break;
        }
        let error = (kkt.feasibility / settings.feasibility_tol)
            .max(kkt.stationarity / settings.kkt_tol)
            .max(kkt.complementarity / settings.kkt_tol);
        if error < STALL_PROGRESS * progress.1
            || (f - progress.2).abs() > STALL_OBJECTIVE * progress.2.abs().max(1.0)
        {
            progress = (iteration, error, f);
        } else if matches!(model, Model::Exact { .. }) && iteration - progress.0 >= STALL_WINDOW {
            if settings.trace {
                eprintln!("    no progress in {STALL_WINDOW} iterations: stalled");
            }
            out.status = SqpStatus::Stalled;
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
        let jd = sparse_times(&jac, &step.d);
        // A cone row's linearisation is its cone's: the least value of the quadratic whose
        // coefficients are `c + J_c d`.
        let mut cone_at = vec![None; working.len()];
        for (k, (at, _)) in cones.iter().enumerate() {
            cone_at[*at] = Some(k);
        }
        let linear_cone = |k: usize, d: &DVector<f64>| -> [f64; 3] {
            let cone = &cones[k].1;
            std::array::from_fn(|j| {
                cone.values[j]
                    + cone.gradients[j]
                        .iter()
                        .map(|&(col, v)| v * d[col])
                        .sum::<f64>()
            })
        };
        let linear_violation: f64 = jd
            .iter()
            .zip(&working)
            .zip(&cone_at)
            .map(|((jd, &i), cone)| match cone {
                Some(k) => (-bernstein_min(linear_cone(*k, &step.d))).max(0.0),
                None => violation(i, c[i] + jd, ne),
            })
            .sum();
        let slope = (g.dot(&step.d) + penalty * (linear_violation - total_violation(&c))).min(0.0);

        let small_step = small(&step.d);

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
                if settings.trace {
                    eprintln!("    step length {alpha:e}: merit {mt:.15} from {phi0:.15}");
                }
                accepted = Some((xt, ft, ct));
                break;
            }
            // The Maratos effect (a full step rejected for the constraints' curvature) arises
            // near a solution; far from one the full step is rejected for being too long, and
            // the exact model's correction (a second subproblem) would be wasted.
            let near = matches!(sub.hessian, Hessian::Dense(_)) || small_step;
            if alpha == 1.0 && near {
                // Second-order correction: a step d̂ = d + p whose linearised active
                // constraints vanish at x + d (see `second_order_correction`).
                // The cones' correction in the same way: their coefficients at the trial point,
                // less their linearised change.
                let trial_cones: Option<Vec<(usize, Cone)>> = cones
                    .iter()
                    .map(|(at, cone)| {
                        let at_trial = problem.cone(&xt, working[*at])?;
                        let change = linear_cone(cone_at[*at]?, &step.d);
                        let values = std::array::from_fn(|j| {
                            at_trial.values[j] - (change[j] - cone.values[j])
                        });
                        Some((
                            *at,
                            Cone {
                                values,
                                gradients: cone.gradients.clone(),
                            },
                        ))
                    })
                    .collect();
                let correction = trial_cones.and_then(|trial_cones| {
                    let sub = Subproblem {
                        cones: &trial_cones,
                        ..sub
                    };
                    second_order_correction(
                        &sub, &working, &step, &ct, &jd, &x, &lower, penalty, settings,
                    )
                });
                if let Some(p) = correction {
                    out.qp_solves += usize::from(matches!(model, Model::Exact { .. }));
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
                            if settings.trace {
                                eprintln!("    second-order correction accepted");
                            }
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
            .zip(&floors)
            .map(|((a, b), fl)| (a - b).abs() / b.abs().max(*fl))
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
        if !jac_all.all_finite() || !g_new.iter().all(|v| v.is_finite()) {
            // Accepted, but not differentiable there: stop at the last good point.
            out.status = SqpStatus::Stalled;
            out.iterations = iteration + 1;
            break;
        }
        match &mut model {
            Model::Bfgs(hessian) => {
                let lambda: Vec<f64> = working.iter().map(|&i| out.multipliers[i]).collect();
                let s = DVector::from_iterator(n, x_new.iter().zip(&x).map(|(a, b)| a - b));
                // `jac_all`'s first `old` rows are the working set's (`lambda` has `old`).
                let y = (&g_new + transpose_times(&jac_all, &lambda, n))
                    - (&g + transpose_times(&jac, &lambda, n));
                damped_bfgs_update(hessian, &s, &y);
                if hessian.amax() > HESSIAN_RESET * initial_curvature {
                    // Curvature this large comes from gradient changes over tiny steps
                    // (rounding, or a constraint's Jacobian that is only piecewise smooth), not
                    // from the problem: it shrinks the steps to nothing short of a KKT point
                    // (the stationarity residual is then B d). Start the model afresh.
                    *hessian = DMatrix::identity(n, n) * initial_curvature;
                }
            }
            Model::Exact { .. } => {
                // The Hessian at the new point with the subproblem's multipliers (its estimate
                // of the new point's).
                // Multipliers at the interior-point solver's tolerance belong to inactive rows:
                // they carry no curvature worth the evaluation.
                let floor =
                    ACTIVE_MULTIPLIER * out.multipliers.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
                let mut lambda: Vec<f64> = out
                    .multipliers
                    .iter()
                    .map(|&v| if v.abs() > floor { v } else { 0.0 })
                    .collect();
                // A cone row's curvature is its cone's coefficients', weighted by its duals.
                for (at, _) in &cones {
                    lambda[working[*at]] = 0.0;
                }
                let Some(mut blocks) = problem.lagrangian_hessian(&x_new, &lambda) else {
                    out.status = SqpStatus::Stalled;
                    out.iterations = iteration + 1;
                    break;
                };
                for ((at, _), w) in cones.iter().zip(&step.cone_duals) {
                    if w.iter().sum::<f64>() > floor {
                        let weights = w.map(|wj| -wj);
                        blocks.extend(problem.cone_hessian(&x_new, working[*at], weights));
                    }
                }
                model = Model::exact(&blocks, n, settings.convexify);
            }
        }

        let mut extra = old;
        jac = working_new
            .iter()
            .map(|i| {
                let k = position.get(i).copied().unwrap_or_else(|| {
                    extra += 1;
                    extra - 1
                });
                &jac_all[k]
            })
            .collect();
        x = x_new;
        f = f_new;
        g = g_new;
        c = c_new;
        working = working_new;
    }
    finish(out, x, f, model)
}

/// `Σ_k scale_k row_k` for sparse rows, columns ascending.
fn sparse_sum<'r>(rows: impl Iterator<Item = (&'r SparseRow, f64)>) -> Vec<(usize, f64)> {
    let mut sum: std::collections::BTreeMap<usize, f64> = Default::default();
    for (row, scale) in rows {
        for &(col, v) in row {
            *sum.entry(col).or_insert(0.0) += scale * v;
        }
    }
    sum.into_iter().collect()
}

/// `J d` for sparse rows `J`.
fn sparse_times(rows: &SparseRows, d: &DVector<f64>) -> DVector<f64> {
    DVector::from_iterator(
        rows.len(),
        rows.iter()
            .map(|r| r.iter().map(|&(col, v)| v * d[col]).sum::<f64>()),
    )
}

/// `J' λ` for sparse rows `J` of `n` columns.
fn transpose_times(rows: &SparseRows, lambda: &[f64], n: usize) -> DVector<f64> {
    let mut out = DVector::zeros(n);
    add_transpose_times(&mut out, rows, lambda);
    out
}

/// `out += J' λ` for sparse rows `J`, row by row.
pub(crate) fn add_transpose_times(out: &mut DVector<f64>, rows: &SparseRows, lambda: &[f64]) {
    for (r, &l) in rows.iter().zip(lambda) {
        for &(col, v) in r {
            out[col] += v * l;
        }
    }
}

/// The blocks summed into upper-triangle triplets (duplicates summed in the blocks' order,
/// sorted), each block as `how` makes it from its symmetric eigendecomposition: as it is
/// ([`Convexify::Curvature`]), or with its negative eigenvalues projected or mirrored; with
/// `Curvature` also the projected model, from the same eigendecompositions. Non-finite blocks
/// are left out: the step bounds keep the subproblem bounded without them.
///
/// The model `Curvature` returns is the blocks rebuilt from their eigenpairs, not the blocks
/// themselves: equal up to rounding, and the long banded paths' SQP is sensitive to that
/// rounding (summing the blocks directly sent the bench's 2R 40-point path through three
/// interior-point rescues where this converges without one; `docs/design-planning-at-scale.md`).
fn convexified(blocks: &[HessianBlock], n: usize, how: Convexify) -> (Triplets, Option<Triplets>) {
    let mut model = Vec::new();
    let mut projected = Vec::new();
    let push = |out: &mut Triplets, vars: &[usize], m: &DMatrix<f64>| {
        for (a, &r) in vars.iter().enumerate() {
            for (b, &col) in vars.iter().enumerate() {
                let v = m[(a, b)];
                if r <= col && r < n && col < n && v != 0.0 {
                    out.push((r, col, v));
                }
            }
        }
    };
    for block in blocks {
        if block.vars.is_empty() || !block.values.iter().all(|v| v.is_finite()) {
            continue;
        }
        let eig = nalgebra::SymmetricEigen::new(block.values.clone());
        let v = &eig.eigenvectors;
        let rebuilt =
            |f: fn(f64) -> f64| v * DMatrix::from_diagonal(&eig.eigenvalues.map(f)) * v.transpose();
        match how {
            Convexify::Curvature => {
                push(&mut model, &block.vars, &rebuilt(|e| e));
                push(&mut projected, &block.vars, &rebuilt(|e| e.max(0.0)));
            }
            Convexify::Project => push(&mut model, &block.vars, &rebuilt(|e| e.max(0.0))),
            Convexify::Mirror => push(&mut model, &block.vars, &rebuilt(f64::abs)),
        }
    }
    let merged = |mut t: Triplets| {
        // Stable: entries at one place are summed in the blocks' order.
        t.sort_by_key(|&(r, c, _)| (r, c));
        let mut out: Triplets = Vec::with_capacity(t.len());
        for (r, c, v) in t {
            match out.last_mut() {
                Some(last) if (last.0, last.1) == (r, c) => last.2 += v,
                _ => out.push((r, c, v)),
            }
        }
        out
    };
    let fallback = (how == Convexify::Curvature).then(|| merged(projected));
    (merged(model), fallback)
}

/// Upper-triangle triplets `(row, column, value)` of a sparse symmetric matrix.
type Triplets = Vec<(usize, usize, f64)>;

/// The correction `p` of a rejected full step `d`: with the BFGS model the least-norm step
/// `p = -J_A' (J_A J_A')⁺ c_A(x + d)` over the active constraints (variables on their bound
/// held); with the exact Hessian the subproblem again with the trial point's constraint values,
/// `c_W(x + d) - J_W d` in place of `c_W` (Nocedal & Wright, 18.3), whose solution is `d + p`.
#[allow(clippy::too_many_arguments)]
fn second_order_correction(
    sub: &Subproblem,
    working: &[usize],
    step: &QpStep,
    c_trial: &[f64],
    jd: &DVector<f64>,
    x: &[f64],
    lower: &[f64],
    penalty: f64,
    settings: &SqpSettings,
) -> Option<DVector<f64>> {
    match sub.hessian {
        Hessian::Dense(_) => least_norm_correction(
            sub.jac,
            working,
            sub.equalities,
            step,
            c_trial,
            sub.bounds,
            x,
            lower,
            &step.d,
        ),
        Hessian::Sparse(_) => {
            let rhs: Vec<f64> = working
                .iter()
                .zip(jd.iter())
                .map(|(&i, jd)| jd - c_trial[i])
                .collect();
            let (corrected, _) = sub.solve(&rhs, penalty, settings)?;
            (corrected.slack == 0.0).then(|| corrected.d - &step.d)
        }
    }
}

/// With the exact model, the second-order correction is tried only for steps at most this
/// fraction of each variable (of its step floor where larger): measured on the bench's 2R and
/// 3R 100-point paths and P2, 8-25 % faster than always, the same iterations.
const SOC_RELATIVE_STEP: f64 = 0.1;

/// With the exact model, a solve whose KKT error (the largest residual over its tolerance) has
/// not fallen below `STALL_PROGRESS` of its last level, nor its objective moved by more than
/// `STALL_OBJECTIVE` relative, for this many iterations has stalled: Newton's method near a
/// regular KKT point gains digits each iteration, and one that crawls is at a row that is not
/// twice differentiable there (a velocity peak at a cruise) or steps at rounding level. Measured
/// on the bench's 2R 300-point path: two polish rounds spent 190 iterations each (80 ms apiece)
/// without gaining a digit before the iteration limit handed them to the interior-point solver.
const STALL_WINDOW: usize = 15;
/// See `STALL_WINDOW`.
const STALL_PROGRESS: f64 = 0.5;
/// See `STALL_WINDOW`.
const STALL_OBJECTIVE: f64 = 1e-9;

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
    jac: &SparseRows,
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
    let mut column = vec![usize::MAX; n];
    for (k, &i) in free.iter().enumerate() {
        column[i] = k;
    }
    let mut ja = DMatrix::zeros(active.len(), free.len());
    for (r, &k) in active.iter().enumerate() {
        for &(col, v) in &jac[k] {
            if column[col] != usize::MAX {
                ja[(r, column[col])] = v;
            }
        }
    }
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
pub(crate) fn violation(i: usize, v: f64, equalities: usize) -> f64 {
    if i < equalities { v.abs() } else { v.max(0.0) }
}

/// Per-variable step bounds of one subproblem.
struct StepBounds {
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// Whether `lower[i]` is the variable's own bound (not the step limit).
    lower_is_bound: Vec<bool>,
}

impl StepBounds {
    /// How many of the bounds are finite (each is a row of a subproblem).
    fn finite(&self) -> usize {
        self.lower
            .iter()
            .chain(&self.upper)
            .filter(|b| b.is_finite())
            .count()
    }

    /// `1 / Δ_i²`: the curvature scale of variable `i` within its step bound (0 where the
    /// step is unbounded).
    fn scale(&self, i: usize) -> f64 {
        1.0 / (self.upper[i] * self.upper[i])
    }
}

fn step_bounds(x: &[f64], lower: &[f64], floors: &[f64], settings: &SqpSettings) -> StepBounds {
    let mut b = StepBounds {
        lower: vec![],
        upper: vec![],
        lower_is_bound: vec![],
    };
    for ((xi, lo), floor) in x.iter().zip(lower).zip(floors) {
        let delta = settings.max_relative_step * xi.abs().max(*floor);
        let to_bound = lo - xi;
        b.lower_is_bound.push(lo.is_finite() && to_bound >= -delta);
        b.lower.push(to_bound.max(-delta));
        b.upper.push(delta);
    }
    b
}

/// One iteration's quadratic subproblem, `min g'd + d'Bd/2 s.t. J_E d = rhs_E, J_I d <= rhs_I`,
/// step bounds (the first `equalities` rows of `jac` are equalities), and for each working row
/// with a cone ([`Nlp::cone`]) that cone on its coefficients' linearisation `c + J_c d` in
/// place of the row: with one more variable `w` per cone, `c1 + J_1 d + w >= 0` and
/// `(c0 + c2 + (J_0 + J_2) d, c0 - c2 + (J_0 - J_2) d, 2w)` in the second-order cone, which
/// is `w² <= c0 c2` with `c0, c2 >= 0`: together, exactly `c1 >= -sqrt(c0 c2)`, the condition
/// for the quadratic to be nonnegative on `[0, 1]`.
struct Subproblem<'a> {
    hessian: Hessian<'a>,
    g: &'a DVector<f64>,
    jac: &'a SparseRows,
    equalities: usize,
    bounds: &'a StepBounds,
    /// The working rows (positions in `jac`) that are cones, with their models.
    cones: &'a [(usize, Cone)],
    /// The last subproblem's active set on these rows and bounds, for the sparse QP solver to
    /// try first ([`qp::solve_predicted`]).
    guess: Option<&'a qp::ActiveSet>,
}

impl Subproblem<'_> {
    /// Solves it with right-hand side `rhs`; if that is infeasible, the elastic form
    /// `|J_E d - rhs_E| <= v, J_I d - v <= rhs_I, v >= 0` with `ELASTIC_WEIGHT * max(1, penalty) * v`
    /// added to the objective (which minimises the linearised violation first).
    fn solve(&self, rhs: &[f64], penalty: f64, settings: &SqpSettings) -> Option<(QpStep, QpSize)> {
        let elastic = || self.solve_qp(rhs, Some(ELASTIC_WEIGHT * penalty.max(1.0)), settings);
        if let (Hessian::Dense(hessian), true) = (self.hessian, self.cones.is_empty())
            && settings.active_set
        {
            match self.solve_active_set(hessian, rhs, settings) {
                Ok(step) => return Some(step),
                // Inconsistent linearisation: the elastic form, as when Clarabel finds it so.
                Err(ActiveSetError::Infeasible) => return elastic(),
                Err(_) => {}
            }
        }
        if matches!(self.hessian, Hessian::Sparse(_))
            && self.cones.is_empty()
            && settings.sparse_qp
            && let Some(step) = self.solve_sparse(rhs, settings)
        {
            return Some(step);
        }
        self.solve_qp(rhs, None, settings).or_else(elastic)
    }

    /// The subproblem (its Hessian sparse, no cones) by the condensed interior-point method
    /// ([`qp`]); `None` where it fails (Clarabel then solves it, and judges an inconsistent
    /// one).
    fn solve_sparse(&self, rhs: &[f64], settings: &SqpSettings) -> Option<(QpStep, QpSize)> {
        let n = self.g.len();
        let p = self.hessian_triplets(n);
        // The same rows as Clarabel's.
        let rows: Vec<Vec<(usize, f64)>> =
            self.jac.iter().map(|r| significant(r).collect()).collect();
        let g: Vec<f64> = self.g.iter().copied().collect();
        let problem = qp::SparseQp {
            hessian: &p,
            gradient: &g,
            rows: &rows,
            rhs,
            equalities: self.equalities,
            lower: &self.bounds.lower,
            upper: &self.bounds.upper,
        };
        let solved = qp::solve_predicted(&problem, settings.qp_tol, self.guess);
        if settings.trace {
            match &solved {
                Ok(sol) if sol.predicted => eprintln!(
                    "    subproblem by its predicted active set in {} solves",
                    sol.predicted_passes
                ),
                Ok(sol) => eprintln!(
                    "    subproblem by interior point in {} iterations ({} predicted solves)",
                    sol.iterations, sol.predicted_passes
                ),
                Err(e) => eprintln!("    subproblem by interior point failed: {e:?}"),
            }
        }
        let sol = solved.ok()?;
        let bounds = self.bounds.finite();
        let size = QpSize {
            vars: n,
            rows: rows.len() + bounds,
            hessian_entries: p.len(),
            constraint_entries: rows.iter().map(Vec::len).sum::<usize>() + bounds,
        };
        let step = QpStep {
            d: DVector::from_vec(sol.x),
            lambda: sol.row_multipliers,
            mu_lower: sol.lower_multipliers,
            slack: 0.0,
            cone_duals: Vec::new(),
            active: Some(sol.active),
        };
        Some((step, size))
    }

    /// The subproblem by the dense active-set method (its Hessian is `hessian`, it has no
    /// cones).
    fn solve_active_set(
        &self,
        hessian: &DMatrix<f64>,
        rhs: &[f64],
        settings: &SqpSettings,
    ) -> Result<(QpStep, QpSize), ActiveSetError> {
        let n = self.g.len();
        let qp = DenseQp {
            hessian,
            gradient: self.g,
            rows: self.jac,
            rhs,
            equalities: self.equalities,
            lower: &self.bounds.lower,
            upper: &self.bounds.upper,
        };
        let sol = activeset::solve(&qp)?;
        if settings.trace {
            eprintln!(
                "    subproblem by active set in {} iterations",
                sol.iterations
            );
        }
        let bounds = self.bounds.finite();
        let size = QpSize {
            vars: n,
            rows: self.jac.len() + bounds,
            hessian_entries: (0..n)
                .map(|c| (0..=c).filter(|&r| hessian[(r, c)] != 0.0).count())
                .sum(),
            constraint_entries: self.jac.num_entries() + bounds,
        };
        let step = QpStep {
            d: sol.x,
            lambda: sol.row_multipliers,
            mu_lower: sol.lower_multipliers,
            slack: 0.0,
            cone_duals: Vec::new(),
            active: None,
        };
        Ok((step, size))
    }

    /// The subproblem's Hessian as upper-triangle triplets (with the exact model's
    /// regularisation).
    fn hessian_triplets(&self, n: usize) -> Vec<(usize, usize, f64)> {
        match self.hessian {
            Hessian::Dense(hessian) => {
                let mut p = Vec::new();
                for col in 0..n {
                    for r in 0..=col {
                        let v = hessian[(r, col)];
                        if v != 0.0 {
                            p.push((r, col, v));
                        }
                    }
                }
                p
            }
            Hessian::Sparse(t) => {
                // A small diagonal keeps the model strictly convex where no constraint curves
                // (the objective is often linear): the step bounds do the rest.
                let mut p = t.to_vec();
                p.extend((0..n).map(|i| (i, i, EXACT_REGULARISATION * self.bounds.scale(i))));
                p
            }
        }
    }

    fn solve_qp(
        &self,
        rhs: &[f64],
        elastic: Option<f64>,
        sqp: &SqpSettings,
    ) -> Option<(QpStep, QpSize)> {
        let (g, jac, equalities, bounds) = (self.g, self.jac, self.equalities, self.bounds);
        let finite = |v: &f64| v.is_finite();
        let model_finite = match self.hessian {
            Hessian::Dense(b) => b.iter().all(finite),
            Hessian::Sparse(t) => t.iter().all(|e| e.2.is_finite()),
        };
        if !(model_finite
            && g.iter().all(finite)
            && jac.all_finite()
            && rhs.iter().all(finite)
            && !bounds.lower.iter().chain(&bounds.upper).any(|v| v.is_nan()))
        {
            return None;
        }
        if !self.cones.iter().all(|(_, c)| {
            c.values
                .iter()
                .chain(c.gradients.iter().flatten().map(|e| &e.1))
                .all(finite)
        }) {
            return None;
        }
        let n = g.len();
        let m = jac.len();
        let nc = self.cones.len();
        let nv = n + usize::from(elastic.is_some()) + nc;
        let w_col = |k: usize| n + usize::from(elastic.is_some()) + k;
        let mut is_cone = vec![false; m];
        for &(at, _) in self.cones {
            is_cone[at] = true;
        }
        // Rows: [equalities, if not elastic], working inequalities, [equalities mirrored, if
        // elastic: -J_E d - v <= -rhs_E], step lower bounds, step upper bounds, [slack >= 0].
        let mirrored = if elastic.is_some() { equalities } else { 0 };
        let zero_rows = equalities - mirrored;
        let mut triplets: Vec<(usize, usize, f64)> = Vec::new();
        let mut b = Vec::with_capacity(m + mirrored + 2 * n + 1);
        // Row `r` of the Jacobian, times `sign`, as row `at` of the constraint matrix.
        let row = |r: usize, at: usize, sign: f64| {
            significant(&jac[r]).map(move |(col, v)| (at, col, sign * v))
        };
        for r in 0..m {
            if is_cone[r] {
                // Its cone stands for it (below): an empty row, `0 <= 1`.
                b.push(1.0);
                continue;
            }
            triplets.extend(row(r, r, 1.0));
            if elastic.is_some() {
                triplets.push((r, n, -1.0));
            }
            b.push(rhs[r]);
        }
        for r in 0..mirrored {
            triplets.extend(row(r, m + r, -1.0));
            triplets.push((m + r, n, -1.0));
            b.push(-rhs[r]);
        }
        let m = m + mirrored;
        // Step bounds: a row each where the bound is finite (a variable whose step is unbounded,
        // held by the equalities, has none).
        let lower_rows: Vec<usize> = (0..n).filter(|&i| bounds.lower[i].is_finite()).collect();
        let upper_rows: Vec<usize> = (0..n).filter(|&i| bounds.upper[i].is_finite()).collect();
        for (k, &i) in lower_rows.iter().enumerate() {
            triplets.push((m + k, i, -1.0));
            b.push(-bounds.lower[i]);
        }
        let m_upper = m + lower_rows.len();
        for (k, &i) in upper_rows.iter().enumerate() {
            triplets.push((m_upper + k, i, 1.0));
            b.push(bounds.upper[i]);
        }
        let mut rows = m_upper + upper_rows.len() + usize::from(elastic.is_some());
        if elastic.is_some() {
            triplets.push((rows - 1, n, -1.0));
            b.push(0.0);
        }
        // The cones: `c1 + J_1 d + w (+ v) >= 0` among the nonnegative rows, then the
        // second-order cones (the elastic slack `v` shifts the quadratic up by `v`).
        let first_linear = rows;
        for (k, (_, cone)) in self.cones.iter().enumerate() {
            let r = first_linear + k;
            triplets.extend(cone.gradients[1].iter().map(|&(col, v)| (r, col, -v)));
            triplets.push((r, w_col(k), -1.0));
            if elastic.is_some() {
                triplets.push((r, n, -1.0));
            }
            b.push(cone.values[1]);
        }
        let first_soc = first_linear + nc;
        for (k, (_, cone)) in self.cones.iter().enumerate() {
            let r = first_soc + 3 * k;
            let [c0, _, c2] = cone.values;
            for &(col, v) in &cone.gradients[0] {
                triplets.extend([(r, col, -v), (r + 1, col, -v)]);
            }
            for &(col, v) in &cone.gradients[2] {
                triplets.extend([(r, col, -v), (r + 1, col, v)]);
            }
            if elastic.is_some() {
                triplets.push((r, n, -2.0));
            }
            triplets.push((r + 2, w_col(k), -2.0));
            b.extend([c0 + c2, c0 - c2, 0.0]);
        }
        rows = first_soc + 3 * nc;
        let a = csc_from_triplets(rows, nv, &triplets);
        let mut hessian = self.hessian_triplets(n);
        // The cones' variables `w` are free between `-c1` and `sqrt(c0 c2)`: a small curvature
        // makes the subproblem's solution unique (the least `w`).
        hessian.extend((0..nc).map(|k| (w_col(k), w_col(k), EXACT_REGULARISATION)));
        let p = csc_from_triplets(nv, nv, &hessian);
        let size = QpSize {
            vars: nv,
            rows,
            hessian_entries: p.nzval.len(),
            constraint_entries: a.nzval.len(),
        };
        let mut q: Vec<f64> = g.iter().copied().collect();
        if let Some(weight) = elastic {
            q.push(weight);
        }
        q.resize(nv, 0.0);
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
        let mut cones = Vec::with_capacity(2 + nc);
        if zero_rows > 0 {
            cones.push(ZeroConeT(zero_rows));
        }
        cones.push(NonnegativeConeT(first_soc - zero_rows));
        cones.extend((0..nc).map(|_| SecondOrderConeT(3)));
        let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).ok()?;
        solver.solve();
        if sqp.trace {
            let (status, iterations) = (solver.solution.status, solver.solution.iterations);
            eprintln!("    subproblem {status:?} in {iterations} iterations");
        }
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
        let mut mu_lower = vec![0.0; n];
        for (k, &i) in lower_rows.iter().enumerate() {
            mu_lower[i] = sol.z[m + k];
        }
        // A cone's duals as weights on its coefficients; its row's multiplier is their sum
        // (the row's own where the quadratic's minimum is at one point s: the weights are then
        // that multiplier times ((1-s)², 2s(1-s), s²), which sum to one).
        let cone_duals: Vec<[f64; 3]> = (0..nc)
            .map(|k| {
                let y = sol.z[first_linear + k];
                let (z0, z1) = (sol.z[first_soc + 3 * k], sol.z[first_soc + 3 * k + 1]);
                [z0 + z1, y, z0 - z1]
            })
            .collect();
        for (&(at, _), w) in self.cones.iter().zip(&cone_duals) {
            lambda[at] = w.iter().sum();
        }
        let step = QpStep {
            d: DVector::from_column_slice(&sol.x[..n]),
            lambda,
            mu_lower,
            slack: if elastic.is_some() {
                sol.x[n].max(0.0)
            } else {
                0.0
            },
            cone_duals,
            active: None,
        };
        Some((step, size))
    }
}

/// A Jacobian row's entries above rounding level of the row: those below stay out of the
/// subproblem, as they add no information but fill the factorisation (see
/// `QP_JACOBIAN_DROP`).
fn significant(row: &[(usize, f64)]) -> impl Iterator<Item = (usize, f64)> + '_ {
    let floor = QP_JACOBIAN_DROP * row.iter().fold(0.0_f64, |a, e| a.max(e.1.abs()));
    row.iter().copied().filter(move |e| e.1.abs() > floor)
}

/// Diagonal added to an exact Hessian's subproblem, per unit of the inverse squared step bound
/// of each variable (dimensionless: a curvature that changes the objective by this fraction of
/// the gradient's scale over a full step).
const EXACT_REGULARISATION: f64 = 1e-8;

/// A CSC matrix from triplets; entries at the same position are summed.
pub(crate) fn csc_from_triplets(
    rows: usize,
    cols: usize,
    triplets: &[(usize, usize, f64)],
) -> CscMatrix<f64> {
    let mut sorted = triplets.to_vec();
    sorted.sort_by_key(|&(r, c, _)| (c, r));
    let mut colptr = vec![0; cols + 1];
    let mut rowval: Vec<usize> = Vec::with_capacity(sorted.len());
    let mut nzval: Vec<f64> = Vec::with_capacity(sorted.len());
    let mut last = None;
    for &(r, c, v) in &sorted {
        if last == Some((r, c)) {
            if let Some(x) = nzval.last_mut() {
                *x += v;
            }
            continue;
        }
        last = Some((r, c));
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
pub(crate) fn residuals(
    g: &DVector<f64>,
    jac: &SparseRows,
    working: &[usize],
    multipliers: &[f64],
    bound_multipliers: &[f64],
    c: &[f64],
    equalities: usize,
    x: &[f64],
    lower: &[f64],
) -> KktResiduals {
    let lambda: Vec<f64> = working.iter().map(|&i| multipliers[i]).collect();
    let grad_l =
        g + transpose_times(jac, &lambda, g.len()) - DVector::from_column_slice(bound_multipliers);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_csc_matrix_from_triplets_sums_duplicates_in_input_order() {
        // Unsorted, with duplicates; the reference sums each position's values in the order
        // given (so rounding is the same), from a map ordered by (column, row).
        let triplets = [
            (2, 1, 0.1),
            (0, 0, 1.0),
            (1, 1, 2.0),
            (2, 1, 0.2),
            (0, 2, 3.0),
            (2, 1, 1e16),
            (1, 0, -1.0),
            (1, 1, 0.5),
        ];
        let mut reference = std::collections::BTreeMap::new();
        for &(r, c, v) in &triplets {
            *reference.entry((c, r)).or_insert(0.0) += v;
        }
        let m = csc_from_triplets(3, 3, &triplets);
        assert_eq!(m.colptr, vec![0, 2, 4, 5]);
        let entries: Vec<((usize, usize), f64)> = (0..3)
            .flat_map(|c| (m.colptr[c]..m.colptr[c + 1]).map(move |k| (c, k)))
            .map(|(c, k)| ((c, m.rowval[k]), m.nzval[k]))
            .collect();
        assert_eq!(entries, reference.into_iter().collect::<Vec<_>>());
    }
}
