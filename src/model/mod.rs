//! The arm: a serial chain of revolute and prismatic joints, its kinematics and rigid-body
//! dynamics.
//!
//! Body `i` (the link moved by joint `i`) has its frame at joint `i`. At q = 0 that frame sits
//! at `origin` in its parent's frame (the base frame for joint 0); joint `i` then turns it
//! about, or slides it along, the unit `axis` (given in body `i`'s own frame, as in URDF). Each
//! body has a mass, a centre of mass and an inertia tensor about its centre of mass, in its own
//! frame. Gravity is a vector in the base frame. A planar chain (`[arm] links`) is the special
//! case of joints about +Z, each frame a link length along the previous link's x axis, gravity
//! along -Y ([`Arm::planar`]).
//!
//! Dynamics are computed by spatial recursive Newton-Euler (RNEA) in body frames, generic over
//! [`Real`] so the planner differentiates torques exactly. With `R_i` the rotation of body `i`'s
//! frame in its parent's, `p_i` its origin there, `a` the axis and `c_i`, `m_i`, `I_i` body
//! `i`'s centre of mass, mass and inertia:
//!
//! ```text
//! forward:  ω_i = R_iᵀ ω_{i-1} + a q̇_i                      (revolute; prismatic: no a q̇_i)
//!           α_i = R_iᵀ α_{i-1} + a q̈_i + (R_iᵀ ω_{i-1}) × a q̇_i
//!           a_i = R_iᵀ (a_{i-1} + α_{i-1} × p_i + ω_{i-1} × (ω_{i-1} × p_i))
//!                 [+ a q̈_i + 2 ω_i × a q̇_i  (prismatic)],        a_{-1} = -g
//!           F_i = m_i (a_i + α_i × c_i + ω_i × (ω_i × c_i)),   N_i = I_i α_i + ω_i × I_i ω_i
//! backward: f_i = F_i + R_{i+1} f_{i+1}
//!           n_i = N_i + R_{i+1} n_{i+1} + c_i × F_i + p_{i+1} × R_{i+1} f_{i+1}
//!           τ_i = a · n_i  (revolute),  a · f_i  (prismatic)
//! ```
//!
//! Gravity enters as an upward acceleration of the base. The mass matrix, Coriolis/centrifugal
//! and gravity terms are RNEA with the right inputs zeroed. This model knows nothing of
//! splines, limits or simulation.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use smallvec::SmallVec;

use crate::scalar::Real;

pub mod package;
pub mod urdf;

/// One rigid link of a planar chain (SI units): the `[arm] links` form of a chain.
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

/// How a joint moves its body.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Turns about the axis (rad).
    Revolute,
    /// Slides along the axis (m).
    Prismatic,
}

/// The rigid body a joint moves: mass properties in the body's own frame (SI units).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Body {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass (m).
    pub com: [f64; 3],
    /// Inertia tensor about the centre of mass (kg m²), symmetric.
    pub inertia: [[f64; 3]; 3],
}

impl Body {
    /// No mass at all.
    pub const NONE: Body = Body {
        mass: 0.0,
        com: [0.0; 3],
        inertia: [[0.0; 3]; 3],
    };

    /// This body with `other` (its mass properties given in a frame at `pose` in this body's)
    /// rigidly attached: the masses add, the centre of mass is their weighted mean, and the
    /// inertia about it adds each part's own (rotated into this frame) and `m (|d|² E - d dᵀ)`
    /// for each part's offset `d` from it (parallel-axis theorem). Massless parts keep their
    /// rotational inertia (AKB's PUMA 560 link 1 has nothing else).
    pub fn with(&self, other: &Body, pose: &Isometry3<f64>) -> Body {
        let point = |d: Vector3<f64>, m: f64| {
            (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * m
        };
        let mass = self.mass + other.mass;
        let rot = pose.rotation.to_rotation_matrix();
        let own_com = Vector3::from(self.com);
        let other_com = (pose * nalgebra::Point3::from(Vector3::from(other.com))).coords;
        let other_inertia = rot.matrix() * matrix(other.inertia) * rot.matrix().transpose();
        let com = if mass > 0.0 {
            (own_com * self.mass + other_com * other.mass) / mass
        } else {
            other_com
        };
        let inertia = matrix(self.inertia)
            + point(own_com - com, self.mass)
            + other_inertia
            + point(other_com - com, other.mass);
        Body {
            mass,
            com: com.into(),
            inertia: array(inertia),
        }
    }
}

/// One actuated joint of the chain and the body it moves.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Joint {
    /// Name (the URDF joint's, or `j<k>` for a planar chain, 1-based).
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Rotation of the joint's frame in its parent's at q = 0; `None` when the two are
    /// parallel (every planar joint), which the dynamics skip.
    pub rotation: Option<[[f64; 3]; 3]>,
    /// Origin of the joint's frame in its parent's (m).
    pub translation: [f64; 3],
    /// Unit axis in the joint's (= its body's) frame.
    pub axis: [f64; 3],
    /// The body this joint moves.
    pub body: Body,
    /// Reflected inertia of the joint's drive (kg m², kg for a prismatic joint): a motor's
    /// rotor inertia times the square of its gear ratio, felt only along the joint's own
    /// coordinate (`armature` in MuJoCo, Pinocchio and Rapier). It adds `armature * qdd` to
    /// the joint's torque and to the mass matrix's diagonal; the rotors' gyroscopic coupling
    /// is neglected, as those three do.
    #[serde(skip_serializing_if = "is_zero")]
    pub armature: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// A serial chain of revolute and prismatic joints.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Arm {
    /// The actuated joints, base first.
    pub joints: Vec<Joint>,
    /// The tip (tool point) in the last body's frame (m).
    pub tip: [f64; 3],
    /// Gravitational acceleration in the base frame (m/s²).
    pub gravity: [f64; 3],
    /// The planar links the chain was built from, if it is a planar chain.
    pub planar: Option<Vec<Link>>,
}

/// A vector of scalars.
type V3<T> = [T; 3];

fn cross<T: Real>(a: V3<T>, b: V3<T>) -> V3<T> {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn add<T: Real>(a: V3<T>, b: V3<T>) -> V3<T> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn scale<T: Real>(a: V3<T>, k: T) -> V3<T> {
    [a[0] * k, a[1] * k, a[2] * k]
}

fn cst3<T: Real>(a: [f64; 3]) -> V3<T> {
    [T::cst(a[0]), T::cst(a[1]), T::cst(a[2])]
}

// Products with constant vectors go through `Real::scale`, which derivative types compute
// part by part: the same values as the products with `cst3` vectors, without the product
// rule's terms that are zero.

/// The constant vector `a` times `k`.
fn times<T: Real>(a: [f64; 3], k: T) -> V3<T> {
    [k.scale(a[0]), k.scale(a[1]), k.scale(a[2])]
}

/// `a × v` for a constant `a`.
fn cross_cv<T: Real>(a: [f64; 3], v: V3<T>) -> V3<T> {
    [
        v[2].scale(a[1]) - v[1].scale(a[2]),
        v[0].scale(a[2]) - v[2].scale(a[0]),
        v[1].scale(a[0]) - v[0].scale(a[1]),
    ]
}

/// `v × a` for a constant `a`.
fn cross_vc<T: Real>(v: V3<T>, a: [f64; 3]) -> V3<T> {
    [
        v[1].scale(a[2]) - v[2].scale(a[1]),
        v[2].scale(a[0]) - v[0].scale(a[2]),
        v[0].scale(a[1]) - v[1].scale(a[0]),
    ]
}

/// `a · v` for a constant `a`.
fn dot_cv<T: Real>(a: [f64; 3], v: V3<T>) -> T {
    v[0].scale(a[0]) + v[1].scale(a[1]) + v[2].scale(a[2])
}

/// `m v` for a constant matrix.
fn mat_vec<T: Real>(m: &[[f64; 3]; 3], v: V3<T>) -> V3<T> {
    std::array::from_fn(|r| v[0].scale(m[r][0]) + v[1].scale(m[r][1]) + v[2].scale(m[r][2]))
}

/// `mᵀ v` for a constant matrix.
fn mat_t_vec<T: Real>(m: &[[f64; 3]; 3], v: V3<T>) -> V3<T> {
    std::array::from_fn(|c| v[0].scale(m[0][c]) + v[1].scale(m[1][c]) + v[2].scale(m[2][c]))
}

/// The joint's rotation by angle θ (cos `c`, sin `s`) about the unit axis `a`, applied to `v`
/// (Rodrigues); `-s` for `s` applies the inverse. A coordinate axis takes the two-component
/// rotation.
fn rotate<T: Real>(a: [f64; 3], c: T, s: T, v: V3<T>) -> V3<T> {
    match a {
        [0.0, 0.0, 1.0] => [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]],
        [1.0, 0.0, 0.0] => [v[0], c * v[1] - s * v[2], s * v[1] + c * v[2]],
        [0.0, 1.0, 0.0] => [c * v[0] + s * v[2], v[1], c * v[2] - s * v[0]],
        _ => {
            let k = dot_cv(a, v) * (T::cst(1.0) - c);
            add(add(scale(v, c), scale(cross_cv(a, v), s)), times(a, k))
        }
    }
}

/// Per body, what the forward pass leaves for the backward one.
struct BodyKinematics<T> {
    /// cos and sin of the joint angle (1, 0 for a prismatic joint).
    c: T,
    s: T,
    /// The joint frame's origin in the parent's frame.
    p: V3<T>,
    /// Net force and moment about the centre of mass on the body, in its frame.
    force: V3<T>,
    moment: V3<T>,
}

impl Arm {
    /// A planar chain of `links` about +Z, gravity `gravity` (m/s²) along -Y.
    pub fn planar(links: Vec<Link>, gravity: f64) -> Self {
        let joints = links
            .iter()
            .enumerate()
            .map(|(i, l)| Joint {
                name: format!("j{}", i + 1),
                kind: JointKind::Revolute,
                rotation: None,
                translation: [if i == 0 { 0.0 } else { links[i - 1].length }, 0.0, 0.0],
                axis: [0.0, 0.0, 1.0],
                body: Body {
                    mass: l.mass,
                    com: [l.com, 0.0, 0.0],
                    inertia: [
                        [l.inertia, 0.0, 0.0],
                        [0.0, l.inertia, 0.0],
                        [0.0, 0.0, l.inertia],
                    ],
                },
                armature: 0.0,
            })
            .collect();
        let tip = [links.last().map_or(0.0, |l| l.length), 0.0, 0.0];
        Self {
            joints,
            tip,
            gravity: [0.0, -gravity, 0.0],
            planar: Some(links),
        }
    }

    /// Number of joints.
    pub fn num_joints(&self) -> usize {
        self.joints.len()
    }

    /// The joints' names, base first.
    pub fn joint_names(&self) -> Vec<String> {
        self.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// Per joint, the unit of its position: `m` for a slide, `rad` otherwise.
    pub fn position_units(&self) -> Vec<&'static str> {
        (0..self.num_joints())
            .map(|j| self.position_unit(j))
            .collect()
    }

    /// The unit of joint `j`'s position: `m` for a slide, `rad` otherwise.
    pub fn position_unit(&self, j: usize) -> &'static str {
        if self.is_prismatic(j) { "m" } else { "rad" }
    }

    /// Whether joint `j` (0-based) slides (its quantities are in m, m/s, ..., N).
    pub fn is_prismatic(&self, j: usize) -> bool {
        self.joints
            .get(j)
            .is_some_and(|joint| joint.kind == JointKind::Prismatic)
    }

    /// Joint torques (N m; N for a prismatic joint) for positions `q` (rad or m), velocities
    /// `qd` and accelerations `qdd` with gravitational acceleration `gravity` (m/s², base
    /// frame): recursive Newton-Euler. Writes into `tau`.
    ///
    /// A chain whose motion stays in the x-y plane (every joint about +Z, frames and centres of
    /// mass on the previous body's x axis, gravity in the plane) runs the same recursion on
    /// the plane's three components ([`Arm::is_planar_kernel`]); the tests hold it to the
    /// spatial one.
    pub fn inverse_dynamics_with_gravity<T: Real>(
        &self,
        q: &[T],
        qd: &[T],
        qdd: &[T],
        gravity: [f64; 3],
        tau: &mut [T],
    ) {
        let n = self.num_joints();
        debug_assert!(q.len() == n && qd.len() == n && qdd.len() == n && tau.len() == n);
        if self.is_planar_kernel(gravity) {
            self.inverse_dynamics_planar(q, qd, qdd, gravity, tau);
        } else {
            self.inverse_dynamics_spatial(q, qd, qdd, gravity, tau);
        }
        for (i, joint) in self.joints.iter().enumerate() {
            if joint.armature != 0.0 {
                tau[i] += qdd[i].scale(joint.armature);
            }
        }
    }

    /// Whether the planar recursion applies: revolute joints about +Z with parallel frames,
    /// each frame and centre of mass on the previous body's x axis (the first frame at the
    /// base's origin), no inertia product coupling Z to the plane, gravity along -Y or 0.
    pub fn is_planar_kernel(&self, gravity: [f64; 3]) -> bool {
        gravity[0] == 0.0
            && gravity[2] == 0.0
            && self
                .joints
                .first()
                .is_some_and(|j| j.translation == [0.0; 3])
            && self.joints.iter().all(|j| {
                let b = &j.body;
                j.kind == JointKind::Revolute
                    && j.axis == [0.0, 0.0, 1.0]
                    && j.rotation.is_none()
                    && j.translation[1] == 0.0
                    && j.translation[2] == 0.0
                    && b.com[1] == 0.0
                    && b.com[2] == 0.0
                    && b.inertia[0][2] == 0.0
                    && b.inertia[1][2] == 0.0
            })
    }

    /// The planar recursion (see [`Arm::is_planar_kernel`]): with `e_i = (cos θ_i, sin θ_i)`,
    /// `n_i = (-sin θ_i, cos θ_i)`, `l_i` the next frame's offset and `c_i` the centre of mass
    /// along the body's x axis,
    ///
    /// ```text
    /// forward:  θ_i = θ_{i-1} + q_i,  ω_i = ω_{i-1} + q̇_i,  α_i = α_{i-1} + q̈_i,
    ///           a_{c,i} = a_i + α_i c_i n_i - ω_i² c_i e_i,   a_{i+1} = a_i + α_i l_i n_i - ω_i² l_i e_i
    /// backward: f_i = m_i a_{c,i} + f_{i+1},
    ///           τ_i = I_i α_i + (c_i e_i) × (m_i a_{c,i}) + (l_i e_i) × f_{i+1} + τ_{i+1}
    /// ```
    fn inverse_dynamics_planar<T: Real>(
        &self,
        q: &[T],
        qd: &[T],
        qdd: &[T],
        gravity: [f64; 3],
        tau: &mut [T],
    ) {
        let n = self.num_joints();
        let zero = T::cst(0.0);
        // The offset of body i's successor frame along its x axis (unused for the last body).
        let length = |i: usize| self.joints.get(i + 1).map_or(0.0, |j| j.translation[0]);
        // Per link: unit vector e = (ex, ey), angular acceleration, centre-of-mass acceleration.
        let mut kin: SmallVec<[[T; 5]; MAX_STACK]> = SmallVec::with_capacity(n);
        let (mut theta, mut omega, mut al) = (zero, zero, zero);
        let (mut ax, mut ay) = (zero, T::cst(-gravity[1]));
        for (i, joint) in self.joints.iter().enumerate() {
            theta += q[i];
            omega += qd[i];
            al += qdd[i];
            let (s, c) = theta.sin_cos();
            let w2 = omega * omega;
            // Products with constants by `Real::scale` (the same values, without the product
            // rule's zero terms).
            let (lc, ll) = (joint.body.com[0], length(i));
            // a + α r n - ω² r e, with n = (-s, c), e = (c, s).
            let acx = ax - al.scale(lc) * s - w2.scale(lc) * c;
            let acy = ay + al.scale(lc) * c - w2.scale(lc) * s;
            ax = ax - al.scale(ll) * s - w2.scale(ll) * c;
            ay = ay + al.scale(ll) * c - w2.scale(ll) * s;
            kin.push([c, s, al, acx, acy]);
        }
        let (mut fx, mut fy, mut moment) = (zero, zero, zero);
        for i in (0..n).rev() {
            let body = &self.joints[i].body;
            let [ex, ey, alpha, acx, acy] = kin[i];
            let (mx, my) = (acx.scale(body.mass), acy.scale(body.mass));
            let (lc, ll) = (body.com[0], length(i));
            // (l e) × f_{i+1} uses the child's force before it is accumulated.
            moment = alpha.scale(body.inertia[2][2])
                + (ex * my - ey * mx).scale(lc)
                + (ex * fy - ey * fx).scale(ll)
                + moment;
            fx += mx;
            fy += my;
            tau[i] = moment;
        }
    }

    /// The spatial recursion of the module documentation, for any chain.
    pub fn inverse_dynamics_spatial<T: Real>(
        &self,
        q: &[T],
        qd: &[T],
        qdd: &[T],
        gravity: [f64; 3],
        tau: &mut [T],
    ) {
        let n = self.num_joints();
        let zero = T::cst(0.0);
        let mut kin: SmallVec<[BodyKinematics<T>; MAX_STACK]> = SmallVec::with_capacity(n);
        let mut omega = [zero; 3];
        let mut alpha = [zero; 3];
        let mut acc = cst3::<T>([-gravity[0], -gravity[1], -gravity[2]]);
        for (i, joint) in self.joints.iter().enumerate() {
            let a = joint.axis;
            let mut p = cst3::<T>(joint.translation);
            let (c, s) = match joint.kind {
                JointKind::Revolute => {
                    let (s, c) = q[i].sin_cos();
                    (c, s)
                }
                JointKind::Prismatic => {
                    let slide = match &joint.rotation {
                        Some(r) => mat_vec(r, times(a, q[i])),
                        None => times(a, q[i]),
                    };
                    p = add(p, slide);
                    (T::cst(1.0), zero)
                }
            };
            // The origin's acceleration in the parent's frame, then everything in this frame.
            // `w × p`, `p` the constant translation of a revolute joint.
            let lever = |w: V3<T>| match joint.kind {
                JointKind::Revolute => cross_vc(w, joint.translation),
                JointKind::Prismatic => cross(w, p),
            };
            let acc_origin = add(add(acc, lever(alpha)), cross(omega, lever(omega)));
            let to_body = |v: V3<T>| {
                let v = match &joint.rotation {
                    Some(r) => mat_t_vec(r, v),
                    None => v,
                };
                match joint.kind {
                    JointKind::Revolute => rotate(joint.axis, c, -s, v),
                    JointKind::Prismatic => v,
                }
            };
            let omega_in = to_body(omega);
            acc = to_body(acc_origin);
            alpha = to_body(alpha);
            match joint.kind {
                JointKind::Revolute => {
                    alpha = add(
                        add(alpha, times(a, qdd[i])),
                        cross(omega_in, times(a, qd[i])),
                    );
                    omega = add(omega_in, times(a, qd[i]));
                }
                JointKind::Prismatic => {
                    omega = omega_in;
                    let coriolis = cross(omega, times(a, qd[i])).map(|v| v.scale(2.0));
                    acc = add(add(acc, times(a, qdd[i])), coriolis);
                }
            }
            let b = &joint.body;
            let acc_com = add(
                add(acc, cross_vc(alpha, b.com)),
                cross(omega, cross_vc(omega, b.com)),
            );
            let force = acc_com.map(|v| v.scale(b.mass));
            let moment = add(
                mat_vec(&b.inertia, alpha),
                cross(omega, mat_vec(&b.inertia, omega)),
            );
            kin.push(BodyKinematics {
                c,
                s,
                p,
                force,
                moment,
            });
        }
        let mut f = [zero; 3];
        let mut m = [zero; 3];
        for i in (0..n).rev() {
            let joint = &self.joints[i];
            let k = &kin[i];
            // Here f and m are the child's, already in this body's frame, m about this origin.
            m = add(add(k.moment, m), cross_cv(joint.body.com, k.force));
            f = add(k.force, f);
            tau[i] = match joint.kind {
                JointKind::Revolute => dot_cv(joint.axis, m),
                JointKind::Prismatic => dot_cv(joint.axis, f),
            };
            // Into the parent's frame, the moment about the parent's origin.
            let to_parent = |v: V3<T>| {
                let v = match joint.kind {
                    JointKind::Revolute => rotate(joint.axis, k.c, k.s, v),
                    JointKind::Prismatic => v,
                };
                match &joint.rotation {
                    Some(r) => mat_vec(r, v),
                    None => v,
                }
            };
            f = to_parent(f);
            m = add(
                to_parent(m),
                match joint.kind {
                    JointKind::Revolute => cross_cv(joint.translation, f),
                    JointKind::Prismatic => cross(k.p, f),
                },
            );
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
            self.inverse_dynamics_with_gravity(q, &zero, &unit, [0.0; 3], &mut tau);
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
        self.inverse_dynamics_with_gravity(q, qd, &vec![0.0; n], [0.0; 3], &mut tau);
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

    /// Joint accelerations under torques `tau` (N m): M⁻¹ (τ - C q̇ - G). `None` if the mass
    /// matrix is not positive definite (a massless chain).
    pub fn forward_dynamics(&self, q: &[f64], qd: &[f64], tau: &[f64]) -> Option<DVector<f64>> {
        let n = self.num_joints();
        let mut bias = vec![0.0; n];
        self.inverse_dynamics(q, qd, &vec![0.0; n], &mut bias);
        let rhs = DVector::from_column_slice(tau) - DVector::from_vec(bias);
        self.mass_matrix(q).cholesky().map(|c| c.solve(&rhs))
    }

    /// The joint's frame in its parent's at coordinate `q`.
    pub fn joint_transform(&self, i: usize, q: f64) -> Isometry3<f64> {
        let joint = &self.joints[i];
        let fixed = Isometry3::from_parts(
            Translation3::from(Vector3::from(joint.translation)),
            UnitQuaternion::from_matrix(&joint.rotation.map_or(Matrix3::identity(), matrix)),
        );
        let axis = Vector3::from(joint.axis);
        let motion = match joint.kind {
            JointKind::Revolute => Isometry3::rotation(axis * q),
            JointKind::Prismatic => Isometry3::translation(axis.x * q, axis.y * q, axis.z * q),
        };
        fixed * motion
    }

    /// Every body's frame in the base frame, base first.
    pub fn body_poses(&self, q: &[f64]) -> Vec<Isometry3<f64>> {
        let mut pose = Isometry3::identity();
        (0..self.num_joints())
            .map(|i| {
                pose *= self.joint_transform(i, q[i]);
                pose
            })
            .collect()
    }

    /// Kinetic energy (J), summed over the bodies' translation and rotation, from the bodies'
    /// world velocities (independent of the mass matrix, for cross-checks).
    pub fn kinetic_energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        let poses = self.body_poses(q);
        let (mut v, mut w) = (Vector3::zeros(), Vector3::zeros());
        let mut origin_prev = Vector3::zeros();
        let mut energy = 0.0;
        for (i, joint) in self.joints.iter().enumerate() {
            let pose = &poses[i];
            let origin = pose.translation.vector;
            let axis = pose.rotation * Vector3::from(joint.axis);
            // The new origin rides on the parent body, plus the joint's own motion.
            v += w.cross(&(origin - origin_prev));
            match joint.kind {
                JointKind::Revolute => w += axis * qd[i],
                JointKind::Prismatic => v += axis * qd[i],
            }
            let body = &joint.body;
            let r = pose.rotation * Vector3::from(body.com);
            let vc = v + w.cross(&r);
            let rot = pose.rotation.to_rotation_matrix();
            let inertia = rot.matrix() * matrix(body.inertia) * rot.matrix().transpose();
            energy += 0.5 * body.mass * vc.norm_squared() + 0.5 * w.dot(&(inertia * w));
            origin_prev = origin;
        }
        energy
    }

    /// Potential energy (J) relative to the base origin.
    pub fn potential_energy(&self, q: &[f64]) -> f64 {
        let g = Vector3::from(self.gravity);
        self.body_poses(q)
            .iter()
            .zip(&self.joints)
            .map(|(pose, joint)| {
                let com = pose * nalgebra::Point3::from(Vector3::from(joint.body.com));
                -joint.body.mass * g.dot(&com.coords)
            })
            .sum()
    }

    /// Positions (m) of every joint and of the tip: `num_joints() + 1` points, base first, in
    /// the base frame.
    pub fn joint_positions(&self, q: &[f64]) -> Vec<[f64; 3]> {
        let poses = self.body_poses(q);
        let mut points: Vec<[f64; 3]> = poses.iter().map(|p| p.translation.vector.into()).collect();
        let last = poses.last().copied().unwrap_or_else(Isometry3::identity);
        points.push(
            (last * nalgebra::Point3::from(Vector3::from(self.tip)))
                .coords
                .into(),
        );
        points
    }

    /// Where body `i`'s link ends, in its own frame (m): the next joint's origin, or the tip
    /// for the last body.
    pub fn next_offset(&self, i: usize) -> [f64; 3] {
        self.joints.get(i + 1).map_or(self.tip, |j| j.translation)
    }

    /// Tip position (m) in the base frame.
    pub fn tip_position(&self, q: &[f64]) -> [f64; 3] {
        *self
            .joint_positions(q)
            .last()
            .expect("a chain has a base point")
    }

    /// An upper bound on the distance of any point of the chain from the base (m): the sum of
    /// the frames' offsets and the tip's (prismatic travel not included).
    pub fn reach(&self) -> f64 {
        let norm = |v: &[f64; 3]| Vector3::from(*v).norm();
        self.joints
            .iter()
            .map(|j| norm(&j.translation))
            .sum::<f64>()
            + norm(&self.tip)
    }
}

/// A row-major 3x3 array as a matrix.
pub fn matrix(m: [[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| m[r][c])
}

/// A matrix as a row-major 3x3 array.
pub fn array(m: Matrix3<f64>) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

/// Chains up to this many joints run the dynamics without allocating.
const MAX_STACK: usize = 8;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scalar::{Dual, Hyper};

    #[test]
    fn products_with_constant_vectors_are_the_products_with_their_constants() {
        // `==` on every part (a zero derivative may differ in its sign: the full rules add
        // the other terms, zeros, to it).
        fn same<T: Real + PartialEq>(v: V3<T>, k: T) {
            let a = [0.3, -1.7, 2.5e-3];
            let m = [[0.9, -0.1, 0.4], [0.2, 1.1, -0.6], [-0.3, 0.5, 0.8]];
            let c = cst3::<T>(a);
            let cst_mat_vec = |v: V3<T>| -> V3<T> {
                std::array::from_fn(|r| {
                    T::cst(m[r][0]) * v[0] + T::cst(m[r][1]) * v[1] + T::cst(m[r][2]) * v[2]
                })
            };
            let cst_mat_t_vec = |v: V3<T>| -> V3<T> {
                std::array::from_fn(|col| {
                    T::cst(m[0][col]) * v[0] + T::cst(m[1][col]) * v[1] + T::cst(m[2][col]) * v[2]
                })
            };
            assert!(times(a, k) == scale(c, k));
            assert!(cross_cv(a, v) == cross(c, v));
            assert!(cross_vc(v, a) == cross(v, c));
            assert!(dot_cv(a, v) == c[0] * v[0] + c[1] * v[1] + c[2] * v[2]);
            assert!(mat_vec(&m, v) == cst_mat_vec(v));
            assert!(mat_t_vec(&m, v) == cst_mat_t_vec(v));
        }
        same([0.7, -1.3, 0.2], 1.9);
        same(
            [
                Dual::new(0.7, -1.3),
                Dual::new(0.2, 0.4),
                Dual::new(-2.0, 0.1),
            ],
            Dual::new(1.9, 0.3),
        );
        let h = |x: f64, i: usize| Hyper::<3, 6>::seeded(x, i);
        same(
            [h(0.7, 0) * h(-1.3, 1), h(0.2, 1), h(-2.0, 2) * h(0.4, 0)],
            h(1.9, 2),
        );
    }
}
