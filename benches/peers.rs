//! armcheck's planner side by side with independent solvers of the same problem:
//! `cargo bench --bench peers` (after `bash .ci/setup-readers`, which installs CasADi and SciPy).
//!
//! For P1-P3 and generated paths of 30 and 100 points (P2's arm, all four limit kinds), one
//! after another on this machine: armcheck's whole plan in process (4 starts, torque
//! refinement, re-check), then `tests/reference/peer_planner.py`, which poses the same problem
//! in CasADi and solves it with IPOPT and with SciPy's SLSQP from one start each. Prints every
//! T (they must agree: the peers' torque grid can only make theirs lower) and each peer's
//! median time over armcheck's.

#[path = "scale/mod.rs"]
mod scale;
#[path = "../tests/common/venv.rs"]
mod venv;

use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use armcheck::{plan, scenario};

/// Timed solves per figure, each side (medians).
const REPEATS: usize = 5;

/// T this close (relative) is the same optimum: the peers bound torque on a grid, so theirs
/// may be lower by its slack (P2: 4.8e-7).
const SAME_T_REL: f64 = 1e-5;

fn python() -> PathBuf {
    venv::venv().join("bin/python")
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let python = python();
    if !python.is_file() {
        eprintln!(
            "no virtualenv at {}: run `bash .ci/setup-readers` first",
            python.display()
        );
        std::process::exit(1);
    }
    let dir = std::env::temp_dir().join(format!("armcheck-peers-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut files: Vec<PathBuf> = [
        "p1-2r-three-points",
        "p1-2r-three-points-point-mass",
        "p2-2r-ten-points",
        "p3-3r-circle",
    ]
    .iter()
    .map(|n| root.join(format!("scenarios/{n}.toml")))
    .collect();
    for n in [30, 100] {
        let f = dir.join(format!("path-2r-{n}.toml"));
        std::fs::write(&f, scale::path_scenario(2, n, 1)).expect("write scenario");
        files.push(f);
    }
    println!(
        "median of {REPEATS} solves each; armcheck: whole plan, 4 starts; peers: one start, set-up excluded"
    );
    println!(
        "  {:<31} {:>14} {:>9}  {:>14} {:>9} {:>8}  {:>14} {:>9} {:>8}  binding",
        "problem", "T armcheck (s)", "ms", "T IPOPT", "ms", "x", "T SLSQP", "ms", "x"
    );
    // `cargo bench` passes `--bench`; other arguments select problems by name.
    let filter: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    for file in &files {
        let stem = file.file_stem().unwrap_or_default().to_string_lossy();
        if !filter.is_empty() && !filter.iter().any(|f| stem.contains(f.as_str())) {
            continue;
        }
        let sc = scenario::load(file).expect("scenario loads");
        let first = plan::plan(&sc).expect("plans");
        let mut t: Vec<f64> = (0..REPEATS)
            .map(|_| {
                let clock = Instant::now();
                black_box(plan::plan(black_box(&sc)).expect("plans"));
                clock.elapsed().as_secs_f64()
            })
            .collect();
        t.sort_by(f64::total_cmp);
        let ours = t[REPEATS / 2];
        let out = Command::new(&python)
            .arg(root.join("tests/reference/peer_planner.py"))
            .arg(file)
            .arg(REPEATS.to_string())
            .output()
            .expect("python runs");
        let peer: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
            panic!(
                "peer on {}: {e}: {}",
                file.display(),
                String::from_utf8_lossy(&out.stderr)
            )
        });
        let ours_t = first.total_time();
        let cell = |solver: &str| {
            let p = &peer[solver];
            let tp = p["T"].as_f64().unwrap_or(f64::NAN);
            let ms = p["time_s"].as_f64().unwrap_or(f64::NAN) * 1e3;
            // `!`: the peer did not report success; `?`: it did, at a T that is not armcheck's.
            let ok = if p["success"].as_bool() != Some(true) {
                "!"
            } else if ((tp - ours_t) / ours_t).abs() > SAME_T_REL {
                "?"
            } else {
                ""
            };
            format!("{tp:>13.9}{ok:1} {ms:>9.2} {:>7.1}x", ms / (ours * 1e3))
        };
        println!(
            "  {:<31} {:>14.9} {:>9.2}  {}  {}  {} ({})",
            sc.name,
            first.total_time(),
            ours * 1e3,
            cell("ipopt"),
            cell("slsqp"),
            scale::active_kinds(&sc, &first).join(", "),
            first.status.name()
        );
    }
    println!(
        "  x: the peer's time over armcheck's; !: the peer did not report success; ?: it did, at a T more than {SAME_T_REL:e} from armcheck's"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
