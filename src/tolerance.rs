//! Named tolerances, with their units, used by the planner, the verifier and the tests.
//!
//! Every comparison of computed values in armcheck goes through one of these constants: none of
//! them is `f64::EPSILON`, and no assert in the tests uses a bare literal.

/// Relative amount by which a quantity may exceed its limit before it counts as a violation
/// (dimensionless: `value <= limit * (1 + LIMIT_REL_TOL)`).
pub const LIMIT_REL_TOL: f64 = 1e-6;

/// Relative feasibility the planner aims for on every constraint of its own plans
/// (dimensionless), well inside [`LIMIT_REL_TOL`] so that an independent re-check passes.
/// (1e-9 was measured: faster on most long paths, but one generated 3R path of 100 points no
/// longer converged within the time limit; `docs/design-planning-at-scale.md`.)
pub const PLAN_FEASIBILITY_TOL: f64 = 1e-10;

/// First-order optimality (KKT stationarity) residual the planner requires before it reports
/// `converged`: infinity norm of the Lagrangian's gradient, relative to the objective's
/// gradient (dimensionless).
pub const KKT_TOL: f64 = 1e-9;

/// Most evenly spaced points per segment at which the verifier samples the joint torques
/// before refining each local maximum (a segment that moves less gets fewer, see
/// [`TORQUE_SAMPLE_ANGLE`]).
pub const DENSE_SAMPLES_PER_SEGMENT: usize = 1000;

/// Width, as a fraction of a segment, to which the verifier refines a local torque maximum by
/// golden-section search (dimensionless).
pub const MAXIMISER_TOL: f64 = 1e-10;

/// A constraint counts as active (marked `*` in reports) when its peak is within this relative
/// distance of its limit (dimensionless).
pub const ACTIVE_REL_TOL: f64 = 1e-6;

/// Torque headroom kept when a start is slowed down to feasibility (fraction of the limit); the
/// start's torque is checked on a grid of [`START_SAMPLES_PER_SEGMENT`] points per segment.
pub const START_TORQUE_MARGIN: f64 = 0.02;

/// Torque grid per segment used to scale a start to feasibility.
pub const START_SAMPLES_PER_SEGMENT: usize = 64;

/// A derivative of an interpolated trajectory counts as jumping at a knot when its left and
/// right limits differ by more than this fraction of the larger (dimensionless). Only where
/// the interpolation is not continuous by construction (a linear segment's velocity, a cubic
/// Hermite's acceleration, the start from rest); elsewhere rounding is not a jump.
pub const CONTINUITY_REL_TOL: f64 = 1e-9;

/// Spacing of the verifier's torque samples in joint motion (rad, or m for a slide): a segment
/// gets one sample per this much motion of its most-moving joint (see
/// `verify::torque_samples`), so a planned segment moving a joint a radian the full
/// [`DENSE_SAMPLES_PER_SEGMENT`].
pub const TORQUE_SAMPLE_ANGLE: f64 = 1e-3;

/// Fewest torque sample intervals on a segment, however short.
pub const MIN_TORQUE_SAMPLES: usize = 4;

/// A sampled local torque maximum is refined when it is within this fraction of the joint's
/// largest sample or of its limit, whichever is lower (dimensionless): refining a lower one
/// cannot change the reported maximum or a verdict, since a refinement gains far less than
/// this between samples.
pub const REFINE_FRACTION: f64 = 0.1;
