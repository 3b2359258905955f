//! Simulation speed: the real-time factor of the closed-loop runs of P1-P3 and of the URDF arms
//! (6 joints) at the default
//! settings, each beside the ceiling Rapier alone sets (its three plants stepped through the
//! run's torques with nothing else, shared perfectly over the run's threads: one per core, at
//! most three), and the wall time of
//! `armcheck check scenarios/`. Run with `cargo bench --bench simulate`; prints medians over
//! repeated runs in this process.

#[path = "../tests/common/venv.rs"]
mod venv;

use std::path::Path;
use std::time::Instant;

use armcheck::{plan, scenario, simulate};

const RUNS: usize = 9;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The closed loop of the scenario at `path`: its median real-time factor over [`RUNS`] runs,
/// and the ceilings Rapier alone sets for three designs: the three runs of the error estimate
/// (k, 2k, 3k substeps), two runs (k, 2k: an extrapolation without its own error estimate) and
/// one run (no extrapolation at all), each shared perfectly over this machine's threads.
fn closed_loop(name: &str, path: &Path) {
    let sc = scenario::load(path).expect("scenario loads");
    let traj = plan::plan(&sc).expect("scenario plans").trajectory;
    let mut times = Vec::new();
    let mut duration = 0.0;
    for _ in 0..RUNS {
        let clock = Instant::now();
        let report = simulate::simulate(&sc, &traj).expect("affordable run");
        times.push(clock.elapsed().as_secs_f64());
        duration = report.summary.duration;
    }
    let wall = median(times);
    let rapier = rapier_alone(&sc, &traj);
    println!(
        "  {name:<22} simulated {duration:7.3} s ({} control steps x ({} + {} + {}) substeps, extrapolated) in {:8.2} ms: {:6.1}x real time",
        report_steps(duration, sc.sim.control_rate),
        sc.sim.substeps,
        2 * sc.sim.substeps,
        3 * sc.sim.substeps,
        wall * 1e3,
        duration / wall
    );
    // No thread can finish before the longest run, nor all of them before their sum shared
    // evenly.
    let threads = simulate::threads() as f64;
    let three = (rapier.iter().sum::<f64>() / threads).max(rapier[2]);
    let two = ((rapier[0] + rapier[1]) / threads).max(rapier[1]);
    let one = rapier[0];
    println!(
        "  {:<22} Rapier alone, replaying the run's torques: {:.2} + {:.2} + {:.2} ms, so no schedule on {threads} thread(s) beats {:.1}x real time (two runs: {:.1}x, one: {:.1}x)",
        "",
        rapier[0] * 1e3,
        rapier[1] * 1e3,
        rapier[2] * 1e3,
        duration / three,
        duration / two,
        duration / one
    );
}

fn main() {
    println!("closed-loop simulation, default settings, median of {RUNS} runs:");
    for name in [
        "p1-2r-three-points",
        "p2-2r-ten-points",
        "p3-3r-circle",
        "ur5e-eight-points",
        "puma560-five-points",
        "stanford-five-points",
    ] {
        let path = format!("{}/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        closed_loop(name, Path::new(&path));
    }
    // 7-joint arms as published (example-robot-data in the test virtualenv, as tests/real_arms.rs
    // reads them), when it is there.
    let arms = std::env::temp_dir().join(format!("armcheck-bench-arms-{}", std::process::id()));
    let made = std::process::Command::new(venv::venv().join("bin/python"))
        .args([
            concat!(env!("CARGO_MANIFEST_DIR"), "/tests/reference/real_arms.py"),
            "scenarios",
            arms.to_str().expect("a UTF-8 temporary folder"),
        ])
        .output()
        .is_ok_and(|o| o.status.success());
    if made {
        for name in ["panda", "xarm7", "tiago"] {
            closed_loop(
                &format!("{name} (7 joints)"),
                &arms.join(format!("{name}.toml")),
            );
        }
    } else {
        println!(
            "  (7-joint arms skipped: no example-robot-data in the test virtualenv; bash .ci/setup-readers)"
        );
    }
    let _ = std::fs::remove_dir_all(&arms);
    // Recordings of P3: what writing them adds to the run, as `armcheck run` does it (the
    // MCAP file streams from the simulation on its own thread; the Rerun file and the plot
    // follow it), against the same run without recordings, interleaved in this process.
    let path = format!("{}/scenarios/p3-3r-circle.toml", env!("CARGO_MANIFEST_DIR"));
    let sc = scenario::load(Path::new(&path)).expect("shipped scenario loads");
    let dir = std::env::temp_dir().join(format!("armcheck-bench-{}", std::process::id()));
    let (mut bare, mut recorded, mut after) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..RUNS {
        let clock = Instant::now();
        let run = armcheck::run::run(sc.clone()).expect("plans");
        bare.push(clock.elapsed().as_secs_f64());
        std::hint::black_box(&run);

        let clock = Instant::now();
        let (run, recorder) = armcheck::run::run_observed(sc.clone(), |sc, plan| {
            armcheck::record::Recorder::start(&dir, "p3-3r-circle", sc, &plan.trajectory)
        })
        .expect("plans");
        let json = armcheck::report::run_report(&run).to_string();
        let rec =
            armcheck::record::Recording::new(&run, Path::new(&path), json).expect("simulated");
        recorder
            .expect("simulated")
            .finish(&rec)
            .expect("recordings written");
        recorded.push(clock.elapsed().as_secs_f64());

        // The same files written from the finished run, nothing overlapped with the simulation.
        let clock = Instant::now();
        armcheck::record::write_all(&rec, &dir, "p3-3r-circle-after").expect("recordings written");
        after.push(clock.elapsed().as_secs_f64());
    }
    let (bare, recorded, after) = (median(bare), median(recorded), median(after));
    let size = |ext: &str| {
        std::fs::metadata(dir.join(format!("p3-3r-circle.{ext}"))).map_or(0, |m| m.len())
    };
    println!(
        "recordings of p3-3r-circle: run {:.1} ms, run with recordings {:.1} ms: {:.1} ms on top of the run \
         (written after the run instead: {:.1} ms); mcap {:.2} MB, rrd {:.2} MB, svg {:.2} MB",
        bare * 1e3,
        recorded * 1e3,
        (recorded - bare) * 1e3,
        after * 1e3,
        size("mcap") as f64 / 1e6,
        size("rrd") as f64 / 1e6,
        size("svg") as f64 / 1e6
    );
    // Where the time goes: each writer alone, the MCAP file to memory (no file system).
    let run = armcheck::run::run(sc).expect("plans");
    let json = armcheck::report::run_report(&run).to_string();
    let rec = armcheck::record::Recording::new(&run, Path::new(&path), json).expect("simulated");
    let mut parts = [Vec::new(), Vec::new(), Vec::new()];
    for _ in 0..5 {
        let clock = Instant::now();
        let bytes = armcheck::record::mcap::write(&rec, std::io::Cursor::new(Vec::new()))
            .expect("mcap written");
        parts[0].push(clock.elapsed().as_secs_f64());
        std::hint::black_box(bytes);
        let clock = Instant::now();
        armcheck::record::rerun::write(&rec, &dir.join("part.rrd")).expect("rrd written");
        parts[1].push(clock.elapsed().as_secs_f64());
        let clock = Instant::now();
        armcheck::record::plot::write(&rec, &dir.join("part.svg")).expect("svg written");
        parts[2].push(clock.elapsed().as_secs_f64());
    }
    let [m, r, p] = parts.map(median);
    println!(
        "  each writer alone, one thread: mcap (to memory) {:.1} ms, rrd {:.1} ms, svg {:.1} ms",
        m * 1e3,
        r * 1e3,
        p * 1e3
    );
    let _ = std::fs::remove_dir_all(&dir);

    let exe = env!("CARGO_BIN_EXE_armcheck");
    let dir = format!("{}/scenarios", env!("CARGO_MANIFEST_DIR"));
    let mut times = Vec::new();
    for _ in 0..3 {
        let clock = Instant::now();
        let status = std::process::Command::new(exe)
            .args(["check", &dir])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status()
            .expect("armcheck runs");
        assert!(status.success(), "armcheck check failed");
        times.push(clock.elapsed().as_secs_f64());
    }
    println!(
        "armcheck check scenarios/ (all shipped scenarios, all cores): median of 3 runs {:.3} s",
        median(times)
    );
}

/// Wall time (s, median of [`RUNS`]) of the plants alone at k, 2k and 3k substeps, each
/// stepped through the finest run's applied torques on one thread: the part of a run no
/// controller, recorder or schedule can remove.
fn rapier_alone(sc: &scenario::Scenario, traj: &armcheck::trajectory::Trajectory) -> [f64; 3] {
    let report = simulate::simulate(sc, traj).expect("affordable run");
    let applied = &report.record.applied;
    let steps = report.record.time.len();
    let n = sc.arm.num_joints();
    let start = traj.at_time(0.0);
    let q0: Vec<f64> = (0..n)
        .map(|j| start.q[j] + sc.sim.initial_offset[j])
        .collect();
    let plant_arm = simulate::plant_arm(&sc.arm, &sc.sim);
    let dt = 1.0 / sc.sim.control_rate;
    [1, 2, 3].map(|m| {
        let times = (0..RUNS)
            .map(|_| {
                let mut plant =
                    simulate::Plant::new(&plant_arm, &q0, &vec![0.0; n], dt, m * sc.sim.substeps);
                let mut tau = vec![0.0; n];
                let clock = Instant::now();
                for k in 0..steps {
                    for (j, t) in tau.iter_mut().enumerate() {
                        *t = applied[j][k];
                    }
                    plant.step(&tau);
                }
                std::hint::black_box(plant.state());
                clock.elapsed().as_secs_f64()
            })
            .collect();
        median(times)
    })
}

fn report_steps(duration: f64, rate: f64) -> usize {
    (duration * rate).round() as usize + 1
}
