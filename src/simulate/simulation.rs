//! One closed-loop run: the controller drives the plant through the plan at the control rate
//! (zero-order hold), then holds the last point for the settle time.
//!
//! The plant is the scenario's arm with the `[sim]` mismatch applied (mass and inertia scales,
//! a tip payload) and friction; the controller sees measurements with seeded Gaussian noise and
//! uses the scenario's (nominal) arm. Every control step is recorded: planned and simulated
//! joint states, feedforward (inverse dynamics of the plan), commanded and applied torques,
//! tracking error. Simulated accelerations are differences of the simulated velocities over
//! each control step (Rapier reports no q̈).
//!
//! **The arm, not the integrator.** Rapier's multibody integrator is first order in its
//! substep, so one run's tracking error is mostly the integrator's own. Every run is therefore
//! made three times side by side, at `k`, `2k` and `3k` substeps per control step (same
//! controller, same noise). With `q(n) = q* + A/n + B/n² + ...` (first order in the substep
//! `dt/n`), the simulated state reported is the Richardson extrapolation of the two finer
//! runs, `R = 3 q(3k) - 2 q(2k) = q* - B/6k²`, which cancels the first-order error; the two
//! coarser give `R' = 2 q(2k) - q(k) = q* - B/2k²`, so `|R - R'| / 2` estimates what is left. That estimate is reported per joint (`integration_error`, the largest
//! over the plan): the numerical uncertainty of the tracking figures. Torques are the finest
//! run's. A state that stops being finite ends the run there (`diverged_at`); nothing
//! non-finite is fed to the plant.

use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::bounds;
use crate::format;
use crate::model::{Arm, Body};
use crate::simulate::controller::ComputedTorque;
use crate::simulate::plant::Plant;
use crate::simulate::settings::SimSettings;
use crate::trajectory::{ArmState, Trajectory};

/// Position (rad), velocity (rad/s) and acceleration (rad/s²) of one joint at every control step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointSeries {
    /// Positions.
    pub position: Vec<f64>,
    /// Velocities.
    pub velocity: Vec<f64>,
    /// Accelerations.
    pub acceleration: Vec<f64>,
}

/// Everything recorded in a run, one entry per control step; per-joint vectors are indexed
/// `[joint][step]`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SimRecord {
    /// Time of each control step (s).
    pub time: Vec<f64>,
    /// The plan.
    pub planned: Vec<JointSeries>,
    /// The plant.
    pub simulated: Vec<JointSeries>,
    /// Inverse dynamics of the plan on the model (N m).
    pub feedforward: Vec<Vec<f64>>,
    /// Controller output (N m).
    pub commanded: Vec<Vec<f64>>,
    /// Actuator output, after saturation (N m).
    pub applied: Vec<Vec<f64>>,
    /// Tracking error, planned - simulated position (rad).
    pub error: Vec<Vec<f64>>,
    /// Whether the actuators saturated at the step.
    pub saturated: Vec<bool>,
}

/// The largest |value| of a joint's series and when.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Extreme {
    /// max |value|.
    pub value: f64,
    /// Time (s).
    pub time: f64,
}

/// Summary of a run (SI).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SimSummary {
    /// Control rate (Hz).
    pub control_rate: f64,
    /// Rapier substeps per control step of the coarsest run (the others have 2x and 3x).
    pub substeps: usize,
    /// Simulated time (s): the plan's T plus the settle time.
    pub duration: f64,
    /// Control steps.
    pub steps: usize,
    /// Per joint, max |tracking error| while the plan runs (rad).
    pub max_tracking_error: Vec<f64>,
    /// Per joint, where that maximum is.
    pub max_tracking_error_at: Vec<Extreme>,
    /// Per joint, RMS tracking error while the plan runs (rad).
    pub rms_tracking_error: Vec<f64>,
    /// Per joint, |error| at the end of the settle time (rad).
    pub final_error: Vec<f64>,
    /// Per joint, max |applied torque| (N m).
    pub max_abs_torque: Vec<f64>,
    /// Per joint, the estimated integration error of the reported (extrapolated) state while
    /// the plan runs (rad): max |R - R'| / 2 over the control steps (module docs). It bounds
    /// how far the tracking figures may be from the substep-converged ones.
    pub integration_error: Vec<f64>,
    /// Time (s) from which the plant's state was not finite, if it diverged; the run stops
    /// there and every figure it could not compute is NaN (`null`).
    pub diverged_at: Option<f64>,
    /// Whether the actuators ever saturated.
    pub saturated: bool,
    /// Control steps with saturation.
    pub saturated_steps: usize,
    /// First time of saturation (s).
    pub first_saturation: Option<f64>,
    /// Wall time of the simulation (s): not deterministic.
    pub wall_time_s: f64,
    /// Simulated time over wall time: not deterministic.
    pub real_time_factor: f64,
}

/// A run: its summary and its record.
#[derive(Clone, Debug, PartialEq)]
pub struct SimReport {
    /// Summary.
    pub summary: SimSummary,
    /// Record.
    pub record: SimRecord,
}

/// The plant's arm: the model with the scenario's mismatch applied. The payload is a point
/// mass at the tip, merged into the last body (parallel-axis theorem).
pub fn plant_arm(model: &Arm, sim: &SimSettings) -> Arm {
    let mut arm = model.clone();
    for (i, joint) in arm.joints.iter_mut().enumerate() {
        joint.body.mass *= sim.mass_scale[i];
        for row in &mut joint.body.inertia {
            for x in row.iter_mut() {
                *x *= sim.inertia_scale[i];
            }
        }
    }
    if sim.payload > 0.0 {
        let tip = nalgebra::Isometry3::translation(arm.tip[0], arm.tip[1], arm.tip[2]);
        let payload = Body {
            mass: sim.payload,
            ..Body::NONE
        };
        let last = &mut arm.joints.last_mut().expect("an arm has a joint").body;
        *last = last.with(&payload, &tip);
    }
    // The planar description no longer describes the plant's bodies.
    arm.planar = None;
    arm
}

/// Sees each control step of a run as soon as it is complete, in order: the step's entries of
/// the record are final (its simulated acceleration is known one step later).
pub trait Observer {
    /// Step `k` of `record` is complete.
    fn step(&mut self, record: &SimRecord, k: usize);
}

/// No observer.
impl Observer for () {
    fn step(&mut self, _: &SimRecord, _: usize) {}
}

/// Control steps a run of `duration` s takes at `sim`'s rate, or why it cannot be afforded
/// (too many steps or substeps, or a control period longer than the plan).
pub fn control_steps(sim: &SimSettings, plan_time: f64) -> Result<usize, String> {
    let dt = 1.0 / sim.control_rate;
    if !(plan_time.is_finite() && plan_time >= dt) {
        return Err(format!(
            "the plan lasts {} s, less than one control period ({} s at {} Hz): the controller would never act on it",
            format::num(plan_time),
            format::num(dt),
            format::num(sim.control_rate)
        ));
    }
    let duration = plan_time + sim.settle_time;
    let steps = (duration / dt).round() + 1.0;
    if steps.is_nan() || steps > bounds::MAX_CONTROL_STEPS as f64 {
        return Err(format!(
            "{} s at {} Hz is {} control steps, more than the {} a run may take; lower [sim] control_rate or settle_time",
            format::num(duration),
            format::num(sim.control_rate),
            format::num(steps),
            bounds::MAX_CONTROL_STEPS
        ));
    }
    let substeps = steps * (6 * sim.substeps) as f64;
    let n = sim.mass_scale.len() as f64;
    let work = plant_work(sim, steps as usize);
    if work.is_nan() || work > bounds::MAX_PLANT_WORK {
        return Err(format!(
            "{} control steps at {} + {} + {} substeps are {} plant substeps of a {}-joint arm, more than a run may take ({} substeps x (1 + joints^2/8) at most); lower [sim] substeps or control_rate",
            format::num(steps),
            sim.substeps,
            2 * sim.substeps,
            3 * sim.substeps,
            format::num(substeps),
            n,
            format::num(bounds::MAX_PLANT_WORK)
        ));
    }
    Ok(steps as usize)
}

/// The plant work of a run of `steps` control steps at `sim`'s settings: Rapier substeps of
/// its three integrations together times `1 + joints^2 / 8` (Rapier's cost per substep grows
/// with the square of the joints, its mass matrix), bounded by [`bounds::MAX_PLANT_WORK`] per
/// run and [`bounds::MAX_STUDY_WORK`] per Monte Carlo study.
pub fn plant_work(sim: &SimSettings, steps: usize) -> f64 {
    let n = sim.mass_scale.len() as f64;
    steps as f64 * (6 * sim.substeps) as f64 * (1.0 + n * n / 8.0)
}

/// What the closed loop needs of a scenario: the controller's model, the `[sim]` settings
/// (the plant is the model with their mismatch) and the actuators' torque limits (the scenario
/// loader's `Scenario` is one; the closed loop knows nothing of files).
pub trait Simulating {
    /// The arm as modelled (the controller's; the plant's before the mismatch).
    fn model(&self) -> &Arm;
    /// The simulation settings.
    fn sim_settings(&self) -> &SimSettings;
    /// Per joint, where the actuators saturate (N m, or N), if limited.
    fn torque_limits(&self) -> Option<&[f64]>;
}

/// Runs the closed loop of `scenario` along `traj`.
pub fn simulate(scenario: &impl Simulating, traj: &Trajectory) -> Result<SimReport, String> {
    simulate_observed(scenario, traj, &mut ())
}

/// One plant and its controller's buffers.
struct Loop {
    plant: Plant,
    q: Vec<f64>,
    qd: Vec<f64>,
    qm: Vec<f64>,
    qdm: Vec<f64>,
    acc: Vec<f64>,
    commanded: Vec<f64>,
    applied: Vec<f64>,
    torque: Vec<f64>,
    /// Per joint, the friction as damping at this step (N m s/rad, N s/m).
    damping: Vec<f64>,
    /// The commands computed but not yet applied (`[sim] delay` of them once the run has
    /// started), oldest first, each with whether it saturated; and spare buffers for them.
    in_flight: std::collections::VecDeque<(Vec<f64>, bool)>,
    spare: Vec<Vec<f64>>,
    /// Whether the loop has stopped: it advances no further.
    stopped: bool,
}

/// What one run did in the control steps of a chunk: per step, the state before it, the
/// torque applied over it and the controller's command, each series `n` values a step.
#[derive(Default)]
struct Steps {
    n: usize,
    q: Vec<f64>,
    qd: Vec<f64>,
    torque: Vec<f64>,
    commanded: Vec<f64>,
    applied: Vec<f64>,
    saturated: Vec<bool>,
}

/// One step of [`Steps`].
struct Step<'a> {
    q: &'a [f64],
    qd: &'a [f64],
    torque: &'a [f64],
    commanded: &'a [f64],
    applied: &'a [f64],
    saturated: bool,
}

impl Steps {
    fn with_capacity(n: usize, steps: usize) -> Self {
        let series = || Vec::with_capacity(n * steps);
        Self {
            n,
            q: series(),
            qd: series(),
            torque: series(),
            commanded: series(),
            applied: series(),
            saturated: Vec::with_capacity(steps),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn push(
        &mut self,
        q: &[f64],
        qd: &[f64],
        torque: &[f64],
        commanded: &[f64],
        applied: &[f64],
        saturated: bool,
    ) {
        self.q.extend_from_slice(q);
        self.qd.extend_from_slice(qd);
        self.torque.extend_from_slice(torque);
        self.commanded.extend_from_slice(commanded);
        self.applied.extend_from_slice(applied);
        self.saturated.push(saturated);
    }

    /// Step `c`, if the run made it.
    fn get(&self, c: usize) -> Option<Step<'_>> {
        let saturated = *self.saturated.get(c)?;
        let at = c * self.n..(c + 1) * self.n;
        Some(Step {
            q: &self.q[at.clone()],
            qd: &self.qd[at.clone()],
            torque: &self.torque[at.clone()],
            commanded: &self.commanded[at.clone()],
            applied: &self.applied[at],
            saturated,
        })
    }
}

/// What every run sees in one control step: the plan's desired state and the noise sample.
struct StepInput {
    desired: ArmState<f64>,
    noise: Vec<[f64; 2]>,
}

/// Control steps per chunk: a run advances a chunk at a time, on whichever thread is free.
const CHUNK: usize = 128;

/// How many chunks a run may be ahead of the last recorded one (bounds the memory held).
const LOOKAHEAD: usize = 4;

/// Below this speed (rad/s, m/s) Coulomb friction acts as viscous stiction: the damping
/// `f / COULOMB_VELOCITY` holds a joint whose applied torque is under `f` creeping at most
/// `COULOMB_VELOCITY` times that torque's fraction of `f`.
pub const COULOMB_VELOCITY: f64 = 1e-4;

impl Loop {
    /// Advances this run through `inputs` (one control step each) and returns what it did
    /// at each. It stops at the first step whose state or torque is not finite: that step is
    /// the last returned, and the loop advances no further.
    fn run_chunk(
        &mut self,
        inputs: &[StepInput],
        controller: &ComputedTorque<'_>,
        sim: &SimSettings,
    ) -> Steps {
        let n = self.q.len();
        let mut steps = Steps::with_capacity(n, inputs.len());
        if self.stopped {
            return steps;
        }
        for input in inputs {
            self.plant.state_into(&mut self.q, &mut self.qd);
            if !(bounded(&self.q) && bounded(&self.qd)) {
                let nan = vec![f64::NAN; n];
                steps.push(&self.q, &self.qd, &nan, &nan, &nan, false);
                self.stopped = true;
                return steps;
            }
            for j in 0..n {
                self.qm[j] = self.q[j] + input.noise[j][0];
                self.qdm[j] = self.qd[j] + input.noise[j][1];
            }
            let d = &input.desired;
            let saturated = controller.command_into(
                &self.qm,
                &self.qdm,
                &d.q,
                &d.qd,
                &d.qdd,
                &mut self.acc,
                &mut self.commanded,
                &mut self.applied,
            );
            let saturated = self.delayed(sim.delay, saturated);
            // Friction in the plant opposes its true velocity, as damping Rapier integrates
            // implicitly: viscous `c`, and Coulomb `f` as the damping `f / max(|q̇|, v_s)`
            // (`f sign q̇` above [`COULOMB_VELOCITY`], a stiff viscous stiction below it). An
            // explicit `f sign q̇` on a light link flips its velocity every step: stiction then
            // rings, or the run diverges (URDF wrists with 1 N m of friction on 1e-4 kg m²).
            let mut friction = false;
            for j in 0..n {
                let (c, f) = (sim.viscous_friction[j], sim.coulomb_friction[j]);
                self.damping[j] = c + if f > 0.0 {
                    f / self.qd[j].abs().max(COULOMB_VELOCITY)
                } else {
                    0.0
                };
                friction |= self.damping[j] != 0.0;
                self.torque[j] = self.applied[j] - self.damping[j] * self.qd[j];
            }
            if friction {
                self.plant.set_damping(&self.damping);
            }
            steps.push(
                &self.q,
                &self.qd,
                &self.torque,
                &self.commanded,
                &self.applied,
                saturated,
            );
            if !self.torque.iter().all(|x| x.is_finite()) {
                self.stopped = true;
                return steps;
            }
            self.plant.step(&self.applied);
        }
        steps
    }

    /// With a latency of `delay` steps, swaps the command just computed (`applied`, and
    /// whether it saturated) for the one computed `delay` steps ago, which is what acts now;
    /// before the first command arrives, the one of the first step acts.
    fn delayed(&mut self, delay: usize, saturated: bool) -> bool {
        if delay == 0 {
            return saturated;
        }
        let copies = if self.in_flight.is_empty() {
            delay + 1
        } else {
            1
        };
        for _ in 0..copies {
            let mut buffer = self.spare.pop().unwrap_or_default();
            buffer.clone_from(&self.applied);
            self.in_flight.push_back((buffer, saturated));
        }
        let (acting, was_saturated) = self
            .in_flight
            .pop_front()
            .expect("a command was just queued");
        self.applied.copy_from_slice(&acting);
        self.spare.push(acting);
        was_saturated
    }
}

/// The desired states and noise samples of the run, drawn chunk by chunk in step order (one
/// noise sample per joint and step, the same for every run).
struct Inputs<'a> {
    traj: &'a Trajectory,
    dt: f64,
    steps: usize,
    rng: ChaCha8Rng,
    noise_q: Normal<f64>,
    noise_v: Normal<f64>,
    /// Per chunk drawn so far, its inputs until the chunk is recorded.
    chunks: Vec<Option<Arc<Vec<StepInput>>>>,
}

impl Inputs<'_> {
    /// The inputs of chunk `c`, drawing every chunk up to it first.
    fn chunk(&mut self, c: usize) -> Arc<Vec<StepInput>> {
        let (n, plan_time) = (self.traj.num_joints(), self.traj.duration());
        while self.chunks.len() <= c {
            let first = self.chunks.len() * CHUNK;
            let drawn = (first..(first + CHUNK).min(self.steps))
                .map(|k| {
                    let t = k as f64 * self.dt;
                    StepInput {
                        // After the plan, hold its last point at rest.
                        desired: self.traj.at_time(t.min(plan_time)),
                        noise: (0..n)
                            .map(|_| {
                                [
                                    sample(&self.noise_q, &mut self.rng),
                                    sample(&self.noise_v, &mut self.rng),
                                ]
                            })
                            .collect(),
                    }
                })
                .collect();
            self.chunks.push(Some(Arc::new(drawn)));
        }
        self.chunks[c]
            .clone()
            .expect("a chunk's inputs are kept until it is recorded")
    }
}

/// The work of a run's three loops, shared by the threads that advance them.
struct Schedule<'a> {
    inputs: Inputs<'a>,
    /// Per run (k, 2k, 3k substeps): its loop while no thread advances it, and the next chunk
    /// it runs.
    loops: [(Option<Loop>, usize); 3],
    /// Per chunk not yet recorded (from `recorded` on), what each run did in it.
    made: std::collections::VecDeque<[Option<Steps>; 3]>,
    /// Chunks recorded.
    recorded: usize,
    chunks: usize,
    /// The run has ended (diverged): nothing more is advanced.
    ended: bool,
}

impl Schedule<'_> {
    /// The next chunk to advance, if one may start now: that of the run furthest behind (the
    /// finest of those, the longest work, on a tie), taking its loop and the chunk's inputs.
    fn take_work(&mut self) -> Option<(usize, usize, Loop, Arc<Vec<StepInput>>)> {
        if self.ended {
            return None;
        }
        let limit = (self.recorded + LOOKAHEAD).min(self.chunks);
        let r = (0..3)
            .rev()
            .filter(|&r| self.loops[r].0.is_some() && self.loops[r].1 < limit)
            .min_by_key(|&r| self.loops[r].1)?;
        let c = self.loops[r].1;
        let lp = self.loops[r].0.take().expect("filtered on a free loop");
        Some((r, c, lp, self.inputs.chunk(c)))
    }

    /// Run `r` made chunk `c`.
    fn put_work(&mut self, r: usize, c: usize, lp: Loop, steps: Steps) {
        self.loops[r] = (Some(lp), c + 1);
        let i = c - self.recorded;
        while self.made.len() <= i {
            self.made.push_back([None, None, None]);
        }
        self.made[i][r] = Some(steps);
    }

    /// The next chunk to record, if all three runs have made it: its first step, inputs and
    /// the runs' steps.
    fn take_made(&mut self) -> Option<(usize, Arc<Vec<StepInput>>, [Steps; 3])> {
        if self.made.front()?.iter().any(Option::is_none) {
            return None;
        }
        let [a, b, c] = self.made.pop_front()?.map(|s| s.expect("checked"));
        let chunk = self.recorded;
        let inputs = self.inputs.chunks[chunk]
            .take()
            .expect("a chunk's inputs are kept until it is recorded");
        self.recorded += 1;
        Some((chunk * CHUNK, inputs, [a, b, c]))
    }

    /// Whether every run has made every chunk.
    fn all_made(&self) -> bool {
        self.loops.iter().all(|(_, next)| *next >= self.chunks)
    }
}

/// Advances the runs' chunks until none is left, as one of the threads sharing `schedule`.
/// With `record`, this thread also records each chunk once all three runs have made it (so
/// the observer is only called here); returns when everything is recorded or the run ended.
fn work(
    schedule: &Mutex<Schedule<'_>>,
    wake: &Condvar,
    controller: &ComputedTorque<'_>,
    sim: &SimSettings,
    mut record: Option<(&mut Combiner<'_>, &mut dyn Observer)>,
) {
    let lock = || schedule.lock().unwrap_or_else(|e| e.into_inner());
    // Declared before the lock's guard, so dropped after it.
    let _end = EndOnUnwind { schedule, wake };
    let mut s = lock();
    loop {
        if let Some((combiner, observer)) = &mut record
            && let Some((first, inputs, runs)) = s.take_made()
        {
            drop(s);
            let [a, b, c] = &runs;
            let go_on = combiner.chunk(first, &inputs, [a, b, c], &mut **observer);
            s = lock();
            if !go_on || s.recorded == s.chunks {
                s.ended = true;
                wake.notify_all();
                return;
            }
            // Room for the runs to move ahead.
            wake.notify_all();
            continue;
        }
        if let Some((r, c, mut lp, inputs)) = s.take_work() {
            drop(s);
            let steps = lp.run_chunk(&inputs, controller, sim);
            s = lock();
            s.put_work(r, c, lp, steps);
            wake.notify_all();
            continue;
        }
        // No more work will come (the recording thread returns when the last chunk is
        // recorded, above).
        if s.ended || (record.is_none() && s.all_made()) {
            return;
        }
        s = wake.wait(s).unwrap_or_else(|e| e.into_inner());
    }
}

/// Ends the schedule if its thread unwinds (a panic in a run or the observer), so that the
/// other threads stop waiting for work that will never come; the panic then reaches the
/// caller ([`advance`]).
struct EndOnUnwind<'a, 'b> {
    schedule: &'a Mutex<Schedule<'b>>,
    wake: &'a Condvar,
}

impl Drop for EndOnUnwind<'_, '_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            let mut s = self.schedule.lock().unwrap_or_else(|e| e.into_inner());
            s.ended = true;
            self.wake.notify_all();
        }
    }
}

/// Advances and records every chunk of `schedule` on `threads` threads (this one, which
/// records, and `threads - 1` helpers; one is enough). A panic on any thread ends them all and
/// is resumed here.
fn advance(
    schedule: &Mutex<Schedule<'_>>,
    controller: &ComputedTorque<'_>,
    sim: &SimSettings,
    combiner: &mut Combiner<'_>,
    observer: &mut dyn Observer,
    threads: usize,
) {
    let wake = Condvar::new();
    std::thread::scope(|scope| {
        let helpers: Vec<_> = (1..threads)
            .map(|_| scope.spawn(|| work(schedule, &wake, controller, sim, None)))
            .collect();
        work(schedule, &wake, controller, sim, Some((combiner, observer)));
        for helper in helpers {
            if let Err(panic) = helper.join() {
                std::panic::resume_unwind(panic);
            }
        }
    });
}

/// Threads for a run's three loops: one per loop where the machine has the cores, else as
/// many as it has (two when it does not say). On two cores a third thread only adds switching.
pub fn threads() -> usize {
    std::thread::available_parallelism()
        .map_or(2, |n| n.get())
        .clamp(1, 3)
}

/// The record of a run, built chunk by chunk from the three runs' steps.
struct Combiner<'a> {
    model: &'a Arm,
    dt: f64,
    plan_time: f64,
    rec: SimRecord,
    /// The extrapolated state of the current step.
    q: Vec<f64>,
    qd: Vec<f64>,
    /// Feedforward of the current step.
    ff: Vec<f64>,
    integration_error: Vec<f64>,
    diverged_at: Option<f64>,
}

impl Combiner<'_> {
    /// Records the chunk starting at step `first`: the inputs every run saw and what each run
    /// (k, 2k, 3k substeps) did. Returns whether the run goes on: it ends at the first step a
    /// run could not make or made non-finite.
    fn chunk(
        &mut self,
        first: usize,
        inputs: &[StepInput],
        runs: [&Steps; 3],
        observer: &mut dyn Observer,
    ) -> bool {
        let n = self.q.len();
        let (q, qd, rec) = (&mut self.q, &mut self.qd, &mut self.rec);
        for (c, input) in inputs.iter().enumerate() {
            let k = first + c;
            let t = k as f64 * self.dt;
            let desired = &input.desired;
            let [Some(cs), Some(ms), Some(fs)] = runs.map(|r| r.get(c)) else {
                // A run stopped before this step: it failed at an earlier one, handled there.
                self.diverged_at = Some(t);
                return false;
            };
            for j in 0..n {
                q[j] = 3.0 * fs.q[j] - 2.0 * ms.q[j];
                qd[j] = 3.0 * fs.qd[j] - 2.0 * ms.qd[j];
            }
            if ![&cs, &ms, &fs]
                .iter()
                .all(|s| bounded(s.q) && bounded(s.qd))
            {
                self.diverged_at = Some(t);
                return false;
            }
            if t <= self.plan_time + 1e-12 {
                for j in 0..n {
                    let coarser = 2.0 * ms.q[j] - cs.q[j];
                    self.integration_error[j] =
                        self.integration_error[j].max((q[j] - coarser).abs() / 2.0);
                }
            }
            if ![&cs, &ms, &fs]
                .iter()
                .all(|s| s.torque.iter().all(|x| x.is_finite()))
            {
                self.diverged_at = Some(t);
                return false;
            }
            self.model
                .inverse_dynamics(&desired.q, &desired.qd, &desired.qdd, &mut self.ff);
            rec.time.push(t);
            for j in 0..n {
                rec.planned[j].position.push(desired.q[j]);
                rec.planned[j].velocity.push(desired.qd[j]);
                rec.planned[j].acceleration.push(desired.qdd[j]);
                let s = &mut rec.simulated[j];
                s.position.push(q[j]);
                // The previous step's acceleration: the velocity difference over it.
                if let Some(&v) = s.velocity.last() {
                    s.acceleration.push((qd[j] - v) / self.dt);
                }
                s.velocity.push(qd[j]);
                rec.feedforward[j].push(self.ff[j]);
                // The finest run's command is the one recorded.
                rec.commanded[j].push(fs.commanded[j]);
                rec.applied[j].push(fs.applied[j]);
                rec.error[j].push(desired.q[j] - q[j]);
            }
            rec.saturated.push(fs.saturated);
            if k > 0 {
                observer.step(rec, k - 1);
            }
        }
        true
    }
}

/// Runs the closed loop of `scenario` along `traj`, showing `observer` every step as it is made
/// (recordings stream from there while the simulation runs). Fails, before anything runs, when
/// the run cannot be afforded ([`control_steps`]).
///
/// The three runs (k, 2k, 3k substeps) share only the desired states and the noise samples, so
/// they advance a chunk of control steps at a time on up to three threads (as many as the
/// machine has cores), each thread taking the run that is furthest behind (their work differs
/// 1 : 1.6 : 2.2, so no fixed split of three runs over two threads balances). This thread
/// records each chunk once all three have made it. Every number is what one thread would
/// compute, whatever the number of threads.
pub fn simulate_observed(
    scenario: &impl Simulating,
    traj: &Trajectory,
    observer: &mut dyn Observer,
) -> Result<SimReport, String> {
    simulate_loops(scenario, traj, observer, threads(), |_, l| l)
}

/// [`simulate`] on `threads` threads (a Monte Carlo study runs each sample on one, and the
/// samples side by side): the same run whatever `threads` is.
pub fn simulate_on(
    scenario: &impl Simulating,
    traj: &Trajectory,
    threads: usize,
) -> Result<SimReport, String> {
    simulate_loops(scenario, traj, &mut (), threads, |_, l| l)
}

/// [`simulate_observed`] on `threads` threads, with each run's loop passed through `adjust`
/// (with the run's index) before it starts: the tests' way to break one.
fn simulate_loops(
    scenario: &impl Simulating,
    traj: &Trajectory,
    observer: &mut dyn Observer,
    threads: usize,
    adjust: impl Fn(usize, Loop) -> Loop,
) -> Result<SimReport, String> {
    let clock = Instant::now();
    let sim = scenario.sim_settings();
    let model = scenario.model();
    let n = model.num_joints();
    let dt = 1.0 / sim.control_rate;
    let plan_time = traj.duration();
    let duration = plan_time + sim.settle_time;
    let steps = control_steps(sim, plan_time)?;
    let start = traj.at_time(0.0);
    let q0: Vec<f64> = (0..n).map(|j| start.q[j] + sim.initial_offset[j]).collect();
    let plant_model = plant_arm(model, sim);
    let new_loop = |substeps: usize| Loop {
        plant: Plant::new(&plant_model, &q0, &vec![0.0; n], dt, substeps),
        q: vec![0.0; n],
        qd: vec![0.0; n],
        qm: vec![0.0; n],
        qdm: vec![0.0; n],
        acc: vec![0.0; n],
        commanded: vec![0.0; n],
        applied: vec![0.0; n],
        torque: vec![0.0; n],
        damping: vec![0.0; n],
        in_flight: Default::default(),
        spare: Vec::new(),
        stopped: false,
    };
    let controller = ComputedTorque::new(
        model,
        sim.natural_frequency,
        sim.damping_ratio,
        scenario.torque_limits(),
    );
    // The same run at k, 2k and 3k substeps.
    let k = sim.substeps;
    let schedule = Mutex::new(Schedule {
        inputs: Inputs {
            traj,
            dt,
            steps,
            rng: ChaCha8Rng::seed_from_u64(sim.seed),
            noise_q: Normal::new(0.0, sim.position_noise).map_err(|e| e.to_string())?,
            noise_v: Normal::new(0.0, sim.velocity_noise).map_err(|e| e.to_string())?,
            chunks: Vec::new(),
        },
        loops: [0, 1, 2].map(|r| (Some(adjust(r, new_loop((r + 1) * k))), 0)),
        made: Default::default(),
        recorded: 0,
        chunks: steps.div_ceil(CHUNK),
        ended: false,
    });

    let series = || JointSeries {
        position: Vec::with_capacity(steps),
        velocity: Vec::with_capacity(steps),
        acceleration: Vec::with_capacity(steps),
    };
    let per_joint = || vec![Vec::with_capacity(steps); n];
    let mut combiner = Combiner {
        model,
        dt,
        plan_time,
        rec: SimRecord {
            time: Vec::with_capacity(steps),
            planned: (0..n).map(|_| series()).collect(),
            simulated: (0..n).map(|_| series()).collect(),
            feedforward: per_joint(),
            commanded: per_joint(),
            applied: per_joint(),
            error: per_joint(),
            saturated: Vec::with_capacity(steps),
        },
        q: vec![0.0; n],
        qd: vec![0.0; n],
        ff: vec![0.0; n],
        integration_error: vec![0.0; n],
        diverged_at: None,
    };
    advance(
        &schedule,
        &controller,
        sim,
        &mut combiner,
        observer,
        threads,
    );
    let Combiner {
        mut rec,
        integration_error,
        diverged_at,
        ..
    } = combiner;
    // The last step has no next velocity: its acceleration repeats the one before.
    for s in &mut rec.simulated {
        let last = s.acceleration.last().copied().unwrap_or(0.0);
        if s.acceleration.len() < s.velocity.len() {
            s.acceleration.push(last);
        }
    }
    if !rec.time.is_empty() {
        observer.step(&rec, rec.time.len() - 1);
    }
    let wall = clock.elapsed();
    let mut summary = summarise(&rec, sim, plan_time, duration, wall);
    summary.integration_error = integration_error;
    summary.diverged_at = diverged_at;
    if diverged_at.is_some() {
        // What the run could not reach is unknown, not zero.
        for v in summary
            .max_tracking_error
            .iter_mut()
            .chain(&mut summary.rms_tracking_error)
            .chain(&mut summary.final_error)
            .chain(&mut summary.integration_error)
        {
            *v = f64::NAN;
        }
        for e in &mut summary.max_tracking_error_at {
            e.value = f64::NAN;
        }
    }
    Ok(SimReport {
        summary,
        record: rec,
    })
}

/// A joint angle (rad) or velocity (rad/s) beyond this counts as diverged.
const DIVERGED: f64 = 1e9;

/// Whether every value of a state is finite and within [`DIVERGED`].
fn bounded(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite() && x.abs() <= DIVERGED)
}

fn sample(d: &Normal<f64>, rng: &mut ChaCha8Rng) -> f64 {
    if d.std_dev() > 0.0 {
        d.sample(rng)
    } else {
        0.0
    }
}

fn summarise(
    rec: &SimRecord,
    sim: &SimSettings,
    plan_time: f64,
    duration: f64,
    wall: Duration,
) -> SimSummary {
    let n = rec.error.len();
    let in_plan = rec
        .time
        .iter()
        .take_while(|&&t| t <= plan_time + 1e-12)
        .count();
    let mut max_at = Vec::with_capacity(n);
    let mut rms = Vec::with_capacity(n);
    for e in &rec.error {
        let mut best = Extreme {
            value: 0.0,
            time: 0.0,
        };
        let mut sum = 0.0;
        for k in 0..in_plan {
            sum += e[k] * e[k];
            if best.value.is_nan() {
                continue;
            }
            if e[k].is_nan() || e[k].abs() > best.value {
                best = Extreme {
                    value: e[k].abs(),
                    time: rec.time[k],
                };
            }
        }
        max_at.push(best);
        rms.push(if in_plan == 0 {
            f64::NAN
        } else {
            (sum / in_plan as f64).sqrt()
        });
    }
    let saturated_steps = rec.saturated.iter().filter(|&&s| s).count();
    SimSummary {
        control_rate: sim.control_rate,
        substeps: sim.substeps,
        duration,
        steps: rec.time.len(),
        max_tracking_error: max_at.iter().map(|e| e.value).collect(),
        max_tracking_error_at: max_at,
        rms_tracking_error: rms,
        final_error: rec
            .error
            .iter()
            .map(|e| e.last().map_or(f64::NAN, |v| v.abs()))
            .collect(),
        max_abs_torque: rec
            .applied
            .iter()
            .map(|t| t.iter().fold(0.0, |m: f64, v| m.max(v.abs())))
            .collect(),
        integration_error: Vec::new(),
        diverged_at: None,
        saturated: saturated_steps > 0,
        saturated_steps,
        first_saturation: rec.saturated.iter().position(|&s| s).map(|k| rec.time[k]),
        wall_time_s: wall.as_secs_f64(),
        real_time_factor: duration / wall.as_secs_f64().max(1e-12),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An observer that panics at step `at`.
    struct PanicAt(usize);

    impl Observer for PanicAt {
        fn step(&mut self, _: &SimRecord, k: usize) {
            assert!(k < self.0, "the observer fails at step {k}");
        }
    }

    fn p1() -> (crate::scenario::Scenario, Trajectory) {
        let sc = crate::scenario::load(std::path::Path::new("scenarios/p1-2r-three-points.toml"))
            .expect("shipped scenario loads");
        let traj = crate::plan::plan(&sc).expect("plans").trajectory;
        (sc, traj)
    }

    fn message(panic: Box<dyn std::any::Any + Send>) -> String {
        panic
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default()
    }

    /// How long the test waits for the runs to end (s) before calling it a hang: they take
    /// about 0.2 s.
    const HANG_S: u64 = 60;

    #[test]
    fn a_panic_on_either_thread_ends_the_run_with_that_panic() {
        let (done, ended) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            panics_end_the_run();
            let _ = done.send(());
        });
        match ended.recv_timeout(std::time::Duration::from_secs(HANG_S)) {
            Ok(()) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                panic!("the runs hung: no end after {HANG_S} s")
            }
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                panic!("an assertion failed (its message is above)")
            }
        }
    }

    fn panics_end_the_run() {
        // Whichever thread a run is on (the schedule decides), a panic in it or in the
        // observer must reach the caller with its message, not leave the other thread
        // waiting for ever.
        let (sc, traj) = p1();
        for (threads, broken) in (1..=3).flat_map(|t| (0..3).map(move |b| (t, b))) {
            let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                simulate_loops(&sc, &traj, &mut (), threads, |r, mut l| {
                    if r == broken {
                        // Too short for the arm's state: the run panics at its first step.
                        l.q = vec![0.0; 1];
                    }
                    l
                })
            }));
            let panic = run.expect_err("the broken run panics");
            assert!(
                message(panic).contains("out of"),
                "run {broken} on {threads} threads"
            );
        }
        for at in [0, 1, 3 * CHUNK + 7] {
            let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                simulate_observed(&sc, &traj, &mut PanicAt(at))
            }));
            let panic = run.expect_err("the observer panics");
            assert!(message(panic).contains("the observer fails"), "step {at}");
        }
        // Unbroken, the same run completes.
        assert!(simulate_loops(&sc, &traj, &mut (), 2, |_, l| l).is_ok());
    }

    #[test]
    fn every_number_of_threads_gives_the_same_run() {
        // The schedule decides which thread advances which run when; the record must not
        // depend on it. A 6-joint URDF arm (three runs of unequal cost) and P1.
        let ur5e = crate::scenario::load(std::path::Path::new("scenarios/ur5e-six-points.toml"))
            .expect("shipped scenario loads");
        let ur5e_traj = crate::plan::plan(&ur5e).expect("plans").trajectory;
        let (p1, p1_traj) = p1();
        for (sc, traj) in [(&p1, &p1_traj), (&ur5e, &ur5e_traj)] {
            let run = |threads| {
                let mut r = simulate_loops(sc, traj, &mut (), threads, |_, l| l).expect("runs");
                (r.summary.wall_time_s, r.summary.real_time_factor) = (0.0, 0.0);
                r
            };
            let one = run(1);
            assert!(one.record.time.len() > 1000, "{}", sc.name);
            for threads in [2, 3] {
                assert!(
                    run(threads) == one,
                    "{}: {threads} threads differ from one",
                    sc.name
                );
            }
        }
    }
}
