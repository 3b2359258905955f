//! Named tolerances, with their units, used by the planner, the verifier and the tests.
//!
//! Every comparison of computed values in armcheck goes through one of these constants: none of
//! them is `f64::EPSILON`, and no assert in the tests uses a bare literal.

/// Relative amount by which a quantity may exceed its limit before it counts as a violation
/// (dimensionless: `value <= limit * (1 + LIMIT_REL_TOL)`).
pub const LIMIT_REL_TOL: f64 = 1e-6;

/// Relative feasibility the planner aims for on every constraint of its own plans
/// (dimensionless), well inside [`LIMIT_REL_TOL`] so that an independent re-check passes.
pub const PLAN_FEASIBILITY_TOL: f64 = 1e-10;

/// First-order optimality (KKT stationarity) residual the planner requires before it reports
/// `converged`: infinity norm of the Lagrangian's gradient, relative to the objective's
/// gradient (dimensionless).
pub const KKT_TOL: f64 = 1e-9;

/// Number of evenly spaced points per segment at which the verifier samples the joint torques
/// before refining each local maximum.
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
