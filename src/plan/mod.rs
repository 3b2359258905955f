//! Planning: the Lin-Chang-Luh spline, the timing problem, the SQP that solves it and the
//! independent re-check of the result.
//!
//! Data flow: [`Problem`] (built once from the scenario: limits as planned) -> [`Splines`]
//! (splines from intervals) -> [`TimingProblem`] (constraints and their exact Jacobian) ->
//! [`sqp::solve`] (generic SQP; subproblems by [`activeset`], [`qp`] or Clarabel) -> [`plan`] (starts,
//! torque refinement) -> [`verify()`] (exact maxima, dense torque, violations).

pub mod activeset;
pub mod banded;
pub mod interior;
pub mod planner;
pub mod qp;
mod restoration;
pub mod settings;
pub mod sparse;
pub mod spline;
pub mod splines;
pub mod sqp;
pub mod timing;

pub use crate::problem::Problem;
pub use crate::trajectory::{ArmState, Trajectory};
pub use crate::verify::{self, Bounded, Peak, Verification, Violation, verify};
pub use planner::{Plan, PlanError, PlanStatus, Planning, StartReport, plan, plan_from};
pub use spline::{JointSpline, JointState, SplineError};
pub use splines::Splines;
pub use timing::{Row, RowKind, Sample, TimingProblem, TrackedPeak};
