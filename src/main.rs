//! The `armcheck` command: parses arguments, calls the library, maps outcomes to exit codes
//! (0 every scenario passed, 1 a plan failed its checks, 2 an error such as a bad scenario).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

use armcheck::{plan, report, scenario};

#[derive(Parser)]
#[command(
    version,
    about = "Plans minimum-time robot-arm motions and proves them before any hardware moves."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Plan the minimum-time trajectory of each scenario (or validate its fixed intervals) and
    /// print the intervals, T and per-joint maxima against the limits.
    Plan {
        /// Scenario files (TOML).
        #[arg(required = true)]
        scenarios: Vec<PathBuf>,
        /// Print one JSON object per scenario (SI units) instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Plan, simulate in closed loop and check each scenario; write a JSON summary per
    /// scenario to the output directory.
    Run {
        /// Scenario files (TOML).
        #[arg(required = true)]
        scenarios: Vec<PathBuf>,
        /// Output directory (created if missing).
        #[arg(long, default_value = "recordings")]
        out: PathBuf,
        /// Also print each JSON summary.
        #[arg(long)]
        json: bool,
    },
    /// Open a recording (.rrd) in the Rerun viewer.
    View {
        /// The recording.
        file: PathBuf,
    },
    /// Run every scenario under the paths (default `scenarios/`) in parallel and compare each
    /// verdict with the one the scenario expects; print a summary table.
    Check {
        /// Scenario files or directories searched recursively for `*.toml`.
        paths: Vec<PathBuf>,
        /// Also write each JSON summary to this directory.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: the available cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
}

/// Exit code of an interrupted run (SIGINT or SIGTERM), as shells report a SIGINT.
const INTERRUPTED: i32 = 130;

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Interrupted, give up what is being written: no file appears under a final name, and no
    // temporary file is left behind.
    if let Err(e) = ctrlc::set_handler(|| {
        let removed = armcheck::output::remove_pending();
        eprintln!("armcheck: interrupted; removed {removed} unfinished file(s)");
        std::process::exit(INTERRUPTED);
    }) {
        eprintln!(
            "warning: no interrupt handler ({e}): an interrupted run may leave hidden temporary files"
        );
    }
    match cli.command {
        Command::Plan { scenarios, json } => {
            let mut code = 0u8;
            for path in &scenarios {
                let outcome = match scenario::load(path) {
                    Ok(s) => {
                        let p = plan::plan(&s);
                        if json {
                            let r = report::plan_report(&s, &p);
                            let text = if scenarios.len() == 1 {
                                serde_json::to_string_pretty(&r)
                            } else {
                                serde_json::to_string(&r)
                            };
                            println!("{}", text.expect("a report serialises"));
                        } else {
                            print!("{}", report::plan_text(&s, &p));
                        }
                        if p.passed() { 0 } else { 1 }
                    }
                    Err(e) => {
                        eprintln!("error: {e}");
                        2
                    }
                };
                code = code.max(outcome);
            }
            ExitCode::from(code)
        }
        Command::Run {
            scenarios,
            out,
            json,
        } => {
            let mut code = 0u8;
            for path in &scenarios {
                code = code.max(match run_one(path, &out) {
                    Ok((run, value)) => {
                        if json {
                            println!(
                                "{}",
                                serde_json::to_string_pretty(&value).expect("serialises")
                            );
                        } else {
                            print!("{}", report::run_text(&run));
                        }
                        if run.verdict.passed { 0 } else { 1 }
                    }
                    Err(e) => {
                        eprintln!("error: {e:#}");
                        2
                    }
                });
            }
            ExitCode::from(code)
        }
        Command::Check { paths, out, jobs } => check(paths, out, jobs),
        Command::View { file } => view(&file),
    }
}

/// Every scenario file under `paths`, sorted.
fn discover(paths: &[PathBuf]) -> Vec<PathBuf> {
    fn walk(p: &std::path::Path, out: &mut Vec<PathBuf>) {
        if p.is_dir() {
            if let Ok(entries) = std::fs::read_dir(p) {
                for e in entries.flatten() {
                    walk(&e.path(), out);
                }
            }
        } else if p.extension().is_some_and(|e| e == "toml") {
            out.push(p.to_path_buf());
        }
    }
    let mut files = Vec::new();
    for p in paths {
        if p.is_file() {
            files.push(p.clone());
        } else {
            walk(p, &mut files);
        }
    }
    files.sort();
    files.dedup();
    files
}

/// `armcheck check`: runs the scenarios on `jobs` threads, a progress bar on a terminal and a
/// plain line per scenario otherwise, then the summary table.
fn check(paths: Vec<PathBuf>, out: Option<PathBuf>, jobs: Option<usize>) -> ExitCode {
    use std::io::IsTerminal;
    use std::sync::Mutex;
    use std::sync::atomic::{AtomicUsize, Ordering};

    let paths = if paths.is_empty() {
        vec![PathBuf::from("scenarios")]
    } else {
        paths
    };
    let files = discover(&paths);
    if files.is_empty() {
        eprintln!(
            "error: no scenario (*.toml) under {}",
            paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
        return ExitCode::from(2);
    }
    let clock = std::time::Instant::now();
    let jobs = jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, files.len());
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(files.len() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} {elapsed} {msg}")
                .expect("valid template"),
        );
        bar
    });
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Row, String>>>> = Mutex::new(vec![None; files.len()]);
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(path) = files.get(i) else { break };
                    let result = match &out {
                        Some(dir) => run_one(path, dir).map(|(run, _)| Row::of(&run)),
                        None => scenario::load(path)
                            .map(|sc| Row::of(&armcheck::run::run(sc)))
                            .map_err(anyhow::Error::from),
                    }
                    .map_err(|e| format!("{e:#}"));
                    let line = match &result {
                        Ok(r) => format!(
                            "{} {}",
                            if r.as_expected { "ok  " } else { "FAIL" },
                            path.display()
                        ),
                        Err(e) => format!("ERR  {e}"),
                    };
                    match &bar {
                        Some(b) => {
                            b.set_message(path.display().to_string());
                            b.inc(1);
                        }
                        None => eprintln!("{line}"),
                    }
                    results.lock().expect("no worker panics")[i] = Some(result);
                }
            });
        }
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let results = results.into_inner().expect("no worker panics");
    println!(
        "{:<56} {:<15} {:>11} {:>12} {:>10} {:>8} {:>8}  result",
        "scenario", "plan", "T [s]", "max err [rad]", "saturated", "verdict", "expected"
    );
    let (mut mismatches, mut errors) = (0, 0);
    for (path, result) in files.iter().zip(results) {
        match result.expect("every scenario ran") {
            Ok(r) => {
                if !r.as_expected {
                    mismatches += 1;
                }
                println!(
                    "{:<56} {:<15} {:>11.6} {:>12} {:>10} {:>8} {:>8}  {}",
                    path.display().to_string(),
                    r.status,
                    r.total_time,
                    r.max_error.map_or("-".into(), |e| format!("{e:.2e}")),
                    r.saturated.map_or("-", |s| if s { "yes" } else { "no" }),
                    if r.passed { "pass" } else { "fail" },
                    r.expected,
                    if r.as_expected {
                        "ok"
                    } else {
                        "NOT AS EXPECTED"
                    }
                );
                if !r.as_expected {
                    for m in &r.failures {
                        println!("    {m}");
                    }
                }
            }
            Err(e) => {
                errors += 1;
                println!("{:<56} error: {e}", path.display().to_string());
            }
        }
    }
    let matched = files.len() - mismatches - errors;
    println!(
        "{} scenarios in {:.2} s on {jobs} threads: {matched} as expected, {mismatches} not, {errors} errors",
        files.len(),
        clock.elapsed().as_secs_f64(),
    );
    println!("check: {matched} passed, {} failed", mismatches + errors);
    ExitCode::from(if errors > 0 {
        2
    } else if mismatches > 0 {
        1
    } else {
        0
    })
}

/// One line of the `check` summary.
#[derive(Clone)]
struct Row {
    status: &'static str,
    total_time: f64,
    max_error: Option<f64>,
    saturated: Option<bool>,
    passed: bool,
    expected: &'static str,
    as_expected: bool,
    failures: Vec<String>,
}

impl Row {
    fn of(run: &armcheck::run::Run) -> Self {
        let v = &run.verdict;
        Self {
            status: run.plan.status.name(),
            total_time: run.plan.total_time(),
            max_error: run.sim.as_ref().map(|s| {
                s.summary
                    .max_tracking_error
                    .iter()
                    .copied()
                    .fold(0.0, f64::max)
            }),
            saturated: run.sim.as_ref().map(|s| s.summary.saturated),
            passed: v.passed,
            expected: match v.expected {
                armcheck::simulate::Expectation::Pass => "pass",
                armcheck::simulate::Expectation::Fail => "fail",
            },
            as_expected: v.as_expected,
            failures: v
                .checks
                .iter()
                .filter(|c| !c.passed)
                .map(|c| c.message.clone())
                .collect(),
        }
    }
}

/// Runs one scenario and writes `out`/STEM.json, STEM.mcap, STEM.rrd and STEM.svg, each
/// atomically (the recordings only when the plan was simulated).
fn run_one(
    path: &std::path::Path,
    out: &std::path::Path,
) -> anyhow::Result<(armcheck::run::Run, serde_json::Value)> {
    let sc = scenario::load(path)?;
    // An unusable output directory is an error before the run, not after it.
    std::fs::create_dir_all(out)
        .with_context(|| format!("cannot create the output directory {}", out.display()))?;
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scenario".into());
    // The MCAP recording streams from the simulation; the rest is written after it.
    let (run, recorder) = armcheck::run::run_observed(sc, |sc, plan| {
        armcheck::record::Recorder::start(out, &stem, sc, &plan.trajectory)
    });
    let value = report::run_report(&run);
    let json = serde_json::to_string_pretty(&value)?;
    if let (Some(recorder), Some(rec)) = (
        recorder,
        armcheck::record::Recording::new(&run, path, json.clone()),
    ) {
        recorder
            .finish(&rec)
            .with_context(|| format!("{}: recordings not written", path.display()))?;
    }
    armcheck::output::write_atomic(&out.join(format!("{stem}.json")), json.as_bytes())?;
    Ok((run, value))
}

/// `armcheck view FILE`: the Rerun viewer on PATH, or how to get a matching one.
fn view(file: &std::path::Path) -> ExitCode {
    if !file.is_file() {
        eprintln!("error: {}: no such recording", file.display());
        return ExitCode::from(2);
    }
    if file.extension().is_some_and(|e| e == "mcap") {
        let rrd = file.with_extension("rrd");
        eprintln!(
            "error: {} is the Foxglove recording: open it in Foxglove (Open local file).{}",
            file.display(),
            if rrd.is_file() {
                format!(
                    " `armcheck view {}` opens the same run in Rerun.",
                    rrd.display()
                )
            } else {
                String::new()
            }
        );
        return ExitCode::from(2);
    }
    match std::process::Command::new("rerun").arg(file).status() {
        Ok(status) => ExitCode::from(if status.success() { 0 } else { 2 }),
        Err(_) => {
            eprintln!(
                "error: the Rerun viewer (`rerun`) is not on PATH. Install the one matching these recordings with\n    pip install rerun-sdk==0.36.3\nthen run `armcheck view {}` again.",
                file.display()
            );
            ExitCode::from(2)
        }
    }
}
