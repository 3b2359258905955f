//! Settings of the simulation (`[sim]`) and of the checks (`[checks]`), in SI units.
//!
//! Every realism knob is off by default: the plant is then the scenario's arm exactly.
//! Defaults are in one place, [`SimSettings::new`] and [`CheckSettings::default`].

/// The simulation of one scenario.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SimSettings {
    /// Whether to simulate at all (default true).
    pub enabled: bool,
    /// Control rate (Hz), zero-order hold between updates (default 1000).
    pub control_rate: f64,
    /// Rapier substeps per control step (default [`DEFAULT_SUBSTEPS`]).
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
}

/// Rapier substeps per control step by default (0.25 ms at 1 kHz). Rapier's multibody
/// integrator is first order, so the plant's own error halves with every doubling of the
/// substeps; at 4 it is below 7e-5 rad on P1 and P2 (7 % of the default 1e-3 rad tracking
/// bound), measured against the substep-converged run (README, "Simulation accuracy").
pub const DEFAULT_SUBSTEPS: usize = 4;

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
        }
    }
}

/// What a run must satisfy.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CheckSettings {
    /// Bound on the max |tracking error| of every joint over the plan (rad, default 1e-3).
    pub max_tracking_error: f64,
    /// Bound on the RMS tracking error of every joint over the plan (rad, default none).
    pub rms_tracking_error: Option<f64>,
    /// Bound on |error| of every joint at the end of the settle time (rad, default 1e-4).
    pub final_error: Option<f64>,
    /// Whether actuator saturation is acceptable (it is always reported; default false).
    pub allow_saturation: bool,
    /// Whether the plan must hold its limits (default true).
    pub plan_limits: bool,
    /// The verdict the scenario expects (default pass).
    pub expect: Expectation,
    /// Checks (by name prefix) that must be among the failed ones when `expect = "fail"`.
    pub expect_failures: Vec<String>,
}

impl Default for CheckSettings {
    fn default() -> Self {
        Self {
            max_tracking_error: 1e-3,
            rms_tracking_error: None,
            final_error: Some(1e-4),
            allow_saturation: false,
            plan_limits: true,
            expect: Expectation::Pass,
            expect_failures: Vec::new(),
        }
    }
}

/// The verdict a scenario declares it expects.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Expectation {
    /// Every check passes.
    #[default]
    Pass,
    /// At least one check fails (a published plan, a mismatch built to fail).
    Fail,
}
