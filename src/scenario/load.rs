//! Scenario files: TOML, validated table by table into a [`Scenario`]. This module reads the
//! file and walks its tables in order; each table is its own module beside it (`arm`, `path`
//! for `[path]` or `[trajectory]`, `limits`, `plan`, `sim`, `checks`, `montecarlo`), whose
//! defaults and ranges are those of the settings type it fills (`PlanSettings`,
//! `SimSettings`, `CheckSettings`, `MonteCarlo`; bounds in [`crate::bounds`]); `locate` puts
//! errors in the product's words at their line and field. Every table rejects unknown keys,
//! so a typo fails loudly ([`ScenarioError`]); nothing here panics on bad input.
//! `docs/scenario-format.md` is the reference, its tables tested against this loader.

use std::fmt;
use std::path::Path;

use serde::Deserialize;

use crate::bounds;
use crate::scenario::{PlanSettings, Scenario, ScenarioError};
use crate::trajectory::file::TrajectorySource;

use super::arm::{LoadedArm, RawArm};
use super::checks::RawChecks;
use super::limits::RawLimits;
use super::locate::{Step, line_column, plain_words, syntax_message};
use super::montecarlo::RawMonteCarlo;
use super::path::{RawPath, RawTrajectory};
use super::sim::{RawSim, Simulation};

/// Angle unit of a scenario file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
enum AngleUnit {
    #[default]
    Rad,
    Deg,
}

impl AngleUnit {
    fn to_rad(self) -> f64 {
        match self {
            AngleUnit::Rad => 1.0,
            AngleUnit::Deg => std::f64::consts::PI / 180.0,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "a scenario table")]
struct RawScenario {
    name: Option<String>,
    #[serde(default)]
    description: String,
    #[serde(default)]
    angle_unit: AngleUnit,
    arm: RawArm,
    path: Option<RawPath>,
    trajectory: Option<RawTrajectory>,
    #[serde(default)]
    limits: RawLimits,
    plan: Option<PlanSettings>,
    #[serde(default)]
    sim: RawSim,
    #[serde(default)]
    checks: RawChecks,
    montecarlo: Option<RawMonteCarlo>,
}

/// A per-joint value: one number for every joint, or an array with one per joint.
pub(super) enum PerJoint {
    All(f64),
    Each(Vec<f64>),
}

impl<'de> Deserialize<'de> for PerJoint {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = PerJoint;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number (for every joint) or an array of numbers, one per joint")
            }
            fn visit_f64<E>(self, v: f64) -> Result<PerJoint, E> {
                Ok(PerJoint::All(v))
            }
            fn visit_i64<E>(self, v: i64) -> Result<PerJoint, E> {
                Ok(PerJoint::All(v as f64))
            }
            fn visit_u64<E>(self, v: u64) -> Result<PerJoint, E> {
                Ok(PerJoint::All(v as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<PerJoint, A::Error> {
                let mut values = Vec::new();
                while let Some(v) = seq.next_element::<f64>()? {
                    values.push(v);
                }
                Ok(PerJoint::Each(values))
            }
        }
        d.deserialize_any(V)
    }
}

/// Reads and validates the scenario file at `path`.
pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
    let whole_file = |message: String| ScenarioError {
        file: path.to_path_buf(),
        line: 0,
        column: 0,
        field: String::new(),
        message,
    };
    let size = std::fs::metadata(path)
        .map_err(|e| whole_file(format!("cannot read the file: {e}")))?
        .len();
    if size > bounds::MAX_FILE_BYTES {
        return Err(whole_file(format!(
            "the file is {size} bytes, more than the {} a scenario may have",
            bounds::MAX_FILE_BYTES
        )));
    }
    let bytes =
        std::fs::read(path).map_err(|e| whole_file(format!("cannot read the file: {e}")))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        whole_file(format!(
            "the file is not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        ))
    })?;
    parse(&text, path)
}

/// Parses and validates scenario `text`; `path` names it in errors and gives the default name.
pub fn parse(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
    let located = |field: String, span: Option<std::ops::Range<usize>>, message: String| {
        let (line, column) = span.map_or((1, 1), |s| line_column(text, s.start));
        ScenarioError {
            file: path.to_path_buf(),
            line,
            column,
            field,
            message,
        }
    };
    let deserializer = toml::Deserializer::parse(text).map_err(|e| {
        let span = e.span();
        let (field, message) = syntax_message(text, span.clone(), e.message());
        located(field, span, message)
    })?;
    let raw: RawScenario = serde_path_to_error::deserialize(deserializer).map_err(|e| {
        let field = e.path().to_string();
        let field = if field == "." { String::new() } else { field };
        let inner = e.into_inner();
        located(field, inner.span(), plain_words(inner.message()))
    })?;
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Validator { text, path }.scenario(raw, stem)
}

/// Semantic checks of a parsed file; errors are located by looking the field up in the text.
pub(super) struct Validator<'a> {
    pub(super) text: &'a str,
    pub(super) path: &'a Path,
}

impl Validator<'_> {
    fn scenario(&self, raw: RawScenario, stem: String) -> Result<Scenario, ScenarioError> {
        use Step::Key;
        let unit = raw.angle_unit.to_rad();
        let angle = match raw.angle_unit {
            AngleUnit::Rad => "rad",
            AngleUnit::Deg => "deg",
        };
        let LoadedArm {
            mut arm,
            limits: urdf_limits,
            visuals,
            dynamics: urdf_dynamics,
            locked,
            mut notes,
        } = self.arm(&raw.arm, unit)?;
        let armature = self.armature(&raw.arm.armature, &arm)?;
        for (joint, a) in arm.joints.iter_mut().zip(armature) {
            joint.armature = a;
        }
        if raw.angle_unit == AngleUnit::Deg
            && arm
                .joints
                .iter()
                .any(|j| j.kind == crate::model::JointKind::Prismatic)
        {
            return Err(self.error(
                &[Key("angle_unit")],
                "an arm with a prismatic joint takes angle_unit = \"rad\" (its slides are in m, m/s, ...)".into(),
            ));
        }
        let n = arm.num_joints();
        let (raw_points, trajectory): (&[Vec<f64>], _) = match (&raw.path, &raw.trajectory) {
            (Some(path), None) => (&path.points, None),
            (None, Some(t)) => {
                if raw.plan.is_some() {
                    return Err(self.error(
                        &[Key("plan")],
                        "[plan] settings are for planning a [path]; this scenario validates the trajectory in [trajectory], which is not planned".into(),
                    ));
                }
                (&[], Some(self.trajectory_source(t)?))
            }
            (Some(_), Some(_)) => {
                return Err(self.error(
                    &[Key("trajectory")],
                    "give either [path] (via points to plan through) or [trajectory] (a trajectory file to validate), not both".into(),
                ));
            }
            (None, None) => {
                return Err(self.error(
                    &[],
                    "the scenario needs a [path] (via points to plan through) or a [trajectory] (a trajectory file to validate)".into(),
                ));
            }
        };
        let points = match trajectory {
            None => self.path_points(raw_points, &arm, unit, angle)?,
            Some(_) => Vec::new(),
        };
        let (limits, position_limits) =
            self.limits(&raw.limits, &arm, &urdf_limits, &points, unit, angle)?;
        let plan = self.plan(raw.plan, trajectory.is_none().then_some(raw_points.len()))?;
        let Simulation {
            sim,
            file_sim,
            added_friction,
            refused: simulation_refused,
        } = self.simulation(
            &raw.sim,
            &arm,
            &urdf_dynamics,
            &plan,
            (angle, unit),
            &mut notes,
        )?;
        let montecarlo = match &raw.montecarlo {
            None => None,
            Some(m) => {
                if !sim.enabled {
                    return Err(self.error(
                        &[Key("montecarlo")],
                        "a Monte Carlo study runs the closed loop; this scenario has [sim] enabled = false".into(),
                    ));
                }
                let mc = self.montecarlo(m, n, (angle, unit), file_sim, added_friction)?;
                mc.validate()
                    .map_err(|e| self.field_error("montecarlo", e))?;
                Some(mc)
            }
        };
        let names: Vec<String> = arm.joints.iter().map(|j| j.name.clone()).collect();
        let mut checks = self.checks(&raw.checks, unit, &names)?;
        checks.allow_nonzero_velocity_at_trajectory_end = trajectory
            .as_ref()
            .is_some_and(|t: &TrajectorySource| t.allow_nonzero_velocity_at_trajectory_end);
        checks
            .validate((angle, unit))
            .map_err(|e| self.field_error("checks", e))?;
        Ok(Scenario {
            name: raw.name.unwrap_or(stem),
            description: raw.description,
            arm,
            points,
            trajectory,
            limits,
            position_limits,
            plan,
            sim,
            checks,
            montecarlo,
            angle_unit: angle,
            source: self.text.to_string(),
            path: self.path.to_path_buf(),
            visuals,
            locked,
            notes,
            simulation_refused,
        })
    }

    /// A per-joint value at `at`: one number for all joints or one per joint, times `scale`
    /// (ranges are checked by the settings' `validate`).
    pub(super) fn per_joint(
        &self,
        at: &[Step],
        value: &Option<PerJoint>,
        n: usize,
        default: f64,
        scale: f64,
    ) -> Result<Vec<f64>, ScenarioError> {
        let values = match value {
            None => return Ok(vec![default; n]),
            Some(PerJoint::All(v)) => vec![*v; n],
            Some(PerJoint::Each(v)) if v.len() == n => v.clone(),
            Some(PerJoint::Each(v)) => {
                return Err(self.error(
                    at,
                    format!(
                        "{} values given for {n} joints; give one per joint or a single number",
                        v.len()
                    ),
                ));
            }
        };
        Ok(values.iter().map(|v| v * scale).collect())
    }
}
