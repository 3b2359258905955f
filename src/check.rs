//! Checks of a run and its verdict.
//!
//! Every check is typed data: its [`CheckKind`], joint, value, limit and unit, whether it
//! passed and a sentence naming the joint, quantity and time ("joint 1: tracking error 3.1e-2
//! rad > 1e-3 rad at t = 1.42 s"). One tolerance policy holds for all of them: a value passes
//! only when it is finite and within its limit (plan limits with [`LIMIT_REL_TOL`], measured
//! figures exactly), so nothing that could not be computed ever passes. Every plan limit of
//! every joint is its own check.
//!
//! A run passes when every check passes; a scenario passes `armcheck check` when that verdict
//! is the one it declares (`[checks] expect`, and the failures it lists in `expect_failures`,
//! parsed at load into [`CheckSelector`]s).

use std::fmt;

use serde::{Deserialize, Serialize};
use std::borrow::Cow;

use crate::format;
use crate::limits::Quantity;
use crate::plan::{Plan, PlanStatus};
use crate::settings::FieldError;
use crate::simulate::{SimRecord, SimReport, SimSummary};
use crate::tolerance::LIMIT_REL_TOL;

/// What a check is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CheckKind {
    /// The planner ended with a usable plan (converged or fixed).
    PlanStatus,
    /// A joint's maximum of a quantity against its planned limit.
    PlanLimit(Quantity),
    /// The shortest interval against `min_interval`.
    PlanInterval,
    /// The closed loop ran, and its state stayed finite.
    Simulation,
    /// A joint's largest |tracking error| while the plan runs.
    MaxTrackingError,
    /// A joint's RMS tracking error while the plan runs.
    RmsTrackingError,
    /// A joint's |error| at the end of the settle time.
    FinalError,
    /// Actuator saturation.
    Saturation,
    /// A joint's position against its limits.
    PlanPosition,
    /// A given trajectory's last point is at rest (ros2_control refuses one that is not, unless
    /// `allow_nonzero_velocity_at_trajectory_end`).
    EndAtRest,
    /// ros2_control's path tolerance: a joint's |position error| while the trajectory runs.
    PathTolerance,
    /// ros2_control's goal tolerance: a joint's |position error| when the goal is judged.
    GoalTolerance,
    /// ros2_control's goal time: the arm within its goal tolerances, stopped, in time.
    GoalTime,
    /// A Monte Carlo study's failure rate: its 95 % upper confidence bound against
    /// `max_failure_rate`.
    FailureRate,
    /// A Monte Carlo study: a quantile of a joint's max tracking error over the samples.
    TrackingQuantile,
}

impl CheckKind {
    /// Every kind, in report order.
    pub const ALL: [CheckKind; 18] = [
        CheckKind::PlanStatus,
        CheckKind::EndAtRest,
        CheckKind::PlanPosition,
        CheckKind::PlanLimit(Quantity::Velocity),
        CheckKind::PlanLimit(Quantity::Acceleration),
        CheckKind::PlanLimit(Quantity::Jerk),
        CheckKind::PlanLimit(Quantity::Torque),
        CheckKind::PlanInterval,
        CheckKind::Simulation,
        CheckKind::MaxTrackingError,
        CheckKind::RmsTrackingError,
        CheckKind::FinalError,
        CheckKind::PathTolerance,
        CheckKind::GoalTolerance,
        CheckKind::GoalTime,
        CheckKind::Saturation,
        CheckKind::FailureRate,
        CheckKind::TrackingQuantile,
    ];

    /// The name used in reports and in `expect_failures`.
    pub fn name(self) -> &'static str {
        match self {
            CheckKind::PlanStatus => "plan status",
            CheckKind::PlanPosition => "plan position",
            CheckKind::PlanLimit(Quantity::Velocity) => "plan velocity",
            CheckKind::PlanLimit(Quantity::Acceleration) => "plan acceleration",
            CheckKind::PlanLimit(Quantity::Jerk) => "plan jerk",
            CheckKind::PlanLimit(Quantity::Torque) => "plan torque",
            CheckKind::PlanInterval => "plan interval",
            CheckKind::Simulation => "simulation",
            CheckKind::MaxTrackingError => "max tracking error",
            CheckKind::RmsTrackingError => "rms tracking error",
            CheckKind::FinalError => "final error",
            CheckKind::Saturation => "saturation",
            CheckKind::EndAtRest => "end at rest",
            CheckKind::PathTolerance => "path tolerance",
            CheckKind::GoalTolerance => "goal tolerance",
            CheckKind::GoalTime => "goal time",
            CheckKind::FailureRate => "failure rate",
            CheckKind::TrackingQuantile => "tracking quantile",
        }
    }

    /// Whether checks of this kind are per joint.
    pub fn per_joint(self) -> bool {
        matches!(
            self,
            CheckKind::PlanLimit(_)
                | CheckKind::PlanPosition
                | CheckKind::MaxTrackingError
                | CheckKind::RmsTrackingError
                | CheckKind::FinalError
                | CheckKind::EndAtRest
                | CheckKind::PathTolerance
                | CheckKind::GoalTolerance
                | CheckKind::TrackingQuantile
        )
    }
}

impl fmt::Display for CheckKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl Serialize for CheckKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// Read back by name (`armcheck merge` reads the reports it combines).
impl<'de> Deserialize<'de> for CheckKind {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        CheckKind::ALL
            .into_iter()
            .find(|k| k.name() == name)
            .ok_or_else(|| serde::de::Error::custom(format!("`{name}` is no check's kind")))
    }
}

/// One check.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// Kind and joint as one name: `plan torque shoulder_lift_joint` (the joint's name),
    /// `saturation`.
    pub name: String,
    /// What it is about.
    pub kind: CheckKind,
    /// Joint (1-based), for per-joint checks.
    pub joint: Option<usize>,
    /// The joint's name (the URDF's; `j1`, `j2`, ... for a planar arm), for per-joint checks.
    pub joint_name: Option<String>,
    /// Measured value (SI); `null` in JSON where there is no number, or NaN where the value
    /// could not be computed (then the check fails).
    pub value: Option<f64>,
    /// Limit (SI), where there is one.
    pub limit: Option<f64>,
    /// Unit of `value` and `limit`.
    pub unit: Cow<'static, str>,
    /// Whether it holds.
    pub passed: bool,
    /// Whether it fails as the scenario declares: it failed, and the scenario expects to fail
    /// (`expect = "fail"`; `expect_failures` then says which failures must be among them).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub declared: bool,
    /// A sentence for people.
    pub message: String,
}

impl Check {
    /// A check of `kind` (of joint `joint`, 1-based), not yet passed, with no value.
    pub fn new(kind: CheckKind, joint: Option<usize>, unit: &'static str) -> Self {
        let name = match joint {
            Some(j) => format!("{kind} joint {j}"),
            None => kind.name().to_string(),
        };
        Self {
            name,
            kind,
            joint,
            joint_name: None,
            value: None,
            limit: None,
            unit: Cow::Borrowed(unit),
            passed: false,
            declared: false,
            message: String::new(),
        }
    }
}

/// A name in `expect_failures`: a check kind (every joint), a kind and a joint
/// (`plan torque joint 1`), or the group `plan limits` (every plan velocity, acceleration,
/// jerk, torque and interval check).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CheckSelector {
    /// The kind, or `None` for the group `plan limits`.
    pub kind: Option<CheckKind>,
    /// Joint (1-based), or every joint.
    pub joint: Option<usize>,
}

/// The group name of every plan-limit check.
pub const PLAN_LIMITS: &str = "plan limits";

impl CheckSelector {
    /// Parses a name: a kind, optionally followed by `joint N` (1-based) or by the joint's
    /// name (`names`, base first); the error lists the valid ones.
    pub fn parse(text: &str, names: &[String]) -> Result<Self, String> {
        let num_joints = names.len();
        let words: Vec<&str> = text.split_whitespace().collect();
        let normal = words.join(" ").to_lowercase();
        let kind_of = |base: &str| {
            if base == PLAN_LIMITS {
                Some(None)
            } else {
                CheckKind::ALL
                    .iter()
                    .find(|k| k.name() == base)
                    .map(|&k| Some(k))
            }
        };
        let by_name = words.split_last().and_then(|(last, rest)| {
            let j = names.iter().position(|n| n == last)?;
            let kind = kind_of(&rest.join(" ").to_lowercase())?;
            Some((kind, j + 1))
        });
        let (kind, joint, base) = match (normal.rsplit_once(" joint "), by_name) {
            (_, Some((kind, j))) => (kind, Some(j), text.to_string()),
            (Some((base, j)), None) => match j.parse::<usize>() {
                Ok(j) if (1..=num_joints).contains(&j) => match kind_of(base) {
                    Some(kind) => (kind, Some(j), base.to_string()),
                    None => {
                        return Err(format!("`{text}` names no check; {}", Self::valid_names()));
                    }
                },
                _ => {
                    return Err(format!(
                        "`{text}`: the joint must be a number from 1 to {num_joints} or one of the joints' names ({})",
                        names.join(", ")
                    ));
                }
            },
            (None, None) => match kind_of(&normal) {
                Some(kind) => (kind, None, normal.clone()),
                None => {
                    // A kind and a word that is no joint's name.
                    if let Some((last, rest)) = words.split_last()
                        && kind_of(&rest.join(" ").to_lowercase()).is_some()
                    {
                        return Err(format!(
                            "`{text}`: `{last}` is not a joint of this arm (its joints are {}; or say `joint N`)",
                            names.join(", ")
                        ));
                    }
                    return Err(format!("`{text}` names no check; {}", Self::valid_names()));
                }
            },
        };
        if joint.is_some() && kind.is_some_and(|k| !k.per_joint()) {
            return Err(format!(
                "`{text}`: `{base}` is not a per-joint check; name it without a joint"
            ));
        }
        Ok(Self { kind, joint })
    }

    /// The sentence listing the valid names.
    pub fn valid_names() -> String {
        let names: Vec<String> = std::iter::once(PLAN_LIMITS)
            .chain(CheckKind::ALL.iter().map(|k| k.name()))
            .map(|n| format!("`{n}`"))
            .collect();
        format!(
            "valid names are {}, each per-joint one optionally followed by `joint N` or the joint's name",
            names.join(", ")
        )
    }

    /// Whether `check` is one this selector names.
    pub fn matches(&self, check: &Check) -> bool {
        let kind = match self.kind {
            Some(k) => k == check.kind,
            None => matches!(
                check.kind,
                CheckKind::PlanLimit(_) | CheckKind::PlanPosition | CheckKind::PlanInterval
            ),
        };
        kind && self.joint.is_none_or(|j| check.joint == Some(j))
    }
}

impl fmt::Display for CheckSelector {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.kind.map_or(PLAN_LIMITS, |k| k.name()))?;
        if let Some(j) = self.joint {
            write!(f, " joint {j}")?;
        }
        Ok(())
    }
}

impl Serialize for CheckSelector {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// What a run must satisfy: the `[checks]` table, in SI units. Defaults in
/// [`CheckSettings::default`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CheckSettings {
    /// Bound on the max |tracking error| of every joint over the plan (rad, default 1e-3).
    pub max_tracking_error: f64,
    /// Bound on the RMS tracking error of every joint over the plan (rad, default none).
    pub rms_tracking_error: Option<f64>,
    /// Bound on |error| of every joint at the end of the settle time (rad, default 1e-4).
    pub final_error: Option<f64>,
    /// Whether actuator saturation is acceptable (it is always reported; default false).
    pub allow_saturation: bool,
    /// Whether the plan must hold its limits (default true).
    pub plan_limits: bool,
    /// Whether a torque check needs a proven bound (interval branch and bound) within its
    /// limit; without it only the sampled maximum decides (default true).
    pub certify: bool,
    /// The verdict the scenario expects (default pass).
    pub expect: Expectation,
    /// Checks that must be among the failed ones when `expect = "fail"`.
    pub expect_failures: Vec<CheckSelector>,
    /// ros2_control's `constraints.<joint>.trajectory`: per joint, the largest |position
    /// error| while the trajectory runs (rad or m; 0: not checked; default none).
    pub path_tolerance: Option<Vec<f64>>,
    /// ros2_control's `constraints.<joint>.goal`: per joint, the |position error| within which
    /// the arm must come to the last point (rad or m; 0: not checked; default none).
    pub goal_tolerance: Option<Vec<f64>>,
    /// ros2_control's `constraints.goal_time`: how long after the trajectory's end the arm may
    /// take to be within its goal tolerance (s; 0: until the end of the settle time; default 0).
    pub goal_time: f64,
    /// ros2_control's `constraints.stopped_velocity_tolerance`: the |velocity| below which a
    /// joint counts as stopped at the goal (rad/s or m/s; 0: not checked; default 0.01).
    pub stopped_velocity_tolerance: f64,
    /// Whether a given trajectory may end moving (`[trajectory]
    /// allow_nonzero_velocity_at_trajectory_end`, ros2_control's parameter; default false).
    pub allow_nonzero_velocity_at_trajectory_end: bool,
}

impl Default for CheckSettings {
    fn default() -> Self {
        Self {
            max_tracking_error: 1e-3,
            rms_tracking_error: None,
            final_error: Some(1e-4),
            allow_saturation: false,
            plan_limits: true,
            certify: true,
            expect: Expectation::Pass,
            expect_failures: Vec::new(),
            path_tolerance: None,
            goal_tolerance: None,
            goal_time: 0.0,
            stopped_velocity_tolerance: 0.01,
            allow_nonzero_velocity_at_trajectory_end: false,
        }
    }
}

impl CheckSettings {
    /// Checks every bound (`(0, MAX_TRACKING_BOUND]` rad, shown in the file's angle unit:
    /// `angle` is its name and how many radians one of it is) and that expected failures come
    /// with `expect = "fail"`.
    pub fn validate(&self, angle: (&str, f64)) -> Result<(), FieldError> {
        let (unit, scale) = angle;
        let max = crate::bounds::MAX_TRACKING_BOUND / scale;
        for (field, value) in [
            ("max_tracking_error", Some(self.max_tracking_error)),
            ("rms_tracking_error", self.rms_tracking_error),
            ("final_error", self.final_error),
        ] {
            let Some(v) = value.map(|v| v / scale) else {
                continue;
            };
            if !(v.is_finite() && v > 0.0 && v <= max) {
                return Err(FieldError::new(
                    field,
                    format!(
                        "expected an angle > 0 {unit} (at most {} {unit}), got {}",
                        format::num(max),
                        format::num(v)
                    ),
                ));
            }
        }
        for (field, values) in [
            ("path_tolerance", &self.path_tolerance),
            ("goal_tolerance", &self.goal_tolerance),
        ] {
            for (j, v) in values.iter().flatten().enumerate() {
                let v = v / scale;
                if !(v.is_finite() && (0.0..=max).contains(&v)) {
                    return Err(FieldError {
                        index: Some(j),
                        ..FieldError::new(
                            field,
                            format!(
                                "joint {}: expected a tolerance from 0 (not checked) to {} {unit}, got {}",
                                j + 1,
                                format::num(max),
                                format::num(v)
                            ),
                        )
                    });
                }
            }
        }
        let max_time = crate::bounds::MAX_SETTLE_TIME;
        if !(self.goal_time.is_finite() && (0.0..=max_time).contains(&self.goal_time)) {
            return Err(FieldError::new(
                "goal_time",
                format!(
                    "expected a time from 0 (wait until the end of the settle time) to {} s, got {}",
                    format::num(max_time),
                    format::num(self.goal_time)
                ),
            ));
        }
        let svt = self.stopped_velocity_tolerance / scale;
        if !(svt.is_finite() && (0.0..=crate::bounds::LIMIT_RANGE[1]).contains(&svt)) {
            return Err(FieldError::new(
                "stopped_velocity_tolerance",
                format!(
                    "expected a velocity from 0 (not checked) to {} {unit}/s, got {}",
                    format::num(crate::bounds::LIMIT_RANGE[1]),
                    format::num(svt)
                ),
            ));
        }
        if !self.expect_failures.is_empty() && self.expect == Expectation::Pass {
            return Err(FieldError::new(
                "expect_failures",
                "expected failures need `expect = \"fail\"`".into(),
            ));
        }
        Ok(())
    }
}

/// The verdict a scenario declares it expects.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Expectation {
    /// Every check passes.
    #[default]
    Pass,
    /// At least one check fails (a published plan, a mismatch built to fail).
    Fail,
}

impl Expectation {
    /// `pass` or `fail`.
    pub fn name(self) -> &'static str {
        match self {
            Expectation::Pass => "pass",
            Expectation::Fail => "fail",
        }
    }
}

/// Whether the simulation ran, and if not, why.
#[derive(Clone, Copy, Debug)]
pub enum Simulated<'a> {
    /// Simulation is off in the scenario.
    Disabled,
    /// It should have run but did not: the reason.
    NotRun(&'a str),
    /// It ran (its summary only: no goal checks can be made).
    Ran(&'a SimSummary),
    /// It ran, and here is every step.
    Recorded(&'a SimReport),
}

/// All checks of a run and the verdict.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdict {
    /// The checks.
    pub checks: Vec<Check>,
    /// Whether every check passed.
    pub passed: bool,
    /// What the scenario expects.
    pub expected: Expectation,
    /// Expected failures that matched no failed check.
    pub unmatched_expectations: Vec<String>,
    /// Whether the outcome is the expected one.
    pub as_expected: bool,
}

/// Checks a plan and its simulation against `cfg`; `more` are further checks of the same run
/// (a Monte Carlo study's), which join the verdict.
pub fn check(cfg: &CheckSettings, plan: &Plan, sim: Simulated, more: Vec<Check>) -> Verdict {
    let mut checks = Vec::new();
    if cfg.plan_limits {
        plan_checks(plan, &mut checks, cfg.certify);
    }
    if plan.status == PlanStatus::Given {
        end_at_rest_checks(cfg, plan, &mut checks);
    }
    match sim {
        Simulated::Disabled => {}
        Simulated::NotRun(why) => {
            let mut c = Check::new(CheckKind::Simulation, None, "");
            c.message = format!("not simulated: {why}");
            checks.push(c);
        }
        Simulated::Ran(s) => sim_checks(cfg, s, None, plan, &mut checks),
        Simulated::Recorded(r) => sim_checks(cfg, &r.summary, Some(&r.record), plan, &mut checks),
    }
    checks.extend(more);
    name_joints(&mut checks, &plan.problem.arm.joint_names());
    verdict(checks, cfg.expect, &cfg.expect_failures)
}

/// A closed-loop run's own checks (what `check` adds for a recorded simulation), named after
/// their joints: what decides whether a Monte Carlo sample fails.
pub fn simulation_checks(cfg: &CheckSettings, plan: &Plan, report: &SimReport) -> Vec<Check> {
    let mut checks = Vec::new();
    sim_checks(
        cfg,
        &report.summary,
        Some(&report.record),
        plan,
        &mut checks,
    );
    name_joints(&mut checks, &plan.problem.arm.joint_names());
    checks
}

/// Names per-joint checks after their joint (`names`, base first).
pub fn name_joints(checks: &mut [Check], names: &[String]) {
    for c in checks {
        if let Some(name) = c.joint.and_then(|j| names.get(j - 1)) {
            c.name = format!("{} {name}", c.kind);
            c.joint_name = Some(name.clone());
        }
    }
}

/// The verdict of `checks` for a scenario that expects `expect` (and, failing, the failures
/// `expect_failures` name among them).
pub fn verdict(
    mut checks: Vec<Check>,
    expect: Expectation,
    expect_failures: &[CheckSelector],
) -> Verdict {
    for c in checks.iter_mut() {
        c.declared = expect == Expectation::Fail && !c.passed;
    }
    let passed = checks.iter().all(|c| c.passed);
    let unmatched_expectations: Vec<String> = match expect {
        Expectation::Pass => Vec::new(),
        Expectation::Fail => expect_failures
            .iter()
            .filter(|sel| !checks.iter().any(|c| !c.passed && sel.matches(c)))
            .map(|sel| sel.to_string())
            .collect(),
    };
    let as_expected = match expect {
        Expectation::Pass => passed,
        Expectation::Fail => !passed && unmatched_expectations.is_empty(),
    };
    Verdict {
        checks,
        passed,
        expected: expect,
        unmatched_expectations,
        as_expected,
    }
}

/// A passing torque check made certified or not: with the proven bound below the limit it
/// says so; otherwise it says why not, and fails when `certify` (`[checks] certify`) asks for
/// proof.
fn certified_torque(
    c: &mut Check,
    bound: Option<&crate::certify::TorqueBound>,
    j: usize,
    limit: f64,
    unit: &str,
    certify: bool,
) {
    let consequence = if certify {
        ""
    } else {
        " ([checks] certify = false: the sampled maximum decides)"
    };
    let Some(b) = bound else {
        c.passed &= !certify;
        c.message.push_str(&format!(
            "; not certified: no proven bound (a torque maximum is not finite){consequence}"
        ));
        return;
    };
    let upper = b.upper[j];
    if !crate::plan::verify::exceeds(upper, limit) {
        c.message.push_str(&format!(
            "; certified: |torque| <= {} {unit} everywhere (interval bound, proven{}{})",
            format::num(upper),
            if upper > limit {
                "; within the limit's tolerance"
            } else {
                ""
            },
            if b.closed {
                ""
            } else {
                "; not tightened to 1e-6 within its budget"
            }
        ));
    } else {
        c.passed &= !certify;
        c.message.push_str(&format!(
            "; not certified: the proven bound {} {unit} is above the limit and the largest torque found is {} {unit} (gap {} {unit}: the bisection's budget of {} spans was spent){consequence}",
            format::num(upper),
            format::num(b.lower[j]),
            format::short(upper - b.lower[j]),
            b.spans
        ));
    }
}

/// The plan's status, every limit of every joint, the shortest interval.
fn plan_checks(plan: &Plan, checks: &mut Vec<Check>, certify: bool) {
    let jname = |j: usize| plan.problem.arm.joints[j].name.as_str();
    let mut status = Check::new(CheckKind::PlanStatus, None, "");
    status.passed = plan.status.usable();
    status.message = match (&plan.diagnosis, status.passed) {
        (_, true) => format!("plan {}", plan.status.name()),
        (Some(d), false) => format!("plan {}: {d}", plan.status.name()),
        (None, false) => format!("plan {}", plan.status.name()),
    };
    checks.push(status);
    // Without a plan, the timing the planner stopped at is not checked against limits.
    if !plan.status.usable() {
        return;
    }
    let problem = &plan.problem;
    let v = &plan.verification;
    for quantity in Quantity::ALL {
        let Some(limits) = &problem.limits[quantity] else {
            continue;
        };
        for (j, &limit) in limits.iter().enumerate() {
            let peak = v.max[quantity][j];
            let unit = quantity.unit_for(problem.arm.is_prismatic(j));
            let mut c = Check::new(CheckKind::PlanLimit(quantity), Some(j + 1), unit);
            c.value = Some(peak.value);
            c.limit = Some(limit);
            c.passed = !crate::plan::verify::exceeds(peak.value, limit);
            let user = problem
                .user_limit_if_different(quantity, j)
                .map_or(String::new(), |u| {
                    format!(
                        " (the limit {} {unit} less {} % headroom)",
                        format::num(u),
                        format::num(100.0 * problem.torque_headroom)
                    )
                });
            c.message =
                match v.violations.iter().find(|x| {
                    x.joint == j + 1 && x.quantity == crate::plan::Bounded::Limit(quantity)
                }) {
                    Some(x) => format!("{}{user}", x.message),
                    None => format!(
                        "{}: {} {} {unit} <= {} {unit}{user}, at t = {} s",
                        jname(j),
                        quantity.name(),
                        format::num(peak.value),
                        format::num(limit),
                        format::time(peak.time)
                    ),
                };
            if quantity == Quantity::Torque && c.passed {
                certified_torque(&mut c, v.torque_bound.as_ref(), j, limit, unit, certify);
            }
            checks.push(c);
        }
    }
    for (j, (limits, range)) in problem.position.iter().zip(&v.position).enumerate() {
        let (Some([lo, hi]), Some([min, max])) = (limits, range) else {
            continue;
        };
        let unit = problem.arm.position_unit(j);
        let mut c = Check::new(CheckKind::PlanPosition, Some(j + 1), unit);
        let failed = v
            .violations
            .iter()
            .filter(|x| x.joint == j + 1 && x.quantity == crate::plan::Bounded::Position)
            .map(|x| x.message.clone())
            .collect::<Vec<_>>();
        // The value is the extreme nearer its limit (relative to the range).
        let (value, limit) = if hi - max.value <= min.value - lo {
            (max.value, *hi)
        } else {
            (min.value, *lo)
        };
        c.value = Some(value);
        c.limit = Some(limit);
        c.passed = failed.is_empty() && min.value.is_finite() && max.value.is_finite();
        c.message = if failed.is_empty() {
            format!(
                "{}: position from {} to {} {unit}, within [{}, {}] {unit}",
                jname(j),
                format::num(min.value),
                format::num(max.value),
                format::num(*lo),
                format::num(*hi)
            )
        } else {
            failed.join("; ")
        };
        checks.push(c);
    }
    let (shortest, i) = v.shortest_interval;
    let mut c = Check::new(CheckKind::PlanInterval, None, "s");
    c.value = Some(shortest);
    c.limit = Some(problem.min_interval);
    c.passed = shortest.is_finite() && shortest >= problem.min_interval * (1.0 - LIMIT_REL_TOL);
    c.message = match v
        .violations
        .iter()
        .find(|x| x.quantity == crate::plan::Bounded::Interval)
    {
        Some(x) => x.message.clone(),
        None => format!(
            "shortest interval {} s (interval {}) >= min_interval {} s",
            format::num(shortest),
            i + 1,
            format::num(problem.min_interval)
        ),
    };
    checks.push(c);
}

/// The simulation's own checks: it ran finite, tracking per joint, ros2_control's tolerances,
/// saturation.
fn sim_checks(
    cfg: &CheckSettings,
    s: &SimSummary,
    record: Option<&SimRecord>,
    plan: &Plan,
    checks: &mut Vec<Check>,
) {
    let jname = |j: usize| plan.problem.arm.joints[j].name.as_str();
    let mut c = Check::new(CheckKind::Simulation, None, "s");
    c.value = Some(s.duration);
    match s.diverged_at {
        Some(t) => {
            c.message = format!(
                "the simulation diverged: the plant's state is not finite from t = {} s on (of {} s)",
                format::time(t),
                format::time(s.duration)
            );
        }
        None => {
            c.passed = true;
            c.message = format!(
                "simulated {} s at {} Hz; the plant's state stayed finite",
                format::time(s.duration),
                format::num(s.control_rate)
            );
        }
    }
    checks.push(c);
    // A slide's errors are in m, a revolute joint's in rad.
    let unit = |j: usize| plan.problem.arm.position_unit(j);
    let uncertainty = |j: usize| {
        s.integration_error.get(j).map_or(String::new(), |u| {
            format!(" (integration error {} {})", format::short(*u), unit(j))
        })
    };
    for j in 0..s.max_tracking_error.len() {
        let e = s.max_tracking_error_at[j];
        let u = unit(j);
        checks.push(bound(
            CheckKind::MaxTrackingError,
            j,
            jname(j),
            u,
            e.value,
            cfg.max_tracking_error,
            |value, rel, limit| {
                format!(
                    "{}: tracking error {value} {u} {rel} {limit} {u} at t = {} s{}",
                    jname(j),
                    format::time(e.time),
                    uncertainty(j)
                )
            },
        ));
        if let Some(limit) = cfg.rms_tracking_error {
            checks.push(bound(
                CheckKind::RmsTrackingError,
                j,
                jname(j),
                u,
                s.rms_tracking_error[j],
                limit,
                |value, rel, limit| {
                    format!(
                        "{}: RMS tracking error {value} {u} {rel} {limit} {u}",
                        jname(j)
                    )
                },
            ));
        }
        if let Some(limit) = cfg.final_error {
            checks.push(bound(
                CheckKind::FinalError,
                j,
                jname(j),
                u,
                s.final_error[j],
                limit,
                |value, rel, limit| {
                    format!(
                        "{}: error {value} {u} {rel} {limit} {u} at the end of the settle time (t = {} s)",
                        jname(j),
                        format::time(s.duration)
                    )
                },
            ));
        }
    }
    tolerance_checks(cfg, s, record, plan, checks);
    let mut c = Check::new(CheckKind::Saturation, None, "steps");
    c.value = Some(s.saturated_steps as f64);
    c.limit = Some(0.0);
    c.passed = cfg.allow_saturation || !s.saturated;
    c.message = match s.first_saturation {
        Some(t) => format!(
            "actuators saturated on {} of {} control steps, first at t = {} s{}",
            s.saturated_steps,
            s.steps,
            format::time(t),
            if cfg.allow_saturation {
                " (allowed by the scenario)"
            } else {
                ""
            }
        ),
        None => "no actuator saturation".into(),
    };
    checks.push(c);
}

/// A measured figure (rad, or m for a slide: `unit`) against its bound: passes only when finite
/// and within it.
fn bound(
    kind: CheckKind,
    j: usize,
    name: &str,
    unit: &'static str,
    value: f64,
    limit: f64,
    message: impl Fn(String, &str, String) -> String,
) -> Check {
    let mut c = Check::new(kind, Some(j + 1), unit);
    c.value = Some(value);
    c.limit = Some(limit);
    c.passed = value.is_finite() && value <= limit;
    c.message = if value.is_finite() {
        let rel = if c.passed { "<=" } else { ">" };
        message(format::short(value), rel, format::short(limit))
    } else {
        format!(
            "{name}: {} is not finite ({}), so it cannot be shown within {} {unit}",
            match kind {
                CheckKind::RmsTrackingError => "the RMS tracking error",
                CheckKind::FinalError => "the final error",
                _ => "the tracking error",
            },
            format::num(value),
            format::short(limit)
        )
    };
    c
}

/// ros2_control refuses a trajectory whose last point moves: `|v| > FLT_EPSILON` on any joint
/// (`JointTrajectoryController::validate_trajectory_msg`).
pub const END_AT_REST_TOLERANCE: f64 = f32::EPSILON as f64;

/// A given trajectory's last velocity, per joint, against ros2_control's test.
fn end_at_rest_checks(cfg: &CheckSettings, plan: &Plan, checks: &mut Vec<Check>) {
    let traj = &plan.trajectory;
    let arm = &plan.problem.arm;
    let end = traj.duration();
    for j in 0..traj.num_joints() {
        let v = traj.sample(j, traj.num_segments() - 1, 1.0).v;
        let unit = if arm.is_prismatic(j) { "m/s" } else { "rad/s" };
        let mut c = Check::new(CheckKind::EndAtRest, Some(j + 1), unit);
        c.value = Some(v.abs());
        c.limit = Some(END_AT_REST_TOLERANCE);
        let at_rest = v.abs() <= END_AT_REST_TOLERANCE;
        c.passed = at_rest || cfg.allow_nonzero_velocity_at_trajectory_end;
        let name = &arm.joints[j].name;
        c.message = if at_rest {
            format!("{name}: at rest at the end (t = {} s)", format::time(end))
        } else if cfg.allow_nonzero_velocity_at_trajectory_end {
            format!(
                "{name}: ends moving at {} {unit} (t = {} s), allowed by allow_nonzero_velocity_at_trajectory_end",
                format::num(v),
                format::time(end)
            )
        } else if traj.interpolations().last() == Some(&crate::trajectory::Interpolation::Linear) {
            format!(
                "{name}: the last segment is linear and ends moving at {} {unit}: the arm must stop at once at the end (ros2_control takes a last point without velocities, but its velocity jumps to zero there)",
                format::num(v)
            )
        } else {
            format!(
                "{name}: the last point's velocity is {} {unit}, not zero: ros2_control refuses such a trajectory unless allow_nonzero_velocity_at_trajectory_end is set",
                format::num(v)
            )
        };
        checks.push(c);
    }
}

/// ros2_control's tolerances: path (the tracking error while the trajectory runs), goal (the
/// error once it has ended, within `goal_time`, every joint stopped).
fn tolerance_checks(
    cfg: &CheckSettings,
    s: &SimSummary,
    record: Option<&SimRecord>,
    plan: &Plan,
    checks: &mut Vec<Check>,
) {
    let arm = &plan.problem.arm;
    let jname = |j: usize| arm.joints[j].name.as_str();
    let unit = |j: usize| arm.position_unit(j);
    for (j, &tol) in cfg.path_tolerance.iter().flatten().enumerate() {
        if tol == 0.0 || j >= s.max_tracking_error.len() {
            continue;
        }
        let e = s.max_tracking_error_at[j];
        let mut c = Check::new(CheckKind::PathTolerance, Some(j + 1), unit(j));
        c.value = Some(e.value);
        c.limit = Some(tol);
        c.passed = e.value.is_finite() && e.value <= tol;
        c.message = if e.value.is_finite() {
            format!(
                "{}: position error {} {} {} path tolerance {} {} while the trajectory runs, at t = {} s",
                arm.joints[j].name,
                format::short(e.value),
                unit(j),
                if c.passed { "<=" } else { ">" },
                format::short(tol),
                unit(j),
                format::time(e.time)
            )
        } else {
            format!(
                "{}: the position error is not finite, so it cannot be shown within the path tolerance",
                jname(j)
            )
        };
        checks.push(c);
    }
    let goal: Vec<(usize, f64)> = cfg
        .goal_tolerance
        .iter()
        .flatten()
        .copied()
        .enumerate()
        .filter(|&(_, t)| t > 0.0)
        .collect();
    if goal.is_empty() {
        return;
    }
    let end = plan.total_time();
    let Some(rec) = record else {
        let mut c = Check::new(CheckKind::GoalTime, None, "s");
        c.message = "the goal cannot be judged: the run's steps were not kept".into();
        checks.push(c);
        return;
    };
    let deadline = if cfg.goal_time > 0.0 {
        end + cfg.goal_time
    } else {
        f64::INFINITY
    };
    let svt = cfg.stopped_velocity_tolerance;
    let n = rec.time.len();
    let within = |k: usize| {
        goal.iter().all(|&(j, tol)| rec.error[j][k].abs() <= tol)
            && (svt == 0.0
                || (0..rec.simulated.len()).all(|j| rec.simulated[j].velocity[k].abs() <= svt))
    };
    // The first step at or after the end where every joint is within and stopped, before the
    // deadline; else the last step before it is where the goal is judged.
    let steps = (0..n).filter(|&k| rec.time[k] >= end && rec.time[k] <= deadline);
    let mut judged = None;
    let mut reached = None;
    for k in steps {
        judged = Some(k);
        if within(k) {
            reached = Some(k);
            break;
        }
    }
    let Some(k) = reached.or(judged) else {
        let mut c = Check::new(CheckKind::GoalTime, None, "s");
        c.message =
            "the goal cannot be judged: the run has no step after the trajectory's end".into();
        checks.push(c);
        return;
    };
    let t = rec.time[k];
    for &(j, tol) in &goal {
        let e = rec.error[j][k].abs();
        let mut c = Check::new(CheckKind::GoalTolerance, Some(j + 1), unit(j));
        c.value = Some(e);
        c.limit = Some(tol);
        c.passed = e.is_finite() && e <= tol;
        c.message = format!(
            "{}: position error {} {} {} goal tolerance {} {} at t = {} s ({} s after the end)",
            arm.joints[j].name,
            format::short(e),
            unit(j),
            if c.passed { "<=" } else { ">" },
            format::short(tol),
            unit(j),
            format::time(t),
            format::time(t - end)
        );
        checks.push(c);
    }
    let mut c = Check::new(CheckKind::GoalTime, None, "s");
    c.value = Some(t - end);
    c.limit = (cfg.goal_time > 0.0).then_some(cfg.goal_time);
    c.passed = reached.is_some();
    let budget = if cfg.goal_time > 0.0 {
        format!("goal_time {} s", format::num(cfg.goal_time))
    } else {
        "goal_time 0: until the end of the settle time".to_string()
    };
    c.message = if reached.is_some() {
        format!(
            "the arm was within its goal tolerances and stopped {} s after the trajectory's end ({budget})",
            format::time(t - end)
        )
    } else {
        let moving = (0..rec.simulated.len())
            .filter(|&j| svt > 0.0 && rec.simulated[j].velocity[k].abs() > svt)
            .map(|j| {
                format!(
                    "{} moving at {} {}/s > stopped_velocity_tolerance {}",
                    jname(j),
                    format::short(rec.simulated[j].velocity[k]),
                    unit(j),
                    format::short(svt)
                )
            });
        let outside = goal
            .iter()
            .filter(|&&(j, tol)| rec.error[j][k].abs() > tol || rec.error[j][k].is_nan())
            .map(|&(j, tol)| {
                format!(
                    "{} error {} {} > {}",
                    jname(j),
                    format::short(rec.error[j][k]),
                    unit(j),
                    format::short(tol)
                )
            });
        format!(
            "the arm was not within its goal tolerances and stopped by t = {} s ({budget}): {}",
            format::time(t),
            outside.chain(moving).collect::<Vec<_>>().join("; ")
        )
    };
    checks.push(c);
}
