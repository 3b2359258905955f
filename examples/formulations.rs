//! Plans scenario files with both formulations of the timing problem, the banded one by both
//! solvers, and prints for each the plan time, T, iterations and status:
//! `cargo run --release --example formulations -- [--dense | --banded | --sqp | --interior]
//! FILE.toml...` (flags choose which: `--banded` the default solver, the SQP with the
//! interior-point solver where it stalls; `--sqp` the SQP alone; `--interior` the
//! interior-point solver first; `--cones`, `--sqp-cones`: the same two with the SQP's velocity
//! peaks as cones; `--clarabel`: the default with every banded subproblem solved by Clarabel
//! instead of the condensed interior-point QP, `PlanSettings::sparse_qp` false).

use std::path::Path;
use std::time::Instant;

use armcheck::plan::settings::{Formulation, Solver};
use armcheck::{plan, scenario};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let ways = [
        // (flag, formulation, solver, velocity cones, the condensed QP)
        ("--dense", Formulation::Dense, Solver::Sqp, false, true),
        ("--banded", Formulation::Banded, Solver::Auto, false, true),
        ("--sqp", Formulation::Banded, Solver::Sqp, false, true),
        (
            "--interior",
            Formulation::Banded,
            Solver::Interior,
            false,
            true,
        ),
        ("--cones", Formulation::Banded, Solver::Auto, true, true),
        ("--sqp-cones", Formulation::Banded, Solver::Sqp, true, true),
        (
            "--clarabel",
            Formulation::Banded,
            Solver::Auto,
            false,
            false,
        ),
    ];
    let only: Vec<&str> = args
        .iter()
        .filter(|a| a.starts_with("--"))
        .map(String::as_str)
        .collect();
    for file in args.iter().filter(|a| !a.starts_with("--")) {
        let path = Path::new(&file);
        let text = std::fs::read_to_string(path).expect("read the scenario");
        let mut sc = scenario::parse(&text, path).expect("a valid scenario");
        println!("{file}:");
        for (flag, formulation, solver, cones, sparse_qp) in ways {
            if !only.is_empty() && !only.contains(&flag) {
                continue;
            }
            sc.plan.formulation = formulation;
            sc.plan.solver = solver;
            sc.plan.velocity_cones = cones;
            sc.plan.sparse_qp = sparse_qp;
            let clock = Instant::now();
            let p = plan::plan(&sc).expect("plans");
            let ms = clock.elapsed().as_secs_f64() * 1e3;
            println!(
                "  {formulation:?} by {solver:?}{}{}: {ms:9.1} ms, T = {:.12} s, {} iterations, {}",
                if cones { " (cones)" } else { "" },
                if sparse_qp { "" } else { " (Clarabel)" },
                p.total_time(),
                p.iterations,
                p.status.name()
            );
            for s in &p.starts {
                println!(
                    "      start {}: {} iterations, {} rounds, {} interior rescues, {} dense / {} SQP fallbacks, {} live, polished {}",
                    s.shape,
                    s.iterations,
                    s.rounds,
                    s.interior_rescues,
                    s.dense_fallbacks,
                    s.sqp_fallbacks,
                    s.live_solves,
                    s.polished
                );
            }
        }
    }
}
