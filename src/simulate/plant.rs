//! The plant: a Rapier multibody (reduced-coordinate) model of the arm, driven by joint torques.
//!
//! One fixed base body and one dynamic body per link; link `i`'s frame sits at joint `i`, its
//! x axis along the link, its centre of mass at `(c_i, 0, 0)`. Joints turn about +Z, gravity
//! acts along -Y. Rapier's default joint damping is switched off, and no colliders are made
//! (mass comes from the mass properties). A joint torque `τ_i` is applied as equal and opposite
//! torques about +Z on link `i` and its parent, which is exactly the generalised force of joint
//! `i`; user torques persist in Rapier, so they are reset before every control step.
//!
//! This module is the simulated world only: it knows nothing of plans or controllers, and the
//! controller never reads its parameters.

use nalgebra::DMatrix;
use rapier3d_f64::prelude::*;

use crate::model::Arm;

/// A Rapier multibody arm.
pub struct Plant {
    world: PhysicsWorld,
    /// Rigid bodies: the base, then one per link.
    bodies: Vec<RigidBodyHandle>,
    /// The multibody holding the chain.
    multibody: MultibodyIndex,
    /// Per joint, its link's id in the multibody.
    links: Vec<usize>,
    arm: Arm,
}

impl Plant {
    /// Builds the plant for `arm` at joint angles `q` (rad) and velocities `qd` (rad/s), stepping
    /// `dt` (s) per call to [`Plant::step`] in `substeps` substeps.
    pub fn new(arm: &Arm, q: &[f64], qd: &[f64], dt: f64, substeps: usize) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, -arm.gravity, 0.0);
        world.integration_parameters.dt = dt;
        world.integration_parameters.num_solver_iterations = substeps.max(1);
        let base = world.insert_body(RigidBodyBuilder::fixed());
        let mut bodies = vec![base];
        let mut x = 0.0;
        for (i, link) in arm.links.iter().enumerate() {
            // Built straight along +X; the joint coordinates are set below.
            let inertia = Vector::new(link.inertia, link.inertia, link.inertia);
            let mprops = MassProperties::new(Vector::new(link.com, 0.0, 0.0), link.mass, inertia);
            let body = RigidBodyBuilder::dynamic()
                .translation(Vector::new(x, 0.0, 0.0))
                .additional_mass_properties(mprops)
                .can_sleep(false);
            let handle = world.insert_body(body);
            let parent_length = if i == 0 { 0.0 } else { arm.links[i - 1].length };
            let joint = RevoluteJointBuilder::new(Vector::Z)
                .local_anchor1(Vector::new(parent_length, 0.0, 0.0))
                .local_anchor2(Vector::ZERO);
            world
                .insert_multibody_joint(bodies[i], handle, joint)
                .expect("a serial chain has no cycle");
            bodies.push(handle);
            x += link.length;
        }
        for &h in &bodies {
            world.bodies[h].recompute_mass_properties_from_colliders(&world.colliders);
        }
        let mbj = &world.multibody_joints;
        let multibody = mbj
            .rigid_body_link(bodies[1])
            .expect("link 1 is in the multibody")
            .multibody;
        let links = bodies[1..]
            .iter()
            .map(|&h| {
                mbj.rigid_body_link(h)
                    .expect("every link is in the multibody")
                    .id
            })
            .collect();
        let mut plant = Self {
            world,
            bodies,
            multibody,
            links,
            arm: arm.clone(),
        };
        plant.set_state(q, qd);
        plant
    }

    fn multibody(&self) -> &Multibody {
        self.world
            .multibody_joints
            .get_multibody(self.multibody)
            .expect("the multibody exists")
    }

    /// Sets joint angles (rad) and velocities (rad/s).
    pub fn set_state(&mut self, q: &[f64], qd: &[f64]) {
        let (current, _) = self.state();
        let mb = self
            .world
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .expect("the multibody exists");
        mb.damping_mut().fill(0.0);
        let mut disp = vec![0.0; mb.ndofs()];
        let mut vel = vec![0.0; mb.ndofs()];
        for (j, &id) in self.links.iter().enumerate() {
            // Degrees of freedom are numbered once the root is known to be fixed: look them up.
            let dof = mb.link(id).expect("link").assembly_id();
            disp[dof] = q[j] - current[j];
            vel[dof] = qd[j];
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().copy_from_slice(&vel);
        mb.forward_kinematics(&self.world.bodies, false);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
    }

    /// Joint angles (rad, accumulated, not wrapped) and velocities (rad/s).
    pub fn state(&self) -> (Vec<f64>, Vec<f64>) {
        let n = self.links.len();
        let (mut q, mut qd) = (vec![0.0; n], vec![0.0; n]);
        self.state_into(&mut q, &mut qd);
        (q, qd)
    }

    /// [`Plant::state`] into caller-owned buffers (the control loop's, without allocating).
    pub fn state_into(&self, q: &mut [f64], qd: &mut [f64]) {
        let mb = self.multibody();
        for (j, &id) in self.links.iter().enumerate() {
            let link = mb.link(id).expect("link");
            q[j] = link.joint().coords()[3];
            qd[j] = mb.joint_velocity(link)[0];
        }
    }

    /// Applies joint torques `tau` (N m) for one step of `dt`.
    pub fn step(&mut self, tau: &[f64]) {
        for &h in &self.bodies {
            self.world.bodies[h].reset_torques(true);
        }
        for (i, &t) in tau.iter().enumerate() {
            let (parent, child) = (self.bodies[i], self.bodies[i + 1]);
            self.world.bodies[child].add_torque(Vector::new(0.0, 0.0, t), true);
            self.world.bodies[parent].add_torque(Vector::new(0.0, 0.0, -t), true);
        }
        self.world.step();
    }

    /// The joint-space mass matrix seen by Rapier, M = Σ J_vᵀ m J_v + J_ωᵀ I_world J_ω over the
    /// links' centre-of-mass body Jacobians (kg m²): an independent check of the arm model.
    pub fn mass_matrix(&self) -> DMatrix<f64> {
        let mb = self.multibody();
        let n = self.links.len();
        let dofs: Vec<usize> = self
            .links
            .iter()
            .map(|&id| mb.link(id).expect("link").assembly_id())
            .collect();
        let mut m = DMatrix::zeros(n, n);
        for (k, &id) in self.links.iter().enumerate() {
            let jac = mb.body_jacobian(id);
            let link = &self.arm.links[k];
            // Planar: the inertia about the world Z axis is the link's, whatever its rotation.
            for (a, &da) in dofs.iter().enumerate() {
                for (b, &db) in dofs.iter().enumerate() {
                    let lin: f64 = (0..3).map(|r| jac[(r, da)] * jac[(r, db)]).sum();
                    let ang: f64 = (3..6).map(|r| jac[(r, da)] * jac[(r, db)]).sum();
                    m[(a, b)] += link.mass * lin + link.inertia * ang;
                }
            }
        }
        m
    }
}
