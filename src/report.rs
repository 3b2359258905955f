//! What people and CI read about a plan and a run: a table for the terminal and one JSON
//! object.
//!
//! JSON is SI throughout (rad, s, N m), full precision, `null` for a figure that is not finite
//! (its check then fails and says so). Text uses the one number formatter ([`crate::format`](mod@crate::format)).
//! Every field is deterministic for a given scenario except `solve_time_s`,
//! `torque_bound.wall_time_s` and the
//! simulation's `wall_time_s` and `real_time_factor`, the measured wall times.

use std::fmt::Write as _;

use serde::Serialize;

use crate::format;
use crate::limits::{Limits, PerQuantity, Quantity};
use crate::plan::sqp::KktResiduals;
use crate::plan::{Peak, Plan, PlanStatus, StartReport, Violation};
use crate::run::Run;
use crate::tolerance::ACTIVE_REL_TOL;
use crate::trajectory::{Jump, Origin};

/// The JSON report of one plan.
#[derive(Serialize)]
pub struct PlanReport<'a> {
    /// Scenario name.
    pub scenario: &'a str,
    /// `converged`, `infeasible`, `max_iterations` or `fixed`.
    pub status: &'static str,
    /// Whether the plan is usable (converged or fixed, no violation).
    pub passed: bool,
    /// The joints' names, base first: what `joint` (1-based) indices count.
    pub joints: Vec<&'a str>,
    /// What loading the scenario decided that a user should know (joints locked or ignored,
    /// meshes not found, URDF dynamics applied).
    pub notes: &'a [String],
    /// A URDF arm's moving joints off the chain, locked: name, position, where (`base`, or
    /// `{"body": k}`: folded into chain joint k's body, 0-based), whether past the tip, the mass
    /// behind each (kg) and whether it is in the dynamics.
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    pub locked: &'a [crate::model::urdf::LockedJoint],
    /// T (s); absent without a plan (infeasible, not converged).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub total_time: Option<f64>,
    /// Intervals (s); without a plan, where the planner stopped.
    pub intervals: &'a [f64],
    /// Knot times (s).
    pub knot_times: Vec<f64>,
    /// Per joint, the knot positions (rad), virtual ones filled.
    pub knots: Vec<Vec<f64>>,
    /// Per joint, the knot accelerations (rad/s²).
    pub knot_accelerations: Vec<Vec<f64>>,
    /// Indices of the virtual knots.
    pub virtual_knots: Vec<usize>,
    /// Per-joint maxima (`null` where not finite); absent without a plan.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max: Option<PerQuantity<Vec<f64>>>,
    /// Where each maximum is (segment, time); absent without a plan.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_at: Option<&'a PerQuantity<Vec<Peak>>>,
    /// The limits planned and verified against (SI; torque less the headroom), `null` where
    /// unlimited.
    pub limits: &'a Limits,
    /// The limits as the user gave them (differ from `limits` by the torque headroom).
    pub user_limits: &'a Limits,
    /// Fraction of every torque limit kept for the feedback.
    pub torque_headroom: f64,
    /// Per quantity, the joints (1-based) whose maximum is at its planned limit; absent
    /// without a plan.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub active: Option<Active>,
    /// Limits broken beyond tolerance (or not finite); empty without a plan.
    pub violations: &'a [Violation],
    /// Where the trajectory came from (`planned`, or the file it was read from).
    pub trajectory: &'a Origin,
    /// Velocity (order 1) and acceleration (order 2) jumps of the interpolation at knots: the
    /// next derivative is unbounded there.
    pub jumps: &'a [Jump],
    /// Why a plan is infeasible or unfinished.
    pub diagnosis: Option<&'a str>,
    /// SQP iterations of the chosen start.
    pub iterations: usize,
    /// KKT residuals of the chosen start.
    pub kkt: Option<KktResiduals>,
    /// Index (0-based) of the chosen start.
    pub chosen_start: Option<usize>,
    /// Every start.
    pub starts: &'a [StartReport],
    /// Smallest interval allowed (s).
    pub min_interval: f64,
    /// Per joint with position limits: the plan's exact smallest and largest position
    /// against them (absent when no joint has position limits).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub position: Vec<Option<PositionReport>>,
    /// Proven bounds on each joint's max |torque| (`upper`, `lower`, `spans`, `closed`,
    /// `wall_time_s`), where every torque maximum is finite.
    pub torque_bound: Option<&'a crate::certify::TorqueBound>,
    /// Wall time of planning (s): the one field that differs between identical runs.
    pub solve_time_s: f64,
}

/// One joint's position range against its limits (rad or m).
#[derive(Serialize)]
pub struct PositionReport {
    /// Smallest position and where.
    pub min: Peak,
    /// Largest position and where.
    pub max: Peak,
    /// The limits [lower, upper].
    pub limits: [f64; 2],
    /// Which limits the plan reaches (within the active tolerance of the range).
    pub active: Vec<&'static str>,
}

/// The position report of one joint, if it has limits.
fn position_report(limits: Option<[f64; 2]>, range: Option<[Peak; 2]>) -> Option<PositionReport> {
    let ([lo, hi], [min, max]) = (limits?, range?);
    let near = |gap: f64| gap <= ACTIVE_REL_TOL * (hi - lo);
    let mut active = Vec::new();
    if near(min.value - lo) {
        active.push("lower");
    }
    if near(hi - max.value) {
        active.push("upper");
    }
    Some(PositionReport {
        min,
        max,
        limits: [lo, hi],
        active,
    })
}

/// Joints (1-based) at their limit, per quantity, and intervals at `min_interval`.
#[derive(Serialize, Default)]
pub struct Active {
    /// Per quantity.
    #[serde(flatten)]
    pub joints: PerQuantity<Vec<usize>>,
    /// Intervals (1-based) at `min_interval`.
    pub min_interval: Vec<usize>,
}

/// Whether `peak` is at its `limit` (within [`ACTIVE_REL_TOL`]).
pub fn is_active(peak: f64, limit: f64) -> bool {
    peak >= limit * (1.0 - ACTIVE_REL_TOL)
}

/// Plans with more intervals than this print their count and the shortest instead of every one.
const MAX_INTERVALS_SHOWN: usize = 32;

/// Builds the JSON report; `notes` and `locked` are the scenario's. Without a plan (infeasible, not
/// converged) the figures of the timing the planner stopped at are left out: no T, maxima,
/// active limits or violations, only the diagnosis.
pub fn plan_report<'a>(
    name: &'a str,
    plan: &'a Plan,
    notes: &'a [String],
    locked: &'a [crate::model::urdf::LockedJoint],
) -> PlanReport<'a> {
    let traj = &plan.trajectory;
    let problem = &plan.problem;
    let nj = problem.num_joints();
    let n = traj.knot_times().len();
    let v = &plan.verification;
    let joints = PerQuantity::from_fn(|q| match &problem.limits[q] {
        Some(limit) => (0..nj)
            .filter(|&j| is_active(v.max[q][j].value, limit[j]))
            .map(|j| j + 1)
            .collect(),
        None => Vec::new(),
    });
    let h_min = problem.min_interval;
    let min_interval = (0..plan.intervals.len())
        .filter(|&i| plan.intervals[i] <= h_min * (1.0 + ACTIVE_REL_TOL))
        .map(|i| i + 1)
        .collect();
    let planned = plan.status.usable();
    PlanReport {
        scenario: name,
        status: plan.status.name(),
        passed: plan.passed(),
        joints: problem.arm.joints.iter().map(|j| j.name.as_str()).collect(),
        notes,
        locked,
        total_time: planned.then(|| plan.total_time()),
        intervals: &plan.intervals,
        knot_times: traj.knot_times().to_vec(),
        knots: (0..nj).map(|j| traj.knot_positions(j)).collect(),
        knot_accelerations: (0..nj).map(|j| traj.knot_accelerations(j)).collect(),
        virtual_knots: (0..n).filter(|&k| traj.is_virtual_knot(k)).collect(),
        max: planned.then(|| {
            v.max
                .map(|_, peaks| peaks.iter().map(|p| p.value).collect())
        }),
        max_at: planned.then_some(&v.max),
        limits: &problem.limits,
        user_limits: &problem.user_limits,
        torque_headroom: problem.torque_headroom,
        active: planned.then_some(Active {
            joints,
            min_interval,
        }),
        violations: if planned { &v.violations } else { &[] },
        trajectory: plan.trajectory.origin(),
        jumps: &v.jumps,
        diagnosis: plan.diagnosis.as_deref(),
        iterations: plan.iterations,
        kkt: plan.kkt,
        chosen_start: plan.chosen_start,
        starts: &plan.starts,
        min_interval: h_min,
        position: if planned {
            problem
                .position
                .iter()
                .zip(&v.position)
                .map(|(l, r)| position_report(*l, *r))
                .collect()
        } else {
            Vec::new()
        },
        torque_bound: planned.then_some(v.torque_bound.as_ref()).flatten(),
        solve_time_s: plan.solve_time.as_secs_f64(),
    }
}

/// The human-readable report: summary line, intervals, a table of maxima against the planned
/// limits with the active ones marked `*` (and the user's limit where the headroom lowers
/// it), violations, diagnosis (first, when there is no plan).
pub fn plan_text(name: &str, plan: &Plan) -> String {
    let mut out = String::new();
    let ms = plan.solve_time.as_secs_f64() * 1e3;
    let verdict = if plan.passed() { "ok" } else { "FAILED" };
    let _ = write!(out, "{}: {} ({})", name, plan.status.name(), verdict);
    if plan.status.usable() {
        let _ = write!(out, ", T = {} s", format::num(plan.total_time()));
    }
    match (plan.status, plan.trajectory.origin()) {
        (
            PlanStatus::Given,
            Origin::File {
                path,
                format,
                points,
                lead_in,
            },
        ) => {
            let _ = writeln!(
                out,
                " ({points} points of {format} {path}{}, read and validated in {ms:.1} ms)",
                if *lead_in {
                    ", from rest before its first point"
                } else {
                    ""
                }
            );
            let kinds = plan.trajectory.interpolations();
            let mut counts: Vec<(&str, usize)> = Vec::new();
            for k in kinds {
                match counts.iter_mut().find(|(n, _)| *n == k.name()) {
                    Some((_, c)) => *c += 1,
                    None => counts.push((k.name(), 1)),
                }
            }
            let counts: Vec<String> = counts.iter().map(|(n, c)| format!("{c} {n}")).collect();
            let _ = writeln!(
                out,
                "  interpolated as ros2_control does: {} segments ({})",
                kinds.len(),
                counts.join(", ")
            );
        }
        (PlanStatus::Fixed, _) => {
            let _ = writeln!(out, " (given intervals, validated in {ms:.1} ms)");
        }
        _ => {
            let start = plan.chosen_start.map_or(String::new(), |i| {
                format!(
                    "best of {} starts: \"{}\", ",
                    plan.starts.len(),
                    plan.starts[i].shape
                )
            });
            let _ = writeln!(
                out,
                " ({start}{} SQP iterations, {ms:.1} ms)",
                plan.iterations
            );
        }
    }
    if let Some(b) = plan
        .verification
        .torque_bound
        .as_ref()
        .filter(|_| plan.status.usable())
    {
        let _ = writeln!(
            out,
            "  torque bounds proven by interval bisection in {:.1} ms ({} spans){}",
            b.wall_time_s * 1e3,
            b.spans,
            if b.closed {
                ", each within 1e-6 of the largest torque found"
            } else {
                ", not all tightened to 1e-6 within the budget"
            }
        );
    }
    // Without a plan, why comes first; what follows is where the planner stopped.
    let unplanned = matches!(
        plan.status,
        PlanStatus::Infeasible | PlanStatus::MaxIterations
    );
    if unplanned {
        if let Some(d) = &plan.diagnosis {
            let _ = writeln!(out, "  diagnosis: {d}");
        }
        let _ = writeln!(
            out,
            "  not a plan: the timing below is where the planner stopped"
        );
    }
    if plan.intervals.len() <= MAX_INTERVALS_SHOWN {
        let h: Vec<String> = plan.intervals.iter().map(|h| format::num(*h)).collect();
        let _ = writeln!(out, "  intervals [s]: {}", h.join(" "));
    } else {
        let (shortest, i) = plan.verification.shortest_interval;
        let _ = writeln!(
            out,
            "  intervals: {} (shortest {} s, interval {})",
            plan.intervals.len(),
            format::num(shortest),
            i + 1
        );
    }
    if let Some(k) = plan.kkt {
        let _ = writeln!(
            out,
            "  KKT residuals: stationarity {}, feasibility {}, complementarity {}",
            format::short(k.stationarity),
            format::short(k.feasibility),
            format::short(k.complementarity)
        );
    }
    let problem = &plan.problem;
    let headroom = problem.torque_headroom > 0.0;
    if headroom {
        let _ = writeln!(
            out,
            "  torque planned against its limit less {} % headroom (user's limit in brackets)",
            format::num(100.0 * problem.torque_headroom)
        );
    }
    let names: Vec<&str> = problem.arm.joints.iter().map(|j| j.name.as_str()).collect();
    let w = names.iter().map(|n| n.len()).max().unwrap_or(0).max(5) + 1;
    let _ = writeln!(
        out,
        "  {:<w$}{:<14}{:>16}  {:>22}  {:<8}where",
        "joint", "quantity", "max |value|", "limit", "unit"
    );
    for (j, (l, r)) in problem
        .position
        .iter()
        .zip(&plan.verification.position)
        .enumerate()
    {
        let Some(pr) = position_report(*l, *r) else {
            continue;
        };
        for (name, peak, limit, side) in [
            ("position min", pr.min, pr.limits[0], "lower"),
            ("position max", pr.max, pr.limits[1], "upper"),
        ] {
            let mark = if pr.active.contains(&side) { "*" } else { " " };
            let _ = writeln!(
                out,
                "  {:<w$}{:<14}{:>15}{mark}  {:>22}  {:<8}segment {}, t = {} s",
                names[j],
                name,
                format::num(peak.value),
                format::num(limit),
                if problem.arm.is_prismatic(j) {
                    "m"
                } else {
                    "rad"
                },
                peak.segment + 1,
                format::time(peak.time)
            );
        }
    }
    for quantity in Quantity::ALL {
        for (j, p) in plan.verification.max[quantity].iter().enumerate() {
            let (lim, mark) = match problem.limit(quantity, j) {
                Some(l) => {
                    let shown = match problem.user_limit_if_different(quantity, j) {
                        Some(u) => format!("{} [{}]", format::num(l), format::num(u)),
                        None => format::num(l),
                    };
                    (shown, if is_active(p.value, l) { "*" } else { " " })
                }
                None => ("-".to_string(), " "),
            };
            let _ = writeln!(
                out,
                "  {:<w$}{:<14}{:>15}{mark}  {:>22}  {:<8}segment {}, t = {} s",
                names[j],
                quantity.name(),
                format::num(p.value),
                lim,
                quantity.unit_for(problem.arm.is_prismatic(j)),
                p.segment + 1,
                format::time(p.time)
            );
        }
    }
    let _ = writeln!(out, "  (* at its limit)");
    if plan.verification.violations.is_empty() {
        let _ = writeln!(out, "  violations: none");
    } else {
        let _ = writeln!(out, "  violations:");
        for v in &plan.verification.violations {
            let _ = writeln!(out, "    {}", v.message);
        }
    }
    if let Some(d) = plan.diagnosis.as_ref().filter(|_| !unplanned) {
        let _ = writeln!(out, "  diagnosis: {d}");
    }
    out
}

/// The JSON report of a run: the plan report extended with `sim`, `checks`, `plan_passed`,
/// `passed` (every check), `expected`, `unmatched_expectations` and `as_expected`.
/// Deterministic except `solve_time_s`, `sim.wall_time_s` and `sim.real_time_factor`.
pub fn run_report(run: &Run) -> serde_json::Value {
    let report = plan_report(
        &run.scenario.name,
        &run.plan,
        &run.scenario.notes,
        &run.scenario.locked,
    );
    let mut v = serde_json::to_value(report).unwrap_or(serde_json::Value::Null);
    let Some(obj) = v.as_object_mut() else {
        return v;
    };
    let mut put = |key: &str, value: serde_json::Result<serde_json::Value>| {
        obj.insert(key.into(), value.unwrap_or(serde_json::Value::Null));
    };
    put(
        "plan_passed",
        Ok(serde_json::Value::Bool(run.plan.passed())),
    );
    put(
        "sim",
        serde_json::to_value(run.sim.as_ref().map(|s| &s.summary)),
    );
    put("not_simulated", serde_json::to_value(&run.not_simulated));
    put("checks", serde_json::to_value(&run.verdict.checks));
    put("passed", Ok(serde_json::Value::Bool(run.verdict.passed)));
    put("expected", serde_json::to_value(run.verdict.expected));
    put(
        "unmatched_expectations",
        serde_json::to_value(&run.verdict.unmatched_expectations),
    );
    put(
        "as_expected",
        Ok(serde_json::Value::Bool(run.verdict.as_expected)),
    );
    if let Some(study) = &run.study {
        put(
            "montecarlo",
            Ok(crate::montecarlo::report::section(
                study,
                study_context(run),
            )),
        );
    }
    v
}

/// What a study's section says of its scenario.
pub fn study_context(run: &Run) -> crate::montecarlo::report::Context {
    let sc = &run.scenario;
    crate::montecarlo::report::Context {
        scenario: sc.path.display().to_string(),
        source_hash: format!("{:016x}", crate::partition::stable_hash(&sc.source)),
        joints: sc.arm.joint_names(),
        units: sc
            .arm
            .position_units()
            .into_iter()
            .map(String::from)
            .collect(),
        expect: sc.checks.expect,
        expect_failures: sc
            .checks
            .expect_failures
            .iter()
            .map(|s| s.to_string())
            .collect(),
        max_tracking_error: sc.checks.max_tracking_error,
        replay: replay_command(&sc.path),
    }
}

/// The command that replays a sample of the study in `path`, the index after it.
pub fn replay_command(path: &std::path::Path) -> String {
    let shown = path.display().to_string();
    let quoted = if shown
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || "/._-+".contains(c))
    {
        shown
    } else {
        format!("'{}'", shown.replace('\'', "'\\''"))
    };
    format!("armcheck run {quoted} --sample")
}

/// The human-readable report of a run: the plan's, then the simulation and every check.
pub fn run_text(run: &Run) -> String {
    let mut out = plan_text(&run.scenario.name, &run.plan);
    if let Some(s) = &run.sim {
        let s = &s.summary;
        let _ = writeln!(
            out,
            "  simulation: {} s at {} Hz, {}, {} and {} substeps extrapolated, {:.0}x real time",
            format::num(s.duration),
            format::num(s.control_rate),
            s.substeps,
            2 * s.substeps,
            3 * s.substeps,
            s.real_time_factor
        );
        let fmt = |v: &[f64]| {
            v.iter()
                .map(|x| format::short(*x))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let names: Vec<&str> = run
            .plan
            .problem
            .arm
            .joints
            .iter()
            .map(|j| j.name.as_str())
            .collect();
        let _ = writeln!(out, "    joints:                     {}", names.join(" "));
        let rows = [
            ("max |tracking error| [rad]", &s.max_tracking_error),
            ("integration error    [rad]", &s.integration_error),
            ("rms tracking error   [rad]", &s.rms_tracking_error),
            ("final error          [rad]", &s.final_error),
            ("max |applied torque| [N m]", &s.max_abs_torque),
        ];
        for (label, values) in rows {
            let _ = writeln!(out, "    {label}: {}", fmt(values));
        }
    }
    if let Some(study) = &run.study {
        let units = run.scenario.arm.position_units();
        out.push_str(&crate::montecarlo::study::text(
            &study.settings,
            &study.summary,
            &units,
            study
                .partition
                .filter(|_| study.is_shard())
                .map(|p| p.to_string())
                .as_deref(),
            &replay_command(&run.scenario.path),
        ));
        if let Some(why) = &study.why_none {
            let _ = writeln!(out, "    no sample ran: {why}");
        }
        if study.is_shard() {
            let _ = writeln!(
                out,
                "    this is one shard: its checks are made by `armcheck merge` of every shard's JSON report"
            );
        }
    }
    out.push_str(&verdict_text(&run.verdict));
    out
}

/// The checks, expected failures that matched none, and the verdict, for people (a run's text
/// ends with it, and so does a merged study's).
pub fn verdict_text(v: &crate::check::Verdict) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "  checks:");
    for c in &v.checks {
        let _ = writeln!(
            out,
            "    [{}] {}",
            if c.passed { "ok" } else { "FAIL" },
            c.message
        );
    }
    for name in &v.unmatched_expectations {
        let _ = writeln!(out, "  expected failure `{name}` matched no failed check");
    }
    let _ = writeln!(
        out,
        "  verdict: {} (expected {}){}",
        if v.passed { "pass" } else { "fail" },
        v.expected.name(),
        if v.as_expected {
            ""
        } else {
            ": NOT AS EXPECTED"
        }
    );
    out
}
