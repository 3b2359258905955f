//! Planning time of the benchmark problems (release build, one thread):
//! `cargo bench --bench plan`. Prints, per problem, the median (and the spread) of repeated
//! plans, the same plans with every subproblem solved by Clarabel (the SQP's dense subproblems
//! go to the active-set method by default) as the baseline, and the independent re-check
//! alone, all measured in the same process.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use armcheck::plan::{self, Splines};
use armcheck::scenario;
use armcheck::trajectory::Trajectory;

const PROBLEMS: [&str; 8] = [
    "p1-2r-three-points",
    "p1-2r-three-points-point-mass",
    "p2-2r-ten-points",
    "p3-3r-circle",
    // Spatial arms from URDF: the 6-joint, 8-point target, and a 6-joint arm with a prismatic
    // joint.
    "ur5e-eight-points",
    "puma560-five-points",
    "stanford-five-points",
    // The PUMA with its drives' armature: a torque limit binding inside a segment.
    "puma560-with-its-motors",
];

/// Timed repetitions per figure, after as many untimed ones to warm up.
const SAMPLES: usize = 30;

/// Median, minimum and maximum wall time of `f` over [`SAMPLES`] runs (s).
fn time(mut f: impl FnMut()) -> [f64; 3] {
    for _ in 0..SAMPLES {
        f();
    }
    let mut t: Vec<f64> = (0..SAMPLES)
        .map(|_| {
            let clock = Instant::now();
            f();
            clock.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    [t[t.len() / 2], t[0], t[t.len() - 1]]
}

fn main() {
    // `cargo bench` passes `--bench`; a filter, if any, selects problems by name.
    let filter: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    println!("planning, 4 starts, one thread: median (min-max) of {SAMPLES} runs");
    for name in PROBLEMS {
        if !filter.is_empty() && !filter.iter().any(|f| name.contains(f.as_str())) {
            continue;
        }
        let path = format!("{}/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let sc = scenario::load(Path::new(&path)).expect("shipped scenario loads");
        let p = plan::plan(&sc).expect("plans");
        let [med, lo, hi] = time(|| {
            black_box(plan::plan(black_box(&sc)).expect("plans"));
        });
        let mut baseline = sc.clone();
        baseline.plan.active_set = false;
        let q = plan::plan(&baseline).expect("plans");
        let [bmed, _, _] = time(|| {
            black_box(plan::plan(black_box(&baseline)).expect("plans"));
        });
        let problem = sc.problem();
        let splines = Splines::new(&sc.points, &p.intervals).expect("planned intervals");
        let traj = Trajectory::try_from(&splines).expect("finite");
        let [vmed, _, _] = time(|| {
            black_box(plan::verify(&problem, black_box(&traj)));
        });
        // The certification alone, seeded as the re-check seeds it (the sampled maxima).
        let seeds: Vec<(f64, usize, f64)> = p
            .verification
            .max
            .torque
            .iter()
            .map(|peak| {
                let (i, s) = peak.place(&traj);
                (peak.value, i, s)
            })
            .collect();
        let [cmed, _, _] = time(|| {
            black_box(armcheck::certify::certify(
                &sc.arm,
                black_box(&traj),
                &seeds,
                problem.limits.torque.as_deref(),
            ));
        });
        let spans = p.verification.torque_bound.as_ref().map_or(0, |b| b.spans);
        println!(
            "  {name:<31} plan {:7.3} ms ({:.3}-{:.3}), T = {:.9} s, {}; with Clarabel subproblems {:7.3} ms ({:.1}x), T differs by {:.1e}; re-check alone {:6.3} ms ({:.0} % of the plan), of which certifying torque {:6.3} ms ({spans} spans)",
            med * 1e3,
            lo * 1e3,
            hi * 1e3,
            p.total_time(),
            p.status.name(),
            bmed * 1e3,
            bmed / med,
            (q.total_time() - p.total_time()).abs() / p.total_time(),
            vmed * 1e3,
            100.0 * vmed / med,
            cmed * 1e3
        );
    }
}
