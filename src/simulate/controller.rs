//! Computed-torque control with the model's own dynamics (never the plant's):
//!
//! ```text
//! τ = M(q) (q̈_d + Kd ė + Kp e) + C(q, q̇) q̇ + G(q),   e = q_d - q,   Kp = ω², Kd = 2ζω
//! ```
//!
//! evaluated as one recursive Newton-Euler pass with the commanded acceleration. With a
//! perfect model the error obeys ë + Kd ė + Kp e = 0. The actuator saturates at the torque
//! limits; the controller reports the command before and after saturation.

use crate::model::Arm;

/// The controller of one run.
pub struct ComputedTorque<'a> {
    model: &'a Arm,
    kp: f64,
    kd: f64,
    limits: Option<&'a [f64]>,
}

/// One control update.
#[derive(Clone, Debug, PartialEq)]
pub struct Command {
    /// Controller output (N m).
    pub commanded: Vec<f64>,
    /// What the actuators apply: `commanded` clamped to the torque limits (N m).
    pub applied: Vec<f64>,
    /// Whether any joint saturated.
    pub saturated: bool,
}

impl<'a> ComputedTorque<'a> {
    /// A controller on `model` with error dynamics of natural frequency `omega` (rad/s) and
    /// damping ratio `zeta`, saturating at `limits` (N m).
    pub fn new(model: &'a Arm, omega: f64, zeta: f64, limits: Option<&'a [f64]>) -> Self {
        Self {
            model,
            kp: omega * omega,
            kd: 2.0 * zeta * omega,
            limits,
        }
    }

    /// The command for measured (q, qd) and desired (q_d, qd_d, qdd_d).
    pub fn command(
        &self,
        q: &[f64],
        qd: &[f64],
        q_d: &[f64],
        qd_d: &[f64],
        qdd_d: &[f64],
    ) -> Command {
        let n = q.len();
        let (mut commanded, mut applied, mut acc) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let saturated = self.command_into(
            q,
            qd,
            q_d,
            qd_d,
            qdd_d,
            &mut acc,
            &mut commanded,
            &mut applied,
        );
        Command {
            commanded,
            applied,
            saturated,
        }
    }

    /// [`ComputedTorque::command`] into caller-owned buffers (the control loop's, without
    /// allocating): `acc` is scratch; returns whether any joint saturated.
    #[allow(clippy::too_many_arguments)]
    pub fn command_into(
        &self,
        q: &[f64],
        qd: &[f64],
        q_d: &[f64],
        qd_d: &[f64],
        qdd_d: &[f64],
        acc: &mut [f64],
        commanded: &mut [f64],
        applied: &mut [f64],
    ) -> bool {
        for (j, a) in acc.iter_mut().enumerate() {
            *a = qdd_d[j] + self.kd * (qd_d[j] - qd[j]) + self.kp * (q_d[j] - q[j]);
        }
        self.model.inverse_dynamics(q, qd, acc, commanded);
        applied.copy_from_slice(commanded);
        let mut saturated = false;
        if let Some(limits) = self.limits {
            for (t, &l) in applied.iter_mut().zip(limits) {
                if t.abs() > l {
                    *t = t.clamp(-l, l);
                    saturated = true;
                }
            }
        }
        saturated
    }
}
