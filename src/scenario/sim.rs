//! `[sim]`: the closed loop's settings (defaults and ranges in
//! [`SimSettings`](crate::simulate::settings::SimSettings)).

use serde::Deserialize;

use crate::bounds;
use crate::format;
use crate::model::Arm;
use crate::scenario::{PlanSettings, ScenarioError};
use crate::simulate::settings::SimSettings;

use super::load::{PerJoint, Validator};
use super::locate::Step;

#[derive(Default, Deserialize)]
#[serde(deny_unknown_fields, expecting = "a table of simulation settings")]
pub(super) struct RawSim {
    pub(super) enabled: Option<bool>,
    pub(super) control_rate: Option<f64>,
    pub(super) substeps: Option<usize>,
    pub(super) natural_frequency: Option<f64>,
    pub(super) damping_ratio: Option<f64>,
    pub(super) settle_time: Option<f64>,
    pub(super) mass_scale: Option<PerJoint>,
    pub(super) inertia_scale: Option<PerJoint>,
    pub(super) payload: Option<f64>,
    pub(super) viscous_friction: Option<PerJoint>,
    pub(super) coulomb_friction: Option<PerJoint>,
    pub(super) position_noise: Option<f64>,
    pub(super) velocity_noise: Option<f64>,
    pub(super) initial_offset: Option<PerJoint>,
    pub(super) seed: Option<u64>,
    pub(super) delay: Option<usize>,
    pub(super) urdf_dynamics: Option<bool>,
}

/// `[sim]` as the plant runs it, as the file gives it, and what the loader found of it.
pub(super) struct Simulation {
    /// The plant's settings (the URDF's joint dynamics added).
    pub(super) sim: SimSettings,
    /// As the file gives them: what a Monte Carlo sample varies.
    pub(super) file_sim: SimSettings,
    /// Per joint, the URDF's damping and friction added to the plant's (empty if none).
    pub(super) added_friction: Vec<[f64; 2]>,
    /// Why the run cannot be afforded, where that is known at load.
    pub(super) refused: Option<ScenarioError>,
}

impl Validator<'_> {
    pub(super) fn sim(
        &self,
        raw: &RawSim,
        n: usize,
        unit: f64,
    ) -> Result<SimSettings, ScenarioError> {
        use Step::Key;
        let d = SimSettings::new(n);
        let at = |f| [Key("sim"), Key(f)];
        Ok(SimSettings {
            enabled: raw.enabled.unwrap_or(d.enabled),
            control_rate: raw.control_rate.unwrap_or(d.control_rate),
            substeps: raw.substeps.unwrap_or(d.substeps),
            natural_frequency: raw.natural_frequency.unwrap_or(d.natural_frequency),
            damping_ratio: raw.damping_ratio.unwrap_or(d.damping_ratio),
            settle_time: raw.settle_time.unwrap_or(d.settle_time),
            mass_scale: self.per_joint(&at("mass_scale"), &raw.mass_scale, n, 1.0, 1.0)?,
            inertia_scale: self.per_joint(&at("inertia_scale"), &raw.inertia_scale, n, 1.0, 1.0)?,
            payload: raw.payload.unwrap_or(d.payload),
            viscous_friction: self.per_joint(
                &at("viscous_friction"),
                &raw.viscous_friction,
                n,
                0.0,
                1.0,
            )?,
            coulomb_friction: self.per_joint(
                &at("coulomb_friction"),
                &raw.coulomb_friction,
                n,
                0.0,
                1.0,
            )?,
            position_noise: raw.position_noise.unwrap_or(0.0) * unit,
            velocity_noise: raw.velocity_noise.unwrap_or(0.0) * unit,
            initial_offset: self.per_joint(
                &at("initial_offset"),
                &raw.initial_offset,
                n,
                0.0,
                unit,
            )?,
            seed: raw.seed.unwrap_or(d.seed),
            delay: raw.delay.unwrap_or(d.delay),
        })
    }

    /// `[sim]` validated, with the URDF's joint `<dynamics>` added to the plant's friction
    /// (unless `urdf_dynamics = false`, said in `notes`), and why its run cannot be afforded
    /// where that is known already.
    pub(super) fn simulation(
        &self,
        raw: &RawSim,
        arm: &Arm,
        urdf_dynamics: &[[f64; 2]],
        plan: &PlanSettings,
        (angle, unit): (&'static str, f64),
        notes: &mut Vec<String>,
    ) -> Result<Simulation, ScenarioError> {
        use Step::Key;
        if arm.planar.is_some() && raw.urdf_dynamics.is_some() {
            return Err(self.error(
                &[Key("sim"), Key("urdf_dynamics")],
                "`urdf_dynamics` is for an arm from a URDF; this arm is given by `links` (its friction is [sim]'s viscous_friction and coulomb_friction)".into(),
            ));
        }
        let mut sim = self.sim(raw, arm.num_joints(), unit)?;
        sim.validate((angle, unit))
            .map_err(|e| self.field_error("sim", e))?;
        // What a Monte Carlo sample varies is `[sim]` as the file gives it.
        let file_sim = sim.clone();
        let mut added_friction = Vec::new();
        // The URDF's joint damping and friction act in the plant, on top of [sim]'s.
        let applied: Vec<String> = arm
            .joints
            .iter()
            .zip(urdf_dynamics)
            .filter(|(_, d)| d[0] != 0.0 || d[1] != 0.0)
            .map(|(j, [damping, friction])| {
                let (rate, force) = if j.kind == crate::model::JointKind::Prismatic {
                    ("N s/m", "N")
                } else {
                    ("N m s/rad", "N m")
                };
                let mut parts = Vec::new();
                if *damping != 0.0 {
                    parts.push(format!("damping {} {rate}", format::num(*damping)));
                }
                if *friction != 0.0 {
                    parts.push(format!("friction {} {force}", format::num(*friction)));
                }
                format!("{} {}", j.name, parts.join(", "))
            })
            .collect();
        if !applied.is_empty() {
            if raw.urdf_dynamics.unwrap_or(true) {
                for (j, [damping, friction]) in urdf_dynamics.iter().enumerate() {
                    sim.viscous_friction[j] += damping;
                    sim.coulomb_friction[j] += friction;
                }
                added_friction = urdf_dynamics.to_vec();
                notes.push(format!(
                    "the URDF's joint <dynamics> act in the plant (on top of [sim]'s friction; the controller and planner do not model them, a mismatch; [sim] urdf_dynamics = false leaves them out): {}",
                    applied.join("; ")
                ));
            } else {
                notes.push(format!(
                    "the URDF's joint <dynamics> are left out ([sim] urdf_dynamics = false): {}",
                    applied.join("; ")
                ));
            }
        }
        // A run that cannot be afforded is refused where its length is known already, by what
        // simulates (`plan` does not).
        let mut simulation_refused = None;
        if sim.enabled {
            let settle_steps = sim.settle_time * sim.control_rate;
            if settle_steps > bounds::MAX_CONTROL_STEPS as f64 {
                simulation_refused = Some(self.error(
                    &[Key("sim"), Key("settle_time")],
                    format!(
                        "{} s at {} Hz is more than the {} control steps a run may take",
                        format::num(sim.settle_time),
                        format::num(sim.control_rate),
                        bounds::MAX_CONTROL_STEPS
                    ),
                ));
            } else if let Some(h) = &plan.intervals {
                let total: f64 = h.iter().sum();
                if let Err(why) = crate::simulate::control_steps(&sim, total) {
                    simulation_refused = Some(self.error(&[Key("sim"), Key("control_rate")], why));
                }
            }
        }
        Ok(Simulation {
            sim,
            file_sim,
            added_friction,
            refused: simulation_refused,
        })
    }
}
