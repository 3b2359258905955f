//! A primal-dual interior-point solver for the problems [`super::sqp`] solves, when
//! they give the Lagrangian's exact Hessian (IPOPT's design: Wächter & Biegler, "On the
//! implementation of an interior-point filter line-search algorithm for large-scale nonlinear
//! programming", Math. Prog. 106, 2006).
//!
//! ```text
//! minimise f(x) - μ Σ ln s_i - μ Σ ln(x_j - lo_j)  subject to  c_E(x) = 0,  c_I(x) + s = 0
//! ```
//!
//! for a decreasing barrier parameter `μ` (Fiacco-McCormick: each barrier problem solved to
//! `κ_ε μ`, then `μ ← max(μ_min, min(κ_μ μ, μ^1.5))`). Each iteration takes one Newton step on
//! the primal-dual equations, from the augmented system
//!
//! ```text
//! [ W + Σ_x + δ_w I   J_E'   J_I'        ] [dx  ]     [ ∇f + J'y - μ/(x - lo) ]
//! [ J_E              -δ_c I  0           ] [dy_E] = - [ c_E                   ]
//! [ J_I               0     -S/Y - δ_c I ] [dy_I]     [ c_I + μ/y             ]
//! ```
//!
//! its inequality rows condensed into the first block (`dy_I = (Y/S)(J_I dx - r_I)`, a system
//! of `n + n_E` unknowns whose pattern the rows added between solves leave as it was),
//! factored sparse by LDL' (Clarabel's QDLDL with an approximate-minimum-degree ordering), its
//! inertia corrected by `δ_w` until it has exactly `n` positive pivots (IPOPT's Algorithm IC),
//! the small `δ_c` removed again by iterative refinement. Steps keep `s` and `x - lo` positive
//! by the fraction-to-boundary rule and are accepted by IPOPT's filter line search, with its
//! second-order correction. Where the line search finds no acceptable step, IPOPT's feasibility
//! restoration phase (`plan::restoration`, private) minimises the ℓ1 infeasibility near the point,
//! by this same solver (its relaxations eliminated from its KKT systems, which then have the
//! problem's own pattern and ordering), until the filter accepts a point; where that fails too
//! (a local minimum of infeasibility) the solver reports [`SqpStatus::Stalled`] and the caller
//! falls back on the SQP.
//!
//! The barrier handles degenerate optima (many more active rows than degrees of freedom, which
//! the SQP's subproblems cannot resolve to rounding), and the cost of an iteration is one
//! sparse factorisation: linear in a banded problem's length.
//!
//! The report is the SQP's ([`SqpReport`]), its KKT residuals computed by the same definition,
//! so a point is `Converged` by the same test whichever solver found it.

use std::borrow::Cow;

use clarabel::algebra::CscMatrix;
use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettingsBuilder};
use nalgebra::DVector;

use crate::plan::restoration::{self, Restoration};
use crate::plan::sqp::{
    self, KktResiduals, Nlp, QpSize, SparseRows, SqpReport, SqpSettings, SqpStatus,
};

/// Settings of [`solve`].
#[derive(Clone, Debug)]
pub struct InteriorSettings {
    /// Iteration limit.
    pub max_iterations: usize,
    /// Largest constraint violation of a converged point (as [`SqpSettings::feasibility_tol`]).
    pub feasibility_tol: f64,
    /// Largest stationarity and complementarity residual (as [`SqpSettings::kkt_tol`]).
    pub kkt_tol: f64,
    /// The first barrier parameter (IPOPT's `mu_init`, 0.1).
    pub initial_barrier: f64,
    /// One line per iteration to stderr.
    pub trace: bool,
    /// Wall-clock time after which the solver stops with [`SqpStatus::TimeLimit`].
    pub deadline: Option<std::time::Instant>,
}

impl InteriorSettings {
    /// The SQP's tolerances, limits and trace.
    pub fn from_sqp(s: &SqpSettings) -> Self {
        Self {
            max_iterations: s.max_iterations,
            feasibility_tol: s.feasibility_tol,
            kkt_tol: s.kkt_tol,
            initial_barrier: INITIAL_BARRIER,
            trace: s.trace,
            deadline: s.deadline,
        }
    }
}

impl Default for InteriorSettings {
    fn default() -> Self {
        Self::from_sqp(&SqpSettings::default())
    }
}

/// IPOPT's `mu_init`.
const INITIAL_BARRIER: f64 = 0.1;
/// A barrier problem counts as solved at an error of `BARRIER_TOL_FACTOR μ` (IPOPT's κ_ε).
const BARRIER_TOL_FACTOR: f64 = 10.0;
/// Linear and superlinear rates of the barrier update (κ_μ, θ_μ).
const BARRIER_LINEAR: f64 = 0.2;
const BARRIER_POWER: f64 = 1.5;
/// Fraction-to-boundary parameter's floor (τ_min).
const TAU_MIN: f64 = 0.99;
/// Slacks and bounded variables start at least this far inside (κ_1, relative to max(1, |v|)).
const BOUND_PUSH: f64 = 1e-2;
/// The filter's bound on the violation (L1, over rows normalised by their limits) is
/// `1e4 max(θ0, THETA_MAX_FLOOR)` (IPOPT's 1e4 max(θ0, 1)). From a feasible start (θ0 ≈ 0),
/// IPOPT's bound let the first steps reach θ = 3.2e3 on a 3R 300-point path, and 120
/// iterations went to coming back. Measured on 12 3R 300-point paths: 1 -> 2646 iterations
/// in all, 0.1 -> 2446, 0.01 -> 1971, 0.001 -> 2067; at 1e-4 the 3R path's first solve
/// stalls.
const THETA_MAX_FLOOR: f64 = 1e-2;
/// Least slack (IPOPT's `slack_move`, machine epsilon to the power 3/4, about 1.8e-12):
/// 100 times below the feasibility tolerance, so a row it relaxes still holds to it.
const SLACK_FLOOR: f64 = 1.818_989_403_545_856e-12;
/// Bound multipliers are kept within this factor of `μ / slack` (κ_Σ).
const SIGMA_SAFEGUARD: f64 = 1e10;
/// Static regularisation of the constraint block (dimensionless; removed by refinement).
const DUAL_REGULARISATION: f64 = 1e-9;
/// Inertia correction: first `δ_w`, its growth factors (first time, later), its ceiling.
const DELTA_W_FIRST: f64 = 1e-4;
const DELTA_W_GROWTH_FIRST: f64 = 100.0;
const DELTA_W_GROWTH: f64 = 8.0;
const DELTA_W_MAX: f64 = 1e40;
/// Iterative-refinement steps of each linear solve, at most.
const REFINEMENT_STEPS: usize = 6;
/// Filter line search (IPOPT's γ_θ, γ_φ, δ, s_θ, s_φ, η_φ, γ_α).
const GAMMA_THETA: f64 = 1e-5;
const GAMMA_PHI: f64 = 1e-8;
const SWITCH_DELTA: f64 = 1.0;
const SWITCH_S_THETA: f64 = 1.1;
const SWITCH_S_PHI: f64 = 2.3;
const ARMIJO_ETA: f64 = 1e-8;
const ALPHA_MIN_FACTOR: f64 = 0.05;
/// Second-order corrections per iteration, and the reduction of infeasibility each must give.
const SOC_MAX: usize = 4;
const SOC_KAPPA: f64 = 0.99;
/// Scaling of the barrier error's dual terms (IPOPT's s_max).
const DUAL_SCALE_MAX: f64 = 100.0;
/// Multipliers below this fraction of the largest leave the Hessian: the barrier's
/// multipliers of inactive rows (`μ / s`, never zero), whose curvature changes the Newton
/// step by about that fraction, and whose nested-dual passes were most of an iteration's
/// cost. The step is then an inexact Newton step; the convergence test is unchanged (exact
/// gradients). Measured on the 40 generated paths at 100 points: 1e-8 (rounding) 85.5 s,
/// 1e-4 60.7 s, 1e-3 62.1 s, every plan converged to the same T (`docs/design-planning-at-scale.md`).
const HESSIAN_MULTIPLIER_DROP: f64 = 1e-4;

/// The primal-dual iterate.
#[derive(Clone)]
struct Iterate {
    x: Vec<f64>,
    /// Slacks of the inequalities.
    s: Vec<f64>,
    /// Multipliers: the equalities', then the inequalities' (positive).
    y: Vec<f64>,
    /// Multipliers of the bounds (zero where a variable has none).
    z: Vec<f64>,
}

/// Constraint values and what the line search needs of a primal point.
struct Trial {
    c: Vec<f64>,
    f: f64,
    theta: f64,
    phi: f64,
}

/// The search direction.
struct Direction {
    dx: Vec<f64>,
    ds: Vec<f64>,
    dy: Vec<f64>,
    dz: Vec<f64>,
}

/// Minimises `problem` from `x0` (which need not be feasible). `multipliers` (one per
/// constraint), if given, warm-start the solve: with them the slacks start close to the
/// constraints and a small [`InteriorSettings::initial_barrier`] continues from a nearby
/// problem's solution. A problem without an exact
/// Hessian ([`Nlp::lagrangian_hessian`] `None`) is reported `Stalled` at once.
pub fn solve(
    problem: &impl Nlp,
    x0: &[f64],
    multipliers: Option<&[f64]>,
    settings: &InteriorSettings,
) -> SqpReport {
    solve_reusing(
        problem,
        x0,
        multipliers,
        settings,
        &mut KktOrdering::default(),
    )
}

/// [`solve`], with the fill-reducing ordering of its KKT systems carried in `ordering` from
/// one solve to the next: for a sequence of problems whose later ones have rows appended
/// (the planner's exchange passes), where AMD would otherwise run again for each. The
/// systems are condensed to the variables and equalities, so a row appended on the variables
/// of earlier rows leaves their pattern as it was; where it differs, the pattern widens to
/// the union and is ordered anew.
pub fn solve_reusing(
    problem: &impl Nlp,
    x0: &[f64],
    multipliers: Option<&[f64]>,
    settings: &InteriorSettings,
    ordering: &mut KktOrdering,
) -> SqpReport {
    solve_continuing(problem, x0, multipliers, None, settings, ordering).0
}

/// [`solve_reusing`], continued from `from` where given: the last iterate of a converged solve
/// of the same problem (its rows, in their order) at about `x0`, whose slacks, multipliers and
/// barrier are taken as they were, so a solve to a tighter tolerance goes on where that one
/// stopped. The warm start from multipliers alone pushes each slack to `μ / λ` (the room the
/// rows added between solves need), which moved the 2R 1000-point plan's polish round (the
/// exploration's rows) off its point: 23 iterations against 11 continued. `from` is ignored
/// where its sizes are not the problem's or a value is not finite (or a slack or an
/// inequality's multiplier not positive). Returns the report and, where it converged, the
/// final iterate to continue from.
pub fn solve_continuing(
    problem: &impl Nlp,
    x0: &[f64],
    multipliers: Option<&[f64]>,
    from: Option<&InteriorState>,
    settings: &InteriorSettings,
    ordering: &mut KktOrdering,
) -> (SqpReport, Option<InteriorState>) {
    let outcome = run(
        problem,
        x0,
        multipliers,
        from,
        settings,
        Phase::Optimise,
        &mut ordering.0,
    );
    (outcome.report, outcome.state)
}

/// The last iterate of a converged solve ([`solve_continuing`]): the inequalities' slacks, the
/// multipliers, the bounds' multipliers and the barrier parameter.
#[derive(Clone, Debug)]
pub struct InteriorState {
    s: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    mu: f64,
}

/// The fill-reducing ordering [`solve_reusing`] carries between solves (empty at first).
#[derive(Default)]
pub struct KktOrdering(Option<Ordering>);

/// What a run of the solver is for.
#[derive(Clone, Copy)]
enum Phase<'e> {
    /// The problem's own solution, with restorations where the line search fails.
    Optimise,
    /// A restoration problem ([`Restoration`]): its start is used as given (interior already),
    /// it has no restoration of its own, and it ends as soon as `exit` accepts its iterate
    /// (`x`, the inequalities' slacks).
    Restore(&'e dyn Fn(&[f64], &[f64]) -> bool),
}

/// How a run ended.
struct Outcome {
    report: SqpReport,
    /// The inequalities' slacks at the end.
    slacks: Vec<f64>,
    /// A restoration run whose `exit` accepted its iterate.
    restored: bool,
    /// The final iterate of a converged solve of the problem itself.
    state: Option<InteriorState>,
}

fn run(
    problem: &dyn Nlp,
    x0: &[f64],
    multipliers: Option<&[f64]>,
    from: Option<&InteriorState>,
    settings: &InteriorSettings,
    phase: Phase,
    ordering: &mut Option<Ordering>,
) -> Outcome {
    let n = problem.num_vars();
    let ne = problem.num_equalities();
    let lower = problem.lower_bounds();
    let bounded: Vec<bool> = lower.iter().map(|l| l.is_finite()).collect();
    let mut x: Vec<f64> = x0.to_vec();
    if matches!(phase, Phase::Optimise) {
        for j in 0..n {
            if bounded[j] {
                x[j] = x[j].max(lower[j] + BOUND_PUSH * lower[j].abs().max(1.0));
            }
        }
    }
    let c0 = problem.constraints(&x);
    let m = c0.len();
    let mi = m - ne.min(m);
    let mut out = SqpReport {
        status: SqpStatus::Stalled,
        x: x.clone(),
        objective: problem.objective(&x),
        multipliers: vec![0.0; m],
        bound_multipliers: vec![0.0; n],
        kkt: KktResiduals::default(),
        iterations: 0,
        qp_solves: 0,
        hessian: None,
        largest_qp: QpSize::default(),
    };
    if !out.objective.is_finite() || c0.iter().any(|v| !v.is_finite()) || ne > m {
        return Outcome {
            report: out,
            slacks: Vec::new(),
            restored: false,
            state: None,
        };
    }
    let mut mu = settings.initial_barrier;
    // Complementarity |y_i c_i| ≈ μ at a barrier problem's solution.
    let mu_min = 0.1 * settings.kkt_tol;
    let warm = multipliers.filter(|w| w.len() == m && w.iter().all(|v| v.is_finite()));
    let mut y = vec![0.0; m];
    let mut s = vec![0.0; mi];
    match warm {
        // Cold: slacks pushed inside (IPOPT's κ_1), multipliers central.
        None => {
            for i in 0..mi {
                let c = c0[ne + i];
                s[i] = (-c).max(BOUND_PUSH * c.abs().max(1.0));
                y[ne + i] = mu / s[i];
            }
        }
        // Warm (a nearby problem's solution and multipliers): each slack at least what
        // makes its complementarity μ, each multiplier at least central.
        Some(w) => {
            y[..ne].copy_from_slice(&w[..ne]);
            for i in 0..mi {
                let (c, lambda) = (c0[ne + i], w[ne + i].max(0.0));
                let floor = if lambda > 0.0 { mu / lambda } else { mu.sqrt() };
                s[i] = (-c).max(floor.min(BOUND_PUSH));
                y[ne + i] = lambda.max(mu / s[i]);
            }
        }
    }
    let z: Vec<f64> = (0..n)
        .map(|j| {
            if bounded[j] {
                mu / (x[j] - lower[j])
            } else {
                0.0
            }
        })
        .collect();
    let mut it = Iterate { x, s, y, z };
    // Continued: the last iterate's slacks and multipliers at its barrier.
    if let Some(f) = from.filter(|f| {
        let finite = |v: &[f64]| v.iter().all(|e| e.is_finite());
        f.s.len() == mi
            && f.y.len() == m
            && f.z.len() == n
            && finite(&f.s)
            && finite(&f.y)
            && finite(&f.z)
            && f.s.iter().chain(&f.y[ne..]).all(|&v| v > 0.0)
            && f.mu.is_finite()
            && f.mu > 0.0
    }) {
        it.s.clone_from(&f.s);
        it.y.clone_from(&f.y);
        it.z.clone_from(&f.z);
        mu = f.mu.max(mu_min);
    }
    let mut here = evaluate(problem, &it.x, &it.s, mu, &lower, ne);
    let theta0 = here.theta;
    // IPOPT's bound on the violation, 1e4 max(θ0, 1), with a lower floor for the problem's
    // own solve (see [`THETA_MAX_FLOOR`]).
    let floor = match phase {
        Phase::Optimise => THETA_MAX_FLOOR,
        Phase::Restore(_) => 1.0,
    };
    let theta_max = 1e4 * theta0.max(floor);
    let theta_min = 1e-4 * theta0.max(1.0);
    let mut filter: Vec<(f64, f64)> = Vec::new();
    let mut delta_w_last = 0.0_f64;
    let all: Vec<usize> = (0..m).collect();
    // Seconds in the Jacobians, Hessians, assembly, factorisations and trial points (trace).
    let mut prof = [0.0_f64; 5];
    // Iterations spent in restorations (they count against the limit), and whether this run,
    // a restoration itself, reached its exit.
    let mut restoration_iterations = 0;
    let mut restored = false;

    for iteration in 0..settings.max_iterations {
        out.iterations = iteration + restoration_iterations;
        if out.iterations >= settings.max_iterations {
            out.status = SqpStatus::MaxIterations;
            break;
        }
        if settings
            .deadline
            .is_some_and(|d| std::time::Instant::now() >= d)
        {
            out.status = SqpStatus::TimeLimit;
            break;
        }
        let g = problem.gradient(&it.x);
        let t0 = std::time::Instant::now();
        let jac = problem.jacobian(&it.x, &all);
        prof[0] += t0.elapsed().as_secs_f64();
        if !g.iter().all(|v| v.is_finite()) || !jac.all_finite() {
            out.status = SqpStatus::Stalled;
            break;
        }
        let kkt = sqp::residuals(&g, &jac, &all, &it.y, &it.z, &here.c, ne, &it.x, &lower);
        out.kkt = kkt;
        if kkt.within(settings.feasibility_tol, settings.kkt_tol) {
            out.status = SqpStatus::Converged;
            break;
        }
        // ∇f + J'y, for the barrier error and the step's right-hand side.
        let mut grad_l = g.clone();
        sqp::add_transpose_times(&mut grad_l, &jac, &it.y);
        // The barrier problem solved: a smaller barrier, a new filter.
        let mut reduced = false;
        while mu > mu_min
            && barrier_error(&grad_l, &it, &here.c, mu, &lower, ne) <= BARRIER_TOL_FACTOR * mu
        {
            mu = mu_min.max((BARRIER_LINEAR * mu).min(mu.powf(BARRIER_POWER)));
            reduced = true;
        }
        if reduced {
            // The same point and constraint values: its infeasibility against the slacks as
            // they are now (floored since its evaluation) and its barrier objective.
            here = Trial::of(here.c, here.f, &it.x, &it.s, mu, &lower, ne);
            filter.clear();
        }
        let tau = TAU_MIN.max(1.0 - mu);

        // The Lagrangian's Hessian, rows of negligible multiplier left out.
        let largest = it.y.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        let weights: Vec<f64> =
            it.y.iter()
                .map(|&v| {
                    if v.abs() < HESSIAN_MULTIPLIER_DROP * largest {
                        0.0
                    } else {
                        v
                    }
                })
                .collect();
        let t0 = std::time::Instant::now();
        let blocks = problem.lagrangian_hessian(&it.x, &weights);
        prof[1] += t0.elapsed().as_secs_f64();
        let Some(blocks) = blocks else {
            out.status = SqpStatus::Stalled;
            break;
        };
        let mut hessian: Vec<(usize, usize, f64)> = Vec::with_capacity(
            blocks
                .iter()
                .map(|b| b.vars.len() * (b.vars.len() + 1) / 2)
                .sum(),
        );
        for b in &blocks {
            // A block that is not finite is left out of the step's model (as the SQP does): it
            // can only cost the step, never the verdict, which the KKT residuals of finite
            // values and the plan's re-check decide.
            if !b.values.iter().all(|v| v.is_finite()) {
                continue;
            }
            for (a, &va) in b.vars.iter().enumerate() {
                for (bb, &vb) in b.vars.iter().enumerate() {
                    if va <= vb {
                        hessian.push((va, vb, b.values[(a, bb)]));
                    }
                }
            }
        }
        let t0 = std::time::Instant::now();
        // The restoration problem's relaxations are eliminated (see [`Eliminated`]).
        let eliminate = matches!(phase, Phase::Restore(_));
        let mut system = Kkt::assemble(hessian, &jac, &it, &lower, ne, eliminate);
        prof[2] += t0.elapsed().as_secs_f64();
        let t0 = std::time::Instant::now();
        out.largest_qp = out.largest_qp.max(QpSize {
            vars: n,
            rows: m,
            hessian_entries: system.hessian_entries,
            constraint_entries: system.constraint_entries,
        });
        let Some(delta_w) = system.factor(delta_w_last, mu, ordering) else {
            out.status = SqpStatus::Stalled;
            break;
        };
        if delta_w > 0.0 {
            delta_w_last = delta_w;
        }
        prof[3] += t0.elapsed().as_secs_f64();
        out.qp_solves += 1;

        // Right-hand side: the barrier problem's residuals.
        let mut rd: Vec<f64> = grad_l.iter().copied().collect();
        for j in 0..n {
            if bounded[j] {
                rd[j] -= mu / (it.x[j] - lower[j]);
            }
        }
        let constraint_rhs = |c_plus_s: &[f64]| -> Vec<f64> {
            // c_plus_s: c_E, then c_I + s.
            let mut r: Vec<f64> = rd.iter().map(|v| -v).collect();
            r.extend(c_plus_s[..ne].iter().map(|v| -v));
            for i in 0..mi {
                r.push(-(c_plus_s[ne + i] + mu / it.y[ne + i] - it.s[i]));
            }
            r
        };
        let residual_now = primal_residual(&here.c, &it.s, ne);
        let Some(dir) = system
            .solve(&constraint_rhs(&residual_now), ordering)
            .map(|sol| direction(&sol, &jac, &it, &residual_now, mu, &lower, ne))
        else {
            out.status = SqpStatus::Stalled;
            break;
        };
        let alpha_max =
            boundary_step(&it.s, &dir.ds, tau).min(bounded_step(&it.x, &dir.dx, &lower, tau));
        // The bound multipliers of unbounded variables are 0 and do not move.
        let alpha_z =
            boundary_step(&it.y[ne..], &dir.dy[ne..], tau).min(boundary_step(&it.z, &dir.dz, tau));

        // Filter line search.
        let dphi = barrier_slope(&g, &dir, &it, mu, &lower);
        let switching = |alpha: f64| {
            dphi < 0.0
                && alpha * (-dphi).powf(SWITCH_S_PHI)
                    > SWITCH_DELTA * here.theta.powf(SWITCH_S_THETA)
        };
        let alpha_min = ALPHA_MIN_FACTOR
            * if dphi < 0.0 {
                let mut a = GAMMA_THETA.min(GAMMA_PHI * here.theta / -dphi);
                if here.theta <= theta_min {
                    a = a.min(
                        SWITCH_DELTA * here.theta.powf(SWITCH_S_THETA) / (-dphi).powf(SWITCH_S_PHI),
                    );
                }
                a
            } else {
                GAMMA_THETA
            };
        let alpha_min = alpha_min.max(1e-14);
        let acceptable = |t: &Trial, alpha: f64| -> Option<bool> {
            // Some(f_type) when accepted.
            if !t.phi.is_finite() || t.theta >= theta_max {
                return None;
            }
            if filter.iter().any(|&(ft, fp)| t.theta >= ft && t.phi >= fp) {
                return None;
            }
            if here.theta <= theta_min && switching(alpha) {
                return (t.phi <= here.phi + ARMIJO_ETA * alpha * dphi).then_some(true);
            }
            (t.theta <= (1.0 - GAMMA_THETA) * here.theta
                || t.phi <= here.phi - GAMMA_PHI * here.theta)
                .then_some(false)
        };
        let mut alpha = alpha_max;
        let mut accepted: Option<(Iterate, Trial, bool, f64)> = None;
        let mut first = true;
        while alpha >= alpha_min {
            let cand = step(&it, &dir, alpha, alpha_z, ne);
            let t0 = std::time::Instant::now();
            let trial = evaluate(problem, &cand.x, &cand.s, mu, &lower, ne);
            prof[4] += t0.elapsed().as_secs_f64();
            if let Some(f_type) = acceptable(&trial, alpha) {
                accepted = Some((cand, trial, f_type, alpha));
                break;
            }
            if first && trial.theta >= here.theta && trial.theta.is_finite() {
                // Second-order correction: the constraints' curvature along the step.
                let mut soc_c: Vec<f64> = residual_now.iter().map(|v| alpha * v).collect();
                let mut trial_resid = primal_residual(&trial.c, &cand.s, ne);
                let mut theta_old = trial.theta;
                for _ in 0..SOC_MAX {
                    for (a, b) in soc_c.iter_mut().zip(&trial_resid) {
                        *a += b;
                    }
                    let Some(sol) = system.solve(&constraint_rhs(&soc_c), ordering) else {
                        break;
                    };
                    let d = direction(&sol, &jac, &it, &soc_c, mu, &lower, ne);
                    let a_soc = boundary_step(&it.s, &d.ds, tau)
                        .min(bounded_step(&it.x, &d.dx, &lower, tau));
                    let cand = step(&it, &d, a_soc, alpha_z, ne);
                    let t = evaluate(problem, &cand.x, &cand.s, mu, &lower, ne);
                    if let Some(f_type) = acceptable(&t, alpha) {
                        accepted = Some((cand, t, f_type, a_soc));
                        break;
                    }
                    if t.theta.is_nan() || t.theta > SOC_KAPPA * theta_old {
                        break;
                    }
                    theta_old = t.theta;
                    trial_resid = primal_residual(&t.c, &cand.s, ne);
                }
                if accepted.is_some() {
                    break;
                }
            }
            first = false;
            alpha *= 0.5;
        }
        let Some((mut next, trial, f_type, alpha)) = accepted else {
            if settings.trace {
                eprintln!(
                    "ipm {iteration}: line search failed (theta {:.3e}, dphi {:.3e}, alpha_max {:.3e})",
                    here.theta, dphi, alpha_max
                );
            }
            if matches!(phase, Phase::Restore(_)) {
                out.status = SqpStatus::Stalled;
                break;
            }
            // The feasibility restoration phase, from this point kept in the filter.
            filter.push((here.theta, here.phi));
            let budget = InteriorSettings {
                max_iterations: settings.max_iterations - out.iterations,
                ..settings.clone()
            };
            let (point, spent) = match restore(
                problem, &it, &here, mu, &filter, theta_max, &lower, &budget, ordering,
            ) {
                Ok(restored) => restored,
                Err(status) => {
                    if settings.trace {
                        eprintln!("ipm {iteration}: restoration failed ({status:?})");
                    }
                    out.status = match status {
                        SqpStatus::TimeLimit => SqpStatus::TimeLimit,
                        _ => SqpStatus::Stalled,
                    };
                    break;
                }
            };
            restoration_iterations += spent;
            it = point;
            here = evaluate(problem, &it.x, &it.s, mu, &lower, ne);
            out.iterations = iteration + 1 + restoration_iterations;
            continue;
        };
        if !f_type {
            filter.push((
                (1.0 - GAMMA_THETA) * here.theta,
                here.phi - GAMMA_PHI * here.theta,
            ));
        }
        // IPOPT's slack move: a slack is never smaller than SLACK_FLOOR, so one that
        // rounding has driven to zero under a violated row does not hold every later step at
        // the fraction-to-boundary (the row's bound moves by at most that much).
        for v in &mut next.s {
            *v = v.max(SLACK_FLOOR);
        }
        // Keep each bound multiplier within a factor of its central value.
        for i in 0..mi {
            let central = mu / next.s[i];
            next.y[ne + i] =
                next.y[ne + i].clamp(central / SIGMA_SAFEGUARD, central * SIGMA_SAFEGUARD);
        }
        for j in 0..n {
            if bounded[j] {
                let central = mu / (next.x[j] - lower[j]);
                next.z[j] = next.z[j].clamp(central / SIGMA_SAFEGUARD, central * SIGMA_SAFEGUARD);
            }
        }
        if settings.trace {
            eprintln!(
                "ipm {iteration}: f {:.12} mu {mu:.1e} theta {:.3e} stat {:.2e} compl {:.2e} alpha {alpha:.2e} alpha_z {alpha_z:.2e} delta_w {delta_w:.1e}",
                trial.f, trial.theta, kkt.stationarity, kkt.complementarity
            );
        }
        it = next;
        here = trial;
        out.iterations = iteration + 1 + restoration_iterations;
        if let Phase::Restore(exit) = phase
            && exit(&it.x, &it.s)
        {
            restored = true;
            out.status = SqpStatus::Converged;
            break;
        }
    }
    if settings.trace {
        let [jac, hess, assemble, factor, eval] = prof.map(|t| t * 1e3);
        eprintln!(
            "ipm time: Jacobians {jac:.1} ms, Hessians {hess:.1} ms, assembly {assemble:.1} ms, factorisations {factor:.1} ms, line search {eval:.1} ms"
        );
    }
    let state =
        (matches!(phase, Phase::Optimise) && out.status == SqpStatus::Converged).then(|| {
            InteriorState {
                s: it.s.clone(),
                y: it.y.clone(),
                z: it.z.clone(),
                mu,
            }
        });
    out.x = it.x;
    out.objective = here.f;
    out.multipliers = it.y;
    out.bound_multipliers = it.z;
    Outcome {
        report: out,
        slacks: it.s,
        restored,
        state,
    }
}

/// IPOPT's feasibility restoration phase from `it` (where the line search failed, `here` its
/// trial values, `mu` the barrier): minimises the ℓ1 infeasibility near `it.x`
/// ([`Restoration`]) until the problem's own filter (`filter`, which holds `it` now) accepts a
/// point that has cut the infeasibility by [`restoration::RESTORED`]. Returns that point, its
/// multipliers reset (IPOPT's: the equalities' zero, every other one central for `mu`), and
/// the iterations spent; else how the restoration ended (`Converged` short of that: a local
/// minimum of infeasibility; or stopped, as by the time limit). Its KKT systems, their
/// relaxations eliminated, have the problem's pattern: they are factored on `ordering`, the
/// problem's own.
fn restore(
    problem: &dyn Nlp,
    it: &Iterate,
    here: &Trial,
    mu: f64,
    filter: &[(f64, f64)],
    theta_max: f64,
    lower: &[f64],
    settings: &InteriorSettings,
    ordering: &mut Option<Ordering>,
) -> Result<(Iterate, usize), SqpStatus> {
    let n = it.x.len();
    let ne = problem.num_equalities();
    let m = here.c.len();
    // IPOPT's barrier for the restoration: the larger of the current one and the largest
    // residual (an inequality's with its slack: a row that holds has none).
    let largest = primal_residual(&here.c, &it.s, ne)
        .iter()
        .fold(0.0_f64, |a, v| a.max(v.abs()));
    let mu_r = mu.max(largest);
    let resto = Restoration::new(problem, &it.x, mu_r, m);
    let (x0, slacks) = resto.start(&here.c, mu_r);
    // Multipliers of the start's barrier problem: for an equality, ρ - μ/p; for an
    // inequality, μ/s (so the warm start keeps the slacks as given).
    let mut multipliers: Vec<f64> = (0..ne)
        .map(|e| restoration::PENALTY - mu_r / x0[n + e])
        .collect();
    multipliers.extend(slacks.iter().map(|s| mu_r / s));
    let theta_fail = here.theta;
    let exit = |x: &[f64], s: &[f64]| {
        let t = evaluate(problem, &x[..n], s, mu, lower, ne);
        t.phi.is_finite()
            && t.theta <= restoration::RESTORED * theta_fail
            && t.theta < theta_max
            && !filter.iter().any(|&(ft, fp)| t.theta >= ft && t.phi >= fp)
    };
    let inner = InteriorSettings {
        initial_barrier: mu_r,
        ..settings.clone()
    };
    let outcome = run(
        &resto,
        &x0,
        Some(&multipliers),
        None,
        &inner,
        Phase::Restore(&exit),
        ordering,
    );
    if settings.trace {
        eprintln!(
            "restoration: {} iterations, {}",
            outcome.report.iterations,
            if outcome.restored {
                "restored"
            } else {
                "not restored"
            }
        );
    }
    if !outcome.restored {
        return Err(outcome.report.status);
    }
    let x: Vec<f64> = outcome.report.x[..n].to_vec();
    let s: Vec<f64> = outcome.slacks.iter().map(|v| v.max(SLACK_FLOOR)).collect();
    let mut y = vec![0.0; m];
    for (i, si) in s.iter().enumerate() {
        y[ne + i] = mu / si;
    }
    let z = (0..n)
        .map(|j| {
            if lower[j].is_finite() {
                mu / (x[j] - lower[j])
            } else {
                0.0
            }
        })
        .collect();
    Ok((Iterate { x, s, y, z }, outcome.report.iterations))
}

/// `c_E`, then `c_I + s`.
fn primal_residual(c: &[f64], s: &[f64], ne: usize) -> Vec<f64> {
    let mut r = c.to_vec();
    for (v, si) in r[ne..].iter_mut().zip(s) {
        *v += si;
    }
    r
}

/// The constraints, objective, infeasibility (1-norm) and barrier objective at `(x, s)`.
fn evaluate(problem: &dyn Nlp, x: &[f64], s: &[f64], mu: f64, lower: &[f64], ne: usize) -> Trial {
    Trial::of(
        problem.constraints(x),
        problem.objective(x),
        x,
        s,
        mu,
        lower,
        ne,
    )
}

impl Trial {
    /// The trial values of `(x, s)` whose constraint values are `c` and objective `f`.
    fn of(c: Vec<f64>, f: f64, x: &[f64], s: &[f64], mu: f64, lower: &[f64], ne: usize) -> Self {
        let theta = primal_residual(&c, s, ne).iter().map(|v| v.abs()).sum();
        let mut phi = f;
        for &si in s {
            phi -= mu * si.ln();
        }
        for (xj, lo) in x.iter().zip(lower) {
            if lo.is_finite() {
                phi -= mu * (xj - lo).ln();
            }
        }
        let finite = c.iter().all(|v| v.is_finite());
        Trial {
            c,
            f,
            theta: if finite { theta } else { f64::INFINITY },
            phi: if finite { phi } else { f64::NAN },
        }
    }
}

/// The barrier problem's optimality error (IPOPT's `E_μ`, its dual terms scaled), from the
/// Lagrangian's gradient `grad_l = ∇f + J'y`.
fn barrier_error(
    grad_l: &DVector<f64>,
    it: &Iterate,
    c: &[f64],
    mu: f64,
    lower: &[f64],
    ne: usize,
) -> f64 {
    let n = grad_l.len();
    let mut rd: Vec<f64> = grad_l.iter().copied().collect();
    let mut sum_duals = 0.0;
    let mut count = 0usize;
    let mut compl = 0.0_f64;
    for j in 0..n {
        rd[j] -= it.z[j];
        if lower[j].is_finite() {
            sum_duals += it.z[j].abs();
            count += 1;
            compl = compl.max(((it.x[j] - lower[j]) * it.z[j] - mu).abs());
        }
    }
    for (i, &si) in it.s.iter().enumerate() {
        let yi = it.y[ne + i];
        sum_duals += yi.abs();
        count += 1;
        compl = compl.max((si * yi - mu).abs());
    }
    let sum_eq: f64 = it.y[..ne].iter().map(|v| v.abs()).sum();
    let sd =
        ((sum_duals + sum_eq) / (count + ne).max(1) as f64).max(DUAL_SCALE_MAX) / DUAL_SCALE_MAX;
    let sc = (sum_duals / count.max(1) as f64).max(DUAL_SCALE_MAX) / DUAL_SCALE_MAX;
    let primal = primal_residual(c, &it.s, ne)
        .iter()
        .fold(0.0_f64, |a, v| a.max(v.abs()));
    let dual = rd.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    (dual / sd).max(primal).max(compl / sc)
}

/// The slope of the barrier objective along the primal direction.
fn barrier_slope(g: &DVector<f64>, d: &Direction, it: &Iterate, mu: f64, lower: &[f64]) -> f64 {
    let mut slope: f64 = g.iter().zip(&d.dx).map(|(a, b)| a * b).sum();
    for (si, dsi) in it.s.iter().zip(&d.ds) {
        slope -= mu * dsi / si;
    }
    for j in 0..it.x.len() {
        if lower[j].is_finite() {
            slope -= mu * d.dx[j] / (it.x[j] - lower[j]);
        }
    }
    slope
}

/// The full direction from the augmented system's solution `(dx, dy)`, for the primal residual
/// `resid` (`c_E`, `c_I + s`, or the second-order correction's).
fn direction(
    sol: &[f64],
    jac: &SparseRows,
    it: &Iterate,
    resid: &[f64],
    mu: f64,
    lower: &[f64],
    ne: usize,
) -> Direction {
    let n = it.x.len();
    let dx = sol[..n].to_vec();
    let dy = sol[n..].to_vec();
    let ds = (0..it.s.len())
        .map(|i| {
            let jd: f64 = jac[ne + i].iter().map(|&(col, v)| v * dx[col]).sum();
            -resid[ne + i] - jd
        })
        .collect();
    let dz = (0..n)
        .map(|j| {
            if lower[j].is_finite() {
                let gap = it.x[j] - lower[j];
                mu / gap - it.z[j] - it.z[j] / gap * dx[j]
            } else {
                0.0
            }
        })
        .collect();
    Direction { dx, ds, dy, dz }
}

/// The point `alpha` (primal, equality multipliers) and `alpha_z` (inequality and bound
/// multipliers) along `d`.
fn step(it: &Iterate, d: &Direction, alpha: f64, alpha_z: f64, ne: usize) -> Iterate {
    let axpy = |v: &[f64], dv: &[f64], a: f64| -> Vec<f64> {
        v.iter().zip(dv).map(|(x, dx)| x + a * dx).collect()
    };
    let mut y = axpy(&it.y[..ne], &d.dy[..ne], alpha);
    y.extend(axpy(&it.y[ne..], &d.dy[ne..], alpha_z));
    Iterate {
        x: axpy(&it.x, &d.dx, alpha),
        s: axpy(&it.s, &d.ds, alpha),
        y,
        z: axpy(&it.z, &d.dz, alpha_z),
    }
}

/// The largest step in (0, 1] keeping `v + α dv >= (1 - τ) v` for positive `v`.
fn boundary_step(v: &[f64], dv: &[f64], tau: f64) -> f64 {
    v.iter().zip(dv).fold(
        1.0_f64,
        |a, (&vi, &di)| {
            if di < 0.0 { a.min(-tau * vi / di) } else { a }
        },
    )
}

/// As [`boundary_step`] for the gaps `x - lo` of the bounded variables.
fn bounded_step(x: &[f64], dx: &[f64], lower: &[f64], tau: f64) -> f64 {
    (0..x.len()).fold(1.0_f64, |a, j| {
        if lower[j].is_finite() && dx[j] < 0.0 {
            a.min(-tau * (x[j] - lower[j]) / dx[j])
        } else {
            a
        }
    })
}

/// Position in `matrix`'s values of each diagonal entry (every one is stored).
fn diagonal_positions(matrix: &CscMatrix<f64>) -> Vec<usize> {
    (0..matrix.n)
        .map(|col| {
            (matrix.colptr[col]..matrix.colptr[col + 1])
                .find(|&k| matrix.rowval[k] == col)
                .expect("every diagonal entry is stored")
        })
        .collect()
}

/// `matrix` on the pattern `(colptr, rowval)` (rows sorted within each column), with zeros at
/// the pattern's other places; `None` if the matrix has an entry outside it, other than one
/// within [`NEGLIGIBLE_ENTRY`] of its column's largest, which is left out.
fn embed(matrix: &CscMatrix<f64>, colptr: &[usize], rowval: &[usize]) -> Option<CscMatrix<f64>> {
    let mut nzval = vec![0.0; rowval.len()];
    for c in 0..matrix.n {
        let column = matrix.colptr[c]..matrix.colptr[c + 1];
        let largest = matrix.nzval[column.clone()]
            .iter()
            .fold(0.0_f64, |a, v| a.max(v.abs()));
        let mut at = colptr[c];
        for k in column {
            let r = matrix.rowval[k];
            while at < colptr[c + 1] && rowval[at] < r {
                at += 1;
            }
            if at == colptr[c + 1] || rowval[at] != r {
                if matrix.nzval[k].abs() <= NEGLIGIBLE_ENTRY * largest {
                    continue;
                }
                return None;
            }
            nzval[at] = matrix.nzval[k];
        }
    }
    Some(CscMatrix::new(
        matrix.m,
        matrix.n,
        colptr.to_vec(),
        rowval.to_vec(),
        nzval,
    ))
}

/// An entry outside the ordered pattern this small against its column's largest is left out
/// of the factored matrix (not out of the residuals, which iterative refinement corrects):
/// rounding-level Jacobian entries (1e-21, where a derivative was exactly zero at the start),
/// each of which widened the pattern and cost an AMD ordering (98 of them in a 2R 1000-point
/// plan, 12 % of its profile).
const NEGLIGIBLE_ENTRY: f64 = 1e-16;

/// The upper-triangle `triplets` (row <= column) summed into the pattern `(colptr, rowval)`
/// (rows sorted within each column), zeros at the pattern's other places: the values
/// [`embed`] gives the matrix [`sqp::csc_from_triplets`] makes of them, to the bit
/// (duplicates summed in input order, and a place outside the pattern left out where its sum
/// is within [`NEGLIGIBLE_ENTRY`] of its column's largest); `None` where [`embed`] would give
/// none.
fn scatter(
    triplets: &[(usize, usize, f64)],
    colptr: &[usize],
    rowval: &[usize],
) -> Option<Vec<f64>> {
    let mut nzval = vec![0.0; rowval.len()];
    let mut outside: Vec<(usize, usize, f64)> = Vec::new();
    for &(r, c, v) in triplets {
        let (first, end) = (colptr[c], colptr[c + 1]);
        match rowval[first..end].binary_search(&r) {
            Ok(k) => nzval[first + k] += v,
            Err(_) => outside.push((r, c, v)),
        }
    }
    if outside.is_empty() {
        return Some(nzval);
    }
    let outside = sqp::csc_from_triplets(colptr.len() - 1, colptr.len() - 1, &outside);
    for c in 0..outside.n {
        let missed = &outside.nzval[outside.colptr[c]..outside.colptr[c + 1]];
        if missed.is_empty() {
            continue;
        }
        let largest = nzval[colptr[c]..colptr[c + 1]]
            .iter()
            .chain(missed)
            .fold(0.0_f64, |a, v| a.max(v.abs()));
        if missed.iter().any(|v| v.abs() > NEGLIGIBLE_ENTRY * largest) {
            return None;
        }
    }
    Some(nzval)
}

/// The union of `matrix`'s pattern and `(colptr, rowval)` (rows sorted within each column).
fn union(matrix: &CscMatrix<f64>, colptr: &[usize], rowval: &[usize]) -> (Vec<usize>, Vec<usize>) {
    let mut out_ptr = vec![0];
    let mut out_rows = Vec::with_capacity(rowval.len());
    for c in 0..matrix.n {
        let mut column: Vec<usize> = matrix.rowval[matrix.colptr[c]..matrix.colptr[c + 1]]
            .iter()
            .chain(&rowval[colptr[c]..colptr[c + 1]])
            .copied()
            .collect();
        column.sort_unstable();
        column.dedup();
        out_rows.extend(column);
        out_ptr.push(out_rows.len());
    }
    (out_ptr, out_rows)
}

/// A fill-reducing ordering and the sparsity pattern it was computed for, with the last
/// factorisation of a matrix of that pattern: its symbolic part (the permuted pattern, the
/// elimination tree, the factor's columns) is the same for the next one, which only refactors
/// the values (`_qdldl_new`, the symbolic part, was 17 % of the 2R 1000-point plan's profile
/// when every factorisation built it anew).
struct Ordering {
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    perm: Vec<usize>,
    factor: Option<QDLDLFactorisation<f64>>,
}

/// The augmented system of one iteration, its inequality rows condensed, factored.
///
/// An inequality row's unknown is `dy_i = D_i (J_i dx - r_i)`, `D_i = y_i / s_i` (its diagonal
/// `-s_i / y_i` is negative), so what is factored is
///
/// ```text
/// [ W + Σ_x + J_I' D J_I + δ_w I   J_E'   ]
/// [ J_E                           -δ_c I  ]
/// ```
///
/// of dimension `n + n_E`, whose inertia is the full system's less the `m_I` negative pivots
/// of the rows condensed: IPOPT's test (exactly `n` positive) is unchanged. Its pattern is the
/// Hessian's blocks, each row's own block and the equalities, so rows added on the variables
/// of existing rows (an exchange pass's, a refinement round's samples) leave it as it was and
/// one ordering serves them all. Iterative refinement is against the full system.
///
/// Factoring the full system instead (`n + m` unknowns, every row a column of its own), its
/// factorisations, solves and refinement were 22 % of the 2R 1000-point plan's profile
/// (45 029 unknowns there against 5 001 condensed), and each exchange pass's new rows
/// changed its pattern.
struct Kkt<'a> {
    /// The Lagrangian's Hessian (upper-triangle triplets) and `Σ_x`: with the rows below, the
    /// full system, which iterative refinement is against.
    hessian: Vec<(usize, usize, f64)>,
    sigma: Vec<f64>,
    /// The Jacobian's rows, equalities first (the iteration's own, unless variables are
    /// eliminated).
    jac: Cow<'a, SparseRows>,
    /// Each inequality's `D_i = y_i / s_i` and `s_i / y_i` (the negated diagonal of its row).
    weights: Vec<f64>,
    ratios: Vec<f64>,
    /// Upper-triangle triplets of the condensed matrix without `δ_w` and `δ_c`.
    triplets: Vec<(usize, usize, f64)>,
    matrix: CscMatrix<f64>,
    /// Position in `matrix`'s values of each diagonal entry.
    diagonal: Vec<usize>,
    /// The variables of the system (the problem's less those eliminated).
    n: usize,
    ne: usize,
    /// Each equality's diagonal in the full system: zero, or minus the `a² / Σ_j` of its
    /// eliminated variables.
    equality_diagonal: Vec<f64>,
    /// The problem's variables, and the ones eliminated (see [`Eliminated`]); `kept[j]` is
    /// variable `j`'s unknown in the system, `usize::MAX` where eliminated (empty where none is).
    full_n: usize,
    eliminated: Vec<Eliminated>,
    kept: Vec<usize>,
    delta_w: f64,
    delta_c: f64,
    hessian_entries: usize,
    constraint_entries: usize,
}

/// A variable eliminated from the full system before it is condensed: one bounded below, with
/// no curvature, in exactly one row (the restoration problem's relaxations, one per row, which
/// would otherwise make its system 49 029 unknowns against the problem's 5 001 at 2R 1000
/// points, with a pattern of its own to order). Its equation `Σ_j dx_j + a dy_k = r_j` gives
/// `dx_j = (r_j - a dy_k) / Σ_j`, and its row `k` loses the column and has `a² / Σ_j` more
/// on its (negated) diagonal and `a r_j / Σ_j` less on its right-hand side: the system left
/// is the problem's own pattern. Its pivot `Σ_j > 0` is not counted in the inertia, and it
/// takes no `δ_w` (it needs none).
#[derive(Clone, Copy)]
struct Eliminated {
    var: usize,
    row: usize,
    a: f64,
    sigma: f64,
}

/// How many distinct places the triplets `(row, column, _)` (each index below `n`) fill:
/// grouped by column with a counting sort, each column's rows counted once by a stamp (a sort
/// of the pairs was 3.7 % of the 2R 1000-point plan's instructions).
fn distinct_places(triplets: &[(usize, usize, f64)], n: usize) -> usize {
    let mut start = vec![0usize; n + 1];
    for &(_, c, _) in triplets {
        start[c + 1] += 1;
    }
    for c in 0..n {
        start[c + 1] += start[c];
    }
    let mut next = start.clone();
    let mut rows = vec![0usize; triplets.len()];
    for &(r, c, _) in triplets {
        rows[next[c]] = r;
        next[c] += 1;
    }
    let mut stamp = vec![usize::MAX; n];
    let mut count = 0;
    for c in 0..n {
        for &r in &rows[start[c]..start[c + 1]] {
            if stamp[r] != c {
                stamp[r] = c;
                count += 1;
            }
        }
    }
    count
}

/// The variables [`Kkt`] may eliminate (see [`Eliminated`]): bounded below with `Σ_j > 0`, no
/// Hessian entry (`hessian`'s triplets), one entry in the Jacobian, and `a² / Σ_j` finite.
fn singletons(hessian: &[(usize, usize, f64)], jac: &SparseRows, sigma: &[f64]) -> Vec<Eliminated> {
    let n = sigma.len();
    // Per variable: the entries seen (capped at 2), the last one's row and coefficient.
    let mut count = vec![0u8; n];
    let mut last = vec![(0usize, 0.0f64); n];
    for &(a, b, _) in hessian {
        count[a] = 2;
        count[b] = 2;
    }
    for (r, row) in jac.iter().enumerate() {
        for &(col, v) in row {
            if count[col] < 2 {
                count[col] += 1;
                last[col] = (r, v);
            }
        }
    }
    (0..n)
        .filter(|&j| count[j] == 1)
        .filter_map(|j| {
            let (row, a) = last[j];
            let sigma = sigma[j];
            (sigma > 0.0 && sigma.is_finite() && (a * a / sigma).is_finite() && a != 0.0).then_some(
                Eliminated {
                    var: j,
                    row,
                    a,
                    sigma,
                },
            )
        })
        .collect()
}

impl<'a> Kkt<'a> {
    /// The system at `it`, with the variables [`singletons`] finds eliminated where
    /// `eliminate` (see [`Eliminated`]).
    fn assemble(
        hessian: Vec<(usize, usize, f64)>,
        jac: &'a SparseRows,
        it: &Iterate,
        lower: &[f64],
        ne: usize,
        eliminate: bool,
    ) -> Self {
        let full_n = it.x.len();
        let m = jac.len();
        let ne = ne.min(m);
        let full_sigma: Vec<f64> = (0..full_n)
            .map(|j| {
                if lower[j].is_finite() {
                    it.z[j] / (it.x[j] - lower[j])
                } else {
                    0.0
                }
            })
            .collect();
        let constraint_entries = jac.num_entries();
        let hessian_entries = distinct_places(&hessian, full_n);
        let eliminated = if eliminate {
            singletons(&hessian, jac, &full_sigma)
        } else {
            Vec::new()
        };
        // Each row's diagonal from its eliminated variables, and the system's unknowns (both
        // empty where none is eliminated, as in every solve but a restoration's).
        let mut extra = Vec::new();
        let mut kept: Vec<usize> = Vec::new();
        let mut n = full_n;
        if !eliminated.is_empty() {
            extra = vec![0.0; m];
            kept = (0..full_n).collect();
            for e in &eliminated {
                extra[e.row] += e.a * e.a / e.sigma;
                kept[e.var] = usize::MAX;
            }
            n = 0;
            for k in kept.iter_mut().filter(|k| **k != usize::MAX) {
                *k = n;
                n += 1;
            }
        }
        let (hessian, sigma, jac) = if eliminated.is_empty() {
            (hessian, full_sigma, Cow::Borrowed(jac))
        } else {
            let hessian = hessian
                .into_iter()
                .map(|(a, b, v)| (kept[a], kept[b], v))
                .collect();
            let sigma = (0..full_n)
                .filter(|&j| kept[j] != usize::MAX)
                .map(|j| full_sigma[j])
                .collect();
            let mut rows = SparseRows::with_empty_rows(0, constraint_entries);
            for row in jac {
                rows.push(
                    row.iter()
                        .filter(|e| kept[e.0] != usize::MAX)
                        .map(|&(col, v)| (kept[col], v)),
                );
            }
            (hessian, sigma, Cow::Owned(rows))
        };
        let equality_diagonal: Vec<f64> = (0..ne)
            .map(|r| -extra.get(r).copied().unwrap_or(0.0))
            .collect();
        // Room for the Hessian, the diagonal and the equalities, and half a place per entry
        // of the rows for their blocks (a segment's rows of one kind share one: 2R 1000
        // points, 90 694 triplets for 197 202 entries).
        let mut triplets = Vec::with_capacity(hessian.len() + n + ne + constraint_entries / 2);
        triplets.extend_from_slice(&hessian);
        triplets.extend(sigma.iter().enumerate().map(|(j, &v)| (j, j, v)));
        for (r, row) in jac.iter().enumerate().take(ne) {
            triplets.extend(row.iter().map(|&(col, v)| (col, n + r, v)));
            triplets.push((n + r, n + r, equality_diagonal[r]));
        }
        // Consecutive rows on the same variables (a segment's rows of one kind) share one
        // dense block of J' D J, written out once.
        let mut weights = Vec::with_capacity(m - ne);
        let mut ratios = Vec::with_capacity(m - ne);
        let mut group: &[(usize, f64)] = &[];
        let mut block: Vec<f64> = Vec::new();
        let flush = |group: &[(usize, f64)], block: &[f64], out: &mut Vec<(usize, usize, f64)>| {
            let k = group.len();
            for a in 0..k {
                for b in a..k {
                    let (ca, cb) = (group[a].0, group[b].0);
                    out.push((ca.min(cb), ca.max(cb), block[a * k + b]));
                }
            }
        };
        for (r, row) in jac.iter().enumerate().skip(ne) {
            let (s, y) = (it.s[r - ne], it.y[r]);
            let extra = extra.get(r).copied().unwrap_or(0.0);
            let (d, ratio) = if extra == 0.0 {
                (y / s, s / y)
            } else {
                let ratio = s / y + extra;
                (1.0 / ratio, ratio)
            };
            weights.push(d);
            ratios.push(ratio);
            let same = row.len() == group.len() && row.iter().zip(group).all(|(a, b)| a.0 == b.0);
            if !same {
                flush(group, &block, &mut triplets);
                group = row;
                block.clear();
                block.resize(row.len() * row.len(), 0.0);
            }
            let k = row.len();
            for a in 0..k {
                let da = d * row[a].1;
                for b in a..k {
                    block[a * k + b] += da * row[b].1;
                }
            }
        }
        flush(group, &block, &mut triplets);
        let dim = n + ne;
        Self {
            hessian,
            sigma,
            jac,
            weights,
            ratios,
            triplets,
            // Built by `factor`, on the ordered pattern where it can be.
            matrix: CscMatrix::new(dim, dim, vec![0; dim + 1], Vec::new(), Vec::new()),
            diagonal: Vec::new(),
            n,
            ne,
            equality_diagonal,
            full_n,
            eliminated,
            kept,
            delta_w: 0.0,
            delta_c: DUAL_REGULARISATION,
            hessian_entries,
            constraint_entries,
        }
    }

    /// Factors with the smallest `δ_w` (IPOPT's rule, from the last one `delta_w_last`) that
    /// gives exactly one positive pivot per variable of the system; `None` if none up to
    /// [`DELTA_W_MAX`] does.
    fn factor(
        &mut self,
        delta_w_last: f64,
        mu: f64,
        ordering: &mut Option<Ordering>,
    ) -> Option<f64> {
        let n = self.n;
        if !self.weights.iter().all(|d| d.is_finite()) {
            return None;
        }
        let mut delta_w = 0.0;
        // The fill-reducing ordering of the patterns seen so far (of this dimension): the
        // matrix goes onto their union, explicit zeros included, so that Hessian blocks coming
        // and going with their multipliers do not change it (AMD costs as much as several
        // factorisations, and was 11 % of a plan's profile through the rescue, 3R 100 points
        // seed 12, when it was computed for every such change); a place not seen before
        // widens the union and orders it again.
        let mut perm = None;
        let dim = self.matrix.n;
        // The triplets summed straight into the pattern of the last factorisation, which is
        // then refactored: no sort of the triplets (`sqp::csc_from_triplets`), no embedding.
        let scattered = ordering
            .as_ref()
            .filter(|o| o.colptr.len() == dim + 1 && o.factor.is_some())
            .and_then(|o| {
                let nzval = scatter(&self.triplets, &o.colptr, &o.rowval)?;
                Some((
                    CscMatrix::new(dim, dim, o.colptr.clone(), o.rowval.clone(), nzval),
                    o,
                ))
            });
        if let Some((matrix, o)) = scattered {
            perm = Some(o.perm.clone());
            self.matrix = matrix;
        } else {
            self.matrix = sqp::csc_from_triplets(dim, dim, &self.triplets);
            if let Some(o) = ordering
                .as_mut()
                .filter(|o| o.colptr.len() == self.matrix.colptr.len())
            {
                match embed(&self.matrix, &o.colptr, &o.rowval) {
                    Some(m) => {
                        self.matrix = m;
                        perm = Some(o.perm.clone());
                    }
                    None => {
                        // The union holds the matrix's places by construction.
                        let (colptr, rowval) = union(&self.matrix, &o.colptr, &o.rowval);
                        if let Some(m) = embed(&self.matrix, &colptr, &rowval) {
                            self.matrix = m;
                        }
                        o.factor = None;
                    }
                }
            }
        }
        self.diagonal = diagonal_positions(&self.matrix);
        // The last factorisation of this pattern, refactored with the new values; else a new
        // one (with the ordering's permutation, or AMD's).
        let mut reused = ordering
            .as_mut()
            .filter(|_| perm.is_some())
            .and_then(|o| o.factor.take());
        let places: Vec<usize> = (0..self.matrix.nzval.len()).collect();
        loop {
            let mut values = self.matrix.nzval.clone();
            for (k, &pos) in self.diagonal.iter().enumerate() {
                if k < n {
                    values[pos] += delta_w;
                } else {
                    values[pos] -= self.delta_c;
                }
            }
            let factored = match reused.take() {
                Some(mut f) => {
                    f.update_values(&places, &values);
                    f.refactor().map(|()| f)
                }
                None => {
                    let mut builder = QDLDLSettingsBuilder::default();
                    builder.regularize_enable(false);
                    if let Some(p) = &perm {
                        builder.perm(p.clone());
                    }
                    let settings = builder.build().ok()?;
                    let matrix = CscMatrix {
                        m: self.matrix.m,
                        n: self.matrix.n,
                        colptr: self.matrix.colptr.clone(),
                        rowval: self.matrix.rowval.clone(),
                        nzval: values,
                    };
                    QDLDLFactorisation::new(&matrix, Some(settings))
                }
            };
            match factored {
                Ok(f) => {
                    let inertia = f.positive_inertia();
                    if perm.is_none() {
                        perm = Some(f.perm.clone());
                        *ordering = Some(Ordering {
                            colptr: self.matrix.colptr.clone(),
                            rowval: self.matrix.rowval.clone(),
                            perm: f.perm.clone(),
                            factor: None,
                        });
                    }
                    if inertia == n {
                        self.delta_w = delta_w;
                        if let Some(o) = ordering.as_mut() {
                            o.factor = Some(f);
                        }
                        return Some(delta_w);
                    }
                    reused = Some(f);
                }
                // A zero pivot: the constraints' rows are dependent; regularise them more.
                Err(_) => self.delta_c = self.delta_c.max(1e-8 * mu.powf(0.25)),
            }
            delta_w = if delta_w == 0.0 {
                if delta_w_last == 0.0 {
                    DELTA_W_FIRST
                } else {
                    (delta_w_last / 3.0).max(1e-20)
                }
            } else if delta_w_last == 0.0 {
                delta_w * DELTA_W_GROWTH_FIRST
            } else {
                delta_w * DELTA_W_GROWTH
            };
            if delta_w > DELTA_W_MAX {
                return None;
            }
        }
    }

    /// Solves the full system (with `δ_w`, without `δ_c`) for `rhs`, refining iteratively, by
    /// the factorisation [`Self::factor`] left in `ordering`.
    fn solve(&self, rhs: &[f64], ordering: &mut Option<Ordering>) -> Option<Vec<f64>> {
        if self.eliminated.is_empty() {
            return self.reduced_solve(rhs, ordering);
        }
        // The right-hand side without the eliminated variables' equations, which then give
        // their unknowns from the rows' (see [`Eliminated`]).
        let full_n = self.full_n;
        let mut reduced: Vec<f64> = (0..full_n)
            .filter(|&j| self.kept[j] != usize::MAX)
            .map(|j| rhs[j])
            .collect();
        reduced.extend_from_slice(&rhs[full_n..]);
        for e in &self.eliminated {
            reduced[self.n + e.row] -= e.a * rhs[e.var] / e.sigma;
        }
        let sol = self.reduced_solve(&reduced, ordering)?;
        let mut full = vec![0.0; rhs.len()];
        for j in 0..full_n {
            if self.kept[j] != usize::MAX {
                full[j] = sol[self.kept[j]];
            }
        }
        full[full_n..].copy_from_slice(&sol[self.n..]);
        for e in &self.eliminated {
            full[e.var] = (rhs[e.var] - e.a * sol[self.n + e.row]) / e.sigma;
        }
        full.iter().all(|v| v.is_finite()).then_some(full)
    }

    /// [`Self::solve`] of the system without the eliminated variables. The first solve's
    /// condensed right-hand side is one pass over the rows; then each solve (the first, from
    /// zero, and each refinement's correction) is one more, which takes the inequalities'
    /// `dy_i`, the new residual and the next correction's condensed right-hand side together
    /// ([`Self::correct`]).
    fn reduced_solve(&self, rhs: &[f64], ordering: &mut Option<Ordering>) -> Option<Vec<f64>> {
        let factor = ordering.as_mut()?.factor.as_mut()?;
        let mut sol = vec![0.0; self.n + self.jac.len()];
        let scale = rhs.iter().fold(1.0_f64, |a, v| a.max(v.abs()));
        // The residual of `sol`: at zero, the right-hand side.
        let mut r = rhs.to_vec();
        let mut d = self.condensed_rhs(&r);
        for step in 0..=REFINEMENT_STEPS {
            factor.solve(&mut d);
            // The last correction's residual is not needed.
            match self.correct(rhs, &r, &d, &mut sol, step < REFINEMENT_STEPS) {
                Some((next, condensed)) => {
                    r = next;
                    d = condensed;
                }
                None => break,
            }
            if r.iter().fold(0.0_f64, |a, v| a.max(v.abs())) <= 1e-14 * scale {
                break;
            }
        }
        sol.iter().all(|v| v.is_finite()).then_some(sol)
    }

    /// The rows of the Jacobian, each with its index.
    fn rows(&self) -> impl Iterator<Item = (usize, &[(usize, f64)])> {
        self.jac.iter().enumerate()
    }

    /// The condensed system's right-hand side for the full system's `r`:
    /// `(r_x + J_I' D r_I, r_E)`.
    fn condensed_rhs(&self, r: &[f64]) -> Vec<f64> {
        let (n, ne) = (self.n, self.ne);
        let mut out = r[..n + ne].to_vec();
        for (k, row) in self.rows().skip(ne) {
            let ri = self.weights[k - ne] * r[n + k];
            if ri != 0.0 {
                for &(col, v) in row {
                    out[col] += v * ri;
                }
            }
        }
        out
    }

    /// Adds to `sol` the full system's solution for `r` from the condensed one's `d`: `d`
    /// itself, then each inequality's `dy_i = D_i (J_i d_x - r_i)`. Where `residual`, returns
    /// `rhs - K sol` for the new `sol` (`K` the full system, with `δ_w`, without `δ_c`) and
    /// its condensed right-hand side ([`Self::condensed_rhs`], its terms summed in another
    /// order), computed in the same pass over the rows.
    fn correct(
        &self,
        rhs: &[f64],
        r: &[f64],
        d: &[f64],
        sol: &mut [f64],
        residual: bool,
    ) -> Option<(Vec<f64>, Vec<f64>)> {
        let (n, ne) = (self.n, self.ne);
        for (s, d) in sol.iter_mut().zip(d) {
            *s += d;
        }
        let dual = |k: usize, row: &[(usize, f64)]| {
            let jd: f64 = row.iter().map(|&(col, v)| v * d[col]).sum();
            self.weights[k - ne] * (jd - r[n + k])
        };
        if !residual {
            for (k, row) in self.rows().skip(ne) {
                sol[n + k] += dual(k, row);
            }
            return None;
        }
        let mut out = rhs.to_vec();
        // The next correction's condensed right-hand side, `J_I' D r_I` first.
        let mut condensed = vec![0.0; n + ne];
        for &(a, b, v) in &self.hessian {
            out[a] -= v * sol[b];
            if a != b {
                out[b] -= v * sol[a];
            }
        }
        for j in 0..n {
            out[j] -= (self.sigma[j] + self.delta_w) * sol[j];
        }
        for (k, row) in self.rows() {
            if k >= ne {
                sol[n + k] += dual(k, row);
            }
            let y = sol[n + k];
            let mut jd = 0.0;
            for &(col, v) in row {
                jd += v * sol[col];
                out[col] -= v * y;
            }
            let diagonal = if k < ne {
                self.equality_diagonal[k] * y
            } else {
                -self.ratios[k - ne] * y
            };
            out[n + k] -= jd + diagonal;
            if k >= ne {
                let ri = self.weights[k - ne] * out[n + k];
                if ri != 0.0 {
                    for &(col, v) in row {
                        condensed[col] += v * ri;
                    }
                }
            }
        }
        for (c, o) in condensed.iter_mut().zip(&out) {
            *c += o;
        }
        Some((out, condensed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Backward error of a solve (dimensionless: the residual against the matrix's and the
    /// solution's largest entries), and its difference from a dense LU solve relative to that
    /// solution's largest entry (the systems' condition numbers are about 1e7).
    const BACKWARD_TOL: f64 = 1e-14;
    const FORWARD_TOL: f64 = 1e-8;

    /// Five variables (two bounded below), two equalities and six inequalities on two or
    /// three variables each (the first two on the same ones, as a segment's rows are), with
    /// multipliers over slacks from 3e-4 (inactive) to 2e6 (active); with `elastic`, three
    /// more variables bounded below at 0 with no curvature, each in one row (as the
    /// restoration problem's relaxations are): two in the first equality, one in the third
    /// inequality. Returns the Jacobian, the iterate and the lower bounds.
    fn small_system(elastic: bool) -> (SparseRows, Iterate, Vec<f64>) {
        let mut rows = vec![
            vec![(0, 1.0), (1, -0.5), (2, 0.3)],
            vec![(2, 0.7), (3, 1.2)],
            vec![(0, 0.4), (1, 1.1)],
            vec![(0, -0.9), (1, 0.2)],
            vec![(1, 0.5), (3, -1.3), (4, 0.8)],
            vec![(2, 2.0)],
            vec![(3, 0.6), (4, -0.4)],
            vec![(0, 0.3), (4, 1.5)],
        ];
        let mut it = Iterate {
            x: vec![0.5, 1.0, -0.2, 0.3, 2.0],
            s: vec![1e-6, 0.3, 2.0, 1e-3, 0.05, 1.0],
            y: vec![0.7, -0.2, 2.0, 1e-4, 0.5, 3.0, 1e-2, 0.8],
            z: vec![0.1, 0.0, 0.0, 0.0, 0.02],
        };
        let mut lower = vec![
            0.0,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
            1.5,
        ];
        if elastic {
            rows[0].extend([(5, -1.0), (6, 1.0)]);
            rows[4].push((7, -1.0));
            it.x.extend([1e-3, 0.2, 1e-7]);
            it.z.extend([0.5, 2e-3, 3.0]);
            lower.extend([0.0; 3]);
        }
        (rows.into(), it, lower)
    }

    #[test]
    fn the_condensed_system_solves_the_full_one_and_has_its_inertia() {
        let ne = 2;
        let convex = vec![
            (0, 0, 2.0),
            (0, 1, 0.5),
            (1, 1, 1.0),
            (2, 2, 0.5),
            (3, 3, 1.5),
        ];
        // Negative curvature along x4, which no equality involves.
        let mut indefinite = convex.clone();
        indefinite.push((4, 4, -50.0));
        indefinite.push((3, 4, 2.0));
        for elastic in [false, true] {
            let (jac, it, lower) = small_system(elastic);
            let n = it.x.len();
            for (case, hessian) in [("convex", &convex), ("indefinite", &indefinite)] {
                let case = format!("{case}, elastic {elastic}");
                let mut system = Kkt::assemble(hessian.clone(), &jac, &it, &lower, ne, elastic);
                // The elastic variables are eliminated, and only they.
                assert_eq!(system.n, 5, "{case}");
                let mut ordering = None;
                let delta_w = system.factor(0.0, 0.1, &mut ordering).expect("factors");
                assert_eq!(
                    delta_w == 0.0,
                    case.starts_with("convex"),
                    "{case}: δ_w {delta_w}"
                );
                // The full system of the module's docs, dense, with that δ_w (without δ_c) on
                // the variables not eliminated.
                let dim = n + jac.len();
                let mut k = nalgebra::DMatrix::<f64>::zeros(dim, dim);
                for &(a, b, v) in hessian {
                    k[(a, b)] += v;
                    if a != b {
                        k[(b, a)] += v;
                    }
                }
                for j in 0..n {
                    if lower[j].is_finite() {
                        k[(j, j)] += it.z[j] / (it.x[j] - lower[j]);
                    }
                    if j < 5 {
                        k[(j, j)] += delta_w;
                    }
                }
                for (r, row) in jac.iter().enumerate() {
                    for &(c, v) in row {
                        k[(c, n + r)] += v;
                        k[(n + r, c)] += v;
                    }
                    if r >= ne {
                        k[(n + r, n + r)] = -it.s[r - ne] / it.y[r];
                    }
                }
                // IPOPT's inertia: exactly n positive eigenvalues, none zero.
                let eigen = k.clone().symmetric_eigen().eigenvalues;
                assert_eq!(eigen.iter().filter(|&&e| e > 0.0).count(), n, "{case}");
                assert!(eigen.iter().all(|e| e.abs() > 1e-12), "{case}");
                let rhs: Vec<f64> = (0..dim)
                    .map(|i| ((i * 7 + 3) % 11) as f64 / 5.0 - 1.0)
                    .collect();
                let sol = system.solve(&rhs, &mut ordering).expect("solves");
                let sol = DVector::from_vec(sol);
                let rhs = DVector::from_vec(rhs);
                let backward = (&k * &sol - &rhs).amax() / (k.amax() * sol.amax());
                assert!(
                    backward <= BACKWARD_TOL,
                    "{case}: backward error {backward:e}"
                );
                let dense = k.lu().solve(&rhs).expect("regular");
                let forward = (&sol - &dense).amax() / dense.amax();
                assert!(forward <= FORWARD_TOL, "{case}: against LU {forward:e}");
            }
        }
    }

    #[test]
    fn distinct_places_are_the_sorted_deduplicated_pairs() {
        // Scrambled triplets with repeats, on 13 columns: against sorting the pairs.
        let triplets: Vec<(usize, usize, f64)> = (0..120)
            .map(|k: usize| ((k * k * 7 + 3) % 13, (k / 5) % 13, k as f64))
            .collect();
        let mut pairs: Vec<(usize, usize)> = triplets.iter().map(|&(r, c, _)| (r, c)).collect();
        pairs.sort_unstable();
        pairs.dedup();
        assert!(
            pairs.len() > 40 && pairs.len() < 120,
            "{} pairs",
            pairs.len()
        );
        assert_eq!(distinct_places(&triplets, 13), pairs.len());
        assert_eq!(distinct_places(&[], 3), 0);
    }

    #[test]
    fn a_negligible_entry_outside_the_pattern_is_left_out_a_real_one_is_not() {
        // A 2 x 2 diagonal pattern; the matrix has an off-diagonal entry in column 1.
        let pattern = sqp::csc_from_triplets(2, 2, &[(0, 0, 1.0), (1, 1, 1.0)]);
        let with = |v: f64| sqp::csc_from_triplets(2, 2, &[(0, 0, 2.0), (0, 1, v), (1, 1, 3.0)]);
        // Within NEGLIGIBLE_ENTRY of its column's largest (3): left out, the rest kept.
        let m = embed(&with(1e-20), &pattern.colptr, &pattern.rowval).expect("embeds");
        assert_eq!(m.nzval, vec![2.0, 3.0]);
        // Above it: the pattern must widen.
        assert!(embed(&with(1e-12), &pattern.colptr, &pattern.rowval).is_none());
    }

    #[test]
    fn triplets_scattered_into_a_pattern_are_the_embedded_matrix_to_the_bit() {
        // An 8 x 8 upper-triangle pattern, and triplet lists on it in a scrambled order with
        // duplicates (summed in input order), some with places outside it: negligible ones,
        // a pair that cancels to a negligible sum although each is not, and a real one.
        type Triplets = Vec<(usize, usize, f64)>;
        let n = 8;
        let mut places: Vec<(usize, usize)> = (0..n).map(|i| (i, i)).collect();
        places.extend([(0, 3), (1, 3), (2, 5), (4, 6), (0, 7), (5, 7), (6, 7)]);
        let ones: Vec<(usize, usize, f64)> = places.iter().map(|&(r, c)| (r, c, 1.0)).collect();
        let pattern = sqp::csc_from_triplets(n, n, &ones);
        let mut state = 0x2545_f491_u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % 2000) as f64 / 1000.0 - 1.0
        };
        let mut inside: Triplets = Vec::new();
        for k in 0..60 {
            let (r, c) = places[(k * 7 + 3) % places.len()];
            inside.push((r, c, next() * 10f64.powi((k % 5) as i32 - 2)));
        }
        let cases: [(&str, Triplets, bool); 4] = [
            ("inside only", vec![], true),
            (
                "negligible outside",
                vec![(1, 2, 1e-21), (3, 4, -1e-22), (1, 2, 1e-21)],
                true,
            ),
            ("cancelling pair", vec![(2, 6, 1e-3), (2, 6, -1e-3)], true),
            ("a real entry outside", vec![(2, 4, 1e-3)], false),
        ];
        for (what, extra, fits) in cases {
            let mut triplets = inside.clone();
            for (i, t) in extra.into_iter().enumerate() {
                triplets.insert((i * 17) % triplets.len(), t);
            }
            let matrix = sqp::csc_from_triplets(n, n, &triplets);
            let embedded = embed(&matrix, &pattern.colptr, &pattern.rowval);
            let scattered = scatter(&triplets, &pattern.colptr, &pattern.rowval);
            assert_eq!(embedded.is_some(), fits, "{what}: embed");
            assert_eq!(scattered.is_some(), fits, "{what}: scatter");
            if let (Some(e), Some(s)) = (embedded, scattered) {
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&e.nzval), bits(&s), "{what}");
            }
        }
    }
}
