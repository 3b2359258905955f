//! Simulation in the loop: a Rapier plant driven through the plan by a computed-torque
//! controller at a realistic control rate, with optional model mismatch, friction and noise.

pub mod controller;
pub mod plant;
pub mod settings;
pub mod simulation;

pub use controller::ComputedTorque;
pub use plant::Plant;
pub use settings::SimSettings;
pub use simulation::{
    Observer, SimRecord, SimReport, SimSummary, Simulating, control_steps, plant_arm, plant_work,
    simulate, simulate_observed, simulate_on, threads,
};
