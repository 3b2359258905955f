//! One closed-loop run: the controller drives the plant through the plan at the control rate
//! (zero-order hold), then holds the last point for the settle time.
//!
//! The plant is the scenario's arm with the `[sim]` mismatch applied (mass and inertia scales,
//! a tip payload) and friction; the controller sees measurements with seeded Gaussian noise and
//! uses the scenario's (nominal) arm. Every control step is recorded: planned and simulated
//! joint states, feedforward (inverse dynamics of the plan), commanded and applied torques,
//! tracking error. Simulated accelerations are differences of the simulated velocities over
//! each control step (Rapier reports no q̈).

use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::model::{Arm, Link};
use crate::plan::Trajectory;
use crate::scenario::Scenario;
use crate::simulate::controller::ComputedTorque;
use crate::simulate::plant::Plant;
use crate::simulate::settings::SimSettings;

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
    /// Rapier substeps per control step.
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
#[derive(Clone, Debug)]
pub struct SimReport {
    /// Summary.
    pub summary: SimSummary,
    /// Record.
    pub record: SimRecord,
}

/// The plant's arm: the model with the scenario's mismatch applied.
pub fn plant_arm(model: &Arm, sim: &SimSettings) -> Arm {
    let mut links: Vec<Link> = model
        .links
        .iter()
        .enumerate()
        .map(|(i, l)| Link {
            mass: l.mass * sim.mass_scale[i],
            inertia: l.inertia * sim.inertia_scale[i],
            ..l.clone()
        })
        .collect();
    if sim.payload > 0.0 {
        let last = links.last_mut().expect("an arm has a link");
        let (m, p) = (last.mass, sim.payload);
        let com = (m * last.com + p * last.length) / (m + p);
        // Parallel-axis theorem for the link and the point mass about the new centre of mass.
        last.inertia += m * (last.com - com).powi(2) + p * (last.length - com).powi(2);
        last.com = com;
        last.mass = m + p;
    }
    Arm {
        links,
        gravity: model.gravity,
    }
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

/// Runs the closed loop of `scenario` along `traj`.
pub fn simulate(scenario: &Scenario, traj: &Trajectory<f64>) -> SimReport {
    simulate_observed(scenario, traj, &mut ())
}

/// Runs the closed loop of `scenario` along `traj`, showing `observer` every step as it is made
/// (recordings stream from there while the simulation runs).
pub fn simulate_observed(
    scenario: &Scenario,
    traj: &Trajectory<f64>,
    observer: &mut dyn Observer,
) -> SimReport {
    let clock = Instant::now();
    let sim = &scenario.sim;
    let model = &scenario.arm;
    let n = model.num_joints();
    let dt = 1.0 / sim.control_rate;
    let plan_time = traj.duration();
    let duration = plan_time + sim.settle_time;
    let steps = (duration / dt).round() as usize + 1;
    let start = traj.at_time(0.0);
    let q0: Vec<f64> = (0..n).map(|j| start.q[j] + sim.initial_offset[j]).collect();
    let mut plant = Plant::new(&plant_arm(model, sim), &q0, &vec![0.0; n], dt, sim.substeps);
    let controller = ComputedTorque::new(
        model,
        sim.natural_frequency,
        sim.damping_ratio,
        scenario.limits.torque.as_deref(),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(sim.seed);
    let noise_q = Normal::new(0.0, sim.position_noise).expect("validated standard deviation");
    let noise_v = Normal::new(0.0, sim.velocity_noise).expect("validated standard deviation");

    let series = || JointSeries {
        position: Vec::with_capacity(steps),
        velocity: Vec::with_capacity(steps),
        acceleration: Vec::with_capacity(steps),
    };
    let per_joint = || vec![Vec::with_capacity(steps); n];
    let mut rec = SimRecord {
        time: Vec::with_capacity(steps),
        planned: (0..n).map(|_| series()).collect(),
        simulated: (0..n).map(|_| series()).collect(),
        feedforward: per_joint(),
        commanded: per_joint(),
        applied: per_joint(),
        error: per_joint(),
        saturated: Vec::with_capacity(steps),
    };
    let mut ff = vec![0.0; n];
    let (mut q, mut qd, mut qm, mut qdm, mut torque) = (
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
    );
    for k in 0..steps {
        let t = k as f64 * dt;
        // After the plan, hold its last point at rest.
        let desired = traj.at_time(t.min(plan_time));
        plant.state_into(&mut q, &mut qd);
        for j in 0..n {
            qm[j] = q[j] + sample(&noise_q, &mut rng);
            qdm[j] = qd[j] + sample(&noise_v, &mut rng);
        }
        let cmd = controller.command(&qm, &qdm, &desired.q, &desired.qd, &desired.qdd);
        model.inverse_dynamics(&desired.q, &desired.qd, &desired.qdd, &mut ff);
        // Friction in the plant opposes its true velocity.
        for j in 0..n {
            let coulomb = if qd[j] == 0.0 {
                0.0
            } else {
                sim.coulomb_friction[j] * qd[j].signum()
            };
            torque[j] = cmd.applied[j] - sim.viscous_friction[j] * qd[j] - coulomb;
        }
        rec.time.push(t);
        for j in 0..n {
            rec.planned[j].position.push(desired.q[j]);
            rec.planned[j].velocity.push(desired.qd[j]);
            rec.planned[j].acceleration.push(desired.qdd[j]);
            let s = &mut rec.simulated[j];
            s.position.push(q[j]);
            // The previous step's acceleration: the velocity difference over it.
            if let Some(&v) = s.velocity.last() {
                s.acceleration.push((qd[j] - v) / dt);
            }
            s.velocity.push(qd[j]);
            rec.feedforward[j].push(ff[j]);
            rec.commanded[j].push(cmd.commanded[j]);
            rec.applied[j].push(cmd.applied[j]);
            rec.error[j].push(desired.q[j] - q[j]);
        }
        rec.saturated.push(cmd.saturated);
        if k > 0 {
            observer.step(&rec, k - 1);
        }
        plant.step(&torque);
    }
    // The last step has no next velocity: its acceleration repeats the one before.
    for s in &mut rec.simulated {
        let last = s.acceleration.last().copied().unwrap_or(0.0);
        s.acceleration.push(last);
    }
    observer.step(&rec, steps - 1);
    let wall = clock.elapsed();
    SimReport {
        summary: summarise(&rec, sim, plan_time, duration, wall),
        record: rec,
    }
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
            if e[k].abs() > best.value {
                best = Extreme {
                    value: e[k].abs(),
                    time: rec.time[k],
                };
            }
        }
        max_at.push(best);
        rms.push((sum / in_plan.max(1) as f64).sqrt());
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
            .map(|e| e.last().map_or(0.0, |v| v.abs()))
            .collect(),
        max_abs_torque: rec
            .applied
            .iter()
            .map(|t| t.iter().fold(0.0, |m: f64, v| m.max(v.abs())))
            .collect(),
        saturated: saturated_steps > 0,
        saturated_steps,
        first_saturation: rec.saturated.iter().position(|&s| s).map(|k| rec.time[k]),
        wall_time_s: wall.as_secs_f64(),
        real_time_factor: duration / wall.as_secs_f64().max(1e-12),
    }
}
