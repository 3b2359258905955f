//! A trajectory written back as a `trajectory_msgs/msg/JointTrajectory` that ros2_control
//! replays: YAML (as `ros2 topic echo` prints and `ros2 topic pub` takes it) or CSV.
//!
//! Every point carries positions, velocities and accelerations, so ros2_control interpolates
//! each segment by quintic Hermite; between knots of a cubic (the planner's spline) that is the
//! cubic itself. `time_from_start` holds whole nanoseconds, so the times are rounded to them:
//! the trajectory returned is the one the file describes, interpolated exactly as it will be
//! replayed, and that (not the unrounded one) is what the caller re-checks and reports.

use std::path::Path;

use serde::Serialize;

use crate::trajectory::file::{Format, seconds};
use crate::trajectory::{Origin, Trajectory, Waypoints, interpolate};

/// Why a trajectory was not exported.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The file's extension names no format armcheck writes.
    #[error("{0}: cannot tell the format from the extension: give a .yaml, .yml or .csv file")]
    Format(String),
    /// A resampling rate out of range.
    #[error("--export-rate must be from 1 to 1e6 Hz, got {0}")]
    Rate(f64),
    /// Rounded to nanoseconds, two points fall on one time.
    #[error(
        "two points fall on the same nanosecond once rounded (at {0} s): the trajectory is too fine to export"
    )]
    Collapsed(f64),
    /// The rounded trajectory cannot be assembled.
    #[error("the exported trajectory is not finite: {0}")]
    Trajectory(#[from] crate::trajectory::TrajectoryError),
    /// Writing failed.
    #[error("{0}")]
    Io(#[from] anyhow::Error),
}

#[derive(Serialize)]
struct Time {
    sec: i32,
    nanosec: u32,
}

#[derive(Serialize)]
struct Header {
    stamp: Time,
    frame_id: String,
}

#[derive(Serialize)]
struct Point {
    positions: Vec<f64>,
    velocities: Vec<f64>,
    accelerations: Vec<f64>,
    effort: Vec<f64>,
    time_from_start: Time,
}

#[derive(Serialize)]
struct Message<'a> {
    header: Header,
    joint_names: &'a [String],
    points: Vec<Point>,
}

/// Most points an export writes.
pub const MAX_EXPORT_POINTS: usize = crate::bounds::MAX_TRAJECTORY_POINTS;

/// Writes `traj` (joints named `names`) to `file`, at its knots or resampled at `rate` Hz,
/// and returns the trajectory the file describes.
pub fn export(
    traj: &Trajectory,
    names: &[String],
    file: &Path,
    rate: Option<f64>,
) -> Result<Trajectory, ExportError> {
    let format = match Format::from_path(file) {
        Some(f @ (Format::Yaml | Format::Csv)) => f,
        _ => return Err(ExportError::Format(file.display().to_string())),
    };
    let end = traj.duration();
    let times: Vec<f64> = match rate {
        None => traj.knot_times().to_vec(),
        Some(hz) => {
            if !(hz.is_finite() && (1.0..=1e6).contains(&hz)) {
                return Err(ExportError::Rate(hz));
            }
            let count = (end * hz).floor();
            if count + 2.0 > MAX_EXPORT_POINTS as f64 {
                return Err(ExportError::Io(anyhow::anyhow!(
                    "resampled at {hz} Hz the trajectory has more than {MAX_EXPORT_POINTS} points"
                )));
            }
            let mut t: Vec<f64> = (0..=count as usize).map(|k| k as f64 / hz).collect();
            if t.last().is_some_and(|&l| l < end) {
                t.push(end);
            }
            t
        }
    };
    let n = traj.num_joints();
    let mut points = Vec::with_capacity(times.len());
    let mut way = Waypoints::default();
    let mut last_ns = None;
    for &t in &times {
        let ns = (t * 1e9).round() as i64;
        if last_ns.is_some_and(|l| ns <= l) {
            return Err(ExportError::Collapsed(t));
        }
        last_ns = Some(ns);
        let (sec, nanosec) = (ns.div_euclid(1_000_000_000), ns.rem_euclid(1_000_000_000));
        let (mut q, mut v, mut a) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for j in 0..n {
            let x = traj.joint_at_time(j, t);
            q.push(x.q);
            v.push(x.v);
            a.push(x.a);
        }
        way.time.push(seconds(sec, nanosec as u64));
        way.positions.push(q.clone());
        way.velocities.push(Some(v.clone()));
        way.accelerations.push(Some(a.clone()));
        points.push(Point {
            positions: q,
            velocities: v,
            accelerations: a,
            effort: Vec::new(),
            time_from_start: Time {
                sec: sec as i32,
                nanosec: nanosec as u32,
            },
        });
    }
    let bytes = match format {
        Format::Yaml => {
            let message = Message {
                header: Header {
                    stamp: Time { sec: 0, nanosec: 0 },
                    frame_id: String::new(),
                },
                joint_names: names,
                points,
            };
            serde_saphyr::to_string(&message)
                .map_err(|e| anyhow::anyhow!("cannot write YAML: {e}"))?
                .into_bytes()
        }
        Format::Csv => {
            csv_bytes(names, &way).map_err(|e| anyhow::anyhow!("cannot write CSV: {e}"))?
        }
        Format::Mcap => unreachable!("refused above"),
    };
    crate::output::write_atomic(file, &bytes)?;
    let origin = Origin::File {
        path: file.display().to_string(),
        format: format.name().to_string(),
        points: way.len(),
        lead_in: false,
    };
    Ok(interpolate(&way, origin)?)
}

/// The CSV of `way`: `time`, each joint's position, then velocities and accelerations.
fn csv_bytes(names: &[String], way: &Waypoints) -> Result<Vec<u8>, ::csv::Error> {
    let mut w = ::csv::Writer::from_writer(Vec::new());
    let mut header = vec!["time".to_string()];
    header.extend(names.iter().cloned());
    header.extend(names.iter().map(|n| format!("{n}.velocity")));
    header.extend(names.iter().map(|n| format!("{n}.acceleration")));
    w.write_record(&header)?;
    for k in 0..way.len() {
        let mut row = vec![way.time[k].to_string()];
        row.extend(way.positions[k].iter().map(f64::to_string));
        for field in [&way.velocities[k], &way.accelerations[k]] {
            row.extend(field.iter().flatten().map(f64::to_string));
        }
        w.write_record(&row)?;
    }
    w.into_inner().map_err(|e| e.into_error().into())
}
