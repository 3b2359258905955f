//! Writes a generated scale scenario (the benchmarks' smooth random path) to stdout:
//! `cargo run --release --example scale_path -- JOINTS POINTS [SEED] [--no-limits]`; with
//! `--no-limits` the path alone, not loaded (any number of points: for
//! `tests/reference/route.py`, which sets the limits itself).

#[path = "../benches/scale/mod.rs"]
#[allow(dead_code)]
mod scale;

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let (joints, points, seed) = match args[..] {
        [j, p] => (j, p, 1),
        [j, p, s] => (j, p, s),
        _ => {
            eprintln!("usage: scale_path JOINTS POINTS [SEED]");
            std::process::exit(2);
        }
    };
    if std::env::args().any(|a| a == "--no-limits") {
        print!("{}", scale::scenario_text(joints, points, seed as u64, ""));
    } else {
        print!("{}", scale::path_scenario(joints, points, seed as u64));
    }
}
