//! The planner's motion: one [`JointSpline`] per joint on a shared knot grid, generic over the
//! scalar so that the SQP differentiates it. A finished plan leaves the planner as the
//! piecewise-polynomial [`Trajectory`] (`TryFrom<&Splines<f64>>`), which is all that the later
//! stages see.

use smallvec::SmallVec;

use crate::plan::spline::{JointSpline, JointState, SplineError, locate};
use crate::scalar::{Dual, Real};
use crate::trajectory::{ArmState, Interpolation, Origin, Polynomial, Trajectory};

/// One spline per joint through the scenario's points, sharing the intervals.
#[derive(Clone, Debug)]
pub struct Splines<T> {
    joints: Vec<JointSpline<T>>,
}

impl<T: Real> Splines<T> {
    /// Builds the splines through `points` (one row of joint angles per point, rad) with the
    /// intervals `h` (s).
    pub fn new(points: &[Vec<f64>], h: &[T]) -> Result<Self, SplineError> {
        let num_joints = points.first().map_or(0, Vec::len);
        let joints = (0..num_joints)
            .map(|j| {
                let column: Vec<f64> = points.iter().map(|p| p[j]).collect();
                JointSpline::new(&column, h)
            })
            .collect::<Result<_, _>>()?;
        Ok(Self { joints })
    }

    /// The splines through `points` with the intervals `h` and, per joint, the interior knot
    /// accelerations `m[j]` given ([`JointSpline::from_accelerations`]).
    pub fn from_accelerations(points: &[Vec<f64>], h: &[T], m: &[Vec<T>]) -> Self {
        let joints = m
            .iter()
            .enumerate()
            .map(|(j, mj)| {
                let column: Vec<f64> = points.iter().map(|p| p[j]).collect();
                JointSpline::from_accelerations(&column, h, mj)
            })
            .collect();
        Self { joints }
    }

    /// One spline per joint (all of the same segments).
    pub fn from_joints(joints: Vec<JointSpline<T>>) -> Self {
        Self { joints }
    }

    /// The spline of joint `j`.
    pub fn joint(&self, j: usize) -> &JointSpline<T> {
        &self.joints[j]
    }

    /// Number of joints.
    pub fn num_joints(&self) -> usize {
        self.joints.len()
    }

    /// Number of segments.
    pub fn num_segments(&self) -> usize {
        self.joints[0].num_segments()
    }

    /// State of joint `j` on segment `i` at fraction `s`.
    pub fn joint_state(&self, j: usize, i: usize, s: T) -> JointState<T> {
        self.joints[j].state(i, s)
    }

    /// State of every joint on segment `i` at fraction `s`.
    pub fn state(&self, i: usize, s: T) -> ArmState<T> {
        gather(self.joints.iter().map(|spline| spline.state(i, s)))
    }

    /// State of every joint on segment `i` at the fixed fraction `s`
    /// ([`JointSpline::fixed_state`]).
    pub fn fixed_state(&self, i: usize, s: f64) -> ArmState<T> {
        gather(self.joints.iter().map(|spline| spline.fixed_state(i, s)))
    }
}

impl Splines<f64> {
    /// State of every joint on segment `i` at a dual fraction `s` (derivatives along `s`).
    pub fn state_ds(&self, i: usize, s: Dual) -> ArmState<Dual> {
        gather(self.joints.iter().map(|spline| spline.state_ds(i, s)))
    }

    /// The intervals (s).
    pub fn intervals(&self) -> &[f64] {
        self.joints[0].intervals()
    }

    /// Total duration (s).
    pub fn duration(&self) -> f64 {
        self.intervals().iter().sum()
    }

    /// Knot times (s), starting at 0.
    pub fn knot_times(&self) -> Vec<f64> {
        let mut t = vec![0.0];
        for h in self.intervals() {
            t.push(t.last().copied().unwrap_or(0.0) + h);
        }
        t
    }

    /// State of every joint at time `t` (s), clamped to [0, T].
    pub fn at_time(&self, t: f64) -> ArmState<f64> {
        let (i, s) = locate(self.intervals(), t);
        self.state(i, s)
    }

    /// Time (s) of fraction `s` of segment `i`.
    pub fn time_of(&self, i: usize, s: f64) -> f64 {
        self.intervals()[..i].iter().sum::<f64>() + s * self.intervals()[i]
    }
}

/// Collects per-joint states into an [`ArmState`].
fn gather<S>(states: impl ExactSizeIterator<Item = JointState<S>>) -> ArmState<S> {
    let n = states.len();
    let mut out = ArmState {
        q: SmallVec::with_capacity(n),
        qd: SmallVec::with_capacity(n),
        qdd: SmallVec::with_capacity(n),
    };
    for st in states {
        out.q.push(st.q);
        out.qd.push(st.v);
        out.qdd.push(st.a);
    }
    out
}

impl crate::verify::SegmentStates for Splines<f64> {
    fn state_at(&self, i: usize, s: f64) -> ArmState<f64> {
        self.state(i, s)
    }
}

impl TryFrom<&Splines<f64>> for Trajectory {
    type Error = SplineError;

    /// Segment `i` of a joint, `Q(s) = A(1-s)³ + B s³ + (q_{i+1} - B) s + (q_i - A)(1-s)` with
    /// `A = M_i h²/6`, `B = M_{i+1} h²/6` (see [`crate::plan::spline`]), in powers of `s`:
    /// `q_i + (q_{i+1} - q_i - 2A - B) s + 3A s² + (B - A) s³`.
    fn try_from(splines: &Splines<f64>) -> Result<Self, SplineError> {
        let n = splines.num_joints();
        let h = splines.intervals().to_vec();
        let mut poly = Vec::with_capacity(h.len() * n);
        for (i, &hi) in h.iter().enumerate() {
            for j in 0..n {
                let spline = splines.joint(j);
                let (q, m) = (spline.knot_positions(), spline.knot_accelerations());
                let a = m[i] * hi * hi / 6.0;
                let b = m[i + 1] * hi * hi / 6.0;
                // The virtual knots are defined so that the ends are at rest: q_1 - q_0 = B on
                // the first segment, q_{n-1} - q_{n-2} = -A on the last. Their velocities are
                // written as the zeros they are, not as the rounding of those differences.
                let c1 = if i == 0 {
                    0.0
                } else if i + 1 == h.len() {
                    -3.0 * a
                } else {
                    q[i + 1] - q[i] - 2.0 * a - b
                };
                poly.push(Polynomial([q[i], c1, 3.0 * a, b - a, 0.0, 0.0]));
            }
        }
        let kinds = vec![Interpolation::Spline; h.len()];
        Trajectory::new(n, h, poly, kinds, Origin::Planned).map_err(|_| SplineError::NotFinite)
    }
}
