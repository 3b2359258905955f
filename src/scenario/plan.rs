//! `[plan]`: the planner's settings (defaults and ranges in
//! [`PlanSettings`](crate::plan::settings::PlanSettings)).

use crate::scenario::{PlanSettings, ScenarioError};

use super::load::Validator;

impl Validator<'_> {
    /// `[plan]`, checked against a path of `num_points` via points (`None`: a trajectory file,
    /// which is not planned).
    pub(super) fn plan(
        &self,
        raw: Option<PlanSettings>,
        num_points: Option<usize>,
    ) -> Result<PlanSettings, ScenarioError> {
        let plan = raw.unwrap_or_default();
        if let Some(n) = num_points {
            plan.validate(n).map_err(|e| self.field_error("plan", e))?;
        }
        Ok(plan)
    }
}
