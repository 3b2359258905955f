//! `[limits]`: velocity, acceleration, jerk, torque (one number or one per joint) and
//! position limits (pairs), defaulting to the URDF's.

use serde::Deserialize;

use crate::bounds;
use crate::format;
use crate::limits::{Limits, Quantity};
use crate::model::Arm;
use crate::model::urdf::UrdfLimits;
use crate::scenario::ScenarioError;

use super::load::{PerJoint, Validator};
use super::locate::Step;

/// Per joint, its position limits [lower, upper] (SI), if any.
pub(super) type PositionLimits = Vec<Option<[f64; 2]>>;

#[derive(Default, Deserialize)]
#[serde(deny_unknown_fields, expecting = "a table of limits")]
pub(super) struct RawLimits {
    pub(super) velocity: Option<PerJoint>,
    pub(super) acceleration: Option<PerJoint>,
    pub(super) jerk: Option<PerJoint>,
    pub(super) torque: Option<PerJoint>,
    pub(super) position: Option<RawPosition>,
}

/// Position limits: one `[lower, upper]` for every joint, or one per joint.
#[derive(Deserialize)]
#[serde(
    untagged,
    expecting = "a pair [lower, upper] for every joint, or a list of one pair per joint"
)]
pub(super) enum RawPosition {
    All([f64; 2]),
    Each(Vec<[f64; 2]>),
}

impl Validator<'_> {
    /// Position limits per joint (SI): the scenario's, else the URDF's; each `lower < upper`,
    /// finite, within [`bounds::MAX_ANGLE`].
    pub(super) fn position_limits(
        &self,
        raw: &Option<RawPosition>,
        arm: &Arm,
        urdf_limits: &[UrdfLimits],
        unit: f64,
        angle: &str,
    ) -> Result<Vec<Option<[f64; 2]>>, ScenarioError> {
        use Step::{Index, Key};
        let n = arm.num_joints();
        let Some(raw) = raw else {
            let from_urdf: Vec<Option<[f64; 2]>> = urdf_limits.iter().map(|l| l.position).collect();
            return Ok(if from_urdf.iter().any(Option::is_some) {
                from_urdf
            } else {
                Vec::new()
            });
        };
        let at = [Key("limits"), Key("position")];
        let pairs = match raw {
            RawPosition::All(p) => vec![*p; n],
            RawPosition::Each(v) if v.len() == n => v.clone(),
            RawPosition::Each(v) => {
                return Err(self.error(
                    &at,
                    format!(
                        "{} pairs given for {n} joints; give one [lower, upper] per joint or a single pair",
                        v.len()
                    ),
                ));
            }
        };
        let max = bounds::MAX_ANGLE;
        pairs
            .iter()
            .enumerate()
            .map(|(j, &[lo, hi])| {
                let scale = if arm.joints[j].kind == crate::model::JointKind::Prismatic { 1.0 } else { unit };
                let (lo, hi) = (lo * scale, hi * scale);
                if lo.is_finite() && hi.is_finite() && lo < hi && lo.abs() <= max && hi.abs() <= max {
                    Ok(Some([lo, hi]))
                } else {
                    let mut at = at.to_vec();
                    if matches!(raw, RawPosition::Each(_)) {
                        at.push(Index(j));
                    }
                    Err(self.error(
                        &at,
                        format!(
                            "joint {} ({}) position limits must be finite with lower < upper, each of at most {} {angle} in size, got [{}, {}]",
                            j + 1,
                            arm.joints[j].name,
                            format::num(max / scale),
                            format::num(lo / scale),
                            format::num(hi / scale)
                        ),
                    ))
                }
            })
            .collect()
    }

    /// One quantity's limits: a number or one per joint, each in [`bounds::LIMIT_RANGE`] (SI).
    pub(super) fn limit(
        &self,
        quantity: Quantity,
        value: &Option<PerJoint>,
        n: usize,
        unit: f64,
        angle: &str,
    ) -> Result<Option<Vec<f64>>, ScenarioError> {
        use Step::{Index, Key};
        if value.is_none() {
            return Ok(None);
        }
        let name = quantity.name();
        let at = [Key("limits"), Key(name)];
        let values = self.per_joint(&at, value, n, 0.0, 1.0)?;
        let (scale, unit_name) = match quantity {
            Quantity::Velocity => (unit, format!("{angle}/s")),
            Quantity::Acceleration => (unit, format!("{angle}/s^2")),
            Quantity::Jerk => (unit, format!("{angle}/s^3")),
            Quantity::Torque => (1.0, "N m".to_string()),
        };
        let [lo, hi] = bounds::LIMIT_RANGE;
        let (lo, hi) = (lo / scale, hi / scale);
        if let Some(j) = values
            .iter()
            .position(|v| !(v.is_finite() && (lo..=hi).contains(v)))
        {
            let mut at = at.to_vec();
            if matches!(value, Some(PerJoint::Each(_))) {
                at.push(Index(j));
            }
            return Err(self.error(
                &at,
                format!(
                    "joint {} limit must be > 0 {unit_name} and finite (from {} to {} {unit_name}), got {}",
                    j + 1,
                    format::num(lo),
                    format::num(hi),
                    format::num(values[j])
                ),
            ));
        }
        Ok(Some(values.iter().map(|v| v * scale).collect()))
    }

    /// `[limits]` in SI: the scenario's, else the URDF's velocity and effort where it gives
    /// one for every joint; position limits, which every via point must be within.
    pub(super) fn limits(
        &self,
        raw: &RawLimits,
        arm: &Arm,
        urdf_limits: &[UrdfLimits],
        points: &[Vec<f64>],
        unit: f64,
        angle: &str,
    ) -> Result<(Limits, PositionLimits), ScenarioError> {
        use Step::{Index, Key};
        let n = arm.num_joints();
        let mut limits = Limits::default();
        for quantity in Quantity::ALL {
            let raw_value = match quantity {
                Quantity::Velocity => &raw.velocity,
                Quantity::Acceleration => &raw.acceleration,
                Quantity::Jerk => &raw.jerk,
                Quantity::Torque => &raw.torque,
            };
            limits[quantity] = self.limit(quantity, raw_value, n, unit, angle)?;
            // The URDF's velocity and effort limits apply where the scenario sets none, if
            // the URDF gives one for every joint.
            let from_urdf: Option<Vec<f64>> = match quantity {
                Quantity::Velocity => urdf_limits.iter().map(|l| l.velocity).collect(),
                Quantity::Torque => urdf_limits.iter().map(|l| l.effort).collect(),
                _ => None,
            };
            if limits[quantity].is_none() && !urdf_limits.is_empty() {
                limits[quantity] = from_urdf;
            }
        }
        let position_limits = self.position_limits(&raw.position, arm, urdf_limits, unit, angle)?;
        if let Some((k, j, [lo, hi])) = position_limits.iter().enumerate().find_map(|(j, l)| {
            let [lo, hi] = (*l)?;
            let k = points
                .iter()
                .position(|p: &Vec<f64>| !(lo..=hi).contains(&p[j]))?;
            Some((k, j, [lo, hi]))
        }) {
            let scale = if arm.joints[j].kind == crate::model::JointKind::Prismatic {
                1.0
            } else {
                unit
            };
            return Err(self.error(
                &[Key("path"), Key("points"), Index(k), Index(j)],
                format!(
                    "point {} puts joint {} ({}) at {}, outside its position limits [{}, {}]: no timing can reach it",
                    k + 1,
                    j + 1,
                    arm.joints[j].name,
                    format::num(points[k][j] / scale),
                    format::num(lo / scale),
                    format::num(hi / scale)
                ),
            ));
        }
        Ok((limits, position_limits))
    }
}
