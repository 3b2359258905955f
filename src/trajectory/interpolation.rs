//! Waypoints to a [`Trajectory`], as ros2_control's joint_trajectory_controller interpolates
//! them (its default `splines` method, `Trajectory::interpolate_between_points` in
//! ros2_controllers).
//!
//! Per segment, by the fields present at *both* of its points: positions only -> linear;
//! positions and velocities -> cubic Hermite; positions, velocities and accelerations ->
//! quintic Hermite. The arm is at rest at the first point before the trajectory starts; when
//! the first `time_from_start` is above 0, the controller interpolates from that state (velocity
//! and acceleration zero where the first point gives them) to the first point, by the same
//! rule: a hold when the first point is at rest. After the last point the arm holds it.
//!
//! With `s = (t - t_i) / h` and `V = v h`, `A = a h²`, the polynomials in `s` are the
//! controller's in `t - t_i`:
//!
//! ```text
//! linear   q0 + (q1 - q0) s
//! cubic    q0 + V0 s + (3(q1 - q0) - 2V0 - V1) s² + (2(q0 - q1) + V0 + V1) s³
//! quintic  q0 + V0 s + A0/2 s² + (20(q1 - q0) - 3A0 + A1 - 12V0 - 8V1)/2 s³
//!             + (30(q0 - q1) + 3A0 - 2A1 + 16V0 + 14V1)/2 s⁴
//!             + (12(q1 - q0) - A0 + A1 - 6V0 - 6V1)/2 s⁵
//! ```
//!
//! Effort is not interpolated here: armcheck computes the torques the motion needs itself.

use crate::trajectory::piecewise::{Interpolation, Origin, Trajectory, TrajectoryError};
use crate::trajectory::polynomial::Polynomial;

/// Waypoints in the arm's joint order (SI), as a file gives them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Waypoints {
    /// `time_from_start` of each point (s), strictly increasing, the first at or above 0.
    pub time: Vec<f64>,
    /// Per point, one position per joint.
    pub positions: Vec<Vec<f64>>,
    /// Per point, one velocity per joint, where the point gives them.
    pub velocities: Vec<Option<Vec<f64>>>,
    /// Per point, one acceleration per joint, where the point gives them.
    pub accelerations: Vec<Option<Vec<f64>>>,
}

impl Waypoints {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// Number of joints (of the first point; 0 when empty).
    pub fn num_joints(&self) -> usize {
        self.positions.first().map_or(0, Vec::len)
    }
}

/// One end of a segment: position, and velocity and acceleration where given.
#[derive(Clone, Copy)]
struct End<'a> {
    q: &'a [f64],
    v: Option<&'a [f64]>,
    a: Option<&'a [f64]>,
}

/// The trajectory ros2_control would follow through `points` (checked by the reader: at least
/// one point, strictly increasing times from 0, one value per joint everywhere, all finite).
/// A single point at time 0 is a hold of no duration: the trajectory is then the lead-in alone,
/// which needs a first time above 0 (the reader refuses it otherwise).
pub fn interpolate(points: &Waypoints, origin: Origin) -> Result<Trajectory, TrajectoryError> {
    let n = points.num_joints();
    let zeros = vec![0.0; n];
    let end = |k: usize| End {
        q: &points.positions[k],
        v: points.velocities[k].as_deref(),
        a: points.accelerations[k].as_deref(),
    };
    let mut h = Vec::new();
    let mut poly = Vec::new();
    let mut kinds = Vec::new();
    let lead_in = points.time.first().is_some_and(|&t| t > 0.0);
    if lead_in {
        let first = end(0);
        // The state before the trajectory: at rest at the first point, with zero velocity and
        // acceleration wherever the first point gives them.
        let rest = End {
            q: first.q,
            v: first.v.map(|_| zeros.as_slice()),
            a: first.a.map(|_| zeros.as_slice()),
        };
        push_segment(
            rest,
            first,
            points.time[0],
            n,
            &mut h,
            &mut poly,
            &mut kinds,
        );
    }
    for k in 0..points.len().saturating_sub(1) {
        let d = points.time[k + 1] - points.time[k];
        push_segment(end(k), end(k + 1), d, n, &mut h, &mut poly, &mut kinds);
    }
    let origin = match origin {
        Origin::File {
            path,
            format,
            points,
            ..
        } => Origin::File {
            path,
            format,
            points,
            lead_in,
        },
        o => o,
    };
    Trajectory::new(n, h, poly, kinds, origin)
}

/// Appends the segment from `a` to `b` lasting `d` seconds.
fn push_segment(
    a: End,
    b: End,
    d: f64,
    n: usize,
    h: &mut Vec<f64>,
    poly: &mut Vec<Polynomial>,
    kinds: &mut Vec<Interpolation>,
) {
    let kind = match (a.v.zip(b.v), a.a.zip(b.a)) {
        (Some(_), Some(_)) => Interpolation::Quintic,
        (Some(_), None) => Interpolation::Cubic,
        // Accelerations without velocities: ros2_control interpolates nothing (its branches
        // leave the command at zero); the readers refuse such points, so linear is unreachable
        // in practice but safe.
        _ => Interpolation::Linear,
    };
    for j in 0..n {
        let (q0, q1) = (a.q[j], b.q[j]);
        let c = match kind {
            Interpolation::Linear | Interpolation::Spline => [q0, q1 - q0, 0.0, 0.0, 0.0, 0.0],
            Interpolation::Cubic => {
                let (v0, v1) = (
                    a.v.unwrap_or_default()[j] * d,
                    b.v.unwrap_or_default()[j] * d,
                );
                [
                    q0,
                    v0,
                    3.0 * (q1 - q0) - 2.0 * v0 - v1,
                    2.0 * (q0 - q1) + v0 + v1,
                    0.0,
                    0.0,
                ]
            }
            Interpolation::Quintic => {
                let (v0, v1) = (
                    a.v.unwrap_or_default()[j] * d,
                    b.v.unwrap_or_default()[j] * d,
                );
                let dd = d * d;
                let (a0, a1) = (
                    a.a.unwrap_or_default()[j] * dd,
                    b.a.unwrap_or_default()[j] * dd,
                );
                [
                    q0,
                    v0,
                    0.5 * a0,
                    0.5 * (20.0 * (q1 - q0) - 3.0 * a0 + a1 - 12.0 * v0 - 8.0 * v1),
                    0.5 * (30.0 * (q0 - q1) + 3.0 * a0 - 2.0 * a1 + 16.0 * v0 + 14.0 * v1),
                    0.5 * (12.0 * (q1 - q0) - a0 + a1 - 6.0 * v0 - 6.0 * v1),
                ]
            }
        };
        poly.push(Polynomial(c));
    }
    h.push(d);
    kinds.push(kind);
}
