//! `[path]` (via points to plan through) or `[trajectory]` (a file to validate).

use std::path::Path;

use serde::Deserialize;

use crate::bounds;
use crate::format;
use crate::model::Arm;
use crate::scenario::ScenarioError;
use crate::trajectory::file::{Format, TrajectorySource};

use super::load::Validator;
use super::locate::Step;

#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "a table with `points`")]
pub(super) struct RawPath {
    pub(super) points: Vec<Vec<f64>>,
}

/// `[trajectory]`: a trajectory file to validate instead of a path to plan.
#[derive(Deserialize)]
#[serde(deny_unknown_fields, expecting = "a table with `file`")]
pub(super) struct RawTrajectory {
    pub(super) file: String,
    pub(super) format: Option<Format>,
    pub(super) topic: Option<String>,
    pub(super) index: Option<usize>,
    #[serde(default)]
    pub(super) joints: std::collections::BTreeMap<String, String>,
    #[serde(default)]
    pub(super) ignore: Vec<String>,
    #[serde(default)]
    pub(super) allow_nonzero_velocity_at_trajectory_end: bool,
}

impl Validator<'_> {
    /// `[trajectory]`: the file (relative to the scenario's folder) and how to read it.
    pub(super) fn trajectory_source(
        &self,
        raw: &RawTrajectory,
    ) -> Result<TrajectorySource, ScenarioError> {
        use Step::Key;
        let at = |k| [Key("trajectory"), Key(k)];
        if raw.file.is_empty() {
            return Err(self.error(&at("file"), "expected the path of a trajectory file".into()));
        }
        let path = self.path.parent().unwrap_or(Path::new("")).join(&raw.file);
        let format = match raw.format.or_else(|| Format::from_path(&path)) {
            Some(f) => f,
            None => {
                return Err(self.error(
                    &at("file"),
                    format!(
                        "cannot tell the format of `{}` from its extension (.yaml, .yml, .csv or .mcap): give [trajectory] format = \"yaml\", \"csv\" or \"mcap\"",
                        raw.file
                    ),
                ));
            }
        };
        if format != Format::Mcap {
            for (key, given) in [
                ("topic", raw.topic.is_some()),
                ("index", raw.index.is_some()),
            ] {
                if given {
                    return Err(self.error(
                        &at(key),
                        format!("`{key}` chooses a message of a rosbag2 MCAP file; this trajectory is {}", format.name()),
                    ));
                }
            }
        }
        Ok(TrajectorySource {
            path,
            format,
            topic: raw.topic.clone(),
            index: raw.index.unwrap_or(0),
            joints: raw.joints.clone(),
            ignore: raw.ignore.clone(),
            allow_nonzero_velocity_at_trajectory_end: raw.allow_nonzero_velocity_at_trajectory_end,
        })
    }

    /// `[path] points`: from 2 to [`bounds::MAX_POINTS`], one finite angle per joint each,
    /// within [`bounds::MAX_ANGLE`]; returned in SI.
    pub(super) fn path_points(
        &self,
        points: &[Vec<f64>],
        arm: &Arm,
        unit: f64,
        angle: &str,
    ) -> Result<Vec<Vec<f64>>, ScenarioError> {
        use Step::{Index, Key};
        let n = arm.num_joints();
        if !(2..=bounds::MAX_POINTS).contains(&points.len()) {
            return Err(self.error(
                &[Key("path"), Key("points")],
                format!(
                    "a path needs from 2 to {} points, got {}",
                    bounds::MAX_POINTS,
                    points.len()
                ),
            ));
        }
        for (k, p) in points.iter().enumerate() {
            let at = [Key("path"), Key("points"), Index(k)];
            if p.len() != n {
                return Err(self.error(
                    &at,
                    format!(
                        "point {} has {} angles but the arm has {n} joints",
                        k + 1,
                        p.len()
                    ),
                ));
            }
            let max = bounds::MAX_ANGLE / unit;
            if let Some(j) = p.iter().position(|v| !(v.is_finite() && v.abs() <= max)) {
                let mut at = at.to_vec();
                at.push(Index(j));
                return Err(self.error(
                    &at,
                    format!(
                        "joint {} ({}): expected a finite angle of at most {} {angle} in size, got {}",
                        j + 1,
                        arm.joints[j].name,
                        format::num(max),
                        format::num(p[j])
                    ),
                ));
            }
        }
        Ok(points
            .iter()
            .map(|p| p.iter().map(|v| v * unit).collect())
            .collect())
    }
}
