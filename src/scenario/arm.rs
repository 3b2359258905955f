//! `[arm]`: a planar chain (`links`) or a serial chain from a URDF (`urdf`), its armature.

use std::path::Path;

use serde::Deserialize;

use crate::bounds;
use crate::format;
use crate::model::urdf::{self, UrdfLimits};
use crate::model::{Arm, Link};
use crate::scenario::ScenarioError;

use super::load::{PerJoint, Validator};
use super::locate::Step;

/// Per joint, what its URDF says of its limits (empty for a planar arm).
pub(super) type UrdfLimitsPerJoint = Vec<UrdfLimits>;

/// An arm with what its URDF says of limits, visuals and joint dynamics, and the notes of its
/// loading (empty and `None` for a planar arm).
pub(super) struct LoadedArm {
    pub(super) arm: Arm,
    pub(super) limits: UrdfLimitsPerJoint,
    pub(super) visuals: Option<urdf::ArmVisuals>,
    /// Per joint, the URDF's `<dynamics>` damping and friction.
    pub(super) dynamics: Vec<[f64; 2]>,
    /// The URDF's moving joints off the chain, locked.
    pub(super) locked: Vec<urdf::LockedJoint>,
    pub(super) notes: Vec<String>,
}

#[derive(Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = "a table with `links` or `urdf` (and optionally `gravity`)"
)]
pub(super) struct RawArm {
    pub(super) gravity: Option<RawGravity>,
    pub(super) armature: Option<PerJoint>,
    pub(super) links: Option<Vec<RawLink>>,
    pub(super) urdf: Option<String>,
    pub(super) base_link: Option<String>,
    pub(super) tip_link: Option<String>,
    pub(super) packages: Option<Vec<String>>,
    pub(super) locked: Option<std::collections::BTreeMap<String, f64>>,
    pub(super) beyond_tip: Option<urdf::BeyondTip>,
}

/// Gravity: a magnitude along -y (planar links) or -z (URDF), or a vector in the base frame.
#[derive(Deserialize)]
#[serde(untagged, expecting = "a number (m/s^2) or a vector [x, y, z] (m/s^2)")]
pub(super) enum RawGravity {
    Magnitude(f64),
    Vector([f64; 3]),
}

#[derive(Deserialize)]
#[serde(
    deny_unknown_fields,
    expecting = "a link: a table with `length`, `mass`, `com` and `inertia`"
)]
pub(super) struct RawLink {
    pub(super) length: f64,
    pub(super) mass: f64,
    pub(super) com: f64,
    pub(super) inertia: f64,
}

impl Validator<'_> {
    /// The arm, from `links` or `urdf` (exactly one), with the URDF's limits if it has any.
    pub(super) fn arm(&self, raw: &RawArm, unit: f64) -> Result<LoadedArm, ScenarioError> {
        use Step::Key;
        match (&raw.links, &raw.urdf) {
            (Some(links), None) => {
                for (key, given) in [
                    ("base_link", raw.base_link.is_some()),
                    ("tip_link", raw.tip_link.is_some()),
                    ("packages", raw.packages.is_some()),
                    ("locked", raw.locked.is_some()),
                    ("beyond_tip", raw.beyond_tip.is_some()),
                ] {
                    if given {
                        return Err(self.error(
                            &[Key("arm"), Key(key)],
                            format!(
                                "`{key}` is for a chain of a URDF; this arm is given by `links`"
                            ),
                        ));
                    }
                }
                let gravity = match raw.gravity {
                    None => 0.0,
                    Some(RawGravity::Magnitude(g)) => g,
                    Some(RawGravity::Vector(_)) => {
                        return Err(self.error(
                            &[Key("arm"), Key("gravity")],
                            "a planar arm (`links`) takes gravity as a magnitude along -y; a vector is for URDF arms".into(),
                        ));
                    }
                };
                Ok(LoadedArm {
                    arm: self.planar_arm(links, gravity)?,
                    limits: Vec::new(),
                    visuals: None,
                    dynamics: Vec::new(),
                    locked: Vec::new(),
                    notes: Vec::new(),
                })
            }
            (None, Some(file)) => self.urdf_arm(raw, file, unit),
            (Some(_), Some(_)) => Err(self.error(
                &[Key("arm"), Key("urdf")],
                "give the arm either as `links` or as `urdf`, not both".into(),
            )),
            (None, None) => Err(self.error(
                &[Key("arm")],
                "the arm needs `links` (a planar chain) or `urdf` (a URDF file)".into(),
            )),
        }
    }

    /// The chain of the URDF file `file` (relative to the scenario's folder).
    pub(super) fn urdf_arm(
        &self,
        raw: &RawArm,
        file: &str,
        unit: f64,
    ) -> Result<LoadedArm, ScenarioError> {
        use Step::Key;
        let here = self.path.parent().unwrap_or(Path::new(""));
        let path = here.join(file);
        let whole = |message: String| ScenarioError {
            file: path.clone(),
            line: 0,
            column: 0,
            field: String::new(),
            message,
        };
        let size = std::fs::metadata(&path)
            .map_err(|e| {
                self.error(
                    &[Key("arm"), Key("urdf")],
                    format!("cannot read the URDF {}: {e}", path.display()),
                )
            })?
            .len();
        if size > bounds::MAX_FILE_BYTES {
            return Err(whole(format!(
                "the URDF is {size} bytes, more than the {} armcheck reads",
                bounds::MAX_FILE_BYTES
            )));
        }
        let bytes =
            std::fs::read(&path).map_err(|e| whole(format!("cannot read the file: {e}")))?;
        let text = String::from_utf8(bytes).map_err(|e| {
            whole(format!(
                "the file is not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ))
        })?;
        let options = urdf::ChainOptions {
            base: raw.base_link.clone(),
            tip: raw.tip_link.clone(),
            locked: raw
                .locked
                .iter()
                .flatten()
                .map(|(k, v)| (k.clone(), *v))
                .collect(),
            angle: unit,
            beyond_tip: raw.beyond_tip.unwrap_or_default(),
        };
        let chain = urdf::chain(&text, &options).map_err(|e| {
            // A `locked` entry the URDF refuses is the scenario's field at fault.
            if e.message.starts_with("`locked`") && e.line == 0 {
                return self.error(&[Key("arm"), Key("locked")], e.message.clone());
            }
            ScenarioError {
                file: path.clone(),
                line: e.line,
                column: usize::from(e.line > 0),
                field: e.element,
                message: e.message,
            }
        })?;
        let mut arm = chain.arm;
        arm.gravity = match raw.gravity {
            None => [0.0, 0.0, -9.81],
            Some(RawGravity::Magnitude(g)) => [0.0, 0.0, -g],
            Some(RawGravity::Vector(g)) => g,
        };
        let g = nalgebra::Vector3::from(arm.gravity);
        if !(g.iter().all(|v| v.is_finite()) && g.norm() <= bounds::MAX_GRAVITY) {
            return Err(self.error(
                &[Key("arm"), Key("gravity")],
                format!(
                    "gravity must be finite and of magnitude at most {} m/s^2",
                    format::num(bounds::MAX_GRAVITY)
                ),
            ));
        }
        self.check_inertia(&arm, &[Key("arm"), Key("urdf")])?;
        let packages: Vec<std::path::PathBuf> = raw
            .packages
            .iter()
            .flatten()
            .map(|p| here.join(p))
            .collect();
        let search = crate::model::package::PackagePath::new(
            packages,
            path.parent().unwrap_or(Path::new("")),
        );
        let names = urdf::ArmVisuals::mesh_names(&chain.visuals, &chain.base_visuals);
        let (meshes, mesh_notes) = search.resolve_all(names.iter().map(String::as_str));
        let mut notes = chain.notes;
        notes.extend(mesh_notes);
        let visuals = urdf::ArmVisuals {
            bodies: chain.visuals,
            base: chain.base_visuals,
            meshes,
        };
        Ok(LoadedArm {
            arm,
            limits: chain.limits,
            visuals: Some(visuals),
            dynamics: chain.dynamics,
            locked: chain.locked,
            notes,
        })
    }

    /// A planar arm: every link within [`crate::bounds`], its centre of mass on the link.
    pub(super) fn planar_arm(
        &self,
        raw_links: &[RawLink],
        gravity: f64,
    ) -> Result<Arm, ScenarioError> {
        use Step::{Index, Key};
        if !(gravity.is_finite() && (0.0..=bounds::MAX_GRAVITY).contains(&gravity)) {
            return Err(self.error(
                &[Key("arm"), Key("gravity")],
                format!(
                    "gravity must be a magnitude from 0 to {} m/s^2 (acting along -y), got {}",
                    format::num(bounds::MAX_GRAVITY),
                    format::num(gravity)
                ),
            ));
        }
        if !(1..=bounds::MAX_JOINTS).contains(&raw_links.len()) {
            return Err(self.error(
                &[Key("arm"), Key("links")],
                format!(
                    "the arm needs from 1 to {} links, got {}",
                    bounds::MAX_JOINTS,
                    raw_links.len()
                ),
            ));
        }
        let mut links = Vec::new();
        for (i, l) in raw_links.iter().enumerate() {
            let at = |f| [Key("arm"), Key("links"), Index(i), Key(f)];
            let [lmin, lmax] = bounds::LINK_LENGTH;
            let checks = [
                (
                    "length",
                    l.length,
                    (lmin..=lmax).contains(&l.length),
                    format!(
                        "a length from {} to {} m",
                        format::num(lmin),
                        format::num(lmax)
                    ),
                ),
                (
                    "mass",
                    l.mass,
                    (0.0..=bounds::MAX_MASS).contains(&l.mass),
                    format!(
                        "a mass >= 0 kg (at most {} kg)",
                        format::num(bounds::MAX_MASS)
                    ),
                ),
                (
                    "com",
                    l.com,
                    l.com.abs() <= l.length,
                    format!(
                        "a distance along the link of at most its length {} m (negative: behind the joint)",
                        format::num(l.length)
                    ),
                ),
                (
                    "inertia",
                    l.inertia,
                    (0.0..=bounds::MAX_INERTIA).contains(&l.inertia),
                    format!(
                        "an inertia >= 0 kg m^2 (at most {} kg m^2)",
                        format::num(bounds::MAX_INERTIA)
                    ),
                ),
            ];
            for (field, value, ok, what) in checks {
                if !(ok && value.is_finite()) {
                    return Err(self.error(
                        &at(field),
                        format!("expected {what}, got {}", format::num(value)),
                    ));
                }
            }
            links.push(Link {
                length: l.length,
                mass: l.mass,
                com: l.com,
                inertia: l.inertia,
            });
        }
        let arm = Arm::planar(links, gravity);
        self.check_inertia(&arm, &[Key("arm"), Key("links")])?;
        Ok(arm)
    }

    /// The chain must have some inertia to move (a massless chain has no dynamics).
    pub(super) fn check_inertia(&self, arm: &Arm, at: &[Step]) -> Result<(), ScenarioError> {
        let n = arm.num_joints();
        let m = arm.mass_matrix(&vec![0.0; n]);
        // The first joint whose leading block is singular is the one with nothing of its own
        // to move.
        let singular = (1..=n).find(|&k| m.view((0, 0), (k, k)).clone_owned().cholesky().is_none());
        if let Some(k) = singular {
            return Err(self.error(
                at,
                format!(
                    "the arm has no inertia about joint {k} (\"{}\") at its zero position: every mass it moves lies on its axis with no inertia about it, or only moves as the joints before it do; its motion is undefined",
                    arm.joints[k - 1].name
                ),
            ));
        }
        Ok(())
    }

    /// `[arm] armature`: per joint, kg m² (kg for a prismatic joint), from 0 to
    /// [`bounds::MAX_INERTIA`].
    pub(super) fn armature(
        &self,
        value: &Option<PerJoint>,
        arm: &Arm,
    ) -> Result<Vec<f64>, ScenarioError> {
        use Step::{Index, Key};
        let at = [Key("arm"), Key("armature")];
        let values = self.per_joint(&at, value, arm.num_joints(), 0.0, 1.0)?;
        let max = bounds::MAX_INERTIA;
        if let Some(j) = values
            .iter()
            .position(|v| !(v.is_finite() && (0.0..=max).contains(v)))
        {
            let mut at = at.to_vec();
            if matches!(value, Some(PerJoint::Each(_))) {
                at.push(Index(j));
            }
            let unit = if arm.joints[j].kind == crate::model::JointKind::Prismatic {
                "kg"
            } else {
                "kg m^2"
            };
            return Err(self.error(
                &at,
                format!(
                    "joint {} ({}) armature must be from 0 to {} {unit} (a drive's reflected inertia), got {}",
                    j + 1,
                    arm.joints[j].name,
                    format::num(max),
                    format::num(values[j])
                ),
            ));
        }
        Ok(values)
    }
}
