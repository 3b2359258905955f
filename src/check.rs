//! Checks of a run and its verdict: every check is data with its value, limit and a sentence
//! naming the joint, quantity and time ("joint 1: tracking error 3.1e-2 rad > 1e-3 rad at
//! t = 1.42 s").
//!
//! A run passes when every check passes; a scenario passes `armcheck check` when that verdict
//! is the one it declares (`[checks] expect`, and the failures it lists in `expect_failures`).

use serde::Serialize;

use crate::plan::Plan;
use crate::plan::verify::significant;
use crate::scenario::Scenario;
use crate::simulate::{Expectation, SimSummary};

/// One check.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Check {
    /// Name, with the joint where there is one (`joint 1 max tracking error`).
    pub name: String,
    /// Measured value (SI).
    pub value: f64,
    /// Limit (SI).
    pub limit: f64,
    /// Whether it holds.
    pub passed: bool,
    /// A sentence for people.
    pub message: String,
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
    /// Whether the outcome is the expected one.
    pub as_expected: bool,
}

/// Checks a plan and, if it was simulated, its run.
pub fn check(scenario: &Scenario, plan: &Plan, sim: Option<&SimSummary>) -> Verdict {
    let cfg = &scenario.checks;
    let mut checks = Vec::new();
    if cfg.plan_limits {
        let violations = &plan.verification.violations;
        let worst = violations
            .iter()
            .map(|v| v.value / v.limit - 1.0)
            .fold(0.0, f64::max);
        let passed = plan.passed();
        let message = match violations.first() {
            Some(v) => v.message.clone(),
            None if passed => format!("plan {}: every limit holds", plan.status.name()),
            None => format!(
                "plan {}: {}",
                plan.status.name(),
                plan.diagnosis.as_deref().unwrap_or("")
            ),
        };
        checks.push(Check {
            name: "plan limits".into(),
            value: worst,
            limit: 0.0,
            passed,
            message,
        });
    }
    if let Some(s) = sim {
        for j in 0..s.max_tracking_error.len() {
            let e = s.max_tracking_error_at[j];
            let limit = cfg.max_tracking_error;
            checks.push(bound_check(
                format!("joint {} max tracking error", j + 1),
                e.value,
                limit,
                format!(
                    "joint {}: tracking error {} rad {} {} rad at t = {:.3} s",
                    j + 1,
                    sci(e.value),
                    rel(e.value, limit),
                    sci(limit),
                    e.time
                ),
            ));
            if let Some(limit) = cfg.rms_tracking_error {
                let v = s.rms_tracking_error[j];
                checks.push(bound_check(
                    format!("joint {} rms tracking error", j + 1),
                    v,
                    limit,
                    format!(
                        "joint {}: RMS tracking error {} rad {} {} rad",
                        j + 1,
                        sci(v),
                        rel(v, limit),
                        sci(limit)
                    ),
                ));
            }
            if let Some(limit) = cfg.final_error {
                let v = s.final_error[j];
                checks.push(bound_check(
                    format!("joint {} final error", j + 1),
                    v,
                    limit,
                    format!("joint {}: error {} rad {} {} rad at the end of the settle time (t = {:.3} s)", j + 1, sci(v), rel(v, limit), sci(limit), s.duration),
                ));
            }
        }
        let message = match s.first_saturation {
            Some(t) => format!(
                "actuators saturated on {} of {} control steps, first at t = {:.3} s{}",
                s.saturated_steps,
                s.steps,
                t,
                if cfg.allow_saturation {
                    " (allowed by the scenario)"
                } else {
                    ""
                }
            ),
            None => "no actuator saturation".into(),
        };
        checks.push(Check {
            name: "saturation".into(),
            value: s.saturated_steps as f64,
            limit: 0.0,
            passed: cfg.allow_saturation || !s.saturated,
            message,
        });
    }
    let passed = checks.iter().all(|c| c.passed);
    let as_expected = match cfg.expect {
        Expectation::Pass => passed,
        Expectation::Fail => {
            !passed
                && cfg.expect_failures.iter().all(|name| {
                    checks
                        .iter()
                        .any(|c| !c.passed && c.name.starts_with(name.as_str()))
                })
        }
    };
    Verdict {
        checks,
        passed,
        expected: cfg.expect,
        as_expected,
    }
}

fn bound_check(name: String, value: f64, limit: f64, message: String) -> Check {
    Check {
        name,
        value,
        limit,
        passed: value <= limit,
        message,
    }
}

fn rel(value: f64, limit: f64) -> &'static str {
    if value <= limit { "<=" } else { ">" }
}

fn sci(x: f64) -> String {
    if x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e4) {
        format!("{x:.2e}")
    } else {
        significant(x)
    }
}
