//! What people and CI read about a plan: a table for the terminal and one JSON object.
//!
//! JSON is SI throughout (rad, s, N m). Every field is deterministic for a given scenario except
//! `solve_time_s`, the measured wall time.

use std::fmt::Write as _;

use serde::Serialize;

use crate::plan::sqp::KktResiduals;
use crate::plan::verify::significant;
use crate::plan::{Peak, Plan, PlanStatus, Quantity, StartReport, Violation};
use crate::scenario::{Limits, Scenario};
use crate::tolerance::ACTIVE_REL_TOL;

/// Per-joint maxima in the JSON report (`null` where not computed).
#[derive(Serialize)]
pub struct Maxima {
    /// max |velocity| per joint (rad/s).
    pub velocity: Option<Vec<f64>>,
    /// max |acceleration| per joint (rad/s²).
    pub acceleration: Option<Vec<f64>>,
    /// max |jerk| per joint (rad/s³).
    pub jerk: Option<Vec<f64>>,
    /// max |torque| per joint (N m).
    pub torque: Option<Vec<f64>>,
}

/// The JSON report of one plan.
#[derive(Serialize)]
pub struct PlanReport<'a> {
    /// Scenario name.
    pub scenario: &'a str,
    /// `converged`, `infeasible`, `max_iterations` or `fixed`.
    pub status: &'static str,
    /// Whether the plan is usable (converged or fixed, no violation).
    pub passed: bool,
    /// T (s).
    pub total_time: f64,
    /// Intervals (s).
    pub intervals: &'a [f64],
    /// Knot times (s).
    pub knot_times: Vec<f64>,
    /// Per joint, the knot positions (rad), virtual ones filled.
    pub knots: Vec<Vec<f64>>,
    /// Per joint, the knot accelerations (rad/s²).
    pub knot_accelerations: Vec<Vec<f64>>,
    /// Indices of the virtual knots.
    pub virtual_knots: [usize; 2],
    /// Per-joint maxima.
    pub max: Maxima,
    /// Where each maximum is (segment, time).
    pub max_at: MaximaAt<'a>,
    /// The limits (SI), `null` where unlimited.
    pub limits: &'a Limits,
    /// Per quantity, the joints (1-based) whose maximum is at its limit.
    pub active: Active,
    /// Limits broken beyond tolerance.
    pub violations: &'a [Violation],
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
    /// Wall time of planning (s): the one field that differs between identical runs.
    pub solve_time_s: f64,
}

/// Where the maxima are.
#[derive(Serialize)]
pub struct MaximaAt<'a> {
    /// Velocity peaks.
    pub velocity: &'a [Peak],
    /// Acceleration peaks.
    pub acceleration: &'a [Peak],
    /// Jerk peaks.
    pub jerk: &'a [Peak],
    /// Torque peaks.
    pub torque: &'a [Peak],
}

/// Joints (1-based) at their limit, per quantity.
#[derive(Serialize, Default)]
pub struct Active {
    /// Velocity.
    pub velocity: Vec<usize>,
    /// Acceleration.
    pub acceleration: Vec<usize>,
    /// Jerk.
    pub jerk: Vec<usize>,
    /// Torque.
    pub torque: Vec<usize>,
    /// Intervals (1-based) at `min_interval`.
    pub min_interval: Vec<usize>,
}

/// Whether `peak` is at its `limit` (within [`ACTIVE_REL_TOL`]).
pub fn is_active(peak: f64, limit: f64) -> bool {
    peak >= limit * (1.0 - ACTIVE_REL_TOL)
}

/// A quantity, its per-joint peaks and its per-joint limits.
type QuantityRow<'a> = (Quantity, &'a [Peak], Option<&'a Vec<f64>>);

fn values(peaks: &[Peak]) -> Vec<f64> {
    peaks.iter().map(|p| p.value).collect()
}

fn rows<'a>(scenario: &'a Scenario, plan: &'a Plan) -> [QuantityRow<'a>; 4] {
    let v = &plan.verification;
    let l = &scenario.limits;
    [
        (Quantity::Velocity, &v.velocity, l.velocity.as_ref()),
        (
            Quantity::Acceleration,
            &v.acceleration,
            l.acceleration.as_ref(),
        ),
        (Quantity::Jerk, &v.jerk, l.jerk.as_ref()),
        (Quantity::Torque, &v.torque, l.torque.as_ref()),
    ]
}

/// Builds the JSON report.
pub fn plan_report<'a>(scenario: &'a Scenario, plan: &'a Plan) -> PlanReport<'a> {
    let traj = &plan.trajectory;
    let nj = scenario.num_joints();
    let n = traj.knot_times().len();
    let mut active = Active::default();
    for (quantity, peaks, limit) in rows(scenario, plan) {
        let Some(limit) = limit else { continue };
        let joints = (0..nj)
            .filter(|&j| is_active(peaks[j].value, limit[j]))
            .map(|j| j + 1)
            .collect();
        match quantity {
            Quantity::Velocity => active.velocity = joints,
            Quantity::Acceleration => active.acceleration = joints,
            Quantity::Jerk => active.jerk = joints,
            _ => active.torque = joints,
        }
    }
    let h_min = scenario.plan.min_interval;
    active.min_interval = (0..plan.intervals.len())
        .filter(|&i| plan.intervals[i] <= h_min * (1.0 + ACTIVE_REL_TOL))
        .map(|i| i + 1)
        .collect();
    let v = &plan.verification;
    PlanReport {
        scenario: &scenario.name,
        status: plan.status.name(),
        passed: plan.passed(),
        total_time: plan.total_time(),
        intervals: &plan.intervals,
        knot_times: traj.knot_times(),
        knots: (0..nj)
            .map(|j| traj.joint(j).knot_positions().to_vec())
            .collect(),
        knot_accelerations: (0..nj)
            .map(|j| traj.joint(j).knot_accelerations().to_vec())
            .collect(),
        virtual_knots: [1, n - 2],
        max: Maxima {
            velocity: Some(values(&v.velocity)),
            acceleration: Some(values(&v.acceleration)),
            jerk: Some(values(&v.jerk)),
            torque: Some(values(&v.torque)),
        },
        max_at: MaximaAt {
            velocity: &v.velocity,
            acceleration: &v.acceleration,
            jerk: &v.jerk,
            torque: &v.torque,
        },
        limits: &scenario.limits,
        active,
        violations: &v.violations,
        diagnosis: plan.diagnosis.as_deref(),
        iterations: plan.iterations,
        kkt: plan.kkt,
        chosen_start: plan.chosen_start,
        starts: &plan.starts,
        min_interval: h_min,
        solve_time_s: plan.solve_time.as_secs_f64(),
    }
}

/// The human-readable report: summary line, intervals, a table of maxima against limits with
/// the active ones marked `*`, violations, diagnosis.
pub fn plan_text(scenario: &Scenario, plan: &Plan) -> String {
    let mut out = String::new();
    let ms = plan.solve_time.as_secs_f64() * 1e3;
    let verdict = if plan.passed() { "ok" } else { "FAILED" };
    let _ = write!(
        out,
        "{}: {} ({}), T = {:.6} s",
        scenario.name,
        plan.status.name(),
        verdict,
        plan.total_time()
    );
    match plan.status {
        PlanStatus::Fixed => {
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
    let h: Vec<String> = plan.intervals.iter().map(|h| format!("{h:.6}")).collect();
    let _ = writeln!(out, "  intervals [s]: {}", h.join(" "));
    if let Some(k) = plan.kkt {
        let _ = writeln!(
            out,
            "  KKT residuals: stationarity {:.1e}, feasibility {:.1e}, complementarity {:.1e}",
            k.stationarity, k.feasibility, k.complementarity
        );
    }
    let _ = writeln!(
        out,
        "  {:<6}{:<14}{:>16}  {:>12}  {:<8}where",
        "joint", "quantity", "max |value|", "limit", "unit"
    );
    for (quantity, peaks, limit) in rows(scenario, plan) {
        for (j, p) in peaks.iter().enumerate() {
            let (lim, mark) = match limit {
                Some(l) if is_active(p.value, l[j]) => (significant(l[j]), "*"),
                Some(l) => (significant(l[j]), " "),
                None => ("-".to_string(), " "),
            };
            let _ = writeln!(
                out,
                "  {:<6}{:<14}{:>15}{mark}  {:>12}  {:<8}segment {}, t = {:.4} s",
                j + 1,
                quantity.name(),
                significant(p.value),
                lim,
                quantity.unit(),
                p.segment + 1,
                p.time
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
    if let Some(d) = &plan.diagnosis {
        let _ = writeln!(out, "  diagnosis: {d}");
    }
    out
}

/// The JSON report of a run: the plan report extended with `sim`, `checks`, `passed` (every
/// check), `expected` and `as_expected`. Deterministic except `solve_time_s`,
/// `sim.wall_time_s` and `sim.real_time_factor`.
pub fn run_report(run: &crate::run::Run) -> serde_json::Value {
    let mut v =
        serde_json::to_value(plan_report(&run.scenario, &run.plan)).expect("a report serialises");
    let obj = v.as_object_mut().expect("an object");
    obj.insert(
        "plan_passed".into(),
        serde_json::Value::Bool(run.plan.passed()),
    );
    obj.insert(
        "sim".into(),
        serde_json::to_value(run.sim.as_ref().map(|s| &s.summary)).expect("serialises"),
    );
    obj.insert(
        "checks".into(),
        serde_json::to_value(&run.verdict.checks).expect("serialises"),
    );
    obj.insert("passed".into(), serde_json::Value::Bool(run.verdict.passed));
    obj.insert(
        "expected".into(),
        serde_json::to_value(run.verdict.expected).expect("serialises"),
    );
    obj.insert(
        "as_expected".into(),
        serde_json::Value::Bool(run.verdict.as_expected),
    );
    v
}

/// The human-readable report of a run: the plan's, then the simulation and every check.
pub fn run_text(run: &crate::run::Run) -> String {
    let mut out = plan_text(&run.scenario, &run.plan);
    if let Some(s) = &run.sim {
        let s = &s.summary;
        let _ = writeln!(
            out,
            "  simulation: {:.3} s at {} Hz x {} substeps, {:.0}x real time",
            s.duration, s.control_rate, s.substeps, s.real_time_factor
        );
        let fmt = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.3e}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let rows = [
            ("max |tracking error| [rad]", &s.max_tracking_error),
            ("rms tracking error   [rad]", &s.rms_tracking_error),
            ("final error          [rad]", &s.final_error),
            ("max |applied torque| [N m]", &s.max_abs_torque),
        ];
        for (label, values) in rows {
            let _ = writeln!(out, "    {label}: {}", fmt(values));
        }
    }
    let _ = writeln!(out, "  checks:");
    for c in &run.verdict.checks {
        let _ = writeln!(
            out,
            "    [{}] {}",
            if c.passed { "ok" } else { "FAIL" },
            c.message
        );
    }
    let v = &run.verdict;
    let _ = writeln!(
        out,
        "  verdict: {} (expected {}){}",
        if v.passed { "pass" } else { "fail" },
        match v.expected {
            crate::simulate::Expectation::Pass => "pass",
            crate::simulate::Expectation::Fail => "fail",
        },
        if v.as_expected {
            ""
        } else {
            ": NOT AS EXPECTED"
        }
    );
    out
}
