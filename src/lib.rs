//! armcheck plans minimum-time motions of robot arms (planar chains typed into a scenario, or
//! spatial serial chains from URDF) and proves them before any hardware moves.
//!
//! The data flow: [`scenario`] (the file, validated against [`bounds`]) -> [`model`] (the
//! arm's dynamics) -> [`plan`] (the [`plan::Problem`], splines, SQP, independent re-check) ->
//! [`simulate`] (Rapier plant under computed-torque control, each run made at three substep
//! counts and extrapolated) -> [`record`] (MCAP, Rerun, SVG) -> [`check`] (typed checks, verdict); [`run`]
//! chains them for one scenario (the MCAP recording streams from the simulation through a
//! [`simulate::Observer`]), [`batch`] runs many and [`report`] renders the results for people
//! and CI. The core numerics are generic over [`scalar::Real`] so that the planner's
//! derivatives are exact. Tolerances live in [`tolerance`], accepted ranges in [`bounds`],
//! the per-quantity shape in [`limits`], the one number formatter in [`format`](mod@format); [`output`]
//! writes files atomically.

pub mod batch;
pub mod bounds;
pub mod check;
pub mod format;
pub mod limits;
pub mod model;
pub mod output;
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
