//! The `armcheck` command: parses arguments, calls the library, maps outcomes to exit codes
//! (0 every scenario passed, 1 a plan failed its checks, 2 an error such as a bad scenario).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};

use armcheck::batch::{self, Exit};
use armcheck::trajectory::export;
use armcheck::{report, run, scenario};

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
        /// Write the plan as a trajectory_msgs/JointTrajectory (.yaml, as `ros2 topic pub`
        /// takes it) or CSV (.csv): positions, velocities and accelerations at every knot
        /// (quintic Hermite under ros2_control reproduces each cubic exactly), its times
        /// rounded to whole nanoseconds. What is reported is the exported trajectory's check.
        #[arg(long, value_name = "FILE")]
        export: Option<PathBuf>,
        /// Resample the exported plan at this rate (Hz) instead of at its knots.
        #[arg(long, value_name = "HZ", requires = "export")]
        export_rate: Option<f64>,
    },
    /// Plan (or read), simulate in closed loop and check each scenario; write a JSON summary
    /// and the recordings per scenario to the output directory.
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
        /// Validate these trajectory files (.yaml, .csv, .mcap) with the one scenario's arm,
        /// limits, simulation and checks, instead of its own path or trajectory.
        #[arg(long, value_name = "FILE", num_args = 1..)]
        trajectory: Vec<String>,
        /// Also write a JUnit XML report (one testsuite per scenario, one testcase per check).
        #[arg(long, value_name = "FILE")]
        junit: Option<PathBuf>,
        /// Replay sample I of the scenario's Monte Carlo study (its [sim] parameters, in place
        /// of the nominal run) and write its recordings.
        #[arg(long, value_name = "I", conflicts_with = "partition")]
        sample: Option<usize>,
        /// Run one shard of the Monte Carlo samples: `hash:K/N` or `count:K/N`; combine the
        /// shards' JSON reports with `armcheck merge`.
        #[arg(long, value_name = "KIND:K/N")]
        partition: Option<batch::Partition>,
    },
    /// Combine the JSON reports of a Monte Carlo study's shards (`run --partition`) into the
    /// report one machine gives, and judge the study's checks.
    Merge {
        /// The shards' JSON reports.
        #[arg(required = true)]
        reports: Vec<PathBuf>,
        /// Write the merged JSON report here.
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        /// Print the merged JSON report instead of the text.
        #[arg(long)]
        json: bool,
        /// Also write a JUnit XML report of the merged checks.
        #[arg(long, value_name = "FILE")]
        junit: Option<PathBuf>,
        /// Write the study's figure (SVG) here.
        #[arg(long, value_name = "FILE")]
        svg: Option<PathBuf>,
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
        /// Validate these trajectory files (names or quoted glob patterns such as
        /// 'out/*.yaml') with the one scenario given, one row per file.
        #[arg(long, value_name = "FILE", num_args = 1..)]
        trajectory: Vec<String>,
        /// Also write a JUnit XML report (one testsuite per scenario, one testcase per check).
        #[arg(long, value_name = "FILE")]
        junit: Option<PathBuf>,
        /// Run one shard of the scenarios: `hash:K/N` (stable: a scenario's shard never changes
        /// when others are added) or `count:K/N` (every N-th of the sorted list), 1 <= K <= N.
        #[arg(long, value_name = "KIND:K/N")]
        partition: Option<batch::Partition>,
    },
}

/// Exit code of an interrupted run (SIGINT or SIGTERM), as shells report a SIGINT.
const INTERRUPTED: i32 = 130;

/// Variables of the Rerun SDK that would change what armcheck writes: `RERUN=off` disables
/// even the in-memory stream the SDK builds a blueprint on, which then panics (re_sdk 0.36.3,
/// `blueprint/api.rs`), and `_RERUN_TEST_FORCE_SAVE` sends every stream to one file.
const RERUN_OVERRIDES: [&str; 2] = ["RERUN", "_RERUN_TEST_FORCE_SAVE"];

/// A recording is a product of the run, written whatever the Rerun SDK's variables say; they
/// cannot be removed from this process without `unsafe`, so armcheck runs itself again without
/// them and exits as that run does (128 + the signal when a signal ends it).
fn without_rerun_overrides() -> Option<ExitCode> {
    if RERUN_OVERRIDES
        .iter()
        .all(|v| std::env::var_os(v).is_none())
    {
        return None;
    }
    let exe = std::env::current_exe().ok()?;
    let mut child = std::process::Command::new(exe);
    child.args(std::env::args_os().skip(1));
    for v in RERUN_OVERRIDES {
        child.env_remove(v);
    }
    let status = child.status().ok()?;
    let code = status.code().unwrap_or_else(|| {
        use std::os::unix::process::ExitStatusExt;
        128 + status.signal().unwrap_or(0)
    });
    Some(ExitCode::from(u8::try_from(code).unwrap_or(2)))
}

fn main() -> ExitCode {
    if let Some(code) = without_rerun_overrides() {
        return code;
    }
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
    let code = match cli.command {
        // One plan to a file: refused before anything is planned.
        Command::Plan {
            scenarios, export, ..
        } if export.is_some() && scenarios.len() > 1 => {
            eprintln!("error: --export writes one plan: give one scenario");
            Exit::Error
        }
        Command::Plan {
            scenarios,
            json,
            export,
            export_rate,
        } => each(
            &scenarios,
            |p| p.as_path(),
            |path| {
                let sc = scenario::load(path)?;
                for note in &sc.notes {
                    eprintln!("note: {}: {note}", path.display());
                }
                let mut p = run::trajectory(&sc).with_context(|| path.display().to_string())?;
                if let Some(file) = &export {
                    let names: Vec<String> = sc.arm.joints.iter().map(|j| j.name.clone()).collect();
                    let written = export::export(&p.trajectory, &names, file, export_rate)
                        .with_context(|| format!("{}: not exported", path.display()))?;
                    p.replace_trajectory(written);
                    eprintln!("wrote {}", file.display());
                }
                if json {
                    let r = report::plan_report(&sc.name, &p, &sc.notes, &sc.locked);
                    let text = if scenarios.len() == 1 {
                        serde_json::to_string_pretty(&r)?
                    } else {
                        serde_json::to_string(&r)?
                    };
                    println!("{text}");
                } else {
                    print!("{}", report::plan_text(&sc.name, &p));
                }
                Ok(if p.passed() {
                    Exit::Passed
                } else {
                    Exit::Failed
                })
            },
        ),
        Command::Run {
            scenarios,
            out,
            json,
            trajectory,
            junit,
            sample,
            partition,
        } => match jobs_of(&scenarios, &trajectory) {
            Err(e) => {
                eprintln!("error: {e:#}");
                Exit::Error
            }
            Ok(mut jobs) => {
                for job in &mut jobs {
                    job.sample = sample;
                    job.samples = partition;
                }
                let mut exit = Exit::Passed;
                let mut outcomes = Vec::with_capacity(jobs.len());
                for job in &jobs {
                    let started = std::time::Instant::now();
                    let outcome = batch::guarded(&job.scenario, || {
                        let (run, value) = batch::run_job(job, Some(&out))?;
                        for note in &run.scenario.notes {
                            eprintln!("note: {}: {note}", job.scenario.display());
                        }
                        let row = batch::Row::of(&run, job, Some(&out), started);
                        if json {
                            println!("{}", serde_json::to_string_pretty(&value)?);
                        } else {
                            print!("{}", report::run_text(&run));
                            eprintln!("wrote {}", row.written.as_deref().unwrap_or_default());
                        }
                        Ok(row)
                    });
                    match outcome {
                        Ok(row) => {
                            exit = exit.max(if row.passed {
                                Exit::Passed
                            } else {
                                Exit::Failed
                            });
                            outcomes.push(Ok(row));
                        }
                        Err(e) => {
                            eprintln!("error: {e:#}");
                            exit = Exit::Error;
                            outcomes.push(Err(format!("{e:#}")));
                        }
                    }
                }
                exit.max(write_junit(junit.as_deref(), jobs.iter().zip(&outcomes)))
            }
        },
        Command::Check {
            paths,
            out,
            jobs,
            trajectory,
            junit,
            partition,
        } if !trajectory.is_empty() => match jobs_of(&paths, &trajectory) {
            Err(e) => {
                eprintln!("error: {e:#}");
                Exit::Error
            }
            Ok(files) => {
                let files = shard(files, &paths, partition);
                let done = batch::check(files, out.as_deref(), jobs);
                print!("{}", done.table());
                done.exit().max(write_junit(
                    junit.as_deref(),
                    done.files.iter().zip(&done.results),
                ))
            }
        },
        Command::Check {
            paths,
            out,
            jobs,
            junit,
            partition,
            ..
        } => {
            let paths = if paths.is_empty() {
                vec![PathBuf::from("scenarios")]
            } else {
                paths
            };
            let files: Vec<batch::Job> = batch::discover(&paths)
                .iter()
                .map(|p| batch::Job::scenario(p))
                .collect();
            if files.is_empty() {
                let shown: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
                eprintln!("error: no scenario (*.toml) under {}", shown.join(", "));
                Exit::Error
            } else {
                let files = shard(files, &paths, partition);
                let done = batch::check(files, out.as_deref(), jobs);
                print!("{}", done.table());
                done.exit().max(write_junit(
                    junit.as_deref(),
                    done.files.iter().zip(&done.results),
                ))
            }
        }
        Command::Merge {
            reports,
            out,
            json,
            junit,
            svg,
        } => merge(
            &reports,
            out.as_deref(),
            json,
            junit.as_deref(),
            svg.as_deref(),
        ),
        Command::View { file } => view(&file),
    };
    ExitCode::from(code as u8)
}

/// The jobs of `partition`'s shard (all without one), saying on stderr how many of how many.
fn shard(
    files: Vec<batch::Job>,
    roots: &[PathBuf],
    partition: Option<batch::Partition>,
) -> Vec<batch::Job> {
    let Some(p) = partition else {
        return files;
    };
    let keys: Vec<String> = files
        .iter()
        .map(|j| batch::partition_key(j, roots))
        .collect();
    let chosen = p.select(&keys);
    let all = files.len();
    let kept: Vec<batch::Job> = files
        .into_iter()
        .zip(chosen)
        .filter_map(|(j, c)| c.then_some(j))
        .collect();
    eprintln!(
        "shard {}/{} by {}: {} of {all} scenarios",
        p.shard,
        p.total,
        if p.hash { "hash" } else { "count" },
        kept.len()
    );
    kept
}

/// Writes the JUnit report of `outcomes` to `path`, if given: `Exit::Error` (and a message)
/// when it cannot be written.
fn write_junit<'a>(
    path: Option<&Path>,
    outcomes: impl IntoIterator<Item = (&'a batch::Job, &'a Result<batch::Row, String>)>,
) -> Exit {
    let Some(path) = path else {
        return Exit::Passed;
    };
    match armcheck::junit::write(&armcheck::junit::report(outcomes), path) {
        Ok(()) => {
            eprintln!("wrote {}", path.display());
            Exit::Passed
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            Exit::Error
        }
    }
}

/// The jobs of `scenarios`: each alone, or with `--trajectory`, the one scenario with each
/// trajectory file.
fn jobs_of(scenarios: &[PathBuf], trajectory: &[String]) -> anyhow::Result<Vec<batch::Job>> {
    if trajectory.is_empty() {
        return Ok(scenarios.iter().map(|p| batch::Job::scenario(p)).collect());
    }
    let [scenario] = scenarios else {
        anyhow::bail!(
            "--trajectory validates its files with one scenario (the arm, limits, simulation and checks); {} given",
            scenarios.len()
        );
    };
    if !scenario.is_file() {
        anyhow::bail!("{}: no such scenario file", scenario.display());
    }
    Ok(batch::expand_trajectories(trajectory)?
        .into_iter()
        .map(|t| batch::Job {
            trajectory: Some(t),
            ..batch::Job::scenario(scenario)
        })
        .collect())
}

/// Runs `job` on every item in turn, each guarded (an error or a panic is that item's error,
/// the others still run); the worst outcome is the exit code.
fn each<T>(
    items: &[T],
    path: impl Fn(&T) -> &Path,
    job: impl Fn(&T) -> anyhow::Result<Exit>,
) -> Exit {
    items
        .iter()
        .map(|item| match batch::guarded(path(item), || job(item)) {
            Ok(exit) => exit,
            Err(e) => {
                eprintln!("error: {e:#}");
                Exit::Error
            }
        })
        .max()
        .unwrap_or(Exit::Passed)
}

/// Largest shard report `merge` reads (bytes): a study at the sample bound writes about 60 MB.
const MAX_REPORT_BYTES: u64 = 1 << 30;

/// `armcheck merge REPORTS...`: the shards' reports combined; the merged report's verdict is
/// the exit code.
fn merge(
    reports: &[PathBuf],
    out: Option<&Path>,
    json: bool,
    junit: Option<&Path>,
    svg: Option<&Path>,
) -> Exit {
    let mut files = Vec::with_capacity(reports.len());
    for path in reports {
        let text = std::fs::metadata(path)
            .map_err(|e| e.to_string())
            .and_then(|m| {
                if m.len() > MAX_REPORT_BYTES {
                    Err(format!(
                        "{} bytes, more than the {MAX_REPORT_BYTES} a report may have",
                        m.len()
                    ))
                } else {
                    std::fs::read_to_string(path).map_err(|e| e.to_string())
                }
            });
        match text {
            Ok(t) => files.push((path.clone(), t)),
            Err(e) => {
                eprintln!("error: {}: cannot read the report: {e}", path.display());
                return Exit::Error;
            }
        }
    }
    let merged = match armcheck::montecarlo::report::merge(&files) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: {e}");
            return Exit::Error;
        }
    };
    let ctx = &merged.context;
    let name = merged.report["name"]
        .as_str()
        .unwrap_or("scenario")
        .to_string();
    let text = serde_json::to_string_pretty(&merged.report).unwrap_or_default();
    if let Some(file) = out {
        if let Err(e) = armcheck::output::write_atomic(file, text.as_bytes()) {
            eprintln!("error: {}: {e:#}", file.display());
            return Exit::Error;
        }
        eprintln!("wrote {}", file.display());
    }
    if let Some(file) = svg {
        let study = armcheck::montecarlo::Study {
            settings: merged.settings.clone(),
            partition: None,
            samples: merged.samples.clone(),
            summary: merged.summary.clone(),
            why_none: None,
            wall_time_s: 0.0,
        };
        let written = armcheck::record::plot::study_svg(&name, &study, ctx)
            .map_err(|e| anyhow::anyhow!("{e}"))
            .and_then(|s| armcheck::output::write_atomic(file, s.as_bytes()));
        if let Err(e) = written {
            eprintln!("error: {}: {e:#}", file.display());
            return Exit::Error;
        }
        eprintln!("wrote {}", file.display());
    }
    let v = &merged.verdict;
    if json {
        println!("{text}");
    } else {
        let mut t = format!("{name}: {} shard report(s) merged\n", merged.shards);
        let units: Vec<&str> = ctx.units.iter().map(String::as_str).collect();
        t.push_str(&armcheck::montecarlo::study::text(
            &merged.settings,
            &merged.summary,
            &units,
            None,
            &ctx.replay,
        ));
        t.push_str(&report::verdict_text(v));
        print!("{t}");
    }
    let row = batch::Row {
        status: merged.report["status"]
            .as_str()
            .and_then(armcheck::plan::PlanStatus::from_name)
            .map_or("unknown", |s| s.name()),
        total_time: merged.report["total_time"].as_f64().unwrap_or(f64::NAN),
        max_error: merged
            .summary
            .joints
            .iter()
            .map(|j| j.max_tracking_error.max)
            .reduce(armcheck::limits::nan_max),
        saturated: Some(merged.summary.saturated > 0),
        passed: v.passed,
        expected: v.expected,
        as_expected: v.as_expected,
        name,
        checks: v.checks.clone(),
        unmatched_expectations: v.unmatched_expectations.clone(),
        written: out.map(|f| f.display().to_string()),
        seconds: 0.0,
    };
    let job = batch::Job::scenario(Path::new(&ctx.scenario));
    let exit = if v.passed { Exit::Passed } else { Exit::Failed };
    exit.max(write_junit(junit, [(&job, &Ok(row))]))
}

/// `armcheck view FILE`: the Rerun viewer on PATH, or how to get a matching one.
fn view(file: &Path) -> Exit {
    if !file.is_file() {
        eprintln!("error: {}: no such recording", file.display());
        return Exit::Error;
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
        return Exit::Error;
    }
    match std::process::Command::new("rerun").arg(file).status() {
        Ok(status) if status.success() => Exit::Passed,
        Ok(_) => Exit::Error,
        Err(_) => {
            eprintln!(
                "error: the Rerun viewer (`rerun`) is not on PATH. Install the one matching these recordings with\n    pip install rerun-sdk==0.36.3\nthen run `armcheck view {}` again.",
                file.display()
            );
            Exit::Error
        }
    }
}
