//! The minimum-time timing problem as a nonlinear program over the intervals `h`.
//!
//! ```text
//! minimise  T = Σ h_i   subject to, for every joint j with a limit:
//!   ±v_j(knot k) / V_j - 1 <= 0                     interior knots (ends are at rest)
//!   ±v_j(segment i, s) / V_j - 1 <= 0               s = 1/4, 1/2, 3/4 of every segment
//!   ±v_j(peak of segment i) / V_j - 1 <= 0          tracked peaks: where the acceleration
//!                                                   crosses zero and the samples missed it
//!   ±M_j,k / A_j - 1 <= 0                           interior knots (|a| peaks at knots)
//!   ±(M_j,i+1 - M_j,i) / (h_i J_j) - 1 <= 0         every segment (jerk is constant)
//!   ±τ_j(segment i, fraction s) / TAU_j - 1 <= 0    at the torque sample points
//!   h_i >= h_min
//! ```
//!
//! All constraints are scaled to be dimensionless. Their Jacobian is exact: every row is
//! evaluated on [`Jet`] numbers, four intervals per evaluation (forward-mode differentiation of
//! the spline system and of the inverse dynamics). Velocity rows beyond the fixed samples are
//! added by the planner's refinement rounds only where a converged plan's interior peak broke
//! the limit:
//! first at that fraction, held fixed, and at the moving stationary point (where holding the
//! fraction fixed gives the peak's derivative) only if the peak breaks it again: on a segment
//! cruising at the limit the stationary fraction is rounding noise and the derivative at it
//! meaningless ([`TimingProblem::with_velocity_points`]).
//! The torque sample points are chosen by the planner (a base grid plus refined maximisers);
//! the torque at the very start and end is the gravity torque, independent of `h`, and is not a
//! row (the planner checks it before optimising).

use nalgebra::{DMatrix, DVector};

use crate::model::Arm;
use crate::plan::splines::Splines;
use crate::plan::sqp::{Nlp, SparseRows};
use crate::problem::Problem;
use crate::scalar::{Dual, Jet, Real};
use crate::trajectory::JointValues;

/// What one constraint row bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RowKind {
    /// Velocity at the start of segment `segment` (an interior knot).
    KnotVelocity,
    /// Velocity at the stationary point inside segment `segment`, wherever it moves: for a
    /// peak that broke the limit again after a fixed row was added at it (see
    /// [`TimingProblem::with_velocity_points`]).
    PeakVelocity,
    /// Velocity at a fixed fraction of segment `segment`.
    VelocitySample {
        /// The fraction, in (0, 1).
        s: f64,
    },
    /// Acceleration at the start of segment `segment` (an interior knot).
    KnotAcceleration,
    /// Jerk on segment `segment`.
    Jerk,
    /// Torque at sample point `sample` (index into [`TimingProblem::samples`]).
    Torque {
        /// Sample index.
        sample: usize,
    },
    /// A tracked local torque maximum (index into [`TimingProblem::peaks`]).
    TorquePeak {
        /// Peak index.
        peak: usize,
    },
    /// Position on segment `segment` at fraction `s`, or at the segment's extremum in the
    /// row's direction wherever it moves (`None`). Unlike the other rows its limit is signed
    /// and the row is `(sign * q - limit) / scale <= 0`: `limit` is the upper bound (sign +1)
    /// or minus the lower one (sign -1), `scale` the limits' range.
    Position {
        /// The fraction, in [0, 1], or `None`.
        s: Option<f64>,
        /// upper - lower (rad or m).
        scale: f64,
    },
}

/// One constraint row: `sign * quantity / limit - 1 <= 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row {
    /// What it bounds.
    pub kind: RowKind,
    /// Joint (0-based).
    pub joint: usize,
    /// Segment (0-based).
    pub segment: usize,
    /// +1 or -1.
    pub sign: f64,
    /// The limit (SI).
    pub limit: f64,
}

impl Row {
    /// A key that names the row across timing problems of one path (rows are rebuilt when
    /// refinement adds some): what it bounds, where, and in which direction.
    pub fn key(&self) -> RowKey {
        let (tag, payload) = match self.kind {
            RowKind::KnotVelocity => (0, 0),
            RowKind::PeakVelocity => (1, 0),
            RowKind::VelocitySample { s } => (2, s.to_bits()),
            RowKind::KnotAcceleration => (3, 0),
            RowKind::Jerk => (4, 0),
            RowKind::Torque { sample } => (5, sample as u64),
            RowKind::TorquePeak { peak } => (6, peak as u64),
            RowKind::Position { s, .. } => (7, s.map_or(u64::MAX, f64::to_bits)),
        };
        (self.segment, self.joint, self.sign > 0.0, tag, payload)
    }
}

/// See [`Row::key`]: segment, joint, sign, kind and its parameter.
pub type RowKey = (usize, usize, bool, u8, u64);

/// A torque sample point: segment and fraction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Segment (0-based).
    pub segment: usize,
    /// Fraction of the segment in [0, 1].
    pub s: f64,
}

/// A local maximum of `sign * τ_joint` on a segment, tracked within a bracket of fractions:
/// its row is the torque at the maximiser (located exactly, as a root of dτ/ds, every time the
/// constraints are evaluated), so the row is the smooth peak value and, the torque being
/// stationary there, its derivative is the partial derivative at the maximiser held fixed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackedPeak {
    /// Segment (0-based).
    pub segment: usize,
    /// Joint (0-based).
    pub joint: usize,
    /// +1 for a maximum of τ, -1 for a minimum.
    pub sign: f64,
    /// The bracket of fractions searched.
    pub bracket: [f64; 2],
}

/// Jacobian columns one evaluation carries ([`Jet`] width): the value part, the sines and
/// cosines of the inverse dynamics and the spline's structure are computed once per chunk
/// instead of once per column. Measured on the thesis problems (4, 8 and 11 intervals).
const JACOBIAN_CHUNK: usize = 4;

/// Fractions of every segment at which velocity rows sit (besides the knots); a peak between
/// them that breaks the limit gets a row at its fraction of its own
/// ([`TimingProblem::with_velocity_points`]).
pub const VELOCITY_SAMPLES: [f64; 3] = [0.25, 0.5, 0.75];

/// A velocity row added where a peak broke the limit between the fixed samples.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VelocityPoint {
    /// Segment.
    pub segment: usize,
    /// Joint.
    pub joint: usize,
    /// Sign of the velocity there (the row bounds `sign * v`).
    pub sign: f64,
    /// Fraction of the segment, in (0, 1), or `None`: at the moving stationary point.
    pub s: Option<f64>,
}

/// A position row added where a converged plan's position passed a limit inside a segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionPoint {
    /// Segment.
    pub segment: usize,
    /// Joint.
    pub joint: usize,
    /// +1 for the upper limit, -1 for the lower.
    pub sign: f64,
    /// Fraction of the segment, or `None`: at the moving extremum.
    pub s: Option<f64>,
}

/// The position row of joint `joint` on `segment` in direction `sign` for limits `[lo, hi]`.
fn position_row(
    joint: usize,
    segment: usize,
    sign: f64,
    s: Option<f64>,
    [lo, hi]: [f64; 2],
) -> Row {
    Row {
        kind: RowKind::Position { s, scale: hi - lo },
        joint,
        segment,
        sign,
        limit: if sign > 0.0 { hi } else { -lo },
    }
}

/// The timing NLP of one planning problem with a given set of torque sample points.
#[derive(Clone)]
pub struct TimingProblem<'a> {
    problem: &'a Problem,
    /// Torque sample points.
    pub samples: Vec<Sample>,
    /// Tracked torque maxima.
    pub peaks: Vec<TrackedPeak>,
    /// Constraint rows, torque rows of one sample consecutive.
    pub rows: Vec<Row>,
}

impl<'a> TimingProblem<'a> {
    /// Builds the rows for `problem` with torque sample points `samples` and tracked maxima
    /// `peaks`.
    pub fn new(problem: &'a Problem, samples: Vec<Sample>, peaks: Vec<TrackedPeak>) -> Self {
        let nj = problem.num_joints();
        let ns = problem.num_intervals();
        let lim = &problem.limits;
        let mut rows = Vec::new();
        let mut push = |kind, joint, segment, limit: f64| {
            for sign in [1.0, -1.0] {
                rows.push(Row {
                    kind,
                    joint,
                    segment,
                    sign,
                    limit,
                });
            }
        };
        for j in 0..nj {
            if let Some(v) = &lim.velocity {
                for i in 0..ns {
                    if i > 0 {
                        push(RowKind::KnotVelocity, j, i, v[j]);
                    }
                    // Fixed fractions, not the stationary point: on a segment that cruises at
                    // the limit both knot accelerations are ~0 and the stationary fraction is
                    // rounding noise, which made that row's derivative inconsistent.
                    for s in VELOCITY_SAMPLES {
                        push(RowKind::VelocitySample { s }, j, i, v[j]);
                    }
                }
            }
            if let Some(a) = &lim.acceleration {
                for i in 1..ns {
                    push(RowKind::KnotAcceleration, j, i, a[j]);
                }
            }
            if let Some(jl) = &lim.jerk {
                for i in 0..ns {
                    push(RowKind::Jerk, j, i, jl[j]);
                }
            }
        }
        // The virtual knots' positions move with the intervals (every other knot is a via
        // point, inside its limits by the loader's check).
        for (j, limits) in problem.position.iter().enumerate() {
            let Some(limits) = *limits else { continue };
            for segment in [1, ns - 1] {
                for sign in [1.0, -1.0] {
                    rows.push(position_row(j, segment, sign, Some(0.0), limits));
                }
            }
        }
        if let Some(t) = &lim.torque {
            for (k, sm) in samples.iter().enumerate() {
                for j in 0..nj {
                    for sign in [1.0, -1.0] {
                        // A tracked peak whose bracket holds this sample bounds it already.
                        let covered = peaks.iter().any(|p| {
                            p.segment == sm.segment
                                && p.joint == j
                                && p.sign == sign
                                && (p.bracket[0]..=p.bracket[1]).contains(&sm.s)
                        });
                        if !covered {
                            let kind = RowKind::Torque { sample: k };
                            rows.push(Row {
                                kind,
                                joint: j,
                                segment: sm.segment,
                                sign,
                                limit: t[j],
                            });
                        }
                    }
                }
            }
            for (k, p) in peaks.iter().enumerate() {
                let kind = RowKind::TorquePeak { peak: k };
                rows.push(Row {
                    kind,
                    joint: p.joint,
                    segment: p.segment,
                    sign: p.sign,
                    limit: t[p.joint],
                });
            }
        }
        Self {
            problem,
            samples,
            peaks,
            rows,
        }
    }

    /// Adds a velocity row at each of `points`: where a converged plan's velocity peaked over
    /// the limit between the fixed samples.
    ///
    /// The first row for a peak sits at the fraction where it was, held fixed, not at the
    /// moving stationary point: on a segment that ends up cruising at the limit (both knot
    /// accelerations rounding noise) the stationary fraction is undefined and the maximum is
    /// not differentiable, and a row that follows it stalls the optimiser a little short of a
    /// KKT point (a 2R 20-point path cycled for 126 iterations that way). Fixed rows alone
    /// converge slowly where the peak is real (each round's new peak lies halfway to the next
    /// row, a quarter of the excess: ten rounds from 1e-3 to 4e-9), so a peak that breaks the
    /// limit again gets a row at its moving stationary point (`s: None`).
    pub fn with_velocity_points(mut self, points: &[VelocityPoint]) -> Self {
        if let Some(v) = &self.problem.limits.velocity {
            for p in points {
                self.rows.push(Row {
                    kind: p
                        .s
                        .map_or(RowKind::PeakVelocity, |s| RowKind::VelocitySample { s }),
                    joint: p.joint,
                    segment: p.segment,
                    sign: p.sign,
                    limit: v[p.joint],
                });
            }
        }
        self
    }

    /// Adds a position row at each of `points` (as [`Self::with_velocity_points`] for
    /// velocity: first at the fraction where the position passed its limit, then at the
    /// moving extremum).
    pub fn with_position_points(mut self, points: &[PositionPoint]) -> Self {
        for p in points {
            if let Some(limits) = self.problem.position.get(p.joint).copied().flatten() {
                self.rows
                    .push(position_row(p.joint, p.segment, p.sign, p.s, limits));
            }
        }
        self
    }

    /// The planning problem.
    pub fn problem(&self) -> &Problem {
        self.problem
    }

    /// Fractions at which the tracked peaks currently are, on the trajectory of intervals `h`.
    pub fn peak_fractions(&self, traj: &Splines<f64>) -> Vec<f64> {
        self.peaks
            .iter()
            .map(|p| locate_torque_max(&self.problem.arm, traj, p))
            .collect()
    }

    /// `row` (one of this problem's) held at fraction `s` of its segment: a row at a fixed place
    /// with the same bound (a new torque sample for a tracked peak). Every row is a true limit
    /// wherever it sits, so the row is valid at any `s` in [0, 1]; the exchange in the planner
    /// holds moving rows this way, where a row that follows its peak is not smooth.
    pub fn held_at(&mut self, row: Row, s: f64) -> Row {
        let kind = match row.kind {
            RowKind::PeakVelocity => RowKind::VelocitySample { s },
            RowKind::TorquePeak { .. } => {
                self.samples.push(Sample {
                    segment: row.segment,
                    s,
                });
                RowKind::Torque {
                    sample: self.samples.len() - 1,
                }
            }
            RowKind::Position { s: None, scale } => RowKind::Position { s: Some(s), scale },
            kind => kind,
        };
        Row { kind, ..row }
    }

    /// Values of `rows` (indices into [`Self::rows`]) on trajectory `traj`, with the tracked
    /// peaks at `peak_at` (from [`Self::peak_fractions`]).
    pub fn evaluate<T: Real>(&self, traj: &Splines<T>, rows: &[usize], peak_at: &[f64]) -> Vec<T> {
        self.evaluate_on(traj, rows, peak_at, false, None)
    }

    /// The fraction at which row `r` sits if it follows a moving point (a tracked torque peak,
    /// a velocity peak, a position extremum), on the whole trajectory `traj`; `None` for a row
    /// at a fixed place. The row is stationary in the fraction there (or at a bracket end), so
    /// its first derivatives hold the fraction fixed and its second derivatives need the
    /// fraction's own (see [`crate::plan::banded`]).
    pub fn moving_fraction(&self, r: usize, traj: &Splines<f64>, peak_at: &[f64]) -> Option<f64> {
        let row = self.rows[r];
        let spline = traj.joint(row.joint);
        match row.kind {
            RowKind::PeakVelocity => Some(spline.velocity_peak_fraction(row.segment)),
            RowKind::TorquePeak { peak } => Some(peak_at[peak]),
            RowKind::Position { s: None, .. } => {
                Some(spline.position_extremum_fraction(row.segment, row.sign))
            }
            _ => None,
        }
    }

    /// As [`Self::evaluate`], on `traj` that is either the whole trajectory or (`local`) the one
    /// segment every row of `rows` is on, as a one-segment trajectory; with `moving`, the rows
    /// that follow a moving point ([`Self::moving_fraction`]) sit at that fraction instead.
    pub fn evaluate_on<T: Real>(
        &self,
        traj: &Splines<T>,
        rows: &[usize],
        peak_at: &[f64],
        local: bool,
        moving: Option<T>,
    ) -> Vec<T> {
        let arm = &self.problem.arm;
        let nj = arm.num_joints();
        let one = T::cst(1.0);
        let mut tau: JointValues<T> = smallvec::smallvec![T::cst(0.0); nj];
        let mut tau_sample = usize::MAX;
        rows.iter()
            .map(|&r| {
                let row = self.rows[r];
                let spline = traj.joint(row.joint);
                let i = if local { 0 } else { row.segment };
                let quantity = match row.kind {
                    RowKind::KnotVelocity => spline.velocity_at(i, 0.0),
                    RowKind::VelocitySample { s } => spline.velocity_at(i, s),
                    RowKind::PeakVelocity => {
                        let s = moving.unwrap_or_else(|| T::cst(spline.velocity_peak_fraction(i)));
                        spline.state(i, s).v
                    }
                    RowKind::KnotAcceleration => spline.knot_accelerations()[i],
                    RowKind::Jerk => spline.fixed_state(i, 0.0).j,
                    RowKind::Torque { sample } => {
                        if sample != tau_sample {
                            let sm = self.samples[sample];
                            let st = traj.fixed_state(i, sm.s);
                            arm.inverse_dynamics(&st.q, &st.qd, &st.qdd, &mut tau);
                            tau_sample = sample;
                        }
                        tau[row.joint]
                    }
                    RowKind::TorquePeak { peak } => {
                        let st = traj.state(i, moving.unwrap_or(T::cst(peak_at[peak])));
                        arm.inverse_dynamics(&st.q, &st.qd, &st.qdd, &mut tau);
                        tau_sample = usize::MAX;
                        tau[row.joint]
                    }
                    RowKind::Position { s, scale } => {
                        let s = match s {
                            Some(s) => T::cst(s),
                            None => moving.unwrap_or_else(|| {
                                T::cst(spline.position_extremum_fraction(i, row.sign))
                            }),
                        };
                        let q = spline.state(i, s).q;
                        return (q.scale(row.sign) - T::cst(row.limit)).divided(scale);
                    }
                };
                quantity.scale(row.sign).divided(row.limit) - one
            })
            .collect()
    }

    /// The trajectory of intervals `h`; `None` where they give none (an interval not positive
    /// and finite, or a spline system that is singular in floating point).
    fn trajectory<T: Real>(&self, h: &[T]) -> Option<Splines<T>> {
        Splines::new(&self.problem.points, h).ok()
    }
}

impl Nlp for TimingProblem<'_> {
    fn num_vars(&self) -> usize {
        self.problem.num_intervals()
    }

    fn lower_bounds(&self) -> Vec<f64> {
        vec![self.problem.min_interval; self.num_vars()]
    }

    fn objective(&self, x: &[f64]) -> f64 {
        x.iter().sum()
    }

    fn gradient(&self, x: &[f64]) -> DVector<f64> {
        DVector::from_element(x.len(), 1.0)
    }

    fn constraints(&self, x: &[f64]) -> Vec<f64> {
        // No trajectory: every constraint is infinitely violated, so the SQP rejects the point.
        let Some(traj) = self.trajectory(x) else {
            return vec![f64::INFINITY; self.rows.len()];
        };
        let all: Vec<usize> = (0..self.rows.len()).collect();
        let peak_at = self.peak_fractions(&traj);
        self.evaluate(&traj, &all, &peak_at)
    }

    fn jacobian(&self, x: &[f64], rows: &[usize]) -> SparseRows {
        let n = x.len();
        // Not differentiable where there is no trajectory: NaN, which the SQP treats as a
        // failed evaluation.
        let failed = || SparseRows::not_finite(rows.len());
        let mut jac = DMatrix::zeros(rows.len(), n);
        let Some(traj) = self.trajectory(x) else {
            return failed();
        };
        let peak_at = self.peak_fractions(&traj);
        // JACOBIAN_CHUNK columns per evaluation.
        for first in (0..n).step_by(JACOBIAN_CHUNK) {
            let h: Vec<Jet<JACOBIAN_CHUNK>> = x
                .iter()
                .enumerate()
                .map(|(col, &v)| Jet::seeded(v, col.wrapping_sub(first)))
                .collect();
            let Some(traj) = self.trajectory(&h) else {
                return failed();
            };
            let values = self.evaluate(&traj, rows, &peak_at);
            for (r, v) in values.iter().enumerate() {
                for (k, &d) in v.d.iter().enumerate().take(n - first) {
                    jac[(r, first + k)] = d;
                }
            }
        }
        // Dense in h (every interval moves every knot acceleration); the subproblem drops the
        // entries at rounding level.
        let mut out = SparseRows::new();
        for row in jac.row_iter() {
            out.push(
                row.iter()
                    .enumerate()
                    .filter(|e| *e.1 != 0.0)
                    .map(|(col, &v)| (col, v)),
            );
        }
        out
    }
}

/// The fraction in `peak.bracket` where `peak.sign * τ_joint` is largest: a root of dτ/ds
/// (derivative by dual numbers) bracketed by the Illinois variant of regula falsi, or the better
/// end of the bracket when dτ/ds does not change sign there.
pub fn locate_torque_max(arm: &Arm, traj: &Splines<f64>, peak: &TrackedPeak) -> f64 {
    let nj = arm.num_joints();
    let mut tau: JointValues<Dual> = smallvec::smallvec![Dual::cst(0.0); nj];
    // (sign τ, sign dτ/ds) at s.
    let mut eval = |s: f64| {
        let st = traj.state_ds(peak.segment, Dual::new(s, 1.0));
        arm.inverse_dynamics(&st.q, &st.qd, &st.qdd, &mut tau);
        let t = tau[peak.joint];
        (peak.sign * t.v, peak.sign * t.d)
    };
    let [mut a, mut b] = peak.bracket;
    let (fa_val, mut ga) = eval(a);
    let (fb_val, mut gb) = eval(b);
    if !(ga > 0.0 && gb < 0.0) {
        // No interior maximum in the bracket: the larger end.
        return if fa_val >= fb_val { a } else { b };
    }
    let mut side = 0;
    let mut previous = f64::NAN;
    for _ in 0..MAX_ROOT_ITERATIONS {
        let s = (a * gb - b * ga) / (gb - ga);
        let (_, gs) = eval(s);
        if gs == 0.0 || (s - previous).abs() <= ROOT_TOL {
            return s;
        }
        previous = s;
        if gs > 0.0 {
            a = s;
            ga = gs;
            if side == 1 {
                gb *= 0.5;
            }
            side = 1;
        } else {
            b = s;
            gb = gs;
            if side == -1 {
                ga *= 0.5;
            }
            side = -1;
        }
        if (b - a) <= ROOT_TOL {
            break;
        }
    }
    (a * gb - b * ga) / (gb - ga)
}

/// Iteration cap of [`locate_torque_max`] (it converges superlinearly, in about 10).
const MAX_ROOT_ITERATIONS: usize = 60;
/// Bracket width (fraction of a segment) at which [`locate_torque_max`] stops.
const ROOT_TOL: f64 = 1e-14;
