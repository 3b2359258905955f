//! The planning problem: what the planner, the verifier and every report work on, built once
//! from a scenario (`Scenario::problem`); it knows nothing of scenario files.
//!
//! It holds the arm, the via points, the limits *as planned* (the torque limits less the
//! scenario's headroom) beside the user's own, and the smallest interval. A [`Plan`](crate::plan::Plan)
//! carries the problem it solves, so a report never has to guess which limits a plan was
//! made and checked against.

use crate::limits::{Limits, Quantity};
use crate::model::Arm;

/// One minimum-time planning problem (SI units).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Problem {
    /// The arm (the scenario's model).
    pub arm: Arm,
    /// Joint-space via points (rad).
    pub points: Vec<Vec<f64>>,
    /// The limits planned and verified against: the user's, with the torque limits reduced by
    /// the headroom.
    pub limits: Limits,
    /// The limits as the user gave them (the actuators saturate at these torques).
    pub user_limits: Limits,
    /// Fraction of every torque limit kept for the feedback.
    pub torque_headroom: f64,
    /// Smallest interval between knots (s).
    pub min_interval: f64,
    /// Per joint, its position limits [lower, upper] (rad or m), if any; empty when no joint
    /// has one.
    pub position: Vec<Option<[f64; 2]>>,
}

impl Problem {
    /// The problem of an arm through `points` under the user's `limits`, with a fraction
    /// `torque_headroom` of every torque limit kept for the feedback (the scenario's
    /// `Scenario::problem` builds it).
    pub fn new(
        arm: Arm,
        points: Vec<Vec<f64>>,
        user_limits: Limits,
        position: Vec<Option<[f64; 2]>>,
        torque_headroom: f64,
        min_interval: f64,
    ) -> Self {
        let keep = 1.0 - torque_headroom;
        let mut limits = user_limits.clone();
        if let Some(t) = &mut limits.torque {
            t.iter_mut().for_each(|v| *v *= keep);
        }
        Self {
            arm,
            points,
            limits,
            user_limits,
            torque_headroom,
            min_interval,
            position,
        }
    }

    /// Number of joints.
    pub fn num_joints(&self) -> usize {
        self.arm.num_joints()
    }

    /// Number of knot intervals (via points + 1).
    pub fn num_intervals(&self) -> usize {
        self.points.len() + 1
    }

    /// The planned limit of `quantity` for joint `j` (0-based), if limited.
    pub fn limit(&self, quantity: Quantity, j: usize) -> Option<f64> {
        self.limits[quantity].as_ref().map(|l| l[j])
    }

    /// The user's limit of `quantity` for joint `j`, if it differs from the planned one.
    pub fn user_limit_if_different(&self, quantity: Quantity, j: usize) -> Option<f64> {
        let user = self.user_limits[quantity].as_ref()?[j];
        (Some(user) != self.limit(quantity, j)).then_some(user)
    }
}
