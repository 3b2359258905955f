//! The interval scalar: for random intervals and random points inside them, every operation's
//! enclosure contains the point result (proptest), sin and cos included near multiples of
//! pi/2 and at huge arguments; and the arm's own inverse dynamics evaluated on intervals
//! encloses every point evaluation of the box.

mod common;

use armcheck::scalar::{Interval, Real};
use armcheck::trajectory::Trajectory;
use common::{python, temp_dir};
use proptest::prelude::*;

/// An interval and a point in it: the point as a fraction of the width (0 and 1 included, the
/// bounds themselves).
fn interval_and_point(scale: f64) -> impl Strategy<Value = (Interval, f64)> {
    (
        -scale..scale,
        prop_oneof![Just(0.0), 0.0..1e-12, 0.0..scale],
        prop_oneof![Just(0.0), Just(1.0), 0.0..1.0f64],
    )
        .prop_map(|(lo, w, f)| {
            let x = Interval::new(lo, lo + w);
            let p = (x.lo + f * (x.hi - x.lo)).clamp(x.lo, x.hi);
            (x, p)
        })
}

/// Intervals around multiples of pi/2 (k from -1e6 to 1e6), down to a few ulps wide.
fn near_quarter_turns() -> impl Strategy<Value = (Interval, f64)> {
    (
        -1_000_000i64..1_000_000,
        -1e-9..1e-9f64,
        prop_oneof![Just(0.0), 0.0..1e-15, 0.0..1e-6f64],
        0.0..1.0f64,
    )
        .prop_map(|(k, off, w, f)| {
            let c = k as f64 * std::f64::consts::FRAC_PI_2 + off;
            let x = Interval::new(c, c + w * c.abs().max(1.0));
            let p = (x.lo + f * (x.hi - x.lo)).clamp(x.lo, x.hi);
            (x, p)
        })
}

fn holds(x: Interval, v: f64) -> bool {
    x.contains(v) || (v.is_nan() && x.lo == f64::NEG_INFINITY && x.hi == f64::INFINITY)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    #[test]
    fn arithmetic_encloses_its_points(
        (a, x) in interval_and_point(1e3),
        (b, y) in interval_and_point(1e3),
    ) {
        prop_assert!(holds(a + b, x + y), "{a:?} + {b:?} at {x} {y}");
        prop_assert!(holds(a - b, x - y), "{a:?} - {b:?}");
        prop_assert!(holds(a * b, x * y), "{a:?} * {b:?}");
        let q = a / b;
        if b.contains(0.0) {
            prop_assert_eq!(q, Interval::whole());
        } else {
            prop_assert!(holds(q, x / y), "{a:?} / {b:?}: {q:?} at {}", x / y);
        }
        prop_assert!(holds(-a, -x));
        prop_assert!(holds(a.abs(), x.abs()));
        prop_assert!(a.abs().lo >= 0.0);
    }

    #[test]
    fn sin_and_cos_enclose_their_points((a, x) in interval_and_point(50.0)) {
        prop_assert!(holds(a.sin(), x.sin()), "sin {a:?} at {x}: {:?}", a.sin());
        prop_assert!(holds(a.cos(), x.cos()), "cos {a:?} at {x}: {:?}", a.cos());
        prop_assert!(a.sin().lo >= -1.0 && a.sin().hi <= 1.0);
    }

    #[test]
    fn sin_and_cos_near_quarter_turns((a, x) in near_quarter_turns()) {
        prop_assert!(holds(a.sin(), x.sin()), "sin {a:?} at {x}: {:?}", a.sin());
        prop_assert!(holds(a.cos(), x.cos()), "cos {a:?} at {x}: {:?}", a.cos());
    }

    #[test]
    fn sin_and_cos_at_huge_arguments((a, x) in interval_and_point(1e300)) {
        prop_assert!(holds(a.sin(), x.sin()));
        prop_assert!(holds(a.cos(), x.cos()));
    }
}

#[test]
fn trig_extremes_are_taken_where_the_interval_reaches_them() {
    let pi = std::f64::consts::PI;
    // Over [0, pi] the sine reaches 1 and cos both 1 and -1.
    let s = Interval::new(0.0, pi).sin();
    assert_eq!(s.hi, 1.0);
    assert!(s.lo <= 0.0 && s.lo > -1e-15);
    let c = Interval::new(0.0, pi).cos();
    assert_eq!((c.lo, c.hi), (-1.0, 1.0));
    // Away from every extreme the enclosure is the endpoints' values, a few ulps wider.
    let s = Interval::new(0.1, 0.2).sin();
    assert!((s.lo - 0.1f64.sin()).abs() < 1e-15 && (s.hi - 0.2f64.sin()).abs() < 1e-15);
    // A whole turn, a huge argument, a NaN: the whole range or the whole line.
    assert_eq!(Interval::new(0.0, 7.0).sin(), Interval::new(-1.0, 1.0));
    assert_eq!(Interval::point(1e300).cos(), Interval::new(-1.0, 1.0));
    assert_eq!(Interval::point(f64::NAN), Interval::whole());
    assert_eq!(Interval::new(1.0, 0.0), Interval::whole());
    // 0 times an infinite bound is 0, not NaN.
    let z = Interval::point(0.0) * Interval::whole();
    assert!(z.contains(0.0) && z.lo.is_finite());
}

#[test]
fn inverse_dynamics_on_intervals_encloses_every_point_of_the_box() {
    // The one generic RNEA, on intervals: the torque enclosure over a box of (q, qd, qdd)
    // holds the torque of 200 random points in it, for the planar kernel (P1) and the spatial
    // recursion (UR5e, PUMA 560 with its armature, Stanford arm with its prismatic joint).
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for name in [
        "p1-2r-three-points",
        "p3-3r-circle",
        "ur5e-six-points",
        "puma560-with-its-motors",
        "stanford-five-points",
    ] {
        let sc = armcheck::scenario::load(std::path::Path::new(&format!("scenarios/{name}.toml")))
            .unwrap();
        let arm = &sc.arm;
        let n = arm.num_joints();
        for _ in 0..20 {
            let centre: Vec<[f64; 3]> = (0..n)
                .map(|_| {
                    [
                        rng.random_range(-2.0..2.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-3.0..3.0),
                    ]
                })
                .collect();
            let width = rng.random_range(1e-6..0.1);
            let boxed = |k: usize| -> Vec<Interval> {
                centre
                    .iter()
                    .map(|c| Interval::new(c[k] - width, c[k] + width))
                    .collect()
            };
            let (q, qd, qdd) = (boxed(0), boxed(1), boxed(2));
            let mut tau = vec![Interval::point(0.0); n];
            arm.inverse_dynamics(&q, &qd, &qdd, &mut tau);
            for _ in 0..10 {
                let mut pick = |x: &[Interval]| -> Vec<f64> {
                    x.iter()
                        .map(|i| rng.random_range(i.lo..=i.hi))
                        .collect::<Vec<_>>()
                };
                let (pq, pqd, pqdd) = (pick(&q), pick(&qd), pick(&qdd));
                let mut t = vec![0.0; n];
                arm.inverse_dynamics(&pq, &pqd, &pqdd, &mut t);
                for j in 0..n {
                    assert!(
                        tau[j].contains(t[j]),
                        "{name} joint {}: {} outside {:?}",
                        j + 1,
                        t[j],
                        tau[j]
                    );
                }
            }
        }
    }
}

#[test]
fn torque_enclosures_over_spans_hold_the_sampled_torque_and_shrink_with_the_span() {
    // Every shipped plan (planar and URDF, a slide, armature): each segment cut into 32 spans,
    // each span's enclosure holds the torque at 9 points of it; halving a span's width shrinks
    // the enclosure's width at least by a third for a narrow span (the mean-value form's
    // quadratic convergence shows as a ratio near 1/2 or better).
    for name in [
        "p1-2r-three-points",
        "p2-2r-ten-points",
        "p3-3r-circle",
        "ur5e-six-points",
        "puma560-with-its-motors",
        "stanford-five-points",
    ] {
        let (sc, plan) = planned(name);
        let traj = &plan.trajectory;
        let arm = &sc.arm;
        let n = arm.num_joints();
        for i in 0..traj.num_segments() {
            for k in 0..32 {
                let span = Interval::new(k as f64 / 32.0, (k + 1) as f64 / 32.0);
                let tau = armcheck::certify::torque(arm, traj, i, span);
                for p in 0..=8 {
                    let s = span.lo + (span.hi - span.lo) * p as f64 / 8.0;
                    let t = armcheck::verify::torque_at(arm, traj, i, s.min(1.0));
                    for j in 0..n {
                        assert!(
                            tau[j].contains(t[j]),
                            "{name} segment {i} span {k} joint {}: {} outside {:?}",
                            j + 1,
                            t[j],
                            tau[j]
                        );
                    }
                }
            }
            let narrow = |w: f64| {
                let tau = armcheck::certify::torque(arm, traj, i, Interval::new(0.5 - w, 0.5 + w));
                tau.iter().map(|t| t.hi - t.lo).fold(0.0, f64::max)
            };
            let (wide, half) = (narrow(1e-3), narrow(5e-4));
            assert!(
                half <= 0.67 * wide + 1e-12,
                "{name} segment {i}: width {wide} -> {half} when the span halves"
            );
        }
    }
}

/// Shipped scenarios with torque (planar, URDF, a slide, armature), planned.
const PLANNED: [&str; 9] = [
    "p1-2r-three-points",
    "p1-2r-three-points-point-mass",
    "p2-2r-ten-points",
    "p3-3r-circle",
    "ur5e-six-points",
    "ur5e-eight-points",
    "puma560-five-points",
    "puma560-with-its-motors",
    "stanford-five-points",
];

fn planned(name: &str) -> (armcheck::scenario::Scenario, armcheck::plan::Plan) {
    let sc =
        armcheck::scenario::load(std::path::Path::new(&format!("scenarios/{name}.toml"))).unwrap();
    let plan = armcheck::plan::plan(&sc).unwrap();
    (sc, plan)
}

/// Per joint, the largest |τ| at 20 001 evenly spaced points of segment `i`.
fn dense_max(
    arm: &armcheck::model::Arm,
    traj: &armcheck::trajectory::Trajectory,
    i: usize,
) -> Vec<f64> {
    let mut dense = vec![0.0_f64; arm.num_joints()];
    for k in 0..=20_000 {
        let t = armcheck::verify::torque_at(arm, traj, i, k as f64 / 20_000.0);
        for (d, t) in dense.iter_mut().zip(t.iter()) {
            *d = d.max(t.abs());
        }
    }
    dense
}

/// How close a proven bound must come to the true maximum (relative; absolute floor N m).
const BOUND_REL: f64 = 1e-6;
const BOUND_ABS: f64 = 1e-9;

#[test]
fn proven_torque_bounds_hold_the_dense_maximum_and_are_within_its_tolerance() {
    for name in PLANNED {
        let (sc, plan) = planned(name);
        let traj = &plan.trajectory;
        let arm = &sc.arm;
        let n = arm.num_joints();
        let mut certifying = std::time::Duration::ZERO;
        let mut spans = 0;
        let mut worst_gap: f64 = 0.0;
        for i in 0..traj.num_segments() {
            let clock = std::time::Instant::now();
            // The segment alone, certified as a whole trajectory is (from no seed).
            let segment = Trajectory::new(
                n,
                vec![traj.intervals()[i]],
                (0..n).map(|j| *traj.polynomial(j, i)).collect(),
                vec![traj.interpolations()[i]],
                traj.origin().clone(),
            )
            .unwrap();
            let b = armcheck::certify::certify(arm, &segment, &[], None);
            certifying += clock.elapsed();
            spans += b.spans;
            assert!(
                b.closed,
                "{name} segment {i}: not closed in {} spans",
                b.spans
            );
            let dense = dense_max(arm, traj, i);
            for j in 0..n {
                assert!(
                    b.upper[j] >= dense[j],
                    "{name} segment {i} joint {}: bound {} below a sampled {}",
                    j + 1,
                    b.upper[j],
                    dense[j]
                );
                let best = dense[j].max(b.lower[j]);
                let gap = b.upper[j] - best;
                worst_gap = worst_gap.max(gap / best.max(1e-300));
                assert!(
                    gap <= BOUND_REL * best + BOUND_ABS,
                    "{name} segment {i} joint {}: bound {} vs max >= {best} (gap {gap:e})",
                    j + 1,
                    b.upper[j]
                );
            }
        }
        println!(
            "{name}: {} segments certified in {:.2} ms ({spans} spans), largest relative gap {worst_gap:.1e}",
            traj.num_segments(),
            certifying.as_secs_f64() * 1e3
        );
    }
}

#[test]
fn every_shipped_plan_has_closed_proven_torque_bounds() {
    // The re-check's own certification (seeded with the sampled maxima, over every segment at
    // once): closed, above the torque at 20 000 points per segment, within 1e-6 of the largest
    // torque found.
    for name in PLANNED {
        let (sc, plan) = planned(name);
        let b = plan
            .verification
            .torque_bound
            .clone()
            .expect("finite torque maxima");
        assert!(b.closed, "{name}: not closed in {} spans", b.spans);
        let traj = &plan.trajectory;
        let n = sc.num_joints();
        let mut dense = vec![0.0_f64; n];
        for i in 0..traj.num_segments() {
            for (d, x) in dense.iter_mut().zip(dense_max(&sc.arm, traj, i)) {
                *d = d.max(x);
            }
        }
        for j in 0..n {
            let best = dense[j].max(b.lower[j]);
            assert!(b.upper[j] >= dense[j], "{name} joint {}", j + 1);
            assert!(
                b.upper[j] - best <= BOUND_REL * best + BOUND_ABS,
                "{name} joint {}: {} vs {best}",
                j + 1,
                b.upper[j]
            );
        }
        println!(
            "{name}: certified in {:.2} ms ({} spans)",
            b.wall_time_s * 1e3,
            b.spans
        );
    }
}

/// Instants per plan at which Pinocchio evaluates the torque.
const PINOCCHIO_INSTANTS: usize = 100_000;

#[test]
fn pinocchio_stays_within_every_proven_bound() {
    // Every shipped URDF plan: Pinocchio's RNEA at 10^5 uniform instants never exceeds
    // armcheck's proven bound, and the bound is within its stated gap of Pinocchio's maximum.
    let dir = temp_dir("pinocchio-bounds");
    let mut cases = Vec::new();
    for (name, urdf) in [
        ("ur5e-six-points", "ur5e.urdf"),
        ("ur5e-eight-points", "ur5e.urdf"),
        ("puma560-five-points", "puma560.urdf"),
        ("puma560-with-its-motors", "puma560.urdf"),
        ("stanford-five-points", "stanford.urdf"),
        ("p1-2r-three-points-urdf", "p1-2r.urdf"),
    ] {
        let (sc, plan) = planned(name);
        let traj = &plan.trajectory;
        let b = plan.verification.torque_bound.clone().expect("bounded");
        let n = sc.num_joints();
        let polynomials: Vec<Vec<[f64; 6]>> = (0..traj.num_segments())
            .map(|i| (0..n).map(|j| traj.polynomial(j, i).0).collect())
            .collect();
        cases.push(serde_json::json!({
            "name": name,
            "urdf": std::fs::canonicalize(format!("scenarios/arms/{urdf}")).unwrap(),
            "gravity": sc.arm.gravity,
            "joints": sc.arm.joints.iter().map(|j| j.name.clone()).collect::<Vec<_>>(),
            "armature": sc.arm.joints.iter().map(|j| j.armature).collect::<Vec<_>>(),
            "intervals": traj.intervals(),
            "polynomials": polynomials,
            "upper": b.upper,
            "lower": b.lower,
        }));
    }
    let file = dir.join("cases.json");
    std::fs::write(&file, serde_json::to_string(&cases).unwrap()).unwrap();
    let out = python(
        "tests/reference/pinocchio_bounds.py",
        &[file.to_str().unwrap(), &PINOCCHIO_INSTANTS.to_string()],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}");
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        stdout.matches("holds, within its gap").count(),
        6,
        "{stdout}"
    );
}
