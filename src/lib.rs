//! armcheck plans minimum-time motions of robot arms (planar chains typed into a scenario, or
//! spatial serial chains from URDF), or takes a trajectory made elsewhere, and proves it before
//! any hardware moves.
//!
//! The data flow: [`scenario`] (the file, validated against [`bounds`], by
//! [`scenario::load`](mod@scenario::load)) -> [`model`] (the arm's dynamics) -> a
//! [`trajectory::Trajectory`] from one of two sources: [`plan`] (the [`problem::Problem`],
//! splines, SQP) or a file ([`trajectory::file`], interpolated as ros2_control does) ->
//! [`verify`] (exact kinematic maxima, dense torque, violations) -> [`simulate`] (Rapier plant
//! under computed-torque control, each run made at three substep counts and extrapolated) ->
//! [`record`] (MCAP, Rerun, SVG) -> [`check`] (typed checks, verdict); [`run`] chains them for
//! one scenario (the MCAP recording streams from the simulation through a
//! [`simulate::Observer`]), [`batch`] runs many and [`report`] renders the results for people
//! and CI. Below the loader no stage knows a scenario file exists: the planner and the closed
//! loop take what they need through [`plan::Planning`] and [`simulate::Simulating`]
//! (`tests/layout.rs` holds the import graph to that). The core numerics are generic over
//! [`scalar::Real`] so that the planner's derivatives are exact. Tolerances live in
//! [`tolerance`], accepted ranges in [`bounds`], the per-quantity shape in [`limits`], the one
//! number formatter in [`format`](mod@format); [`output`] writes files atomically.

pub mod batch;
pub mod bounds;
pub mod certify;
pub mod check;
pub mod format;
pub mod junit;
pub mod limits;
pub mod model;
pub mod montecarlo;
pub mod output;
pub mod partition;
pub mod plan;
pub mod problem;
pub mod record;
pub mod report;
pub mod run;
pub mod scalar;
pub mod scenario;
pub mod settings;
pub mod simulate;
pub mod tolerance;
pub mod trajectory;
pub mod verify;
