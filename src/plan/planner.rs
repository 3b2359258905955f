//! The planner: minimum-time intervals for a scenario, from feasible starts, by SQP with
//! adaptive torque sampling, re-checked independently.
//!
//! 1. Endpoint check: the arm is at rest at both ends, so the torque there is the gravity
//!    torque whatever the timing; above its limit the problem is infeasible, and that is the
//!    only proof of infeasibility the planner claims (`infeasible` is never a guess).
//! 2. Starts: interval shapes (chord-proportional, uniform, seeded random perturbations), each
//!    slowed down by uniform time scaling until feasible: v ~ 1/c, a ~ 1/c², jerk ~ 1/c³ exactly,
//!    and τ = (τ - G)/c² + G at every sample point, so the factor is computed, not searched.
//!    Where gravity alone breaks a torque limit along a start's path, no scaling fixes that
//!    start; it is optimised from its slowest useful scaling anyway (the path moves with the
//!    timing, and the SQP handles infeasible starts).
//! 3. Explore: SQP ([`crate::plan::sqp`]) on [`TimingProblem`] from every start, with torque
//!    rows at a base grid of sample points, to a loose tolerance (1e-6): enough to tell the
//!    starts' optima apart.
//! 4. Polish the shortest: full-tolerance SQP rounds, warm-started (point and quasi-Newton
//!    Hessian); after each, every local torque maximum is located on a dense grid and refined,
//!    and those over the limit become tracked peaks (rows at the exact moving maximiser), until
//!    none is over (the exchange method for the semi-infinite torque constraint). Another start
//!    is polished only if its explored T is shorter by more than 1e-5 relative.
//! 5. The polished plan is re-checked by [`verify()`](crate::plan::verify()): exact kinematic
//!    maxima, torque on [`crate::tolerance::DENSE_SAMPLES_PER_SEGMENT`] points per segment.

use std::cell::Cell;
use std::collections::HashMap;
use std::time::{Duration, Instant};

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::format;
use crate::plan::banded::{BandedProblem, ConicVelocity};
use crate::plan::interior::{self, InteriorSettings, InteriorState};
use crate::plan::settings::{Formulation, PlanSettings, Solver};
use crate::plan::spline::SplineError;
use crate::plan::splines::Splines;
use crate::plan::sqp::{self, KktResiduals, Nlp, SqpSettings, SqpStatus};
use crate::plan::timing::{
    PositionPoint, RowKey, RowKind, Sample, TimingProblem, TrackedPeak, VelocityPoint,
    locate_torque_max,
};
use crate::problem::Problem;
use crate::tolerance::{
    KKT_TOL, LIMIT_REL_TOL, PLAN_FEASIBILITY_TOL, START_SAMPLES_PER_SEGMENT, START_TORQUE_MARGIN,
};
use crate::trajectory::Trajectory;
use crate::verify::{self, Verification, torque_peaks};

/// Refinement rounds of the torque sample points before the planner gives up.
const MAX_REFINEMENT_ROUNDS: usize = 10;

/// How planning ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    /// A verified local minimum of T (KKT residuals reported).
    Converged,
    /// No plan can hold the limits, proven: the diagnosis gives the proof (joint, point,
    /// limit).
    Infeasible,
    /// No verified plan was found (iteration or time limit, stall, or no feasible point found
    /// from any start); the diagnosis says which. Not a proof of infeasibility.
    MaxIterations,
    /// The scenario fixes the intervals: the plan was validated, not optimised.
    Fixed,
    /// The trajectory was given (a file), not planned: it was validated.
    Given,
}

impl PlanStatus {
    /// The JSON name.
    pub fn name(self) -> &'static str {
        match self {
            PlanStatus::Converged => "converged",
            PlanStatus::Infeasible => "infeasible",
            PlanStatus::MaxIterations => "max_iterations",
            PlanStatus::Fixed => "fixed",
            PlanStatus::Given => "given",
        }
    }

    /// The status called `name` in a report, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        [
            PlanStatus::Converged,
            PlanStatus::Infeasible,
            PlanStatus::MaxIterations,
            PlanStatus::Fixed,
            PlanStatus::Given,
        ]
        .into_iter()
        .find(|s| s.name() == name)
    }
}

/// What became of one start.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StartReport {
    /// How the start's interval shape was made.
    pub shape: String,
    /// T of the start after scaling to feasibility (s); `None` if it could not be made feasible.
    pub initial_total_time: Option<f64>,
    /// T at the end of exploration (s).
    pub explored_total_time: Option<f64>,
    /// T at the end (s).
    pub total_time: Option<f64>,
    /// SQP outcome of the last round.
    pub status: Option<SqpStatus>,
    /// SQP iterations over all refinement rounds.
    pub iterations: usize,
    /// Torque refinement rounds (SQP solves).
    pub rounds: usize,
    /// KKT residuals of the final point.
    pub kkt: Option<KktResiduals>,
    /// Number of torque sample points at the end.
    pub torque_samples: usize,
    /// Torque maxima that only the re-check found (between the refinement grid's points, by
    /// dense sampling or by the interval bisection) and that were given rows: usually none.
    pub recheck_peaks: usize,
    /// SQP solves of this start the banded formulation stalled in and the dense one finished
    /// (see [`crate::plan::settings::Formulation::Auto`]).
    pub dense_fallbacks: usize,
    /// Solves of the banded formulation the SQP stalled in and the interior-point solver took
    /// over (see [`crate::plan::settings::Solver::Auto`]).
    pub interior_rescues: usize,
    /// Solves of the banded formulation the interior-point solver stalled in and the SQP took
    /// over (only with [`crate::plan::settings::Solver::Interior`]).
    pub sqp_fallbacks: usize,
    /// Interior-point solves with rows at moving peaks that the exchange ended by solving with
    /// those rows live, from one of its passes' optimum (see `live_solve` in the planner).
    pub live_solves: usize,
    /// Whether the start was polished to the full tolerance; an unpolished start was only
    /// explored (KKT and feasibility to 1e-6, base torque grid), and its T is known to that
    /// accuracy: within 1e-5 of the chosen plan's it counts as the same optimum.
    pub polished: bool,
    /// The final intervals (s).
    #[serde(skip)]
    pub intervals: Option<Vec<f64>>,
}

/// A plan and everything known about it.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The problem it solves (the limits as planned, headroom applied).
    pub problem: Problem,
    /// How planning ended.
    pub status: PlanStatus,
    /// The intervals (s).
    pub intervals: Vec<f64>,
    /// The trajectory they give (or the one given).
    pub trajectory: Trajectory,
    /// The independent re-check.
    pub verification: Verification,
    /// KKT residuals of the chosen start (optimised plans only).
    pub kkt: Option<KktResiduals>,
    /// SQP iterations of the chosen start.
    pub iterations: usize,
    /// Index of the chosen start in `starts`.
    pub chosen_start: Option<usize>,
    /// Every start.
    pub starts: Vec<StartReport>,
    /// Why the plan is infeasible or unfinished, for people.
    pub diagnosis: Option<String>,
    /// Wall time of planning (not deterministic).
    pub solve_time: Duration,
}

impl Plan {
    /// Total duration T (s).
    pub fn total_time(&self) -> f64 {
        self.intervals.iter().sum()
    }

    /// Whether the plan is usable: converged or fixed, and no limit broken.
    pub fn passed(&self) -> bool {
        self.status.usable() && self.verification.violations.is_empty()
    }

    /// The plan with its trajectory replaced by `trajectory` (the exported one, its times
    /// rounded), re-checked: what is reported is then what was written.
    pub fn replace_trajectory(&mut self, trajectory: Trajectory) {
        self.verification = verify::verify(&self.problem, &trajectory);
        self.intervals = trajectory.intervals().to_vec();
        self.trajectory = trajectory;
    }

    /// A trajectory that was given, not planned, validated against `problem` (whose via
    /// points are the trajectory's knot positions).
    pub fn given(problem: Problem, trajectory: Trajectory) -> Self {
        let clock = Instant::now();
        let verification = verify::verify(&problem, &trajectory);
        Self {
            problem,
            status: PlanStatus::Given,
            intervals: trajectory.intervals().to_vec(),
            trajectory,
            verification,
            kkt: None,
            iterations: 0,
            chosen_start: None,
            starts: Vec::new(),
            diagnosis: None,
            solve_time: clock.elapsed(),
        }
    }
}

impl PlanStatus {
    /// Whether a trajectory with this status may be executed (converged, fixed or given).
    pub fn usable(self) -> bool {
        matches!(
            self,
            PlanStatus::Converged | PlanStatus::Fixed | PlanStatus::Given
        )
    }
}

/// Why no plan could even be evaluated: the data are beyond floating point (checked bounds
/// make this rare; it is reported as an error, never a panic).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("the spline through the via points cannot be evaluated: {0}")]
pub struct PlanError(#[from] pub SplineError);

/// What the planner needs of a scenario: its problem and its `[plan]` settings (the scenario
/// loader's `Scenario` is one; the planner knows nothing of files).
pub trait Planning {
    /// The problem to plan.
    fn problem(&self) -> Problem;
    /// The planner's settings.
    fn plan_settings(&self) -> &PlanSettings;
    /// Number of via points (at least 2 for a path to plan through).
    fn num_points(&self) -> usize;
}

/// Plans (or, with fixed intervals, validates) `scenario`. With a torque headroom, the plan is
/// made and verified against the reduced torque limits (see [`Problem`]).
pub fn plan(scenario: &impl Planning) -> Result<Plan, PlanError> {
    let clock = Instant::now();
    // A scenario whose trajectory comes from a file has no path to plan through
    // (`run::trajectory` reads it instead).
    if scenario.num_points() < 2 {
        return Err(PlanError(SplineError::TooFewPoints(scenario.num_points())));
    }
    let problem = scenario.problem();
    let settings = scenario.plan_settings();
    let mut plan = match &settings.intervals {
        Some(h) => finished(problem, PlanStatus::Fixed, h.clone(), Outcome::default())?,
        None => {
            let shapes = start_shapes(&problem, settings);
            optimise(problem, settings, shapes, clock)?
        }
    };
    plan.solve_time = clock.elapsed();
    Ok(plan)
}

/// What the optimisation adds to a plan's intervals.
#[derive(Default)]
struct Outcome {
    kkt: Option<KktResiduals>,
    iterations: usize,
    chosen_start: Option<usize>,
    starts: Vec<StartReport>,
    diagnosis: Option<String>,
    /// The chosen start's last re-check and the intervals it is of.
    verified: Option<(Vec<f64>, Verification)>,
}

fn finished(
    problem: Problem,
    status: PlanStatus,
    intervals: Vec<f64>,
    outcome: Outcome,
) -> Result<Plan, PlanError> {
    let splines = Splines::new(&problem.points, &intervals)?;
    let trajectory = Trajectory::try_from(&splines)?;
    // The polish's re-check of these very intervals is this verification, bit for bit.
    let verification = match outcome.verified {
        Some((h, v)) if h == intervals => v,
        _ => verify::verify(&problem, &trajectory),
    };
    Ok(Plan {
        problem,
        status,
        intervals,
        trajectory,
        verification,
        kkt: outcome.kkt,
        iterations: outcome.iterations,
        chosen_start: outcome.chosen_start,
        starts: outcome.starts,
        diagnosis: outcome.diagnosis,
        solve_time: Duration::ZERO,
    })
}

/// Plans `scenario` from the given starting interval vectors instead of its own starts (each
/// is scaled to feasibility like any start, then explored and, if the best, polished): for
/// testing the optimiser from bad starts. Every start's outcome is in [`Plan::starts`].
pub fn plan_from(scenario: &impl Planning, starts: &[Vec<f64>]) -> Result<Plan, PlanError> {
    let clock = Instant::now();
    if scenario.num_points() < 2 {
        return Err(PlanError(SplineError::TooFewPoints(scenario.num_points())));
    }
    let problem = scenario.problem();
    let n = problem.num_intervals();
    if starts.is_empty() || starts.iter().any(|h| h.len() != n) {
        return Err(PlanError(SplineError::IntervalCount {
            points: problem.points.len(),
            intervals: starts.first().map_or(0, Vec::len),
        }));
    }
    let shapes = starts
        .iter()
        .enumerate()
        .map(|(i, h)| (format!("given {}", i + 1), h.clone()))
        .collect();
    let mut plan = optimise(problem, scenario.plan_settings(), shapes, clock)?;
    plan.solve_time = clock.elapsed();
    Ok(plan)
}

fn optimise(
    problem: Problem,
    settings: &PlanSettings,
    shapes: Vec<(String, Vec<f64>)>,
    clock: Instant,
) -> Result<Plan, PlanError> {
    if let Some(proof) = endpoint_gravity_check(&problem) {
        let h = fallback_intervals(&problem, &shapes);
        let outcome = Outcome {
            diagnosis: Some(proof),
            ..Outcome::default()
        };
        return finished(problem, PlanStatus::Infeasible, h, outcome);
    }
    let deadline = clock + Duration::from_secs_f64(settings.time_limit);
    let ctx = Context {
        problem: &problem,
        settings,
        deadline,
    };
    // Explore every start at a loose tolerance.
    let mut runs = Vec::new();
    let mut notes: Vec<String> = via_point_gravity(&problem);
    let mut start_note = false;
    for (name, shape) in &shapes {
        let mut run = Run::new(&ctx, name);
        if let Some(start) = scale_to_feasible(&problem, shape) {
            // One such note says it; the first start's path is the one named.
            if let Some(note) = start.note.filter(|_| !start_note) {
                notes.push(note);
                start_note = true;
            }
            run.report.initial_total_time = Some(start.h.iter().sum());
            run.x = Some(start.h);
            run.solve(&ctx, &explore_settings(&ctx));
            run.report.explored_total_time = run.report.total_time;
        }
        runs.push(run);
    }
    // Polish the explored starts, converged ones first and shortest first, until one converges
    // at the full tolerance with its torque maxima resolved.
    let mut order: Vec<usize> = (0..runs.len()).filter(|&i| runs[i].x.is_some()).collect();
    let key = |r: &Run| {
        (
            r.report.status != Some(SqpStatus::Converged),
            r.report.total_time.unwrap_or(f64::INFINITY),
        )
    };
    order.sort_by(|&a, &b| {
        let (ka, kb) = (key(&runs[a]), key(&runs[b]));
        ka.0.cmp(&kb.0).then(ka.1.total_cmp(&kb.1))
    });
    // Starts that explored to the same T (within the exploration tolerance) keep their order.
    if let Some(&first) = order.first() {
        let (_, best) = key(&runs[first]);
        let same = |i: usize| {
            key(&runs[i]).0 == key(&runs[first]).0
                && key(&runs[i]).1 <= best * (1.0 + SAME_OPTIMUM_REL)
        };
        let (mut tied, rest): (Vec<usize>, Vec<usize>) = order.iter().partition(|&&i| same(i));
        tied.sort_unstable();
        order = tied.into_iter().chain(rest).collect();
    }
    let mut chosen: Option<usize> = None;
    for &i in &order {
        if let Some(c) = chosen {
            // Only a start that explored clearly shorter than the chosen one is worth polishing.
            let explored = |k: usize| runs[k].report.explored_total_time.unwrap_or(f64::INFINITY);
            if runs[i].report.status != Some(SqpStatus::Converged)
                || explored(i) >= explored(c) * (1.0 - SAME_OPTIMUM_REL)
            {
                continue;
            }
        }
        if Instant::now() >= deadline {
            break;
        }
        runs[i].polish(&ctx);
        let time = |k: usize| runs[k].report.total_time.unwrap_or(f64::INFINITY);
        if runs[i].report.status == Some(SqpStatus::Converged)
            && chosen.is_none_or(|c| time(i) < time(c))
        {
            chosen = Some(i);
        }
    }
    let out_of_time = Instant::now() >= deadline;
    let tried = chosen.or(order.first().copied());
    let starts: Vec<StartReport> = runs.iter().map(|r| r.report.clone()).collect();
    let Some(i) = tried else {
        let h = fallback_intervals(&problem, &shapes);
        let mut reasons = vec![
            "no start could be evaluated (the spline or the dynamics are not finite at any start)"
                .to_string(),
        ];
        reasons.extend(notes);
        let outcome = Outcome {
            starts,
            diagnosis: Some(reasons.join("; ")),
            ..Outcome::default()
        };
        return finished(problem, PlanStatus::MaxIterations, h, outcome);
    };
    let s = &starts[i];
    let sqp_status = s.status;
    let status = match sqp_status {
        Some(SqpStatus::Converged) => PlanStatus::Converged,
        // A locally infeasible SQP is no proof: the problem may be feasible elsewhere.
        _ => PlanStatus::MaxIterations,
    };
    let h = s
        .intervals
        .clone()
        .unwrap_or_else(|| fallback_intervals(&problem, &shapes));
    let outcome = Outcome {
        kkt: s.kkt,
        iterations: s.iterations,
        chosen_start: Some(i),
        starts,
        diagnosis: None,
        verified: runs[i].verified.take(),
    };
    let time_limit = settings.time_limit;
    let mut plan = finished(problem, status, h, outcome)?;
    let worst = plan
        .verification
        .violations
        .first()
        .map(|v| v.message.clone());
    plan.diagnosis = match (status, worst) {
        (PlanStatus::Converged, None) => None,
        (PlanStatus::Converged, Some(w)) => Some(format!(
            "the optimiser converged but the independent re-check finds a violation ({w}): please report this"
        )),
        (_, worst) => {
            let what = match sqp_status {
                Some(SqpStatus::Infeasible) => "the optimiser found no timing that holds every limit from any start (locally infeasible: not a proof that none exists)".to_string(),
                Some(SqpStatus::TimeLimit) => format!("the optimiser stopped at the planning time limit of {} s ([plan] time_limit)", format::num(time_limit)),
                Some(SqpStatus::MaxIterations) => "the optimiser reached its iteration limit ([plan] max_iterations) before converging".to_string(),
                _ => "the optimiser stopped before converging (no further progress possible)".to_string(),
            };
            let mut parts = vec![what];
            if out_of_time && sqp_status != Some(SqpStatus::TimeLimit) {
                parts.push(format!(
                    "the planning time limit of {} s ([plan] time_limit) ended the search for a better start",
                    format::num(time_limit)
                ));
            }
            parts.extend(notes);
            if let Some(w) = worst {
                parts.push(format!("at its last point: {w}"));
            }
            Some(parts.join("; "))
        }
    };
    Ok(plan)
}

/// Intervals to report when no start produced any: the first shape, lifted to `min_interval`.
fn fallback_intervals(problem: &Problem, shapes: &[(String, Vec<f64>)]) -> Vec<f64> {
    shapes[0]
        .1
        .iter()
        .map(|h| h.max(problem.min_interval))
        .collect()
}

/// What every start shares: the problem, the settings and the deadline.
struct Context<'a> {
    problem: &'a Problem,
    settings: &'a PlanSettings,
    deadline: Instant,
}

/// SQP settings of the exploration of a start: loose, to tell the starts apart cheaply.
fn explore_settings(ctx: &Context) -> SqpSettings {
    SqpSettings {
        max_iterations: ctx.settings.max_iterations,
        feasibility_tol: EXPLORE_TOL,
        kkt_tol: EXPLORE_TOL,
        qp_tol: EXPLORE_QP_TOL,
        // Loose subproblems need no refined linear solves; polishing refines them.
        qp_refinement: false,
        active_set: ctx.settings.active_set,
        sparse_qp: ctx.settings.sparse_qp,
        step_floor: ctx.problem.min_interval,
        trace: ctx.settings.trace,
        deadline: Some(ctx.deadline),
        ..SqpSettings::default()
    }
}

/// The interior-point solver's first barrier parameter when it continues from the last
/// solve's point and multipliers (a refinement round, or polishing an explored start).
/// Measured on the 2R 100- and 150-point paths and the shipped problems, interior-point
/// solver first: 1e-8 and 1e-6 fail in the rounds that add rows (the new rows' violation
/// against slacks of 1e-8 leaves steps of 1e-8 by the fraction-to-boundary rule), 1e-3 and
/// 1e-4 stall in a later round, 1e-2 converges all, 0.1 (cold) takes 10-30 % more iterations.
const WARM_BARRIER: f64 = 1e-2;

/// Paths longer than this (points) are planned by the interior-point solver first, the SQP
/// its fallback (`Solver::Auto`): there the SQP's exploration crawls (damped steps of 1/16
/// for up to its iteration limit) or stalls into the rescue on most paths. Measured, each
/// build on the same files (`examples/formulations`): 2R 1000 points 48.1 s -> 27.4 s (the
/// same T; 21 s of the 48 were the SQP's 200 crawling iterations), 18.2 s with the continued
/// barrier below; nine 3R 300-point paths at the 20 s limit, 9 converged against 3. With the
/// exchange's live solve and the filter's lower bound for feasible starts, the crossover moved
/// from between 200 and 300 points to between 150 and 175 (6 2R and 6 3R generated paths
/// each, SQP first against interior-point first): 150 points 13.8 s against 20.6 s, 175
/// points 30.9 s against 20.0 s, 200 points 43.6 s against 22.4 s. Where the SQP converges at
/// once it still wins at any of these lengths (0.3 s against 1.0 s at 150 points).
const INTERIOR_FIRST_POINTS: usize = 160;

/// Explored starts whose T are this close (relative) count as the same optimum.
const SAME_OPTIMUM_REL: f64 = 1e-5;

/// Tolerance (feasibility and KKT) of the exploration of a start (dimensionless).
const EXPLORE_TOL: f64 = 1e-6;
/// Clarabel's tolerances during exploration.
const EXPLORE_QP_TOL: f64 = 1e-9;

/// One start: its report and the state carried from exploration to polishing.
struct Run {
    report: StartReport,
    x: Option<Vec<f64>>,
    samples: Vec<Sample>,
    peaks: Vec<TrackedPeak>,
    /// Velocity rows added where peaks broke the limit between the fixed samples.
    velocity_points: Vec<VelocityPoint>,
    /// Position rows added where the position passed a limit inside a segment.
    position_points: Vec<PositionPoint>,
    hessian: Option<DMatrix<f64>>,
    /// The banded formulation's last multipliers: continuity rows by index, limit rows by key.
    multipliers: Option<(Vec<f64>, HashMap<RowKey, f64>)>,
    /// The re-check of the last converged point that no grid faulted, and its intervals: the
    /// plan's own verification when this start is chosen (not paid twice).
    verified: Option<(Vec<f64>, Verification)>,
    /// Whether a round's SQP stalled and the interior-point solver converged in its place:
    /// the start's later rounds go to the interior-point solver first.
    rescued: bool,
    /// The last round's interior-point iterate and its rows, where that round's problem was
    /// solved by it and converged: the next round continues it if its rows are the same.
    interior: Option<(Vec<RowKey>, InteriorState)>,
}

impl Run {
    fn new(ctx: &Context, shape: &str) -> Self {
        let k = ctx.settings.torque_samples;
        let mut samples = Vec::new();
        if ctx.problem.limits.torque.is_some() {
            for segment in 0..ctx.problem.num_intervals() {
                // The start of the first segment is at rest: its torque does not depend on h.
                let first = usize::from(segment == 0);
                samples.extend((first..k).map(|j| Sample {
                    segment,
                    s: j as f64 / k as f64,
                }));
            }
        }
        Self {
            report: StartReport {
                shape: shape.to_string(),
                initial_total_time: None,
                explored_total_time: None,
                total_time: None,
                status: None,
                iterations: 0,
                rounds: 0,
                kkt: None,
                torque_samples: 0,
                recheck_peaks: 0,
                dense_fallbacks: 0,
                interior_rescues: 0,
                sqp_fallbacks: 0,
                live_solves: 0,
                polished: false,
                intervals: None,
            },
            x: None,
            samples,
            peaks: Vec::new(),
            velocity_points: Vec::new(),
            position_points: Vec::new(),
            hessian: None,
            multipliers: None,
            verified: None,
            rescued: false,
            interior: None,
        }
    }

    /// One SQP solve with the current torque points, from the current point.
    fn solve(&mut self, ctx: &Context, settings: &SqpSettings) {
        let Some(x) = self.x.take() else { return };
        let hessian = self.hessian.take();
        let previous = self.interior.take();
        // The dense formulation, from the last round's quasi-Newton model or else the initial
        // Lagrangian Hessian: the limited quantities scale like h^-p (p = 1..3), so at a
        // minimum-time point the Lagrangian's curvature in h_i is of order 1/h_i.
        let dense = |problem: &TimingProblem, hessian: Option<DMatrix<f64>>| {
            let b = hessian.unwrap_or_else(|| {
                DMatrix::from_diagonal(&DVector::from_iterator(x.len(), x.iter().map(|h| 1.0 / h)))
            });
            sqp::solve(problem, &x, Some(b), settings)
        };
        // Its n x n model and dense Jacobian are not formed for longer paths.
        let dense_allowed = ctx.problem.points.len() <= MAX_DENSE_POINTS;
        let problem = TimingProblem::new(ctx.problem, self.samples.clone(), self.peaks.clone())
            .with_velocity_points(&self.velocity_points)
            .with_position_points(&self.position_points);
        let banded = match ctx.settings.formulation_for(ctx.problem.points.len()) {
            Formulation::Banded => BandedProblem::new(&problem, &x),
            _ => None,
        };
        let result = match banded {
            Some((banded, x0)) => {
                // The last round's multipliers, row by row, start this round's Hessian.
                let ne = banded.num_equalities();
                let warm = self.multipliers.as_ref().map(|(equalities, rows)| {
                    let mut m = equalities.clone();
                    m.resize(ne, 0.0);
                    m.extend(
                        problem
                            .rows
                            .iter()
                            .map(|r| rows.get(&r.key()).copied().unwrap_or(0.0)),
                    );
                    m
                });
                let sqp_solve = || {
                    if ctx.settings.velocity_cones {
                        let conic = ConicVelocity(&banded);
                        sqp::solve_warm(&conic, &x0, None, warm.as_deref(), settings)
                    } else {
                        sqp::solve_warm(&banded, &x0, None, warm.as_deref(), settings)
                    }
                };
                let live = Cell::new(0);
                // The last round's final iterate, where this round's rows are its rows: the
                // polish round after the exploration continues it (see
                // [`interior::solve_continuing`]).
                let keys: Vec<RowKey> = problem.rows.iter().map(|r| r.key()).collect();
                let mut state = previous.filter(|(k, _)| *k == keys).map(|(_, s)| s);
                let interior_solve =
                    |from: &[f64],
                     warm: Option<&[f64]>,
                     barrier: Option<f64>,
                     state: &mut Option<InteriorState>| {
                        interior_solve(
                            ctx, &problem, &banded, from, warm, barrier, settings, &live, state,
                        )
                    };
                let stalled = |r: &sqp::SqpReport| {
                    matches!(r.status, SqpStatus::Stalled | SqpStatus::MaxIterations)
                };
                let solver = match ctx.settings.solver {
                    Solver::Auto if self.rescued => Solver::Interior,
                    Solver::Auto if ctx.problem.points.len() > INTERIOR_FIRST_POINTS => {
                        Solver::Interior
                    }
                    s => s,
                };
                // A round after a converged interior-point solve continues from about the
                // barrier that solve ended at (as an exchange pass does), not from
                // `WARM_BARRIER`, which moves the point off the last optimum (T 456.2 -> 464.4 s
                // at the first iteration, 2R 1000 points) for some 36 iterations of return;
                // where that stalls, the solve is tried again from `WARM_BARRIER`. Measured on
                // the 40 100-point paths: the 8 rescued ones 1 to 15 % fewer iterations (1760
                // -> 1611), the same T within 6e-12.
                let continued = (solver == Solver::Interior
                    && self.report.status == Some(SqpStatus::Converged))
                .then_some(self.report.kkt)
                .flatten()
                .map(|k| {
                    (EXCHANGE_BARRIER_PER_COMPLEMENTARITY * k.complementarity)
                        .clamp(0.1 * settings.kkt_tol, WARM_BARRIER)
                });
                // Only the interior-point solve of this round's own problem leaves an iterate
                // to continue from.
                let mut result = match solver {
                    Solver::Auto => {
                        state = None;
                        let r = sqp_solve();
                        if stalled(&r) {
                            self.report.interior_rescues += 1;
                            // From where the SQP stalled when that is nearly feasible (it
                            // stalls short of the last digits), else from the round's start.
                            let r = if r.kkt.feasibility <= RESCUE_FROM_STALL_FEASIBILITY
                                && r.multipliers.iter().all(|m| m.is_finite())
                            {
                                interior_solve(&r.x, Some(&r.multipliers), None, &mut None)
                            } else {
                                interior_solve(&x0, warm.as_deref(), None, &mut None)
                            };
                            self.rescued = r.status == SqpStatus::Converged;
                            r
                        } else {
                            r
                        }
                    }
                    Solver::Interior => {
                        let r = interior_solve(&x0, warm.as_deref(), continued, &mut state);
                        if stalled(&r) {
                            self.report.sqp_fallbacks += 1;
                            state = None;
                            sqp_solve()
                        } else {
                            r
                        }
                    }
                    Solver::Sqp => {
                        state = None;
                        sqp_solve()
                    }
                };
                self.interior = state.map(|s| (keys, s));
                self.report.live_solves += live.get();
                result.x.truncate(x.len());
                if result.multipliers.len() == ne + problem.rows.len() {
                    let rows = problem
                        .rows
                        .iter()
                        .zip(&result.multipliers[ne..])
                        .filter(|e| *e.1 != 0.0)
                        .map(|(r, &m)| (r.key(), m))
                        .collect();
                    self.multipliers = Some((result.multipliers[..ne].to_vec(), rows));
                }
                match result.status {
                    // A solve the banded formulation stalls in (its interior-point subproblems
                    // end short of the feasibility tolerance at some degenerate optima) is
                    // solved again by the dense one, from the same start.
                    SqpStatus::Stalled | SqpStatus::MaxIterations if dense_allowed => {
                        self.report.dense_fallbacks += 1;
                        dense(&problem, hessian)
                    }
                    _ => result,
                }
            }
            None if dense_allowed => dense(&problem, hessian),
            // No spline through the path at this point (the dense formulation would fail its
            // first evaluation the same way).
            None => unsolved(&problem, x.clone()),
        };
        if settings.trace {
            let count =
                |f: &dyn Fn(&RowKind) -> bool| problem.rows.iter().filter(|r| f(&r.kind)).count();
            eprintln!(
                "rows: {} peak velocity, {} torque peaks, {} velocity samples, {} position",
                count(&|k| matches!(k, RowKind::PeakVelocity)),
                count(&|k| matches!(k, RowKind::TorquePeak { .. })),
                count(&|k| matches!(k, RowKind::VelocitySample { .. })),
                count(&|k| matches!(k, RowKind::Position { .. })),
            );
            eprintln!(
                "solve: {} iterations, {} subproblems, largest {:?}, {:?}",
                result.iterations, result.qp_solves, result.largest_qp, result.status
            );
        }
        let r = &mut self.report;
        r.rounds += 1;
        r.iterations += result.iterations;
        r.status = Some(result.status);
        r.kkt = Some(result.kkt);
        r.total_time = Some(result.objective);
        r.intervals = Some(result.x.clone());
        r.torque_samples = self.samples.len() + self.peaks.len();
        self.hessian = result.hessian;
        self.x = Some(result.x);
    }

    /// Starts tracking every local torque maximum at the current point above `fraction` of its
    /// limit that is not tracked yet; returns whether there was any.
    fn track_peaks(&mut self, problem: &Problem, refine: usize, fraction: f64) -> bool {
        let (Some(limits), Some(x)) = (&problem.limits.torque, &self.x) else {
            return false;
        };
        let Ok(traj) = Splines::new(&problem.points, x) else {
            return false;
        };
        let mut added = false;
        for segment in 0..traj.num_segments() {
            for peak in torque_peaks(&problem.arm, &traj, segment, refine) {
                if peak.value <= limits[peak.joint] * fraction || !peak.value.is_finite() {
                    continue;
                }
                let sign =
                    verify::torque_at(&problem.arm, &traj, segment, peak.s)[peak.joint].signum();
                added |= self.track(segment, peak.joint, sign, peak.s);
            }
        }
        added
    }

    /// Tracks the maximum of `sign * τ_joint` at fraction `s` of `segment` in a bracket of
    /// [`PEAK_HALF_WIDTH`] around it, unless a tracked peak's bracket holds it already; returns
    /// whether it was added.
    fn track(&mut self, segment: usize, joint: usize, sign: f64, s: f64) -> bool {
        let tracked = self.peaks.iter().any(|p| {
            p.segment == segment
                && p.joint == joint
                && p.sign == sign
                && (p.bracket[0]..=p.bracket[1]).contains(&s)
        });
        if !tracked {
            let w = PEAK_HALF_WIDTH;
            self.peaks.push(TrackedPeak {
                segment,
                joint,
                sign,
                bracket: [(s - w).max(0.0), (s + w).min(1.0)],
            });
        }
        !tracked
    }

    /// Re-checks the current point as the plan's verification will ([`verify::verify`]: dense
    /// torque samples, then the interval bisection, whose witnesses may lie between any grid's
    /// points) and starts tracking each joint's torque maximum found above `fraction` of its
    /// limit that is not tracked yet, with the bracket a grid's peak gets. Returns whether any
    /// was added; keeps the verification for the plan.
    fn track_rechecked_peaks(&mut self, problem: &Problem, fraction: f64) -> bool {
        let (Some(limits), Some(x)) = (&problem.limits.torque, self.x.clone()) else {
            return false;
        };
        let Ok(splines) = Splines::new(&problem.points, &x) else {
            return false;
        };
        let Ok(traj) = Trajectory::try_from(&splines) else {
            return false;
        };
        let verification = verify::verify(problem, &traj);
        let mut added = false;
        for (joint, peak) in verification.max.torque.iter().enumerate() {
            if !(peak.value.is_finite() && peak.value > limits[joint] * fraction) {
                continue;
            }
            let (segment, s) = peak.place(&traj);
            let sign = verify::torque_at(&problem.arm, &splines, segment, s)[joint].signum();
            if self.track(segment, joint, sign, s) {
                self.report.recheck_peaks += 1;
                added = true;
            }
        }
        self.verified = Some((x, verification));
        added
    }

    /// Gives a row to every velocity peak inside a segment that is over its limit at the
    /// current point: at its fraction the first time, at its moving stationary point the
    /// second ([`TimingProblem::with_velocity_points`]); returns whether any was added.
    fn track_velocity_peaks(&mut self, problem: &Problem, fraction: f64) -> bool {
        let (Some(limits), Some(x)) = (&problem.limits.velocity, &self.x) else {
            return false;
        };
        let Ok(traj) = Splines::new(&problem.points, x) else {
            return false;
        };
        let mut added = false;
        for segment in 0..traj.num_segments() {
            for (joint, &limit) in limits.iter().enumerate() {
                let spline = traj.joint(joint);
                let peak = spline.segment_peaks(segment);
                let s = peak.velocity_at;
                if !(peak.velocity > limit * fraction && s > 0.0 && s < 1.0) {
                    continue;
                }
                let sign = spline.state(segment, s).v.signum();
                let earlier = self
                    .velocity_points
                    .iter()
                    .filter(|p| p.segment == segment && p.joint == joint && p.sign == sign)
                    .map(|p| p.s);
                let Some(s) = refinement_row(earlier, s) else {
                    continue;
                };
                self.velocity_points.push(VelocityPoint {
                    segment,
                    joint,
                    sign,
                    s,
                });
                added = true;
            }
        }
        added
    }

    /// Rows for the positions that pass a limit inside a segment (by more than `fraction` of
    /// the limits' range beyond the bound): first at that fraction, then at the moving
    /// extremum, as for velocity; returns whether any was added.
    fn track_position_extrema(&mut self, problem: &Problem, fraction: f64) -> bool {
        let Some(x) = &self.x else { return false };
        let Ok(traj) = Splines::new(&problem.points, x) else {
            return false;
        };
        let mut added = false;
        for segment in 0..traj.num_segments() {
            for (joint, limits) in problem.position.iter().enumerate() {
                let Some([lo, hi]) = *limits else { continue };
                let spline = traj.joint(joint);
                let slack = fraction * (hi - lo);
                for (sign, (q, s)) in [-1.0, 1.0].into_iter().zip(spline.position_range(segment)) {
                    let over = if sign > 0.0 { q - hi } else { lo - q };
                    if !(over > slack && s > 0.0 && s < 1.0) {
                        continue;
                    }
                    let earlier = self
                        .position_points
                        .iter()
                        .filter(|p| p.segment == segment && p.joint == joint && p.sign == sign)
                        .map(|p| p.s);
                    let Some(s) = refinement_row(earlier, s) else {
                        continue;
                    };
                    self.position_points.push(PositionPoint {
                        segment,
                        joint,
                        sign,
                        s,
                    });
                    added = true;
                }
            }
        }
        added
    }

    /// Full-tolerance SQP rounds; after each, local torque maxima and velocity peaks over the
    /// limit get rows of their own, until there are none.
    fn polish(&mut self, ctx: &Context) {
        self.report.polished = true;
        let settings = SqpSettings {
            max_iterations: ctx.settings.max_iterations,
            feasibility_tol: PLAN_FEASIBILITY_TOL,
            kkt_tol: KKT_TOL,
            active_set: ctx.settings.active_set,
            sparse_qp: ctx.settings.sparse_qp,
            step_floor: ctx.problem.min_interval,
            trace: ctx.settings.trace,
            deadline: Some(ctx.deadline),
            ..SqpSettings::default()
        };
        for _ in 0..MAX_REFINEMENT_ROUNDS {
            self.solve(ctx, &settings);
            if self.report.status != Some(SqpStatus::Converged) {
                return;
            }
            let refine = ctx.settings.refine_samples.max(1);
            let torque = self.track_peaks(ctx.problem, refine, 1.0 + PLAN_FEASIBILITY_TOL);
            let velocity = self.track_velocity_peaks(ctx.problem, 1.0 + PLAN_FEASIBILITY_TOL);
            let position = self.track_position_extrema(ctx.problem, PLAN_FEASIBILITY_TOL);
            if torque || velocity || position {
                continue;
            }
            // No grid finds a limit broken: the re-check (dense torque samples and the interval
            // certification) has the last word, and a peak it finds gets a row like any other.
            if !self.track_rechecked_peaks(ctx.problem, 1.0 + PLAN_FEASIBILITY_TOL) {
                return;
            }
        }
        // Out of refinement rounds with the dense check still failing.
        self.report.status = Some(SqpStatus::MaxIterations);
    }
}

/// The banded problem `banded` (of `problem`) by the interior-point solver from `x0`.
///
/// Rows at a moving point are not smooth everywhere: a velocity peak where a segment cruises at
/// the limit (the peak's fraction is then ill-defined and its curvature unbounded), a tracked
/// torque peak or a position extremum where it meets its bracket's end or another local
/// maximum overtakes it. Newton's method cycles on them. So each is frozen at its current
/// fraction (a fixed row, [`TimingProblem::held_at`]), the frozen problem is solved, and where
/// a peak still breaks its limit it gets one more fixed row at its new fraction (an exchange
/// method), until every peak holds within a tenth of the feasibility tolerance; else, after
/// [`MAX_FREEZES`] passes, the SQP continues from the last point. Near the solution Newton's
/// method no longer cycles, so after a pass the problem with its moving rows live is tried
/// ([`live_solve`], counted in `live_solves`); where it converges, the exchange ends there.
fn interior_solve(
    ctx: &Context,
    problem: &TimingProblem,
    banded: &BandedProblem,
    x0: &[f64],
    warm: Option<&[f64]>,
    barrier: Option<f64>,
    settings: &SqpSettings,
    live_solves: &Cell<usize>,
    state: &mut Option<InteriorState>,
) -> sqp::SqpReport {
    let mut ip = InteriorSettings::from_sqp(settings);
    if let Some(b) = barrier.filter(|_| warm.is_some()) {
        ip.initial_barrier = b;
    } else if warm.is_some() {
        ip.initial_barrier = WARM_BARRIER;
    }
    let trace = |what: &str, r: &sqp::SqpReport| {
        if settings.trace {
            eprintln!(
                "interior{what}: {} iterations, {:?}, {:?}",
                r.iterations, r.status, r.kkt
            );
        }
    };
    // Every row that follows a moving point: velocity peaks, tracked torque peaks (a 3R
    // 300-point path cycled with period 7 at full steps for 200 iterations while only the
    // velocity peaks were held), position extrema.
    let moving: Vec<usize> = (0..problem.rows.len())
        .filter(|&r| {
            matches!(
                problem.rows[r].kind,
                RowKind::PeakVelocity
                    | RowKind::TorquePeak { .. }
                    | RowKind::Position { s: None, .. }
            )
        })
        .collect();
    if moving.is_empty() {
        let mut ordering = interior::KktOrdering::default();
        return solve_from_barrier(banded, x0, warm, state, &mut ip, &mut ordering, &trace, "");
    }
    // The exchange's problems are not this one: nothing to continue from or to.
    *state = None;
    let segments = ctx.problem.num_intervals();
    // Each moving row's fraction at a point: where its quantity is largest on its segment.
    let peaks_at = |x: &[f64]| -> Option<Vec<f64>> {
        let splines = Splines::new(&ctx.problem.points, &x[..segments]).ok()?;
        Some(
            moving
                .iter()
                .map(|&r| {
                    let row = &problem.rows[r];
                    let spline = splines.joint(row.joint);
                    match row.kind {
                        RowKind::TorquePeak { peak } => {
                            locate_torque_max(&ctx.problem.arm, &splines, &problem.peaks[peak])
                        }
                        RowKind::Position { .. } => {
                            spline.position_extremum_fraction(row.segment, row.sign)
                        }
                        _ => spline.velocity_max_fraction(row.segment, row.sign),
                    }
                })
                .collect(),
        )
    };
    let mut x = x0.to_vec();
    let mut multipliers = warm.map(<[f64]>::to_vec);
    // The fractions each moving row is held at (one more per pass where its peak still breaks
    // the limit: an exchange method).
    let Some(first) = peaks_at(&x) else {
        return interior::solve(banded, x0, warm, &ip);
    };
    let mut fractions: Vec<Vec<f64>> = first.into_iter().map(|s| vec![s]).collect();
    // The further fractions as rows, in the order they were added (moving row, fraction): each
    // pass appends its rows after the last pass's, so the multipliers carry over row by row
    // (grouped by moving row instead, a row added for one peak shifted every later peak's
    // rows, and their multipliers went to the wrong rows).
    let mut extras: Vec<(usize, f64)> = Vec::new();
    let ne = banded.num_equalities();
    let mut iterations = 0;
    // Each pass appends rows to the last one's: its KKT systems keep the last one's ordering.
    let mut ordering = interior::KktOrdering::default();
    // The problem with its moving rows live is the same in every pass: so is its ordering.
    let mut live_ordering = interior::KktOrdering::default();
    for pass in 0..MAX_FREEZES {
        // Each moving row becomes a fixed row at its first fraction, in place (so the
        // multipliers carry over row by row); its further fractions are rows at the end.
        let mut frozen = problem.clone();
        for (&r, held) in moving.iter().zip(&fractions) {
            frozen.rows[r] = frozen.held_at(problem.rows[r], held[0]);
        }
        for &(k, s) in &extras {
            let row = frozen.held_at(problem.rows[moving[k]], s);
            frozen.rows.push(row);
        }
        let Some((frozen_banded, _)) = BandedProblem::new(&frozen, &x[..segments]) else {
            break;
        };
        if let Some(m) = multipliers.as_mut() {
            m.resize(ne + frozen.rows.len(), 0.0);
        }
        let r = solve_from_barrier(
            &frozen_banded,
            &x,
            multipliers.as_deref(),
            &mut None,
            &mut ip,
            &mut ordering,
            &trace,
            "peaks frozen",
        );
        iterations += r.iterations;
        if r.status != SqpStatus::Converged {
            return sqp::SqpReport { iterations, ..r };
        }
        x.clone_from(&r.x);
        multipliers = Some(r.multipliers.clone());
        // Every moving row's true value (its peak) within the tolerance: the point is a KKT
        // point of the frozen problem, whose rows the moving ones imply, and feasible for the
        // moving ones, so a KKT point of this problem too (at a peak held by an active frozen
        // row, the moving row has that row's value and gradient).
        let truth = banded.constraints(&x);
        let Some(now) = peaks_at(&x) else { break };
        let over = |row: &usize| truth[ne + row] > 0.1 * settings.feasibility_tol;
        let worst = moving
            .iter()
            .map(|&row| truth[ne + row])
            .fold(f64::NEG_INFINITY, f64::max);
        if settings.trace {
            let broken = moving.iter().filter(|row| over(row)).count();
            eprintln!("exchange: largest peak excess {worst:.3e}, {broken} peaks over");
        }
        // The next solve starts at about the barrier this pass ended at: its point is this
        // pass's optimum with a few rows broken by the peaks' excess. A barrier of the order of
        // that excess (the rule before: 10 x the largest) pushes the slacks of active rows
        // with small multipliers (μ / λ) off their rows, and the pass restores feasibility
        // first: 26-34 iterations per pass against 11-23, 3R 100 points seed 3.
        ip.initial_barrier = (EXCHANGE_BARRIER_PER_COMPLEMENTARITY * r.kkt.complementarity)
            .clamp(0.1 * settings.kkt_tol, WARM_BARRIER);
        if moving.iter().any(over) && (pass >= LIVE_FROM_PASS || worst <= LIVE_EXCESS) {
            let nr = problem.rows.len();
            let live = live_solve(banded, &r, &moving, &extras, nr, &ip, &mut live_ordering);
            trace(" (peaks live)", &live);
            iterations += live.iterations;
            if live.status == SqpStatus::Converged {
                live_solves.set(live_solves.get() + 1);
                return sqp::SqpReport { iterations, ..live };
            }
        }
        let mut settled = true;
        for (k, row) in moving.iter().enumerate() {
            if over(row) {
                let held = &mut fractions[k];
                let last = held[held.len() - 1];
                // The new peak, and rows either side of it (a row at the peak alone leaves the
                // next peak halfway to the last row: a quarter of the excess per pass).
                held.push(now[k]);
                extras.push((k, now[k]));
                let gap = (now[k] - last).abs();
                for beside in [
                    now[k] - EXCHANGE_SPREAD * gap,
                    now[k] + EXCHANGE_SPREAD * gap,
                ] {
                    if beside > 0.0 && beside < 1.0 {
                        held.push(beside);
                        extras.push((k, beside));
                    }
                }
                settled = false;
            }
        }
        if settled {
            let feasibility = truth
                .iter()
                .enumerate()
                .fold(0.0_f64, |m, (i, &v)| m.max(sqp::violation(i, v, ne)));
            let mut r = r;
            r.multipliers.truncate(ne + problem.rows.len());
            r.kkt.feasibility = r.kkt.feasibility.max(feasibility);
            r.iterations = iterations;
            return r;
        }
    }
    let mut r = sqp::solve_warm(banded, &x, None, multipliers.as_deref(), settings);
    trace(" (the SQP from there)", &r);
    r.iterations += iterations;
    r
}

/// The banded problem `banded` with its moving rows live (each at its peak, with the exact
/// second derivatives that follow the peak, [`crate::plan::banded`]), by the interior-point
/// solver from an exchange pass's optimum `pass`, for at most [`LIVE_MAX_ITERATIONS`]. Each
/// moving row (`moving[k]`, of the `rows` rows) starts with the sum of its frozen rows'
/// multipliers: the one in its place and its further fractions (`extras`, after the `rows`).
///
/// Newton's method cycles on the live rows far from their solution (see [`interior_solve`]),
/// but converges fast near it, where the exchange's own passes cut a peak's excess by only
/// 5-8x each: 2R 1000 points took 12 passes of 12-39 iterations, 236 of the plan's 327.
fn live_solve(
    banded: &BandedProblem,
    pass: &sqp::SqpReport,
    moving: &[usize],
    extras: &[(usize, f64)],
    rows: usize,
    ip: &InteriorSettings,
    ordering: &mut interior::KktOrdering,
) -> sqp::SqpReport {
    let ne = banded.num_equalities();
    let mut multipliers = pass.multipliers[..ne + rows].to_vec();
    for (j, &(k, _)) in extras.iter().enumerate() {
        multipliers[ne + moving[k]] += pass.multipliers[ne + rows + j];
    }
    let settings = InteriorSettings {
        max_iterations: LIVE_MAX_ITERATIONS.min(ip.max_iterations),
        ..ip.clone()
    };
    interior::solve_reusing(banded, &pass.x, Some(&multipliers), &settings, ordering)
}

/// The exchange tries the moving rows live ([`live_solve`]) after this many passes, or
/// earlier where no peak is over its limit by more than [`LIVE_EXCESS`] (normalised, as the
/// rows are). On 12 3R 300-point paths: 4018 iterations without the live solve, 2628 from the
/// first pass but 85.6 s, 2680 from the second and 66.8 s (the stalled tries were the costly
/// iterations, with [`LIVE_MAX_ITERATIONS`] then 20). The excess bound was 1e-6, then 1e-5
/// (the live solve had stalled from an excess of 1e-4 at 2R 1000 points). Given 40 iterations
/// it converges after the first pass on every path measured, so the bound went to 1e-3
/// (2026-12-25, fifteenth session; no first pass on those paths left more than 4e-4, and a
/// bound of 1 gave the same iterations on all of them). Iterations, against 1e-5 and 20: the
/// 40 100-point paths 1719 -> 1622, six 2R 300-point ones 623 -> 548, 12 3R 300-point ones
/// 1775 -> 1571, 2R 1000 points 142 -> 123 (seeds 2, 3 and 3R seed 1 together 440 -> 386);
/// the same T to the bit on all but one (5e-13 relative).
const LIVE_FROM_PASS: usize = 1;
/// See [`LIVE_FROM_PASS`].
const LIVE_EXCESS: f64 = 1e-3;
/// Iterations of a live solve at most (a live solve that does not converge costs them all).
/// From a first pass's optimum (2R 1000 points: peaks over by up to 1e-4) it converges in
/// about 20: with the excess bound at 1e-3, a cap of 20 took the 12 3R 300-point paths 1808
/// iterations in all, 30 1642, 40 1571, 60 the same as 40 on every path (the 40 100-point
/// paths, 2R 300 and 1000 points: the same from 30 up).
const LIVE_MAX_ITERATIONS: usize = 40;

/// `problem` by the interior-point solver from `x` at `ip`'s first barrier, or continued from
/// `state` (taken) where given; a solve started below [`WARM_BARRIER`] or continued that stalls
/// (close to the boundary, where even the restoration phase finds no acceptable point) is run
/// once more from `WARM_BARRIER`, which `ip` then keeps. The report counts the iterations of
/// both; `state` is left with the final iterate where the solve converged; `what` names the
/// solve in the trace.
#[allow(clippy::too_many_arguments)]
fn solve_from_barrier(
    problem: &BandedProblem,
    x: &[f64],
    multipliers: Option<&[f64]>,
    state: &mut Option<InteriorState>,
    ip: &mut InteriorSettings,
    ordering: &mut interior::KktOrdering,
    trace: &dyn Fn(&str, &sqp::SqpReport),
    what: &str,
) -> sqp::SqpReport {
    let label = |again: bool| match (what.is_empty(), again) {
        (true, false) => String::new(),
        (true, true) => " (again)".to_string(),
        (false, false) => format!(" ({what})"),
        (false, true) => format!(" ({what}, again)"),
    };
    let from = state.take();
    let (r, end) = interior::solve_continuing(problem, x, multipliers, from.as_ref(), ip, ordering);
    trace(&label(false), &r);
    if r.status != SqpStatus::Stalled || (from.is_none() && ip.initial_barrier >= WARM_BARRIER) {
        *state = end;
        return r;
    }
    ip.initial_barrier = WARM_BARRIER;
    let (mut again, end) = interior::solve_continuing(problem, x, multipliers, None, ip, ordering);
    *state = end;
    trace(&label(true), &again);
    again.iterations += r.iterations;
    again
}

/// The interior-point rescue starts where the SQP stalled when that point is feasible to
/// this (the SQP's own scale of constraint violation), else from the round's start.
const RESCUE_FROM_STALL_FEASIBILITY: f64 = 1e-6;

/// Longest path (points) whose stalled banded solves the dense formulation takes over: its
/// quasi-Newton model is n x n and its Jacobian dense, 13 MB at 200 points (the path bound
/// until the exchange held the tracked torque peaks too), 1.3 GB at 2000 (the path bound).
const MAX_DENSE_POINTS: usize = 200;

/// The report of a solve that could not start at `x`.
fn unsolved(problem: &TimingProblem, x: Vec<f64>) -> sqp::SqpReport {
    let m = problem.rows.len();
    sqp::SqpReport {
        status: SqpStatus::Stalled,
        objective: problem.objective(&x),
        multipliers: vec![0.0; m],
        bound_multipliers: vec![0.0; x.len()],
        x,
        kkt: KktResiduals {
            stationarity: f64::INFINITY,
            feasibility: f64::INFINITY,
            complementarity: f64::INFINITY,
        },
        iterations: 0,
        qp_solves: 0,
        hessian: None,
        largest_qp: sqp::QpSize::default(),
    }
}

/// Passes of the exchange at most per interior-point solve (see [`interior_solve`]).
const MAX_FREEZES: usize = 12;
/// The exchange's rows beside a new peak, at this fraction of its distance from the last row
/// either side (measured on the 2R 150-point path: 0.3 settles in 6-7 passes, a row at the
/// peak alone in 10-11, 0.15 and 0.5 no faster than that).
const EXCHANGE_SPREAD: f64 = 0.3;
/// A pass after the first starts the interior-point solver at this multiple of the last pass's
/// final complementarity (clamped to its barrier floor ..= [`WARM_BARRIER`]).
const EXCHANGE_BARRIER_PER_COMPLEMENTARITY: f64 = 10.0;

/// The row a refinement round adds for a peak that broke its limit at fraction `s`, given the
/// rows the peak already has (their fractions; `None` for a moving row): none when it has a
/// moving row (that round has not converged, and more rows would not help); a moving row when
/// it broke the limit again beside its fixed row (`Some(None)`); else a fixed row at `s` first.
fn refinement_row(earlier: impl Iterator<Item = Option<f64>>, s: f64) -> Option<Option<f64>> {
    let mut fixed = false;
    for row in earlier {
        // A moving row already: none.
        row?;
        fixed = true;
    }
    Some(if fixed { None } else { Some(s) })
}

/// Half-width of a tracked peak's bracket (fraction of a segment). Narrow, so that the bracket
/// holds one local maximum: a maximum that drifts out of it is picked up again by the next
/// round's dense scan.
const PEAK_HALF_WIDTH: f64 = 0.05;

/// The proof of infeasibility the planner can give: the arm is at rest at both ends of the
/// motion, so the torque there is the gravity torque whatever the timing. Checked exactly
/// (against the planned limit, within [`LIMIT_REL_TOL`]), with no margin.
fn endpoint_gravity_check(problem: &Problem) -> Option<String> {
    let m = problem.points.len();
    [1, m].into_iter().find_map(|index| {
        let &(j, g, lim) = held_over_limit(problem, index - 1).first()?;
        Some(format!(
            "{}: holding point {index} (where the motion {} at rest) takes a gravity torque of {} N m, above its {}limit {} N m; no timing can {} there",
            problem.arm.joints[j].name,
            if index == 1 { "starts" } else { "ends" },
            format::num(g),
            if problem.torque_headroom > 0.0 {
                "planned "
            } else {
                ""
            },
            format::num(lim),
            if index == 1 { "start" } else { "end" },
        ))
    })
}

/// Interior via points where holding still takes more than a torque limit: not a proof of
/// infeasibility (the arm passes there moving, and acceleration can carry part of gravity),
/// but the reason a slow plan through them cannot exist. Exact, no margin.
fn via_point_gravity(problem: &Problem) -> Vec<String> {
    let m = problem.points.len();
    let mut notes = Vec::new();
    for k in 1..m - 1 {
        for (j, g, lim) in held_over_limit(problem, k) {
            notes.push(format!(
                "{}: holding via point {} takes a gravity torque of {} N m, above the limit {} N m, so the arm can only pass there while accelerating (no slow timing exists)",
                problem.arm.joints[j].name,
                k + 1,
                format::num(g),
                format::num(lim)
            ));
        }
    }
    notes
}

/// The joints whose gravity torque holding via point `k` (0-based) exceeds its planned limit,
/// exactly (within [`LIMIT_REL_TOL`]): (joint, |gravity torque|, limit).
fn held_over_limit(problem: &Problem, k: usize) -> Vec<(usize, f64, f64)> {
    let Some(limits) = problem.limits.torque.as_ref() else {
        return Vec::new();
    };
    let g = problem.arm.gravity_torque(&problem.points[k]);
    g.iter()
        .zip(limits)
        .enumerate()
        .filter(|(_, (gj, lim))| verify::exceeds(gj.abs(), **lim))
        .map(|(j, (gj, lim))| (j, gj.abs(), *lim))
        .collect()
}

/// Interval shapes to start from: (name, shape), [`PlanSettings::starts_for`] of them.
fn start_shapes(problem: &Problem, settings: &PlanSettings) -> Vec<(String, Vec<f64>)> {
    let points = &problem.points;
    let m = points.len();
    let nj = problem.num_joints();
    // Time per pair of consecutive points, from the largest joint displacement (normalised by
    // the velocity limit where there is one).
    let mut pair: Vec<f64> = (0..m - 1)
        .map(|k| {
            (0..nj)
                .map(|j| {
                    let d = (points[k + 1][j] - points[k][j]).abs();
                    problem.limits.velocity.as_ref().map_or(d, |v| d / v[j])
                })
                .fold(0.0, f64::max)
        })
        .collect();
    let largest = pair.iter().copied().fold(0.0, f64::max).max(1.0);
    for p in &mut pair {
        *p = p.max(0.05 * largest);
    }
    // The first pair spans segments 0 (to the virtual knot) and 1, the last one segments n-3 and n-2.
    let mut chord = Vec::with_capacity(m + 1);
    if m == 2 {
        chord.extend([0.25 * pair[0], 0.5 * pair[0], 0.25 * pair[0]]);
    } else {
        chord.extend([pair[0] / 3.0, 2.0 * pair[0] / 3.0]);
        chord.extend(&pair[1..m - 2]);
        chord.extend([2.0 * pair[m - 2] / 3.0, pair[m - 2] / 3.0]);
    }
    let mut shapes = vec![("chord".to_string(), chord.clone())];
    let starts = settings.starts_for(m);
    if starts > 1 {
        shapes.push(("uniform".to_string(), vec![1.0; m + 1]));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    for k in 2..starts {
        let shape = chord
            .iter()
            .map(|h| h * rng.random_range(-1.0f64..1.0).exp())
            .collect();
        shapes.push((format!("random {}", k - 1), shape));
    }
    shapes
}

/// A start scaled to feasibility, and what could not be made feasible by scaling.
struct Start {
    h: Vec<f64>,
    note: Option<String>,
}

/// Slows the interval shape down uniformly (and lifts intervals to `min_interval`) until every
/// limit holds, with [`START_TORQUE_MARGIN`] on the part of the torque that scaling changes.
/// Where gravity alone breaks a torque limit along this shape's path, no scaling helps: the
/// start is returned as the other limits scale it, with a note. `None` when the shape cannot
/// be evaluated at all.
fn scale_to_feasible(problem: &Problem, shape: &[f64]) -> Option<Start> {
    let h_min = problem.min_interval;
    let mut h: Vec<f64> = shape.iter().map(|v| v.max(h_min)).collect();
    for _ in 0..50 {
        let (c, note) = required_scale(problem, &h)?;
        let lifted = h.iter().any(|&v| v < h_min);
        if c <= 1.0 && !lifted {
            return Some(Start { h, note });
        }
        let factor = c.max(1.0);
        for v in &mut h {
            *v = (*v * factor).max(h_min);
        }
        if !h.iter().all(|v| v.is_finite()) {
            return None;
        }
    }
    let note = required_scale(problem, &h).and_then(|(_, note)| note);
    Some(Start { h, note })
}

/// The smallest uniform time-scale factor that makes intervals `h` feasible (may be below 1),
/// ignoring the torque samples where gravity alone breaks the limit (named in the note).
fn required_scale(problem: &Problem, h: &[f64]) -> Option<(f64, Option<String>)> {
    let traj = Splines::new(&problem.points, h).ok()?;
    let lim = &problem.limits;
    let nj = problem.num_joints();
    let mut c = 0.0_f64;
    for i in 0..traj.num_segments() {
        for j in 0..nj {
            let p = traj.joint(j).segment_peaks(i);
            if let Some(v) = &lim.velocity {
                c = c.max(p.velocity / v[j]);
            }
            if let Some(a) = &lim.acceleration {
                c = c.max((p.acceleration / a[j]).sqrt());
            }
            if let Some(jl) = &lim.jerk {
                c = c.max((p.jerk / jl[j]).cbrt());
            }
        }
    }
    let mut note = None;
    if let Some(tl) = &lim.torque {
        // τ(c) = D/c² + G at a fixed fraction, with D = τ(1) - G: need |D x + G| <= τ' (x = 1/c²).
        let mut x_max = f64::INFINITY;
        let arm = &problem.arm;
        let zero = vec![0.0; nj];
        let mut tau = vec![0.0; nj];
        let mut grav = vec![0.0; nj];
        let mut worst: Option<(f64, usize, usize, f64)> = None;
        for i in 0..traj.num_segments() {
            for k in 0..=START_SAMPLES_PER_SEGMENT {
                let s = k as f64 / START_SAMPLES_PER_SEGMENT as f64;
                let st = traj.state(i, s);
                arm.inverse_dynamics(&st.q, &st.qd, &st.qdd, &mut tau);
                arm.inverse_dynamics(&st.q, &zero, &zero, &mut grav);
                for j in 0..nj {
                    let (d, g) = (tau[j] - grav[j], grav[j]);
                    if !(d.is_finite() && g.is_finite()) {
                        return None;
                    }
                    if g.abs() >= tl[j] {
                        // Slowing down leaves gravity: this sample cannot be fixed by scaling.
                        if worst.is_none_or(|w| g.abs() / tl[j] > w.0) {
                            worst = Some((g.abs() / tl[j], j, i, traj.time_of(i, s)));
                        }
                        continue;
                    }
                    // The margin, where gravity leaves room for it; else halfway from gravity
                    // to the limit (a margin that blames a feasible path is no margin).
                    let limit = (tl[j] * (1.0 - START_TORQUE_MARGIN)).max(0.5 * (g.abs() + tl[j]));
                    if d > 0.0 {
                        x_max = x_max.min((limit - g) / d);
                    } else if d < 0.0 {
                        x_max = x_max.min((limit + g) / -d);
                    }
                }
            }
        }
        if x_max.is_finite() && x_max > 0.0 {
            c = c.max(1.0 / x_max.sqrt());
        }
        if let Some((ratio, j, i, t)) = worst {
            note = Some(format!(
                "{}: along a start's path the gravity torque alone reaches {} % of the limit {} N m (segment {}, t = {} s of that start): no slower timing of that path holds it, so the start began infeasible",
                problem.arm.joints[j].name,
                format::digits(100.0 * ratio, 5),
                format::num(tl[j]),
                i + 1,
                format::time(t)
            ));
        }
    }
    // Guard against a shape already at rest everywhere (all points equal).
    let c = if c > 0.0 && c.is_finite() {
        c * (1.0 + LIMIT_REL_TOL)
    } else {
        1.0
    };
    Some((c, note))
}
