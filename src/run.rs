//! The whole pipeline for one scenario: plan -> simulate -> check.

use crate::check::{self, Verdict};
use crate::plan::{self, Plan, PlanStatus};
use crate::scenario::Scenario;
use crate::simulate::{self, Observer, SimReport};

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
    run_observed(scenario, |_, _| ()).0
}

/// Plans, simulates and checks `scenario`; if the plan is simulated, `observer` makes, from the
/// scenario and the plan, what sees the simulation's steps as they are made (the recordings),
/// and it is given back.
pub fn run_observed<O: Observer>(
    scenario: Scenario,
    observer: impl FnOnce(&Scenario, &Plan) -> O,
) -> (Run, Option<O>) {
    let plan = plan::plan(&scenario);
    // An infeasible or unfinished plan is still simulated: it shows what executing it does.
    let simulate = scenario.sim.enabled && plan.status != PlanStatus::Infeasible;
    let (sim, observer) = if simulate {
        let mut observer = observer(&scenario, &plan);
        let sim = simulate::simulate_observed(&scenario, &plan.trajectory, &mut observer);
        (Some(sim), Some(observer))
    } else {
        (None, None)
    };
    let verdict = check::check(&scenario, &plan, sim.as_ref().map(|s| &s.summary));
    (
        Run {
            scenario,
            plan,
            sim,
            verdict,
        },
        observer,
    )
}
