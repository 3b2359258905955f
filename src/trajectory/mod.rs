//! Joint trajectories: the piecewise-polynomial [`Trajectory`] that the verifier, the closed
//! loop, the recordings and the checks consume, and its sources other than the planner:
//! waypoints interpolated as ros2_control does ([`interpolation`]), read from files ([`file`](mod@file))
//! and written back ([`export`]).

pub mod export;
pub mod file;
pub mod interpolation;
pub mod piecewise;
pub mod polynomial;

pub use interpolation::{Waypoints, interpolate};
pub use piecewise::{
    ArmState, Interpolation, JointSample, JointValues, Jump, Origin, Trajectory, TrajectoryError,
};
pub use polynomial::Polynomial;
