//! The whole pipeline for one scenario: plan -> simulate -> check.

use crate::check::{self, Verdict};
use crate::plan::{self, Plan, PlanStatus};
use crate::scenario::Scenario;
use crate::simulate::{self, SimReport};

/// Everything one scenario produced.
pub struct Run {
    /// The scenario.
    pub scenario: Scenario,
    /// Its plan.
    pub plan: Plan,
    /// The closed-loop simulation of the plan (none if disabled or there is no usable plan).
    pub sim: Option<SimReport>,
    /// The checks and verdict.
    pub verdict: Verdict,
}

/// Plans, simulates and checks `scenario`.
pub fn run(scenario: Scenario) -> Run {
    let plan = plan::plan(&scenario);
    // An infeasible or unfinished plan is still simulated: it shows what executing it does.
    let simulate = scenario.sim.enabled && plan.status != PlanStatus::Infeasible;
    let sim = simulate.then(|| simulate::simulate(&scenario, &plan.trajectory));
    let verdict = check::check(&scenario, &plan, sim.as_ref().map(|s| &s.summary));
    Run {
        scenario,
        plan,
        sim,
        verdict,
    }
}
