//! `trajectory_msgs/msg/JointTrajectory` as YAML, exactly as `ros2 topic echo --once
//! --full-length TOPIC` prints it (`header`, `joint_names`, `points` with `positions`,
//! `velocities`, `accelerations`, `effort` and `time_from_start: {sec, nanosec}`), or the same
//! message nested as a `control_msgs/action/FollowJointTrajectory` goal (`trajectory:`) or a
//! MoveIt `moveit_msgs/msg/RobotTrajectory` (`joint_trajectory:`).
//!
//! Read by serde-saphyr (pure Rust, panic-free, with budgets on nodes and nesting); the first
//! document of the file is the message (`ros2 topic echo` ends it with `---`). Unknown keys
//! inside the message and its points are errors, so a misspelt `velocites` is not silently
//! a positions-only trajectory.

use std::path::Path;

use serde::Deserialize;
use serde::de::IgnoredAny;
use serde_saphyr::Spanned;

use crate::trajectory::file::{FileError, RawPoint, RawTrajectory};

/// The file's top level: a JointTrajectory, or a message that holds one.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Document {
    #[serde(rename = "header")]
    _header: Option<IgnoredAny>,
    joint_names: Option<Spanned<Vec<String>>>,
    points: Option<Vec<Spanned<Point>>>,
    /// A FollowJointTrajectory goal's trajectory.
    trajectory: Option<Message>,
    /// A MoveIt RobotTrajectory's joint trajectory.
    joint_trajectory: Option<Message>,
    // The rest of a FollowJointTrajectory goal or a RobotTrajectory, not used here.
    #[serde(rename = "multi_dof_trajectory")]
    _multi_dof_trajectory: Option<IgnoredAny>,
    #[serde(rename = "multi_dof_joint_trajectory")]
    _multi_dof_joint_trajectory: Option<IgnoredAny>,
    #[serde(rename = "path_tolerance")]
    _path_tolerance: Option<IgnoredAny>,
    #[serde(rename = "component_path_tolerance")]
    _component_path_tolerance: Option<IgnoredAny>,
    #[serde(rename = "goal_tolerance")]
    _goal_tolerance: Option<IgnoredAny>,
    #[serde(rename = "component_goal_tolerance")]
    _component_goal_tolerance: Option<IgnoredAny>,
    #[serde(rename = "goal_time_tolerance")]
    _goal_time_tolerance: Option<IgnoredAny>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Message {
    #[serde(rename = "header")]
    _header: Option<IgnoredAny>,
    joint_names: Spanned<Vec<String>>,
    points: Vec<Spanned<Point>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Point {
    positions: Vec<f64>,
    #[serde(default)]
    velocities: Vec<f64>,
    #[serde(default)]
    accelerations: Vec<f64>,
    /// Accepted and not used: armcheck computes the torques the motion needs.
    #[serde(default, rename = "effort")]
    _effort: IgnoredAny,
    time_from_start: Duration,
}

/// `builtin_interfaces/msg/Duration`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Duration {
    sec: i64,
    nanosec: u64,
}

/// Parses a YAML trajectory file.
pub fn parse(bytes: &[u8], path: &Path) -> Result<RawTrajectory, FileError> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        FileError::whole(
            path,
            format!(
                "the file is not UTF-8 text (invalid byte at offset {})",
                e.valid_up_to()
            ),
        )
    })?;
    let mut options = serde_saphyr::Options::default();
    options.with_snippet = false;
    let mut budget = serde_saphyr::Budget::default();
    // A 1 000 000-point, 16-joint message with velocities and accelerations, and no more.
    budget.max_nodes = 60_000_000;
    budget.max_events = 120_000_000;
    budget.max_total_scalar_bytes = crate::bounds::MAX_TRAJECTORY_BYTES as usize;
    budget.max_depth = 16;
    budget.max_aliases = 0;
    budget.max_anchors = 0;
    options.budget = Some(budget);
    let docs: Vec<Document> =
        serde_saphyr::from_str_multiple_with_options(text, options).map_err(|e| {
            let line = e.location().map_or(0, |l| l.line() as usize);
            FileError::whole(path, format!("not a JointTrajectory: {}", plain(&e))).at_line(line)
        })?;
    let Some(doc) = docs.into_iter().next() else {
        return Err(FileError::whole(path, "the file holds no YAML document"));
    };
    let (names, points) = match doc {
        Document {
            joint_names: Some(n),
            points: Some(p),
            trajectory: None,
            joint_trajectory: None,
            ..
        } => (n, p),
        Document {
            joint_names: None,
            points: None,
            trajectory: Some(m),
            joint_trajectory: None,
            ..
        }
        | Document {
            joint_names: None,
            points: None,
            trajectory: None,
            joint_trajectory: Some(m),
            ..
        } => (m.joint_names, m.points),
        _ => {
            return Err(FileError::whole(
                path,
                "expected a JointTrajectory (`joint_names` and `points`), a FollowJointTrajectory goal (`trajectory:`) or a MoveIt RobotTrajectory (`joint_trajectory:`), exactly one of them",
            )
            .at_line(1));
        }
    };
    let points = points
        .into_iter()
        .map(|p| {
            let line = p.referenced.line() as usize;
            let p = p.value;
            let d = &p.time_from_start;
            RawPoint {
                line,
                time: super::seconds(d.sec, d.nanosec),
                positions: p.positions,
                velocities: p.velocities,
                accelerations: p.accelerations,
            }
        })
        .collect();
    Ok(RawTrajectory {
        names: names.value,
        names_line: names.referenced.line() as usize,
        points,
    })
}

/// The parser's message without its location (the file and line are said once, in front).
fn plain(e: &serde_saphyr::Error) -> String {
    let text = e.without_snippet().to_string();
    // "… at line 3, column 5" is said by the caller.
    match text.rfind(" at line ") {
        Some(i) => text[..i].to_string(),
        None => text,
    }
}
