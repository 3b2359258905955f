//! The whole pipeline for one scenario: trajectory (planned, or read from a file) -> verify ->
//! simulate -> check.

use crate::check::{self, Simulated, Verdict};
use crate::montecarlo::{self, Study};
use crate::plan::{self, Plan, PlanError, PlanStatus};
use crate::scenario::Scenario;
use crate::simulate::{self, Observer, SimReport};
use crate::trajectory::file::{self, FileError};

/// Everything one scenario produced.
pub struct Run {
    /// The scenario.
    pub scenario: Scenario,
    /// Its plan, or the trajectory it was given, with its verification.
    pub plan: Plan,
    /// The closed-loop simulation of the plan (none if disabled or it could not run).
    pub sim: Option<SimReport>,
    /// Why the simulation did not run although the scenario asks for it.
    pub not_simulated: Option<String>,
    /// The Monte Carlo study of the closed loop, if the scenario has one.
    pub study: Option<Study>,
    /// The checks and verdict.
    pub verdict: Verdict,
}

/// Why a scenario produced no trajectory at all (bad data, not an outcome).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The spline through the via points cannot be evaluated.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The trajectory file cannot be used.
    #[error(transparent)]
    File(#[from] FileError),
    /// The scenario's closed loop cannot run ([`Scenario::simulation_refused`]).
    #[error(transparent)]
    Scenario(#[from] crate::scenario::ScenarioError),
}

/// The scenario's trajectory: planned through its path, or read from its trajectory file and
/// validated against its limits as they are (no headroom: that is a planning margin).
pub fn trajectory(scenario: &Scenario) -> Result<Plan, RunError> {
    let Some(source) = &scenario.trajectory else {
        return Ok(plan::plan(scenario)?);
    };
    let names: Vec<String> = scenario.arm.joints.iter().map(|j| j.name.clone()).collect();
    let clock = std::time::Instant::now();
    let traj = file::read(source, &names)?;
    let mut problem = scenario.problem();
    problem.limits = problem.user_limits.clone();
    problem.torque_headroom = 0.0;
    problem.min_interval = 0.0;
    problem.points = Vec::new();
    let mut plan = Plan::given(problem, traj);
    plan.solve_time = clock.elapsed();
    Ok(plan)
}

/// Plans (or reads), simulates and checks `scenario`.
pub fn run(scenario: Scenario) -> Result<Run, RunError> {
    run_observed(scenario, |_, _| ()).map(|(run, _)| run)
}

/// Plans (or reads), simulates and checks `scenario`; if the trajectory is simulated,
/// `observer` makes, from the scenario and the plan, what sees the simulation's steps as they
/// are made (the recordings), and it is given back.
pub fn run_observed<O: Observer>(
    scenario: Scenario,
    observer: impl FnOnce(&Scenario, &Plan) -> O,
) -> Result<(Run, Option<O>), RunError> {
    if let Some(refused) = scenario.simulation_refusal() {
        return Err(refused.clone().into());
    }
    let plan = trajectory(&scenario)?;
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
        (Some(s), _) => Simulated::Recorded(s),
        (None, Some(why)) => Simulated::NotRun(why),
        (None, None) => Simulated::Disabled,
    };
    let study = scenario.montecarlo.as_ref().map(|mc| {
        study(
            &scenario,
            mc,
            &plan,
            sim.is_some(),
            not_simulated.as_deref(),
        )
    });
    let more = study.as_ref().map_or(Vec::new(), |s| {
        if s.is_shard() {
            // A shard's study is judged when the shards are merged.
            return Vec::new();
        }
        let units = scenario.arm.position_units();
        montecarlo::study::checks(
            &s.settings,
            &s.summary,
            &s.samples,
            &units,
            s.why_none.as_deref(),
        )
    });
    let verdict = check::check(&scenario.checks, &plan, simulated, more);
    Ok((
        Run {
            scenario,
            plan,
            sim,
            not_simulated,
            study,
            verdict,
        },
        made,
    ))
}

/// The Monte Carlo study `mc` of `scenario` along `plan`: its samples (the shard's, with a
/// partition) on every core, if the nominal run was simulated (`simulated`; else none, and
/// `not_simulated` says why).
fn study(
    scenario: &Scenario,
    mc: &montecarlo::MonteCarlo,
    plan: &Plan,
    simulated: bool,
    not_simulated: Option<&str>,
) -> Study {
    let clock = std::time::Instant::now();
    let names = scenario.arm.joint_names();
    let indices = Study::indices(mc, mc.partition);
    let steps = simulate::control_steps(&scenario.sim, plan.trajectory.duration()).unwrap_or(0);
    let work = simulate::plant_work(&scenario.sim, steps) * indices.len() as f64;
    let (samples, why_none) = if simulated && work > crate::bounds::MAX_STUDY_WORK {
        let shards = (work / crate::bounds::MAX_STUDY_WORK).ceil();
        (
            Vec::new(),
            Some(format!(
                "{} samples of {} units of plant work each are {} units, more than one machine's share of a study may take ({}); spread them over at least {} shards with --partition count:K/N and combine them with armcheck merge",
                indices.len(),
                crate::format::num(work / indices.len() as f64),
                crate::format::num(work),
                crate::format::num(crate::bounds::MAX_STUDY_WORK),
                crate::format::num(shards)
            )),
        )
    } else if simulated {
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        (
            montecarlo::run_samples(mc, scenario, plan, &scenario.checks, &indices, threads),
            None,
        )
    } else {
        let why = not_simulated.unwrap_or("the nominal run was not simulated");
        (
            Vec::new(),
            Some(format!("the nominal run was not simulated ({why})")),
        )
    };
    let summary = montecarlo::summarise(mc, &samples, &names);
    Study {
        settings: mc.clone(),
        partition: mc.partition,
        samples,
        summary,
        why_none,
        wall_time_s: clock.elapsed().as_secs_f64(),
    }
}
