//! The arm: a planar serial chain of revolute joints, its kinematics and rigid-body dynamics.
//!
//! Joint `i` turns link `i` about the plane's normal (+Z); angles are relative to the previous
//! link, the first one measured from the +X axis, counter-clockwise positive. Link `i` has
//! length `l_i`, mass `m_i`, its centre of mass at distance `c_i` along the link and inertia
//! `I_i` about its centre of mass. Gravity, when on, acts along -Y in the arm's plane.
//!
//! Dynamics are computed by planar recursive Newton-Euler (RNEA), generic over [`Real`] so the
//! planner differentiates torques exactly:
//!
//! ```text
//! forward:  θ_i = θ_{i-1} + q_i,  ω_i = ω_{i-1} + q̇_i,  α_i = α_{i-1} + q̈_i,
//!           a_{c,i} = a_i + α_i c_i n_i - ω_i² c_i e_i,   a_{i+1} = a_i + α_i l_i n_i - ω_i² l_i e_i,
//!           a_0 = (0, g)   (gravity as an upward base acceleration)
//! backward: f_i = m_i a_{c,i} + f_{i+1},
//!           τ_i = I_i α_i + (c_i e_i) × (m_i a_{c,i}) + (l_i e_i) × f_{i+1} + τ_{i+1}
//! ```
//!
//! with `e_i = (cos θ_i, sin θ_i)`, `n_i = (-sin θ_i, cos θ_i)` and `×` the planar cross product.
//! The mass matrix, Coriolis/centrifugal and gravity terms are RNEA with the right inputs
//! zeroed. This model knows nothing of splines, limits or simulation.

use nalgebra::{DMatrix, DVector};
use smallvec::SmallVec;

use crate::scalar::Real;

/// One rigid link of a planar chain (SI units).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Link {
    /// Length from this joint to the next one (m).
    pub length: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Distance of the centre of mass from this joint, along the link (m).
    pub com: f64,
    /// Moment of inertia about the centre of mass, about the joint axis (kg m²).
    pub inertia: f64,
}

/// A planar serial chain of revolute joints.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Arm {
    /// The links, base first.
    pub links: Vec<Link>,
    /// Gravitational acceleration along -Y (m/s²); 0 for a horizontal arm.
    pub gravity: f64,
}

impl Arm {
    /// Number of joints (= links).
    pub fn num_joints(&self) -> usize {
        self.links.len()
    }

    /// Joint torques (N m) for positions `q` (rad), velocities `qd` (rad/s), accelerations `qdd`
    /// (rad/s²) with gravitational acceleration `gravity` (m/s², along -Y): recursive
    /// Newton-Euler. Writes into `tau`.
    pub fn inverse_dynamics_with_gravity<T: Real>(
        &self,
        q: &[T],
        qd: &[T],
        qdd: &[T],
        gravity: f64,
        tau: &mut [T],
    ) {
        let n = self.num_joints();
        debug_assert!(q.len() == n && qd.len() == n && qdd.len() == n && tau.len() == n);
        let zero = T::cst(0.0);
        // Per link: unit vector e = (ex, ey), angular acceleration, centre-of-mass acceleration.
        let mut kin: SmallVec<[[T; 5]; MAX_STACK]> = SmallVec::with_capacity(n);
        let (mut theta, mut omega, mut al) = (zero, zero, zero);
        let (mut ax, mut ay) = (zero, T::cst(gravity));
        for (i, link) in self.links.iter().enumerate() {
            theta += q[i];
            omega += qd[i];
            al += qdd[i];
            let (c, s) = (theta.cos(), theta.sin());
            let w2 = omega * omega;
            let (lc, ll) = (T::cst(link.com), T::cst(link.length));
            // a + α r n - ω² r e, with n = (-s, c), e = (c, s).
            let acx = ax - al * lc * s - w2 * lc * c;
            let acy = ay + al * lc * c - w2 * lc * s;
            ax = ax - al * ll * s - w2 * ll * c;
            ay = ay + al * ll * c - w2 * ll * s;
            kin.push([c, s, al, acx, acy]);
        }
        let (mut fx, mut fy, mut moment) = (zero, zero, zero);
        for i in (0..n).rev() {
            let link = &self.links[i];
            let [ex, ey, alpha, acx, acy] = kin[i];
            let m = T::cst(link.mass);
            let (mx, my) = (m * acx, m * acy);
            let (lc, ll) = (T::cst(link.com), T::cst(link.length));
            // (l e) × f_{i+1} uses the child's force before it is accumulated.
            moment = T::cst(link.inertia) * alpha
                + lc * (ex * my - ey * mx)
                + ll * (ex * fy - ey * fx)
                + moment;
            fx += mx;
            fy += my;
            tau[i] = moment;
        }
    }

    /// Joint torques (N m) needed for the motion (q, qd, qdd) under this arm's gravity.
    pub fn inverse_dynamics<T: Real>(&self, q: &[T], qd: &[T], qdd: &[T], tau: &mut [T]) {
        self.inverse_dynamics_with_gravity(q, qd, qdd, self.gravity, tau);
    }

    /// Mass matrix M(q) (kg m²): column k is the torque for a unit acceleration of joint k,
    /// without velocity or gravity.
    pub fn mass_matrix(&self, q: &[f64]) -> DMatrix<f64> {
        let n = self.num_joints();
        let zero = vec![0.0; n];
        let mut unit = vec![0.0; n];
        let mut tau = vec![0.0; n];
        let mut m = DMatrix::zeros(n, n);
        for k in 0..n {
            unit[k] = 1.0;
            self.inverse_dynamics_with_gravity(q, &zero, &unit, 0.0, &mut tau);
            unit[k] = 0.0;
            m.set_column(k, &DVector::from_column_slice(&tau));
        }
        // Symmetric by construction up to rounding; make it exactly so.
        (&m + m.transpose()) * 0.5
    }

    /// Coriolis and centrifugal torques C(q, qd) qd (N m).
    pub fn coriolis(&self, q: &[f64], qd: &[f64]) -> DVector<f64> {
        let n = self.num_joints();
        let mut tau = vec![0.0; n];
        self.inverse_dynamics_with_gravity(q, qd, &vec![0.0; n], 0.0, &mut tau);
        DVector::from_vec(tau)
    }

    /// Gravity torques G(q) (N m): what holds the arm still at q.
    pub fn gravity_torque(&self, q: &[f64]) -> DVector<f64> {
        let n = self.num_joints();
        let zero = vec![0.0; n];
        let mut tau = vec![0.0; n];
        self.inverse_dynamics(q, &zero, &zero, &mut tau);
        DVector::from_vec(tau)
    }

    /// Joint accelerations (rad/s²) under torques `tau` (N m): M⁻¹ (τ - C q̇ - G). `None` if the
    /// mass matrix is not positive definite (a massless chain).
    pub fn forward_dynamics(&self, q: &[f64], qd: &[f64], tau: &[f64]) -> Option<DVector<f64>> {
        let n = self.num_joints();
        let mut bias = vec![0.0; n];
        self.inverse_dynamics(q, qd, &vec![0.0; n], &mut bias);
        let rhs = DVector::from_column_slice(tau) - DVector::from_vec(bias);
        self.mass_matrix(q).cholesky().map(|c| c.solve(&rhs))
    }

    /// Kinetic energy (J), summed over the links' translation and rotation (independent of the
    /// mass matrix, for cross-checks).
    pub fn kinetic_energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        let (mut theta, mut omega) = (0.0, 0.0);
        let (mut vx, mut vy) = (0.0, 0.0);
        let mut energy = 0.0;
        for (i, link) in self.links.iter().enumerate() {
            theta += q[i];
            omega += qd[i];
            let (c, s) = (theta.cos(), theta.sin());
            let (vcx, vcy) = (vx - omega * link.com * s, vy + omega * link.com * c);
            energy +=
                0.5 * link.mass * (vcx * vcx + vcy * vcy) + 0.5 * link.inertia * omega * omega;
            vx -= omega * link.length * s;
            vy += omega * link.length * c;
        }
        energy
    }

    /// Potential energy (J) relative to y = 0.
    pub fn potential_energy(&self, q: &[f64]) -> f64 {
        let mut theta = 0.0;
        let mut y = 0.0;
        let mut energy = 0.0;
        for (i, link) in self.links.iter().enumerate() {
            theta += q[i];
            energy += link.mass * self.gravity * (y + link.com * theta.sin());
            y += link.length * theta.sin();
        }
        energy
    }

    /// Positions (m) of every joint and of the tip: `num_joints() + 1` points, base first.
    pub fn joint_positions(&self, q: &[f64]) -> Vec<[f64; 2]> {
        let mut points = Vec::with_capacity(self.num_joints() + 1);
        let (mut x, mut y, mut theta) = (0.0, 0.0, 0.0);
        points.push([x, y]);
        for (link, qi) in self.links.iter().zip(q) {
            theta += qi;
            x += link.length * theta.cos();
            y += link.length * theta.sin();
            points.push([x, y]);
        }
        points
    }

    /// Tip position (m).
    pub fn tip_position(&self, q: &[f64]) -> [f64; 2] {
        *self
            .joint_positions(q)
            .last()
            .expect("a chain has a base point")
    }
}

/// Chains up to this many joints run the dynamics without allocating.
const MAX_STACK: usize = 8;
