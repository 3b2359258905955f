//! Writes a generated scale scenario (the benchmarks' smooth random path) to stdout:
//! `cargo run --release --example scale_path -- JOINTS POINTS [SEED]`.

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
    print!("{}", scale::path_scenario(joints, points, seed as u64));
}
