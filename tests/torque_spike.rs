//! A torque spike that dense sampling cannot see, caught by the interval certification.
//!
//! A planar 2R arm in a vertical plane: joint 2 spins at a constant 1000 turns per segment, so
//! each of the re-check's 1000 samples per segment sees the same phase of the oscillation its
//! centrifugal and gravity torques put on joint 1 (aliasing), while joint 1 swings out and back
//! and with it the oscillation's amplitude grows (|g e^{i q1} + i l1 ω²|). The sampled torque of
//! joint 1 is smooth and small; between every two samples it peaks far higher, above the limit
//! for less than 1/5000 of the segment each time. The reference here is the textbook point-mass
//! dynamics and its own quintic Hermite, evaluated on a grid 2000 times finer and refined.

use std::path::Path;

use armcheck::check::{self, Simulated};
use armcheck::limits::Quantity;
use armcheck::plan::Plan;
use armcheck::scenario;
use armcheck::tolerance::DENSE_SAMPLES_PER_SEGMENT;
use armcheck::trajectory::{Origin, Waypoints, interpolate};
use armcheck::verify::{Bounded, torque_peaks};

mod common;

const G: f64 = 9.81;
/// Link 1: length, point mass (kg) and its distance from joint 1 (m).
const L1: f64 = 0.2;
const M1: f64 = 0.1;
const C1: f64 = 0.1;
/// Link 2: a point mass at its end.
const M2: f64 = 1.0;
const C2: f64 = 0.4;
/// Joint 1's torque limit (N m): above the sampled maximum (about 11.7), below the true one
/// (about 13.38).
const LIMIT: f64 = 12.5;
/// Duration of the spinning segment (s), of the spin-up and spin-down (s).
const T_MID: f64 = 600.0;
const T_END: f64 = 60.0;
/// Turns of joint 2 in the spinning segment: one per dense sample.
const TURNS: f64 = 1000.0;
/// Joint 2's phase at every dense sample of the spinning segment (rad): a little before the
/// oscillation's zero, so that the samples rise and fall with joint 1 alone.
const PHASE: f64 = -0.05;
/// Joint 1's largest swing in the spinning segment (rad), out and back.
const SWING: f64 = 0.9;
/// Points of the reference grid per segment.
const FINE: usize = 2_000_000;
/// A witness agrees with the reference at its time to this (relative): both evaluate the same
/// closed form, differently rounded.
const SAME_VALUE_REL_TOL: f64 = 1e-9;

/// Quintic Hermite coefficients in the fraction s of a segment of duration `t` from (q, v, a)
/// to (q, v, a).
fn quintic(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 6] {
    let d = b[0] - a[0];
    let (v0, v1) = (a[1] * t, b[1] * t);
    let (a0, a1) = (a[2] * t * t, b[2] * t * t);
    [
        a[0],
        v0,
        a0 / 2.0,
        10.0 * d - 6.0 * v0 - 4.0 * v1 - 1.5 * a0 + 0.5 * a1,
        -15.0 * d + 8.0 * v0 + 7.0 * v1 + 1.5 * a0 - a1,
        6.0 * d - 3.0 * v0 - 3.0 * v1 - 0.5 * a0 + 0.5 * a1,
    ]
}

/// (q, dq/dt, d²q/dt²) of `c` at fraction `s` of a segment of duration `t` (Horner's rule on
/// the polynomial and its two derivatives).
fn eval(c: &[f64; 6], s: f64, t: f64) -> [f64; 3] {
    let (mut q, mut v, mut a) = (0.0, 0.0, 0.0);
    for k in (0..6).rev() {
        q = q * s + c[k];
    }
    for k in (1..6).rev() {
        v = v * s + k as f64 * c[k];
    }
    for k in (2..6).rev() {
        a = a * s + (k * (k - 1)) as f64 * c[k];
    }
    [q, v / t, a / (t * t)]
}

/// Joint 1's torque of the point-mass 2R arm, gravity along -y (the textbook closed form).
fn tau1(q: [f64; 2], v: [f64; 2], a: [f64; 2]) -> f64 {
    let (c2, s2) = (q[1].cos(), q[1].sin());
    let m11 = M1 * C1 * C1 + M2 * (L1 * L1 + C2 * C2 + 2.0 * L1 * C2 * c2);
    let m12 = M2 * (C2 * C2 + L1 * C2 * c2);
    let h = -M2 * L1 * C2 * s2;
    let gravity = (M1 * C1 + M2 * L1) * G * q[0].cos() + M2 * C2 * G * (q[0] + q[1]).cos();
    m11 * a[0] + m12 * a[1] + h * (2.0 * v[0] * v[1] + v[1] * v[1]) + gravity
}

/// The waypoints: from rest, spin up; spin 1000 turns while joint 1 swings out and back (a
/// quintic with equal accelerations at both ends); spin down to rest.
fn waypoints() -> Waypoints {
    let omega = TURNS * std::f64::consts::TAU / T_MID;
    // Joint 1's swing q = (α T²/2)(s² - 2s³ + s⁴) peaks at α T²/32.
    let alpha = 32.0 * SWING / (T_MID * T_MID);
    // The spin-up turns a whole number of times (at half the mean speed), plus the phase.
    let up = (omega * T_END / 2.0 / std::f64::consts::TAU).round() * std::f64::consts::TAU;
    let start = up + PHASE;
    let end = start + TURNS * std::f64::consts::TAU;
    Waypoints {
        time: vec![0.0, T_END, T_END + T_MID, 2.0 * T_END + T_MID],
        positions: vec![
            vec![0.0, 0.0],
            vec![0.0, start],
            vec![0.0, end],
            vec![0.0, end + up],
        ],
        velocities: vec![
            Some(vec![0.0, 0.0]),
            Some(vec![0.0, omega]),
            Some(vec![0.0, omega]),
            Some(vec![0.0, 0.0]),
        ],
        accelerations: vec![
            Some(vec![0.0, 0.0]),
            Some(vec![alpha, 0.0]),
            Some(vec![alpha, 0.0]),
            Some(vec![0.0, 0.0]),
        ],
    }
}

/// The reference: per segment, joint 1's |τ| as a function of the fraction.
fn reference(wp: &Waypoints) -> Vec<impl Fn(f64) -> f64> {
    (0..wp.len() - 1)
        .map(|i| {
            let t = wp.time[i + 1] - wp.time[i];
            let end = |k: usize, j: usize| {
                [
                    wp.positions[k][j],
                    wp.velocities[k].as_ref().unwrap()[j],
                    wp.accelerations[k].as_ref().unwrap()[j],
                ]
            };
            let c = [0, 1].map(|j| quintic(end(i, j), end(i + 1, j), t));
            move |s: f64| {
                let [a, b] = [eval(&c[0], s, t), eval(&c[1], s, t)];
                tau1([a[0], b[0]], [a[1], b[1]], [a[2], b[2]]).abs()
            }
        })
        .collect()
}

/// The largest value of `f` on [lo, hi] around a grid maximum, by golden-section search.
fn golden_max(f: &impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> (f64, f64) {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..200 {
        let (a, b) = (hi - r * (hi - lo), lo + r * (hi - lo));
        if f(a) < f(b) {
            lo = a;
        } else {
            hi = b;
        }
    }
    let s = (lo + hi) / 2.0;
    (f(s), s)
}

#[test]
fn a_spike_between_every_dense_sample_is_caught_by_the_certification() {
    let dir = common::temp_dir("torque-spike");
    let toml = dir.join("spin.toml");
    // The scenario gives the arm and the limits; its path is not used.
    std::fs::write(
        &toml,
        format!(
            r#"name = "spin"
angle_unit = "rad"
[arm]
gravity = {G}
links = [
  {{ length = {L1}, mass = {M1}, com = {C1}, inertia = 0.0 }},
  {{ length = 0.4, mass = {M2}, com = {C2}, inertia = 0.0 }},
]
[path]
points = [[0.0, 0.0], [0.1, 0.1]]
[limits]
torque = [{LIMIT}, 100.0]
"#
        ),
    )
    .unwrap();
    let sc = scenario::load(Path::new(&toml)).unwrap();
    let wp = waypoints();
    let origin = Origin::File {
        path: "spin (built by the test)".into(),
        format: "waypoints".into(),
        points: wp.len(),
        lead_in: false,
    };
    let traj = interpolate(&wp, origin).unwrap();
    let mut problem = sc.problem();
    problem.points = Vec::new();
    let plan = Plan::given(problem, traj);
    let (arm, traj) = (&plan.problem.arm, &plan.trajectory);

    // The reference agrees with armcheck's dynamics where they can be compared point by point.
    let refs = reference(&wp);
    for (i, f) in refs.iter().enumerate() {
        for s in [0.0, 0.123_456, 0.5, 0.987] {
            let ours = armcheck::verify::torque_at(arm, traj, i, s)[0].abs();
            assert!(
                (ours - f(s)).abs() <= SAME_VALUE_REL_TOL * f(s).max(1.0),
                "segment {i} s {s}: armcheck {ours}, reference {}",
                f(s)
            );
        }
    }

    // Dense sampling (the re-check's samples and its refined local maxima) stays below the
    // limit everywhere.
    let dense = (0..traj.num_segments())
        .flat_map(|i| torque_peaks(arm, traj, i, DENSE_SAMPLES_PER_SEGMENT))
        .filter(|p| p.joint == 0)
        .map(|p| p.value)
        .fold(0.0, f64::max);
    assert!(
        dense < LIMIT,
        "the dense samples see {dense} N m: no blind spot to test"
    );

    // The true maximum, on the fine grid and refined, is far above it, in spikes narrower than
    // 1/5000 of the segment.
    let spin = &refs[1];
    let step = 1.0 / FINE as f64;
    let (mut best, mut best_k, mut run, mut widest) = (0.0, 0, 0usize, 0usize);
    for k in 0..=FINE {
        let v = spin(k as f64 * step);
        if v > best {
            (best, best_k) = (v, k);
        }
        run = if v > LIMIT { run + 1 } else { 0 };
        widest = widest.max(run);
    }
    let (truth, at) = golden_max(spin, (best_k - 1) as f64 * step, (best_k + 1) as f64 * step);
    let width = (widest + 1) as f64 * step;
    eprintln!(
        "dense samples {dense:.6} N m; true maximum {truth:.9} N m at s = {at:.7}; widest spike above {LIMIT} N m: {width:.2e} of the segment"
    );
    assert!(truth > LIMIT * 1.05, "true maximum {truth} N m");
    assert!(
        width < 1.0 / 5000.0,
        "spikes {width} of a segment wide: not narrow"
    );

    // The re-check reports joint 1's torque broken, at a point where the reference agrees,
    // no higher than the truth; its proven bound holds the truth.
    let v = plan
        .verification
        .violations
        .iter()
        .find(|v| v.joint == 1 && v.quantity == Bounded::Limit(Quantity::Torque))
        .unwrap_or_else(|| panic!("no torque violation: {:?}", plan.verification.violations));
    let (i, s) = traj.locate(v.time);
    eprintln!("re-check: {}", v.message);
    assert_eq!(i, 1, "the witness is in the spinning segment");
    assert!(v.value > LIMIT, "witness {} N m", v.value);
    assert!(
        (refs[i](s) - v.value).abs() <= SAME_VALUE_REL_TOL * v.value,
        "the witness {} N m is {} N m by the reference",
        v.value,
        refs[i](s)
    );
    assert!(v.value <= truth * (1.0 + SAME_VALUE_REL_TOL));
    let bound = plan.verification.torque_bound.as_ref().unwrap();
    assert!(
        bound.upper[0] >= truth,
        "proven {} < true {truth}",
        bound.upper[0]
    );

    // The check fails on joint 1's torque, saying so, also with certification off (the witness
    // is a point value, not an enclosure).
    for certify in [true, false] {
        let mut cfg = sc.checks.clone();
        cfg.certify = certify;
        let verdict = check::check(&cfg, &plan, Simulated::Disabled, vec![]);
        let c = verdict
            .checks
            .iter()
            .find(|c| c.name == "plan torque j1")
            .expect("a torque check of joint 1");
        eprintln!("certify = {certify}: {}", c.message);
        assert!(!c.passed && !verdict.passed, "{}", c.message);
        assert!(
            c.message.contains("found by the interval bisection"),
            "{}",
            c.message
        );
        assert!(c.value.unwrap() > LIMIT);
    }
}
