//! Scenarios: what the user asks armcheck to plan (or read) and check. This module holds the
//! validated [`Scenario`] and what it gives the stages after it ([`Scenario::problem`], the
//! planner's [`Planning`](crate::plan::Planning) and the closed loop's
//! [`Simulating`](crate::simulate::Simulating)); [`load`](mod@load) reads it from TOML.
//!
//! A scenario names an arm (a planar chain of revolute joints in `[arm] links`, or a serial
//! chain from a URDF file in `[arm] urdf`), joint-space via points, optional per-joint limits
//! (defaulting to the URDF's) and the plan settings. Angles in the file are in the file's `angle_unit`
//! (`"rad"`, the default, or `"deg"`); everything returned from here is SI (rad, s, N m). Every
//! table rejects unknown keys, so a typo fails loudly. Errors name the file, line, column and
//! field at fault ([`ScenarioError`]); this module never panics on bad input.
//!
//! The format: `docs/scenario-format.md`; `scenarios/` has one file per benchmark problem and
//! per shipped arm.

mod arm;
mod checks;
mod limits;
pub mod load;
mod locate;
mod montecarlo;
mod path;
mod plan;
mod sim;

use std::fmt;
use std::path::{Path, PathBuf};

pub use crate::plan::settings::{Objective, PlanSettings};
pub use load::{load, parse};

use crate::check::CheckSettings;
use crate::limits::Limits;
use crate::model::{Arm, urdf};
use crate::problem::Problem;
use crate::simulate::settings::SimSettings;
use crate::trajectory::file::{Format, TrajectorySource};

/// A validated scenario, in SI units.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Scenario {
    /// Display name (the file stem unless the file gives `name`).
    pub name: String,
    /// Free text from the file.
    pub description: String,
    /// The arm.
    pub arm: Arm,
    /// Joint-space via points (rad), at least two, each with one angle per joint; empty when
    /// the trajectory comes from a file.
    pub points: Vec<Vec<f64>>,
    /// The trajectory file to validate instead of planning (`[trajectory]`, or the command
    /// line's `--trajectory`).
    pub trajectory: Option<TrajectorySource>,
    /// Per-joint limits, as the user gave them (SI).
    pub limits: Limits,
    /// Per joint, its position limits [lower, upper] (rad or m): the scenario's
    /// `[limits] position`, else the URDF's; empty when no joint has any.
    pub position_limits: Vec<Option<[f64; 2]>>,
    /// Planner settings.
    pub plan: PlanSettings,
    /// Simulation settings.
    pub sim: SimSettings,
    /// Checks of a run.
    pub checks: CheckSettings,
    /// A Monte Carlo study of the closed loop (`[montecarlo]`), if any.
    pub montecarlo: Option<crate::montecarlo::MonteCarlo>,
    /// The file's angle unit (`rad` or `deg`): what its angles were given in.
    pub angle_unit: &'static str,
    /// The file's text, as read (recorded with the run).
    #[serde(skip)]
    pub source: String,
    /// The file, as given.
    #[serde(skip)]
    pub path: PathBuf,
    /// A URDF arm's visual geometry, for the recordings.
    #[serde(skip)]
    pub visuals: Option<urdf::ArmVisuals>,
    /// A URDF arm's moving joints off the chain, locked (and whether their bodies are folded
    /// into it).
    pub locked: Vec<urdf::LockedJoint>,
    /// What loading decided that a user should know: joints locked or ignored, meshes not
    /// found, URDF joint dynamics applied.
    pub notes: Vec<String>,
    /// Why the closed loop the scenario asks for cannot run, where loading can tell already
    /// (fixed intervals too long or too short for the control rate, a settle time of more
    /// control steps than a run may take): what simulates refuses it with this error (exit 2),
    /// while `plan`, which does not simulate, goes on.
    #[serde(skip)]
    pub simulation_refused: Option<ScenarioError>,
}

impl Scenario {
    /// Number of joints.
    pub fn num_joints(&self) -> usize {
        self.arm.num_joints()
    }

    /// The planning problem: the arm, the via points, the limits (the torque less the `[plan]`
    /// headroom), the position limits and the smallest interval.
    pub fn problem(&self) -> Problem {
        Problem::new(
            self.arm.clone(),
            self.points.clone(),
            self.limits.clone(),
            self.position_limits.clone(),
            self.plan.torque_headroom,
            self.plan.min_interval,
        )
    }

    /// Why its closed loop cannot run, if loading could tell and the scenario simulates
    /// ([`Scenario::simulation_refused`]).
    pub fn simulation_refusal(&self) -> Option<&ScenarioError> {
        self.simulation_refused
            .as_ref()
            .filter(|_| self.sim.enabled)
    }

    /// The same scenario validating the trajectory file `file` instead of its own path or
    /// trajectory (the command line's `--trajectory`): the format from the file's extension,
    /// the scenario's `[trajectory]` mapping, ignore list and topic kept.
    pub fn with_trajectory(&self, file: &Path) -> Result<Scenario, ScenarioError> {
        let format = Format::from_path(file).ok_or_else(|| ScenarioError {
            file: file.to_path_buf(),
            line: 0,
            column: 0,
            field: String::new(),
            message:
                "cannot tell the trajectory format from the extension (.yaml, .yml, .csv or .mcap)"
                    .into(),
        })?;
        let mut sc = self.clone();
        let kept = self.trajectory.clone();
        sc.trajectory = Some(TrajectorySource {
            path: file.to_path_buf(),
            format,
            topic: kept.as_ref().and_then(|t| t.topic.clone()),
            index: kept.as_ref().map_or(0, |t| t.index),
            joints: kept.as_ref().map(|t| t.joints.clone()).unwrap_or_default(),
            ignore: kept.as_ref().map(|t| t.ignore.clone()).unwrap_or_default(),
            allow_nonzero_velocity_at_trajectory_end: kept
                .as_ref()
                .is_some_and(|t| t.allow_nonzero_velocity_at_trajectory_end),
        });
        sc.points.clear();
        sc.plan = PlanSettings::default();
        // The fixed intervals' run is not the file's (which `run` judges when it is read).
        sc.simulation_refused = self
            .simulation_refused
            .clone()
            .filter(|e| e.field != "sim.control_rate");
        Ok(sc)
    }
}

/// A scenario that cannot be used: where (file, line, column, field) and why.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line, 0 when unknown (I/O errors).
    pub line: usize,
    /// 1-based column, 0 when unknown.
    pub column: usize,
    /// Dotted path of the field at fault (`arm.links[1].mass`), empty for the whole file.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if self.line > 0 {
            write!(f, ":{}:{}", self.line, self.column)?;
        }
        if !self.field.is_empty() {
            write!(f, ": field `{}`", self.field)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for ScenarioError {}

impl crate::plan::Planning for Scenario {
    fn problem(&self) -> Problem {
        Scenario::problem(self)
    }

    fn plan_settings(&self) -> &PlanSettings {
        &self.plan
    }

    fn num_points(&self) -> usize {
        self.points.len()
    }
}

impl crate::simulate::Simulating for Scenario {
    fn model(&self) -> &Arm {
        &self.arm
    }

    fn sim_settings(&self) -> &SimSettings {
        &self.sim
    }

    fn torque_limits(&self) -> Option<&[f64]> {
        self.limits.torque.as_deref()
    }
}
