//! The Rapier plant against the analytic model: mass matrix, gravity compensation, and open-loop
//! motion against a fine-step RK4 integration of the model.

use std::path::Path;

use armcheck::model::Arm;
use armcheck::scenario;
use armcheck::simulate::Plant;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Rapier's mass matrix (from body Jacobians) against the model's M(q) (dimensionless, relative
/// to the largest entry).
const MASS_MATRIX_REL_TOL: f64 = 1e-9;
/// Drift of an arm held by its gravity torques over [`HOLD_TIME`] (rad).
const HOLD_DRIFT_TOL: f64 = 1e-9;
const HOLD_TIME: f64 = 1.0;

fn arm(name: &str) -> Arm {
    scenario::load(Path::new(&format!("scenarios/{name}.toml")))
        .unwrap()
        .arm
}

fn check_mass_matrix(arm: &Arm, seed: u64) {
    let n = arm.num_joints();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut plant = Plant::new(arm, &vec![0.0; n], &vec![0.0; n], 1e-3, 4);
    for _ in 0..100 {
        let q: Vec<f64> = (0..n).map(|_| rng.random_range(-3.1..3.1)).collect();
        plant.set_state(&q, &vec![0.0; n]);
        let (qr, _) = plant.state();
        for j in 0..n {
            assert!(
                (qr[j] - q[j]).abs() < 1e-12,
                "state read-back: {qr:?} vs {q:?}"
            );
        }
        let rapier = plant.mass_matrix();
        let model = arm.mass_matrix(&q);
        let scale = model.amax();
        for r in 0..n {
            for c in 0..n {
                assert!(
                    (rapier[(r, c)] - model[(r, c)]).abs() <= MASS_MATRIX_REL_TOL * scale,
                    "q = {q:?}: Rapier {rapier} model {model}"
                );
            }
        }
    }
}

#[test]
fn rapier_mass_matrix_equals_model_2r() {
    check_mass_matrix(&arm("p1-2r-three-points"), 1);
    check_mass_matrix(&arm("p2-2r-ten-points"), 2);
}

#[test]
fn rapier_mass_matrix_equals_model_3r() {
    check_mass_matrix(&arm("p3-3r-circle"), 3);
}

fn hold(arm: &Arm, q: &[f64]) {
    let n = arm.num_joints();
    let dt = 1e-3;
    let mut plant = Plant::new(arm, q, &vec![0.0; n], dt, 4);
    for _ in 0..(HOLD_TIME / dt) as usize {
        let (qs, _) = plant.state();
        let g = arm.gravity_torque(&qs);
        plant.step(g.as_slice());
    }
    let (qs, _) = plant.state();
    for j in 0..n {
        assert!(
            (qs[j] - q[j]).abs() <= HOLD_DRIFT_TOL,
            "joint {j} drifted {:e} rad",
            qs[j] - q[j]
        );
    }
}

#[test]
fn rapier_mass_matrix_equals_model_for_every_shipped_urdf_arm() {
    for (k, name) in [
        "puma560-five-points",
        "stanford-five-points",
        "ur5e-six-points",
        "p1-2r-three-points-urdf",
        "puma560-with-its-motors",
    ]
    .iter()
    .enumerate()
    {
        check_mass_matrix(&arm(name), 10 + k as u64);
    }
    check_mass_matrix(&p3_from_urdf(), 20);
}

#[test]
fn gravity_compensation_holds_every_shipped_urdf_arm_still() {
    hold(
        &arm("puma560-five-points"),
        &[0.3, 0.8, -2.4, 0.4, 0.5, 0.2],
    );
    hold(
        &arm("stanford-five-points"),
        &[0.2, 0.6, 0.7, 0.3, 0.4, 0.1],
    );
    hold(&arm("ur5e-six-points"), &[0.4, -1.2, 1.5, -1.8, -1.4, 0.6]);
    let mut p1 = arm("p1-2r-three-points-urdf");
    p1.gravity = [0.0, 0.0, -9.81];
    hold(&p1, &[0.4, 1.2]);
    let mut p3 = p3_from_urdf();
    p3.gravity = [0.0, -9.81, 0.0];
    hold(&p3, &[0.5, -0.9, -0.7]);
}

/// P3's arm from its URDF (its scenario plans from TOML).
fn p3_from_urdf() -> Arm {
    let text = std::fs::read_to_string("scenarios/arms/p3-3r.urdf").unwrap();
    armcheck::model::urdf::chain(&text, &Default::default())
        .unwrap()
        .arm
}

#[test]
fn gravity_compensation_holds_2r_and_3r_still() {
    hold(&arm("p2-2r-ten-points"), &[0.4, 1.2]);
    let mut a3 = arm("p3-3r-circle");
    a3.gravity = [0.0, -9.81, 0.0];
    hold(&a3, &[0.5, -0.9, -0.7]);
}

/// Open loop: the plan's feedforward torques (zero-order hold at 1 kHz) on Rapier plants at
/// `substeps` and on a fine-step RK4 integration of the analytic model; returns the largest
/// difference over `horizon` (rad) between RK4 and the plants' angles combined with `weights`
/// (one plant with weight 1: that plant; Richardson: 3 q(3) - 2 q(2)).
fn open_loop_divergence(name: &str, substeps: &[usize], weights: &[f64], horizon: f64) -> f64 {
    use armcheck::plan;
    let sc = scenario::load(Path::new(&format!("scenarios/{name}.toml"))).unwrap();
    let traj = plan::plan(&sc).unwrap().trajectory;
    let n = sc.num_joints();
    let dt = 1e-3;
    let start = traj.at_time(0.0);
    let mut plants: Vec<Plant> = substeps
        .iter()
        .map(|&k| Plant::new(&sc.arm, &start.q, &vec![0.0; n], dt, k))
        .collect();
    let (mut q, mut qd) = (start.q.to_vec(), vec![0.0; n]);
    let mut tau = vec![0.0; n];
    let mut worst = 0.0f64;
    let fine = 100; // RK4 steps per control step
    let h = dt / fine as f64;
    let f = |q: &[f64], qd: &[f64], tau: &[f64]| sc.arm.forward_dynamics(q, qd, tau).unwrap();
    for k in 0..(horizon / dt).round() as usize {
        let d = traj.at_time(k as f64 * dt);
        sc.arm.inverse_dynamics(&d.q, &d.qd, &d.qdd, &mut tau);
        for plant in &mut plants {
            plant.step(&tau);
        }
        for _ in 0..fine {
            let add = |a: &[f64], b: &[f64], s: f64| -> Vec<f64> {
                a.iter().zip(b).map(|(x, y)| x + s * y).collect()
            };
            let k1v = f(&q, &qd, &tau);
            let k1q = qd.clone();
            let (q2, v2) = (add(&q, &k1q, h / 2.0), add(&qd, k1v.as_slice(), h / 2.0));
            let k2v = f(&q2, &v2, &tau);
            let (q3, v3) = (add(&q, &v2, h / 2.0), add(&qd, k2v.as_slice(), h / 2.0));
            let k3v = f(&q3, &v3, &tau);
            let (q4, v4) = (add(&q, &v3, h), add(&qd, k3v.as_slice(), h));
            let k4v = f(&q4, &v4, &tau);
            for j in 0..n {
                q[j] += h / 6.0 * (k1q[j] + 2.0 * v2[j] + 2.0 * v3[j] + v4[j]);
                qd[j] += h / 6.0 * (k1v[j] + 2.0 * k2v[j] + 2.0 * k3v[j] + k4v[j]);
            }
        }
        let states: Vec<Vec<f64>> = plants.iter().map(|p| p.state().0).collect();
        for j in 0..n {
            let qp: f64 = states.iter().zip(weights).map(|(s, w)| w * s[j]).sum();
            worst = worst.max((qp - q[j]).abs());
        }
    }
    worst
}

/// Open-loop divergence of one plant from RK4 over 0.5 s at 4 substeps (rad); measured
/// 3.6e-4 rad (P1) and 2.7e-4 rad (P2).
const OPEN_LOOP_TOL: f64 = 1e-3;

/// Substeps of the single-plant open-loop check.
const SINGLE_SUBSTEPS: usize = 4;

#[test]
fn rapier_plant_follows_rk4_of_the_model_open_loop() {
    for name in ["p1-2r-three-points", "p2-2r-ten-points"] {
        let k = SINGLE_SUBSTEPS;
        let d = open_loop_divergence(name, &[k], &[1.0], 0.5);
        let d2 = open_loop_divergence(name, &[2 * k], &[1.0], 0.5);
        eprintln!(
            "{name}: open-loop divergence over 0.5 s: {d:.3e} rad at {k} substeps, {d2:.3e} at {}",
            2 * k
        );
        assert!(d <= OPEN_LOOP_TOL, "{name}: {d}");
        // First-order integrator: doubling the substeps roughly halves the divergence.
        assert!(d2 < 0.7 * d && d2 > 0.3 * d, "{name}: {d} -> {d2}");
    }
}

#[test]
fn extrapolated_plant_is_far_closer_to_rk4_than_any_one_run() {
    // What the simulation reports: 3 q(3k) - 2 q(2k) at the default k, against RK4; it must
    // beat a single run at 4x the substeps of the finest run by an order of magnitude.
    use armcheck::simulate::settings::DEFAULT_SUBSTEPS;
    let k = DEFAULT_SUBSTEPS;
    // The PUMA with its drives' armature: the plant's and the model's must be the same one.
    for name in [
        "p1-2r-three-points",
        "p2-2r-ten-points",
        "puma560-with-its-motors",
    ] {
        let extrapolated = open_loop_divergence(name, &[2 * k, 3 * k], &[-2.0, 3.0], 0.5);
        let single = open_loop_divergence(name, &[12 * k], &[1.0], 0.5);
        eprintln!(
            "{name}: open loop over 0.5 s: extrapolated {extrapolated:.3e} rad, one run at {} substeps {single:.3e} rad",
            12 * k
        );
        assert!(
            extrapolated < EXTRAPOLATION_GAIN * single,
            "{name}: {extrapolated} vs {single}"
        );
    }
}

/// How much closer to RK4 the extrapolated plant must be than one run at four times the
/// finest run's substeps (dimensionless).
const EXTRAPOLATION_GAIN: f64 = 0.01;
