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
