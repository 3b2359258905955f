//! Hostile trajectory files: seeded mutations of the shipped YAML, CSV and rosbag2 files (bytes
//! flipped, cut, duplicated, numbers swapped for `nan`, `1e400`, `-0`, lines dropped or
//! repeated) never panic or hang the reader, and nothing that is read passes with a maximum
//! that is not finite. `ARMCHECK_FUZZ_CASES` sets the cases per file (default 120),
//! `ARMCHECK_FUZZ_SEED` the seed (default 18).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use armcheck::{run, scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const TOKENS: [&str; 12] = [
    "nan", ".nan", "1e400", "-0", "-1e308", "", ",", ":", "- ", "[", "}", "\n",
];

fn mutate(rng: &mut ChaCha8Rng, bytes: &[u8]) -> Vec<u8> {
    let mut out = bytes.to_vec();
    for _ in 0..rng.random_range(1..4) {
        if out.is_empty() {
            break;
        }
        let at = rng.random_range(0..out.len());
        match rng.random_range(0..6) {
            0 => out[at] ^= 1 << rng.random_range(0..8),
            1 => out.truncate(at),
            2 => {
                let token = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
                let end = (at + rng.random_range(0..8)).min(out.len());
                out.splice(at..end, token.iter().copied());
            }
            3 => {
                // Drop a line.
                let start = out[..at]
                    .iter()
                    .rposition(|&b| b == b'\n')
                    .map_or(0, |i| i + 1);
                let end = out[at..]
                    .iter()
                    .position(|&b| b == b'\n')
                    .map_or(out.len(), |i| at + i + 1);
                out.drain(start..end);
            }
            4 => {
                // Repeat a stretch.
                let end = (at + rng.random_range(1..200)).min(out.len());
                let piece = out[at..end].to_vec();
                out.splice(at..at, piece);
            }
            _ => out.insert(at, rng.random()),
        }
    }
    out
}

#[test]
fn mutated_trajectory_files_never_panic_nor_pass_unchecked() {
    let cases: usize = std::env::var("ARMCHECK_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(120);
    let dir = std::env::temp_dir().join(format!("armcheck-traj-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let urdf = std::fs::canonicalize("scenarios/arms/ur5e.urdf").unwrap();
    let seed = std::env::var("ARMCHECK_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(18);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut read = 0;
    for (file, share) in [
        ("ruckig-switches.yaml", 1),
        ("ruckig-switches.csv", 1),
        ("ruckig-cubic.yaml", 1),
        ("toppra-100hz.mcap", 4),
    ] {
        let original = std::fs::read(Path::new("scenarios/trajectories/ur5e").join(file)).unwrap();
        for case in 0..cases / share {
            let bytes = mutate(&mut rng, &original);
            let path = dir.join(file);
            std::fs::write(&path, &bytes).unwrap();
            let text = format!(
                "[arm]\nurdf = \"{}\"\n[trajectory]\nfile = \"{}\"\njoints = {{ shoulder_pan_joint = \"joint1\", shoulder_lift_joint = \"joint2\", elbow_joint = \"joint3\", wrist_1_joint = \"joint4\", wrist_2_joint = \"joint5\", wrist_3_joint = \"joint6\" }}\n[limits]\nvelocity = 1.5\nacceleration = 4.0\njerk = 40.0\n",
                urdf.display(),
                path.display()
            );
            let sc = scenario::parse(&text, &dir.join("s.toml")).unwrap();
            let outcome = catch_unwind(AssertUnwindSafe(|| run::trajectory(&sc)));
            let kept = dir.join(format!("failing-{case}-{file}"));
            match outcome {
                Err(_) => {
                    std::fs::write(&kept, &bytes).unwrap();
                    panic!(
                        "{file} case {case}: the reader panicked (kept as {})",
                        kept.display()
                    );
                }
                Ok(Err(e)) => {
                    let m = e.to_string();
                    assert!(m.contains(file), "{file} case {case}: {m}");
                }
                Ok(Ok(plan)) => {
                    read += 1;
                    if plan.passed() {
                        for (quantity, peaks) in plan.verification.max.iter() {
                            assert!(
                                peaks.iter().all(|p| p.value.is_finite()),
                                "{file} case {case}: passed with a {quantity:?} maximum not finite"
                            );
                        }
                    }
                }
            }
        }
    }
    // Some mutations are still valid trajectories (a digit flipped): the checks ran on them.
    assert!(read > 0, "no mutated file was readable");
    let _ = std::fs::remove_dir_all(&dir);
}
