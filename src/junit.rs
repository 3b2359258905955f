//! JUnit XML for CI systems (GitLab's `artifacts:reports:junit`, GitHub's JUnit report actions,
//! Jenkins): `armcheck run|check ... --junit FILE`, written by nextest's `quick-junit`.
//!
//! One testsuite per job (a scenario, or a scenario validating one trajectory file), named by
//! the job's label; one testcase per check, `classname` the scenario's name and `name` the
//! check's (`plan torque shoulder_lift_joint`). A failed check is a `failure` whose message is
//! the check's sentence (value, limit, where) and whose type is the check's kind; a check that
//! fails as the scenario declares (`expect = "fail"`) is a passed testcase with the property
//! `armcheck.declared-failure`. An expected failure (`expect_failures`) that matched no failed
//! check is a failing testcase of its own, so a suite fails exactly when `check` reports its
//! scenario not as expected; and a job that could not run (a bad file, an internal error) is one
//! `error` testcase. Suite properties: the plan's status, T (s, absent without a plan), the
//! declared verdict, the verdict and whether it is the declared one; `system-out` lists the
//! files written. Testcases, suites and their order are deterministic; the suites' `time` (the
//! jobs' wall time) is the one figure that is not.

use std::path::Path;
use std::time::Duration;

use quick_junit::{NonSuccessKind, Property, Report, TestCase, TestCaseStatus, TestSuite};

use crate::batch::{Job, Row};

/// The report of `jobs` and their outcomes, in order.
pub fn report<'a>(jobs: impl IntoIterator<Item = (&'a Job, &'a Result<Row, String>)>) -> Report {
    let mut report = Report::new("armcheck");
    for (job, result) in jobs {
        report.add_test_suite(suite(job, result));
    }
    report
}

fn suite(job: &Job, result: &Result<Row, String>) -> TestSuite {
    let mut suite = TestSuite::new(job.label());
    let row = match result {
        Ok(row) => row,
        Err(e) => {
            let mut status = TestCaseStatus::non_success(NonSuccessKind::Error);
            status.set_message(e.as_str()).set_type("scenario error");
            let mut case = TestCase::new("load and run", status);
            case.set_classname(job.label());
            suite.add_test_case(case);
            return suite;
        }
    };
    let verdict = |passed: bool| if passed { "pass" } else { "fail" };
    suite.add_property(Property::new("armcheck.plan-status", row.status));
    if !matches!(row.status, "infeasible" | "max_iterations") {
        suite.add_property(Property::new(
            "armcheck.total-time-s",
            crate::format::num(row.total_time),
        ));
    }
    suite.add_property(Property::new("armcheck.expected", row.expected.name()));
    suite.add_property(Property::new("armcheck.verdict", verdict(row.passed)));
    suite.add_property(Property::new(
        "armcheck.as-expected",
        if row.as_expected { "true" } else { "false" },
    ));
    for c in &row.checks {
        let status = if c.passed || c.declared {
            TestCaseStatus::success()
        } else {
            let mut status = TestCaseStatus::non_success(NonSuccessKind::Failure);
            status
                .set_message(c.message.as_str())
                .set_type(c.kind.name());
            status
        };
        let mut case = TestCase::new(c.name.as_str(), status);
        case.set_classname(row.name.as_str());
        if c.declared {
            case.add_property(Property::new("armcheck.declared-failure", "true"));
            case.set_system_out(format!("fails as the scenario declares: {}", c.message));
        }
        suite.add_test_case(case);
    }
    for name in &row.unmatched_expectations {
        let mut status = TestCaseStatus::non_success(NonSuccessKind::Failure);
        status
            .set_message(format!(
                "the scenario declares that `{name}` fails, and no failed check matches it"
            ))
            .set_type("expected failure");
        let mut case = TestCase::new(format!("expected failure {name}"), status);
        case.set_classname(row.name.as_str());
        suite.add_test_case(case);
    }
    if let Some(written) = &row.written {
        suite.set_system_out(format!("wrote {written}\n"));
    }
    suite.set_time(Duration::from_secs_f64(row.seconds.max(0.0)));
    suite
}

/// Writes `report` to `path` atomically (a temporary file, then renamed).
pub fn write(report: &Report, path: &Path) -> anyhow::Result<()> {
    let text = report
        .to_string()
        .map_err(|e| anyhow::anyhow!("{}: cannot write the JUnit report: {e}", path.display()))?;
    crate::output::write_atomic(path, text.as_bytes())
}
