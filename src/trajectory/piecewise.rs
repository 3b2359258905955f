//! The one joint trajectory every stage after planning consumes: per segment and joint a
//! polynomial of degree at most 5 on a shared grid of knot times.
//!
//! Two sources make one: the planner's Lin-Chang-Luh spline (a cubic per segment, C2, at rest
//! at both ends) and a trajectory file interpolated as ros2_control's joint_trajectory_controller
//! would (linear, cubic Hermite or quintic Hermite per segment, see
//! [`interpolation`](super::interpolation)). Nothing downstream (the verifier, the closed loop,
//! the recordings, the checks) knows which.
//!
//! Where the interpolation makes velocity or acceleration jump at a knot (a positions-only
//! file's velocity, a cubic Hermite's acceleration, a first point that is not at rest), the
//! jump is kept as a [`Jump`]: the derivative above it is unbounded there, which the verifier
//! reports as such. After its end the trajectory holds its last position at rest.

use smallvec::SmallVec;

use crate::tolerance::CONTINUITY_REL_TOL;
use crate::trajectory::polynomial::Polynomial;

/// Per-joint values, kept inline (no allocation) for arms of up to 8 joints.
pub type JointValues<T> = SmallVec<[T; 8]>;

/// Positions (rad), velocities (rad/s) and accelerations (rad/s²) of every joint at one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmState<T> {
    /// Positions.
    pub q: JointValues<T>,
    /// Velocities.
    pub qd: JointValues<T>,
    /// Accelerations.
    pub qdd: JointValues<T>,
}

/// Position, velocity, acceleration and jerk of one joint at one instant (SI).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointSample {
    /// Position.
    pub q: f64,
    /// Velocity.
    pub v: f64,
    /// Acceleration.
    pub a: f64,
    /// Jerk.
    pub j: f64,
}

/// How a segment interpolates between its two points (ros2_control's `splines` method, or the
/// planner's spline).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// Positions only at both ends: a straight line (velocity jumps at the knots).
    Linear,
    /// Positions and velocities: cubic Hermite (acceleration jumps at the knots).
    Cubic,
    /// Positions, velocities and accelerations: quintic Hermite (C2).
    Quintic,
    /// The planner's Lin-Chang-Luh cubic spline (C2).
    Spline,
}

impl Interpolation {
    /// Name for messages.
    pub fn name(self) -> &'static str {
        match self {
            Interpolation::Linear => "linear",
            Interpolation::Cubic => "cubic Hermite",
            Interpolation::Quintic => "quintic Hermite",
            Interpolation::Spline => "cubic spline",
        }
    }
}

/// A derivative that is discontinuous at a knot, so that the next one is unbounded there: its
/// left and right limits differ by more than [`CONTINUITY_REL_TOL`] of the joint's largest
/// |value| of it at any knot.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Jump {
    /// Joint (0-based).
    pub joint: usize,
    /// Knot (0-based; 0 is the start, where the arm is at rest before it).
    pub knot: usize,
    /// Its time (s).
    pub time: f64,
    /// Order of the derivative that jumps: 1 velocity, 2 acceleration.
    pub order: u8,
    /// Right limit minus left limit (SI).
    pub size: f64,
}

/// Where a trajectory came from, for reports.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Origin {
    /// The planner's spline: knots 1 and n-2 are its virtual knots.
    Planned,
    /// A file, interpolated as ros2_control does.
    File {
        /// The file.
        path: String,
        /// Its format.
        format: String,
        /// Points in the file.
        points: usize,
        /// Whether a segment from rest at the first point was added before the file's first
        /// `time_from_start`.
        lead_in: bool,
    },
}

/// A multi-joint piecewise-polynomial trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    num_joints: usize,
    /// Knot times (s), from 0, strictly increasing.
    knots: Vec<f64>,
    /// Segment durations (s).
    h: Vec<f64>,
    /// Per segment and joint (`[segment * num_joints + joint]`), the position polynomial in the
    /// segment's fraction.
    poly: Vec<Polynomial>,
    /// Per segment, its interpolation.
    kinds: Vec<Interpolation>,
    jumps: Vec<Jump>,
    origin: Origin,
}

/// Why a trajectory cannot be assembled (the readers turn these into located errors).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// No segment.
    #[error("a trajectory needs at least one segment")]
    Empty,
    /// A segment that is not positive and finite.
    #[error("segment {index} lasts {value} s; segments must be positive and finite")]
    BadDuration {
        /// Segment (0-based).
        index: usize,
        /// Its duration (s).
        value: f64,
    },
    /// A polynomial that is not finite.
    #[error("segment {index} of joint {} is not finite in floating point", joint + 1)]
    NotFinite {
        /// Segment (0-based).
        index: usize,
        /// Joint (0-based).
        joint: usize,
    },
}

impl Trajectory {
    /// Assembles a trajectory from its segment durations and, per segment, one position
    /// polynomial per joint (in the segment's fraction). The arm is at rest before the start;
    /// jumps are found by comparing each knot's left and right derivatives.
    pub fn new(
        num_joints: usize,
        h: Vec<f64>,
        poly: Vec<Polynomial>,
        kinds: Vec<Interpolation>,
        origin: Origin,
    ) -> Result<Self, TrajectoryError> {
        if h.is_empty() || num_joints == 0 {
            return Err(TrajectoryError::Empty);
        }
        assert_eq!(
            poly.len(),
            h.len() * num_joints,
            "one polynomial per segment and joint"
        );
        assert_eq!(kinds.len(), h.len(), "one interpolation per segment");
        if let Some((index, &value)) = h
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && **v > 0.0))
        {
            return Err(TrajectoryError::BadDuration { index, value });
        }
        if let Some(k) = poly.iter().position(|p| !p.is_finite()) {
            return Err(TrajectoryError::NotFinite {
                index: k / num_joints,
                joint: k % num_joints,
            });
        }
        let mut knots = Vec::with_capacity(h.len() + 1);
        knots.push(0.0);
        let mut t = 0.0;
        for &d in &h {
            t += d;
            knots.push(t);
        }
        let mut traj = Self {
            num_joints,
            knots,
            h,
            poly,
            kinds,
            jumps: Vec::new(),
            origin,
        };
        traj.jumps = traj.find_jumps();
        Ok(traj)
    }

    /// Velocity and acceleration jumps at every knot (the start from rest included; the end is
    /// judged by the `end at rest` check, not here). Only where the interpolation on either
    /// side does not match that derivative by construction: elsewhere a difference is rounding.
    fn find_jumps(&self) -> Vec<Jump> {
        use Interpolation::{Cubic, Linear, Spline};
        let mut jumps = Vec::new();
        // Per joint, the largest |velocity| and |acceleration| at any knot (either side): a
        // jump counts when it is beyond rounding of the joint's own motion.
        let mut scales = vec![[0.0f64; 2]; self.num_joints];
        for k in 0..self.num_segments() {
            for (j, scale) in scales.iter_mut().enumerate() {
                for s in [0.0, 1.0] {
                    let x = self.sample(j, k, s);
                    scale[0] = scale[0].max(x.v.abs());
                    scale[1] = scale[1].max(x.a.abs());
                }
            }
        }
        for k in 0..self.num_segments() {
            let right_kind = self.kinds[k];
            let (may_v, may_a) = if k == 0 {
                (right_kind != Spline, right_kind != Spline)
            } else {
                let left_kind = self.kinds[k - 1];
                let sides = [left_kind, right_kind];
                (
                    sides.contains(&Linear),
                    sides.contains(&Linear) || sides.contains(&Cubic),
                )
            };
            if !(may_v || may_a) {
                continue;
            }
            for j in 0..self.num_joints {
                let [v_scale, a_scale] = scales[j];
                let right = self.sample(j, k, 0.0);
                let left = if k == 0 {
                    JointSample {
                        q: right.q,
                        v: 0.0,
                        a: 0.0,
                        j: 0.0,
                    }
                } else {
                    self.sample(j, k - 1, 1.0)
                };
                for (order, may, l, r, scale) in [
                    (1u8, may_v, left.v, right.v, v_scale),
                    (2u8, may_a, left.a, right.a, a_scale),
                ] {
                    let size = r - l;
                    if may && size != 0.0 && size.abs() > CONTINUITY_REL_TOL * scale {
                        jumps.push(Jump {
                            joint: j,
                            knot: k,
                            time: self.knots[k],
                            order,
                            size,
                        });
                    }
                }
            }
        }
        jumps
    }

    /// Number of joints.
    pub fn num_joints(&self) -> usize {
        self.num_joints
    }

    /// Number of segments.
    pub fn num_segments(&self) -> usize {
        self.h.len()
    }

    /// Segment durations (s).
    pub fn intervals(&self) -> &[f64] {
        &self.h
    }

    /// Knot times (s), from 0.
    pub fn knot_times(&self) -> &[f64] {
        &self.knots
    }

    /// Total duration T (s).
    pub fn duration(&self) -> f64 {
        self.knots[self.knots.len() - 1]
    }

    /// Where it came from.
    pub fn origin(&self) -> &Origin {
        &self.origin
    }

    /// Per segment, its interpolation.
    pub fn interpolations(&self) -> &[Interpolation] {
        &self.kinds
    }

    /// Every velocity or acceleration jump at a knot.
    pub fn jumps(&self) -> &[Jump] {
        &self.jumps
    }

    /// Whether knot `k` is one of the planner's virtual knots.
    pub fn is_virtual_knot(&self, k: usize) -> bool {
        self.origin == Origin::Planned && (k == 1 || k + 2 == self.knots.len())
    }

    /// The position polynomial of joint `j` on segment `i` (in the segment's fraction).
    pub fn polynomial(&self, j: usize, i: usize) -> &Polynomial {
        &self.poly[i * self.num_joints + j]
    }

    /// Joint `j` on segment `i` at fraction `s`.
    pub fn sample(&self, j: usize, i: usize, s: f64) -> JointSample {
        let p = self.polynomial(j, i);
        let h = self.h[i];
        let c = &p.0;
        let q = p.eval(s);
        let v =
            (((((5.0 * c[5]) * s + 4.0 * c[4]) * s + 3.0 * c[3]) * s + 2.0 * c[2]) * s + c[1]) / h;
        let a = ((((20.0 * c[5]) * s + 12.0 * c[4]) * s + 6.0 * c[3]) * s + 2.0 * c[2]) / (h * h);
        let jerk = (((60.0 * c[5]) * s + 24.0 * c[4]) * s + 6.0 * c[3]) / (h * h * h);
        JointSample { q, v, a, j: jerk }
    }

    /// Every joint on segment `i` at fraction `s`.
    pub fn state(&self, i: usize, s: f64) -> ArmState<f64> {
        let n = self.num_joints;
        let mut out = ArmState {
            q: SmallVec::with_capacity(n),
            qd: SmallVec::with_capacity(n),
            qdd: SmallVec::with_capacity(n),
        };
        for j in 0..n {
            let x = self.sample(j, i, s);
            out.q.push(x.q);
            out.qd.push(x.v);
            out.qdd.push(x.a);
        }
        out
    }

    /// The segment and fraction of time `t` (s), clamped to [0, T].
    pub fn locate(&self, t: f64) -> (usize, f64) {
        let n = self.h.len();
        if t <= 0.0 || t.is_nan() {
            return (0, 0.0);
        }
        if t >= self.duration() {
            return (n - 1, 1.0);
        }
        // The last knot at or before t.
        let i = self
            .knots
            .partition_point(|&k| k <= t)
            .saturating_sub(1)
            .min(n - 1);
        (i, self.fraction_of(i, t))
    }

    /// The fraction of segment `i` at time `t` (s), within [0, 1]: the inverse of
    /// [`Trajectory::time_of`].
    pub fn fraction_of(&self, i: usize, t: f64) -> f64 {
        ((t - self.knots[i]) / self.h[i]).clamp(0.0, 1.0)
    }

    /// Every joint at time `t` (s); before 0, the start at rest; after T, the end held at rest.
    pub fn at_time(&self, t: f64) -> ArmState<f64> {
        let (i, s) = self.locate(t);
        let mut st = self.state(i, s);
        if t > self.duration() || t < 0.0 {
            st.qd.iter_mut().for_each(|v| *v = 0.0);
            st.qdd.iter_mut().for_each(|v| *v = 0.0);
        }
        st
    }

    /// Joint `j` at time `t` (s), with its jerk; at rest outside [0, T].
    pub fn joint_at_time(&self, j: usize, t: f64) -> JointSample {
        let (i, s) = self.locate(t);
        let x = self.sample(j, i, s);
        if t > self.duration() || t < 0.0 {
            JointSample {
                q: x.q,
                v: 0.0,
                a: 0.0,
                j: 0.0,
            }
        } else {
            x
        }
    }

    /// Time (s) of fraction `s` of segment `i`.
    pub fn time_of(&self, i: usize, s: f64) -> f64 {
        self.knots[i] + s * self.h[i]
    }

    /// Joint `j`'s position at every knot.
    pub fn knot_positions(&self, j: usize) -> Vec<f64> {
        let n = self.num_segments();
        let mut out: Vec<f64> = (0..n).map(|i| self.polynomial(j, i).0[0]).collect();
        out.push(self.sample(j, n - 1, 1.0).q);
        out
    }

    /// Joint `j`'s velocity at every knot (the right limit; the end's left limit).
    pub fn knot_velocities(&self, j: usize) -> Vec<f64> {
        let n = self.num_segments();
        let mut out: Vec<f64> = (0..n).map(|i| self.sample(j, i, 0.0).v).collect();
        out.push(self.sample(j, n - 1, 1.0).v);
        out
    }

    /// Joint `j`'s acceleration at every knot (the right limit; the end's left limit).
    pub fn knot_accelerations(&self, j: usize) -> Vec<f64> {
        let n = self.num_segments();
        let mut out: Vec<f64> = (0..n).map(|i| self.sample(j, i, 0.0).a).collect();
        out.push(self.sample(j, n - 1, 1.0).a);
        out
    }
}
