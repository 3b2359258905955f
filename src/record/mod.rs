//! Recordings of a run: MCAP (Foxglove), Rerun (.rrd) and a static SVG plot, each written to a
//! temporary file in the output directory and renamed when complete, so an interrupted run
//! never leaves a truncated recording under its final name.

pub mod mcap;
pub mod plot;
pub mod rerun;

use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::run::Run;
use crate::scenario::Scenario;
use crate::simulate::{Observer, SimRecord};
use crate::trajectory::Trajectory;

/// What a recording is made of: the run's data, borrowed.
pub struct Recording<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// The scenario file's path, as given.
    pub source_path: String,
    /// The scenario file's text.
    pub source_text: String,
    /// Joint names (`j1`, `j2`, ...).
    pub joint_names: Vec<String>,
    /// Knot times (s).
    pub knot_times: Vec<f64>,
    /// Per joint, the knot positions (rad).
    pub knot_positions: Vec<Vec<f64>>,
    /// The simulation record.
    pub sim: &'a SimRecord,
    /// Control rate (Hz).
    pub control_rate: f64,
    /// The JSON summary of the run.
    pub summary_json: String,
    /// T (s).
    pub total_time: f64,
    /// Plan status.
    pub status: &'static str,
    /// Whether every check passed.
    pub passed: bool,
    /// The verdict for people: a Markdown summary with every failed check.
    pub verdict: String,
    /// Sum of the link lengths (m), for sizing the drawings.
    pub reach: f64,
    /// The plan.
    pub trajectory: &'a Trajectory,
}

impl<'a> Recording<'a> {
    /// The recording of `run` (which must have been simulated) of the scenario file `source`.
    pub fn new(run: &'a Run, source: &Path, summary_json: String) -> Option<Self> {
        let sim = &run.sim.as_ref()?.record;
        let traj = &run.plan.trajectory;
        let n = run.scenario.num_joints();
        Some(Self {
            scenario: &run.scenario,
            source_path: source.display().to_string(),
            source_text: run.scenario.source.clone(),
            joint_names: run
                .scenario
                .arm
                .joints
                .iter()
                .map(|j| j.name.clone())
                .collect(),
            knot_times: traj.knot_times().to_vec(),
            knot_positions: (0..n).map(|j| traj.knot_positions(j)).collect(),
            sim,
            control_rate: run.scenario.sim.control_rate,
            summary_json,
            total_time: run.plan.total_time(),
            status: run.plan.status.name(),
            passed: run.verdict.passed,
            verdict: verdict_markdown(run),
            reach: run.scenario.arm.reach(),
            trajectory: traj,
        })
    }

    /// Planned jerk of joint `j` at time `t` (rad/s³; held at the end after the plan).
    pub fn jerk_at(&self, j: usize, t: f64) -> f64 {
        if t > self.trajectory.duration() {
            0.0
        } else {
            self.trajectory.joint_at_time(j, t).j
        }
    }

    /// Whether knot `k` is virtual.
    pub fn is_virtual(&self, k: usize) -> bool {
        self.trajectory.is_virtual_knot(k)
    }
}

/// The verdict of `run` as Markdown: pass or fail, against what was expected, and every failed
/// check.
fn verdict_markdown(run: &Run) -> String {
    let v = &run.verdict;
    let mut out = format!(
        "# {}: {}\n\n**{}** (expected {}{}), plan {}, T = {} s\n\n",
        run.scenario.name,
        if v.passed { "pass" } else { "FAIL" },
        if v.passed {
            "every check passed"
        } else {
            "failed"
        },
        v.expected.name(),
        if v.as_expected {
            ""
        } else {
            ": NOT AS EXPECTED"
        },
        run.plan.status.name(),
        crate::format::num(run.plan.total_time())
    );
    let failed: Vec<&crate::check::Check> = v.checks.iter().filter(|c| !c.passed).collect();
    if failed.is_empty() {
        out.push_str(&format!("All {} checks passed.\n", v.checks.len()));
    } else {
        out.push_str(&format!(
            "{} of {} checks failed:\n\n",
            failed.len(),
            v.checks.len()
        ));
        for c in failed {
            out.push_str(&format!("- `{}`: {}\n", c.name, c.message));
        }
    }
    out
}

/// Joint colours of every plot and 3D view (RGB): one per joint, the SVG's and the viewer's,
/// as many as an arm may have joints ([`crate::bounds::MAX_JOINTS`]).
pub const JOINT_RGB: [[u8; 3]; crate::bounds::MAX_JOINTS] = [
    [25, 115, 230],
    [230, 120, 20],
    [40, 160, 60],
    [150, 60, 190],
    [140, 90, 40],
    [200, 40, 120],
    [20, 170, 190],
    [110, 110, 110],
    [170, 170, 20],
    [30, 50, 120],
    [210, 40, 40],
    [90, 200, 120],
    [240, 160, 200],
    [0, 110, 110],
    [200, 150, 0],
    [30, 30, 30],
];

/// The files written for one run.
#[derive(Clone, Debug, PartialEq)]
pub struct Files {
    /// The MCAP recording.
    pub mcap: PathBuf,
    /// The Rerun recording.
    pub rrd: PathBuf,
    /// The SVG plot.
    pub svg: PathBuf,
}

/// The recordings of one run in the making, `DIR/STEM.{mcap,rrd,svg}`: the MCAP file streams
/// from the simulation on a thread of its own (an [`Observer`] of the run); the Rerun file and
/// the plot are written from the finished record. Each file is written atomically.
pub struct Recorder {
    files: Files,
    mcap: mcap::Stream,
}

impl Recorder {
    /// Starts the recordings of `scenario`'s run along `traj` in `dir` (errors are reported by
    /// [`finish`](Self::finish)).
    pub fn start(dir: &Path, stem: &str, scenario: &Scenario, traj: &Trajectory) -> Self {
        let files = Files {
            mcap: dir.join(format!("{stem}.mcap")),
            rrd: dir.join(format!("{stem}.rrd")),
            svg: dir.join(format!("{stem}.svg")),
        };
        let mcap = mcap::Stream::start(&files.mcap, scenario, traj);
        Self { files, mcap }
    }

    /// Finishes the recordings of the run `rec` (the one this recorder observed).
    pub fn finish(self, rec: &Recording) -> anyhow::Result<Files> {
        let Self { files, mcap } = self;
        // The end of the MCAP file and the plot on another thread, the Rerun file here.
        std::thread::scope(|scope| {
            let other = scope.spawn(|| -> anyhow::Result<()> {
                mcap.finish(rec)
                    .with_context(|| format!("cannot write {}", files.mcap.display()))?;
                crate::output::write_atomic_with(&files.svg, |tmp| plot::write(rec, tmp))
            });
            let rrd = crate::output::write_atomic_with(&files.rrd, |tmp| rerun::write(rec, tmp));
            let other = other
                .join()
                .map_err(|_| anyhow::anyhow!("a recording writer panicked"))?;
            rrd.and(other)
        })?;
        Ok(files)
    }
}

impl Observer for Recorder {
    fn step(&mut self, record: &SimRecord, k: usize) {
        self.mcap.step(record, k);
    }
}

/// Writes `DIR/STEM.mcap`, `DIR/STEM.rrd` and `DIR/STEM.svg` of a finished run, each atomically
/// (the same files a [`Recorder`] observing the run writes).
pub fn write_all(rec: &Recording, dir: &Path, stem: &str) -> anyhow::Result<Files> {
    let mut recorder = Recorder::start(dir, stem, rec.scenario, rec.trajectory);
    for k in 0..rec.sim.time.len() {
        recorder.step(rec.sim, k);
    }
    recorder.finish(rec)
}
