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
        } => match jobs_of(&scenarios, &trajectory) {
            Err(e) => {
                eprintln!("error: {e:#}");
                Exit::Error
            }
            Ok(jobs) => {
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
            scenario: scenario.clone(),
            trajectory: Some(t),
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
