//! Plans scenario files with both formulations of the timing problem and prints, for each,
//! the plan time, T, SQP iterations, status and the largest subproblem:
//! `cargo run --release --example formulations -- FILE.toml...`.

use std::path::Path;
use std::time::Instant;

use armcheck::plan::settings::Formulation;
use armcheck::{plan, scenario};

fn main() {
    for file in std::env::args().skip(1) {
        let path = Path::new(&file);
        let text = std::fs::read_to_string(path).expect("read the scenario");
        let mut sc = scenario::parse(&text, path).expect("a valid scenario");
        println!("{file}:");
        for formulation in [Formulation::Dense, Formulation::Banded] {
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
        }
    }
}
