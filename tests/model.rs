//! The arm model against closed forms and physical identities.

use armcheck::model::{Arm, Link};
use nalgebra::DVector;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Agreement of two evaluations of the same rigid-body quantity, relative to its scale
/// (dimensionless): both are a few dozen floating-point operations.
const DYNAMICS_REL_TOL: f64 = 1e-12;
/// Power balance by central differences of the kinetic energy with step [`ENERGY_FD_STEP`]:
/// truncation error O(step²) relative (dimensionless).
const POWER_REL_TOL: f64 = 1e-6;
/// Step of the central difference of the kinetic energy (s).
const ENERGY_FD_STEP: f64 = 1e-5;

fn two_link(m: [f64; 2], l: [f64; 2], d: [f64; 2], i: [f64; 2], gravity: f64) -> Arm {
    Arm::planar(
        (0..2)
            .map(|k| Link {
                length: l[k],
                mass: m[k],
                com: d[k],
                inertia: i[k],
            })
            .collect(),
        gravity,
    )
}

/// The closed-form planar 2R model of problems.md: M(q), C(q, q̇) q̇ and G(q).
fn closed_form(arm: &Arm, q: [f64; 2], qd: [f64; 2]) -> ([[f64; 2]; 2], [f64; 2], [f64; 2]) {
    let links = arm.planar.as_ref().expect("a planar arm");
    let (a, b) = (&links[0], &links[1]);
    let (m1, m2, l1, d1, d2, i1, i2) =
        (a.mass, b.mass, a.length, a.com, b.com, a.inertia, b.inertia);
    let c2 = q[1].cos();
    let m11 = m1 * d1 * d1 + i1 + m2 * (l1 * l1 + d2 * d2 + 2.0 * l1 * d2 * c2) + i2;
    let m12 = m2 * (d2 * d2 + l1 * d2 * c2) + i2;
    let m22 = m2 * d2 * d2 + i2;
    let h = m2 * l1 * d2 * q[1].sin();
    let coriolis = [
        -h * qd[1] * qd[1] - 2.0 * h * qd[0] * qd[1],
        h * qd[0] * qd[0],
    ];
    let g = -arm.gravity[1];
    let g2 = m2 * d2 * g * (q[0] + q[1]).cos();
    let gravity = [(m1 * d1 + m2 * l1) * g * q[0].cos() + g2, g2];
    ([[m11, m12], [m12, m22]], coriolis, gravity)
}

fn assert_close(a: f64, b: f64, scale: f64, what: &str) {
    assert!(
        (a - b).abs() <= DYNAMICS_REL_TOL * scale.max(1.0),
        "{what}: {a} vs {b}"
    );
}

fn check_against_closed_form(arm: &Arm, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..200 {
        let q = [rng.random_range(-3.2..3.2), rng.random_range(-3.2..3.2)];
        let qd = [rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0)];
        let (m, c, g) = closed_form(arm, q, qd);
        let mm = arm.mass_matrix(&q);
        let cc = arm.coriolis(&q, &qd);
        let gg = arm.gravity_torque(&q);
        let scale = m[0][0].abs() * 25.0 + g[0].abs();
        for r in 0..2 {
            for k in 0..2 {
                assert_close(mm[(r, k)], m[r][k], scale, "mass matrix");
            }
            assert_close(cc[r], c[r], scale, "Coriolis/centrifugal");
            assert_close(gg[r], g[r], scale, "gravity");
        }
    }
}

#[test]
fn rnea_equals_closed_form_2r_distributed_mass() {
    // P1's links (thesis Table 3.1), with gravity on to exercise G as well.
    let arm = two_link(
        [30.0, 19.2],
        [0.30, 0.32],
        [0.15, 0.16],
        [0.225, 0.16],
        9.81,
    );
    check_against_closed_form(&arm, 1);
}

#[test]
fn rnea_equals_closed_form_2r_point_masses() {
    // P2: point masses at the link ends (the thesis's equation 3.2), vertical plane.
    let arm = two_link([2.0, 1.0], [4.0, 1.5], [4.0, 1.5], [0.0, 0.0], 9.81);
    check_against_closed_form(&arm, 2);
}

#[test]
fn forward_dynamics_inverts_inverse_dynamics() {
    let arm = random_arm(&mut ChaCha8Rng::seed_from_u64(3), 4, 9.81);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for _ in 0..100 {
        let q: Vec<f64> = (0..4).map(|_| rng.random_range(-3.0..3.0)).collect();
        let qd: Vec<f64> = (0..4).map(|_| rng.random_range(-3.0..3.0)).collect();
        let qdd: Vec<f64> = (0..4).map(|_| rng.random_range(-10.0..10.0)).collect();
        let mut tau = vec![0.0; 4];
        arm.inverse_dynamics(&q, &qd, &qdd, &mut tau);
        let back = arm
            .forward_dynamics(&q, &qd, &tau)
            .expect("positive definite");
        for k in 0..4 {
            assert!(
                (back[k] - qdd[k]).abs() <= DYNAMICS_REL_TOL * 1e3,
                "joint {k}: {} vs {}",
                back[k],
                qdd[k]
            );
        }
    }
}

#[test]
fn kinetic_energy_equals_quadratic_form_of_mass_matrix() {
    let arm = random_arm(&mut ChaCha8Rng::seed_from_u64(5), 5, 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for _ in 0..100 {
        let q: Vec<f64> = (0..5).map(|_| rng.random_range(-3.0..3.0)).collect();
        let qd = DVector::from_iterator(5, (0..5).map(|_| rng.random_range(-3.0..3.0)));
        let quadratic = 0.5 * qd.dot(&(arm.mass_matrix(&q) * &qd));
        let direct = arm.kinetic_energy(&q, qd.as_slice());
        assert_close(quadratic, direct, direct, "kinetic energy");
    }
}

#[test]
fn power_balance_along_random_motions() {
    // d(KE)/dt = q̇ · (τ - G) for τ from inverse dynamics (gravity is the only other force).
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for n in 1..=4 {
        let arm = random_arm(&mut rng, n, 9.81);
        let coeffs: Vec<[f64; 4]> = (0..n)
            .map(|_| std::array::from_fn(|_| rng.random_range(-1.0..1.0)))
            .collect();
        // q_j(t) = c0 + c1 t + c2 t² + c3 sin(3 t)
        let q = |t: f64| -> Vec<f64> {
            coeffs
                .iter()
                .map(|c| c[0] + c[1] * t + c[2] * t * t + c[3] * (3.0 * t).sin())
                .collect()
        };
        let qd = |t: f64| -> Vec<f64> {
            coeffs
                .iter()
                .map(|c| c[1] + 2.0 * c[2] * t + 3.0 * c[3] * (3.0 * t).cos())
                .collect()
        };
        let qdd = |t: f64| -> Vec<f64> {
            coeffs
                .iter()
                .map(|c| 2.0 * c[2] - 9.0 * c[3] * (3.0 * t).sin())
                .collect()
        };
        for k in 0..20 {
            let t = 0.1 * k as f64;
            let mut tau = vec![0.0; n];
            arm.inverse_dynamics(&q(t), &qd(t), &qdd(t), &mut tau);
            let g = arm.gravity_torque(&q(t));
            let power: f64 = (0..n).map(|j| qd(t)[j] * (tau[j] - g[j])).sum();
            let h = ENERGY_FD_STEP;
            let dke = (arm.kinetic_energy(&q(t + h), &qd(t + h))
                - arm.kinetic_energy(&q(t - h), &qd(t - h)))
                / (2.0 * h);
            let scale = power.abs().max(arm.kinetic_energy(&q(t), &qd(t)));
            assert!(
                (dke - power).abs() <= POWER_REL_TOL * scale.max(1.0),
                "n = {n}, t = {t}: dKE/dt {dke} vs power {power}"
            );
        }
    }
}

#[test]
fn gravity_torque_is_gradient_of_potential_energy() {
    let arm = random_arm(&mut ChaCha8Rng::seed_from_u64(8), 3, 9.81);
    let q = [0.3, -1.1, 0.7];
    let g = arm.gravity_torque(&q);
    for j in 0..3 {
        let mut qp = q;
        let mut qm = q;
        qp[j] += ENERGY_FD_STEP;
        qm[j] -= ENERGY_FD_STEP;
        let dv = (arm.potential_energy(&qp) - arm.potential_energy(&qm)) / (2.0 * ENERGY_FD_STEP);
        assert!(
            (dv - g[j]).abs() <= POWER_REL_TOL * g[j].abs().max(1.0),
            "joint {j}: dV/dq {dv} vs G {}",
            g[j]
        );
    }
}

#[test]
fn forward_kinematics_of_a_known_pose() {
    // P3's arm at its first point should put the tip at (4.0, 0) m (problems.md), to the
    // 2-decimal precision of the published angles.
    const PUBLISHED_POSE_TOL: f64 = 5e-3; // m
    let arm = Arm::planar(
        [2.08, 2.08, 0.43]
            .iter()
            .map(|&length| Link {
                length,
                mass: 1.0,
                com: length / 2.0,
                inertia: 0.0,
            })
            .collect(),
        0.0,
    );
    let q: Vec<f64> = [30.0f64, -49.03, -38.27]
        .iter()
        .map(|d| d.to_radians())
        .collect();
    let tip = arm.tip_position(&q);
    assert!(
        (tip[0] - 4.0).abs() < PUBLISHED_POSE_TOL && tip[1].abs() < PUBLISHED_POSE_TOL,
        "tip {tip:?}"
    );
    assert_eq!(arm.joint_positions(&q).len(), 4);
}

fn random_arm(rng: &mut ChaCha8Rng, n: usize, gravity: f64) -> Arm {
    Arm::planar(
        (0..n)
            .map(|_| {
                let length = rng.random_range(0.2..2.0);
                Link {
                    length,
                    mass: rng.random_range(0.5..20.0),
                    com: rng.random_range(0.0..length),
                    inertia: rng.random_range(0.0..2.0),
                }
            })
            .collect(),
        gravity,
    )
}

proptest! {
    #[test]
    fn mass_matrix_is_symmetric_positive_definite(
        seed in any::<u64>(),
        n in 1usize..6,
        q in prop::collection::vec(-4.0f64..4.0, 6),
    ) {
        let arm = random_arm(&mut ChaCha8Rng::seed_from_u64(seed), n, 9.81);
        let m = arm.mass_matrix(&q[..n]);
        for r in 0..n {
            for k in 0..n {
                prop_assert!((m[(r, k)] - m[(k, r)]).abs() <= DYNAMICS_REL_TOL * m.amax().max(1.0));
            }
        }
        let eig = m.symmetric_eigen();
        prop_assert!(eig.eigenvalues.iter().all(|&l| l > 0.0), "eigenvalues {:?}", eig.eigenvalues);
    }
}
