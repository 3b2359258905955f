//! The `armcheck` command: parses arguments, calls the library, maps outcomes to exit codes
//! (0 every scenario passed, 1 a plan failed its checks, 2 an error such as a bad scenario).

use std::path::PathBuf;
use std::process::ExitCode;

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
}

fn main() -> ExitCode {
    let cli = Cli::parse();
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
                        eprintln!("error: {e}");
                        2
                    }
                });
            }
            ExitCode::from(code)
        }
    }
}

/// Runs one scenario and writes its JSON summary to `out`/STEM.json (atomically).
fn run_one(
    path: &std::path::Path,
    out: &std::path::Path,
) -> anyhow::Result<(armcheck::run::Run, serde_json::Value)> {
    let sc = scenario::load(path)?;
    let run = armcheck::run::run(sc);
    let value = report::run_report(&run);
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "scenario".into());
    armcheck::output::write_atomic(
        &out.join(format!("{stem}.json")),
        serde_json::to_string_pretty(&value)?.as_bytes(),
    )?;
    Ok((run, value))
}
