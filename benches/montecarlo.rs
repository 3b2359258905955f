//! Monte Carlo speed: samples per second of a study on this machine's cores, beside the
//! nominal closed loop run alone in the same process (one thread, the cost a sample is held
//! to), for P3 (200 samples, the README's target: <= 30 s on 2 cores) and the UR5e. Run with
//! `cargo bench --bench montecarlo`.

use std::path::Path;
use std::time::Instant;

use armcheck::montecarlo::{self, Distribution, Knob, KnobDistribution, MonteCarlo, Study};
use armcheck::{plan, scenario, simulate};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// A study of `samples` of the scenario at `path`: its own `[montecarlo]`, or payload, mass and
/// friction spread over the nominal plant.
fn study(name: &str, path: &Path, samples: usize) {
    let sc = scenario::load(path).expect("scenario loads");
    let plan = plan::plan(&sc).expect("scenario plans");
    let n = sc.num_joints();
    let mut mc = sc.montecarlo.clone().unwrap_or_else(|| MonteCarlo {
        samples,
        seed: 1,
        knobs: vec![
            KnobDistribution {
                knob: Knob::MassScale,
                each: vec![Distribution::Normal([1.0, 0.03]); n],
            },
            KnobDistribution {
                knob: Knob::Payload,
                each: vec![Distribution::Uniform([0.0, 1.0])],
            },
            KnobDistribution {
                knob: Knob::ViscousFriction,
                each: vec![Distribution::Uniform([0.0, 0.5]); n],
            },
            KnobDistribution {
                knob: Knob::Delay,
                each: vec![Distribution::Uniform([0.0, 1.0])],
            },
        ],
        max_failure_rate: None,
        tracking_quantile: None,
        angle: ("rad", 1.0),
        base: sc.sim.clone(),
        added_friction: Vec::new(),
        partition: None,
    });
    mc.samples = samples;
    // The baseline: the nominal closed loop alone, on one thread (what one sample costs at
    // most) and on the run's own threads.
    let one: Vec<f64> = (0..3)
        .map(|_| {
            let clock = Instant::now();
            simulate::simulate_on(&sc, &plan.trajectory, 1).expect("runs");
            clock.elapsed().as_secs_f64()
        })
        .collect();
    let one = median(one);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let indices = Study::indices(&mc, None);
    let clock = Instant::now();
    let done = montecarlo::run_samples(&mc, &sc, &plan, &sc.checks, &indices, threads);
    let wall = clock.elapsed().as_secs_f64();
    assert_eq!(done.len(), samples);
    let per_sample = wall * threads as f64 / samples as f64;
    println!(
        "  {name:<22} {samples} samples in {wall:6.2} s on {threads} thread(s): {:6.1} samples/s; {:.3} core-s per sample vs {:.3} s for the nominal closed loop on one thread ({:.2}x)",
        samples as f64 / wall,
        per_sample,
        one,
        per_sample / one
    );
}

fn main() {
    println!("Monte Carlo studies, each sample a closed-loop run on one thread:");
    let dir = env!("CARGO_MANIFEST_DIR");
    study(
        "p3-robust-montecarlo",
        &Path::new(dir).join("scenarios/p3-robust-montecarlo.toml"),
        200,
    );
    study(
        "ur5e-six-points",
        &Path::new(dir).join("scenarios/ur5e-six-points.toml"),
        40,
    );
}
