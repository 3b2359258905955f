//! Planning time of the benchmark problems (release build, one thread):
//! `cargo bench --bench plan`. Criterion reports the median of each; the target is under 10 ms.
//! The last group times the independent re-check alone, as a baseline in the same run.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};

use armcheck::plan::{self, Trajectory};
use armcheck::scenario;

const PROBLEMS: [&str; 4] = [
    "p1-2r-three-points",
    "p1-2r-three-points-point-mass",
    "p2-2r-ten-points",
    "p3-3r-circle",
];

fn planning(c: &mut Criterion) {
    let mut group = c.benchmark_group("plan");
    group.sample_size(20);
    for name in PROBLEMS {
        let path = format!("{}/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let sc = scenario::load(Path::new(&path)).expect("shipped scenario loads");
        group.bench_function(name, |b| {
            b.iter(|| black_box(plan::plan(black_box(&sc)).expect("plans")))
        });
    }
    group.finish();
    let mut group = c.benchmark_group("verify");
    for name in PROBLEMS {
        let path = format!("{}/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let sc = scenario::load(Path::new(&path)).expect("shipped scenario loads");
        let h = plan::plan(&sc).expect("plans").intervals;
        let problem = plan::Problem::new(&sc);
        let traj = Trajectory::new(&sc.points, &h).expect("planned intervals are positive");
        group.bench_function(name, |b| {
            b.iter(|| black_box(plan::verify(&problem, black_box(&traj))))
        });
    }
    group.finish();
}

// criterion's macros generate undocumented items.
#[allow(missing_docs)]
mod harness {
    use super::*;
    criterion_group!(benches, planning);
}
criterion_main!(harness::benches);
