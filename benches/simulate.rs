//! Simulation speed: the real-time factor of the closed-loop runs of P1-P3 at the default
//! settings, and the wall time of `armcheck check scenarios/`. Run with
//! `cargo bench --bench simulate`; prints medians over repeated runs in this process.

use std::path::Path;
use std::time::Instant;

use armcheck::{plan, scenario, simulate};

const RUNS: usize = 9;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).expect("finite times"));
    v[v.len() / 2]
}

fn main() {
    println!("closed-loop simulation, default settings, median of {RUNS} runs:");
    for name in ["p1-2r-three-points", "p2-2r-ten-points", "p3-3r-circle"] {
        let path = format!("{}/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let sc = scenario::load(Path::new(&path)).expect("shipped scenario loads");
        let traj = plan::plan(&sc).trajectory;
        let mut times = Vec::new();
        let mut duration = 0.0;
        for _ in 0..RUNS {
            let clock = Instant::now();
            let report = simulate::simulate(&sc, &traj);
            times.push(clock.elapsed().as_secs_f64());
            duration = report.summary.duration;
        }
        let wall = median(times);
        println!(
            "  {name:<22} simulated {duration:7.3} s ({} control steps x {} substeps) in {:8.2} ms: {:6.1}x real time",
            report_steps(duration, sc.sim.control_rate),
            sc.sim.substeps,
            wall * 1e3,
            duration / wall
        );
    }
    // Recordings of P3: the cost of writing both files (and the plot) on top of the run.
    let path = format!("{}/scenarios/p3-3r-circle.toml", env!("CARGO_MANIFEST_DIR"));
    let sc = scenario::load(Path::new(&path)).expect("shipped scenario loads");
    let run = armcheck::run::run(sc);
    let dir = std::env::temp_dir().join(format!("armcheck-bench-{}", std::process::id()));
    let mut times = Vec::new();
    for _ in 0..5 {
        let clock = Instant::now();
        let json = armcheck::report::run_report(&run).to_string();
        let rec =
            armcheck::record::Recording::new(&run, Path::new(&path), json).expect("simulated");
        armcheck::record::write_all(&rec, &dir, "p3-3r-circle").expect("recordings written");
        times.push(clock.elapsed().as_secs_f64());
    }
    let size = |ext: &str| {
        std::fs::metadata(dir.join(format!("p3-3r-circle.{ext}"))).map_or(0, |m| m.len())
    };
    println!(
        "recordings of p3-3r-circle ({} steps): median {:.1} ms on top of the run; mcap {:.2} MB, rrd {:.2} MB, svg {:.2} MB",
        run.sim.as_ref().map_or(0, |s| s.summary.steps),
        median(times) * 1e3,
        size("mcap") as f64 / 1e6,
        size("rrd") as f64 / 1e6,
        size("svg") as f64 / 1e6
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

fn report_steps(duration: f64, rate: f64) -> usize {
    (duration * rate).round() as usize + 1
}
