//! Trajectory files: a `trajectory_msgs/JointTrajectory` as YAML ([`yaml`]), CSV ([`csv`]) or
//! in a rosbag2 MCAP ([`bag`]), read into [`Waypoints`] in the arm's joint order and
//! interpolated as ros2_control would ([`interpolate`]).
//!
//! Each format's parser only turns bytes into a [`RawTrajectory`] (names, and per point its
//! time and arrays, with the line it starts on where the format has lines); everything a file
//! can get wrong beyond its syntax is checked once, here, in [`assemble`]: joints matched by
//! name (a mapping and an ignore list from the scenario), repeated names, missing or extra
//! joints, arrays of the wrong length, non-finite numbers, times that do not increase
//! strictly, an empty trajectory, the size bounds of [`crate::bounds`]. Every error names the
//! file, the point (`points[K]`, 0-based as in the message) and its line where known, and the
//! joint.
//!
//! Files are in SI units (rad, m, s): a scenario's `angle_unit` does not apply to them.

pub mod bag;
pub mod csv;
pub mod yaml;

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use crate::bounds;
use crate::format;
use crate::trajectory::{Origin, Trajectory, Waypoints, interpolate};

/// A trajectory file's format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    /// `ros2 topic echo --full-length` of a JointTrajectory (or one nested in a
    /// FollowJointTrajectory goal or a MoveIt RobotTrajectory).
    Yaml,
    /// A header row, then one row per point.
    Csv,
    /// A rosbag2 MCAP (CDR-encoded JointTrajectory messages).
    Mcap,
}

impl Format {
    /// The format a file name implies (`.yaml`/`.yml`, `.csv`, `.mcap`).
    pub fn from_path(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "yaml" | "yml" => Some(Format::Yaml),
            "csv" => Some(Format::Csv),
            "mcap" => Some(Format::Mcap),
            _ => None,
        }
    }

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Format::Yaml => "yaml",
            Format::Csv => "csv",
            Format::Mcap => "mcap",
        }
    }
}

/// Where a trajectory comes from and how its joints map onto the arm's: the scenario's
/// `[trajectory]` table, resolved.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TrajectorySource {
    /// The file.
    pub path: PathBuf,
    /// Its format.
    pub format: Format,
    /// For a bag: the topic (default: the only JointTrajectory topic).
    pub topic: Option<String>,
    /// For a bag: which message on the topic (0-based, default the first).
    pub index: usize,
    /// File joint name -> arm joint name, where they differ.
    pub joints: BTreeMap<String, String>,
    /// File joints that are not the arm's and are to be ignored (a gripper, a second arm).
    pub ignore: Vec<String>,
    /// Whether a trajectory may end moving (ros2_control's
    /// `allow_nonzero_velocity_at_trajectory_end`; default false).
    pub allow_nonzero_velocity_at_trajectory_end: bool,
}

/// A trajectory file that cannot be used: where and why.
#[derive(Clone, Debug, PartialEq)]
pub struct FileError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line, 0 when the format has none or it is not known.
    pub line: usize,
    /// The point (0-based), where the error is in one.
    pub point: Option<usize>,
    /// The joint, where the error is about one.
    pub joint: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl FileError {
    /// An error about the whole file.
    pub fn whole(file: &Path, message: impl Into<String>) -> Self {
        Self {
            file: file.to_path_buf(),
            line: 0,
            point: None,
            joint: None,
            message: message.into(),
        }
    }

    /// The same error at `line`.
    pub fn at_line(mut self, line: usize) -> Self {
        self.line = line;
        self
    }
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if self.line > 0 {
            write!(f, ":{}", self.line)?;
        }
        if let Some(k) = self.point {
            write!(f, ": points[{k}]")?;
        }
        if let Some(j) = &self.joint {
            write!(f, ": joint `{j}`")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for FileError {}

/// One point as a file gives it (SI); an empty array is a field not given.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawPoint {
    /// The line it starts on (1-based; 0 unknown).
    pub line: usize,
    /// `time_from_start` (s).
    pub time: f64,
    /// Positions, in the file's joint order.
    pub positions: Vec<f64>,
    /// Velocities (empty: not given).
    pub velocities: Vec<f64>,
    /// Accelerations (empty: not given).
    pub accelerations: Vec<f64>,
}

/// A trajectory as a file gives it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawTrajectory {
    /// The file's joint names, in its order.
    pub names: Vec<String>,
    /// The line of the names (1-based; 0 unknown).
    pub names_line: usize,
    /// The points.
    pub points: Vec<RawPoint>,
}

/// A ROS `builtin_interfaces/Duration` in seconds, the one conversion every reader and the
/// exporter use (so that an exported time reads back to the same `f64`).
pub fn seconds(sec: i64, nanosec: u64) -> f64 {
    sec as f64 + nanosec as f64 * 1e-9
}

/// Reads the trajectory of `source` for an arm whose joints are named `arm_joints`.
pub fn read(source: &TrajectorySource, arm_joints: &[String]) -> Result<Trajectory, FileError> {
    let path = &source.path;
    let size = std::fs::metadata(path)
        .map_err(|e| FileError::whole(path, format!("cannot read the trajectory file: {e}")))?
        .len();
    if size > bounds::MAX_TRAJECTORY_BYTES {
        return Err(FileError::whole(
            path,
            format!(
                "the file is {size} bytes, more than the {} bytes ({} MiB) a trajectory file may have",
                bounds::MAX_TRAJECTORY_BYTES,
                bounds::MAX_TRAJECTORY_BYTES >> 20
            ),
        ));
    }
    let bytes = std::fs::read(path)
        .map_err(|e| FileError::whole(path, format!("cannot read the trajectory file: {e}")))?;
    let raw = match source.format {
        Format::Yaml => yaml::parse(&bytes, path)?,
        Format::Csv => csv::parse(&bytes, path)?,
        Format::Mcap => bag::parse(&bytes, path, source.topic.as_deref(), source.index)?,
    };
    let points = assemble(&raw, source, arm_joints)?;
    let origin = Origin::File {
        path: path.display().to_string(),
        format: source.format.name().to_string(),
        points: points.len(),
        lead_in: false,
    };
    interpolate(&points, origin).map_err(|e| FileError::whole(path, e.to_string()))
}

/// The waypoints of `raw` in the arm's joint order, every field checked.
pub fn assemble(
    raw: &RawTrajectory,
    source: &TrajectorySource,
    arm_joints: &[String],
) -> Result<Waypoints, FileError> {
    let path = &source.path;
    let names_error = |joint: Option<&str>, message: String| FileError {
        file: path.clone(),
        line: raw.names_line,
        point: None,
        joint: joint.map(str::to_string),
        message,
    };
    if raw.names.is_empty() {
        return Err(names_error(None, "the trajectory names no joints".into()));
    }
    // Which arm joint each file column is, or None when ignored.
    let mut column_of_arm = vec![None; arm_joints.len()];
    let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
    for (c, name) in raw.names.iter().enumerate() {
        if let Some(first) = seen.insert(name.as_str(), c) {
            return Err(names_error(
                Some(name),
                format!("named twice in joint_names (at {first} and {c})"),
            ));
        }
        let arm_name = source.joints.get(name).unwrap_or(name);
        match arm_joints.iter().position(|a| a == arm_name) {
            Some(j) => {
                if let Some(other) = column_of_arm[j] {
                    return Err(names_error(
                        Some(name),
                        format!(
                            "is mapped onto arm joint `{arm_name}`, which `{}` already is",
                            raw.names[other]
                        ),
                    ));
                }
                column_of_arm[j] = Some(c);
            }
            None if source.ignore.iter().any(|i| i == name) => {}
            None => {
                return Err(names_error(
                    Some(name),
                    format!(
                        "is not a joint of the arm (its joints: {}); map it onto one with [trajectory] joints = {{ {name} = \"...\" }}, or list it in [trajectory] ignore",
                        arm_joints.join(", ")
                    ),
                ));
            }
        }
    }
    if let Some(j) = column_of_arm.iter().position(Option::is_none) {
        return Err(names_error(
            Some(&arm_joints[j]),
            format!(
                "the arm's joint is not in the trajectory (its joints: {}){}",
                raw.names.join(", "),
                if source.joints.is_empty() {
                    String::new()
                } else {
                    " after [trajectory] joints is applied".to_string()
                }
            ),
        ));
    }
    let columns: Vec<usize> = column_of_arm.into_iter().flatten().collect();
    if raw.points.is_empty() {
        return Err(names_error(None, "the trajectory has no points".into()));
    }
    if raw.points.len() > bounds::MAX_TRAJECTORY_POINTS {
        return Err(names_error(
            None,
            format!(
                "the trajectory has {} points, more than the {} armcheck validates",
                raw.points.len(),
                bounds::MAX_TRAJECTORY_POINTS
            ),
        ));
    }
    let nf = raw.names.len();
    let mut out = Waypoints::default();
    let mut previous = None;
    for (k, p) in raw.points.iter().enumerate() {
        let error = |joint: Option<usize>, message: String| FileError {
            file: path.clone(),
            line: p.line,
            point: Some(k),
            joint: joint.map(|c| raw.names[c].clone()),
            message,
        };
        for (field, values, required) in [
            ("positions", &p.positions, true),
            ("velocities", &p.velocities, false),
            ("accelerations", &p.accelerations, false),
        ] {
            if values.len() != nf && (required || !values.is_empty()) {
                return Err(error(
                    None,
                    format!(
                        "{field} has {} values for the {nf} joints of joint_names{}",
                        values.len(),
                        if required {
                            ""
                        } else {
                            " (give one per joint, or none)"
                        }
                    ),
                ));
            }
            let max = bounds::MAX_ANGLE;
            let bound = if field == "positions" {
                max
            } else {
                bounds::LIMIT_RANGE[1]
            };
            if let Some(c) = values
                .iter()
                .position(|v| !(v.is_finite() && v.abs() <= bound))
            {
                return Err(error(
                    Some(c),
                    format!(
                        "{field}: expected a finite number of at most {} in size, got {}",
                        format::num(bound),
                        format::num(values[c])
                    ),
                ));
            }
        }
        if !p.accelerations.is_empty() && p.velocities.is_empty() {
            return Err(error(
                None,
                "has accelerations but no velocities: ros2_control interpolates no such segment (give velocities too, or drop the accelerations)".into(),
            ));
        }
        if !(p.time.is_finite() && p.time >= 0.0 && p.time <= bounds::MAX_TRAJECTORY_TIME) {
            return Err(error(
                None,
                format!(
                    "time_from_start is {} s: expected a time from 0 to {} s",
                    format::num(p.time),
                    format::num(bounds::MAX_TRAJECTORY_TIME)
                ),
            ));
        }
        if let Some(t0) = previous
            && p.time <= t0
        {
            return Err(error(
                None,
                format!(
                    "time_from_start {} s does not come after the previous point's {} s: times must increase strictly",
                    format::num(p.time),
                    format::num(t0)
                ),
            ));
        }
        previous = Some(p.time);
        let pick = |values: &[f64]| -> Option<Vec<f64>> {
            (!values.is_empty()).then(|| columns.iter().map(|&c| values[c]).collect())
        };
        out.time.push(p.time);
        out.positions.push(pick(&p.positions).unwrap_or_default());
        out.velocities.push(pick(&p.velocities));
        out.accelerations.push(pick(&p.accelerations));
    }
    if out.len() == 1 && out.time[0] == 0.0 {
        return Err(FileError {
            file: path.clone(),
            line: raw.points[0].line,
            point: Some(0),
            joint: None,
            message: "a single point at time_from_start 0 is no motion: give a second point, or a time above 0 to move there from rest".into(),
        });
    }
    Ok(out)
}
