//! Serial chains from URDF: the joints from a base link to a tip link, as an [`Arm`].
//!
//! Parsed by `urdf-rs`. The chain is the path of joints from `base_link` (default: the tree's
//! root) to `tip_link` (default: the one leaf, when the tree does not branch). Revolute,
//! continuous and prismatic joints are the chain's joints, in order from the base; a fixed
//! joint is folded into its parent: its child's frame becomes part of the next joint's origin
//! (or of the tip), its child's inertia is added to the body it is fixed to (parallel-axis
//! theorem), and so is every link fixed to a link of the chain off the path. Floating, planar
//! and spherical joints, mimic joints and a branch with a moving joint between base and tip
//! are errors naming the element and its line. What the chain ignores: collision geometry,
//! `<dynamics>`, `<safety_controller>`, `<calibration>`, transmissions and anything beyond
//! the tip.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::bounds;
use crate::model::{Arm, Body, Joint, JointKind, array, matrix};

/// Why a URDF does not give a chain: the element at fault, its line, and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct UrdfError {
    /// 1-based line of the element, 0 when unknown.
    pub line: usize,
    /// The element, as `joint "elbow"` or `link "forearm"`; empty for the whole file.
    pub element: String,
    /// What is wrong.
    pub message: String,
}

/// What the URDF says of one joint's limits; `None` where it sets none.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UrdfLimits {
    /// Lower and upper position (rad or m).
    pub position: Option<[f64; 2]>,
    /// Velocity (rad/s or m/s).
    pub velocity: Option<f64>,
    /// Effort (N m or N).
    pub effort: Option<f64>,
}

/// A shape of the URDF's visual geometry.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A box of these side lengths (m), centred on its pose.
    Box([f64; 3]),
    /// A cylinder along its pose's z axis (radius, length; m).
    Cylinder(f64, f64),
    /// A sphere (radius, m).
    Sphere(f64),
    /// A mesh file as written in the URDF, with its scale.
    Mesh(String, [f64; 3]),
}

/// One visual of a body: its shape, pose in the body's frame and colour (RGBA, 0-1).
#[derive(Clone, Debug, PartialEq)]
pub struct Visual {
    /// The shape.
    pub shape: Shape,
    /// Pose in the body's frame.
    pub pose: Isometry3<f64>,
    /// Colour, when the URDF gives one.
    pub rgba: Option<[f64; 4]>,
}

/// What the recordings draw of a URDF arm: every body's visuals and the folder mesh files are
/// looked up in.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmVisuals {
    /// Per joint, its body's visuals in the body's frame.
    pub bodies: Vec<Vec<Visual>>,
    /// The base's visuals, in the base frame.
    pub base: Vec<Visual>,
    /// The URDF file's folder.
    pub dir: std::path::PathBuf,
}

impl ArmVisuals {
    /// The file a mesh `filename` of the URDF names, if it is there: a path relative to the
    /// URDF's folder, a `file://` path, or a `package://NAME/rest` found as `rest` in the URDF's
    /// folder or one of its two parents.
    pub fn mesh_file(&self, filename: &str) -> Option<std::path::PathBuf> {
        let candidates: Vec<std::path::PathBuf> =
            if let Some(rest) = filename.strip_prefix("package://") {
                let rest = rest.split_once('/').map_or("", |(_, r)| r);
                let mut dirs = vec![self.dir.clone()];
                if let Some(p) = self.dir.parent() {
                    dirs.push(p.to_path_buf());
                    if let Some(pp) = p.parent() {
                        dirs.push(pp.to_path_buf());
                    }
                }
                dirs.into_iter().map(|d| d.join(rest)).collect()
            } else if let Some(abs) = filename.strip_prefix("file://") {
                vec![std::path::PathBuf::from(abs)]
            } else {
                vec![self.dir.join(filename)]
            };
        candidates.into_iter().find(|p| {
            std::fs::metadata(p)
                .is_ok_and(|m| m.is_file() && m.len() <= crate::bounds::MAX_MESH_BYTES)
        })
    }
}

/// The chain of a URDF.
#[derive(Clone, Debug)]
pub struct UrdfChain {
    /// The arm.
    pub arm: Arm,
    /// Per joint, its limits.
    pub limits: Vec<UrdfLimits>,
    /// Per joint, its body's visuals (of the links folded into it too).
    pub visuals: Vec<Vec<Visual>>,
    /// Visuals of the base and the links fixed to it, in the base frame.
    pub base_visuals: Vec<Visual>,
}

/// The 1-based line of the `<tag ... name="name"` element in `text`, 0 if not found.
pub fn element_line(text: &str, tag: &str, name: &str) -> usize {
    let open = format!("<{tag}");
    let mut from = 0;
    while let Some(at) = text[from..].find(&open) {
        let start = from + at;
        from = start + open.len();
        let rest = &text[from..];
        if !rest.starts_with(|c: char| c.is_whitespace()) {
            continue;
        }
        let end = rest.find('>').unwrap_or(rest.len());
        let attrs = &rest[..end];
        if [format!("name=\"{name}\""), format!("name='{name}'")]
            .iter()
            .any(|a| attrs.contains(a.as_str()))
        {
            return text[..start].matches('\n').count() + 1;
        }
    }
    0
}

/// Where a URDF that urdf-rs refuses goes wrong, when it can be told (urdf-rs's messages have
/// no line): XML that is not well-formed, a numeric attribute that is not the numbers it must
/// be, a joint type that does not exist, or a `<limit>` without the velocity URDF 1.0 requires.
/// The first such place in the file, or `None` for the reader's own message.
fn locate_parse_error(text: &str) -> Option<UrdfError> {
    let doc = match roxmltree::Document::parse(text) {
        Ok(doc) => doc,
        Err(e) => {
            return Some(UrdfError {
                line: e.pos().row as usize,
                element: String::new(),
                message: format!("not well-formed XML: {e}"),
            });
        }
    };
    const INERTIA: [(&str, usize); 6] = [
        ("ixx", 1),
        ("ixy", 1),
        ("ixz", 1),
        ("iyy", 1),
        ("iyz", 1),
        ("izz", 1),
    ];
    const JOINT_TYPES: [&str; 7] = [
        "revolute",
        "continuous",
        "prismatic",
        "fixed",
        "floating",
        "planar",
        "spherical",
    ];
    let version_1_2 = doc
        .root_element()
        .attribute("version")
        .and_then(|v| v.trim().parse::<f64>().ok())
        .is_some_and(|v| v >= 1.2);
    // Simulator extensions may hold elements of the same names that the reader never reads.
    let read = |n: &roxmltree::Node| {
        n.is_element()
            && !n
                .ancestors()
                .any(|a| matches!(a.tag_name().name(), "gazebo" | "transmission"))
    };
    for node in doc.descendants().filter(read) {
        let tag = node.tag_name().name();
        let numbers: &[(&str, usize)] = match tag {
            "origin" => &[("xyz", 3), ("rpy", 3)],
            "axis" => &[("xyz", 3)],
            "limit" => &[("lower", 1), ("upper", 1), ("effort", 1), ("velocity", 1)],
            "mass" => &[("value", 1)],
            "inertia" => &INERTIA,
            "box" => &[("size", 3)],
            "cylinder" | "capsule" => &[("radius", 1), ("length", 1)],
            "sphere" => &[("radius", 1)],
            "mesh" => &[("scale", 3)],
            "color" => &[("rgba", 4)],
            _ => &[],
        };
        let wrong = numbers.iter().find_map(|&(attr, count)| {
            let value = node.attribute(attr)?;
            let parts: Vec<&str> = value.split_whitespace().collect();
            (parts.len() != count || parts.iter().any(|p| p.parse::<f64>().is_err())).then(|| {
                let what = if count == 1 {
                    "a number".to_string()
                } else {
                    format!("{count} numbers")
                };
                format!("<{tag}> {attr}=\"{value}\" must be {what}")
            })
        });
        let wrong = wrong.or_else(|| match tag {
            "joint" => {
                let kind = node.attribute("type").unwrap_or("");
                (!JOINT_TYPES.contains(&kind)).then(|| {
                    format!(
                        "type=\"{kind}\" is not a URDF joint type ({})",
                        JOINT_TYPES.join(", ")
                    )
                })
            }
            "limit" if !version_1_2 && node.attribute("velocity").is_none() => {
                Some("<limit> needs a velocity (URDF before 1.2)".to_string())
            }
            _ => None,
        });
        if let Some(message) = wrong {
            // Named after the joint or link it is in.
            let owner = node
                .ancestors()
                .find(|a| matches!(a.tag_name().name(), "joint" | "link"))
                .map(|a| {
                    format!(
                        "{} \"{}\"",
                        a.tag_name().name(),
                        a.attribute("name").unwrap_or("")
                    )
                })
                .unwrap_or_default();
            return Some(UrdfError {
                line: doc.text_pos_at(node.range().start).row as usize,
                element: owner,
                message,
            });
        }
    }
    None
}

fn isometry(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = pose.xyz.0;
    let [r, p, yaw] = pose.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_euler_angles(r, p, yaw)),
    )
}

struct Loader<'a> {
    text: &'a str,
    robot: urdf_rs::Robot,
}

impl Loader<'_> {
    fn err(&self, tag: &str, name: &str, message: String) -> UrdfError {
        UrdfError {
            line: element_line(self.text, tag, name),
            element: format!("{tag} \"{name}\""),
            message,
        }
    }

    fn link(&self, name: &str) -> Option<&urdf_rs::Link> {
        self.robot.links.iter().find(|l| l.name == name)
    }

    /// The joints whose parent is `link`.
    fn children(&self, link: &str) -> impl Iterator<Item = &urdf_rs::Joint> {
        self.robot
            .joints
            .iter()
            .filter(move |j| j.parent.link == link)
    }

    fn parent_joint(&self, link: &str) -> Option<&urdf_rs::Joint> {
        self.robot.joints.iter().find(|j| j.child.link == link)
    }

    /// A link's mass properties in its own frame, checked.
    fn mass(&self, link: &urdf_rs::Link) -> Result<Body, UrdfError> {
        let inertial = &link.inertial;
        let m = inertial.mass.value;
        let i = &inertial.inertia;
        let values = [m, i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz];
        let pose = isometry(&inertial.origin);
        let finite = values.iter().all(|v| v.is_finite())
            && pose.translation.vector.iter().all(|v| v.is_finite())
            && inertial.origin.rpy.0.iter().all(|v| v.is_finite());
        if !finite || !(0.0..=bounds::MAX_MASS).contains(&m) {
            return Err(self.err(
                "link",
                &link.name,
                format!(
                    "<inertial> needs finite values and a mass from 0 to {} kg, got mass {}",
                    crate::format::num(bounds::MAX_MASS),
                    crate::format::num(m)
                ),
            ));
        }
        let tensor = Matrix3::new(
            i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
        );
        let scale = tensor.abs().max();
        let eigen = tensor.symmetric_eigenvalues();
        // Positive semi-definite (up to rounding of the given digits). The triangle inequality
        // of principal moments is not required: published sets break it (Armstrong, Khatib
        // and Burdick's PUMA 560 link 3), and the dynamics are defined without it.
        let slack = 1e-9 * scale;
        if scale > bounds::MAX_INERTIA || eigen.iter().any(|&e| e < -slack) {
            return Err(self.err(
                "link",
                &link.name,
                format!(
                    "<inertia> is not an inertia tensor (principal moments {}, {}, {} kg m^2: each must be >= 0, at most {} kg m^2)",
                    crate::format::num(eigen[0]),
                    crate::format::num(eigen[1]),
                    crate::format::num(eigen[2]),
                    crate::format::num(bounds::MAX_INERTIA)
                ),
            ));
        }
        let rot = pose.rotation.to_rotation_matrix();
        Ok(Body {
            mass: m,
            com: pose.translation.vector.into(),
            inertia: array(rot.matrix() * tensor * rot.matrix().transpose()),
        })
    }

    fn visuals(&self, link: &urdf_rs::Link, at: &Isometry3<f64>) -> Vec<Visual> {
        link.visual
            .iter()
            .filter_map(|v| {
                let shape = match &v.geometry {
                    urdf_rs::Geometry::Box { size } => Shape::Box(size.0),
                    urdf_rs::Geometry::Cylinder { radius, length } => {
                        Shape::Cylinder(*radius, *length)
                    }
                    urdf_rs::Geometry::Capsule { radius, length } => {
                        Shape::Cylinder(*radius, *length)
                    }
                    urdf_rs::Geometry::Sphere { radius } => Shape::Sphere(*radius),
                    urdf_rs::Geometry::Mesh { filename, scale } => {
                        Shape::Mesh(filename.clone(), scale.map_or([1.0; 3], |s| s.0))
                    }
                };
                // A size is at most a link's longest (m); a mesh's scale is a factor of that size.
                let size = |x: &f64| (0.0..=bounds::LINK_LENGTH[1]).contains(x);
                let sizes_ok = match &shape {
                    Shape::Box(s) => s.iter().all(size),
                    Shape::Cylinder(r, l) => size(r) && size(&l.abs()),
                    Shape::Sphere(r) => size(r),
                    Shape::Mesh(_, s) => s.iter().all(|x| size(&x.abs())),
                };
                let pose = at * isometry(&v.origin);
                let pose_ok = pose.translation.vector.iter().all(|x| x.is_finite())
                    && pose.rotation.coords.iter().all(|x| x.is_finite());
                let rgba = v
                    .material
                    .as_ref()
                    .and_then(|m| m.color.as_ref())
                    .map(|c| c.rgba.0)
                    .or_else(|| {
                        // A named material defined at the top level.
                        let name = &v.material.as_ref()?.name;
                        let m = self.robot.materials.iter().find(|m| &m.name == name)?;
                        m.color.as_ref().map(|c| c.rgba.0)
                    })
                    .filter(|c| c.iter().all(|x| x.is_finite()));
                (sizes_ok && pose_ok).then_some(Visual { shape, pose, rgba })
            })
            .collect()
    }

    /// The links fixed (through fixed joints only) to `link`, each with its pose in `link`'s
    /// frame, `link` itself first.
    fn fixed_subtree(&self, link: &str) -> Vec<(&urdf_rs::Link, Isometry3<f64>)> {
        let mut out = Vec::new();
        let mut stack = vec![(link.to_string(), Isometry3::identity())];
        while let Some((name, pose)) = stack.pop() {
            if let Some(l) = self.link(&name) {
                out.push((l, pose));
            }
            for j in self.children(&name) {
                if j.joint_type == urdf_rs::JointType::Fixed {
                    stack.push((j.child.link.clone(), pose * isometry(&j.origin)));
                }
            }
        }
        out
    }
}

/// The chain of the URDF `text` from `base` to `tip` (link names; defaults as in the module
/// documentation).
pub fn chain(text: &str, base: Option<&str>, tip: Option<&str>) -> Result<UrdfChain, UrdfError> {
    let whole = |message: String| UrdfError {
        line: 0,
        element: String::new(),
        message,
    };
    let parsed = std::panic::catch_unwind(|| urdf_rs::read_from_string(text))
        .map_err(|_| whole("the URDF reader failed on this file (not a URDF?)".into()))?;
    let robot = parsed.map_err(|e| match locate_parse_error(text) {
        Some(mut located) => {
            located.message = format!("{} (the URDF reader says: {e})", located.message);
            located
        }
        None => whole(format!("not a valid URDF: {e}")),
    })?;
    let loader = Loader { text, robot };
    let l = &loader;
    if l.robot.links.is_empty() {
        return Err(whole("the URDF has no <link>".into()));
    }
    for (i, link) in l.robot.links.iter().enumerate() {
        if l.robot.links[..i].iter().any(|o| o.name == link.name) {
            return Err(l.err("link", &link.name, "a second link of this name".into()));
        }
    }
    for (i, joint) in l.robot.joints.iter().enumerate() {
        if l.robot.joints[..i].iter().any(|o| o.name == joint.name) {
            return Err(l.err("joint", &joint.name, "a second joint of this name".into()));
        }
        for end in [&joint.parent.link, &joint.child.link] {
            if l.link(end).is_none() {
                return Err(l.err(
                    "joint",
                    &joint.name,
                    format!("names link \"{end}\", which the URDF does not define"),
                ));
            }
        }
        if l.robot.joints[..i]
            .iter()
            .any(|o| o.child.link == joint.child.link)
        {
            return Err(l.err(
                "joint",
                &joint.name,
                format!(
                    "link \"{}\" is the child of a second joint: not a tree",
                    joint.child.link
                ),
            ));
        }
    }
    let base = match base {
        Some(b) => {
            if l.link(b).is_none() {
                return Err(whole(format!(
                    "base_link \"{b}\" is not a link of the URDF"
                )));
            }
            b.to_string()
        }
        None => {
            let roots: Vec<&str> = l
                .robot
                .links
                .iter()
                .filter(|k| l.parent_joint(&k.name).is_none())
                .map(|k| k.name.as_str())
                .collect();
            match roots.as_slice() {
                [one] => one.to_string(),
                _ => {
                    return Err(whole(format!(
                        "the URDF has {} root links ({}); name the chain's base with `base_link`",
                        roots.len(),
                        roots.join(", ")
                    )));
                }
            }
        }
    };
    // The path of joints from base to tip, base first.
    let mut path: Vec<&urdf_rs::Joint> = Vec::new();
    match tip {
        Some(t) => {
            if l.link(t).is_none() {
                return Err(whole(format!("tip_link \"{t}\" is not a link of the URDF")));
            }
            let mut at = t.to_string();
            // A tree has no cycle, but a hostile file can have one: bound the walk.
            while at != base {
                let Some(j) = l.parent_joint(&at) else {
                    return Err(whole(format!(
                        "tip_link \"{t}\" is not below base_link \"{base}\""
                    )));
                };
                if path.len() > l.robot.joints.len() {
                    return Err(l.err("joint", &j.name, "the joints form a cycle".into()));
                }
                path.push(j);
                at = j.parent.link.clone();
            }
            path.reverse();
        }
        None => {
            let mut at = base.clone();
            loop {
                let moving: Vec<&urdf_rs::Joint> = l.children(&at).collect();
                let next = match moving.as_slice() {
                    [] => break,
                    [one] => *one,
                    many => {
                        // Several children: the chain continues only if all but one are fixed
                        // leaves hanging off it (folded in below).
                        let onward: Vec<&&urdf_rs::Joint> = many
                            .iter()
                            .filter(|j| {
                                j.joint_type != urdf_rs::JointType::Fixed
                                    || l.children(&j.child.link).next().is_some()
                            })
                            .collect();
                        match onward.as_slice() {
                            [one] => **one,
                            [] => break,
                            _ => {
                                return Err(l.err(
                                    "link",
                                    &at,
                                    format!(
                                        "the tree branches here (joints {}); name the chain's end with `tip_link`",
                                        many.iter().map(|j| format!("\"{}\"", j.name)).collect::<Vec<_>>().join(", ")
                                    ),
                                ));
                            }
                        }
                    }
                };
                if path.len() > l.robot.joints.len() {
                    return Err(l.err("joint", &next.name, "the joints form a cycle".into()));
                }
                path.push(next);
                at = next.child.link.clone();
            }
        }
    }
    // Every joint on the path, and every moving joint hanging off it, must be one we model.
    for j in &path {
        use urdf_rs::JointType as T;
        match j.joint_type {
            T::Revolute | T::Continuous | T::Prismatic | T::Fixed => {}
            T::Floating | T::Planar | T::Spherical => {
                return Err(l.err(
                    "joint",
                    &j.name,
                    format!(
                        "type {:?} is not supported (revolute, continuous, prismatic and fixed joints are)",
                        j.joint_type
                    )
                    .to_lowercase(),
                ));
            }
        }
        if j.mimic.is_some() {
            return Err(l.err("joint", &j.name, "mimic joints are not supported".into()));
        }
        let origin_ok = j
            .origin
            .xyz
            .0
            .iter()
            .chain(&j.origin.rpy.0)
            .all(|v| v.is_finite())
            && j.origin
                .xyz
                .0
                .iter()
                .all(|v| v.abs() <= bounds::LINK_LENGTH[1]);
        if !origin_ok {
            return Err(l.err(
                "joint",
                &j.name,
                format!(
                    "<origin> needs finite values, offsets of at most {} m",
                    crate::format::num(bounds::LINK_LENGTH[1])
                ),
            ));
        }
    }
    let on_path = |name: &str| path.iter().any(|j| j.name == name);
    for j in &path {
        for side in l.children(&j.parent.link) {
            if !on_path(&side.name) && side.joint_type != urdf_rs::JointType::Fixed {
                return Err(l.err(
                    "joint",
                    &side.name,
                    format!(
                        "moves a branch off the chain at link \"{}\": a branching tree is not a serial chain (choose base_link and tip_link on one branch)",
                        j.parent.link
                    ),
                ));
            }
        }
    }
    let actuated = path
        .iter()
        .filter(|j| j.joint_type != urdf_rs::JointType::Fixed)
        .count();
    if !(1..=bounds::MAX_JOINTS).contains(&actuated) {
        return Err(whole(format!(
            "the chain from \"{base}\" needs from 1 to {} revolute, continuous or prismatic joints, has {actuated}",
            bounds::MAX_JOINTS
        )));
    }

    // Walk the path: `pending` is the frame reached since the last moving joint's body.
    let mut joints: Vec<Joint> = Vec::new();
    let mut limits = Vec::new();
    let mut visuals: Vec<Vec<Visual>> = Vec::new();
    let mut base_visuals = Vec::new();
    let mut pending = Isometry3::identity();
    // The base and what is fixed to it carry no dynamics; their visuals are drawn.
    for (link, pose) in l.fixed_subtree(&base) {
        base_visuals.extend(l.visuals(link, &pose));
    }
    for j in &path {
        let origin = pending * isometry(&j.origin);
        if j.joint_type == urdf_rs::JointType::Fixed {
            pending = origin;
            continue;
        }
        let raw = j.axis.xyz.0;
        let norm = Vector3::from(raw).norm();
        if !(norm.is_finite() && norm > 1e-9) {
            return Err(l.err(
                "joint",
                &j.name,
                "<axis> must be a finite, non-zero vector".into(),
            ));
        }
        let axis: [f64; 3] = if raw.iter().filter(|&&v| v != 0.0).count() == 1 && norm == 1.0 {
            raw
        } else {
            (Vector3::from(raw) / norm).into()
        };
        let kind = if j.joint_type == urdf_rs::JointType::Prismatic {
            JointKind::Prismatic
        } else {
            JointKind::Revolute
        };
        // The body: the child link and everything fixed to it (not the chain's next joint).
        let mut body = Body::NONE;
        let mut body_visuals = Vec::new();
        for (link, pose) in l.fixed_subtree(&j.child.link) {
            body = body.with(&l.mass(link)?, &pose);
            body_visuals.extend(l.visuals(link, &pose));
        }
        // Symmetric up to the rounding of the rotations; make it exactly so.
        let inertia = matrix(body.inertia);
        body.inertia = array((inertia + inertia.transpose()) * 0.5);
        let rotation = origin.rotation.to_rotation_matrix().into_inner();
        let rotation = (rotation != Matrix3::identity()).then(|| array(rotation));
        joints.push(Joint {
            name: j.name.clone(),
            kind,
            rotation,
            translation: origin.translation.vector.into(),
            axis,
            body,
            armature: 0.0,
        });
        visuals.push(body_visuals);
        limits.push(joint_limits(l, j, kind)?);
        pending = Isometry3::identity();
    }
    // Links fixed beyond the last moving joint were folded into its body; the tip is where
    // the path ends.
    let tip = pending.translation.vector.into();
    Ok(UrdfChain {
        arm: Arm {
            joints,
            tip,
            gravity: [0.0, 0.0, -9.81],
            planar: None,
        },
        limits,
        visuals,
        base_visuals,
    })
}

/// What a joint's `<limit>` says, in SI. Velocity and effort: 0 (the pre-1.2 default of an
/// omitted value) and +inf (URDF 1.2's) set none, anything else must lie in
/// [`bounds::LIMIT_RANGE`]. Position (not for a continuous joint): lower < upper, each within
/// [`bounds::MAX_ANGLE`] of zero, set the limits; 0 and 0 (the pre-1.2 default of omitted
/// values) set none, and so do a lower and an upper both beyond that range (URDF 1.2's -inf
/// and inf, or "no limit" written as a huge number: no plan can reach them). Anything else
/// (NaN, a negative velocity or effort, one side only, lower at or above upper) is an error
/// naming the joint: a limit the file means is never silently dropped.
fn joint_limits(
    l: &Loader<'_>,
    j: &urdf_rs::Joint,
    kind: JointKind,
) -> Result<UrdfLimits, UrdfError> {
    use crate::limits::Quantity::{Torque, Velocity};
    let lim = &j.limit;
    let num = crate::format::num;
    let err = |message: String| l.err("joint", &j.name, message);
    let prismatic = kind == JointKind::Prismatic;
    let rate_or_force = |name: &str, v: f64, unit: &str| -> Result<Option<f64>, UrdfError> {
        let [lo, hi] = bounds::LIMIT_RANGE;
        if v == 0.0 || v == f64::INFINITY {
            Ok(None)
        } else if (lo..=hi).contains(&v) {
            Ok(Some(v))
        } else {
            Err(err(format!(
                "<limit> {name} {} {unit} must be from {} to {} (0 or inf for none)",
                num(v),
                num(lo),
                num(hi)
            )))
        }
    };
    let velocity = rate_or_force("velocity", lim.velocity, Velocity.unit_for(prismatic))?;
    let effort = rate_or_force("effort", lim.effort, Torque.unit_for(prismatic))?;
    let (lower, upper) = (lim.lower, lim.upper);
    let max = bounds::MAX_ANGLE;
    let unit = if prismatic { "m" } else { "rad" };
    let within = |v: f64| v.abs() <= max;
    let position = if j.joint_type == urdf_rs::JointType::Continuous
        || (lower == 0.0 && upper == 0.0)
        || (lower <= -max && upper >= max)
    {
        None
    } else if within(lower) && within(upper) && lower < upper {
        Some([lower, upper])
    } else {
        let why = if lower.is_nan() || upper.is_nan() {
            "must be numbers".to_string()
        } else if lower > upper {
            "are the wrong way round (lower must be below upper)".to_string()
        } else if lower == upper {
            "leave the joint no motion (a joint that cannot move is a fixed joint)".to_string()
        } else {
            format!(
                "must both lie within {m} {unit} of zero, or lie below -{m} and above {m} (no limit); a limit on one side only is not supported",
                m = num(max)
            )
        };
        return Err(err(format!(
            "<limit> lower {} and upper {} {why}",
            num(lower),
            num(upper)
        )));
    };
    Ok(UrdfLimits {
        position,
        velocity,
        effort,
    })
}
