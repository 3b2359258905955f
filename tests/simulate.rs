//! Closed-loop runs of the shipped scenarios: tracking, saturation, verdicts, and the controller
//! and mismatch building blocks.

use std::path::Path;

use armcheck::model::{Arm, Link};
use armcheck::run::{self, Run};
use armcheck::scenario;
use armcheck::simulate::simulation::plant_arm;
use armcheck::simulate::{ComputedTorque, SimSettings};

/// The tracking bound of the acceptance (rad).
const TRACKING_BOUND: f64 = 1e-3;
/// Rounding agreement of two evaluations of the same dynamics (dimensionless).
const DYNAMICS_REL_TOL: f64 = 1e-12;

fn run(path: &str) -> Run {
    run::run(scenario::load(Path::new(path)).unwrap()).unwrap()
}

fn assert_tracks(r: &Run, saturation_expected: bool) {
    let s = &r.sim.as_ref().expect("simulated").summary;
    for (j, e) in s.max_tracking_error.iter().enumerate() {
        assert!(
            *e <= TRACKING_BOUND,
            "{}: joint {}: {e}",
            r.scenario.name,
            j + 1
        );
    }
    assert_eq!(
        s.saturated, saturation_expected,
        "{}: saturation {}",
        r.scenario.name, s.saturated_steps
    );
    assert!(r.verdict.as_expected, "{:?}", r.verdict);
}

#[test]
fn p1_p3_and_headroom_scenarios_track_without_saturation() {
    for name in [
        "p1-2r-three-points",
        "p3-3r-circle",
        "p2-2r-ten-points-headroom",
        "p1-2r-three-points-point-mass-headroom",
    ] {
        let r = run(&format!("scenarios/{name}.toml"));
        assert_tracks(&r, false);
        assert!(r.verdict.passed);
    }
}

#[test]
fn full_torque_plans_track_and_report_their_saturation() {
    for name in ["p2-2r-ten-points", "p1-2r-three-points-point-mass"] {
        let r = run(&format!("scenarios/{name}.toml"));
        assert_tracks(&r, true);
        let sat = r
            .verdict
            .checks
            .iter()
            .find(|c| c.name == "saturation")
            .unwrap();
        assert!(
            sat.message.contains("saturated on") && sat.message.contains("allowed"),
            "{}",
            sat.message
        );
    }
}

#[test]
fn published_plans_fail_naming_the_violated_limit() {
    let cases = [
        ("p1-thesis", "j2: jerk"),
        ("p2-thesis", "j1: torque"),
        ("p2-bianco-piazzi", "j1: torque"),
        ("p3-thesis", "j1: velocity"),
        ("p3-lu-alcpso", "jerk"),
    ];
    for (name, fragment) in cases {
        let r = run(&format!("scenarios/published/{name}.toml"));
        assert!(!r.verdict.passed && r.verdict.as_expected, "{name}");
        // Every limit of every joint is its own check; the broken one fails with the violation.
        let plan = r
            .verdict
            .checks
            .iter()
            .find(|c| !c.passed && c.name.starts_with("plan ") && c.message.contains(fragment))
            .unwrap();
        assert!(plan.joint.is_some() && plan.value.unwrap() > plan.limit.unwrap());
        assert!(
            r.plan
                .verification
                .violations
                .iter()
                .any(|v| v.message.contains(fragment)),
            "{name}: {}",
            plan.message
        );
        assert!(r.sim.is_some(), "{name}: its execution is simulated too");
    }
}

#[test]
fn mismatch_scenarios_behave_as_declared() {
    let ok = run("scenarios/p1-mismatch-tolerated.toml");
    assert!(
        ok.verdict.passed && ok.verdict.as_expected,
        "{:?}",
        ok.verdict
    );
    // The mismatch is felt: worse than the nominal run, within its measured bound.
    let nominal = run("scenarios/p1-2r-three-points.toml");
    let worst = |r: &Run| {
        r.sim
            .as_ref()
            .unwrap()
            .summary
            .max_tracking_error
            .iter()
            .copied()
            .fold(0.0, f64::max)
    };
    assert!(worst(&ok) > 5.0 * worst(&nominal));
    let bad = run("scenarios/p1-mismatch-fails.toml");
    assert!(
        !bad.verdict.passed && bad.verdict.as_expected,
        "{:?}",
        bad.verdict
    );
    let msg = &bad
        .verdict
        .checks
        .iter()
        .find(|c| !c.passed && c.name.contains("tracking"))
        .unwrap()
        .message;
    assert!(
        (msg.starts_with("j1: ") || msg.starts_with("j2: "))
            && msg.contains("rad > 0.001 rad at t = "),
        "{msg}"
    );
}

#[test]
fn computed_torque_is_the_model_formula() {
    // τ = M(q)(q̈_d + Kd ė + Kp e) + C(q, q̇) q̇ + G(q), against the assembled matrices.
    let sc = scenario::load(Path::new("scenarios/p2-2r-ten-points.toml")).unwrap();
    let (omega, zeta) = (30.0, 0.8);
    let ctl = ComputedTorque::new(&sc.arm, omega, zeta, None);
    let (q, qd) = ([0.3, 1.1], [0.5, -0.7]);
    let (q_d, qd_d, qdd_d) = ([0.31, 1.09], [0.45, -0.6], [2.0, -3.0]);
    let cmd = ctl.command(&q, &qd, &q_d, &qd_d, &qdd_d);
    let m = sc.arm.mass_matrix(&q);
    let c = sc.arm.coriolis(&q, &qd);
    let g = sc.arm.gravity_torque(&q);
    for r in 0..2 {
        let a: Vec<f64> = (0..2)
            .map(|j| {
                qdd_d[j] + 2.0 * zeta * omega * (qd_d[j] - qd[j]) + omega * omega * (q_d[j] - q[j])
            })
            .collect();
        let expected = m[(r, 0)] * a[0] + m[(r, 1)] * a[1] + c[r] + g[r];
        assert!((cmd.commanded[r] - expected).abs() <= DYNAMICS_REL_TOL * expected.abs().max(1.0));
    }
    let limited = ComputedTorque::new(&sc.arm, omega, zeta, Some(&[1.0, 1.0]));
    let cmd = limited.command(&q, &qd, &q_d, &qd_d, &qdd_d);
    assert!(cmd.saturated && cmd.applied.iter().all(|t| t.abs() <= 1.0));
}

#[test]
fn payload_moves_the_last_link_centre_of_mass_and_inertia() {
    let arm = Arm::planar(
        vec![Link {
            length: 1.0,
            mass: 2.0,
            com: 0.5,
            inertia: 0.1,
        }],
        9.81,
    );
    let mut sim = SimSettings::new(1);
    sim.payload = 2.0;
    sim.mass_scale = vec![1.0];
    let p = plant_arm(&arm, &sim);
    let b = &p.joints[0].body;
    assert!((b.mass - 4.0).abs() < DYNAMICS_REL_TOL && (b.com[0] - 0.75).abs() < DYNAMICS_REL_TOL);
    assert!(b.com[1] == 0.0 && b.com[2] == 0.0);
    // Inertia about the joint axis is preserved: I_c + m c² = 0.1 + 2 (0.25) + 2 (1) = 2.6.
    let izz = b.inertia[2][2];
    assert!((izz + b.mass * b.com[0] * b.com[0] - 2.6).abs() < DYNAMICS_REL_TOL);
    // About the link's own axis the point masses add nothing.
    assert!((b.inertia[0][0] - 0.1).abs() < DYNAMICS_REL_TOL);
}

#[test]
fn runs_are_deterministic() {
    let a = run("scenarios/p1-mismatch-tolerated.toml");
    let b = run("scenarios/p1-mismatch-tolerated.toml");
    assert_eq!(
        a.sim.as_ref().unwrap().record,
        b.sim.as_ref().unwrap().record
    );
}

/// Records what an observer is shown: each step's index and its entries at that moment.
#[derive(Default)]
struct Seen {
    steps: Vec<usize>,
    rows: Vec<Vec<f64>>,
}

fn row(r: &armcheck::simulate::SimRecord, k: usize) -> Vec<f64> {
    let mut v = vec![r.time[k], f64::from(u8::from(r.saturated[k]))];
    for s in r.planned.iter().chain(&r.simulated) {
        v.extend([s.position[k], s.velocity[k], s.acceleration[k]]);
    }
    for series in [&r.feedforward, &r.commanded, &r.applied, &r.error] {
        v.extend(series.iter().map(|j| j[k]));
    }
    v
}

impl armcheck::simulate::Observer for Seen {
    fn step(&mut self, record: &armcheck::simulate::SimRecord, k: usize) {
        self.steps.push(k);
        self.rows.push(row(record, k));
    }
}

#[test]
fn observers_see_every_step_once_in_order_and_final() {
    // What streams out during the run (the MCAP recording) must be what the record ends with,
    // simulated accelerations included (they are known one step late).
    let (r, seen) = run::run_observed(
        scenario::load(Path::new("scenarios/p1-mismatch-fails.toml")).unwrap(),
        |_, _| Seen::default(),
    )
    .unwrap();
    let seen = seen.expect("simulated");
    let rec = &r.sim.as_ref().unwrap().record;
    assert_eq!(seen.steps, (0..rec.time.len()).collect::<Vec<_>>());
    for (k, shown) in seen.rows.iter().enumerate() {
        assert_eq!(shown, &row(rec, k), "step {k}");
    }
    // Simulated accelerations are the velocity differences over each step, the last repeated.
    let dt = 1.0 / r.scenario.sim.control_rate;
    for s in &rec.simulated {
        let (v, a) = (&s.velocity, &s.acceleration);
        assert_eq!(a.len(), v.len());
        for k in 0..v.len() - 1 {
            assert_eq!(a[k], (v[k + 1] - v[k]) / dt, "step {k}");
        }
        assert_eq!(a[v.len() - 1], a[v.len() - 2]);
    }
    // An unsimulated run makes no observer.
    let mut sc = scenario::load(Path::new("scenarios/p1-2r-three-points.toml")).unwrap();
    sc.sim.enabled = false;
    let (r, seen) = run::run_observed(sc, |_, _| Seen::default()).unwrap();
    assert!(r.sim.is_none() && seen.is_none());
}

/// How close the default run's max tracking error must be to the substep-converged one
/// (relative; the acceptance is 10 %, measured below 0.5 %).
const CONVERGED_REL_TOL: f64 = 0.1;

/// How many times its stated integration error the default figure may be off from the
/// converged one (the estimate is measured within 10 % of the true error).
const UNCERTAINTY_COVERAGE: f64 = 2.0;

/// Substeps (of the coarsest run) of the reference: the extrapolated error falls as 1/k², so
/// it is 64 times closer to converged than the default.
const REFERENCE_SUBSTEPS: usize = 8;

#[test]
fn tracking_error_is_the_arms_not_the_integrators() {
    // Regression: a single first-order Rapier run at 4 substeps reported 4-6.5x the true
    // tracking error (P1 7.0e-5 rad vs 1.6e-5). Now the default figure is within 10 % of the
    // substep-converged one, and its stated integration error covers the difference.
    for name in [
        "p1-2r-three-points",
        "p2-2r-ten-points",
        "p3-3r-circle",
        "p1-mismatch-tolerated",
        "p1-mismatch-fails",
    ] {
        let path = format!("scenarios/{name}.toml");
        let sc = scenario::load(Path::new(&path)).unwrap();
        let mut fine = sc.clone();
        fine.sim.substeps = REFERENCE_SUBSTEPS;
        let default = run::run(sc).unwrap();
        let reference = run::run(fine).unwrap();
        let (d, r) = (
            &default.sim.as_ref().unwrap().summary,
            &reference.sim.as_ref().unwrap().summary,
        );
        for j in 0..d.max_tracking_error.len() {
            let (got, want) = (d.max_tracking_error[j], r.max_tracking_error[j]);
            let off = (got - want).abs();
            eprintln!(
                "{name} joint {}: default {got:.6e}, converged {want:.6e} rad ({:.3} %), stated integration error {:.2e}",
                j + 1,
                100.0 * off / want,
                d.integration_error[j]
            );
            assert!(off <= CONVERGED_REL_TOL * want, "{name} joint {}", j + 1);
            assert!(
                off <= UNCERTAINTY_COVERAGE * d.integration_error[j] + 1e-3 * want,
                "{name} joint {}: off by {off:.2e}, stated {:.2e}",
                j + 1,
                d.integration_error[j]
            );
        }
    }
}

/// Natural frequency (rad/s) at which P1's computed-torque loop at 1 kHz goes unstable
/// without torque limits: measured stable at 800, diverging at 0.144 s at 900.
const UNSTABLE_NATURAL_FREQUENCY: f64 = 900.0;

#[test]
fn a_diverging_run_ends_where_it_diverges_and_states_no_figure() {
    // The loop blows up some way into the run (a later chunk of control steps than the
    // first): the run must end there, every step before it recorded and shown, and nothing
    // it could not compute given as a number.
    let mut sc = scenario::load(Path::new("scenarios/p1-2r-three-points.toml")).unwrap();
    sc.limits.torque = None;
    sc.sim.natural_frequency = UNSTABLE_NATURAL_FREQUENCY;
    let (r, seen) = run::run_observed(sc.clone(), |_, _| Seen::default()).unwrap();
    let sim = r.sim.as_ref().expect("simulated");
    let (s, rec) = (&sim.summary, &sim.record);
    let t = s.diverged_at.expect("the loop diverges");
    let dt = 1.0 / sc.sim.control_rate;
    assert!(t > 0.1 && t < 1.0, "diverged at {t} s");
    assert_eq!(rec.time.len(), (t / dt).round() as usize, "steps recorded");
    assert!(rec.time.iter().all(|x| *x < t));
    let seen = seen.expect("simulated");
    assert_eq!(seen.steps, (0..rec.time.len()).collect::<Vec<_>>());
    for figures in [
        &s.max_tracking_error,
        &s.rms_tracking_error,
        &s.final_error,
        &s.integration_error,
    ] {
        assert!(figures.iter().all(|v| v.is_nan()), "{figures:?}");
    }
    assert!(!r.verdict.passed, "{:?}", r.verdict);
    // The same run again: the same steps, to the bit.
    let again = run::run(sc).unwrap();
    assert_eq!(again.sim.as_ref().unwrap().record, *rec);
    assert_eq!(again.sim.as_ref().unwrap().summary.diverged_at, Some(t));
}

#[test]
fn a_delay_applies_each_command_that_many_steps_late() {
    // [sim] delay = d: the torque applied over step k is the one commanded at step k - d (the
    // first command until then), so the record's applied series is the commanded one shifted.
    let mut sc = scenario::load(Path::new("scenarios/p1-2r-three-points.toml")).unwrap();
    let traj = armcheck::plan::plan(&sc).unwrap().trajectory;
    let nominal = armcheck::simulate::simulate(&sc, &traj).unwrap();
    for d in [1, 3] {
        sc.sim.delay = d;
        let r = armcheck::simulate::simulate(&sc, &traj).unwrap().record;
        for j in 0..2 {
            let (commanded, applied) = (&r.commanded[j], &r.applied[j]);
            for k in 0..applied.len() {
                // Below its torque limit (40 N m) nothing is clamped.
                assert_eq!(
                    applied[k],
                    commanded[k.saturating_sub(d)],
                    "delay {d} step {k}"
                );
            }
        }
        // The latency costs tracking: the error grows with it.
        let s = armcheck::simulate::simulate(&sc, &traj).unwrap().summary;
        assert!(
            s.max_tracking_error[1] > nominal.summary.max_tracking_error[1],
            "delay {d}: {:?} vs {:?}",
            s.max_tracking_error,
            nominal.summary.max_tracking_error
        );
    }
}
