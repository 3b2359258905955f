//! Plans scenario files with both formulations of the timing problem and prints, for each,
//! the plan time, T, SQP iterations, status and the largest subproblem:
//! `cargo run --release --example formulations -- [--dense | --banded] FILE.toml...` (a flag
//! plans with that one only).

use std::path::Path;
use std::time::Instant;

use armcheck::plan::settings::Formulation;
use armcheck::{plan, scenario};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let only: Vec<Formulation> = args
        .iter()
        .filter_map(|a| match a.as_str() {
            "--dense" => Some(Formulation::Dense),
            "--banded" => Some(Formulation::Banded),
            _ => None,
        })
        .collect();
    for file in args.iter().filter(|a| !a.starts_with("--")) {
        let path = Path::new(&file);
        let text = std::fs::read_to_string(path).expect("read the scenario");
        let mut sc = scenario::parse(&text, path).expect("a valid scenario");
        println!("{file}:");
        for formulation in [Formulation::Dense, Formulation::Banded] {
            if !only.is_empty() && !only.contains(&formulation) {
                continue;
            }
            sc.plan.formulation = formulation;
            let clock = Instant::now();
            let p = plan::plan(&sc).expect("plans");
            let ms = clock.elapsed().as_secs_f64() * 1e3;
            println!(
                "  {formulation:?}: {ms:9.1} ms, T = {:.12} s, {} iterations, {}",
                p.total_time(),
                p.iterations,
                p.status.name()
            );
            for s in &p.starts {
                println!(
                    "      start {}: {} iterations, {} rounds, {} dense fallbacks, polished {}",
                    s.shape, s.iterations, s.rounds, s.dense_fallbacks, s.polished
                );
            }
        }
    }
}
