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

use std::collections::HashMap;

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

/// What the recordings draw of a URDF arm: every body's visuals and where their mesh files
/// are.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmVisuals {
    /// Per joint, its body's visuals in the body's frame.
    pub bodies: Vec<Vec<Visual>>,
    /// The base's visuals, in the base frame.
    pub base: Vec<Visual>,
    /// Each mesh file name of the URDF that was found, and where
    /// ([`crate::model::package`]).
    pub meshes: std::collections::BTreeMap<String, std::path::PathBuf>,
}

impl ArmVisuals {
    /// The file a mesh `filename` of the URDF names, if it was found.
    pub fn mesh_file(&self, filename: &str) -> Option<std::path::PathBuf> {
        self.meshes.get(filename).cloned()
    }

    /// Every mesh file name the visuals use, in order.
    pub fn mesh_names(bodies: &[Vec<Visual>], base: &[Visual]) -> Vec<String> {
        bodies
            .iter()
            .flatten()
            .chain(base)
            .filter_map(|v| match &v.shape {
                Shape::Mesh(f, _) => Some(f.clone()),
                _ => None,
            })
            .collect()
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
    /// Per joint, its `<dynamics>` damping (N m s/rad or N s/m) and friction (N m or N).
    pub dynamics: Vec<[f64; 2]>,
    /// The moving joints off the chain, locked.
    pub locked: Vec<LockedJoint>,
    /// What was locked, folded and ignored, for people.
    pub notes: Vec<String>,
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
    /// Index of each link by name (the first of a name).
    links: HashMap<String, usize>,
    /// Indices of the joints whose parent is each link, in file order.
    children: HashMap<String, Vec<usize>>,
    /// Index of the (first) joint whose child is each link.
    parents: HashMap<String, usize>,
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
        self.links.get(name).map(|&i| &self.robot.links[i])
    }

    /// The joints whose parent is `link`, in file order.
    fn children(&self, link: &str) -> impl Iterator<Item = &urdf_rs::Joint> {
        self.children
            .get(link)
            .into_iter()
            .flatten()
            .map(|&i| &self.robot.joints[i])
    }

    fn parent_joint(&self, link: &str) -> Option<&urdf_rs::Joint> {
        self.parents.get(link).map(|&i| &self.robot.joints[i])
    }

    /// A joint's unit axis, checked: finite and not zero; a unit coordinate axis is kept as
    /// written (the dynamics take its two-component rotation).
    fn axis(&self, j: &urdf_rs::Joint) -> Result<[f64; 3], UrdfError> {
        let raw = j.axis.xyz.0;
        let norm = Vector3::from(raw).norm();
        if !(norm.is_finite() && norm > 1e-9) {
            return Err(self.err(
                "joint",
                &j.name,
                "<axis> must be a finite, non-zero vector".into(),
            ));
        }
        Ok(
            if raw.iter().filter(|&&v| v != 0.0).count() == 1 && norm == 1.0 {
                raw
            } else {
                (Vector3::from(raw) / norm).into()
            },
        )
    }

    /// A joint's origin, checked: finite, offsets within a link's longest.
    fn origin(&self, j: &urdf_rs::Joint) -> Result<Isometry3<f64>, UrdfError> {
        let o = &j.origin;
        let ok = o.xyz.0.iter().chain(&o.rpy.0).all(|v| v.is_finite())
            && o.xyz.0.iter().all(|v| v.abs() <= bounds::LINK_LENGTH[1]);
        if !ok {
            return Err(self.err(
                "joint",
                &j.name,
                format!(
                    "<origin> needs finite values, offsets of at most {} m",
                    crate::format::num(bounds::LINK_LENGTH[1])
                ),
            ));
        }
        Ok(isometry(o))
    }

    /// Whether a moving joint lies anywhere below `link` (bounded: a hostile file may loop).
    fn moves_below(&self, link: &str) -> bool {
        let mut stack = vec![link.to_string()];
        let mut seen = 0;
        while let Some(at) = stack.pop() {
            seen += 1;
            if seen > self.robot.links.len() {
                return false;
            }
            for j in self.children(&at) {
                if j.joint_type != urdf_rs::JointType::Fixed {
                    return true;
                }
                stack.push(j.child.link.clone());
            }
        }
        false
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
}

/// The chain of the URDF `text` cut as `options` say (defaults as in the module
/// documentation).
pub fn chain(text: &str, options: &ChainOptions) -> Result<UrdfChain, UrdfError> {
    let (base, tip) = (options.base.as_deref(), options.tip.as_deref());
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
    // Every lookup below is by name: index the tree once (a 4 MiB file holds tens of
    // thousands of elements, and a scan per lookup would be quadratic).
    let err = |tag: &str, name: &str, message: String| UrdfError {
        line: element_line(text, tag, name),
        element: format!("{tag} \"{name}\""),
        message,
    };
    if robot.links.is_empty() {
        return Err(whole("the URDF has no <link>".into()));
    }
    let mut links = HashMap::new();
    for (i, link) in robot.links.iter().enumerate() {
        if links.insert(link.name.clone(), i).is_some() {
            return Err(err("link", &link.name, "a second link of this name".into()));
        }
    }
    let mut joint_names = std::collections::HashSet::new();
    let mut parents: HashMap<String, usize> = HashMap::new();
    let mut children: HashMap<String, Vec<usize>> = HashMap::new();
    for (i, joint) in robot.joints.iter().enumerate() {
        if !joint_names.insert(joint.name.as_str()) {
            return Err(err(
                "joint",
                &joint.name,
                "a second joint of this name".into(),
            ));
        }
        for end in [&joint.parent.link, &joint.child.link] {
            if !links.contains_key(end) {
                return Err(err(
                    "joint",
                    &joint.name,
                    format!("names link \"{end}\", which the URDF does not define"),
                ));
            }
        }
        if parents.insert(joint.child.link.clone(), i).is_some() {
            return Err(err(
                "joint",
                &joint.name,
                format!(
                    "link \"{}\" is the child of a second joint: not a tree",
                    joint.child.link
                ),
            ));
        }
        children
            .entry(joint.parent.link.clone())
            .or_default()
            .push(i);
    }
    let loader = Loader {
        text,
        robot,
        links,
        children,
        parents,
    };
    let l = &loader;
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
            // Onward along the one child whose subtree has a moving joint; fixed leaves fold.
            let mut at = base.clone();
            loop {
                let onward: Vec<&urdf_rs::Joint> = l
                    .children(&at)
                    .filter(|j| {
                        j.joint_type != urdf_rs::JointType::Fixed || l.moves_below(&j.child.link)
                    })
                    .collect();
                let next = match onward.as_slice() {
                    // Nothing moves below: on along a lone child, or the one child that has
                    // children of its own (fixed leaves beside it fold).
                    [] => {
                        let all: Vec<&urdf_rs::Joint> = l.children(&at).collect();
                        let deeper: Vec<&urdf_rs::Joint> = all
                            .iter()
                            .copied()
                            .filter(|j| l.children(&j.child.link).next().is_some())
                            .collect();
                        match (all.as_slice(), deeper.as_slice()) {
                            ([one], _) | (_, [one]) => *one,
                            _ => break,
                        }
                    }
                    [one] => *one,
                    many => {
                        let advice = if path.is_empty() {
                            "name the chain's end with `tip_link` (the other branches are then locked and, hanging off the base, ignored)".to_string()
                        } else {
                            format!(
                                "name the chain's end with `tip_link` (tip_link = \"{at}\" keeps them all, locked, as payload)"
                            )
                        };
                        return Err(l.err(
                            "link",
                            &at,
                            format!(
                                "the tree branches here into {} parts that move (joints {}); {advice}",
                                many.len(),
                                many.iter().map(|j| format!("\"{}\"", j.name)).collect::<Vec<_>>().join(", ")
                            ),
                        ));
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
    // Every joint on the path must be one we model.
    for j in &path {
        use urdf_rs::JointType as T;
        match j.joint_type {
            T::Revolute | T::Continuous | T::Prismatic | T::Fixed => {}
            T::Floating | T::Planar | T::Spherical => {
                return Err(l.err(
                    "joint",
                    &j.name,
                    format!(
                        "type {:?} is not supported on the chain (revolute, continuous, prismatic and fixed joints are)",
                        j.joint_type
                    )
                    .to_lowercase(),
                ));
            }
        }
        if j.mimic.is_some() {
            return Err(l.err(
                "joint",
                &j.name,
                "mimic joints are not supported on the chain".into(),
            ));
        }
    }
    let actuated: Vec<&urdf_rs::Joint> = path
        .iter()
        .copied()
        .filter(|j| j.joint_type != urdf_rs::JointType::Fixed)
        .collect();
    if !(1..=bounds::MAX_JOINTS).contains(&actuated.len()) {
        return Err(whole(format!(
            "the chain from \"{base}\" needs from 1 to {} revolute, continuous or prismatic joints, has {}",
            bounds::MAX_JOINTS,
            actuated.len()
        )));
    }
    let tip_link = path.last().map_or(base.clone(), |j| j.child.link.clone());
    let folder = Folder {
        l,
        chain: actuated.iter().map(|j| j.name.as_str()).collect(),
        tip: &tip_link,
        options,
    };
    for (name, _) in &options.locked {
        folder.check_lock_request(name, &base)?;
    }

    // The base and what hangs off it carry no dynamics; their visuals are drawn.
    let base_segment = folder.segment(&base, Place::Base)?;
    let mut locked = base_segment.locked;
    let base_visuals = base_segment.visuals;
    let mut joints: Vec<Joint> = Vec::new();
    let mut limits = Vec::new();
    let mut visuals: Vec<Vec<Visual>> = Vec::new();
    let mut dynamics = Vec::new();
    // `pending`: the frame reached since the last moving joint's body (fixed joints on the path).
    let mut pending = Isometry3::identity();
    for j in &path {
        let origin = pending * l.origin(j)?;
        if j.joint_type == urdf_rs::JointType::Fixed {
            pending = origin;
            continue;
        }
        let axis = l.axis(j)?;
        let kind = if j.joint_type == urdf_rs::JointType::Prismatic {
            JointKind::Prismatic
        } else {
            JointKind::Revolute
        };
        // The body: the child link and everything that moves with it (fixed links, locked
        // branches, what lies past the tip), not the chain's next joint.
        let segment = folder.segment(&j.child.link, Place::Body(joints.len()))?;
        let mut body = segment.body;
        // Symmetric up to the rounding of the rotations; make it exactly so.
        let inertia = matrix(body.inertia);
        body.inertia = array((inertia + inertia.transpose()) * 0.5);
        locked.extend(segment.locked);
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
        visuals.push(segment.visuals);
        limits.push(joint_limits(l, j, kind)?);
        dynamics.push(joint_dynamics(l, j)?);
        pending = Isometry3::identity();
    }
    // Links fixed beyond the last moving joint were folded into its body; the tip is where
    // the path ends.
    let tip = pending.translation.vector.into();
    let arm = Arm {
        joints,
        tip,
        gravity: [0.0, 0.0, -9.81],
        planar: None,
    };
    let notes = lock_notes(&arm, &locked, &tip_link, options.beyond_tip);
    Ok(UrdfChain {
        arm,
        limits,
        visuals,
        base_visuals,
        dynamics,
        locked,
        notes,
    })
}

/// How bodies behind moving joints past the tip enter the chain (`[arm] beyond_tip`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BeyondTip {
    /// Locked at their stated position and folded rigidly into the last body (a gripper's
    /// fingers are payload).
    #[default]
    Fold,
    /// Left out of the dynamics (drawn, carrying no mass).
    Ignore,
}

/// How the chain is cut from the tree.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainOptions {
    /// The chain's first link (default: the tree's root).
    pub base: Option<String>,
    /// The chain's last link (default: the end of the one branch with moving joints).
    pub tip: Option<String>,
    /// Positions of joints off the chain, by name, in the file's unit: revolute and continuous
    /// joints' times `angle` (rad per unit), prismatic joints' in m. Unnamed ones are locked at
    /// zero, or at the nearer position limit when zero is outside them.
    pub locked: Vec<(String, f64)>,
    /// Radians per unit of the locked angles.
    pub angle: f64,
    /// Bodies past the tip: folded or ignored.
    pub beyond_tip: BeyondTip,
}

impl Default for ChainOptions {
    /// The whole tree's one chain, nothing locked by name, angles in rad, bodies past the tip
    /// folded.
    fn default() -> Self {
        Self {
            base: None,
            tip: None,
            locked: Vec::new(),
            angle: 1.0,
            beyond_tip: BeyondTip::Fold,
        }
    }
}

/// Where a locked joint is, which decides what becomes of the bodies behind it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Place {
    /// Hanging off the base or a link fixed to it: it cannot change the chain's dynamics, so
    /// its bodies are drawn only.
    Base,
    /// Off the chain at the body of chain joint `k` (0-based), before the tip: folded there.
    Body(usize),
}

/// A moving joint off the chain, locked.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LockedJoint {
    /// The URDF joint's name.
    pub name: String,
    /// Its locked position (rad or m; 0 for a floating, planar or spherical joint: its
    /// origin).
    pub position: f64,
    /// Whether it slides (its position is in m).
    pub prismatic: bool,
    /// Off the base, or at which chain joint's body.
    pub place: Place,
    /// Whether it lies past the tip link.
    pub past_tip: bool,
    /// The mass behind it (kg): folded into the body at `place`, or ignored (off the base;
    /// past the tip with `beyond_tip = "ignore"`).
    pub mass: f64,
    /// Whether that mass is in the dynamics.
    pub folded: bool,
    /// The locked joint it lies behind, if any (whose mass then includes this one's).
    pub behind: Option<String>,
}

/// What one walk of the tree gathers: the mass and visuals of everything that moves with one
/// body.
struct Segment {
    body: Body,
    visuals: Vec<Visual>,
    locked: Vec<LockedJoint>,
}

/// Walks the tree off the chain, locking what moves there.
struct Folder<'a, 'b> {
    l: &'a Loader<'b>,
    /// The chain's moving joints.
    chain: Vec<&'a str>,
    tip: &'a str,
    options: &'a ChainOptions,
}

impl Folder<'_, '_> {
    /// A `[arm] locked` entry must name a moving joint off the chain, below the base.
    fn check_lock_request(&self, name: &str, base: &str) -> Result<(), UrdfError> {
        let l = self.l;
        let Some(j) = l.robot.joints.iter().find(|j| j.name == name) else {
            return Err(UrdfError {
                line: 0,
                element: String::new(),
                message: format!("`locked` names joint \"{name}\", which the URDF does not have"),
            });
        };
        use urdf_rs::JointType as T;
        let why = if self.chain.contains(&name) {
            Some("is a joint of the chain: it moves, it cannot be locked".to_string())
        } else if matches!(
            j.joint_type,
            T::Fixed | T::Floating | T::Planar | T::Spherical
        ) {
            Some(format!(
                "is a {} joint: only revolute, continuous and prismatic joints take a locked position",
                format!("{:?}", j.joint_type).to_lowercase()
            ))
        } else if let Some(m) = &j.mimic {
            Some(format!(
                "mimics joint \"{}\": lock that one (this one follows it)",
                m.joint
            ))
        } else if !self.below(&j.parent.link, base) {
            Some(format!(
                "is not below base_link \"{base}\": nothing there moves with the chain"
            ))
        } else {
            None
        };
        match why {
            Some(why) => Err(UrdfError {
                line: 0,
                element: String::new(),
                message: format!(
                    "`locked`: joint \"{name}\" (line {} of the URDF) {why}",
                    element_line(l.text, "joint", name)
                ),
            }),
            None => Ok(()),
        }
    }

    /// Whether `link` is `base` or below it.
    fn below(&self, link: &str, base: &str) -> bool {
        let mut at = link.to_string();
        for _ in 0..=self.l.robot.joints.len() {
            if at == base {
                return true;
            }
            match self.l.parent_joint(&at) {
                Some(j) => at = j.parent.link.clone(),
                None => return false,
            }
        }
        false
    }

    /// The position joint `j` (off the chain) is locked at, in SI.
    fn lock_position(&self, j: &urdf_rs::Joint) -> Result<f64, UrdfError> {
        use urdf_rs::JointType as T;
        if matches!(j.joint_type, T::Floating | T::Planar | T::Spherical) {
            return Ok(0.0);
        }
        if let Some(m) = &j.mimic {
            let Some(master) = self.l.robot.joints.iter().find(|o| o.name == m.joint) else {
                return Err(self.l.err(
                    "joint",
                    &j.name,
                    format!("mimics joint \"{}\", which the URDF does not have", m.joint),
                ));
            };
            if self.chain.contains(&master.name.as_str()) || master.mimic.is_some() {
                return Err(self.l.err(
                    "joint",
                    &j.name,
                    format!(
                        "off the chain, it mimics joint \"{}\" (a chain joint or another mimic joint): its bodies would move with that joint, which a serial chain cannot model",
                        master.name
                    ),
                ));
            }
            let value =
                self.lock_position(master)? * m.multiplier.unwrap_or(1.0) + m.offset.unwrap_or(0.0);
            return finite_lock(self.l, j, value);
        }
        let prismatic = j.joint_type == T::Prismatic;
        let given = self
            .options
            .locked
            .iter()
            .find(|(name, _)| *name == j.name)
            .map(|(_, v)| {
                if prismatic {
                    *v
                } else {
                    v * self.options.angle
                }
            });
        let limits = joint_limits(
            self.l,
            j,
            if prismatic {
                JointKind::Prismatic
            } else {
                JointKind::Revolute
            },
        )?;
        // A position the scenario gives that cannot be is the scenario's error (line 0: the
        // loader puts it at `[arm] locked`).
        let scenario_error = |message: String| UrdfError {
            line: 0,
            element: String::new(),
            message,
        };
        let unit = if prismatic { "m" } else { "rad" };
        let value = match (given, limits.position) {
            (Some(v), _) if !(v.is_finite() && v.abs() <= bounds::MAX_ANGLE) => {
                return Err(scenario_error(format!(
                    "`locked` puts joint \"{}\" at {} {unit}: a position must be finite and within {} of zero",
                    j.name,
                    crate::format::num(v),
                    crate::format::num(bounds::MAX_ANGLE)
                )));
            }
            (Some(v), Some([lo, hi])) if !(lo..=hi).contains(&v) => {
                return Err(scenario_error(format!(
                    "`locked` puts joint \"{}\" at {} {unit}, outside its position limits [{}, {}]",
                    j.name,
                    crate::format::num(v),
                    crate::format::num(lo),
                    crate::format::num(hi)
                )));
            }
            (Some(v), _) => v,
            (None, Some([lo, hi])) => 0.0f64.clamp(lo, hi),
            (None, None) => 0.0,
        };
        finite_lock(self.l, j, value)
    }

    /// Everything that moves with `start`'s link: the links reached through any joint but the
    /// chain's moving ones, moving joints locked. `place` says whose body that is.
    fn segment(&self, start: &str, place: Place) -> Result<Segment, UrdfError> {
        let l = self.l;
        let mut out = Segment {
            body: Body::NONE,
            visuals: Vec::new(),
            locked: Vec::new(),
        };
        // (link, pose in the start's frame, past the tip, carries mass, locked ancestors)
        let mut stack = vec![(
            start.to_string(),
            Isometry3::identity(),
            start == self.tip,
            place != Place::Base,
            Vec::<usize>::new(),
        )];
        let mut visited = 0usize;
        while let Some((name, pose, past_tip, massive, under)) = stack.pop() {
            visited += 1;
            if visited > l.robot.links.len() {
                return Err(l.err("link", &name, "the joints form a cycle".into()));
            }
            let Some(link) = l.link(&name) else { continue };
            let mass = l.mass(link)?;
            if massive {
                out.body = out.body.with(&mass, &pose);
            }
            for &k in &under {
                out.locked[k].mass += mass.mass;
            }
            out.visuals.extend(l.visuals(link, &pose));
            for j in l.children(&name) {
                if self.chain.contains(&j.name.as_str()) {
                    continue;
                }
                let child_past_tip = past_tip || j.child.link == self.tip;
                let mut origin = pose * l.origin(j)?;
                if j.joint_type == urdf_rs::JointType::Fixed {
                    stack.push((
                        j.child.link.clone(),
                        origin,
                        child_past_tip,
                        massive,
                        under.clone(),
                    ));
                    continue;
                }
                let position = self.lock_position(j)?;
                let prismatic = j.joint_type == urdf_rs::JointType::Prismatic;
                if position != 0.0 {
                    let axis = Vector3::from(l.axis(j)?);
                    origin *= if prismatic {
                        Isometry3::from_parts(
                            Translation3::from(axis * position),
                            UnitQuaternion::identity(),
                        )
                    } else {
                        Isometry3::rotation(axis * position)
                    };
                }
                // Past the tip it folds unless asked otherwise; off the base it never does.
                let folds = massive && !(past_tip && self.options.beyond_tip == BeyondTip::Ignore);
                let mut inner = under.clone();
                inner.push(out.locked.len());
                out.locked.push(LockedJoint {
                    name: j.name.clone(),
                    position,
                    prismatic,
                    place,
                    past_tip,
                    mass: 0.0,
                    folded: folds,
                    behind: under.last().map(|&k| out.locked[k].name.clone()),
                });
                stack.push((j.child.link.clone(), origin, past_tip, folds, inner));
            }
        }
        Ok(out)
    }
}

fn finite_lock(l: &Loader<'_>, j: &urdf_rs::Joint, value: f64) -> Result<f64, UrdfError> {
    if value.is_finite() && value.abs() <= bounds::MAX_ANGLE {
        Ok(value)
    } else {
        Err(l.err(
            "joint",
            &j.name,
            format!(
                "its locked position {} must be finite and within {} of zero",
                crate::format::num(value),
                crate::format::num(bounds::MAX_ANGLE)
            ),
        ))
    }
}

/// The notes a user reads about what was locked, folded and ignored.
fn lock_notes(arm: &Arm, locked: &[LockedJoint], tip: &str, beyond: BeyondTip) -> Vec<String> {
    let num = crate::format::num;
    // The outermost joints, each with its mass (which includes what lies behind it) and the
    // count of locked joints behind it.
    let behind = behind_counts(locked);
    let list = |items: &[&LockedJoint]| {
        items
            .iter()
            .filter(|j| j.behind.is_none())
            .map(|j| {
                let inner = behind[j.name.as_str()];
                format!(
                    "\"{}\" at {} {} ({} kg{})",
                    j.name,
                    num(j.position),
                    if j.prismatic { "m" } else { "rad" },
                    num(j.mass),
                    match inner {
                        0 => String::new(),
                        1 => ", with 1 more locked joint behind it".into(),
                        k => format!(", with {k} more locked joints behind it"),
                    }
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let body_of = |place: Place| match place {
        Place::Body(k) => format!("joint \"{}\"'s body", arm.joints[k].name),
        Place::Base => "the base".into(),
    };
    let mut notes = Vec::new();
    let base: Vec<&LockedJoint> = locked.iter().filter(|j| j.place == Place::Base).collect();
    if !base.is_empty() {
        notes.push(format!(
            "{} moving joint(s) hang off the base or a link fixed to it and cannot change the chain's dynamics: ignored (drawn locked): {}",
            base.len(),
            list(&base)
        ));
    }
    let branch: Vec<&LockedJoint> = locked
        .iter()
        .filter(|j| j.place != Place::Base && !j.past_tip)
        .collect();
    for place in dedup_places(&branch) {
        let here: Vec<&LockedJoint> = branch
            .iter()
            .copied()
            .filter(|j| j.place == place)
            .collect();
        notes.push(format!(
            "locked {} joint(s) branching off the chain, folded as rigid mass into {}: {} (set their positions with [arm] locked)",
            here.len(),
            body_of(place),
            list(&here)
        ));
    }
    let past: Vec<&LockedJoint> = locked.iter().filter(|j| j.past_tip).collect();
    if !past.is_empty() {
        // The outermost joints' masses include the inner ones'.
        let total: f64 = past
            .iter()
            .filter(|j| j.behind.is_none())
            .map(|j| j.mass)
            .sum();
        let what = match beyond {
            BeyondTip::Fold => format!(
                "locked and folded rigidly into {} ({} kg in all; beyond_tip = \"ignore\" leaves it out)",
                body_of(past[0].place),
                num(total)
            ),
            BeyondTip::Ignore => format!(
                "ignored by beyond_tip = \"ignore\" ({} kg left out of the dynamics)",
                num(total)
            ),
        };
        notes.push(format!(
            "{} moving joint(s) past the tip link \"{tip}\", {what}: {}",
            past.len(),
            list(&past)
        ));
    }
    notes
}

/// Per locked joint, how many locked joints lie behind it at any depth. A joint is recorded
/// after the one it lies behind, so one pass from the end adds each into its enclosing one.
fn behind_counts(locked: &[LockedJoint]) -> HashMap<&str, usize> {
    let index: HashMap<&str, usize> = locked
        .iter()
        .enumerate()
        .map(|(i, j)| (j.name.as_str(), i))
        .collect();
    let mut count = vec![0usize; locked.len()];
    for i in (0..locked.len()).rev() {
        if let Some(&outer) = locked[i].behind.as_deref().and_then(|b| index.get(b)) {
            count[outer] += 1 + count[i];
        }
    }
    index
        .into_iter()
        .map(|(name, i)| (name, count[i]))
        .collect()
}

fn dedup_places(items: &[&LockedJoint]) -> Vec<Place> {
    let mut places: Vec<Place> = Vec::new();
    for j in items {
        if !places.contains(&j.place) {
            places.push(j.place);
        }
    }
    places
}

/// What a joint's `<dynamics>` says: viscous damping (N m s/rad, N s/m) and Coulomb friction
/// (N m, N), each 0 where it says none; negative or non-finite values are errors.
fn joint_dynamics(l: &Loader<'_>, j: &urdf_rs::Joint) -> Result<[f64; 2], UrdfError> {
    let Some(d) = &j.dynamics else {
        return Ok([0.0, 0.0]);
    };
    for (name, v) in [("damping", d.damping), ("friction", d.friction)] {
        if !(v.is_finite() && (0.0..=bounds::MAX_FRICTION).contains(&v)) {
            return Err(l.err(
                "joint",
                &j.name,
                format!(
                    "<dynamics> {name} {} must be from 0 to {}",
                    crate::format::num(v),
                    crate::format::num(bounds::MAX_FRICTION)
                ),
            ));
        }
    }
    Ok([d.damping, d.friction])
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
