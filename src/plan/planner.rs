//! The planner: minimum-time intervals for a scenario, from feasible starts, by SQP with
//! adaptive torque sampling, re-checked independently.
//!
//! 1. Endpoint check: the arm is at rest at both ends, so the torque there is the gravity
//!    torque whatever the timing; above its limit the problem is infeasible (diagnosed).
//! 2. Starts: interval shapes (chord-proportional, uniform, seeded random perturbations), each
//!    slowed down by uniform time scaling until feasible: v ~ 1/c, a ~ 1/c², jerk ~ 1/c³ exactly,
//!    and τ = (τ - G)/c² + G at every sample point, so the factor is computed, not searched.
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

use std::time::{Duration, Instant};

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::plan::problem::{Sample, TimingProblem, TrackedPeak};
use crate::plan::sqp::{self, KktResiduals, SqpSettings, SqpStatus};
use crate::plan::trajectory::Trajectory;
use crate::plan::verify::{self, Verification, torque_peaks};
use crate::scenario::Scenario;
use crate::tolerance::{
    KKT_TOL, LIMIT_REL_TOL, PLAN_FEASIBILITY_TOL, START_SAMPLES_PER_SEGMENT, START_TORQUE_MARGIN,
};

/// Refinement rounds of the torque sample points before the planner gives up.
const MAX_REFINEMENT_ROUNDS: usize = 10;

/// How planning ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    /// A verified local minimum of T (KKT residuals reported).
    Converged,
    /// No feasible plan was found; the diagnosis says why and where.
    Infeasible,
    /// The SQP hit its iteration limit (or stalled) on every start.
    MaxIterations,
    /// The scenario fixes the intervals: the plan was validated, not optimised.
    Fixed,
}

impl PlanStatus {
    /// The JSON name.
    pub fn name(self) -> &'static str {
        match self {
            PlanStatus::Converged => "converged",
            PlanStatus::Infeasible => "infeasible",
            PlanStatus::MaxIterations => "max_iterations",
            PlanStatus::Fixed => "fixed",
        }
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
    /// How planning ended.
    pub status: PlanStatus,
    /// The intervals (s).
    pub intervals: Vec<f64>,
    /// The trajectory they give.
    pub trajectory: Trajectory<f64>,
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
        matches!(self.status, PlanStatus::Converged | PlanStatus::Fixed)
            && self.verification.violations.is_empty()
    }
}

/// Plans (or, with fixed intervals, validates) `scenario`. With a torque headroom, the plan is
/// made and verified against the reduced torque limits.
pub fn plan(scenario: &Scenario) -> Plan {
    let clock = Instant::now();
    let reduced;
    let scenario = if scenario.plan.torque_headroom > 0.0 {
        let mut s = scenario.clone();
        let keep = 1.0 - scenario.plan.torque_headroom;
        if let Some(t) = &mut s.limits.torque {
            t.iter_mut().for_each(|v| *v *= keep);
        }
        reduced = s;
        &reduced
    } else {
        scenario
    };
    let mut plan = match &scenario.plan.intervals {
        Some(h) => finished(
            scenario,
            PlanStatus::Fixed,
            h.clone(),
            None,
            0,
            None,
            vec![],
            None,
        ),
        None => optimise(scenario),
    };
    plan.solve_time = clock.elapsed();
    plan
}

#[allow(clippy::too_many_arguments)]
fn finished(
    scenario: &Scenario,
    status: PlanStatus,
    intervals: Vec<f64>,
    kkt: Option<KktResiduals>,
    iterations: usize,
    chosen_start: Option<usize>,
    starts: Vec<StartReport>,
    diagnosis: Option<String>,
) -> Plan {
    let trajectory =
        Trajectory::new(&scenario.points, &intervals).expect("validated intervals are positive");
    let verification = verify::verify(scenario, &trajectory);
    Plan {
        status,
        intervals,
        trajectory,
        verification,
        kkt,
        iterations,
        chosen_start,
        starts,
        diagnosis,
        solve_time: Duration::ZERO,
    }
}

fn optimise(scenario: &Scenario) -> Plan {
    let shapes = start_shapes(scenario);
    let infeasible = |starts, reason| {
        let h: Vec<f64> = shapes[0].1.clone();
        finished(
            scenario,
            PlanStatus::Infeasible,
            h,
            None,
            0,
            None,
            starts,
            Some(reason),
        )
    };
    if let Some(reason) = endpoint_gravity_check(scenario) {
        return infeasible(vec![], reason);
    }
    // Explore every start at a loose tolerance.
    let mut runs = Vec::new();
    let mut blocked = None;
    for (name, shape) in &shapes {
        let mut run = Run::new(scenario, name);
        match scale_to_feasible(scenario, shape) {
            Ok(h0) => {
                run.report.initial_total_time = Some(h0.iter().sum());
                run.x = Some(h0);
                run.solve(scenario, &explore_settings(scenario));
                run.report.explored_total_time = run.report.total_time;
            }
            Err(reason) => blocked = Some(reason),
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
        key(&runs[a])
            .partial_cmp(&key(&runs[b]))
            .expect("finite times")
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
        runs[i].polish(scenario);
        let time = |k: usize| runs[k].report.total_time.unwrap_or(f64::INFINITY);
        if runs[i].report.status == Some(SqpStatus::Converged)
            && chosen.is_none_or(|c| time(i) < time(c))
        {
            chosen = Some(i);
        }
    }
    let tried = chosen.or(order.first().copied());
    let starts: Vec<StartReport> = runs.iter().map(|r| r.report.clone()).collect();
    let Some(i) = tried else {
        return infeasible(
            starts,
            blocked.unwrap_or_else(|| "no start could be built".into()),
        );
    };
    let s = &starts[i];
    let status = match s.status {
        Some(SqpStatus::Converged) => PlanStatus::Converged,
        Some(SqpStatus::Infeasible) => PlanStatus::Infeasible,
        _ => PlanStatus::MaxIterations,
    };
    let h = s.intervals.clone().expect("a polished start has intervals");
    let (kkt, it) = (s.kkt, s.iterations);
    let mut plan = finished(scenario, status, h, kkt, it, Some(i), starts, None);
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
        (status, worst) => {
            let what = match status {
                PlanStatus::Infeasible => "the optimiser found no feasible timing",
                _ => "the optimiser stopped before converging (iteration limit or no progress)",
            };
            Some(match worst {
                Some(w) => format!("{what}; at its last point: {w}"),
                None => what.to_string(),
            })
        }
    };
    plan
}

/// SQP settings of the exploration of a start: loose, to tell the starts apart cheaply.
fn explore_settings(scenario: &Scenario) -> SqpSettings {
    SqpSettings {
        max_iterations: scenario.plan.max_iterations,
        feasibility_tol: EXPLORE_TOL,
        kkt_tol: EXPLORE_TOL,
        qp_tol: EXPLORE_QP_TOL,
        // Loose subproblems need no refined linear solves; polishing refines them.
        qp_refinement: false,
        step_floor: scenario.plan.min_interval,
        trace: scenario.plan.trace,
        ..SqpSettings::default()
    }
}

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
    hessian: Option<DMatrix<f64>>,
}

impl Run {
    fn new(scenario: &Scenario, shape: &str) -> Self {
        let k = scenario.plan.torque_samples;
        let mut samples = Vec::new();
        if scenario.limits.torque.is_some() {
            for segment in 0..=scenario.points.len() {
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
                polished: false,
                intervals: None,
            },
            x: None,
            samples,
            peaks: Vec::new(),
            hessian: None,
        }
    }

    /// One SQP solve with the current torque points, from the current point.
    fn solve(&mut self, scenario: &Scenario, settings: &SqpSettings) {
        let Some(x) = self.x.take() else { return };
        // Initial Lagrangian Hessian: the limited quantities scale like h^-p (p = 1..3), so at
        // a minimum-time point the Lagrangian's curvature in h_i is of order 1/h_i.
        let hessian = self.hessian.take().unwrap_or_else(|| {
            DMatrix::from_diagonal(&DVector::from_iterator(x.len(), x.iter().map(|h| 1.0 / h)))
        });
        let problem = TimingProblem::new(scenario, self.samples.clone(), self.peaks.clone());
        let result = sqp::solve(&problem, &x, Some(hessian), settings);
        let r = &mut self.report;
        r.rounds += 1;
        r.iterations += result.iterations;
        r.status = Some(result.status);
        r.kkt = Some(result.kkt);
        r.total_time = Some(result.objective);
        r.intervals = Some(result.x.clone());
        r.torque_samples = self.samples.len() + self.peaks.len();
        self.hessian = Some(result.hessian);
        self.x = Some(result.x);
    }

    /// Starts tracking every local torque maximum at the current point above `fraction` of its
    /// limit that is not tracked yet; returns whether there was any.
    fn track_peaks(&mut self, scenario: &Scenario, fraction: f64) -> bool {
        let (Some(limits), Some(x)) = (&scenario.limits.torque, &self.x) else {
            return false;
        };
        let traj = Trajectory::new(&scenario.points, x).expect("positive intervals");
        let w = PEAK_HALF_WIDTH;
        let mut added = false;
        for segment in 0..traj.num_segments() {
            for peak in torque_peaks(&scenario.arm, &traj, segment, REFINE_SAMPLES_PER_SEGMENT) {
                if peak.value <= limits[peak.joint] * fraction {
                    continue;
                }
                let sign =
                    verify::torque_at(&scenario.arm, &traj, segment, peak.s)[peak.joint].signum();
                let tracked = self.peaks.iter().any(|p| {
                    p.segment == segment
                        && p.joint == peak.joint
                        && p.sign == sign
                        && (p.bracket[0]..=p.bracket[1]).contains(&peak.s)
                });
                if !tracked {
                    let bracket = [(peak.s - w).max(0.0), (peak.s + w).min(1.0)];
                    self.peaks.push(TrackedPeak {
                        segment,
                        joint: peak.joint,
                        sign,
                        bracket,
                    });
                    added = true;
                }
            }
        }
        added
    }

    /// Full-tolerance SQP rounds; after each, local torque maxima over the limit become tracked
    /// peaks, until there are none.
    fn polish(&mut self, scenario: &Scenario) {
        self.report.polished = true;
        let settings = SqpSettings {
            max_iterations: scenario.plan.max_iterations,
            feasibility_tol: PLAN_FEASIBILITY_TOL,
            kkt_tol: KKT_TOL,
            step_floor: scenario.plan.min_interval,
            trace: scenario.plan.trace,
            ..SqpSettings::default()
        };
        for _ in 0..MAX_REFINEMENT_ROUNDS {
            self.solve(scenario, &settings);
            if self.report.status != Some(SqpStatus::Converged) {
                return;
            }
            let added = self.track_peaks(scenario, 1.0 + PLAN_FEASIBILITY_TOL);
            if !added {
                return;
            }
        }
        // Out of refinement rounds with the dense check still failing.
        self.report.status = Some(SqpStatus::MaxIterations);
    }
}

/// Torque grid per segment on which the refinement rounds look for local maxima (each one is
/// then refined); the final re-check uses [`crate::tolerance::DENSE_SAMPLES_PER_SEGMENT`].
const REFINE_SAMPLES_PER_SEGMENT: usize = 128;

/// Half-width of a tracked peak's bracket (fraction of a segment). Narrow, so that the bracket
/// holds one local maximum: a maximum that drifts out of it is picked up again by the next
/// round's dense scan.
const PEAK_HALF_WIDTH: f64 = 0.05;

/// The torque at the ends of the motion is the gravity torque (the arm is at rest there).
fn endpoint_gravity_check(scenario: &Scenario) -> Option<String> {
    let limits = scenario.limits.torque.as_ref()?;
    let ends = [
        (1, &scenario.points[0]),
        (scenario.points.len(), scenario.points.last()?),
    ];
    for (index, point) in ends {
        let g = scenario.arm.gravity_torque(point);
        for (j, (gj, lim)) in g.iter().zip(limits).enumerate() {
            if verify::exceeds(gj.abs(), *lim) {
                return Some(format!(
                    "joint {}: holding point {index} still takes a gravity torque of {:.4} N m, above its limit {lim} N m; no timing can start or end there",
                    j + 1,
                    gj.abs()
                ));
            }
        }
    }
    None
}

/// Interval shapes to start from: (name, shape), `scenario.plan.starts` of them.
fn start_shapes(scenario: &Scenario) -> Vec<(String, Vec<f64>)> {
    let points = &scenario.points;
    let m = points.len();
    let nj = scenario.num_joints();
    // Time per pair of consecutive points, from the largest joint displacement (normalised by
    // the velocity limit where there is one).
    let mut pair: Vec<f64> = (0..m - 1)
        .map(|k| {
            (0..nj)
                .map(|j| {
                    let d = (points[k + 1][j] - points[k][j]).abs();
                    scenario.limits.velocity.as_ref().map_or(d, |v| d / v[j])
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
    if scenario.plan.starts > 1 {
        shapes.push(("uniform".to_string(), vec![1.0; m + 1]));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(scenario.plan.seed);
    for k in 2..scenario.plan.starts {
        let shape = chord
            .iter()
            .map(|h| h * rng.random_range(-1.0f64..1.0).exp())
            .collect();
        shapes.push((format!("random {}", k - 1), shape));
    }
    shapes
}

/// Slows the interval shape down uniformly (and lifts intervals to `min_interval`) until every
/// limit holds, with [`START_TORQUE_MARGIN`] on the torque. Errors name the joint and place
/// where gravity alone breaks the torque limit along this shape's path.
fn scale_to_feasible(scenario: &Scenario, shape: &[f64]) -> Result<Vec<f64>, String> {
    let mut h = shape.to_vec();
    let h_min = scenario.plan.min_interval;
    for _ in 0..50 {
        let c = required_scale(scenario, &h)?;
        let lifted = h.iter().any(|&v| v < h_min);
        if c <= 1.0 && !lifted {
            return Ok(h);
        }
        let factor = c.max(1.0);
        for v in &mut h {
            *v = (*v * factor).max(h_min);
        }
    }
    Err("could not scale a start to feasibility".into())
}

/// The smallest uniform time-scale factor that makes intervals `h` feasible (may be below 1).
fn required_scale(scenario: &Scenario, h: &[f64]) -> Result<f64, String> {
    let traj = Trajectory::new(&scenario.points, h).map_err(|e| e.to_string())?;
    let lim = &scenario.limits;
    let nj = scenario.num_joints();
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
    if let Some(tl) = &lim.torque {
        // τ(c) = D/c² + G at a fixed fraction, with D = τ(1) - G: need |D x + G| <= τ' (x = 1/c²).
        let mut x_max = f64::INFINITY;
        let arm = &scenario.arm;
        let zero = vec![0.0; nj];
        let mut tau = vec![0.0; nj];
        let mut grav = vec![0.0; nj];
        for i in 0..traj.num_segments() {
            for k in 0..=START_SAMPLES_PER_SEGMENT {
                let s = k as f64 / START_SAMPLES_PER_SEGMENT as f64;
                let st = traj.state(i, s);
                arm.inverse_dynamics(&st.q, &st.qd, &st.qdd, &mut tau);
                arm.inverse_dynamics(&st.q, &zero, &zero, &mut grav);
                for j in 0..nj {
                    let limit = tl[j] * (1.0 - START_TORQUE_MARGIN);
                    let (d, g) = (tau[j] - grav[j], grav[j]);
                    if g.abs() > limit {
                        return Err(format!(
                            "joint {}: along this path the gravity torque alone reaches {:.4} N m, above {:.4} N m ({} % below its limit {} N m), on segment {} at t = {:.4} s of the unscaled start; slowing down cannot fix that",
                            j + 1,
                            g.abs(),
                            limit,
                            100.0 * START_TORQUE_MARGIN,
                            tl[j],
                            i + 1,
                            traj.time_of(i, s)
                        ));
                    }
                    if d > 0.0 {
                        x_max = x_max.min((limit - g) / d);
                    } else if d < 0.0 {
                        x_max = x_max.min((limit + g) / -d);
                    }
                }
            }
        }
        if x_max.is_finite() {
            c = c.max(1.0 / x_max.sqrt());
        }
    }
    // Guard against a shape already at rest everywhere (all points equal).
    Ok(if c > 0.0 {
        c * (1.0 + LIMIT_REL_TOL)
    } else {
        1.0
    })
}
