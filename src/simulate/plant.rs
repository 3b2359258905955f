//! The plant: a Rapier multibody (reduced-coordinate) model of the arm, driven by joint torques.
//!
//! One fixed base body and one dynamic body per joint, each placed at its joint's frame with
//! its centre of mass and full inertia tensor; a revolute or prismatic multibody joint whose
//! frames are the model's joint frame (Rapier's free axis X turned onto the joint's axis).
//! Rapier's default joint damping is switched off, and no colliders are made (mass comes from
//! the mass properties). A joint torque `τ_i` is applied as equal and opposite torques about
//! the joint's axis on body `i` and its parent; a joint force as equal and opposite forces
//! along the axis through body `i`'s centre of mass. Either is exactly the generalised force
//! of joint `i` alone. User forces persist in Rapier, so they are reset before every control
//! step.
//!
//! This module is the simulated world only: it knows nothing of plans or controllers, and the
//! controller never reads its parameters.

use nalgebra::{DMatrix, Matrix3, Quaternion, UnitQuaternion, Vector3};
use rapier3d_f64::prelude::*;

use crate::model::{Arm, JointKind};

/// A Rapier multibody arm.
pub struct Plant {
    world: PhysicsWorld,
    /// Rigid bodies: the base, then one per joint.
    bodies: Vec<RigidBodyHandle>,
    /// The multibody holding the chain.
    multibody: MultibodyIndex,
    /// Per joint, its body's id in the multibody.
    links: Vec<usize>,
    /// Per joint, its axis in its body's frame and whether it slides.
    axes: Vec<(Vector, JointKind)>,
}

fn vector(v: Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

fn rotation(q: &UnitQuaternion<f64>) -> Rotation {
    Rotation::from_xyzw(q.i, q.j, q.k, q.w)
}

fn pose(iso: &nalgebra::Isometry3<f64>) -> Pose {
    Pose::from_parts(vector(iso.translation.vector), rotation(&iso.rotation))
}

/// Rapier mass properties from a full inertia tensor, by our own principal-axis decomposition:
/// parry's `MassProperties::with_inertia_matrix` (0.31) returns diag(0.001, 0.002, 0.001) for
/// diag(0.002, 0.001, 0.001) (its eigenvalues are paired with the wrong axes when it reorders
/// them), which the Stanford arm's wrist exposed.
///
/// A zero principal moment is raised to [`MOMENT_FLOOR`] times the body's largest: Rapier takes
/// an inverse moment of 0 for an infinite one, and its steps go unstable on a body that has
/// inertia only about its joint axis (AKB's PUMA 560 link 1).
fn mass_properties(com: Vector, mass: f64, inertia: &[[f64; 3]; 3]) -> MassProperties {
    let eigen = nalgebra::SymmetricEigen::new(crate::model::matrix(*inertia));
    let mut axes = eigen.eigenvectors;
    let mut moments = eigen.eigenvalues;
    if axes.determinant() < 0.0 {
        // A right-handed frame: flip one axis (its moment is unchanged).
        axes.set_column(2, &(-axes.column(2)));
    }
    let floor = MOMENT_FLOOR * moments.amax();
    moments.iter_mut().for_each(|m| *m = m.max(floor));
    let frame = UnitQuaternion::from_matrix(&axes);
    MassProperties::with_principal_inertia_frame(
        com,
        mass,
        Vector::new(moments[0], moments[1], moments[2]),
        rotation(&frame),
    )
}

/// Smallest principal moment of a body relative to its largest (dimensionless).
const MOMENT_FLOOR: f64 = 1e-9;

impl Plant {
    /// Builds the plant for `arm` at joint coordinates `q` and velocities `qd`, stepping `dt`
    /// (s) per call to [`Plant::step`] in `substeps` substeps.
    pub fn new(arm: &Arm, q: &[f64], qd: &[f64], dt: f64, substeps: usize) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(arm.gravity[0], arm.gravity[1], arm.gravity[2]);
        world.integration_parameters.dt = dt;
        world.integration_parameters.num_solver_iterations = substeps.max(1);
        let base = world.insert_body(RigidBodyBuilder::fixed());
        let mut bodies = vec![base];
        let mut axes = Vec::new();
        let zero = vec![0.0; arm.num_joints()];
        // Built at q = 0; the joint coordinates are set below.
        let poses = arm.body_poses(&zero);
        for (i, joint) in arm.joints.iter().enumerate() {
            let b = &joint.body;
            let com = Vector::new(b.com[0], b.com[1], b.com[2]);
            let mprops = mass_properties(com, b.mass, &b.inertia);
            let body = RigidBodyBuilder::dynamic()
                .pose(pose(&poses[i]))
                .additional_mass_properties(mprops)
                .can_sleep(false);
            let handle = world.insert_body(body);
            // Rapier's joints free their local X axis: turn X onto the joint's axis.
            let axis = Vector3::from(joint.axis);
            let onto =
                UnitQuaternion::rotation_between(&Vector3::x(), &axis).unwrap_or_else(|| {
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
                });
            let fixed = arm.joint_transform(i, 0.0);
            let frame1 = nalgebra::Isometry3::from_parts(fixed.translation, fixed.rotation * onto);
            let frame2 = nalgebra::Isometry3::from_parts(Default::default(), onto);
            let locked = match joint.kind {
                JointKind::Revolute => JointAxesMask::LOCKED_REVOLUTE_AXES,
                JointKind::Prismatic => JointAxesMask::LOCKED_PRISMATIC_AXES,
            };
            let builder = GenericJointBuilder::new(locked)
                .local_frame1(pose(&frame1))
                .local_frame2(pose(&frame2));
            world
                .insert_multibody_joint(bodies[i], handle, builder)
                .expect("a serial chain has no cycle");
            bodies.push(handle);
            axes.push((vector(axis), joint.kind));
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
        // Each drive's reflected inertia, on its joint's coordinate.
        let mb = world
            .multibody_joints
            .get_multibody_mut(multibody)
            .expect("the multibody exists");
        for (joint, &id) in arm.joints.iter().zip(&links) {
            let dof = mb.link(id).expect("link").assembly_id();
            mb.armature_mut()[dof] = joint.armature;
        }
        let mut plant = Self {
            world,
            bodies,
            multibody,
            links,
            axes,
        };
        // Rapier gives every joint a default damping: none, until the run sets its friction.
        plant.set_damping(&vec![0.0; arm.num_joints()]);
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
            let coordinate = match self.axes[j].1 {
                JointKind::Revolute => 3,
                JointKind::Prismatic => 0,
            };
            q[j] = link.joint().coords()[coordinate];
            qd[j] = mb.joint_velocity(link)[0];
        }
    }

    /// Sets each joint's viscous damping (N m s/rad; N s/m for a prismatic joint): a torque
    /// `-d q̇` that Rapier integrates implicitly (it adds `dt d` to the mass matrix's diagonal),
    /// so it is stable however large `d` is against the body's inertia.
    pub fn set_damping(&mut self, damping: &[f64]) {
        let mb = self
            .world
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .expect("the multibody exists");
        for (j, &id) in self.links.iter().enumerate() {
            let dof = mb.link(id).expect("link").assembly_id();
            mb.damping_mut()[dof] = damping[j];
        }
    }

    /// Applies joint torques `tau` (N m; N for a prismatic joint) for one step of `dt`.
    pub fn step(&mut self, tau: &[f64]) {
        for &h in &self.bodies {
            self.world.bodies[h].reset_torques(true);
            self.world.bodies[h].reset_forces(true);
        }
        for (i, &t) in tau.iter().enumerate() {
            let (parent, child) = (self.bodies[i], self.bodies[i + 1]);
            let (axis, kind) = self.axes[i];
            let body = &self.world.bodies[child];
            let axis = *body.rotation() * axis * t;
            match kind {
                JointKind::Revolute => {
                    self.world.bodies[child].add_torque(axis, true);
                    self.world.bodies[parent].add_torque(-axis, true);
                }
                JointKind::Prismatic => {
                    // Both through the child's centre of mass: no moment on the chain.
                    let point = body.mass_properties().world_com;
                    self.world.bodies[child].add_force(axis, true);
                    self.world.bodies[parent].add_force_at_point(-axis, point, true);
                }
            }
        }
        self.world.step();
    }

    /// The joint-space mass matrix seen by Rapier, M = Σ J_vᵀ m J_v + J_ωᵀ I_world J_ω over the
    /// bodies' centre-of-mass Jacobians, with Rapier's own mass and inertia of each body
    /// (kg m²), plus the multibody's armature on the diagonal: an independent check of the arm
    /// model.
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
            let body = &self.world.bodies[self.bodies[k + 1]];
            let local = &body.mass_properties().local_mprops;
            let r = body.rotation();
            let r = UnitQuaternion::from_quaternion(Quaternion::new(r.w, r.x, r.y, r.z));
            let i_local = local.reconstruct_inertia_matrix().to_cols_array_2d();
            // glam is column-major: entry [c][r].
            let i_local = Matrix3::from_fn(|row, col| i_local[col][row]);
            let rm = r.to_rotation_matrix();
            let i_world = rm.matrix() * i_local * rm.matrix().transpose();
            let mass = local.mass();
            for (a, &da) in dofs.iter().enumerate() {
                for (b, &db) in dofs.iter().enumerate() {
                    let lin: f64 = (0..3).map(|r| jac[(r, da)] * jac[(r, db)]).sum();
                    let ang: f64 = (0..3)
                        .flat_map(|r| (0..3).map(move |c| (r, c)))
                        .map(|(r, c)| jac[(3 + r, da)] * i_world[(r, c)] * jac[(3 + c, db)])
                        .sum();
                    m[(a, b)] += mass * lin + ang;
                }
            }
        }
        for (a, &da) in dofs.iter().enumerate() {
            m[(a, a)] += mb.armature()[da];
        }
        m
    }
}
