//! The whole pipeline for one scenario: plan -> simulate -> check.

use crate::check::{self, Simulated, Verdict};
use crate::plan::{self, Plan, PlanError, PlanStatus};
use crate::scenario::Scenario;
use crate::simulate::{self, Observer, SimReport};

/// Everything one scenario produced.
pub struct Run {
    /// The scenario.
    pub scenario: Scenario,
    /// Its plan.
    pub plan: Plan,
    /// The closed-loop simulation of the plan (none if disabled or it could not run).
    pub sim: Option<SimReport>,
    /// Why the simulation did not run although the scenario asks for it.
    pub not_simulated: Option<String>,
    /// The checks and verdict.
    pub verdict: Verdict,
}

/// Plans, simulates and checks `scenario`.
pub fn run(scenario: Scenario) -> Result<Run, PlanError> {
    run_observed(scenario, |_, _| ()).map(|(run, _)| run)
}

/// Plans, simulates and checks `scenario`; if the plan is simulated, `observer` makes, from the
/// scenario and the plan, what sees the simulation's steps as they are made (the recordings),
/// and it is given back.
pub fn run_observed<O: Observer>(
    scenario: Scenario,
    observer: impl FnOnce(&Scenario, &Plan) -> O,
) -> Result<(Run, Option<O>), PlanError> {
    let plan = plan::plan(&scenario)?;
    let mut not_simulated = None;
    let mut sim = None;
    let mut made = None;
    if scenario.sim.enabled {
        // An unfinished plan is still simulated: it shows what executing it does. An
        // infeasible one is not, and a run that cannot be afforded says so before it starts.
        if plan.status == PlanStatus::Infeasible {
            not_simulated = Some("the plan is infeasible".to_string());
        } else if let Err(why) = simulate::control_steps(&scenario.sim, plan.trajectory.duration())
        {
            not_simulated = Some(why);
        } else {
            let mut observer = observer(&scenario, &plan);
            match simulate::simulate_observed(&scenario, &plan.trajectory, &mut observer) {
                Ok(report) => {
                    sim = Some(report);
                    made = Some(observer);
                }
                Err(why) => not_simulated = Some(why),
            }
        }
    }
    let simulated = match (&sim, &not_simulated) {
        (Some(s), _) => Simulated::Ran(&s.summary),
        (None, Some(why)) => Simulated::NotRun(why),
        (None, None) => Simulated::Disabled,
    };
    let verdict = check::check(&scenario.checks, &plan, simulated);
    Ok((
        Run {
            scenario,
            plan,
            sim,
            not_simulated,
            verdict,
        },
        made,
    ))
}
