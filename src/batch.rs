//! Many scenarios in one command: discovery, one scenario's whole job (load, plan, simulate,
//! record), the parallel `check` batch and its summary table.
//!
//! Every scenario gets its row whatever happens to it: an error (a bad file, an output that
//! cannot be written) is an error row, and, as a last line of defence, so is a panic (caught
//! per scenario, reported as an internal error), so one scenario never stops the others and
//! the table and summary are always printed.

use std::io::IsTerminal;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Context;

use crate::check::Expectation;
pub use crate::partition::{Partition, stable_hash};
use crate::report;
use crate::run::Run;
use crate::scenario;

/// How a scenario's job ended, as the exit code counts it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Exit {
    /// Every check passed (for `check`: the verdict is the declared one).
    Passed = 0,
    /// A check failed (for `check`: a verdict not as declared).
    Failed = 1,
    /// An error: bad scenario, unwritable output, or an internal error.
    Error = 2,
}

/// Every scenario file (`*.toml`) under `paths`, sorted; files given by name are taken as they
/// are.
pub fn discover(paths: &[PathBuf]) -> Vec<PathBuf> {
    fn walk(p: &Path, out: &mut Vec<PathBuf>, depth: usize) {
        if depth > MAX_DEPTH {
            return;
        }
        if p.is_dir() {
            if let Ok(entries) = std::fs::read_dir(p) {
                for e in entries.flatten() {
                    walk(&e.path(), out, depth + 1);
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
            walk(p, &mut files, 0);
        }
    }
    files.sort();
    files.dedup();
    files
}

/// Directory depth `discover` descends to (a guard against symlink loops).
const MAX_DEPTH: usize = 32;

/// Runs `job`, turning a panic into an error that says it is armcheck's fault.
pub fn guarded<T>(path: &Path, job: impl FnOnce() -> anyhow::Result<T>) -> anyhow::Result<T> {
    match catch_unwind(AssertUnwindSafe(job)) {
        Ok(result) => result,
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(anyhow::anyhow!(
                "{}: internal error (armcheck panicked: {what}); please report it with this scenario",
                path.display()
            ))
        }
    }
}

/// One job of a batch: a scenario, and the trajectory file it validates instead of its own
/// (`--trajectory`), if any.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Job {
    /// The scenario file.
    pub scenario: PathBuf,
    /// The trajectory file given on the command line.
    pub trajectory: Option<PathBuf>,
    /// The Monte Carlo sample to replay instead of the nominal run (`run --sample I`).
    pub sample: Option<usize>,
    /// The shard of the Monte Carlo samples to run (`run --partition`).
    pub samples: Option<Partition>,
}

impl Job {
    /// The job of a scenario alone.
    pub fn scenario(path: &Path) -> Self {
        Self {
            scenario: path.to_path_buf(),
            trajectory: None,
            sample: None,
            samples: None,
        }
    }

    /// What the job is called in tables: the scenario, or the trajectory file it validates.
    pub fn label(&self) -> String {
        match &self.trajectory {
            Some(t) => format!("{} < {}", self.scenario.display(), t.display()),
            None => self.scenario.display().to_string(),
        }
    }

    /// The stem of its output files: the scenario's, with the trajectory file's after it.
    pub fn stem(&self) -> String {
        let stem = |p: &Path| {
            p.file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scenario".into())
        };
        let base = match &self.trajectory {
            Some(t) => format!("{}--{}", stem(&self.scenario), stem(t)),
            None => stem(&self.scenario),
        };
        match (self.sample, self.samples) {
            (Some(i), _) => format!("{base}--sample-{i}"),
            (None, Some(p)) if p.total > 1 => format!("{base}--shard-{}-of-{}", p.shard, p.total),
            _ => base,
        }
    }
}

/// Every trajectory file matching `patterns` (glob patterns, or file names), sorted; an error
/// names a pattern that matches nothing.
pub fn expand_trajectories(patterns: &[String]) -> anyhow::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for pattern in patterns {
        if Path::new(pattern).is_file() {
            files.push(PathBuf::from(pattern));
            continue;
        }
        let matched: Vec<PathBuf> = glob::glob(pattern)
            .map_err(|e| anyhow::anyhow!("`{pattern}` is not a file name or a glob pattern: {e}"))?
            .filter_map(Result::ok)
            .filter(|p| p.is_file())
            .collect();
        if matched.is_empty() {
            anyhow::bail!("no trajectory file matches `{pattern}`");
        }
        files.extend(matched);
    }
    files.sort();
    files.dedup();
    Ok(files)
}

/// Loads, plans, simulates and checks the scenario at `path`; with `out`, writes
/// `out`/STEM.json, STEM.mcap, STEM.rrd and STEM.svg, each atomically (the recordings only
/// when the plan was simulated; the MCAP file streams from the simulation).
pub fn run_one(path: &Path, out: Option<&Path>) -> anyhow::Result<(Run, serde_json::Value)> {
    run_job(&Job::scenario(path), out)
}

/// [`run_one`] of a job: its scenario, validating its trajectory file where it has one.
pub fn run_job(job: &Job, out: Option<&Path>) -> anyhow::Result<(Run, serde_json::Value)> {
    let path = job.scenario.as_path();
    let mut sc = scenario::load(path)?;
    if let Some(t) = &job.trajectory {
        sc = sc.with_trajectory(t)?;
    }
    if job.sample.is_some() || job.samples.is_some() {
        let flag = if job.sample.is_some() {
            "--sample"
        } else {
            "--partition"
        };
        let Some(mc) = sc.montecarlo.as_mut() else {
            anyhow::bail!(
                "{}: {flag} is for a Monte Carlo study, and this scenario has no [montecarlo] table",
                path.display()
            );
        };
        mc.partition = job.samples;
        if let Some(i) = job.sample {
            if i >= mc.samples {
                anyhow::bail!(
                    "{}: --sample {i}: the study has samples 0 to {}",
                    path.display(),
                    mc.samples - 1
                );
            }
            let (parameters, sim) = mc.draw(i);
            sc.notes.push(format!(
                "Monte Carlo sample {i} of {} (seed {}), in place of the nominal run; its [sim] settings: {}",
                mc.samples,
                mc.seed,
                parameters.toml_lines().join("; ")
            ));
            sc.sim = sim;
            sc.montecarlo = None;
            sc.name = format!("{} sample {i}", sc.name);
        }
    }
    // Located in the file already: said as a load error is.
    if let Some(refused) = sc.simulation_refusal() {
        return Err(refused.clone().into());
    }
    let Some(out) = out else {
        let run = crate::run::run(sc).with_context(|| path.display().to_string())?;
        let value = report::run_report(&run);
        return Ok((run, value));
    };
    // An unusable output directory is an error before the run, not after it.
    std::fs::create_dir_all(out)
        .with_context(|| format!("cannot create the output directory {}", out.display()))?;
    let stem = job.stem();
    let (run, recorder) = crate::run::run_observed(sc, |sc, plan| {
        crate::record::Recorder::start(out, &stem, sc, &plan.trajectory)
    })
    .with_context(|| path.display().to_string())?;
    let value = report::run_report(&run);
    let json = serde_json::to_string_pretty(&value)?;
    if let (Some(recorder), Some(rec)) = (
        recorder,
        crate::record::Recording::new(&run, path, json.clone()),
    ) {
        recorder
            .finish(&rec)
            .with_context(|| format!("{}: recordings not written", path.display()))?;
    }
    if let Some(study) = run.study.as_ref().filter(|s| !s.samples.is_empty()) {
        let svg =
            crate::record::plot::study_svg(&run.scenario.name, study, &report::study_context(&run))
                .map_err(|e| anyhow::anyhow!("{}: the study's figure: {e}", path.display()))?;
        crate::output::write_atomic(&out.join(format!("{stem}-montecarlo.svg")), svg.as_bytes())?;
    }
    crate::output::write_atomic(&out.join(format!("{stem}.json")), json.as_bytes())?;
    Ok((run, value))
}

/// What `run_job` wrote for `job` under `out`, for people.
pub fn written(out: &Path, job: &Job, simulated: bool, study: bool) -> String {
    let stem = out.join(job.stem());
    let stem = stem.display();
    if simulated {
        let study = if study {
            format!(", {stem}-montecarlo.svg")
        } else {
            String::new()
        };
        format!("{stem}.json, {stem}.mcap, {stem}.rrd, {stem}.svg{study}")
    } else {
        format!("{stem}.json (not simulated: no recordings)")
    }
}

/// One line of the `check` summary.
#[derive(Clone, Debug)]
pub struct Row {
    /// Plan status.
    pub status: &'static str,
    /// T (s).
    pub total_time: f64,
    /// Largest tracking error over the joints (rad), if simulated.
    pub max_error: Option<f64>,
    /// Whether the actuators saturated, if simulated.
    pub saturated: Option<bool>,
    /// Whether every check passed.
    pub passed: bool,
    /// The declared verdict.
    pub expected: Expectation,
    /// Whether the verdict is the declared one.
    pub as_expected: bool,
    /// The scenario's name.
    pub name: String,
    /// Every check.
    pub checks: Vec<crate::check::Check>,
    /// Expected failures that matched no failed check.
    pub unmatched_expectations: Vec<String>,
    /// What was written, for people.
    pub written: Option<String>,
    /// Wall time of the job (s): the one figure that differs between identical runs.
    pub seconds: f64,
}

impl Row {
    /// The row of `job`'s `run`, begun at `started`, its outputs written under `out` if given.
    pub fn of(run: &Run, job: &Job, out: Option<&Path>, started: std::time::Instant) -> Self {
        let v = &run.verdict;
        Self {
            status: run.plan.status.name(),
            total_time: run.plan.total_time(),
            max_error: run.sim.as_ref().map(|s| {
                s.summary
                    .max_tracking_error
                    .iter()
                    .copied()
                    .fold(0.0, crate::limits::nan_max)
            }),
            saturated: run.sim.as_ref().map(|s| s.summary.saturated),
            passed: v.passed,
            expected: v.expected,
            as_expected: v.as_expected,
            name: run.scenario.name.clone(),
            checks: v.checks.clone(),
            unmatched_expectations: v.unmatched_expectations.clone(),
            written: out.map(|o| {
                let study = run.study.as_ref().is_some_and(|s| !s.samples.is_empty());
                written(o, job, run.sim.is_some(), study)
            }),
            seconds: started.elapsed().as_secs_f64(),
        }
    }

    /// Messages of the failed checks, and of expected failures that matched none.
    pub fn failures(&self) -> impl Iterator<Item = String> + '_ {
        let failed = self
            .checks
            .iter()
            .filter(|c| !c.passed)
            .map(|c| c.message.clone());
        let unmatched = self
            .unmatched_expectations
            .iter()
            .map(|n| format!("expected failure `{n}` matched no failed check"));
        failed.chain(unmatched)
    }
}

/// A finished batch: per job, its row or its error, in `files` order.
pub struct Batch {
    /// The jobs.
    pub files: Vec<Job>,
    /// Their outcomes.
    pub results: Vec<Result<Row, String>>,
    /// Worker threads used.
    pub jobs: usize,
    /// Wall time (s).
    pub seconds: f64,
}

/// Runs `files` on `jobs` threads (a progress bar on a terminal, a plain line per scenario on
/// stderr otherwise).
pub fn check(files: Vec<Job>, out: Option<&Path>, jobs: Option<usize>) -> Batch {
    let clock = std::time::Instant::now();
    let jobs = jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, files.len().max(1));
    let bar = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(files.len() as u64);
        if let Ok(style) =
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} {elapsed} {msg}")
        {
            bar.set_style(style);
        }
        bar
    });
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Row, String>>>> = Mutex::new(vec![None; files.len()]);
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = files.get(i) else { break };
                    let started = std::time::Instant::now();
                    let result = guarded(&job.scenario, || {
                        run_job(job, out).map(|(run, _)| Row::of(&run, job, out, started))
                    })
                    .map_err(|e| format!("{e:#}"));
                    let line = match &result {
                        Ok(r) => format!(
                            "{} {}",
                            if r.as_expected { "ok  " } else { "FAIL" },
                            job.label()
                        ),
                        Err(e) => format!("ERR  {e}"),
                    };
                    match &bar {
                        Some(b) => {
                            b.set_message(job.label());
                            b.inc(1);
                        }
                        None => eprintln!("{line}"),
                    }
                    results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(result);
                }
            });
        }
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let results = results
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err("internal error: the scenario was never run".into())))
        .collect();
    Batch {
        files,
        results,
        jobs,
        seconds: clock.elapsed().as_secs_f64(),
    }
}

impl Batch {
    /// The summary table, one row per scenario, then the counts.
    pub fn table(&self) -> String {
        use std::fmt::Write as _;
        let mut out = String::new();
        let _ = writeln!(
            out,
            "{:<56} {:<15} {:>11} {:>13} {:>10} {:>8} {:>8}  result",
            "scenario", "plan", "T [s]", "max err [rad]", "saturated", "verdict", "expected"
        );
        for (job, result) in self.files.iter().zip(&self.results) {
            match result {
                Ok(r) => {
                    let _ = writeln!(
                        out,
                        "{:<56} {:<15} {:>11} {:>13} {:>10} {:>8} {:>8}  {}",
                        job.label(),
                        r.status,
                        crate::format::num(r.total_time),
                        r.max_error.map_or("-".into(), crate::format::short),
                        r.saturated.map_or("-", |s| if s { "yes" } else { "no" }),
                        if r.passed { "pass" } else { "fail" },
                        r.expected.name(),
                        if r.as_expected {
                            "ok"
                        } else {
                            "NOT AS EXPECTED"
                        }
                    );
                    if !r.as_expected {
                        for m in r.failures() {
                            let _ = writeln!(out, "    {m}");
                        }
                    }
                }
                Err(e) => {
                    let _ = writeln!(out, "{:<56} error: {e}", job.label());
                }
            }
        }
        let (matched, mismatches, errors) = self.counts();
        let _ = writeln!(
            out,
            "{} scenarios in {:.2} s on {} threads: {matched} as expected, {mismatches} not, {errors} errors",
            self.files.len(),
            self.seconds,
            self.jobs
        );
        let _ = writeln!(
            out,
            "check: {matched} passed, {} failed",
            mismatches + errors
        );
        out
    }

    /// (as expected, not as expected, errors).
    pub fn counts(&self) -> (usize, usize, usize) {
        let errors = self.results.iter().filter(|r| r.is_err()).count();
        let mismatches = self
            .results
            .iter()
            .filter(|r| r.as_ref().is_ok_and(|r| !r.as_expected))
            .count();
        (self.files.len() - mismatches - errors, mismatches, errors)
    }

    /// The exit status: an error wins over a mismatch.
    pub fn exit(&self) -> Exit {
        match self.counts() {
            (_, _, e) if e > 0 => Exit::Error,
            (_, m, _) if m > 0 => Exit::Failed,
            _ => Exit::Passed,
        }
    }
}

/// A job's partition key: its scenario's path relative to the one of `roots` it lies under
/// (its file name when a root is the file itself), `/`-separated; a trajectory job adds
/// ` < ` and the trajectory file's path as given.
pub fn partition_key(job: &Job, roots: &[PathBuf]) -> String {
    let relative = roots
        .iter()
        .find_map(|r| {
            if r == &job.scenario {
                job.scenario.file_name().map(PathBuf::from)
            } else {
                job.scenario.strip_prefix(r).ok().map(Path::to_path_buf)
            }
        })
        .unwrap_or_else(|| job.scenario.clone());
    let mut key = relative
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect::<Vec<_>>()
        .join("/");
    if let Some(t) = &job.trajectory {
        key.push_str(" < ");
        key.push_str(&t.to_string_lossy());
    }
    key
}
