//! armcheck plans minimum-time motions of planar robot arms and proves them before any hardware
//! moves.
//!
//! The data flow: [`scenario`] (the file) -> [`model`] (the arm's dynamics) -> [`plan`]
//! (splines, SQP, independent re-check) -> [`simulate`] (Rapier plant under computed-torque
//! control) -> [`record`] (MCAP, Rerun, SVG) -> [`check`] (verdicts); [`run`] chains them for
//! one scenario (the MCAP recording streams from the simulation through a
//! [`simulate::Observer`]) and [`report`] renders the results for people and CI.
//! The core numerics are generic over [`scalar::Real`] so that the planner's derivatives are
//! exact. Tolerances live in [`tolerance`]; [`output`] writes files atomically.

pub mod check;
pub mod model;
pub mod output;
pub mod plan;
pub mod record;
pub mod report;
pub mod run;
pub mod scalar;
pub mod scenario;
pub mod simulate;
pub mod tolerance;
