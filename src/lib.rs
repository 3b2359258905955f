//! armcheck plans minimum-time motions of planar robot arms and proves them before any hardware
//! moves.
//!
//! The data flow is the module order: [`scenario`] (the file) -> [`model`] (the arm's dynamics)
//! -> [`plan`] (splines, SQP, verification) -> [`report`] (what people and CI read).
//! The core numerics are generic over [`scalar::Real`] so that the planner's derivatives are
//! exact. Tolerances live in [`tolerance`].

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
