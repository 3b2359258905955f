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
fn gravity_compensation_holds_2r_and_3r_still() {
    hold(&arm("p2-2r-ten-points"), &[0.4, 1.2]);
    let mut a3 = arm("p3-3r-circle");
    a3.gravity = 9.81;
    hold(&a3, &[0.5, -0.9, -0.7]);
}
