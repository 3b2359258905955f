//! Simulation in the loop: a Rapier plant driven through the plan by a computed-torque
//! controller.

pub mod plant;

pub use plant::Plant;
