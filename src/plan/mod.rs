//! Planning: the Lin-Chang-Luh spline, the timing problem, the SQP that solves it and the
//! independent re-check of the result.
//!
//! Data flow: [`Problem`] (built once from the scenario: limits as planned) -> [`Trajectory`]
//! (splines from intervals) -> [`TimingProblem`] (constraints and their exact Jacobian) ->
//! [`sqp::solve`] (generic SQP on Clarabel) -> [`plan`] (starts, torque refinement) ->
//! [`verify()`] (exact maxima, dense torque, violations).

pub mod planner;
pub mod problem;
pub mod settings;
pub mod spline;
pub mod sqp;
pub mod timing;
pub mod trajectory;
pub mod verify;

pub use planner::{Plan, PlanError, PlanStatus, StartReport, plan, plan_from};
pub use problem::Problem;
pub use spline::{JointSpline, JointState, SplineError};
pub use timing::{Row, RowKind, Sample, TimingProblem, TrackedPeak};
pub use trajectory::{ArmState, Trajectory};
pub use verify::{Bounded, Peak, Verification, Violation, verify};
