//! `[checks]`: what a run must show (defaults and ranges in
//! [`CheckSettings`](crate::check::CheckSettings)).

use serde::Deserialize;

use crate::check::{CheckSelector, CheckSettings, Expectation};
use crate::scenario::ScenarioError;

use super::load::{PerJoint, Validator};
use super::locate::Step;

#[derive(Default, Deserialize)]
#[serde(deny_unknown_fields, expecting = "a table of checks")]
pub(super) struct RawChecks {
    pub(super) max_tracking_error: Option<f64>,
    pub(super) rms_tracking_error: Option<f64>,
    pub(super) final_error: Option<f64>,
    pub(super) allow_saturation: Option<bool>,
    pub(super) plan_limits: Option<bool>,
    pub(super) certify: Option<bool>,
    pub(super) expect: Option<Expectation>,
    pub(super) expect_failures: Option<Vec<String>>,
    pub(super) path_tolerance: Option<PerJoint>,
    pub(super) goal_tolerance: Option<PerJoint>,
    pub(super) goal_time: Option<f64>,
    pub(super) stopped_velocity_tolerance: Option<f64>,
}

impl Validator<'_> {
    pub(super) fn checks(
        &self,
        raw: &RawChecks,
        unit: f64,
        names: &[String],
    ) -> Result<CheckSettings, ScenarioError> {
        use Step::{Index, Key};
        let n = names.len();
        let d = CheckSettings::default();
        let mut expect_failures = Vec::new();
        for (i, name) in raw.expect_failures.iter().flatten().enumerate() {
            let selector = CheckSelector::parse(name, names)
                .map_err(|m| self.error(&[Key("checks"), Key("expect_failures"), Index(i)], m))?;
            expect_failures.push(selector);
        }
        let angle = |v: Option<f64>| v.map(|v| v * unit);
        let tolerance = |key: &'static str, value: &Option<PerJoint>| {
            let at = [Key("checks"), Key(key)];
            let v = self.per_joint(&at, value, n, 0.0, unit)?;
            Ok::<_, ScenarioError>(value.as_ref().map(|_| v))
        };
        Ok(CheckSettings {
            path_tolerance: tolerance("path_tolerance", &raw.path_tolerance)?,
            goal_tolerance: tolerance("goal_tolerance", &raw.goal_tolerance)?,
            goal_time: raw.goal_time.unwrap_or(d.goal_time),
            stopped_velocity_tolerance: angle(raw.stopped_velocity_tolerance)
                .unwrap_or(d.stopped_velocity_tolerance),
            allow_nonzero_velocity_at_trajectory_end: false,
            max_tracking_error: angle(raw.max_tracking_error).unwrap_or(d.max_tracking_error),
            rms_tracking_error: angle(raw.rms_tracking_error),
            final_error: angle(raw.final_error).or(d.final_error),
            allow_saturation: raw.allow_saturation.unwrap_or(d.allow_saturation),
            plan_limits: raw.plan_limits.unwrap_or(d.plan_limits),
            certify: raw.certify.unwrap_or(d.certify),
            expect: raw.expect.unwrap_or(d.expect),
            expect_failures,
        })
    }
}
