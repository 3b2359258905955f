//! Settings of the simulation (`[sim]`), in SI units, with their defaults and validation.
//!
//! Every realism knob is off by default: the plant is then the scenario's arm exactly.
//! Defaults are in one place, [`SimSettings::new`]; ranges in [`SimSettings::validate`].

use crate::bounds;
use crate::settings::{FieldError, in_range};

/// The simulation of one scenario.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SimSettings {
    /// Whether to simulate at all (default true).
    pub enabled: bool,
    /// Control rate (Hz), zero-order hold between updates (default 1000).
    pub control_rate: f64,
    /// Rapier substeps per control step of the coarsest of the three runs (the others take 2x
    /// and 3x; the two finer are extrapolated, all three estimate the integration error;
    /// default [`DEFAULT_SUBSTEPS`]).
    pub substeps: usize,
    /// Natural frequency of the error dynamics (rad/s): Kp = ω², Kd = 2ζω (default 40).
    pub natural_frequency: f64,
    /// Damping ratio of the error dynamics (default 1).
    pub damping_ratio: f64,
    /// Time simulated after the plan ends, holding its last point (s, default 0.5).
    pub settle_time: f64,
    /// Plant/model mismatch: the plant's link masses are the model's times these (default 1).
    pub mass_scale: Vec<f64>,
    /// Plant/model mismatch: the plant's link inertias about their centres of mass are the
    /// model's times these (default 1).
    pub inertia_scale: Vec<f64>,
    /// A point mass (kg) at the tip of the plant's last link, unknown to the controller
    /// (default 0).
    pub payload: f64,
    /// Viscous joint friction in the plant (N m s/rad, default 0).
    pub viscous_friction: Vec<f64>,
    /// Coulomb joint friction in the plant (N m, default 0).
    pub coulomb_friction: Vec<f64>,
    /// Standard deviation of the joint-angle measurement noise (rad, default 0).
    pub position_noise: f64,
    /// Standard deviation of the joint-velocity measurement noise (rad/s, default 0).
    pub velocity_noise: f64,
    /// Offset of the plant's initial joint angles from the plan's (rad, default 0).
    pub initial_offset: Vec<f64>,
    /// Seed of the noise (default 0).
    pub seed: u64,
    /// Sensor-to-actuator latency (control steps, default 0): the torque applied over step k
    /// is the one computed from the measurement of step k - delay (before the first command
    /// arrives, the drives apply the one of step 0, as a controller holding the start does).
    pub delay: usize,
}

/// Rapier substeps per control step of the coarsest run by default (the others take 2 and 3,
/// down to 0.33 ms at 1 kHz). Rapier's multibody integrator is first order; the two finer runs
/// are extrapolated, which puts the reported tracking error within 1 % of the
/// substep-converged one on the shipped scenarios (README, "Simulation accuracy").
pub const DEFAULT_SUBSTEPS: usize = 1;

impl SimSettings {
    /// Defaults for an arm of `n` joints.
    pub fn new(n: usize) -> Self {
        Self {
            enabled: true,
            control_rate: 1000.0,
            substeps: DEFAULT_SUBSTEPS,
            natural_frequency: 40.0,
            damping_ratio: 1.0,
            settle_time: 0.5,
            mass_scale: vec![1.0; n],
            inertia_scale: vec![1.0; n],
            payload: 0.0,
            viscous_friction: vec![0.0; n],
            coulomb_friction: vec![0.0; n],
            position_noise: 0.0,
            velocity_noise: 0.0,
            initial_offset: vec![0.0; n],
            seed: 0,
            delay: 0,
        }
    }

    /// Checks every field against its range ([`crate::bounds`]). Angles are shown in the
    /// file's unit: `angle` is its name and how many radians one of it is.
    pub fn validate(&self, angle: (&str, f64)) -> Result<(), FieldError> {
        let [lo, hi] = bounds::CONTROL_RATE;
        in_range("control_rate", self.control_rate, lo, hi, "Hz")?;
        if !(1..=bounds::MAX_SUBSTEPS).contains(&self.substeps) {
            return Err(FieldError::new(
                "substeps",
                format!(
                    "expected a whole number from 1 to {}, got {}",
                    bounds::MAX_SUBSTEPS,
                    self.substeps
                ),
            ));
        }
        let omega_max = bounds::MAX_OMEGA_DT * self.control_rate;
        in_range(
            "natural_frequency",
            self.natural_frequency,
            1e-6,
            omega_max,
            "rad/s",
        )
        .map_err(|mut e| {
            e.message.push_str(&format!(
                " (at most {} x the control rate: the sampled loop must stay far from instability)",
                bounds::MAX_OMEGA_DT
            ));
            e
        })?;
        in_range(
            "damping_ratio",
            self.damping_ratio,
            1e-6,
            bounds::MAX_DAMPING_RATIO,
            "",
        )?;
        in_range(
            "settle_time",
            self.settle_time,
            0.0,
            bounds::MAX_SETTLE_TIME,
            "s",
        )?;
        per_joint("mass_scale", &self.mass_scale, 1e-6, bounds::MAX_SCALE, "")?;
        per_joint(
            "inertia_scale",
            &self.inertia_scale,
            0.0,
            bounds::MAX_SCALE,
            "",
        )?;
        in_range("payload", self.payload, 0.0, bounds::MAX_MASS, "kg")?;
        per_joint(
            "viscous_friction",
            &self.viscous_friction,
            0.0,
            bounds::MAX_FRICTION,
            "N m s/rad",
        )?;
        per_joint(
            "coulomb_friction",
            &self.coulomb_friction,
            0.0,
            bounds::MAX_FRICTION,
            "N m",
        )?;
        if self.delay > bounds::MAX_DELAY {
            return Err(FieldError::new(
                "delay",
                format!(
                    "expected a whole number of control steps from 0 to {}, got {}",
                    bounds::MAX_DELAY,
                    self.delay
                ),
            ));
        }
        let (unit, scale) = angle;
        let [q_noise, v_noise] = bounds::MAX_NOISE;
        in_range(
            "position_noise",
            self.position_noise / scale,
            0.0,
            q_noise / scale,
            unit,
        )?;
        in_range(
            "velocity_noise",
            self.velocity_noise / scale,
            0.0,
            v_noise / scale,
            &format!("{unit}/s"),
        )?;
        let offsets: Vec<f64> = self.initial_offset.iter().map(|v| v / scale).collect();
        let max = bounds::MAX_ANGLE / scale;
        per_joint("initial_offset", &offsets, -max, max, unit)?;
        Ok(())
    }
}

/// Every entry of a per-joint field in `[lo, hi]`.
fn per_joint(
    field: &'static str,
    values: &[f64],
    lo: f64,
    hi: f64,
    unit: &str,
) -> Result<(), FieldError> {
    for (j, &v) in values.iter().enumerate() {
        in_range(field, v, lo, hi, unit).map_err(|mut e| {
            e.message = format!("joint {}: {}", j + 1, e.message);
            e.at(j)
        })?;
    }
    Ok(())
}
