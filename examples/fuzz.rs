//! Mutation fuzzing of the `armcheck` binary: shipped scenarios mutated at random (hostile
//! numbers, wrong types, deleted, duplicated and swapped lines, unknown keys, flipped bytes,
//! truncation, multiplied via points), each run through `armcheck run` in a child process; a
//! URDF scenario's arm file is mutated the same way half the time, and a third of the cases give
//! its first link a COLLADA visual, the mesh file mutated too (the recordings parse it).
//! Any exit other than 0, 1 or 2, a panic message, a signal (abort) or no answer within the
//! time limit is a failure; failing inputs are kept in `--keep` for replay.
//!
//! ```text
//! cargo run --release --example fuzz -- --seconds 600 [--seed 1] [--jobs 2] [--timeout 360]
//! ```
//!
//! Build the binary first (`cargo build --release`); the example runs the `armcheck` beside
//! its own directory (`target/release/armcheck`), or the one given with `--bin`.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use rand::seq::IndexedRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// No answer within this is a hang (s): above the longest run the tool's bounds allow, a Monte
/// Carlo study at `bounds::MAX_STUDY_WORK` (about 4 minutes on one core, which is what each of
/// two jobs on two cores gets), with room for the machine's variation. A mutated P1 study whose
/// torque limit became 4e-2 N m plans a 38.6 s motion and its 200 samples take 81 s alone
/// (seed 25): bounded work, which the former 60 s called a hang.
const HANG_SECONDS: u64 = 360;

/// Values that break careless arithmetic.
const HOSTILE_NUMBERS: &[&str] = &[
    "0",
    "-0.0",
    "-1",
    "1",
    "1e300",
    "-1e300",
    "5e-324",
    "-5e-324",
    "2.2250738585072014e-308",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "1e9",
    "1e-9",
    "1e15",
    "1e-15",
    "1e6",
    "65",
    "33",
    "200",
    "201",
    "1000000000",
    "18446744073709551615",
    "9223372036854775807",
    "-9223372036854775808",
    "0.5",
    "1.0000001",
    "3.0e2",
    "0x10",
    "1_000",
    "+1",
];

/// Values of the wrong type.
const WRONG_TYPES: &[&str] = &[
    "\"text\"",
    "true",
    "false",
    "[]",
    "[1, 2, 3]",
    "{}",
    "{ a = 1 }",
    "[[1], [2]]",
    "\"\"",
    "1979-05-27",
    "[\"a\"]",
];

/// Keys a scenario knows, to insert where they do not belong or with hostile values.
const KEYS: &[&str] = &[
    "name",
    "description",
    "angle_unit",
    "gravity",
    "armature",
    "links",
    "points",
    "velocity",
    "acceleration",
    "jerk",
    "torque",
    "min_interval",
    "starts",
    "seed",
    "max_iterations",
    "torque_samples",
    "intervals",
    "torque_headroom",
    "time_limit",
    "trace",
    "enabled",
    "control_rate",
    "substeps",
    "natural_frequency",
    "damping_ratio",
    "settle_time",
    "mass_scale",
    "inertia_scale",
    "payload",
    "viscous_friction",
    "coulomb_friction",
    "position_noise",
    "velocity_noise",
    "initial_offset",
    "max_tracking_error",
    "rms_tracking_error",
    "final_error",
    "allow_saturation",
    "plan_limits",
    "expect",
    "expect_failures",
];

const TABLES: &[&str] = &["[arm]", "[path]", "[limits]", "[plan]", "[sim]", "[checks]"];

struct Options {
    seconds: f64,
    seed: u64,
    jobs: usize,
    timeout: Duration,
    bin: PathBuf,
    keep: PathBuf,
}

fn options() -> Options {
    let mut o = Options {
        seconds: 60.0,
        seed: 1,
        jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
        timeout: Duration::from_secs(HANG_SECONDS),
        bin: std::env::current_exe()
            .ok()
            .and_then(|p| Some(p.parent()?.parent()?.join("armcheck")))
            .unwrap_or_else(|| PathBuf::from("target/release/armcheck")),
        keep: PathBuf::from("fuzz-failures"),
    };
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < args.len() {
        let value = args.get(i + 1).cloned().unwrap_or_default();
        match args[i].as_str() {
            "--seconds" => o.seconds = value.parse().expect("--seconds N"),
            "--seed" => o.seed = value.parse().expect("--seed N"),
            "--jobs" => o.jobs = value.parse().expect("--jobs N"),
            "--timeout" => o.timeout = Duration::from_secs_f64(value.parse().expect("--timeout S")),
            "--bin" => o.bin = PathBuf::from(value),
            "--keep" => o.keep = PathBuf::from(value),
            other => panic!("unknown option {other}"),
        }
        i += 2;
    }
    o
}

/// The byte ranges of the number tokens in `text`.
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts =
            b[i].is_ascii_digit() || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        let after_word = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts && !after_word {
            let j = i
                + 1
                + b[i + 1..]
                    .iter()
                    .take_while(|c| {
                        c.is_ascii_digit() || matches!(c, b'.' | b'e' | b'E' | b'-' | b'+')
                    })
                    .count();
            out.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// One random mutation of `text`.
fn mutate(text: &str, rng: &mut ChaCha8Rng) -> String {
    let lines: Vec<&str> = text.lines().collect();
    match rng.random_range(0..10) {
        0 | 1 => {
            // A number becomes a hostile one, or a scaled one.
            let nums = numbers(text);
            let Some(&(a, b)) = nums.choose(rng) else {
                return text.into();
            };
            let new = if rng.random_bool(0.7) {
                HOSTILE_NUMBERS.choose(rng).unwrap().to_string()
            } else {
                let v: f64 = text[a..b].parse().unwrap_or(1.0);
                format!("{:e}", v * 10f64.powi(rng.random_range(-12..12)))
            };
            format!("{}{}{}", &text[..a], new, &text[b..])
        }
        2 => {
            // A value becomes one of the wrong type.
            let nums = numbers(text);
            let Some(&(a, b)) = nums.choose(rng) else {
                return text.into();
            };
            format!(
                "{}{}{}",
                &text[..a],
                WRONG_TYPES.choose(rng).unwrap(),
                &text[b..]
            )
        }
        3 if !lines.is_empty() => {
            let k = rng.random_range(0..lines.len());
            let mut l = lines.clone();
            l.remove(k);
            l.join("\n")
        }
        4 if !lines.is_empty() => {
            let k = rng.random_range(0..lines.len());
            let mut l = lines.clone();
            l.insert(k, lines[k]);
            l.join("\n")
        }
        5 if lines.len() > 1 => {
            let (a, b) = (
                rng.random_range(0..lines.len()),
                rng.random_range(0..lines.len()),
            );
            let mut l = lines.clone();
            l.swap(a, b);
            l.join("\n")
        }
        6 => {
            // A key with a hostile value, in a random table (or at the top).
            let key = KEYS.choose(rng).unwrap();
            let value = if rng.random_bool(0.6) {
                HOSTILE_NUMBERS.choose(rng).unwrap()
            } else {
                WRONG_TYPES.choose(rng).unwrap()
            };
            let table = TABLES.choose(rng).unwrap();
            match text.find(table) {
                Some(at) => {
                    let end = at + table.len();
                    format!("{}\n{key} = {value}{}", &text[..end], &text[end..])
                }
                None => format!("{table}\n{key} = {value}\n{text}"),
            }
        }
        7 => {
            // Bytes: flip one, insert one, or cut the file.
            let mut bytes = text.as_bytes().to_vec();
            if bytes.is_empty() {
                return text.into();
            }
            let k = rng.random_range(0..bytes.len());
            match rng.random_range(0..3) {
                0 => bytes[k] ^= 1 << rng.random_range(0..8),
                1 => bytes.insert(k, *b"[]{}=\",#\n\\\0".choose(rng).unwrap()),
                _ => bytes.truncate(k),
            }
            String::from_utf8_lossy(&bytes).into_owned()
        }
        8 => {
            // Many more via points: one point line repeated.
            let Some(k) = lines
                .iter()
                .position(|l| l.trim_start().starts_with('[') && l.trim_end().ends_with("],"))
            else {
                return text.into();
            };
            let times = *[2usize, 10, 100, 199, 300, 5000].choose(rng).unwrap();
            let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
            for _ in 0..times {
                l.insert(k, lines[k].to_string());
            }
            l.join("\n")
        }
        _ => {
            // A table twice, or a table header broken.
            let table = TABLES.choose(rng).unwrap();
            if rng.random_bool(0.5) {
                format!("{text}\n{table}\n")
            } else {
                text.replacen(table, &table[..table.len() - 1], 1)
            }
        }
    }
}

/// What became of one input.
enum Outcome {
    Exit(i32),
    Failure(String),
}

fn run(bin: &Path, file: &Path, out: &Path, timeout: Duration) -> Outcome {
    let mut child = match Command::new(bin)
        .args([
            "run",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
    {
        Ok(c) => c,
        Err(e) => return Outcome::Failure(format!("cannot start {}: {e}", bin.display())),
    };
    let clock = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if clock.elapsed() > timeout => {
                let _ = child.kill();
                let _ = child.wait();
                return Outcome::Failure(format!("hang: no answer in {timeout:?}"));
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(2)),
            Err(e) => return Outcome::Failure(format!("wait failed: {e}")),
        }
    }
    let output = match child.wait_with_output() {
        Ok(o) => o,
        Err(e) => return Outcome::Failure(format!("wait failed: {e}")),
    };
    let stderr = String::from_utf8_lossy(&output.stderr);
    match output.status.code() {
        None => Outcome::Failure(format!("killed by a signal (abort): {stderr}")),
        Some(_) if stderr.contains("panicked") => Outcome::Failure(format!("panic: {stderr}")),
        Some(c @ 0..=2) => Outcome::Exit(c),
        Some(c) => Outcome::Failure(format!("exit {c}: {stderr}")),
    }
}

/// The COLLADA file the fuzzer mutates: one triangle in units of 0.5 m (the recordings tests'
/// too).
const MESH_DAE: &str = include_str!("../tests/meshes/triangle.dae");

/// The shipped text of arm `name`.
fn arm_text_of<'a>(arms: &'a [(String, String)], name: &str) -> &'a String {
    &arms
        .iter()
        .find(|(n, _)| n == name)
        .expect("a shipped arm")
        .1
}

fn main() {
    let o = options();
    assert!(
        o.bin.is_file(),
        "no armcheck binary at {} (cargo build --release, or --bin PATH)",
        o.bin.display()
    );
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut seeds: Vec<(String, String)> = Vec::new();
    let mut stack = vec![root];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "toml") {
                seeds.push((
                    p.file_stem().unwrap().to_string_lossy().into_owned(),
                    std::fs::read_to_string(&p).unwrap(),
                ));
            }
        }
    }
    seeds.sort();
    // The shipped URDF arms, which URDF scenarios name as `arms/<file>`: each case gets its own
    // copy beside it, the one it names mutated half the time.
    let arms_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/arms");
    let mut arms: Vec<(String, String)> = std::fs::read_dir(&arms_dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "urdf"))
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read_to_string(&p).unwrap(),
            )
        })
        .collect();
    arms.sort();
    let work = std::env::temp_dir().join(format!("armcheck-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&work).unwrap();
    let deadline = Instant::now() + Duration::from_secs_f64(o.seconds);
    let clock = Instant::now();
    let count = AtomicUsize::new(0);
    let exits = [
        AtomicUsize::new(0),
        AtomicUsize::new(0),
        AtomicUsize::new(0),
    ];
    let failures: Mutex<Vec<(String, String)>> = Mutex::new(Vec::new());
    let slowest = Mutex::new((0.0f64, String::new()));
    std::thread::scope(|scope| {
        for worker in 0..o.jobs {
            let (seeds, arms, work, failures, count, exits, slowest, o) = (
                &seeds, &arms, &work, &failures, &count, &exits, &slowest, &o,
            );
            scope.spawn(move || {
                let mut rng = ChaCha8Rng::seed_from_u64(
                    o.seed.wrapping_mul(1000).wrapping_add(worker as u64),
                );
                let case_dir = work.join(format!("case-{worker}"));
                std::fs::create_dir_all(case_dir.join("arms")).unwrap();
                let file = case_dir.join("case.toml");
                let out = work.join(format!("out-{worker}"));
                while Instant::now() < deadline {
                    let (name, text) = seeds.choose(&mut rng).unwrap();
                    let mut text = text.clone();
                    for _ in 0..rng.random_range(1..=3) {
                        text = mutate(&text, &mut rng);
                    }
                    std::fs::write(&file, &text).unwrap();
                    let mut urdf_mutated = None;
                    // A third of the cases give the URDF's first link a COLLADA visual, the
                    // file mutated: the recordings parse it.
                    let mut mesh = MESH_DAE.to_string();
                    let with_mesh = rng.random_bool(1.0 / 3.0);
                    if with_mesh {
                        for _ in 0..rng.random_range(1..=3) {
                            mesh = mutate(&mesh, &mut rng);
                        }
                    }
                    std::fs::write(case_dir.join("arms/mesh.dae"), &mesh).unwrap();
                    for (arm, arm_text) in arms {
                        let named = text.contains(&format!("arms/{arm}"));
                        let mut arm_text = if named && rng.random_bool(0.5) {
                            let mut t = arm_text.clone();
                            for _ in 0..rng.random_range(1..=3) {
                                t = mutate(&t, &mut rng);
                            }
                            t
                        } else {
                            arm_text.clone()
                        };
                        if named && with_mesh {
                            arm_text = arm_text.replacen(
                                "</link>",
                                "<visual><geometry><mesh filename=\"mesh.dae\"/></geometry></visual></link>",
                                1,
                            );
                        }
                        if named && (with_mesh || &arm_text != arm_text_of(arms, arm)) {
                            urdf_mutated = Some(arm_text.clone());
                        }
                        std::fs::write(case_dir.join("arms").join(arm), arm_text).unwrap();
                    }
                    let n = count.fetch_add(1, Ordering::Relaxed);
                    let started = Instant::now();
                    let outcome = run(&o.bin, &file, &out, o.timeout);
                    let took = started.elapsed().as_secs_f64();
                    {
                        let mut s = slowest.lock().unwrap();
                        if took > s.0 {
                            *s = (took, format!("case {n} (from {name})"));
                        }
                    }
                    match outcome {
                        Outcome::Exit(c) => {
                            exits[c as usize].fetch_add(1, Ordering::Relaxed);
                        }
                        Outcome::Failure(why) => {
                            let _ = std::fs::create_dir_all(&o.keep);
                            let kept = o.keep.join(format!("case-{n}-{name}.toml"));
                            let _ = std::fs::write(&kept, &text);
                            if let Some(u) = &urdf_mutated {
                                let _ = std::fs::write(kept.with_extension("urdf"), u);
                                if with_mesh {
                                    let _ = std::fs::write(kept.with_extension("dae"), &mesh);
                                }
                            }
                            eprintln!(
                                "FAILURE {}: {}",
                                kept.display(),
                                why.lines().next().unwrap_or("")
                            );
                            failures
                                .lock()
                                .unwrap()
                                .push((kept.display().to_string(), why));
                        }
                    }
                }
            });
        }
    });
    let _ = std::fs::remove_dir_all(&work);
    let failures = failures.into_inner().unwrap();
    let (slow, which) = slowest.into_inner().unwrap();
    let [e0, e1, e2] = exits.map(|e| e.into_inner());
    println!(
        "fuzz: {} cases in {:.0} s on {} jobs (seed {}): exit 0 {e0}, exit 1 {e1}, exit 2 {e2}; slowest {slow:.2} s ({which})",
        count.into_inner(),
        clock.elapsed().as_secs_f64(),
        o.jobs,
        o.seed
    );
    println!(
        "fuzz: {} passed, {} failed (panics, aborts, hangs, other exits)",
        e0 + e1 + e2,
        failures.len()
    );
    if !failures.is_empty() {
        std::process::exit(1);
    }
}
